//! From the parsed file to a validated [`Scene`], one section at a time; each function
//! fills its section's defaults and refuses values that cannot work, naming the key.

use super::file::{OperatorSection, ParticlesSection, SceneFile, TimeSection};
use super::presets::Preset;
use super::{
    ConductivitySpec, Origin, ParticleFile, ProblemSpec, Reporter, Scene, SceneError, Stepper,
};
use crate::conductivity::Mean;
use crate::kernel::KernelName;
use crate::operator::{CacheMode, OperatorName};
use crate::particles::{Lattice, LatticeSpec};
use crate::step::explicit::Integrator;
use crate::CodePath;

type Result<T> = std::result::Result<T, SceneError>;

/// Validates `raw` into a scene; `r` points errors into its file.
pub(super) fn resolve(raw: &SceneFile, r: &Reporter) -> Result<Scene> {
    let dim = raw.dim;
    if !(1..=3).contains(&dim) {
        return Err(r.err("", "dim", format!("must be 1, 2 or 3, got {dim}")));
    }
    let preset = Preset::for_problem(&raw.problem, dim).map_err(|m| r.err("", "problem", m))?;
    // The name starts every output file's name: no separators, no control characters (a
    // NUL failed at the first snapshot, a tab printed as ^I) and no leading dot (the files
    // would be hidden from `ls`).
    let n = &raw.name;
    if n.trim().is_empty() || n.contains(['/', '\\']) || n.chars().any(char::is_control) {
        return Err(r.err(
            "",
            "name",
            "must be a non-empty file-name-safe string (no /, \\ or control characters)",
        ));
    }
    if n.starts_with('.') {
        return Err(r.err(
            "",
            "name",
            "must not start with a dot: it starts every output file's name, which would be hidden",
        ));
    }
    let rho0 = positive(r, "physics", "rho0", raw.physics.rho0.unwrap_or(1.0))?;
    let c_v = positive(r, "physics", "c_v", raw.physics.c_v.unwrap_or(1.0))?;
    let model = super::model::model(raw, r, preset)?;
    let (lattice, domain) = particles(&raw.particles, r, preset, dim, rho0)?;
    let (kernel, hfact, operator, path) = kernel_and_operator(raw, r)?;
    let (conductivity, mean, artificial) = match super::model::equivalent_conductivity(&model, rho0)
    {
        None => super::conductivity_section::conductivity(raw, r, preset, dim)?,
        Some(k) => {
            if let Some(key) = raw.conductivity.given_key() {
                return Err(r.err(
                    "conductivity",
                    key,
                    format!(
                        "the {} model sets its own coefficient ({}); [conductivity] does not apply",
                        model.name(),
                        model.coefficient_text()
                    ),
                ));
            }
            (k, Mean::Arithmetic, None)
        }
    };
    // A model's coefficient scales its own variable (ξ = E/ρ, ε), not c_v T: its K is not
    // judged against ρ c_v Δx².
    let heat = model == crate::physics::Model::Heat;
    super::scales::in_range(r, rho0, c_v, &lattice, dim, heat.then_some(&conductivity))?;
    let isotropic = super::conductivity_section::is_isotropic(&conductivity, dim);
    if operator == OperatorName::Brookshaw && !isotropic {
        return Err(r.err(
            "operator",
            "name",
            if matches!(conductivity, ConductivitySpec::TensorExpression(_)) {
                "brookshaw is isotropic only and a tensor_expression counts as anisotropic (whatever its values); give an isotropic K as k_expression, or use two_first_derivatives, espanol_revenga or direct_second_derivative"
            } else {
                "brookshaw is isotropic only but this scene's K is anisotropic; use two_first_derivatives, espanol_revenga or direct_second_derivative"
            },
        ));
    }
    let (problem, particle_file) = initial(raw, r, preset, &conductivity, dim, &domain)?;
    let stepper = stepper(&raw.time, r, operator, isotropic)?;
    // A model whose field has physical bounds (dust's 0 ≤ ε ≤ 1, radiation's E ≥ 0) is monotone
    // by default where the limiter applies: unlimited 2FD takes ε below 0 at a coarse front
    // (−0.026 on the 16³ dust_diffusion_3d) and E to −0.050 on the 24³ radiation_front_3d, whose
    // edge is a quarter of the spacing; the limited stages keep both in range.
    let default_monotone = model.bounds().is_some()
        && crate::operator::has_monotone_form(operator)
        && matches!(stepper, Stepper::Explicit(_))
        && artificial.is_none();
    let (monotone, limiter_passes, checkerboard_damping) =
        monotone(&raw.operator, r, operator, stepper, default_monotone)?;
    let nonlinear = matches!(conductivity, ConductivitySpec::PorousMedium { .. })
        || model != crate::physics::Model::Heat;
    let cache = cache(
        &raw.operator,
        r,
        operator,
        path,
        nonlinear,
        artificial.is_some(),
    )?;
    let t = &raw.time;
    let default_t_end = match (&problem, &conductivity) {
        // The dust front's travel from r₀ to 0.8 depends on ε₀ and η.
        (ProblemSpec::DustDiffusion { epsilon0, r0 }, ConductivitySpec::PorousMedium { eta }) => {
            let (a, b) = super::problem_spec::dust_barenblatt(*epsilon0, *r0, dim);
            let nu = dim as f64;
            let s_end = (0.8 / a.sqrt()).powf(nu + 2.0);
            ((s_end - b) / (2.0 * (nu + 2.0) * eta)).max(f64::MIN_POSITIVE)
        }
        _ => preset.t_end(dim),
    };
    let t_end = positive(r, "time", "t_end", t.t_end.unwrap_or(default_t_end))?;
    let safety = t.safety.unwrap_or(0.9);
    if !(safety > 0.0 && safety <= 1.0) {
        return Err(r.err("time", "safety", format!("must be in (0, 1], got {safety}")));
    }
    let dt = match t.dt {
        Some(v) => Some(positive(r, "time", "dt", v)?),
        None => None,
    };
    let o = &raw.output;
    let every = positive(r, "output", "every", o.every.unwrap_or(t_end / 4.0))?;
    // An empty path would write into the working directory past the guard that refuses a
    // non-empty output directory (the guard sees no directory named "").
    if o.dir.as_deref().is_some_and(|d| d.trim().is_empty()) {
        return Err(r.err(
            "output",
            "dir",
            "is empty: name a directory (\".\" for the working one, which must then be empty or given --force)",
        ));
    }
    Ok(Scene {
        name: raw.name.clone(),
        dim,
        problem,
        lattice,
        kernel,
        hfact,
        operator,
        path,
        monotone,
        limiter_passes,
        checkerboard_damping,
        cache,
        conductivity,
        mean,
        artificial,
        rho0,
        c_v,
        model,
        stepper,
        t_end,
        safety,
        dt,
        output_dir: o.dir.clone().unwrap_or_else(|| format!("out/{}", raw.name)),
        every,
        compress: o.compress.unwrap_or(false),
        particle_file,
        origin: Origin {
            file: r.file.to_string(),
            text: r.source.to_string(),
        },
    })
}

/// `[particles]`: the lattice and the box (lo, hi per axis).
fn particles(
    p: &ParticlesSection,
    r: &Reporter,
    preset: Preset,
    dim: usize,
    rho0: f64,
) -> Result<(LatticeSpec, Vec<[f64; 2]>)> {
    let lattice: Lattice = match &p.lattice {
        Some(s) => parse_name(r, "particles", "lattice", s)?,
        None => preset.lattice(dim),
    };
    if lattice.dim() != dim {
        return Err(r.err(
            "particles",
            "lattice",
            format!(
                "`{lattice}` is a {}D lattice but dim = {dim}",
                lattice.dim()
            ),
        ));
    }
    let n = p.n.unwrap_or(preset.n(dim) as i64);
    if !(1..=100_000_000).contains(&n) {
        return Err(r.err(
            "particles",
            "n",
            format!("must be a whole number from 1 to 1e8, got {n}"),
        ));
    }
    let jitter = p.jitter.unwrap_or(0.0);
    if !(0.0..0.5).contains(&jitter) {
        return Err(r.err(
            "particles",
            "jitter",
            format!("must be in [0, 0.5) of the spacing, got {jitter}"),
        ));
    }
    let domain = match &p.domain {
        Some(b) => {
            if b.len() != dim {
                return Err(r.err(
                    "particles",
                    "box",
                    format!("needs {dim} [lo, hi] pairs, got {}", b.len()),
                ));
            }
            let mut pairs = Vec::with_capacity(dim);
            for (k, row) in b.iter().enumerate() {
                let &[lo, hi] = row.as_slice() else {
                    return Err(r.err(
                        "particles",
                        "box",
                        format!("axis {k}: need [lo, hi], got {} numbers", row.len()),
                    ));
                };
                pairs.push([lo, hi]);
                if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                    return Err(r.err(
                        "particles",
                        "box",
                        format!("axis {k}: need lo < hi, got [{lo}, {hi}]"),
                    ));
                }
            }
            pairs
        }
        None => preset.domain(dim),
    };
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for k in 0..dim {
        lo[k] = domain[k][0];
        hi[k] = domain[k][1];
    }
    Ok((
        LatticeSpec {
            lattice,
            n: n as usize,
            lo,
            hi,
            jitter,
            seed: p.seed.unwrap_or(1),
            rho0,
        },
        domain,
    ))
}

/// Where a scene read through a symbolic link names a particle file that is missing beside
/// the link but present beside the link's target, the note that says so: relative paths are
/// read from the directory the scene was opened in, as a compiler reads its includes.
fn beside_link_target(scene: &std::path::Path, tried: &std::path::Path, name: &str) -> String {
    let is_link = std::fs::symlink_metadata(scene).is_ok_and(|m| m.file_type().is_symlink());
    let target = match std::fs::canonicalize(scene) {
        Ok(target) if is_link && !tried.exists() => target,
        _ => return String::new(),
    };
    match target.parent().map(|d| d.join(name)) {
        Some(p) if p.exists() => format!(
            " (the scene is a symbolic link to {}, beside which {name} exists: a relative particles.file is read from the link's directory; give its path from there or an absolute one)",
            target.display()
        ),
        _ => String::new(),
    }
}

/// `[kernel]` and `[operator]`'s name and path.
fn kernel_and_operator(
    raw: &SceneFile,
    r: &Reporter,
) -> Result<(KernelName, f64, OperatorName, CodePath)> {
    let kernel: KernelName = match &raw.kernel.name {
        Some(s) => parse_name(r, "kernel", "name", s)?,
        None => KernelName::M4,
    };
    let hfact = positive(r, "kernel", "hfact", raw.kernel.hfact.unwrap_or(1.2))?;
    let operator: OperatorName = match &raw.operator.name {
        Some(s) => parse_name(r, "operator", "name", s)?,
        None => OperatorName::TwoFirstDerivatives,
    };
    let path: CodePath = match &raw.operator.path {
        Some(s) => parse_name(r, "operator", "path", s)?,
        None => CodePath::Fast,
    };

    Ok((kernel, hfact, operator, path))
}

/// `[initial]` and, for `custom` scenes, `[particles] file`.
fn initial(
    raw: &SceneFile,
    r: &Reporter,
    preset: Preset,
    conductivity: &ConductivitySpec,
    dim: usize,
    domain: &[[f64; 2]],
) -> Result<(ProblemSpec, Option<ParticleFile>)> {
    let p = &raw.particles;
    let problem = preset.problem(&raw.initial, conductivity, dim, r)?;
    let particle_file = match &p.file {
        None => None,
        Some(_) if preset != Preset::Custom => {
            return Err(r.err(
                "particles",
                "file",
                "particle files are for `custom` scenes",
            ));
        }
        Some(f) => {
            // The lattice's keys make no particles where a file gives them: refused as the
            // README says of keys without effect (they passed silently).
            for (key, given) in [
                ("lattice", p.lattice.is_some()),
                ("n", p.n.is_some()),
                ("jitter", p.jitter.is_some()),
                ("seed", p.seed.is_some()),
            ] {
                if given {
                    return Err(r.err(
                        "particles",
                        key,
                        "has no effect with particles.file (the file gives the particles): delete it",
                    ));
                }
            }
            if p.domain.is_none() {
                return Err(r.err(
                    "particles",
                    "box",
                    "a particle file needs the box it lives in",
                ));
            }
            let scene = std::path::Path::new(r.file);
            let base = scene.parent().unwrap_or(std::path::Path::new("."));
            let path = base.join(f);
            Some(ParticleFile::read(&path, dim, domain).map_err(|m| {
                r.err(
                    "particles",
                    "file",
                    format!("{m}{}", beside_link_target(scene, &path, f)),
                )
            })?)
        }
    };
    if let ProblemSpec::Custom { initial, .. } = &problem {
        let from_file = particle_file
            .as_ref()
            .is_some_and(|f| f.temperature.is_some());
        if initial.is_none() && !from_file {
            return Err(r.err("initial", "expression", "a custom scene needs an initial field: `expression`, or a T column in the particle file"));
        }
        // Given two ways, one was ignored (the file's T won, silently), as K given two ways is
        // refused.
        if initial.is_some() && from_file {
            return Err(r.err("initial", "expression", "conflicts with the particle file's T column: give the initial field one way (delete the expression, or the column)"));
        }
        if raw.time.t_end.is_none() {
            return Err(r.err("time", "t_end", "a custom scene needs t_end"));
        }
    }

    Ok((problem, particle_file))
}

/// `[time]`: the stepper and its options.
fn stepper(
    t: &TimeSection,
    r: &Reporter,
    operator: OperatorName,
    isotropic: bool,
) -> Result<Stepper> {
    let stepper = match t.stepper.as_deref().unwrap_or("explicit") {
        "explicit" => {
            let integ: Integrator = match &t.integrator {
                Some(s) => parse_name(r, "time", "integrator", s)?,
                None => Integrator::Rk2,
            };
            Stepper::Explicit(integ)
        }
        "rkl2" => {
            let real_spectrum = operator.properties().negative_semidefinite
                || (operator == OperatorName::EspanolRevenga && isotropic);
            if !real_spectrum {
                return Err(r.err(
                    "time",
                    "stepper",
                    format!("rkl2 needs a real, non-positive spectrum; {operator} has growing modes with this K. Use explicit or implicit"),
                ));
            }
            Stepper::Rkl2
        }
        "implicit" => {
            let theta = t.theta.unwrap_or(1.0);
            if !(0.5..=1.0).contains(&theta) {
                return Err(r.err("time", "theta", format!("must be in [0.5, 1] (1 = backward Euler, 0.5 = Crank–Nicolson), got {theta}")));
            }
            if t.dt.is_none() {
                return Err(r.err("time", "dt", "the implicit stepper needs a fixed dt"));
            }
            let solver = match t.solver.as_deref() {
                None | Some("auto") => None,
                Some(s) => Some(
                    s.parse()
                        .map_err(|e: String| r.err("time", "solver", format!("{e} (or auto)")))?,
                ),
            };
            if let Some(why) =
                solver.and_then(|s: crate::step::implicit::Solver| s.refusal(operator))
            {
                return Err(r.err("time", "solver", why));
            }
            Stepper::Implicit { theta, solver }
        }
        o => {
            return Err(r.err(
                "time",
                "stepper",
                format!("unknown stepper `{o}`; expected explicit, rkl2 or implicit"),
            ))
        }
    };
    if t.solver.is_some() && !matches!(stepper, Stepper::Implicit { .. }) {
        return Err(r.err(
            "time",
            "solver",
            "applies to the implicit stepper only: delete the line, or set stepper = \"implicit\"",
        ));
    }
    if t.theta.is_some() && !matches!(stepper, Stepper::Implicit { .. }) {
        return Err(r.err(
            "time",
            "theta",
            "applies to the implicit stepper only: delete the line, or set stepper = \"implicit\"",
        ));
    }
    if t.integrator.is_some() && !matches!(stepper, Stepper::Explicit(_)) {
        return Err(r.err(
            "time",
            "integrator",
            "applies to the explicit stepper only: delete the line, or set stepper = \"explicit\"",
        ));
    }
    Ok(stepper)
}

/// `[operator] monotone`, `limiter_passes` and `checkerboard_damping`, and the steppers they
/// combine with.
fn monotone(
    o: &OperatorSection,
    r: &Reporter,
    operator: OperatorName,
    stepper: Stepper,
    default: bool,
) -> Result<(bool, usize, f64)> {
    let monotone = o.monotone.unwrap_or(default);
    let max = crate::operator::MAX_LIMITER_PASSES;
    let limiter_passes = match o.limiter_passes {
        None => crate::operator::DEFAULT_LIMITER_PASSES,
        Some(_) if !monotone => {
            return Err(r.err("operator", "limiter_passes", "applies with operator.monotone = true only"))
        }
        Some(p) if p >= 1 && p <= max as i64 => p as usize,
        Some(p) => {
            return Err(r.err(
                "operator",
                "limiter_passes",
                format!("must be 1 to {max} (2, the default, leaves smooth fields as 2FD computes them; 1 clips more disorder noise); got {p}"),
            ))
        }
    };
    let damping = match o.checkerboard_damping {
        None => crate::operator::DEFAULT_CHECKERBOARD_DAMPING,
        Some(_) if !monotone => {
            return Err(r.err(
                "operator",
                "checkerboard_damping",
                "applies with operator.monotone = true only (the unlimited operators have no limiter to damp within; artificial_conductivity damps any of them)",
            ))
        }
        Some(b) if b >= 0.0 && b.is_finite() => b,
        Some(b) => {
            return Err(r.err(
                "operator",
                "checkerboard_damping",
                format!("must be a finite number ≥ 0 (0 turns the damping of grid-scale extrema off; {} is the default); got {b:?}", crate::operator::DEFAULT_CHECKERBOARD_DAMPING),
            ))
        }
    };
    if monotone {
        let refuse = |why: String| Err(r.err("operator", "monotone", why));
        if !crate::operator::has_monotone_form(operator) {
            return refuse(crate::operator::no_monotone_form(operator));
        }
        match stepper {
            Stepper::Explicit(_) => {}
            Stepper::Rkl2 => return refuse("needs the explicit stepper (euler, rk2 or ssprk42): RKL2's stages are not convex combinations of forward-Euler steps, so no per-stage limit bounds them; set monotone = false or stepper = \"explicit\"".into()),
            Stepper::Implicit { .. } => return refuse("needs the explicit stepper (euler, rk2 or ssprk42): the implicit solve of 2FD has no maximum principle, and the limiter acts on explicit stages; set monotone = false or stepper = \"explicit\"".into()),
        }
    }
    Ok((monotone, limiter_passes, damping))
}

/// `[operator] cache`; `on` is refused where the cache cannot serve the run's evaluations.
fn cache(
    o: &OperatorSection,
    r: &Reporter,
    operator: OperatorName,
    path: CodePath,
    nonlinear: bool,
    artificial: bool,
) -> Result<CacheMode> {
    let mode: CacheMode = match &o.cache {
        None => CacheMode::Auto,
        Some(s) => s
            .parse()
            .map_err(|m: String| r.err("operator", "cache", m))?,
    };
    if mode == CacheMode::On {
        let why = crate::operator::cached::refusal(path, operator, !nonlinear, artificial);
        if let Some(why) = why {
            return Err(r.err(
                "operator",
                "cache",
                format!("cannot be on: {why}; use cache = \"off\" or \"auto\""),
            ));
        }
    }
    Ok(mode)
}

pub(super) fn positive(r: &Reporter, section: &str, key: &str, v: f64) -> Result<f64> {
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(r.err(
            section,
            key,
            format!("must be a positive finite number, got {v}"),
        ))
    }
}

pub(super) fn non_negative(r: &Reporter, section: &str, key: &str, v: f64) -> Result<f64> {
    if v >= 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(r.err(section, key, format!("must be finite and ≥ 0, got {v}")))
    }
}

fn parse_name<T: std::str::FromStr<Err = String>>(
    r: &Reporter,
    section: &str,
    key: &str,
    v: &str,
) -> Result<T> {
    v.parse::<T>().map_err(|e| r.err(section, key, e))
}
