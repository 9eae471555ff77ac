//! The dust fraction of a one-fluid dust–gas mixture in the terminal-velocity approximation
//! (Price & Laibe 2015; docs/theory.md §4): dε/dt = −ρ⁻¹ ∇·(ε t_s ∇P), P = (1 − ε) ρ c_s².
//!
//! With T = −P = (ε − 1) ρ c_s² the equation is ρ dε/dt = ∇·(ε t_s ∇T): the operator acts on T
//! with K = ε t_s and c_v = 1/(ρ_a c_s²), and ε = c_v T + 1. At constant ρ and t_s it is
//! ∂ε/∂t = t_s c_s² ∇·(ε ∇ε), the porous-medium equation with m = 2.

use crate::conductivity::{Conductivity, Mean};
use crate::error::{Error, Result};
use crate::particles::ParticleSet;

/// The stopping time t_s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StoppingTime {
    /// The same t_s everywhere.
    Constant(f64),
    /// Epstein drag: t_s = ρ_grain s_grain / (ρ c_s).
    Epstein {
        /// Intrinsic grain density.
        grain_density: f64,
        /// Grain size.
        grain_size: f64,
    },
}

/// The dust model's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dust {
    /// The gas sound speed.
    pub c_s: f64,
    /// t_s.
    pub stopping: StoppingTime,
}

impl Dust {
    /// t_s at gas density ρ.
    pub fn stopping_time(&self, rho: f64) -> f64 {
        match self.stopping {
            StoppingTime::Constant(t) => t,
            StoppingTime::Epstein {
                grain_density,
                grain_size,
            } => grain_density * grain_size / (rho * self.c_s),
        }
    }

    /// c_v = 1/(ρ c_s²) of a particle with density ρ: ε = c_v T + 1.
    pub fn c_v(&self, rho: f64) -> f64 {
        1.0 / (rho * self.c_s * self.c_s)
    }

    /// ε of a particle from the operator's field T = −P.
    pub fn epsilon(&self, rho: f64, t: f64) -> f64 {
        self.c_v(rho) * t + 1.0
    }

    /// The operator's field T = (ε − 1) ρ c_s² of a particle with dust fraction ε.
    pub fn field(&self, rho: f64, epsilon: f64) -> f64 {
        (epsilon - 1.0) * rho * self.c_s * self.c_s
    }

    /// The dust diffusion coefficient ε t_s of a particle (ε clamped at 0, so an undershoot
    /// cannot make it negative).
    pub fn coefficient(&self, rho: f64, t: f64) -> f64 {
        self.epsilon(rho, t).max(0.0) * self.stopping_time(rho)
    }

    /// K_a = ε_a t_s,a I (arithmetic pair mean, as for K(T)).
    pub fn conductivity(&self, set: &ParticleSet, t: &[f64]) -> Result<Conductivity> {
        let k = (0..set.len())
            .map(|a| self.coefficient(set.rho[a], t[a]))
            .collect();
        Conductivity::isotropic_field(k, set.dim(), Mean::Arithmetic)
            .map_err(|e| Error::Conductivity(format!("dust ε t_s: {e}")))
    }
}
