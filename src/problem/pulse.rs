//! Gaussian pulse diffusing only along a fixed field direction (docs/theory.md §6.3).
//!
//! T = T₀ + A exp(−|x − c|²/σ²) at t = 0, centred at the box centre c, with K = κ b bᵀ
//! (κ_⊥ = 0). Writing x − c = ξ b + p with p ⊥ b (b a unit vector), only ξ diffuses:
//!
//! T − T₀ = A (σ²/(σ² + 4κt))^{1/2} exp(−|p|²/σ² − ξ²/(σ² + 4κt)).
//!
//! In general the blob is the Gaussian with covariance-like matrix Σ = σ² I + 4 t K,
//! T − T₀ = A (σ^{2ν}/det Σ)^{1/2} exp(−yᵀ Σ⁻¹ y), y = x − c, and for K = κ b bᵀ,
//! det Σ = σ^{2(ν−1)} (σ² + 4κt|b|²). Only the first `dim` components of x and b enter (the
//! problem is uniform along the others); with |b| = 1 this is the formula above. A b that is
//! not a unit vector is taken literally, K = κ b bᵀ.
//!
//! **Periodic images.** On the periodic box the exact solution is the sum over the
//! translations y + n L (n ∈ ℤ^dim, L = `box_len`). The image's exponent exceeds
//! C = ln 10¹⁷ whenever |y_i| > R_i = √(C Σ_ii) on some axis (the extent of the ellipsoid
//! yᵀΣ⁻¹y ≤ C along axis i), so all n with |y_i + n_i L_i| ≤ R_i on every axis are summed and
//! every image left out is below 1e-17 A. The cost is Π_i (2R_i/L_i + 1) exponentials.
//!
//! **Late times.** R_i grows as √(κt): t_end = 1e4 at κ = 1 would be ~10¹⁰ images per particle
//! in 3D, and κt = 1e300 (legal in a scene) ~10¹⁵⁰. Poisson summation gives the same periodic
//! sum over the reciprocal lattice, k_i = m_i/L_i:
//! Σ_n e^{−(y+nL)ᵀΣ⁻¹(y+nL)} = π^{ν/2} (det Σ)^{1/2}/V · Σ_k e^{−π² kᵀΣk} cos(2π k·y),
//! whose terms are below e^{−C} outside |k_i| ≤ √(C (Σ⁻¹)_ii)/π. That box shrinks as κt grows
//! ((Σ⁻¹)_ii = (1 − b̂_i²)/σ² + b̂_i²/(σ² + 4κt|b|²)), so whichever of the two boxes holds
//! fewer points is summed: the cost stays bounded for every t.

use std::f64::consts::PI;

/// ln(10¹⁷): images whose Gaussian exponent exceeds this are below 1e-17 of A.
pub const LN_CUTOFF: f64 = 39.143_946_580_898_08;

/// Exact periodic Gaussian pulse under K = κ b bᵀ.
///
/// `t0` is the background T₀, `amplitude` A, `sigma` σ, `b` the field direction, the box is
/// `[box_lo, box_lo + box_len)` on the first `dim` axes, centre c = box_lo + box_len/2. Needs
/// t ≥ 0, κ ≥ 0, σ > 0, box_len > 0.
#[allow(clippy::too_many_arguments)] // the argument list is the module's published contract
pub fn exact(
    x: [f64; 3],
    t: f64,
    t0: f64,
    amplitude: f64,
    sigma: f64,
    kappa: f64,
    b: [f64; 3],
    box_lo: [f64; 3],
    box_len: [f64; 3],
    dim: usize,
) -> f64 {
    let blob = Blob::new(x, t, sigma, kappa, b, box_lo, box_len, dim);
    let (lo, hi) = blob.image_box();
    let waves = blob.wave_box();
    // In f64: at huge κt or tiny σ the saturated i64 bounds would overflow.
    let (mut image_count, mut wave_count) = (1.0, 1.0);
    for i in 0..blob.dim {
        image_count *= hi[i] as f64 - lo[i] as f64 + 1.0;
        wave_count *= 2.0 * waves[i] + 1.0;
    }
    if image_count <= 0.0 {
        // No image within reach on some axis: every term is below e^{−C} (and the loops over
        // the other axes, however long, would add nothing).
        return t0;
    }
    if image_count.min(wave_count) > MAX_TERMS {
        return f64::NAN;
    }
    if wave_count < image_count {
        t0 + amplitude * blob.wave_sum(waves.map(|w| w as i64))
    } else {
        t0 + amplitude * blob.image_sum(lo, hi)
    }
}

/// One evaluation of [`exact`]: the pulse's Σ = σ²I + 4t κ b bᵀ and the point's offset y from
/// the centre, with the two ways to sum its periodic images.
struct Blob {
    dim: usize,
    /// σ².
    s2: f64,
    /// 4κt.
    spread: f64,
    b: [f64; 3],
    /// b/|b| on the first `dim` axes (zero if b is).
    bhat: [f64; 3],
    /// σ² + 4κt|b|², the variance along b.
    s_par: f64,
    /// y = x − c.
    d: [f64; 3],
    box_len: [f64; 3],
}

impl Blob {
    #[allow(clippy::too_many_arguments)]
    fn new(
        x: [f64; 3],
        t: f64,
        sigma: f64,
        kappa: f64,
        b: [f64; 3],
        box_lo: [f64; 3],
        box_len: [f64; 3],
        dim: usize,
    ) -> Blob {
        let dim = dim.min(3);
        let mut b2 = 0.0;
        for i in 0..dim {
            b2 += b[i] * b[i];
        }
        let bn = b2.sqrt();
        let mut bhat = [0.0; 3];
        let mut d = [0.0; 3];
        for i in 0..dim {
            if bn > 0.0 {
                bhat[i] = b[i] / bn;
            }
            d[i] = x[i] - (box_lo[i] + 0.5 * box_len[i]);
        }
        let s2 = sigma * sigma;
        // κ·t first: at t = 0 that is 0 for any finite κ (4·1e308 would be ∞, and ∞·0 NaN).
        let spread = 4.0 * (kappa * t);
        Blob {
            dim,
            s2,
            spread,
            b,
            bhat,
            s_par: s2 + spread * b2,
            d,
            box_len,
        }
    }

    /// The images n with |y_i + n_i L_i| ≤ √(C Σ_ii) on every axis (module doc), as lo..=hi.
    fn image_box(&self) -> ([i64; 3], [i64; 3]) {
        let (mut lo, mut hi) = ([0i64; 3], [0i64; 3]);
        for i in 0..self.dim {
            let b2 = if self.b[i] == 0.0 {
                0.0
            } else {
                self.spread * self.b[i] * self.b[i]
            };
            let reach = (LN_CUTOFF * (self.s2 + b2)).sqrt();
            (lo[i], hi[i]) = images_within(self.d[i], reach, self.box_len[i]);
        }
        (lo, hi)
    }

    /// The reciprocal box's half-widths, from Σ⁻¹'s diagonal (1 − b̂_i²)/σ² + b̂_i²/s_par
    /// (1 − b̂_i² as the sum of the other b̂_j², which cannot round below 0).
    fn wave_box(&self) -> [f64; 3] {
        let mut waves = [0.0; 3];
        for i in 0..self.dim {
            let across: f64 = (0..self.dim)
                .filter(|&j| j != i)
                .map(|j| self.bhat[j] * self.bhat[j])
                .sum();
            let across = if self.bhat == [0.0; 3] { 1.0 } else { across };
            let along = self.bhat[i] * self.bhat[i];
            let inv_ii = across / self.s2
                + if along == 0.0 {
                    0.0
                } else {
                    along / self.s_par
                };
            waves[i] = wave_reach(self.box_len[i], inv_ii);
        }
        waves
    }

    /// (T − T₀)/A summed over the images lo..=hi:
    /// (σ^{2ν}/det Σ)^{1/2} Σ_n e^{−(y+nL)ᵀΣ⁻¹(y+nL)}.
    fn image_sum(&self, lo: [i64; 3], hi: [i64; 3]) -> f64 {
        let bhat = self.bhat;
        let exponent = |y: [f64; 3]| {
            let xi = bhat[0] * y[0] + bhat[1] * y[1] + bhat[2] * y[2];
            let mut p2 = 0.0;
            for i in 0..3 {
                let p = y[i] - xi * bhat[i];
                p2 += p * p;
            }
            p2 / self.s2 + xi * xi / self.s_par
        };
        let mut sum = 0.0;
        for n0 in lo[0]..=hi[0] {
            for n1 in lo[1]..=hi[1] {
                for n2 in lo[2]..=hi[2] {
                    let n = [n0 as f64, n1 as f64, n2 as f64];
                    let mut y = [0.0; 3];
                    for i in 0..self.dim {
                        y[i] = self.d[i] + n[i] * self.box_len[i];
                    }
                    sum += (-exponent(y)).exp();
                }
            }
        }
        (self.s2 / self.s_par).sqrt() * sum
    }

    /// (T − T₀)/A summed over the waves |m_i| ≤ `waves[i]` (Poisson, module doc):
    /// (πσ²)^{ν/2}/V Σ_k e^{−π² kᵀΣk} cos(2πk·y), kᵀΣk = σ²|k|² + 4κt (b·k)².
    fn wave_sum(&self, waves: [i64; 3]) -> f64 {
        let mut volume = 1.0;
        for i in 0..self.dim {
            volume *= self.box_len[i];
        }
        let mut sum = 0.0;
        for m0 in -waves[0]..=waves[0] {
            for m1 in -waves[1]..=waves[1] {
                for m2 in -waves[2]..=waves[2] {
                    let m = [m0 as f64, m1 as f64, m2 as f64];
                    let (mut k2, mut bk, mut phase) = (0.0, 0.0, 0.0);
                    for i in 0..self.dim {
                        let k = m[i] / self.box_len[i];
                        k2 += k * k;
                        bk += self.b[i] * k;
                        phase += k * self.d[i];
                    }
                    // The waves ⊥ b survive any κt: their 4κt (b·k)² must be 0, not ∞·0.
                    let along = if bk == 0.0 {
                        0.0
                    } else {
                        self.spread * bk * bk
                    };
                    let q = self.s2 * k2 + along;
                    sum += (-PI * PI * q).exp() * (2.0 * PI * phase).cos();
                }
            }
        }
        (PI * self.s2).powf(0.5 * self.dim as f64) / volume * sum
    }
}

/// The reciprocal box's half-width M on an axis of length `len`: |m/len| ≤ √(C inv_ii)/π, where
/// inv_ii is that axis's diagonal entry of Σ⁻¹ (module doc).
fn wave_reach(len: f64, inv_ii: f64) -> f64 {
    (len * (LN_CUTOFF * inv_ii).sqrt() / PI).floor()
}

/// Beyond this many terms per point (images or waves, whichever is fewer) the exact pulse is
/// not evaluated and is NaN: only a σ far below the particle spacing with a late time gets
/// there (σ = 0.2 in a box of 2 needs at most 39³ waves in 3D), and a hang in the exact
/// solution would stall `check` and every snapshot.
pub const MAX_TERMS: f64 = 1e7;

/// The images n with |d + n L| ≤ `reach` on one axis, as the range lo..=hi.
fn images_within(d: f64, reach: f64, len: f64) -> (i64, i64) {
    (
        ((-reach - d) / len).ceil() as i64,
        ((reach - d) / len).floor() as i64,
    )
}

/// Exact periodic Gaussian pulse under K = κ I (the radiation_diffusion pulse): with
/// S = σ² + 4κt the blob factorises over the axes, T − T₀ = A Π_i (σ²/S)^½ Σ_n exp(−(y_i + n L_i)²/S),
/// each axis summed over the images within √(C S) (C = [`LN_CUTOFF`]). Same arguments as
/// [`exact`] without b.
#[allow(clippy::too_many_arguments)]
pub fn exact_isotropic(
    x: [f64; 3],
    t: f64,
    t0: f64,
    amplitude: f64,
    sigma: f64,
    kappa: f64,
    box_lo: [f64; 3],
    box_len: [f64; 3],
    dim: usize,
) -> f64 {
    let s2 = sigma * sigma;
    // κ·t first: at t = 0 that is 0 for any finite κ (4·1e308 would be ∞, and ∞·0 NaN).
    let s = s2 + 4.0 * (kappa * t);
    let reach = (LN_CUTOFF * s).sqrt();
    let mut product = 1.0;
    for i in 0..dim.min(3) {
        let d = x[i] - (box_lo[i] + 0.5 * box_len[i]);
        let len = box_len[i];
        let (lo, hi) = images_within(d, reach, len);
        let waves = wave_reach(len, 1.0 / s);
        let (image_count, wave_count) = (hi as f64 - lo as f64 + 1.0, 2.0 * waves + 1.0);
        if image_count.min(wave_count) > MAX_TERMS {
            return f64::NAN;
        }
        product *= if wave_count < image_count {
            // Poisson: (σ²/S)^½ Σ_n e^{−(d+nL)²/S} = √(πσ²)/L Σ_m e^{−π²m²S/L²} cos(2πmd/L)
            // (module doc), the m = 0 term 1 even where S is ∞.
            let waves = waves as i64;
            let sum: f64 = (-waves..=waves)
                .filter(|&m| m != 0)
                .map(|m| {
                    let k = m as f64 / len;
                    (-PI * PI * k * k * s).exp() * (2.0 * PI * k * d).cos()
                })
                .sum();
            (PI * s2).sqrt() / len * (1.0 + sum)
        } else {
            let images: f64 = (lo..=hi)
                .map(|n| {
                    let y = d + n as f64 * len;
                    (-y * y / s).exp()
                })
                .sum();
            (s2 / s).sqrt() * images
        };
    }
    t0 + amplitude * product
}

#[cfg(test)]
#[path = "pulse_tests.rs"]
mod tests;
