//! The specific heat c_v of u = c_v T: the one number of a heat scene, or one per particle for
//! the models whose evolved variable is the operator's field rescaled per particle.

/// c_v in u = c_v T, the factor between the operator's field T and the evolved variable u.
///
/// Heat has one c_v for every particle. Radiation evolves ξ = E/ρ with the operator on E, so
/// c_v = 1/ρ_a; dust evolves ε with the operator on −P = (ε − 1) ρ c_s², so c_v =
/// 1/(ρ_a c_s²) ([`super::Model`]). Either way C = diag(m_a c_v,a) stays diagonal and positive
/// and the implicit systems C − θ dt L stay symmetric.
#[derive(Clone, Debug, PartialEq)]
pub enum SpecificHeat {
    /// The same c_v for every particle.
    Uniform(f64),
    /// c_v of every particle.
    PerParticle(Vec<f64>),
}

static UNIT: SpecificHeat = SpecificHeat::Uniform(1.0);

impl SpecificHeat {
    /// c_v of particle `a`.
    #[inline(always)]
    pub fn at(&self, a: usize) -> f64 {
        match self {
            SpecificHeat::Uniform(c) => *c,
            SpecificHeat::PerParticle(v) => v[a],
        }
    }

    /// The one c_v, when every particle has the same.
    pub fn uniform(&self) -> Option<f64> {
        match self {
            SpecificHeat::Uniform(c) => Some(*c),
            SpecificHeat::PerParticle(_) => None,
        }
    }

    /// c_v = 1 for every particle (u = T).
    pub fn unit() -> &'static SpecificHeat {
        &UNIT
    }
}
