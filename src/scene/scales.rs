//! Scales the pair terms cannot hold in f64, refused at the scene key that sets them.

use super::{ConductivitySpec, Reporter, SceneError};
use crate::particles::LatticeSpec;

type Result<T> = std::result::Result<T, SceneError>;

/// Scales the pair terms cannot hold in f64, refused at the key that sets them: they divide
/// by ρ_a ρ_b and by the spacing to the power d + 2 (m/ρ² · W'/r), and multiply by K, so an
/// extreme density, box or K gives rates of 0 · ∞ (NaN) or ∞ that the spectrum estimate
/// would find later without a line to point at.
pub(super) fn in_range(
    r: &Reporter,
    rho0: f64,
    c_v: f64,
    lattice: &LatticeSpec,
    dim: usize,
    conductivity: &ConductivitySpec,
    conductivity_key: Option<&str>,
) -> Result<()> {
    let normal = |x: f64| x.is_normal() && (1.0 / x).is_normal();
    if !normal(rho0 * rho0) {
        return Err(r.err(
            "physics",
            "rho0",
            format!("{rho0:e} is out of range: the pair terms divide by ρ_a ρ_b, which f64 cannot hold beyond 1e±308 (keep rho0 within about 1e±150; rescale the mass unit)"),
        ));
    }
    let dx = (lattice.hi[0] - lattice.lo[0]) / lattice.n as f64;
    let power = dx.powi(dim as i32 + 2);
    if !normal(power) {
        return Err(r.err(
            "particles",
            "box",
            format!("gives a spacing of {dx:e} (the first axis over n = {}), whose power {} (the pair terms divide by it) f64 cannot hold: rescale the length unit", lattice.n, dim + 2),
        ));
    }
    let largest = match conductivity {
        ConductivitySpec::Isotropic(k) => Some(*k),
        ConductivitySpec::Tensor(t) => {
            Some(t.components().iter().fold(0.0_f64, |m, x| m.max(x.abs())))
        }
        ConductivitySpec::FieldAligned {
            kappa_parallel,
            kappa_perp,
            ..
        }
        | ConductivitySpec::Azimuthal {
            kappa_parallel,
            kappa_perp,
        } => Some(kappa_parallel.max(*kappa_perp)),
        _ => None,
    };
    // The spectrum estimate squares rates (its Lanczos norms), and the kernel's constants and
    // the neighbour sums add up to 1e8 to the scale K/(ρ c_v h²): past 1e146 it overflows.
    if let (Some(k), Some(key)) = (largest, conductivity_key) {
        let rate = k / (rho0 * c_v * dx * dx);
        if !(rate * 1e8).powi(2).is_finite() {
            return Err(r.err(
                "conductivity",
                key,
                format!("K = {k:e} over ρ c_v h² ({:e}) gives rates whose squares overflow f64 (K/(ρ c_v h²) = {rate:e}; keep it below about 1e140, the stable step being its inverse); rescale K, the box or the time unit", rho0 * c_v * dx * dx),
            ));
        }
    }
    Ok(())
}
