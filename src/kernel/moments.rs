//! Radial moments of a normalised kernel, ⟨r^p⟩ = ∫ r^p W dV in units of h^p: the numbers
//! that say how wide a kernel is, so that kernels of different shapes can be compared at equal
//! width rather than at equal support (verification study 1).

use super::{integrate_pieces, normalisation, unit_sphere_area, with_kernel, Kernel, KernelName};

/// ⟨q^p⟩ = S_ν C_ν ∫₀^R q^(p+ν−1) f(q) dq for kernel `name` in `dim` dimensions.
///
/// ⟨q²⟩ sets every operator's leading smoothing error on a lattice-free continuum
/// (relative error −α k²⟨r²⟩/ν with α = 1/4, 1/2, 1 for Brookshaw, direct and 2FD).
pub fn moment(name: KernelName, dim: usize, p: i32) -> f64 {
    with_kernel!(name, K => moment_of::<K>(dim, p))
}

fn moment_of<K: Kernel>(dim: usize, p: i32) -> f64 {
    let c = normalisation::<K>(dim);
    unit_sphere_area(dim) * c * integrate_pieces::<K>(|q| q.powi(p + dim as i32 - 1) * K::f(q))
}

/// The kernel's width at its centre, σ₀² = −f(0)/f''(0) in units of h²: f(q) ≈
/// f(0)(1 − q²/(2σ₀²)) near q = 0, a measure of the inner shape only.
pub fn central_width2(name: KernelName) -> f64 {
    with_kernel!(name, K => -K::f(0.0) / K::d2f(0.0))
}
