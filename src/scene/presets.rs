//! Problem presets (docs/theory.md §6): each sets the default box, lattice, resolution, conductivity,
//! end time and initial field, and knows its exact solution.
//!
//! | preset | dims | box | K | t_end |
//! |---|---|---|---|---|
//! | sine | 1–3 | [0, 1]^ν | k = 1 (or any K) | 0.01 |
//! | slab | 1–3 | x ∈ [−1, 1], others [−0.25, 0.25] | κ b bᵀ, κ = 0.01, b at angle_deg | 10 |
//! | gaussian_pulse | 1–3 | [−1, 1]^ν | κ b bᵀ, κ = 0.01 | 1 |
//! | ring | 2–3 | [−1, 1]² (3D: extruded along z over [−0.25, 0.25]) | κ_∥ φ̂φ̂ᵀ, κ_∥ = 0.01, κ_⊥ = 0 | 200 |
//! | loops | 2 | [−1, 1]² | κ_∥ φ̂φ̂ᵀ, κ_∥ = 1, κ_⊥ = 0 | 1 |
//! | barenblatt | 1–3 | [−1, 1]^ν | η T, η = 1 | front from 0.3 to 0.8 |
//! | radiation_diffusion | 1–3 | [0, 1]^ν | radiation, c = given, κ = 100 | 3 |
//! | radiation_front | 1–3 | [−1, 1]^ν | radiation, c = given, κ = 1 | 0.5 |
//! | dust_diffusion | 1–3 | [−1, 1]^ν | dust, ε t_s, t_s = c_s = 1 | front from 0.3 to 0.8 |

use super::file::{ConductivitySection, InitialSection};
use super::{ConductivitySpec, ProblemSpec, Reporter, SceneError};
use crate::particles::Lattice;

/// The presets a scene can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// Sine mode.
    Sine,
    /// AthenaPK angled step.
    Slab,
    /// Gaussian pulse along the field.
    GaussianPulse,
    /// Parrish & Stone ring.
    Ring,
    /// Perpendicular-leak loops.
    Loops,
    /// Porous-medium Barenblatt solution.
    Barenblatt,
    /// Radiation in the optically thick limit: a sine mode or a Gaussian pulse.
    RadiationDiffusion,
    /// A hot region radiating into an optically thin medium.
    RadiationFront,
    /// The self-similar spreading of a dust fraction (porous medium, m = 2).
    DustDiffusion,
    /// Initial field, K and (optionally) the exact solution from expressions or a file.
    Custom,
}

/// Every preset name, for messages.
pub const NAMES: &str = "sine, slab, gaussian_pulse, ring, loops, barenblatt, radiation_diffusion, radiation_front, dust_diffusion, custom";

impl Preset {
    /// The preset for `name` in `dim` dimensions, or why not.
    pub fn for_problem(name: &str, dim: usize) -> Result<Preset, String> {
        if !(1..=3).contains(&dim) {
            return Err(format!("dim must be 1, 2 or 3, got {dim}"));
        }
        let p = match name {
            "sine" => Preset::Sine,
            "slab" => Preset::Slab,
            "gaussian_pulse" => Preset::GaussianPulse,
            "ring" => Preset::Ring,
            "loops" => Preset::Loops,
            "barenblatt" => Preset::Barenblatt,
            "radiation_diffusion" => Preset::RadiationDiffusion,
            "radiation_front" => Preset::RadiationFront,
            "dust_diffusion" => Preset::DustDiffusion,
            "custom" => Preset::Custom,
            _ => return Err(format!("unknown problem `{name}`; expected one of {NAMES}")),
        };
        // The ring extrudes along z (b = φ̂ has no z part, the exact solution none either); the
        // loops' κ_⊥,eff is measured from a 2D second moment.
        let dims_ok = match p {
            Preset::Ring => dim >= 2,
            Preset::Loops => dim == 2,
            _ => true,
        };
        if !dims_ok {
            let (dims, set) = if p == Preset::Ring {
                ("2D or 3D", "2 or 3")
            } else {
                ("2D", "2")
            };
            return Err(format!(
                "`{name}` is a {dims} problem (the field loops in the x–y plane); set dim = {set}"
            ));
        }
        Ok(p)
    }

    /// The preset's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::Sine => "sine",
            Preset::Slab => "slab",
            Preset::GaussianPulse => "gaussian_pulse",
            Preset::Ring => "ring",
            Preset::Loops => "loops",
            Preset::Barenblatt => "barenblatt",
            Preset::RadiationDiffusion => "radiation_diffusion",
            Preset::RadiationFront => "radiation_front",
            Preset::DustDiffusion => "dust_diffusion",
            Preset::Custom => "custom",
        }
    }

    /// Default lattice.
    pub fn lattice(self, dim: usize) -> Lattice {
        [Lattice::Line, Lattice::Square, Lattice::Cubic][dim - 1]
    }

    /// Default particles along x.
    pub fn n(self, dim: usize) -> usize {
        match (self, dim) {
            (_, 1) => 128,
            (Preset::Slab, 3) => 48,
            (Preset::Ring, 3) => 32,
            (_, 3) => 24,
            _ => 64,
        }
    }

    /// Default box.
    pub fn domain(self, dim: usize) -> Vec<[f64; 2]> {
        match self {
            Preset::Sine | Preset::RadiationDiffusion => vec![[0.0, 1.0]; dim],
            Preset::Slab => {
                let mut b = vec![[-0.25, 0.25]; dim];
                b[0] = [-1.0, 1.0];
                b
            }
            // A quarter of the width along z: n/4 layers, at least the 4.8 spacings that a
            // periodic axis needs at h_fact 1.2 for n ≥ 20.
            Preset::Ring if dim == 3 => vec![[-1.0, 1.0], [-1.0, 1.0], [-0.25, 0.25]],
            _ => vec![[-1.0, 1.0]; dim],
        }
    }

    /// Default end time.
    pub fn t_end(self, dim: usize) -> f64 {
        match self {
            Preset::Sine => 0.01,
            Preset::Slab => 10.0,
            Preset::GaussianPulse | Preset::Loops => 1.0,
            Preset::Ring => 200.0,
            Preset::Custom => 1.0,
            Preset::RadiationDiffusion => 3.0,
            Preset::RadiationFront => 0.5,
            // The front's travel depends on ε₀: resolve.rs takes it from the problem.
            Preset::DustDiffusion => 1.0,
            Preset::Barenblatt => {
                let nu = dim as f64;
                (0.8f64.powf(nu + 2.0) - 0.3f64.powf(nu + 2.0)) / (2.0 * (nu + 2.0))
            }
        }
    }

    /// The conductivity when the scene gives neither `k` nor `tensor`.
    pub(crate) fn conductivity(
        self,
        c: &ConductivitySection,
        dim: usize,
        r: &Reporter,
    ) -> Result<ConductivitySpec, SceneError> {
        let nonneg = |key: &str, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(r.err(
                    "conductivity",
                    key,
                    format!("must be finite and ≥ 0, got {v}"),
                ))
            }
        };
        if self == Preset::Custom {
            if let Some(e) = &c.k_expression {
                let expr = crate::expr::Expr::parse_in(e, false, dim)
                    .map_err(|err| r.err("conductivity", "k_expression", err.to_string()))?;
                return Ok(ConductivitySpec::Expression(expr));
            }
            if let Some(rows) = &c.tensor_expression {
                // The shape is the scene's, not a particle's: said here, with the key, where
                // it was found at the first particle evaluated.
                if rows.len() != dim || rows.iter().any(|row| row.len() != dim) {
                    let shape = rows
                        .iter()
                        .map(|row| row.len().to_string())
                        .collect::<Vec<_>>();
                    return Err(r.err(
                        "conductivity",
                        "tensor_expression",
                        format!(
                            "expected a {dim}×{dim} matrix of expressions (one row per axis), got {} row(s) of [{}] entries",
                            rows.len(),
                            shape.join(", ")
                        ),
                    ));
                }
                let mut parsed = Vec::new();
                for row in rows {
                    let mut out = Vec::new();
                    for e in row {
                        out.push(crate::expr::Expr::parse_in(e, false, dim).map_err(|err| {
                            r.err("conductivity", "tensor_expression", format!("`{e}`: {err}"))
                        })?);
                    }
                    parsed.push(out);
                }
                return Ok(ConductivitySpec::TensorExpression(parsed));
            }
            if c.kappa_parallel.is_none() {
                return Ok(ConductivitySpec::Isotropic(1.0));
            }
        } else if c.k_expression.is_some() || c.tensor_expression.is_some() {
            let key = if c.k_expression.is_some() {
                "k_expression"
            } else {
                "tensor_expression"
            };
            return Err(r.err(
                "conductivity",
                key,
                "expressions are for `custom` scenes; presets define their own K",
            ));
        }
        let (kpar_default, kperp_default) = match self {
            // The models' K comes from [physics]; resolve.rs never asks these for one.
            Preset::Sine
            | Preset::Custom
            | Preset::RadiationDiffusion
            | Preset::RadiationFront
            | Preset::DustDiffusion => (1.0, 1.0),
            Preset::Slab | Preset::GaussianPulse | Preset::Ring => (0.01, 0.0),
            Preset::Loops => (1.0, 0.0),
            Preset::Barenblatt => {
                let eta = nonneg("eta", c.eta.unwrap_or(1.0))?;
                return Ok(ConductivitySpec::PorousMedium { eta });
            }
        };
        let kappa_parallel = nonneg("kappa_parallel", c.kappa_parallel.unwrap_or(kpar_default))?;
        let kappa_perp = nonneg("kappa_perp", c.kappa_perp.unwrap_or(kperp_default))?;
        if matches!(self, Preset::Ring | Preset::Loops) {
            if c.angle_deg.is_some() {
                return Err(r.err(
                    "conductivity",
                    "angle_deg",
                    "the ring and loops follow b = φ̂; no angle applies",
                ));
            }
            return Ok(ConductivitySpec::Azimuthal {
                kappa_parallel,
                kappa_perp,
            });
        }
        let angle_deg = c.angle_deg.unwrap_or(0.0);
        if !angle_deg.is_finite() {
            return Err(r.err("conductivity", "angle_deg", "must be finite"));
        }
        Ok(ConductivitySpec::FieldAligned {
            kappa_parallel,
            kappa_perp,
            angle_deg,
        })
    }

    /// The `[initial]` keys the preset reads (`expression` and `exact` are `custom`'s).
    pub(crate) fn initial_keys(self) -> &'static [&'static str] {
        match self {
            Preset::Sine => &["mean", "amplitude", "wave", "form"],
            // A pulse reads mean, amplitude and sigma; a mode the sine's keys.
            Preset::RadiationDiffusion => &["mean", "amplitude", "wave", "form", "sigma"],
            Preset::RadiationFront => &["hot", "cold", "r0", "sigma"],
            Preset::DustDiffusion => &["epsilon0", "r0"],
            Preset::Slab | Preset::Ring | Preset::Custom => &[],
            Preset::GaussianPulse => &["mean", "amplitude", "sigma"],
            Preset::Loops => &["r0", "sigma"],
            Preset::Barenblatt => &["a", "b"],
        }
    }

    /// The preset's initial-field parameters, validated.
    pub(crate) fn problem(
        self,
        i: &InitialSection,
        k: &ConductivitySpec,
        dim: usize,
        r: &Reporter,
    ) -> Result<ProblemSpec, SceneError> {
        if self != Preset::Custom && (i.expression.is_some() || i.exact.is_some()) {
            let key = if i.expression.is_some() {
                "expression"
            } else {
                "exact"
            };
            return Err(r.err("initial", key, "expressions are for `custom` scenes"));
        }
        let unused = |key: &str, given: bool| {
            if given {
                Err(r.err(
                    "initial",
                    key,
                    format!("is not a parameter of `{}`", self.as_str()),
                ))
            } else {
                Ok(())
            }
        };
        // Every key the preset does not read is refused (README: unknown keys are refused);
        // `r0` given to the ring, or `a` to the sine, used to pass and change nothing.
        let given = [
            ("mean", i.mean.is_some()),
            ("amplitude", i.amplitude.is_some()),
            ("wave", i.wave.is_some()),
            ("form", i.form.is_some()),
            ("sigma", i.sigma.is_some()),
            ("r0", i.r0.is_some()),
            ("a", i.a.is_some()),
            ("b", i.b.is_some()),
            ("epsilon0", i.epsilon0.is_some()),
            ("hot", i.hot.is_some()),
            ("cold", i.cold.is_some()),
        ];
        let reads = self.initial_keys();
        for (key, is_given) in given {
            unused(key, is_given && !reads.contains(&key))?;
        }
        // A NaN or infinite mean or amplitude was found only in the field, and blamed on
        // `problem`.
        for (key, v) in [("mean", i.mean), ("amplitude", i.amplitude)] {
            if let Some(v) = v.filter(|v| !v.is_finite()) {
                return Err(r.err("initial", key, format!("must be finite, got {v}")));
            }
        }
        let positive = |key: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(r.err(
                    "initial",
                    key,
                    format!("must be a positive finite number, got {v}"),
                ))
            }
        };
        match self {
            Preset::RadiationDiffusion if i.form.as_deref() == Some("pulse") => {
                if i.wave.is_some() {
                    return Err(r.err(
                        "initial",
                        "wave",
                        "is the sine mode's, not used with form = \"pulse\": delete it",
                    ));
                }
                Ok(ProblemSpec::RadiationDiffusion(Box::new(
                    ProblemSpec::IsotropicPulse {
                        mean: positive("mean", i.mean.unwrap_or(1.0))?,
                        amplitude: positive("amplitude", i.amplitude.unwrap_or(0.1))?,
                        sigma: positive("sigma", i.sigma.unwrap_or(0.1))?,
                    },
                )))
            }
            Preset::RadiationDiffusion => {
                let defaults = InitialSection {
                    mean: Some(i.mean.unwrap_or(1.0)),
                    amplitude: Some(i.amplitude.unwrap_or(0.1)),
                    ..i.clone()
                };
                let mode = Preset::Sine.problem(&defaults, k, dim, r)?;
                if let ProblemSpec::Sine {
                    mean, amplitude, ..
                } = mode
                {
                    if amplitude.abs() > mean {
                        return Err(r.err(
                            "initial",
                            "amplitude",
                            format!(
                                "|amplitude| = {} exceeds mean = {mean}: E would be negative",
                                amplitude.abs()
                            ),
                        ));
                    }
                }
                Ok(ProblemSpec::RadiationDiffusion(Box::new(mode)))
            }
            Preset::RadiationFront => {
                let hot = positive("hot", i.hot.unwrap_or(1.0))?;
                let cold = positive("cold", i.cold.unwrap_or(1e-6))?;
                if cold >= hot {
                    return Err(r.err(
                        "initial",
                        "cold",
                        format!("must be below hot = {hot}, got {cold}"),
                    ));
                }
                Ok(ProblemSpec::RadiationFront {
                    hot,
                    cold,
                    r0: positive("r0", i.r0.unwrap_or(0.2))?,
                    sigma: positive("sigma", i.sigma.unwrap_or(0.02))?,
                })
            }
            Preset::DustDiffusion => {
                let eps0 = i.epsilon0.unwrap_or(0.5);
                if !(eps0 > 0.0 && eps0 <= 1.0) {
                    return Err(r.err(
                        "initial",
                        "epsilon0",
                        format!("is a dust fraction: must be in (0, 1], got {eps0}"),
                    ));
                }
                Ok(ProblemSpec::DustDiffusion {
                    epsilon0: eps0,
                    r0: positive("r0", i.r0.unwrap_or(0.3))?,
                })
            }
            Preset::Sine => {
                let wave = i.wave.clone().unwrap_or_else(|| vec![1; dim]);
                if wave.len() != dim || wave.iter().all(|&w| w == 0) {
                    return Err(r.err(
                        "initial",
                        "wave",
                        format!("needs {dim} whole numbers, not all zero"),
                    ));
                }
                let mut w = [0i64; 3];
                w[..dim].copy_from_slice(&wave);
                let product = match i.form.as_deref().unwrap_or("plane") {
                    "plane" => false,
                    "product" => true,
                    o => {
                        return Err(r.err(
                            "initial",
                            "form",
                            format!("unknown form `{o}`; expected plane or product"),
                        ))
                    }
                };
                if product {
                    let t = k.tensor(dim);
                    if t[3] != 0.0 || t[4] != 0.0 || t[5] != 0.0 {
                        return Err(r.err("initial", "form", "product modes are exact only for a diagonal K; use form = \"plane\" or a diagonal tensor"));
                    }
                }
                Ok(ProblemSpec::Sine {
                    mean: i.mean.unwrap_or(1.0),
                    amplitude: i.amplitude.unwrap_or(1.0),
                    wave: w,
                    product,
                })
            }
            Preset::Slab => Ok(ProblemSpec::Slab),
            Preset::GaussianPulse => {
                if let ConductivitySpec::FieldAligned { kappa_perp, .. } = k {
                    if *kappa_perp != 0.0 {
                        return Err(r.err(
                            "conductivity",
                            "kappa_perp",
                            "the gaussian_pulse exact solution needs kappa_perp = 0",
                        ));
                    }
                } else {
                    // The key that gave the other K (one form of K per scene, resolve.rs).
                    let key = match k {
                        ConductivitySpec::Isotropic(_) => "k",
                        _ => "tensor",
                    };
                    return Err(r.err(
                        "conductivity",
                        key,
                        "gaussian_pulse needs a field-aligned K (kappa_parallel, angle_deg)",
                    ));
                }
                Ok(ProblemSpec::GaussianPulse {
                    mean: i.mean.unwrap_or(1.0),
                    amplitude: i.amplitude.unwrap_or(1.0),
                    sigma: positive("sigma", i.sigma.unwrap_or(0.2))?,
                })
            }
            Preset::Ring => Ok(ProblemSpec::Ring),
            Preset::Loops => Ok(ProblemSpec::Loops {
                r0: positive("r0", i.r0.unwrap_or(0.5))?,
                sigma: positive("sigma", i.sigma.unwrap_or(0.1))?,
            }),
            Preset::Custom => {
                let parse = |key: &str,
                             text: &Option<String>,
                             allow_t: bool|
                 -> Result<Option<crate::expr::Expr>, SceneError> {
                    text.as_ref()
                        .map(|e| {
                            crate::expr::Expr::parse_in(e, allow_t, dim)
                                .map_err(|err| r.err("initial", key, err.to_string()))
                        })
                        .transpose()
                };
                Ok(ProblemSpec::Custom {
                    initial: parse("expression", &i.expression, false)?,
                    exact: parse("exact", &i.exact, true)?,
                })
            }
            Preset::Barenblatt => {
                let nu = dim as f64;
                Ok(ProblemSpec::Barenblatt {
                    a: positive("a", i.a.unwrap_or(1.0))?,
                    b: positive("b", i.b.unwrap_or(0.3f64.powf(nu + 2.0)))?,
                })
            }
        }
    }
}
