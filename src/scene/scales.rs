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
    conductivity: Option<&ConductivitySpec>,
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
    let Some(conductivity) = conductivity else {
        return Ok(());
    };
    let (k, k_key) = match conductivity {
        ConductivitySpec::Isotropic(k) => (*k, "k"),
        ConductivitySpec::Tensor(t) => (
            t.components().iter().fold(0.0_f64, |m, x| m.max(x.abs())),
            "tensor",
        ),
        ConductivitySpec::FieldAligned {
            kappa_parallel,
            kappa_perp,
            ..
        }
        | ConductivitySpec::Azimuthal {
            kappa_parallel,
            kappa_perp,
        } if kappa_perp > kappa_parallel => (*kappa_perp, "kappa_perp"),
        ConductivitySpec::FieldAligned { kappa_parallel, .. }
        | ConductivitySpec::Azimuthal { kappa_parallel, .. } => (*kappa_parallel, "kappa_parallel"),
        // K(T) and K(x) are checked where they are evaluated.
        _ => return Ok(()),
    };
    // The spectrum estimate squares rates (its Lanczos norms), and the kernel's constants and
    // the neighbour sums add up to 1e8 to the scale K/(ρ c_v Δx²): past 1e146 it overflows.
    let scale = rho0 * c_v * dx * dx;
    let rate = k / scale;
    if (rate * 1e8).powi(2).is_finite() {
        return Ok(());
    }
    // Blame the line of a key the file gives: K's own, else the density, c_v or box that
    // made the scale (a preset's default K is not in the file).
    let given = |section: &str, key: &str| super::line_of(r.source, section, key).is_some();
    let (section, key) = [
        ("conductivity", k_key),
        ("physics", "rho0"),
        ("physics", "c_v"),
        ("particles", "box"),
        ("particles", "n"),
    ]
    .into_iter()
    .find(|(s, k)| given(s, k))
    .unwrap_or(("conductivity", k_key));
    let default = if given("conductivity", k_key) {
        ""
    } else {
        ", the preset's default"
    };
    Err(r.err(
        section,
        key,
        format!("K/(ρ c_v Δx²) = {rate:e} (conductivity.{k_key} = {k:e}{default}, over ρ c_v Δx² = {scale:e} with the spacing Δx = {dx:e}) gives rates whose squares overflow f64: keep it below about 1e146 (the stable step is about its inverse); rescale K, the box or the time unit"),
    ))
}
