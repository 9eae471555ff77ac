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
    /// sine | slab | gaussian_pulse | ring | loops | barenblatt | radiation_diffusion |
    /// radiation_front | dust_diffusion | custom.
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
    // Rows of any length, checked in `resolve`: a fixed [f64; 2] silently dropped a third
    // number.
    pub domain: Option<Vec<Vec<f64>>>,
    /// `custom` only: a particle file (columns x [y [z]] m [T]), relative to the scene file.
    pub file: Option<String>,
}

/// `[physics]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsSection {
    /// Target density.
    pub rho0: Option<f64>,
    /// u = c_v T (heat only).
    pub c_v: Option<f64>,
    /// heat | radiation | dust (the radiation_* and dust_diffusion problems imply theirs).
    pub model: Option<String>,
    /// Radiation: the speed of light in the scene's units (required).
    pub c: Option<f64>,
    /// Radiation: κ₀ of κ = κ₀ ρ^a T_r^b.
    pub kappa: Option<f64>,
    /// Radiation: a, the opacity's exponent of ρ.
    pub kappa_rho_exponent: Option<f64>,
    /// Radiation: b, the opacity's exponent of T_r = (E/a_rad)^¼.
    pub kappa_t_exponent: Option<f64>,
    /// Radiation: a_rad in E = a_rad T_r⁴.
    pub a_rad: Option<f64>,
    /// Radiation: levermore_pomraning | none (λ = 1/3).
    pub limiter: Option<String>,
    /// Dust: the gas sound speed c_s.
    pub c_s: Option<f64>,
    /// Dust: a constant stopping time t_s.
    pub stopping_time: Option<f64>,
    /// Dust: intrinsic grain density (Epstein t_s = ρ_grain s_grain/(ρ c_s)).
    pub grain_density: Option<f64>,
    /// Dust: grain size (Epstein).
    pub grain_size: Option<f64>,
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
    /// β of the limiter's damping of grid-scale extrema (with monotone; 0 turns it off).
    pub checkerboard_damping: Option<f64>,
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

impl ConductivitySection {
    /// The first key written in this section, if any.
    pub fn given_key(&self) -> Option<&'static str> {
        [
            ("k", self.k.is_some()),
            ("k_expression", self.k_expression.is_some()),
            ("tensor_expression", self.tensor_expression.is_some()),
            ("kappa_parallel", self.kappa_parallel.is_some()),
            ("kappa_perp", self.kappa_perp.is_some()),
            ("angle_deg", self.angle_deg.is_some()),
            ("tensor", self.tensor.is_some()),
            ("eta", self.eta.is_some()),
            ("mean", self.mean.is_some()),
            (
                "artificial_conductivity",
                self.artificial_conductivity.is_some(),
            ),
        ]
        .into_iter()
        .find_map(|(k, given)| given.then_some(k))
    }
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
    /// plane | product (sine, radiation_diffusion), or pulse (radiation_diffusion).
    pub form: Option<String>,
    /// Width σ (gaussian_pulse, loops).
    pub sigma: Option<f64>,
    /// Ring radius r₀ (loops).
    pub r0: Option<f64>,
    /// Barenblatt A.
    pub a: Option<f64>,
    /// dust_diffusion: the peak dust fraction at t = 0, in (0, 1].
    pub epsilon0: Option<f64>,
    /// radiation_front: E inside the hot region.
    pub hot: Option<f64>,
    /// radiation_front: E of the cold medium.
    pub cold: Option<f64>,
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
    /// euler | rk2 | ssprk42.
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
