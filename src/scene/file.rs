//! The TOML scene contract, exactly as a user writes it. Every key is optional
//! except `name`, `dim` and `problem`: the problem preset fills what is missing.
//! Unknown keys are refused (`deny_unknown_fields`), so a typo never silently does nothing.

use serde::Deserialize;

/// A scene file as parsed.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Used for output file names.
    pub name: String,
    /// 1, 2 or 3.
    pub dim: usize,
    /// sine | slab | gaussian_pulse | ring | loops | barenblatt | custom.
    pub problem: String,
    /// `[particles]`.
    #[serde(default)]
    pub particles: ParticlesSection,
    /// `[physics]`.
    #[serde(default)]
    pub physics: PhysicsSection,
    /// `[kernel]`.
    #[serde(default)]
    pub kernel: KernelSection,
    /// `[operator]`.
    #[serde(default)]
    pub operator: OperatorSection,
    /// `[conductivity]`.
    #[serde(default)]
    pub conductivity: ConductivitySection,
    /// `[initial]`.
    #[serde(default)]
    pub initial: InitialSection,
    /// `[time]`.
    #[serde(default)]
    pub time: TimeSection,
    /// `[output]`.
    #[serde(default)]
    pub output: OutputSection,
}

/// `[particles]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSection {
    /// line | square | hexagonal | cubic | close_packed.
    pub lattice: Option<String>,
    /// Particles along the first axis.
    pub n: Option<i64>,
    /// Fraction of the spacing.
    pub jitter: Option<f64>,
    /// PRNG seed.
    pub seed: Option<u64>,
    /// `[[lo, hi], …]` per axis.
    #[serde(rename = "box")]
    pub domain: Option<Vec<[f64; 2]>>,
    /// `custom` only: a particle file (columns x [y [z]] m [T]), relative to the scene file.
    pub file: Option<String>,
}

/// `[physics]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSection {
    /// Target density.
    pub rho0: Option<f64>,
    /// u = c_v T.
    pub c_v: Option<f64>,
}

/// `[kernel]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KernelSection {
    /// Kernel name.
    pub name: Option<String>,
    /// h = hfact (m/ρ)^(1/ν).
    pub hfact: Option<f64>,
}

/// `[operator]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSection {
    /// Operator name.
    pub name: Option<String>,
    /// fast | reference.
    pub path: Option<String>,
    /// Flux-limited (monotone) explicit stages.
    pub monotone: Option<bool>,
    /// Limiter passes per rate evaluation (with monotone).
    pub limiter_passes: Option<i64>,
    /// auto | on | off: store the pair data that the fixed particles never change.
    pub cache: Option<String>,
}

/// Artificial conductivity parameters.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArtificialSection {
    /// α.
    pub alpha: f64,
    /// Constant signal speed.
    pub v_sig: f64,
}

/// `[conductivity]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConductivitySection {
    /// Isotropic k (K = k I).
    pub k: Option<f64>,
    /// `custom`: isotropic k(x, y, z, r) as an expression.
    pub k_expression: Option<String>,
    /// `custom`: K(x, y, z, r) as a ν×ν matrix of expressions.
    pub tensor_expression: Option<Vec<Vec<String>>>,
    /// κ_∥ of a field-aligned K.
    pub kappa_parallel: Option<f64>,
    /// κ_⊥.
    pub kappa_perp: Option<f64>,
    /// Field direction in the x–y plane, degrees from x.
    pub angle_deg: Option<f64>,
    /// A general constant K.
    pub tensor: Option<Vec<Vec<f64>>>,
    /// η of K = η T (barenblatt).
    pub eta: Option<f64>,
    /// Pair mean of a per-particle isotropic k: harmonic | arithmetic.
    pub mean: Option<String>,
    /// Off unless given.
    pub artificial_conductivity: Option<ArtificialSection>,
}

/// `[initial]`: preset parameters.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Mean (sine) or background (gaussian_pulse).
    pub mean: Option<f64>,
    /// Amplitude.
    pub amplitude: Option<f64>,
    /// Whole waves per box length along each axis (sine).
    pub wave: Option<Vec<i64>>,
    /// plane | product (sine).
    pub form: Option<String>,
    /// Width σ (gaussian_pulse, loops).
    pub sigma: Option<f64>,
    /// Ring radius r₀ (loops).
    pub r0: Option<f64>,
    /// Barenblatt A.
    pub a: Option<f64>,
    /// Barenblatt B (the time shift s(0)).
    pub b: Option<f64>,
    /// `custom`: T(x, y, z, r) at t = 0.
    pub expression: Option<String>,
    /// `custom`: the exact solution T(x, y, z, r, t), if known (errors are then reported).
    pub exact: Option<String>,
}

/// `[time]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// explicit | rkl2 | implicit.
    pub stepper: Option<String>,
    /// euler | rk2.
    pub integrator: Option<String>,
    /// End time.
    pub t_end: Option<f64>,
    /// Fraction of the stable step.
    pub safety: Option<f64>,
    /// Fixed step (explicit), super-step (rkl2).
    pub dt: Option<f64>,
    /// θ of the implicit θ-method.
    pub theta: Option<f64>,
    /// Linear solver of the implicit stepper: auto | cholesky | lu | cg | minres | amg |
    /// bicgstab.
    pub solver: Option<String>,
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Output directory.
    pub dir: Option<String>,
    /// Simulated time between snapshots.
    pub every: Option<f64>,
    /// Compress VTK arrays with zlib.
    pub compress: Option<bool>,
}
