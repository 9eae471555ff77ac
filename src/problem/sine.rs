//! Sine mode under a constant conductivity tensor (docs/theory.md §6.1).
//!
//! For ρ c_v ∂T/∂t = ∇·(K∇T) with constant K, the mode T = T₀ + A sin(k·x) is an eigenfunction:
//! ∇·(K∇ sin(k·x)) = −(k·K·k) sin(k·x), so
//!
//! T(x, t) = T₀ + A sin(k·x) exp(−k·K·k t / (ρ c_v)).
//!
//! On a periodic box of sides L_i the wave vector must be k_i = 2π m_i / L_i.
//!
//! K is stored in Voigt order `[xx, yy, zz, xy, xz, yz]`, so
//! k·K·k = K_xx k_x² + K_yy k_y² + K_zz k_z² + 2 K_xy k_x k_y + 2 K_xz k_x k_z + 2 K_yz k_y k_z.

use crate::conductivity::Sym3;

/// k·K·k for K stored as `[xx, yy, zz, xy, xz, yz]`.
pub fn k_dot_k_k(k: [f64; 3], k_tensor: &Sym3) -> f64 {
    let [xx, yy, zz, xy, xz, yz] = k_tensor.0;
    let diag = xx * k[0] * k[0] + yy * k[1] * k[1] + zz * k[2] * k[2];
    let off = xy * k[0] * k[1] + xz * k[0] * k[2] + yz * k[1] * k[2];
    diag + 2.0 * off
}

/// Decay rate λ = k·K·k / (ρ c_v) of the mode: T − T₀ ∝ exp(−λ t).
pub fn decay_rate(k: [f64; 3], k_tensor: &Sym3, rho_cv: f64) -> f64 {
    k_dot_k_k(k, k_tensor) / rho_cv
}

/// Exact sine mode: T = mean + A sin(k·x) exp(−k·K·k t / (ρ c_v)).
///
/// `k_tensor` is K as `[xx, yy, zz, xy, xz, yz]`; unused components of `x` and `k` are 0.
pub fn exact(
    x: [f64; 3],
    t: f64,
    mean: f64,
    amplitude: f64,
    k: [f64; 3],
    k_tensor: &Sym3,
    rho_cv: f64,
) -> f64 {
    let phase = k[0] * x[0] + k[1] * x[1] + k[2] * x[2];
    let decay = (-decay_rate(k, k_tensor, rho_cv) * t).exp();
    mean + amplitude * phase.sin() * decay
}

/// Exact product mode for a **diagonal** K = diag(`k_diag`):
///
/// T = mean + A Π_{i<dim} sin(k_i x_i) · exp(−Σ_{i<dim} k_i² K_ii t / (ρ c_v)).
///
/// Each factor sin(k_i x_i) is an eigenfunction of K_ii ∂²/∂x_i², and with K diagonal the
/// operator is the sum of these, so the product decays at the sum of the rates. (With
/// off-diagonal K the mixed terms turn sin·sin into cos·cos and the product is not a mode.)
/// Only the first `dim` axes enter.
#[allow(clippy::too_many_arguments)] // the argument list is the module's published contract
pub fn exact_product(
    x: [f64; 3],
    t: f64,
    mean: f64,
    amplitude: f64,
    k: [f64; 3],
    k_diag: [f64; 3],
    rho_cv: f64,
    dim: usize,
) -> f64 {
    let mut shape = 1.0;
    let mut rate = 0.0;
    for i in 0..dim.min(3) {
        shape *= (k[i] * x[i]).sin();
        rate += k[i] * k[i] * k_diag[i];
    }
    mean + amplitude * shape * (-rate * t / rho_cv).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const EPS: f64 = f64::EPSILON;

    /// FD residual of ρc_v T_t − Σ_ij K_ij ∂_i∂_j T at (x, t), steps h (space) and tau (time).
    fn residual(f: &dyn Fn([f64; 3], f64) -> f64, x: [f64; 3], t: f64, kt: &Sym3) -> f64 {
        let (h, tau) = (1e-3, 1e-3);
        let rho_cv = 2.5;
        let tt = (f(x, t + tau) - f(x, t - tau)) / (2.0 * tau);
        let shift = |x: [f64; 3], i: usize, d: f64| {
            let mut y = x;
            y[i] += d;
            y
        };
        let second = |i: usize, j: usize| {
            if i == j {
                let p = f(shift(x, i, h), t);
                let m = f(shift(x, i, -h), t);
                (p - 2.0 * f(x, t) + m) / (h * h)
            } else {
                let pp = f(shift(shift(x, i, h), j, h), t);
                let pm = f(shift(shift(x, i, h), j, -h), t);
                let mp = f(shift(shift(x, i, -h), j, h), t);
                let mm = f(shift(shift(x, i, -h), j, -h), t);
                (pp - pm - mp + mm) / (4.0 * h * h)
            }
        };
        let [xx, yy, zz, xy, xz, yz] = kt.0;
        let div = xx * second(0, 0) + yy * second(1, 1) + zz * second(2, 2);
        let div = div + 2.0 * (xy * second(0, 1) + xz * second(0, 2) + yz * second(1, 2));
        rho_cv * tt - div
    }

    /// A general symmetric positive-definite K with all off-diagonal terms non-zero.
    const KT: Sym3 = Sym3([1.3, 0.7, 0.9, 0.4, -0.25, 0.3]);
    const K: [f64; 3] = [2.0 * PI, -4.0 * PI, 2.0 * PI];

    #[test]
    fn pde_residual_full_tensor() {
        // Truncation bounds (f = A sin(k·x) e^{-λt}, |k|_∞ = 4π, h = τ = 1e-3):
        //  - second and cross differences of a sine are exact up to k_i k_j (u² + v²)/6 with
        //    u = k_i h: |error| ≤ A k∞⁴ h²/3 per entry; Σ|K_ij| (with the factor 2 on the
        //    off-diagonal) = 4.8, k∞⁴ = 2.5e4 → 4.8 · 2.5e4 · 1e-6 / 3 ≈ 0.04 A;
        //  - time: ρc_v τ²/6 |T_ttt| = ρc_v τ² λ³ A/6 with λ = k·K·k/ρc_v = 26.8 → 2.5·1e-6·
        //    1.9e4/6 ≈ 0.008 A;
        //  - round-off: 4 δ Σ|K|/h² + ρc_v δ/τ with δ = 8ε|T| ≈ 6e-15 → ≈ 1e-7.
        // Total ≈ 0.048 A = 0.024. The terms balanced are ρc_v λ A ≈ 67 A; a wrong rate (e.g.
        // dropping the factor 2 on the off-diagonal turns k·K·k = 197 − 130 = 67 into 132)
        // leaves a residual of order 30 A, far above the bound.
        let (mean, amp, rho_cv) = (3.0, 0.5, 2.5);
        let f = |x: [f64; 3], t: f64| exact(x, t, mean, amp, K, &KT, rho_cv);
        let lambda = decay_rate(K, &KT, rho_cv);
        let k_inf: f64 = 4.0 * PI;
        let sum_k: f64 = KT.0[..3].iter().map(|v| v.abs()).sum::<f64>()
            + 2.0 * KT.0[3..].iter().map(|v| v.abs()).sum::<f64>();
        let h: f64 = 1e-3;
        let delta = 8.0 * EPS * (mean + amp);
        let tol = amp
            * (sum_k * k_inf.powi(4) * h * h / 3.0 + rho_cv * h * h * lambda.powi(3) / 6.0)
            + 4.0 * delta * sum_k / (h * h)
            + rho_cv * delta / h;
        let mut worst: f64 = 0.0;
        for &t in &[0.0, 0.003, 0.01] {
            for &x in &[[0.1, 0.2, 0.3], [0.37, -0.11, 0.05], [0.9, 0.45, -0.6]] {
                let r = residual(&f, x, t, &KT);
                assert!(r.abs() < tol, "residual {r} > {tol} at {x:?}, t {t}");
                worst = worst.max(r.abs());
            }
        }
        // Measured worst residual 2.3e-3 against tol 0.024.
        assert!(worst > 0.0);
    }

    #[test]
    fn rate_matches_rotated_eigen_construction() {
        // Build K = R diag(e) Rᵀ from a rotation R (about axis n by angle α), then
        // k·K·k = Σ e_i (Rᵀk)_i² independently of the Voigt bookkeeping. Both are O(10²) sums of
        // O(10) products: agreement to 1e-12 relative is round-off.
        let e = [0.3, 1.1, 2.0];
        let (alpha, n) = (0.7_f64, [1.0_f64 / 3.0_f64.sqrt(); 3]);
        let (c, s) = (alpha.cos(), alpha.sin());
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let delta = if i == j { 1.0 } else { 0.0 };
                let cross = match (i, j) {
                    (0, 1) => -n[2],
                    (1, 0) => n[2],
                    (0, 2) => n[1],
                    (2, 0) => -n[1],
                    (1, 2) => -n[0],
                    (2, 1) => n[0],
                    _ => 0.0,
                };
                r[i][j] = c * delta + s * cross + (1.0 - c) * n[i] * n[j];
            }
        }
        let kij = |i: usize, j: usize| (0..3).map(|m| r[i][m] * e[m] * r[j][m]).sum::<f64>();
        let kt = Sym3([
            kij(0, 0),
            kij(1, 1),
            kij(2, 2),
            kij(0, 1),
            kij(0, 2),
            kij(1, 2),
        ]);
        let rtk: Vec<f64> = (0..3)
            .map(|m| (0..3).map(|i| r[i][m] * K[i]).sum())
            .collect();
        let want: f64 = (0..3).map(|m| e[m] * rtk[m] * rtk[m]).sum();
        let got = k_dot_k_k(K, &kt);
        assert!((got - want).abs() < 1e-12 * want, "{got} vs {want}");
        // The exact solution decays at exactly this rate: ln((T−T₀)/(T(0)−T₀)) = −λt.
        let x = [0.13, 0.2, 0.3]; // k·x = 0.06π: sin ≠ 0
        let (t, rho_cv) = (0.02, 1.7);
        let ratio = (exact(x, t, 1.0, 1.0, K, &kt, rho_cv) - 1.0)
            / (exact(x, 0.0, 1.0, 1.0, K, &kt, rho_cv) - 1.0);
        let lambda = -ratio.ln() / t;
        assert!((lambda - want / rho_cv).abs() < 1e-10 * want, "{lambda}");
    }

    #[test]
    fn initial_value_and_mean() {
        // t = 0 is the plain sine; the mode averages to `mean` over a period (midpoint rule on
        // a periodic trigonometric polynomial is exact to round-off).
        let kt = Sym3([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        let k = [PI, 0.0, 0.0];
        assert_eq!(exact([0.5, 0.0, 0.0], 0.0, 2.0, 3.0, k, &kt, 1.0), 5.0);
        let n = 64;
        let avg: f64 = (0..n)
            .map(|i| {
                exact(
                    [-1.0 + (i as f64 + 0.5) * 2.0 / n as f64, 0.0, 0.0],
                    0.3,
                    2.0,
                    3.0,
                    k,
                    &kt,
                    1.0,
                )
            })
            .sum::<f64>()
            / n as f64;
        assert!((avg - 2.0).abs() < 1e-14, "{avg}");
    }

    #[test]
    fn product_mode_residual_and_1d_agreement() {
        // Diagonal K: same truncation bound as the full-tensor test with only the diagonal
        // terms (cross differences unused): A Σ K_ii k∞⁴ h²/12 + ρc_v A λ³ τ²/6 + round-off.
        let kd = [0.8, 1.5, 0.6];
        let kt = Sym3([kd[0], kd[1], kd[2], 0.0, 0.0, 0.0]);
        let k = [2.0 * PI, 2.0 * PI, 4.0 * PI];
        let (mean, amp, rho_cv) = (1.0, 2.0, 2.5);
        let h: f64 = 1e-3;
        for dim in 1..=3 {
            let f = |x: [f64; 3], t: f64| exact_product(x, t, mean, amp, k, kd, rho_cv, dim);
            let lambda: f64 = (0..dim).map(|i| k[i] * k[i] * kd[i]).sum::<f64>() / rho_cv;
            let k_inf: f64 = (0..dim).map(|i| k[i].abs()).fold(0.0, f64::max);
            let sum_k: f64 = kd[..dim].iter().sum();
            let delta = 8.0 * EPS * (mean + amp);
            let tol = amp
                * (sum_k * k_inf.powi(4) * h * h / 12.0 + rho_cv * h * h * lambda.powi(3) / 6.0)
                + 4.0 * delta * sum_k / (h * h)
                + rho_cv * delta / h;
            let mut kt_dim = kt;
            for i in dim..3 {
                kt_dim[i] = 0.0;
            }
            for &x in &[[0.1, 0.2, 0.3], [0.37, -0.11, 0.05]] {
                let r = residual(&f, x, 0.004, &kt_dim);
                assert!(r.abs() < tol, "dim {dim}: residual {r} > {tol}");
            }
        }
        // In 1D the product mode is the plain mode with k = (k_x, 0, 0).
        let k1 = [k[0], 0.0, 0.0];
        for &x0 in &[0.1, 0.33, -0.7] {
            let x = [x0, 0.4, 0.9];
            let a = exact_product(x, 0.01, mean, amp, k, kd, rho_cv, 1);
            let b = exact(x, 0.01, mean, amp, k1, &kt, rho_cv);
            assert!((a - b).abs() < 4.0 * EPS * (mean + amp), "{a} vs {b}");
        }
    }
}
