//! The commented scene `sphdiff new` prints. It is written from the scene a minimal file
//! (name, dim and problem only) resolves to, so every value it shows is the default the
//! parser fills in, never a second copy of it; a test parses each template back and checks
//! it gives the same scene.

use super::presets::Preset;
use super::{ConductivitySpec, ProblemSpec, Scene, Stepper};
use crate::conductivity::Mean;
use crate::physics::{Model, StoppingTime};
use std::fmt::Write as _;

/// The smallest scene file for `problem` in `dim` dimensions: what the template's defaults
/// are those of. A `custom` scene has no default initial field or end time, so it gets an
/// example of each.
pub fn minimal(problem: &str, dim: usize) -> Result<String, String> {
    let p = Preset::for_problem(problem, dim)?;
    let mut s = format!(
        "name = \"{name}_{dim}d\"\ndim = {dim}\nproblem = \"{name}\"\n",
        name = p.as_str()
    );
    if p == Preset::Custom {
        s.push_str("[initial]\nexpression = \"1 + exp(-r^2 / 0.02)\"\n[time]\nt_end = 1.0\n");
    }
    if matches!(p, Preset::RadiationDiffusion | Preset::RadiationFront) {
        // c has no default: a radiation scene states its units.
        s.push_str("[physics]\nc = 1.0\n");
    }
    Ok(s)
}

/// A commented scene for `problem` in `dim` dimensions with every default written out
/// (what `sphdiff new` prints).
pub fn template(problem: &str, dim: usize) -> Result<String, String> {
    let p = Preset::for_problem(problem, dim)?;
    let sc = super::parse("(defaults)", &minimal(problem, dim)?).map_err(|e| e.to_string())?;
    let mut out = String::new();
    let w = &mut out;
    let name = p.as_str();
    // Writing to a String cannot fail.
    let _ = writeln!(
        w,
        "# sphdiff scene: {name} in {dim}D. Every key but name, dim and problem{} is optional;\n\
         # the values below are the preset's defaults.\n\
         name = \"{}\"\ndim = {dim}\nproblem = \"{name}\"\n",
        match sc.model {
            Model::Radiation(_) => " (and the radiation model's c)",
            _ => "",
        },
        sc.name
    );
    particles(w, &sc);
    physics(w, &sc);
    let _ = writeln!(
        w,
        "[kernel]\n\
         name = \"{}\"                   # m4 | m5 | m6 | wendland_c2 | wendland_c4 | wendland_c6 | gaussian\n\
         hfact = {:?}\n\n\
         [operator]\n\
         name = \"{}\"  # brookshaw | espanol_revenga | direct_second_derivative | two_first_derivatives\n\
         path = \"{}\"                 # fast | reference\n\
         monotone = {}              # true: flux-limited 2FD, no new extrema (explicit euler, rk2 or ssprk42)\n\
         # limiter_passes = {}          # with monotone: 2 keeps smooth fields within 1% of 2FD, 1 clips more\n\
         # checkerboard_damping = {:?}  # with monotone: damps pairs of opposite grid-scale extrema (2FD's checkerboard); 0: off\n\
         cache = \"{}\"                # auto | on | off: store the pair data the fixed particles never change (auto: where it serves the run and fits in memory)\n",
        sc.kernel,
        sc.hfact,
        sc.operator,
        sc.path.as_str(),
        sc.monotone,
        sc.limiter_passes,
        sc.checkerboard_damping,
        sc.cache,
    );
    conductivity(w, &sc, p);
    initial(w, &sc);
    time(w, &sc);
    let _ = write!(
        w,
        "[output]\n\
         dir = \"{}\"\n\
         every = {:?}                # simulated time between snapshots\n\
         compress = {}              # true: zlib-compressed VTK arrays (2.5–12× smaller: ring 2.5×, sine 7×, slab 6–12×; 12–18× slower to write than raw)\n",
        sc.output_dir, sc.every, sc.compress
    );
    Ok(out)
}

fn particles(w: &mut String, sc: &Scene) {
    let l = &sc.lattice;
    let boxes: Vec<String> = (0..sc.dim)
        .map(|k| format!("[{:?}, {:?}]", l.lo[k], l.hi[k]))
        .collect();
    let _ = writeln!(
        w,
        "[particles]\n\
         lattice = \"{}\"            # line | square | hexagonal | cubic | close_packed\n\
         n = {}                        # particles along the first axis\n\
         jitter = {:?}                  # fraction of the spacing, seeded\n\
         seed = {}\n\
         box = [{}]\n",
        l.lattice,
        l.n,
        l.jitter,
        l.seed,
        boxes.join(", ")
    );
}

fn physics(w: &mut String, sc: &Scene) {
    let _ = writeln!(
        w,
        "[physics]\n\
         rho0 = {:?}                    # target density; masses follow from it and the lattice\n\
         model = \"{}\"                # {}",
        sc.rho0,
        sc.model.name(),
        match sc.model {
            Model::Heat => "heat problems take heat (radiation and dust have presets of their own: sphdiff new radiation_diffusion, dust_diffusion, …)",
            _ => "this problem's model",
        }
    );
    let _ = match sc.model {
        Model::Heat => writeln!(w, "c_v = {:?}                     # u = c_v T", sc.c_v),
        Model::Radiation(r) => writeln!(
            w,
            "c = {:?}                       # the speed of light in the scene's units (required)\n\
             kappa = {:?}                 # opacity κ = kappa rho^kappa_rho_exponent T_r^kappa_t_exponent, T_r = (E/a_rad)^(1/4)\n\
             kappa_rho_exponent = {:?}{}\n\
             kappa_t_exponent = {:?}\n\
             a_rad = {:?}\n\
             limiter = \"{}\"   # levermore_pomraning: λ(R) = (2 + R)/(6 + 3R + R²) | none: λ = 1/3",
            r.c,
            r.opacity.kappa0,
            r.opacity.rho_exponent,
            if matches!(sc.problem, ProblemSpec::RadiationDiffusion(_)) {
                "        # both 0 here: this problem's exact solution is for a constant κ (problem = \"custom\" takes a power law)"
            } else {
                "        # each in [−20, 20]"
            },
            r.opacity.t_exponent,
            r.opacity.a_rad,
            r.limiter.as_str()
        ),
        Model::Dust(d) => {
            let _ = writeln!(w, "c_s = {:?}                     # gas sound speed; P = (1 − ε) ρ c_s²", d.c_s);
            match d.stopping {
                StoppingTime::Constant(t) => writeln!(
                    w,
                    "stopping_time = {t:?}           # t_s; or grain_density and grain_size for Epstein t_s = ρ_grain s_grain/(ρ c_s)"
                ),
                StoppingTime::Epstein {
                    grain_density,
                    grain_size,
                } => writeln!(w, "grain_density = {grain_density:?}\ngrain_size = {grain_size:?}"),
            }
        }
    };
    let _ = writeln!(w);
}

fn conductivity(w: &mut String, sc: &Scene, p: Preset) {
    if sc.model != Model::Heat {
        let _ = writeln!(
            w,
            "# [conductivity] does not apply: the {} model's coefficient is {}\n",
            sc.model.name(),
            sc.model.coefficient_text()
        );
        return;
    }
    let _ = writeln!(w, "[conductivity]");
    match &sc.conductivity {
        ConductivitySpec::FieldAligned {
            kappa_parallel,
            kappa_perp,
            angle_deg,
        } => {
            // In 1D there is one direction: no κ_⊥, no angle, and K is a 1 × 1 tensor.
            let _ = writeln!(w, "kappa_parallel = {kappa_parallel:?}");
            if sc.dim > 1 {
                let _ = writeln!(
                    w,
                    "kappa_perp = {kappa_perp:?}\nangle_deg = {angle_deg:?}               # field direction in the x–y plane"
                );
            }
            if p == Preset::Sine {
                let example = match sc.dim {
                    1 => "[[1.0]]",
                    2 => "[[1.0, 0.2], [0.2, 0.5]]",
                    _ => "[[1.0, 0.2, 0.0], [0.2, 0.5, 0.0], [0.0, 0.0, 0.8]]",
                };
                let _ = writeln!(w, "# tensor = {example}   # a general constant K instead");
            }
        }
        ConductivitySpec::Azimuthal {
            kappa_parallel,
            kappa_perp,
        } => {
            let _ = writeln!(
                w,
                "kappa_parallel = {kappa_parallel:?}         # along b = φ̂\nkappa_perp = {kappa_perp:?}"
            );
        }
        ConductivitySpec::PorousMedium { eta } => {
            let _ = writeln!(
                w,
                "eta = {eta:?}                     # K = eta * max(T, 0) (porous medium)"
            );
        }
        ConductivitySpec::Isotropic(k) => {
            // The example tensor has the scene's dimension, so uncommenting it works.
            let example = match sc.dim {
                1 => "[[\"1\"]]",
                2 => "[[\"1\", \"0\"], [\"0\", \"0.1\"]]",
                _ => "[[\"1\", \"0\", \"0\"], [\"0\", \"0.1\", \"0\"], [\"0\", \"0\", \"0.1\"]]",
            };
            // The variables the scene's expressions may read (an axis it lacks is refused).
            let vars = ["x, r", "x, y, r", "x, y, z, r"][sc.dim - 1];
            let _ = writeln!(
                w,
                "k = {k:?}                       # or one of:\n\
                 # k_expression = \"1 + 0.5 * sin(2 * pi * x)\"        # isotropic k({vars})\n\
                 # tensor_expression = {example}  # K({vars}), symmetric PSD everywhere"
            );
        }
        // No preset defaults to these; they come from keys a minimal file does not have.
        ConductivitySpec::Tensor(_)
        | ConductivitySpec::Expression(_)
        | ConductivitySpec::TensorExpression(_) => {}
    }
    let mean = match sc.mean {
        Mean::Harmonic => "harmonic",
        Mean::Arithmetic => "arithmetic",
    };
    let _ = writeln!(
        w,
        "mean = \"{mean}\"             # pair mean of a varying k: {}\n\
         # artificial_conductivity = {{ alpha = 1.0, v_sig = 1.0 }}   # off unless given\n",
        if matches!(sc.problem, ProblemSpec::Barenblatt { .. }) {
            "arithmetic (K = η T takes it: the harmonic one vanishes next to T = 0 and would freeze the front)"
        } else {
            "harmonic | arithmetic"
        }
    );
}

fn initial(w: &mut String, sc: &Scene) {
    let _ = writeln!(w, "[initial]");
    let _ = match &sc.problem {
        ProblemSpec::Sine { .. } => sine(
            w,
            &sc.problem,
            sc.dim,
            "plane: sin(k·x) (exact for any K) | product (diagonal K)",
        ),
        ProblemSpec::GaussianPulse {
            mean,
            amplitude,
            sigma,
        } => writeln!(w, "mean = {mean:?}\namplitude = {amplitude:?}\nsigma = {sigma:?}"),
        ProblemSpec::Loops { r0, sigma } => writeln!(w, "r0 = {r0:?}\nsigma = {sigma:?}"),
        ProblemSpec::Barenblatt { a, b } => writeln!(
            w,
            "a = {a:?}\nb = {b:?}    # s(0): the initial front is at r = sqrt(a) b^(1/(dim+2))"
        ),
        ProblemSpec::RadiationDiffusion(mode) => match mode.as_ref() {
            ProblemSpec::Sine { .. } => sine(
                w,
                mode,
                sc.dim,
                "plane | product | pulse (a Gaussian of E: mean, amplitude, sigma; delete wave for it)",
            ),
            ProblemSpec::IsotropicPulse {
                mean,
                amplitude,
                sigma,
            } => writeln!(
                w,
                "form = \"pulse\"\nmean = {mean:?}\namplitude = {amplitude:?}\nsigma = {sigma:?}"
            ),
            _ => writeln!(w),
        },
        ProblemSpec::RadiationFront {
            hot,
            cold,
            r0,
            sigma,
        } => writeln!(
            w,
            "hot = {hot:?}                     # E inside r < r0\ncold = {cold:?}                 # E of the optically thin medium\nr0 = {r0:?}\n\
             sigma = {sigma:?}                 # width of the tanh edge"
        ),
        ProblemSpec::DustDiffusion { epsilon0, r0 } => writeln!(
            w,
            "epsilon0 = {epsilon0:?}                # the peak dust fraction at t = 0, in (0, 1]\nr0 = {r0:?}                      # the initial front radius"
        ),
        ProblemSpec::IsotropicPulse { .. } => writeln!(w),
        ProblemSpec::Slab | ProblemSpec::Ring => {
            writeln!(w, "# this preset has no initial-field parameters")
        }
        ProblemSpec::Custom { .. } => {
            let vars = ["x, r", "x, y, r", "x, y, z, r"][sc.dim - 1];
            writeln!(
                w,
                "expression = \"1 + exp(-r^2 / 0.02)\"   # T({vars}) at t = 0; functions: sin cos tan asin acos atan\n\
                 # sinh cosh tanh exp log sqrt abs floor step atan2 min max pow; constants pi, e\n\
                 # exact = \"...\"                       # T({vars}, t), if known: errors are then reported\n\
                 # (or [particles] file = \"particles.txt\" with columns x [y [z]] m [T], and a box)"
            )
        }
    };
    let _ = writeln!(w);
}

/// The `[initial]` lines of a sine mode (heat's, or radiation_diffusion's E), with the
/// comment that lists the forms.
fn sine(w: &mut String, mode: &ProblemSpec, dim: usize, forms: &str) -> std::fmt::Result {
    let ProblemSpec::Sine {
        mean,
        amplitude,
        wave,
        product,
    } = mode
    else {
        return Ok(());
    };
    writeln!(
        w,
        "mean = {mean:?}\namplitude = {amplitude:?}\n\
         wave = {:?}                # whole waves per box length along each axis\n\
         form = \"{}\"               # {forms}",
        &wave[..dim],
        if *product { "product" } else { "plane" }
    )
}

fn time(w: &mut String, sc: &Scene) {
    let (stepper, integrator) = match sc.stepper {
        Stepper::Explicit(i) => ("explicit", i.as_str()),
        // A minimal file always resolves to the explicit stepper.
        _ => (sc.stepper.as_str(), "rk2"),
    };
    let _ = writeln!(
        w,
        "[time]\n\
         stepper = \"{stepper}\"          # explicit | rkl2 | implicit (for rkl2 or implicit, delete integrator{})\n\
         integrator = \"{integrator}\"            # euler | rk2 | ssprk42 (explicit stepper only)\n\
         t_end = {:?}\n\
         safety = {:?}                  # fraction of the stable step\n\
         # dt = 1e-3                   # fixed step (explicit), super-step (rkl2); required for implicit\n\
         # solver = \"cholesky\"         # implicit only: cholesky | lu | cg | minres | bicgstab | amg (default by the operator: cholesky, minres or lu; amg or bicgstab where a factor would be too large)\n\
         # theta = 1.0                 # implicit only: 1 backward Euler, 0.5 Crank–Nicolson\n",
        if sc.monotone {
            " and set [operator] monotone = false"
        } else {
            ""
        },
        sc.t_end,
        sc.safety
    );
}
