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
