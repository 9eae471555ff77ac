//! Scenes: the TOML contract ([`file`]), the problem presets that fill its defaults
//! ([`presets`]), and [`resolve`], which turns a file into a validated [`Scene`] or one clear
//! [`SceneError`] naming the file, line, key and what is allowed.

pub mod file;
pub mod presets;

use crate::conductivity::{validated, Mean, Sym3};
use crate::kernel::KernelName;
use crate::operator::{ArtificialConductivity, OperatorName};
use crate::particles::{Lattice, LatticeSpec};
use crate::step::explicit::Integrator;
use crate::Path;
use file::SceneFile;
pub use presets::Problem;
use std::fmt;

/// A scene error: one message with the place it comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    /// The scene file.
    pub file: String,
    /// 1-based line of the key, when it could be located.
    pub line: Option<usize>,
    /// The key, as `section.key`.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}: {}", self.file, l, self.key, self.message),
            None => write!(f, "{}: {}: {}", self.file, self.key, self.message),
        }
    }
}

impl std::error::Error for SceneError {}

/// How time is advanced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stepper {
    /// Explicit Euler or RK2 at the operator's stable step.
    Explicit(Integrator),
    /// RKL2 super-time-stepping.
    Rkl2,
    /// θ-method: 1 backward Euler, ½ Crank–Nicolson.
    Implicit {
        /// θ.
        theta: f64,
        /// The linear solver, or None for the operator's automatic choice.
        solver: Option<crate::step::implicit::Solver>,
    },
}

impl Stepper {
    /// The scene spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            Stepper::Explicit(_) => "explicit",
            Stepper::Rkl2 => "rkl2",
            Stepper::Implicit { .. } => "implicit",
        }
    }
}

/// The conductivity a scene asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum ConductivitySpec {
    /// K = k I.
    Isotropic(f64),
    /// Constant tensor.
    Tensor(Sym3),
    /// κ_∥ b bᵀ + κ_⊥ (I − b bᵀ), b at `angle_deg` in the x–y plane.
    FieldAligned {
        /// κ_∥.
        kappa_parallel: f64,
        /// κ_⊥.
        kappa_perp: f64,
        /// Degrees from x.
        angle_deg: f64,
    },
    /// b = φ̂ about the z axis, K = 0 on the axis.
    Azimuthal {
        /// κ_∥.
        kappa_parallel: f64,
        /// κ_⊥.
        kappa_perp: f64,
    },
    /// K = η max(T, 0) I.
    PorousMedium {
        /// η.
        eta: f64,
    },
    /// `custom`: K = k(x) I.
    Expression(crate::expr::Expr),
    /// `custom`: K(x) from a matrix of expressions (validated per particle).
    TensorExpression(Vec<Vec<crate::expr::Expr>>),
}

/// Where a scene was read from, so that checks made after parsing (the memory and output
/// estimates of [`crate::plan`]) can name the file and line of the key they refuse.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Origin {
    /// The file name used in messages.
    pub file: String,
    /// Its text.
    pub text: String,
}

/// A validated scene: everything a run needs, defaults filled.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Name for output files.
    pub name: String,
    /// Dimension.
    pub dim: usize,
    /// The preset with its parameters.
    pub problem: Problem,
    /// The particles.
    pub lattice: LatticeSpec,
    /// Kernel.
    pub kernel: KernelName,
    /// h_fact.
    pub hfact: f64,
    /// Operator.
    pub operator: OperatorName,
    /// Path.
    pub path: Path,
    /// Flux-limited explicit stages: no particle leaves its neighbourhood's range.
    pub monotone: bool,
    /// Limiter passes per rate evaluation (monotone only).
    pub limiter_passes: usize,
    /// K.
    pub conductivity: ConductivitySpec,
    /// Pair mean for per-particle isotropic k.
    pub mean: Mean,
    /// Artificial conductivity.
    pub artificial: Option<ArtificialConductivity>,
    /// ρ₀.
    pub rho0: f64,
    /// c_v.
    pub c_v: f64,
    /// Stepper.
    pub stepper: Stepper,
    /// End time.
    pub t_end: f64,
    /// Fraction of the stable step.
    pub safety: f64,
    /// Fixed step or super-step.
    pub dt: Option<f64>,
    /// Output directory.
    pub output_dir: String,
    /// Time between snapshots.
    pub every: f64,
    /// zlib-compress VTK arrays.
    pub compress: bool,
    /// `custom`: particles read from a file instead of a lattice.
    pub particle_file: Option<ParticleFile>,
    /// The file it came from.
    pub origin: Origin,
}

impl Scene {
    /// An error at `section.key` of the scene's file (its line when the key is written).
    pub fn error(&self, section: &str, key: &str, message: impl Into<String>) -> SceneError {
        Reporter {
            file: &self.origin.file,
            source: &self.origin.text,
        }
        .err(section, key, message)
    }
}

/// Particles read from a file: one particle per line, columns x [y [z]] m [T], separated by
/// spaces, tabs or commas; blank lines and lines starting with `#` are skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleFile {
    /// Where it was read from.
    pub path: String,
    /// Positions.
    pub positions: Vec<[f64; 3]>,
    /// Masses.
    pub mass: Vec<f64>,
    /// T, when the file has that column.
    pub temperature: Option<Vec<f64>>,
}

impl ParticleFile {
    /// Reads and validates a particle file (a first row of column names is skipped) for a `dim`-dimensional `domain` (lo, hi per axis).
    pub fn read(
        path: &std::path::Path,
        dim: usize,
        domain: &[[f64; 2]],
    ) -> Result<ParticleFile, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let name = path.display().to_string();
        let (mut positions, mut mass, mut temps) = (Vec::new(), Vec::new(), Vec::new());
        let mut columns = None;
        let mut lines = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|f| !f.is_empty())
                .collect();
            // A first row of names (`x y m T`) is a header.
            if columns.is_none() && fields[0].parse::<f64>().is_err() {
                continue;
            }
            let n = *columns.get_or_insert(fields.len());
            if n != dim + 1 && n != dim + 2 {
                return Err(format!(
                    "{name}:{}: expected {} columns (x{} m [T]), found {n}",
                    i + 1,
                    dim + 1,
                    [" y", " y z"][..dim - 1].concat()
                ));
            }
            if fields.len() != n {
                return Err(format!("{name}:{}: {} columns where the file's first row has {n} (truncated or malformed line)", i + 1, fields.len()));
            }
            let mut v = Vec::with_capacity(n);
            for f in &fields {
                let x: f64 = f
                    .parse()
                    .map_err(|_| format!("{name}:{}: `{f}` is not a number", i + 1))?;
                if !x.is_finite() {
                    return Err(format!("{name}:{}: `{f}` is not finite", i + 1));
                }
                v.push(x);
            }
            let mut p = [0.0; 3];
            for k in 0..dim {
                let [lo, hi] = domain[k];
                if v[k] < lo || v[k] >= hi {
                    return Err(format!(
                        "{name}:{}: coordinate {k} = {} is outside the box [{lo}, {hi})",
                        i + 1,
                        v[k]
                    ));
                }
                p[k] = v[k];
            }
            if v[dim] <= 0.0 {
                return Err(format!(
                    "{name}:{}: mass {} must be positive",
                    i + 1,
                    v[dim]
                ));
            }
            positions.push(p);
            mass.push(v[dim]);
            if n == dim + 2 {
                temps.push(v[dim + 1]);
            }
            lines.push(i + 1);
        }
        if positions.is_empty() {
            return Err(format!("{name}: no particles"));
        }
        let mut order: Vec<usize> = (0..positions.len()).collect();
        order.sort_by(|&a, &b| positions[a].partial_cmp(&positions[b]).expect("finite"));
        for w in order.windows(2) {
            if positions[w[0]] == positions[w[1]] {
                return Err(format!(
                    "{name}: lines {} and {} have the same position {:?}",
                    lines[w[0]],
                    lines[w[1]],
                    &positions[w[0]][..dim]
                ));
            }
        }
        let temperature = (!temps.is_empty()).then_some(temps);
        Ok(ParticleFile {
            path: name,
            positions,
            mass,
            temperature,
        })
    }
}

/// Finds the 1-based line of `key` inside `[section]` (top level when `section` is empty).
pub fn line_of(source: &str, section: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in source.lines().enumerate() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix('[') {
            // `[section]   # comment` is valid TOML: the name ends at the first `]`.
            current = rest.split(']').next().unwrap_or("").trim().to_string();
            if key.is_empty() && current == section {
                return Some(i + 1);
            }
            continue;
        }
        if current == section && !key.is_empty() {
            if let Some(rest) = t.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

/// The `[section]` in force at 1-based line `line` (empty at the top level).
fn section_at(source: &str, line: usize) -> String {
    let mut current = String::new();
    for t in source.lines().take(line).map(str::trim) {
        if let Some(rest) = t.strip_prefix('[') {
            current = rest.split(']').next().unwrap_or("").trim().to_string();
        }
    }
    current
}

/// Builds errors that point into one file.
pub(crate) struct Reporter<'a> {
    pub file: &'a str,
    pub source: &'a str,
}

impl Reporter<'_> {
    pub(crate) fn err(&self, section: &str, key: &str, message: impl Into<String>) -> SceneError {
        let line = line_of(self.source, section, key).or_else(|| line_of(self.source, section, ""));
        SceneError {
            file: self.file.to_string(),
            line,
            key: if section.is_empty() {
                key.to_string()
            } else {
                format!("{section}.{key}")
            },
            message: message.into(),
        }
    }
}

/// Parses and validates a scene from its text; `file` names it in errors.
pub fn parse(file: &str, source: &str) -> Result<Scene, SceneError> {
    let raw: SceneFile = toml::from_str(source).map_err(|e| {
        let offset = e.span().map(|s| s.start.min(source.len()));
        let line = offset.map(|o| source[..o].matches('\n').count() + 1);
        let msg = e.message().replace('\n', " ");
        // Name the key as `section.key`: an unknown field is quoted in the message; for a
        // wrong type the span points into the value, whose line starts with the key.
        let quoted = msg
            .split('`')
            .nth(1)
            .filter(|_| msg.contains("unknown field") || msg.contains("missing field"));
        let key_on_line = line.and_then(|l| {
            let text = source.lines().nth(l - 1)?;
            let (k, _) = text.split_once('=')?;
            let k = k.trim();
            (!k.is_empty() && !k.starts_with('[')).then(|| k.to_string())
        });
        let key = match (quoted, key_on_line) {
            (Some(q), _) => Some(q.to_string()),
            (None, k) => k,
        };
        let section = line.map(|l| section_at(source, l)).unwrap_or_default();
        let key = match key {
            Some(k) if !section.is_empty() && !msg.contains("missing field") => {
                format!("{section}.{k}")
            }
            Some(k) => k,
            None => "(syntax)".to_string(),
        };
        SceneError {
            file: file.to_string(),
            line,
            key,
            message: msg,
        }
    })?;
    resolve(&raw, &Reporter { file, source })
}

/// Reads and validates a scene file.
pub fn load(path: &std::path::Path) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let source = std::fs::read_to_string(path).map_err(|e| SceneError {
        file: file.clone(),
        line: None,
        key: "(file)".into(),
        message: format!("cannot read: {e}"),
    })?;
    parse(&file, &source)
}

fn positive(r: &Reporter, section: &str, key: &str, v: f64) -> Result<f64, SceneError> {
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

fn non_negative(r: &Reporter, section: &str, key: &str, v: f64) -> Result<f64, SceneError> {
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
) -> Result<T, SceneError> {
    v.parse::<T>().map_err(|e| r.err(section, key, e))
}

fn resolve(raw: &SceneFile, r: &Reporter) -> Result<Scene, SceneError> {
    let dim = raw.dim;
    if !(1..=3).contains(&dim) {
        return Err(r.err("", "dim", format!("must be 1, 2 or 3, got {dim}")));
    }
    let preset =
        presets::Preset::for_problem(&raw.problem, dim).map_err(|m| r.err("", "problem", m))?;
    if raw.name.trim().is_empty() || raw.name.contains(['/', '\\']) {
        return Err(r.err("", "name", "must be a non-empty file-name-safe string"));
    }

    // Particles.
    let p = &raw.particles;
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
            for (k, [lo, hi]) in b.iter().enumerate() {
                if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                    return Err(r.err(
                        "particles",
                        "box",
                        format!("axis {k}: need lo < hi, got [{lo}, {hi}]"),
                    ));
                }
            }
            b.clone()
        }
        None => preset.domain(dim),
    };
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for k in 0..dim {
        lo[k] = domain[k][0];
        hi[k] = domain[k][1];
    }
    let rho0 = positive(r, "physics", "rho0", raw.physics.rho0.unwrap_or(1.0))?;
    let c_v = positive(r, "physics", "c_v", raw.physics.c_v.unwrap_or(1.0))?;
    let lattice_spec = LatticeSpec {
        lattice,
        n: n as usize,
        lo,
        hi,
        jitter,
        seed: p.seed.unwrap_or(1),
        rho0,
    };

    // Kernel and operator.
    let kernel: KernelName = match &raw.kernel.name {
        Some(s) => parse_name(r, "kernel", "name", s)?,
        None => KernelName::M4,
    };
    let hfact = positive(r, "kernel", "hfact", raw.kernel.hfact.unwrap_or(1.2))?;
    let operator: OperatorName = match &raw.operator.name {
        Some(s) => parse_name(r, "operator", "name", s)?,
        None => OperatorName::TwoFirstDerivatives,
    };
    let path: Path = match &raw.operator.path {
        Some(s) => parse_name(r, "operator", "path", s)?,
        None => Path::Fast,
    };

    // Conductivity.
    let c = &raw.conductivity;
    if dim == 1 && c.angle_deg.is_some() {
        return Err(r.err(
            "conductivity",
            "angle_deg",
            "has no meaning in 1D (the field direction is x)",
        ));
    }
    let conductivity = if let Some(m) = &c.tensor {
        let t = validated(m, dim, "K").map_err(|e| {
            let msg = match e {
                crate::Error::Conductivity(m) => m,
                other => other.to_string(),
            };
            r.err("conductivity", "tensor", msg)
        })?;
        ConductivitySpec::Tensor(t)
    } else if let Some(k) = c.k {
        ConductivitySpec::Isotropic(non_negative(r, "conductivity", "k", k)?)
    } else {
        preset.conductivity(c, r)?
    };
    if let Some(eta) = c.eta {
        non_negative(r, "conductivity", "eta", eta)?;
    }
    let mean = match c.mean.as_deref() {
        None | Some("harmonic") => Mean::Harmonic,
        Some("arithmetic") => Mean::Arithmetic,
        Some(o) => {
            return Err(r.err(
                "conductivity",
                "mean",
                format!("unknown mean `{o}`; expected harmonic or arithmetic"),
            ))
        }
    };
    let mean = if matches!(conductivity, ConductivitySpec::PorousMedium { .. }) && c.mean.is_none()
    {
        Mean::Arithmetic // the harmonic mean freezes a porous-medium front (SPEC §6.6)
    } else {
        mean
    };
    let isotropic = match &conductivity {
        ConductivitySpec::Isotropic(_)
        | ConductivitySpec::PorousMedium { .. }
        | ConductivitySpec::Expression(_) => true,
        ConductivitySpec::TensorExpression(_) => false,
        ConductivitySpec::Tensor(t) => {
            let d = t[0];
            t[3] == 0.0 && t[4] == 0.0 && t[5] == 0.0 && (0..dim).all(|i| t[i] == d)
        }
        ConductivitySpec::FieldAligned {
            kappa_parallel,
            kappa_perp,
            ..
        }
        | ConductivitySpec::Azimuthal {
            kappa_parallel,
            kappa_perp,
        } => kappa_parallel == kappa_perp || dim == 1,
    };
    if operator == OperatorName::Brookshaw && !isotropic {
        return Err(r.err(
            "operator",
            "name",
            "brookshaw is isotropic only but this scene's K is anisotropic; use two_first_derivatives, espanol_revenga or direct_second_derivative",
        ));
    }
    let artificial = match c.artificial_conductivity {
        Some(a) => Some(ArtificialConductivity {
            alpha: non_negative(r, "conductivity", "artificial_conductivity", a.alpha)?,
            v_sig: non_negative(r, "conductivity", "artificial_conductivity", a.v_sig)?,
        }),
        None => None,
    };

    // Initial field.
    let problem = preset.problem(&raw.initial, &conductivity, dim, r)?;
    let particle_file = match &p.file {
        None => None,
        Some(_) if preset != presets::Preset::Custom => {
            return Err(r.err(
                "particles",
                "file",
                "particle files are for `custom` scenes",
            ));
        }
        Some(f) => {
            if p.domain.is_none() {
                return Err(r.err(
                    "particles",
                    "box",
                    "a particle file needs the box it lives in",
                ));
            }
            let base = std::path::Path::new(r.file)
                .parent()
                .unwrap_or(std::path::Path::new("."));
            Some(
                ParticleFile::read(&base.join(f), dim, &domain)
                    .map_err(|m| r.err("particles", "file", m))?,
            )
        }
    };
    if let Problem::Custom { initial, .. } = &problem {
        let from_file = particle_file
            .as_ref()
            .is_some_and(|f| f.temperature.is_some());
        if initial.is_none() && !from_file {
            return Err(r.err("initial", "expression", "a custom scene needs an initial field: `expression`, or a T column in the particle file"));
        }
        if raw.time.t_end.is_none() {
            return Err(r.err("time", "t_end", "a custom scene needs t_end"));
        }
    }

    // Time.
    let t = &raw.time;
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
        return Err(r.err("time", "solver", "applies to the implicit stepper only"));
    }
    if t.theta.is_some() && !matches!(stepper, Stepper::Implicit { .. }) {
        return Err(r.err("time", "theta", "applies to the implicit stepper only"));
    }
    if t.integrator.is_some() && !matches!(stepper, Stepper::Explicit(_)) {
        return Err(r.err("time", "integrator", "applies to the explicit stepper only"));
    }
    let monotone = raw.operator.monotone.unwrap_or(false);
    let max = crate::operator::MAX_LIMITER_PASSES;
    let limiter_passes = match raw.operator.limiter_passes {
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
    if monotone {
        let refuse = |why: String| Err(r.err("operator", "monotone", why));
        if !crate::operator::has_monotone_form(operator) {
            return refuse(format!(
                "{operator} has no monotone form; use two_first_derivatives (brookshaw, for isotropic K, is monotone for dt ≤ 1/max|A_aa|, about 0.6–0.7 of its stable step)"
            ));
        }
        if artificial.is_some() {
            return refuse("does not combine with conductivity.artificial_conductivity (the limiter bounds 2FD's pair fluxes only)".into());
        }
        match stepper {
            Stepper::Explicit(_) => {}
            Stepper::Rkl2 => return refuse("needs the explicit stepper (euler or rk2): RKL2's stages are not convex combinations of forward-Euler steps, so no per-stage limit bounds them".into()),
            Stepper::Implicit { .. } => return refuse("needs the explicit stepper (euler or rk2): the implicit solve of 2FD has no maximum principle, and the limiter acts on explicit stages".into()),
        }
    }
    let t_end = positive(r, "time", "t_end", t.t_end.unwrap_or(preset.t_end(dim)))?;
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
    Ok(Scene {
        name: raw.name.clone(),
        dim,
        problem,
        lattice: lattice_spec,
        kernel,
        hfact,
        operator,
        path,
        monotone,
        limiter_passes,
        conductivity,
        mean,
        artificial,
        rho0,
        c_v,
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
