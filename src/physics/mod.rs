//! The physics a scene models (`[physics] model`, docs/theory.md §4), each mapped onto the one
//! equation the operators solve, ρ du/dt = ∇·(K∇T) with u = c_v T (+ a constant):
//!
//! | model | evolved u | operator's field T | c_v | K |
//! |---|---|---|---|---|
//! | heat | c_v T | T | the scene's c_v | the scene's `[conductivity]` |
//! | radiation | ξ = E/ρ | E | 1/ρ_a | D = cλ(R)/(κρ) I, R = \|∇E\|/(κρE) |
//! | dust | ε | −P = (ε − 1)ρc_s² | 1/(ρ_a c_s²) | ε t_s I |
//!
//! Every model is then a heat problem with a per-particle c_v and a K that the field sets, so
//! every operator, stepper, the limiter and the implicit Picard iteration serve all three.

pub mod dust;
pub mod heat;
pub mod radiation;

pub use dust::{Dust, StoppingTime};
pub use heat::SpecificHeat;
pub use radiation::{Limiter, Opacity, Radiation};

use crate::particles::ParticleSet;

/// What a scene models.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Model {
    /// Heat conduction, ρ du/dt = ∇·(k∇T), u = c_v T.
    Heat,
    /// Flux-limited radiation diffusion of ξ = E/ρ.
    Radiation(Radiation),
    /// The dust fraction ε.
    Dust(Dust),
}

impl Model {
    /// The scene spelling.
    pub fn name(&self) -> &'static str {
        match self {
            Model::Heat => "heat",
            Model::Radiation(_) => "radiation",
            Model::Dust(_) => "dust",
        }
    }

    /// The model's coefficient, for messages.
    pub fn coefficient_text(&self) -> &'static str {
        match self {
            Model::Heat => "K from [conductivity]",
            Model::Radiation(_) => "D = cλ(R)/(κρ) from c, kappa and limiter in [physics]",
            Model::Dust(_) => "ε t_s from c_s and the stopping time in [physics]",
        }
    }

    /// One line on what the model evolves and with which coefficient (for `check`).
    pub fn describe(&self) -> String {
        match self {
            Model::Heat => "heat: ρ du/dt = ∇·(K∇T), u = c_v T".into(),
            Model::Radiation(r) => format!(
                "radiation: ξ = E/ρ with D = cλ(R)/(κρ), c = {}, κ = {} ρ^{} T_r^{} (a_rad = {}), λ: {}; |F|/(cE) = λR < 1",
                r.c,
                r.opacity.kappa0,
                r.opacity.rho_exponent,
                r.opacity.t_exponent,
                r.opacity.a_rad,
                r.limiter.as_str()
            ),
            Model::Dust(d) => {
                let ts = match d.stopping {
                    StoppingTime::Constant(t) => format!("t_s = {t}"),
                    StoppingTime::Epstein {
                        grain_density,
                        grain_size,
                    } => format!(
                        "Epstein t_s = ρ_grain s_grain/(ρ c_s), ρ_grain = {grain_density}, s_grain = {grain_size}"
                    ),
                };
                format!(
                    "dust: ε with K = ε t_s on T = −P = (ε − 1) ρ c_s², c_s = {}, {ts}",
                    d.c_s
                )
            }
        }
    }

    /// The name of the field the model reports (`field_min`, errors, VTK): T, E or ε.
    pub fn primary_name(&self) -> &'static str {
        match self {
            Model::Heat => "T",
            Model::Radiation(_) => "E",
            Model::Dust(_) => "epsilon",
        }
    }

    /// The range the reported field must keep, with what it means: none for heat, E ≥ 0 for
    /// radiation, 0 ≤ ε ≤ 1 for dust.
    pub fn bounds(&self) -> Option<(f64, f64, &'static str)> {
        match self {
            Model::Heat => None,
            Model::Radiation(_) => Some((
                0.0,
                f64::INFINITY,
                "the radiation energy density E must be ≥ 0",
            )),
            Model::Dust(_) => Some((0.0, 1.0, "the dust fraction ε must be in [0, 1]")),
        }
    }

    /// o in the conserved Σ m (c_v T + o): 1 for dust (ε = c_v T + 1, so the sum is the dust
    /// mass Σ m ε), 0 otherwise.
    pub fn conserved_offset(&self) -> f64 {
        match self {
            Model::Dust(_) => 1.0,
            Model::Heat | Model::Radiation(_) => 0.0,
        }
    }

    /// Whose local range the monotone limiter keeps: T (E) for heat and radiation, whose
    /// field has the maximum principle; ε for dust, whose bound 0 ≤ ε ≤ 1 is the one that
    /// matters and holds for ε's range, not for T's, where ρ varies.
    pub fn limiter_bounds(&self) -> crate::operator::LimiterBounds {
        match self {
            Model::Heat | Model::Radiation(_) => crate::operator::LimiterBounds::Field,
            Model::Dust(_) => crate::operator::LimiterBounds::Evolved,
        }
    }

    /// c_v of every particle (`heat_c_v` is the scene's, which only heat reads).
    pub fn specific_heat(&self, set: &ParticleSet, heat_c_v: f64) -> SpecificHeat {
        match self {
            Model::Heat => SpecificHeat::Uniform(heat_c_v),
            Model::Radiation(_) => {
                SpecificHeat::PerParticle(set.rho.iter().map(|r| 1.0 / r).collect())
            }
            Model::Dust(d) => {
                SpecificHeat::PerParticle(set.rho.iter().map(|&r| d.c_v(r)).collect())
            }
        }
    }

    /// The reported field (T, E or ε) of a particle with density `rho` from the operator's T.
    pub fn primary(&self, rho: f64, t: f64) -> f64 {
        match self {
            Model::Heat | Model::Radiation(_) => t,
            Model::Dust(d) => d.epsilon(rho, t),
        }
    }

    /// The operator's T of a particle from the reported field (the inverse of [`Self::primary`]).
    pub fn field(&self, rho: f64, primary: f64) -> f64 {
        match self {
            Model::Heat | Model::Radiation(_) => primary,
            Model::Dust(d) => d.field(rho, primary),
        }
    }
}
