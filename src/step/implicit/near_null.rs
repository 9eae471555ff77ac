//! Near-null vectors offered to the AMG hierarchy beside the constant.
//!
//! On a square or cubic lattice 2FD has exact null modes that are not smooth: the parity
//! patterns (−1)^{i_x}, (−1)^{i_y}, (−1)^{i_x + i_y}, … (docs/theory.md §8). A pair at an odd
//! offset along x sees the pattern flip, but its mirror pair at the opposite offset sees the
//! same flip, and the odd kernel gradients cancel, so the SPH gradient of the pattern is zero
//! and so is 2FD's rate. Modulated by a smooth envelope they stay low-energy. Aggregation of
//! constants cannot represent them, so at large θ dt (where C − θ dt L is nearly −θ dt L)
//! they are what is left after each V-cycle. Offered as near-null vectors, they give every
//! aggregate one coarse unknown per pattern.
//!
//! Around the pattern of every axis, (−1)^{i_x + i_y + …}, the energy rises more slowly than
//! quadratically in the envelope's wavenumber. The symbol |Σ_b ∇W_ab sin(k·r_ab)|² (M4,
//! h = 1.2 dx) is 4.5e-5 of its maximum at distance 0.3 from (π, π, π) in 3D, 1e-3 in 2D,
//! against 3e-3 next to k = 0. So that pattern's envelopes are near-null well beyond the
//! constant one, and it is offered with the longest periodic envelopes too,
//! sin(2π x_d / L_d) and cos(2π x_d / L_d) along each axis: on one aggregate they span the
//! linear envelopes. Measured at 10⁴× the explicit limit on unjittered lattices
//! (BENCHMARKS.md §10): 2D 128², 264 CG iterations with constants, 72 with the patterns, 43
//! with the envelopes too; 3D 22³, 292, 231 and 97.
//!
//! The patterns are read off the positions with the mean spacing (V/N)^{1/ν} from particle
//! 0, which recovers the lattice index on a lattice with jitter below half a spacing. On
//! other particle sets, and for operators that do not have these modes (Brookshaw's parity
//! mode is its highest-energy one), the vectors are not near-null, and the hierarchy drops
//! them by their Rayleigh quotient (`sph_sparse::AmgOptions::near_null_quotient`); so does
//! a jittered lattice, where the patterns sit at about 1% of λ_max(D⁻¹A), within the
//! smoother's reach, unless the system is stiff (2D, isotropic K, θ dt from about 900× the
//! explicit limit: `AmgOptions::stiff_near_null_quotient`, `amg_options_for`), where they
//! are slow modes of the cycle and are kept.

use crate::particles::ParticleSet;

/// The 2^ν − 1 parity patterns of the lattice the particles sit on or near, then the
/// all-axes pattern times sin and cos of 2π x_d / L_d for each axis d.
pub fn lattice_parity(set: &ParticleSet) -> Vec<Vec<f64>> {
    let (n, dim) = (set.len(), set.dim());
    if n == 0 {
        return Vec::new();
    }
    let spacing = (set.domain.volume() / n as f64).powf(1.0 / dim as f64);
    let origin = set.position(0);
    // Bit d of index_parity[a] is the parity of particle a's lattice index along axis d.
    let index_parity: Vec<usize> = (0..n)
        .map(|a| {
            let offset = set.domain.separation(set.position(a), origin);
            (0..dim)
                .filter(|&d| (offset[d] / spacing).round().rem_euclid(2.0) == 1.0)
                .map(|d| 1 << d)
                .sum()
        })
        .collect();
    let pattern = |axes: usize| -> Vec<f64> {
        index_parity
            .iter()
            .map(|&p| {
                if (p & axes).count_ones().is_multiple_of(2) {
                    1.0
                } else {
                    -1.0
                }
            })
            .collect()
    };
    let mut vectors: Vec<Vec<f64>> = (1..1usize << dim).map(pattern).collect();
    let every_axis = pattern((1 << dim) - 1);
    for d in 0..dim {
        let wavenumber = 2.0 * std::f64::consts::PI / set.domain.len[d];
        for envelope in [f64::sin, f64::cos] {
            vectors.push(
                (0..n)
                    .map(|a| every_axis[a] * envelope(wavenumber * set.position(a)[d]))
                    .collect(),
            );
        }
    }
    vectors
}
