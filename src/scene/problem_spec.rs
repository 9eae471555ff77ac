//! What a scene's problem is, with its parameters: the initial field, the exact solution
//! where one is known, and the reference its errors are measured against. The solutions
//! themselves live in [`crate::problem`]; this module picks and parameterises them.

use super::ConductivitySpec;
use crate::particles::PeriodicBox;
use crate::problem::{barenblatt, loops, pulse, ring, sine, slab};
use std::f64::consts::PI;

impl ConductivitySpec {
    /// The constant tensor this spec gives (the ring and K(T) vary: they return K at b = x̂,
    /// T = 1, used only for checks on the tensor's form).
    pub fn tensor(&self, dim: usize) -> crate::conductivity::Sym3 {
        use crate::conductivity::{field_aligned, isotropic_tensor};
        match *self {
            ConductivitySpec::Isotropic(k) => isotropic_tensor(k, dim),
            ConductivitySpec::Tensor(t) => t,
            ConductivitySpec::FieldAligned {
                kappa_parallel,
                kappa_perp,
                angle_deg,
            } => field_aligned(kappa_parallel, kappa_perp, direction(angle_deg, dim), dim),
            ConductivitySpec::Azimuthal {
                kappa_parallel,
                kappa_perp,
            } => field_aligned(kappa_parallel, kappa_perp, [1.0, 0.0, 0.0], dim),
            ConductivitySpec::PorousMedium { eta } => isotropic_tensor(eta, dim),
            // Varying fields: their value at the origin stands in where one tensor is asked for.
            ConductivitySpec::Expression(ref e) => isotropic_tensor(e.eval([0.0; 3], 0.0), dim),
            ConductivitySpec::TensorExpression(ref m) => {
                let at = |i: usize, j: usize| {
                    if i < m.len() && j < m[i].len() {
                        m[i][j].eval([0.0; 3], 0.0)
                    } else {
                        0.0
                    }
                };
                crate::conductivity::Sym3([
                    at(0, 0),
                    at(1, 1),
                    at(2, 2),
                    at(0, 1),
                    at(0, 2),
                    at(1, 2),
                ])
            }
        }
    }
}

/// Unit vector at `angle_deg` from x in the x–y plane (x̂ in 1D).
pub fn direction(angle_deg: f64, dim: usize) -> [f64; 3] {
    if dim == 1 {
        return [1.0, 0.0, 0.0];
    }
    let (s, c) = angle_deg.to_radians().sin_cos();
    [c, s, 0.0]
}

/// The Barenblatt (A, B) of a dust fraction with peak ε₀ and front r₀ at t = 0: from
/// ε₀ = A B^(−ν/(ν+2)) and r₀² = A B^(2/(ν+2)), B = r₀²/ε₀ and A = ε₀ B^(ν/(ν+2)).
pub fn dust_barenblatt(epsilon0: f64, r0: f64, dim: usize) -> (f64, f64) {
    let nu = dim as f64;
    let b = r0 * r0 / epsilon0;
    (epsilon0 * b.powf(nu / (nu + 2.0)), b)
}

/// |x − c| for the box centre c, on the first `dim` axes.
fn centre_distance(x: [f64; 3], domain: &PeriodicBox) -> f64 {
    (0..domain.dim)
        .map(|i| (x[i] - (domain.lo[i] + 0.5 * domain.len[i])).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A preset with its parameters resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum ProblemSpec {
    /// T = mean + A sin(k·x) (plane) or mean + A Π sin(k_i x_i) (product).
    Sine {
        /// Mean.
        mean: f64,
        /// Amplitude.
        amplitude: f64,
        /// Whole waves per box length.
        wave: [i64; 3],
        /// Product form.
        product: bool,
    },
    /// The angled slab.
    Slab,
    /// Gaussian pulse.
    GaussianPulse {
        /// Background.
        mean: f64,
        /// Peak above background.
        amplitude: f64,
        /// Width.
        sigma: f64,
    },
    /// The ring.
    Ring,
    /// The loops.
    Loops {
        /// Radius of the loop.
        r0: f64,
        /// Width.
        sigma: f64,
    },
    /// Barenblatt.
    Barenblatt {
        /// A.
        a: f64,
        /// B = s(0).
        b: f64,
    },
    /// Radiation in the optically thick limit: its sine mode or [`Self::IsotropicPulse`],
    /// exact for the linear diffusion with D = c/(3κρ).
    RadiationDiffusion(Box<ProblemSpec>),
    /// T = mean + A exp(−|x − c|²/σ²) under K = k I (the radiation pulse).
    IsotropicPulse {
        /// Background.
        mean: f64,
        /// Peak above background.
        amplitude: f64,
        /// Width.
        sigma: f64,
    },
    /// E = cold + (hot − cold)(1 − tanh((r − r₀)/σ))/2 about the box centre; no exact solution.
    RadiationFront {
        /// E inside.
        hot: f64,
        /// E of the medium.
        cold: f64,
        /// Radius of the hot region.
        r0: f64,
        /// Width of its edge.
        sigma: f64,
    },
    /// The dust fraction's Barenblatt solution (m = 2) with η = t_s c_s².
    DustDiffusion {
        /// The peak ε at t = 0.
        epsilon0: f64,
        /// The front radius at t = 0.
        r0: f64,
    },
    /// From expressions (or the particle file's T column).
    Custom {
        /// T(x) at t = 0 (None when the particle file gives T).
        initial: Option<crate::expr::Expr>,
        /// T(x, t), if known.
        exact: Option<crate::expr::Expr>,
    },
}

impl ProblemSpec {
    /// The preset name.
    pub fn name(&self) -> &'static str {
        match self {
            ProblemSpec::Sine { .. } => "sine",
            ProblemSpec::Slab => "slab",
            ProblemSpec::GaussianPulse { .. } => "gaussian_pulse",
            ProblemSpec::Ring => "ring",
            ProblemSpec::Loops { .. } => "loops",
            ProblemSpec::Barenblatt { .. } => "barenblatt",
            ProblemSpec::RadiationDiffusion(_) => "radiation_diffusion",
            ProblemSpec::IsotropicPulse { .. } => "isotropic_pulse",
            ProblemSpec::RadiationFront { .. } => "radiation_front",
            ProblemSpec::DustDiffusion { .. } => "dust_diffusion",
            ProblemSpec::Custom { .. } => "custom",
        }
    }

    /// T at t = 0.
    pub fn initial(
        &self,
        x: [f64; 3],
        domain: &PeriodicBox,
        k: &ConductivitySpec,
        rho_cv: f64,
    ) -> f64 {
        match self {
            ProblemSpec::Slab => slab::initial(x[0]),
            ProblemSpec::Ring => ring::initial(x),
            ProblemSpec::Loops { r0, sigma } => loops::initial(x, *r0, *sigma),
            ProblemSpec::RadiationFront {
                hot,
                cold,
                r0,
                sigma,
            } => {
                let r = centre_distance(x, domain);
                cold + (hot - cold) * 0.5 * (1.0 - ((r - r0) / sigma).tanh())
            }
            // A particle file's T column replaces this (see run.rs); NaN marks "not given".
            ProblemSpec::Custom { initial, .. } => {
                initial.as_ref().map_or(f64::NAN, |e| e.eval(x, 0.0))
            }
            _ => self
                .exact(x, 0.0, domain, k, rho_cv)
                .expect("every other preset has an exact solution"),
        }
    }

    /// The exact solution at time `t`, where the preset has one.
    pub fn exact(
        &self,
        x: [f64; 3],
        t: f64,
        domain: &PeriodicBox,
        k: &ConductivitySpec,
        rho_cv: f64,
    ) -> Option<f64> {
        let dim = domain.dim;
        Some(match *self {
            ProblemSpec::Custom { ref exact, .. } => exact.as_ref()?.eval(x, t),
            ProblemSpec::RadiationDiffusion(ref mode) => mode.exact(x, t, domain, k, rho_cv)?,
            ProblemSpec::RadiationFront { .. } => return None,
            ProblemSpec::IsotropicPulse {
                mean,
                amplitude,
                sigma,
            } => {
                let ConductivitySpec::Isotropic(kappa) = *k else {
                    return None;
                };
                pulse::exact_isotropic(
                    x,
                    t / rho_cv,
                    mean,
                    amplitude,
                    sigma,
                    kappa,
                    domain.lo,
                    domain.len,
                    dim,
                )
            }
            ProblemSpec::DustDiffusion { epsilon0, r0 } => {
                let ConductivitySpec::PorousMedium { eta } = *k else {
                    return None;
                };
                let (a, b) = dust_barenblatt(epsilon0, r0, dim);
                let r = centre_distance(x, domain);
                barenblatt::exact(r, t / rho_cv, eta, a, b, dim)
            }
            ProblemSpec::Sine {
                mean,
                amplitude,
                wave,
                product,
            } => {
                let mut kv = [0.0; 3];
                for i in 0..dim {
                    kv[i] = 2.0 * PI * wave[i] as f64 / domain.len[i];
                }
                let kt = k.tensor(dim);
                if product {
                    sine::exact_product(
                        x,
                        t,
                        mean,
                        amplitude,
                        kv,
                        [kt[0], kt[1], kt[2]],
                        rho_cv,
                        dim,
                    )
                } else {
                    sine::exact(x, t, mean, amplitude, kv, &kt, rho_cv)
                }
            }
            ProblemSpec::Slab => {
                let (kappa, angle) = match *k {
                    ConductivitySpec::FieldAligned {
                        kappa_parallel,
                        angle_deg,
                        ..
                    } => (kappa_parallel, angle_deg),
                    ConductivitySpec::Isotropic(k) => (k, 0.0),
                    _ => return None,
                };
                let theta = if dim == 1 { 0.0 } else { angle.to_radians() };
                slab::exact(x[0], t / rho_cv, kappa, theta)
            }
            ProblemSpec::GaussianPulse {
                mean,
                amplitude,
                sigma,
            } => {
                let (kappa, angle) = match *k {
                    ConductivitySpec::FieldAligned {
                        kappa_parallel,
                        angle_deg,
                        ..
                    } => (kappa_parallel, angle_deg),
                    _ => return None,
                };
                pulse::exact(
                    x,
                    t / rho_cv,
                    mean,
                    amplitude,
                    sigma,
                    kappa,
                    direction(angle, dim),
                    domain.lo,
                    domain.len,
                    dim,
                )
            }
            ProblemSpec::Ring => {
                let kappa = match *k {
                    ConductivitySpec::Azimuthal {
                        kappa_parallel,
                        kappa_perp: 0.0,
                    } => kappa_parallel,
                    _ => return None,
                };
                ring::exact(x, t / rho_cv, kappa)
            }
            ProblemSpec::Loops { r0, sigma } => match *k {
                ConductivitySpec::Azimuthal {
                    kappa_perp: 0.0, ..
                } => loops::initial(x, r0, sigma),
                _ => return None,
            },
            ProblemSpec::Barenblatt { a, b } => {
                let eta = match *k {
                    ConductivitySpec::PorousMedium { eta } => eta,
                    _ => return None,
                };
                let r = (0..dim).map(|i| x[i] * x[i]).sum::<f64>().sqrt();
                barenblatt::exact(r, t / rho_cv, eta, a, b, dim)
            }
        })
    }

    /// The field errors are measured against at `t`: the exact solution, except for the ring,
    /// whose errors are against the grid studies' step reference (docs/theory.md §6.4).
    pub fn error_reference(
        &self,
        x: [f64; 3],
        t: f64,
        domain: &PeriodicBox,
        k: &ConductivitySpec,
        rho_cv: f64,
    ) -> Option<f64> {
        match self {
            ProblemSpec::Ring => Some(ring::late_time_reference(x)),
            _ => self.exact(x, t, domain, k, rho_cv),
        }
    }
}
