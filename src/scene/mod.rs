//! Scenes: the TOML contract ([`file`]), the problem presets that fill its defaults
//! ([`presets`]), `resolve.rs`, which turns a file into a validated [`Scene`] section by
//! section or one clear [`SceneError`] naming the file, line, key and what is allowed
//! (`locate.rs` finds the line), the problem a scene names with its parameters
//! ([`problem_spec`]), particle files ([`particle_file`]), and the commented scene
//! `sphdiff new` prints ([`template`]), which is derived from these same defaults.

mod conductivity_section;
pub mod file;
mod locate;
mod model;
pub mod particle_file;
pub mod presets;
pub mod problem_spec;
mod resolve;
mod scales;
pub mod template;

use crate::conductivity::{Mean, Sym3};
use crate::kernel::KernelName;
use crate::operator::{ArtificialConductivity, OperatorName};
use crate::particles::LatticeSpec;
use crate::step::explicit::Integrator;
use crate::CodePath;
use file::SceneFile;
pub use locate::line_of;
pub(crate) use locate::Reporter;
pub use particle_file::ParticleFile;
pub use problem_spec::{direction, dust_barenblatt, ProblemSpec};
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
    /// Explicit Euler, RK2 or SSPRK(4,2) at the operator's stable step.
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

    /// The stable dt |λ| its explicit step is counted against: the explicit integrator's
    /// ([`Integrator::stability_interval`]: 2, or 6 for SSPRK(4,2)); 2, forward Euler's, for
    /// RKL2 (whose stages are counted in forward-Euler steps) and the implicit stepper (whose
    /// dt is compared with it).
    pub fn stability_interval(&self) -> f64 {
        match self {
            Stepper::Explicit(i) => i.stability_interval(),
            Stepper::Rkl2 | Stepper::Implicit { .. } => 2.0,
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

/// What `check` prints: the K the scene sets, in its own words.
impl std::fmt::Display for ConductivitySpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConductivitySpec::Isotropic(k) => write!(f, "K = {k} I"),
            ConductivitySpec::Tensor(t) => write!(
                f,
                "constant tensor K = [[{}, {}, {}], [{}, {}, {}], [{}, {}, {}]]",
                t[0], t[3], t[4], t[3], t[1], t[5], t[4], t[5], t[2]
            ),
            ConductivitySpec::FieldAligned {
                kappa_parallel,
                kappa_perp,
                angle_deg,
            } => write!(
                f,
                "field-aligned K = κ_∥ b bᵀ + κ_⊥ (I − b bᵀ), κ_∥ = {kappa_parallel}, κ_⊥ = {kappa_perp}, b at {angle_deg}° from x"
            ),
            ConductivitySpec::Azimuthal {
                kappa_parallel,
                kappa_perp,
            } => write!(
                f,
                "azimuthal K (b = φ̂ about the z axis), κ_∥ = {kappa_parallel}, κ_⊥ = {kappa_perp}"
            ),
            ConductivitySpec::PorousMedium { eta } => write!(f, "K = η max(T, 0) I, η = {eta}"),
            ConductivitySpec::Expression(e) => write!(f, "K = k(x) I, k = {e}"),
            ConductivitySpec::TensorExpression(rows) => {
                let rows: Vec<String> = rows
                    .iter()
                    .map(|r| {
                        let cells: Vec<String> = r.iter().map(|e| format!("{e}")).collect();
                        format!("[{}]", cells.join(", "))
                    })
                    .collect();
                write!(f, "K(x) = [{}]", rows.join(", "))
            }
        }
    }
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
    pub problem: ProblemSpec,
    /// The particles.
    pub lattice: LatticeSpec,
    /// Kernel.
    pub kernel: KernelName,
    /// h_fact.
    pub hfact: f64,
    /// Operator.
    pub operator: OperatorName,
    /// CodePath.
    pub path: CodePath,
    /// Flux-limited explicit stages: no particle leaves its neighbourhood's range.
    pub monotone: bool,
    /// Limiter passes per rate evaluation (monotone only).
    pub limiter_passes: usize,
    /// β of the limiter's damping of grid-scale extrema, 2FD's checkerboard mode (monotone
    /// only; 0 is off): `operator/monotone/damping.rs`.
    pub checkerboard_damping: f64,
    /// Whether unlimited rate evaluations stream over stored pair data
    /// ([`crate::operator::cached`]); `auto` decides in [`crate::plan::admit`].
    pub cache: crate::operator::CacheMode,
    /// K.
    pub conductivity: ConductivitySpec,
    /// Pair mean for per-particle isotropic k.
    pub mean: Mean,
    /// Artificial conductivity.
    pub artificial: Option<ArtificialConductivity>,
    /// ρ₀.
    pub rho0: f64,
    /// c_v (heat; the other models derive theirs per particle).
    pub c_v: f64,
    /// What the scene models: heat, radiation or dust.
    pub model: crate::physics::Model,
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
    /// ρ c_v of the field the exact solutions describe: ρ₀ c_v for heat, 1 for radiation and
    /// dust (ρ_a c_v,a = 1 for E; ε diffuses with η = t_s c_s² at constant ρ).
    pub fn exact_rho_cv(&self) -> f64 {
        match self.model {
            crate::physics::Model::Heat => self.rho0 * self.c_v,
            _ => 1.0,
        }
    }

    /// Whether K changes with the field: K(T), or a radiation or dust model.
    pub fn field_dependent_k(&self) -> bool {
        matches!(self.conductivity, ConductivitySpec::PorousMedium { .. })
            || self.model != crate::physics::Model::Heat
    }

    /// An error at `section.key` of the scene's file (its line when the key is written).
    pub fn error(&self, section: &str, key: &str, message: impl Into<String>) -> SceneError {
        Reporter {
            file: &self.origin.file,
            source: &self.origin.text,
        }
        .err(section, key, message)
    }
}

/// Parses and validates a scene from its text; `file` names it in errors.
pub fn parse(file: &str, source: &str) -> Result<Scene, SceneError> {
    let raw: SceneFile =
        toml::from_str(source).map_err(|e| locate::toml_error(file, source, &e))?;
    resolve::resolve(&raw, &Reporter { file, source })
}

/// Reads and validates a scene file.
pub fn load(path: &std::path::Path) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| SceneError {
        file: file.clone(),
        line: None,
        key: "(file)".into(),
        message: format!("cannot read: {e}"),
    })?;
    let source = String::from_utf8(bytes).map_err(|e| {
        let (line, column) = utf8_place(e.as_bytes(), e.utf8_error().valid_up_to());
        SceneError {
            file: file.clone(),
            line: Some(line),
            key: "(file)".into(),
            message: format!("is not UTF-8 text: byte {column} of this line is not valid UTF-8 (save the scene as UTF-8)"),
        }
    })?;
    parse(&file, &source)
}

/// The 1-based line and byte-in-line of byte `at` of `bytes`: where the first invalid UTF-8
/// sequence of a scene starts, for its error.
pub(crate) fn utf8_place(bytes: &[u8], at: usize) -> (usize, usize) {
    let before = &bytes[..at];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    (line, at - start + 1)
}
