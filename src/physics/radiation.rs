//! Flux-limited radiation diffusion (Levermore & Pomraning 1981; docs/theory.md §4):
//! ρ dξ/dt = ∇·(D ∇E), ξ = E/ρ, D = c λ(R)/(κ ρ), R = |∇E|/(κ ρ E).
//!
//! The operator acts on E with c_v = 1/ρ_a, so the run conserves Σ m ξ = Σ V E. The flux is
//! F = −D ∇E, and |F|/(cE) = λ(R) R < 1 for every R ≥ 0 (λR = (2R + R²)/(6 + 3R + R²)), so with
//! R from the same gradient the flux never exceeds cE.

use crate::conductivity::{levermore_pomraning, Conductivity, Mean};
use crate::error::{Error, Result};
use crate::particles::ParticleSet;

/// How λ depends on R.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limiter {
    /// λ(R) = (2 + R)/(6 + 3R + R²).
    LevermorePomraning,
    /// λ = 1/3 everywhere: plain (Eddington) diffusion, the optically thick limit.
    None,
}

impl Limiter {
    /// The scene spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Limiter::LevermorePomraning => "levermore_pomraning",
            Limiter::None => "none",
        }
    }
}

/// κ = κ₀ ρ^a T_r^b with the radiation temperature T_r = (E/a_rad)^¼ (the gas is taken at
/// T_r: gas–radiation exchange is out of scope, so LTE stands in for the gas temperature).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Opacity {
    /// κ₀ (> 0).
    pub kappa0: f64,
    /// a, the exponent of ρ.
    pub rho_exponent: f64,
    /// b, the exponent of T_r.
    pub t_exponent: f64,
    /// a_rad in E = a_rad T_r⁴ (only read when b ≠ 0).
    pub a_rad: f64,
}

impl Opacity {
    /// A constant κ.
    pub fn constant(kappa0: f64) -> Self {
        Opacity {
            kappa0,
            rho_exponent: 0.0,
            t_exponent: 0.0,
            a_rad: 1.0,
        }
    }

    /// κ at density ρ and radiation energy density E (E ≤ 0 is taken as 0).
    pub fn kappa(&self, rho: f64, e: f64) -> f64 {
        let mut k = self.kappa0;
        if self.rho_exponent != 0.0 {
            k *= rho.powf(self.rho_exponent);
        }
        if self.t_exponent != 0.0 {
            k *= (e.max(0.0) / self.a_rad).powf(0.25 * self.t_exponent);
        }
        k
    }
}

/// The radiation model's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Radiation {
    /// The speed of light in the scene's units.
    pub c: f64,
    /// κ(ρ, T_r).
    pub opacity: Opacity,
    /// λ(R).
    pub limiter: Limiter,
}

/// What the model knows at one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local {
    /// R = |∇E|/(κρE) (∞ where E ≤ 0 and ∇E ≠ 0).
    pub r: f64,
    /// λ(R).
    pub lambda: f64,
    /// D = cλ/(κρ).
    pub d: f64,
    /// |F|/(cE) = λR (0 where E ≤ 0).
    pub flux_ratio: f64,
}

impl Radiation {
    /// R, λ, D and |F|/(cE) at a particle with density `rho`, energy density `e` and
    /// gradient magnitude `grad`.
    pub fn local(&self, rho: f64, e: f64, grad: f64) -> Local {
        let kappa = self.opacity.kappa(rho, e);
        match self.limiter {
            Limiter::None => {
                let r = if e > 0.0 {
                    grad / (kappa * rho * e)
                } else {
                    0.0
                };
                Local {
                    r,
                    lambda: 1.0 / 3.0,
                    d: self.c / (3.0 * kappa * rho),
                    flux_ratio: r / 3.0,
                }
            }
            Limiter::LevermorePomraning if e > 0.0 && kappa.is_finite() => {
                let r = grad / (kappa * rho * e);
                let lambda = levermore_pomraning(r);
                Local {
                    r,
                    lambda,
                    d: self.c * lambda / (kappa * rho),
                    flux_ratio: lambda * r,
                }
            }
            // No radiation (or an opacity that diverges as E → 0): nothing flows from here;
            // λ → 1/R makes D = cE/|∇E| → 0, and for ∇E = 0 too the limit of D is 0.
            Limiter::LevermorePomraning => Local {
                r: if grad > 0.0 { f64::INFINITY } else { 0.0 },
                lambda: if grad > 0.0 { 0.0 } else { 1.0 / 3.0 },
                d: 0.0,
                flux_ratio: if grad > 0.0 { 1.0 } else { 0.0 },
            },
        }
    }

    /// K_a = D_a I from E and its SPH gradient (arithmetic pair mean, like K(T): the
    /// harmonic one vanishes next to E = 0 and would freeze a front), with the largest
    /// |F|/(cE) over the particles.
    pub fn conductivity(
        &self,
        set: &ParticleSet,
        e: &[f64],
        grad: &[[f64; 3]],
    ) -> Result<(Conductivity, f64)> {
        let mut worst = 0.0f64;
        let d = (0..set.len())
            .map(|a| {
                let l = self.local(set.rho[a], e[a], norm(grad[a]));
                worst = worst.max(l.flux_ratio);
                l.d
            })
            .collect();
        let k = Conductivity::isotropic_field(d, set.dim(), Mean::Arithmetic)
            .map_err(|e| Error::Conductivity(format!("radiation D = cλ/(κρ): {e}")))?;
        Ok((k, worst))
    }
}

/// |v|.
pub fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
