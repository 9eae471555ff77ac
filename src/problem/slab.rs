//! Angled slab on the periodic line (docs/theory.md §6.2, AthenaPK `aniso_therm_cond_step` convention).
//!
//! Periodic x ∈ [−1, 1), T = 12 for 0 < x ≤ 1 and 10 otherwise, K = κ b bᵀ with b at angle θ to
//! x. T depends on x only, so ∇·(K∇T) = κ b_x² ∂²T/∂x² = κ cos²θ ∂²T/∂x²: the step diffuses
//! with D = κ cos²θ. One hot interval (0, 1) of height 2 evolves as
//! erf(x/w) − erf((x − 1)/w) with w = √(4 D t); summing the periodic images (period 2),
//!
//! T(x, t) = 10 + Σ_{n∈ℤ} [erf((x − 2n)/w) − erf((x − 1 − 2n)/w)],  w = √(4 κ t cos²θ).
//!
//! **Stopping rule.** With x wrapped into [−1, 1), image n covers the interval
//! [x − 1 − 2n, x − 2n], whose distance from the origin grows with |n|, so the image terms
//! (each a non-negative Gaussian mass) decrease monotonically in |n| on each side. The n = 0
//! term is taken, then the pair ±m for m = 1, 2, … until the pair adds less than 1e-17; each
//! term is computed from `erfc` on the side of the tail so that small terms keep their
//! relative accuracy.
//!
//! AthenaPK's three-term form 11 + erf(x/w) − erf((x−1)/w) − erf((x+1)/w) keeps n = 0 and half
//! of n = −1 (it replaces erf((x + 2)/w) by 1): it is not periodic and is off by ≈ erfc(1/w)
//! at x = ±1 (0.0253 at κ = 0.01, t = 10, θ = 0; see the tests).

/// Background (cold) temperature.
pub const T_COLD: f64 = 10.0;
/// Hot temperature on (0, 1].
pub const T_HOT: f64 = 12.0;
/// Added image pairs below this are dropped.
pub const IMAGE_CUTOFF: f64 = 1e-17;
/// |cos θ| below this is treated as exactly 0: the f64 nearest π/2 has cos ≈ 6.1e-17, and
/// θ = 90° must give the unchanged step.
pub const COS_ZERO: f64 = 1e-15;

/// x wrapped into the half-open period (−1, 1], matching the half-open hot interval (0, 1].
fn wrap_upper(x: f64) -> f64 {
    let y = x - 2.0 * ((x - 1.0) / 2.0).ceil();
    if y <= -1.0 {
        y + 2.0
    } else {
        y
    }
}

/// x wrapped into [−1, 1).
fn wrap_lower(x: f64) -> f64 {
    let y = x - 2.0 * ((x + 1.0) / 2.0).floor();
    if y >= 1.0 {
        y - 2.0
    } else {
        y
    }
}

/// erf(hi) − erf(lo) for hi ≥ lo, written with erfc on the tail side so that a tail interval
/// keeps its relative accuracy.
fn erf_diff(hi: f64, lo: f64) -> f64 {
    if lo >= 0.0 {
        libm::erfc(lo) - libm::erfc(hi)
    } else if hi <= 0.0 {
        libm::erfc(-hi) - libm::erfc(-lo)
    } else {
        libm::erf(hi) - libm::erf(lo)
    }
}

/// Initial step: 12 for 0 < x ≤ 1, 10 for −1 < x ≤ 0, extended with period 2.
///
/// On the periodic line x = −1 and x = 1 are the same point; this function wraps x into
/// (−1, 1] so that the hot interval is the half-open (0, 1] of docs/theory.md §6.2, and x = −1 (≡ 1)
/// is hot. (A lattice of 2N evenly spaced points then has exactly N hot ones.)
pub fn initial(x: f64) -> f64 {
    if wrap_upper(x) > 0.0 {
        T_HOT
    } else {
        T_COLD
    }
}

/// Exact periodic solution T = 10 + Σ_n [erf((x − 2n)/w) − erf((x − 1 − 2n)/w)],
/// w = √(4 κ t cos²θ).
///
/// x may lie outside [−1, 1): it is wrapped first. w = 0 (t = 0, κ = 0 or θ = 90°, with
/// |cos θ| < [`COS_ZERO`] counted as 0) returns [`initial`]. Needs t ≥ 0, κ ≥ 0.
///
/// The image sum needs about 3 w + 1 pairs (a pair is below 1e-17 once (2m − 1)/w > 5.9), so
/// a huge w (κt = 1e307 is legal in a scene) would take forever. Beyond [`FOURIER_FROM`] the
/// same function is summed as its Fourier series instead,
/// T = 11 + Σ_{k odd} 4/(kπ) sin(kπx) e^{−(kπw)²/4} (mode k decays as e^{−D k²π² t} and
/// D t = w²/4), whose terms fall faster the larger w is: at most two are needed.
pub fn exact(x: f64, t: f64, kappa: f64, theta_rad: f64) -> f64 {
    let c = theta_rad.cos();
    let cos2 = if c.abs() < COS_ZERO { 0.0 } else { c * c };
    // Before w: 4κ at κ = 1e308 is ∞, and ∞·0 would make the t = 0 field NaN.
    if t == 0.0 || kappa == 0.0 || cos2 == 0.0 {
        return initial(x);
    }
    let w = (4.0 * (kappa * t) * cos2).sqrt();
    let xw = wrap_lower(x);
    if w > FOURIER_FROM {
        fourier_sum(xw, w)
    } else {
        image_sum(xw, w)
    }
}

/// Above this w the Fourier series is summed, below it the image sum: at w = 1 the images
/// need 4 pairs and the series 2 terms (the 5th mode's e^{−(5π/2)²} ≈ 2e-27 is dropped).
pub const FOURIER_FROM: f64 = 1.0;

/// The image sum of [`exact`] for 0 < w ≤ [`FOURIER_FROM`], x wrapped into [−1, 1). The pair
/// count is bounded, so a NaN w ends too (an unbounded loop on a NaN w was the hang that CI
/// found); 40 pairs is ten times what w = 1 needs.
fn image_sum(xw: f64, w: f64) -> f64 {
    let image = |n: f64| erf_diff((xw - 2.0 * n) / w, (xw - 1.0 - 2.0 * n) / w);
    let mut sum = image(0.0);
    for m in 1..=40 {
        let m = f64::from(m);
        let pair = image(m) + image(-m);
        sum += pair;
        if pair.abs() < IMAGE_CUTOFF {
            break;
        }
    }
    T_COLD + sum
}

/// The Fourier series of [`exact`] for w > [`FOURIER_FROM`]: odd modes k until the next
/// mode's amplitude 4/(kπ) e^{−(kπw)²/4} is below [`IMAGE_CUTOFF`].
fn fourier_sum(xw: f64, w: f64) -> f64 {
    use std::f64::consts::PI;
    let mean = 0.5 * (T_COLD + T_HOT);
    let mut sum = 0.0;
    for k in (1..=15).step_by(2) {
        let kpi = f64::from(k) * PI;
        let amplitude = 4.0 / kpi * (-(kpi * w).powi(2) / 4.0).exp();
        if amplitude < IMAGE_CUTOFF {
            break;
        }
        sum += amplitude * (kpi * xw).sin();
    }
    mean + sum
}

/// AthenaPK's three-term form 11 + erf(x/w) − erf((x−1)/w) − erf((x+1)/w) (not periodic;
/// kept for the comparison in docs/theory.md §6.2). w = 0 returns [`initial`].
pub fn athena_three_term(x: f64, t: f64, kappa: f64, theta_rad: f64) -> f64 {
    let c = theta_rad.cos();
    let cos2 = if c.abs() < COS_ZERO { 0.0 } else { c * c };
    let w = (4.0 * kappa * t * cos2).sqrt();
    if w == 0.0 {
        return initial(x);
    }
    11.0 + libm::erf(x / w) - libm::erf((x - 1.0) / w) - libm::erf((x + 1.0) / w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    const EPS: f64 = f64::EPSILON;
    /// Cramér's inequality: |H_n(u)| e^{−u²/2} ≤ 1.086435 √(2ⁿ n!) for the Hermite polynomials.
    const CRAMER: f64 = 1.086435;

    fn factorial(n: u32) -> f64 {
        (1..=n).map(f64::from).product()
    }

    /// Bound on |∂ᵐT/∂xᵐ| for m ≥ 1. dᵐ/du^m erf(u) = ±(2/√π) H_{m−1}(u) e^{−u²}, and by
    /// Cramér |H_{m−1} e^{−u²}| ≤ C √(2^{m−1}(m−1)!) e^{−u²/2}. The images of each erf family
    /// sit at spacing 2/w in u; a unimodal sum is at most its maximum plus the integral over
    /// the spacing: Σ e^{−u_n²/2} ≤ 1 + √(2π) w/2. Two families (the ±erf).
    fn deriv_bound(m: u32, w: f64) -> f64 {
        let hermite = CRAMER * (2f64.powi(m as i32 - 1) * factorial(m - 1)).sqrt();
        let images = 1.0 + (2.0 * PI).sqrt() * w / 2.0;
        2.0 * (2.0 / PI.sqrt()) * hermite * images / w.powi(m as i32)
    }

    #[test]
    fn pde_residual() {
        // ∂T/∂t = D ∂²T/∂x², D = κ cos²θ, checked by central differences (h in x, τ in t):
        // truncation ≤ D h²/12 max|T_xxxx| + τ²/6 max|T_ttt| with T_ttt = D³ T_xxxxxx, plus
        // round-off 4δ D/h² + δ/τ with δ = 16ε·12 (the sum is good to a few ulps of 12).
        // deriv_bound gives the derivative bounds (w evaluated at t − τ, the smallest).
        let kappa = 0.01;
        let (h, tau) = (2e-3, 2e-2);
        let delta = 16.0 * EPS * T_HOT;
        let mut worst_rel: f64 = 0.0;
        for &theta in &[0.0, PI / 6.0, PI / 3.0, 2.5] {
            let d = kappa * theta.cos().powi(2);
            for &t in &[1.0, 10.0, 50.0] {
                let w_min = (4.0 * d * (t - tau)).sqrt();
                let tol = d * h * h / 12.0 * deriv_bound(4, w_min)
                    + tau * tau / 6.0 * d.powi(3) * deriv_bound(6, w_min)
                    + 4.0 * delta * d / (h * h)
                    + delta / tau;
                for i in 0..41 {
                    let x = -1.0 + 0.05 * i as f64;
                    let f = |x: f64, t: f64| exact(x, t, kappa, theta);
                    let tt = (f(x, t + tau) - f(x, t - tau)) / (2.0 * tau);
                    let xx = (f(x + h, t) - 2.0 * f(x, t) + f(x - h, t)) / (h * h);
                    let r = tt - d * xx;
                    assert!(r.abs() < tol, "θ {theta} t {t} x {x}: residual {r} > {tol}");
                    worst_rel = worst_rel.max(r.abs() / tol);
                }
            }
        }
        // Measured: worst |residual| 7.4e-5 (t = 1, θ = 60°, tol 3.5e-4); at most 0.28 of its
        // tolerance anywhere. The balanced terms are D|T_xx| ~ 1e-2 … 1 at these points, so a
        // wrong w (cos θ for cos²θ, or 2Dt for 4Dt) leaves residuals far above the tolerances
        // (3.5e-4 at t = 1 down to 6e-8 at t = 50).
        assert!(worst_rel < 1.0);
    }

    #[test]
    fn periodic_and_wrapped() {
        // The image sum is periodic with period 2; arguments outside [−1, 1) are wrapped. The
        // wrap x + 2k → x loses at most 2 ulps of |x + 2k| ≤ 22, and |T_x| ≤ 2·(2/√π)/w ≈ 3.6
        // at t = 10, so the two evaluations agree to ≈ 3.6 · 22 · 4ε + 16ε·12 ≈ 1e-13.
        let (kappa, t, theta) = (0.01, 10.0, 0.3);
        for i in 0..40 {
            let x = -1.0 + 0.05 * i as f64 + 0.013;
            let base = exact(x, t, kappa, theta);
            for &k in &[-10.0, -1.0, 1.0, 10.0] {
                let other = exact(x + 2.0 * k, t, kappa, theta);
                assert!(
                    (base - other).abs() < 1e-13,
                    "x {x}, shift {k}: {base} vs {other}"
                );
            }
            assert_eq!(initial(x), initial(x + 2.0));
            assert_eq!(initial(x), initial(x - 6.0));
        }
        // Continuity across the seam x = ±1: T(1⁻) and T(−1⁺) agree to O(h |T_x|).
        let gap = exact(1.0 - 1e-9, t, kappa, theta) - exact(-1.0 + 1e-9, t, kappa, theta);
        assert!(gap.abs() < 1e-8, "{gap}");
    }

    #[test]
    fn initial_step_and_degenerate_w() {
        assert_eq!(initial(0.5), 12.0);
        assert_eq!(initial(1.0), 12.0);
        assert_eq!(initial(-1.0), 12.0); // ≡ x = 1 on the periodic line
        assert_eq!(initial(0.0), 10.0);
        assert_eq!(initial(-0.5), 10.0);
        assert_eq!(initial(2.5), 12.0);
        // w = 0: t = 0, or θ = 90° (cos(π/2) ≈ 6e-17 in f64 is treated as 0): the step itself.
        for i in 0..41 {
            let x = -1.0 + 0.05 * i as f64;
            assert_eq!(exact(x, 0.0, 0.01, 0.0), initial(x));
            assert_eq!(exact(x, 10.0, 0.01, FRAC_PI_2), initial(x));
            assert_eq!(exact(x, 10.0, 0.01, -FRAC_PI_2), initial(x));
        }
    }

    #[test]
    fn symmetries() {
        // Shifting by 1 swaps hot and cold: T(x) + T(x + 1) = 22 at all t. The step is also
        // even about x = 1/2: T(1/2 + y) = T(1/2 − y). Both hold termwise for the image sum;
        // the evaluations agree to the sum's round-off (≈ 16ε·12 each), tolerance 1e-13.
        for &t in &[0.5, 10.0, 300.0] {
            for i in 0..40 {
                let x = -1.0 + 0.05 * i as f64 + 0.007;
                let s = exact(x, t, 0.01, 0.2) + exact(x + 1.0, t, 0.01, 0.2);
                assert!((s - 22.0).abs() < 1e-13, "t {t} x {x}: {s}");
                let y = x + 1.0;
                let e = exact(0.5 + y, t, 0.01, 0.2) - exact(0.5 - y, t, 0.01, 0.2);
                assert!(e.abs() < 1e-13, "t {t} y {y}: {e}");
            }
        }
    }

    #[test]
    fn heat_is_conserved() {
        // ∫_{−1}^{1} T dx = 2·10 + 1·2 = 22 at all t. For t > 0 T is smooth and periodic, and
        // the N-point midpoint rule errs only by the aliased Fourier modes m = N, 2N, …, whose
        // coefficients are ≤ e^{−D π² N² t}: with N = 1000 and D t ≥ 1e-4 that is < e^{−980}.
        // What remains is round-off: N terms each good to ≈ 16ε·12, summed: ≲ 22 · 1e-13.
        // At t = 0 the cell centres avoid the steps and 500 + 500 cells give 22 exactly.
        let n = 1000;
        let dx = 2.0 / n as f64;
        for &t in &[0.0, 0.01, 1.0, 10.0, 100.0, 1e4] {
            let total: f64 = (0..n)
                .map(|i| exact(-1.0 + (i as f64 + 0.5) * dx, t, 0.01, 0.0) * dx)
                .sum();
            assert!((total - 22.0).abs() < 22.0 * 1e-13, "t {t}: {total}");
        }
    }

    #[test]
    fn late_time_mean() {
        // As t → ∞ every image spreads to a uniform 1/2 of its height-2 interval: T → 11.
        // At w = 100 the leading Fourier mode left is (4/π) e^{−π² D t} ≈ e^{−24674}: 0.
        let t = 2.5e5; // w = √(4·0.01·t) = 100
        for &x in &[-0.9, 0.0, 0.3, 0.99] {
            let v = exact(x, t, 0.01, 0.0);
            assert!((v - 11.0).abs() < 1e-12, "{v}");
        }
    }

    #[test]
    fn image_sum_and_fourier_series_agree_where_they_meet() {
        // Both sums are the same function; around the switch w = 1 both converge to below
        // 1e-17 per dropped term, so they differ by their round-off only: a dozen terms each
        // good to a few ulps of 12, tolerance 1e-13. A wrong exponent (kπw/2 for (kπw)²/4) or
        // a wrong amplitude would differ by ≥ 1e-3 here.
        for &w in &[0.6, 0.8, 1.0, 1.2, 1.6] {
            for i in 0..40 {
                let x = -1.0 + 0.05 * i as f64 + 0.011;
                let (a, b) = (image_sum(x, w), fourier_sum(x, w));
                assert!((a - b).abs() < 1e-13, "w {w} x {x}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn huge_and_non_finite_w_finish() {
        // κ = 1e308 or t = 1e300 are legal in a scene: w = 1e154 or ∞ is the late-time mean
        // 11 to the bit (every mode's e^{−(kπw)²/4} is 0). A NaN w must return, not loop.
        for &(t, kappa) in &[(10.0, 1e308), (1e300, 0.01), (1e300, 1e300)] {
            assert_eq!(exact(0.3, t, kappa, 0.0), 11.0);
        }
        // The case CI hit: `check` evaluates the field at t = 0 with κ = 1e308, where
        // 4κ·t·cos²θ was ∞·0 = NaN and the old unbounded image loop never ended.
        for &x in &[-0.7, 0.3, 1.0] {
            assert_eq!(exact(x, 0.0, 1e308, 0.0), initial(x));
            assert_eq!(exact(x, 10.0, 1e308, FRAC_PI_2), initial(x));
        }
        assert!(image_sum(0.3, f64::NAN).is_nan());
        assert!(exact(0.3, 1.0, f64::NAN, 0.0).is_nan());
    }

    #[test]
    fn athena_three_term_discrepancy() {
        // At x = 1 the difference (image sum) − (three-term) is exactly
        // erfc(1/w) − erfc(2/w) − erfc(3/w) + (|n| ≥ 2 images), so its size is erfc(1/w) to
        // within erfc(2/w) + erfc(3/w) + … ≈ 8e-6 at w = √0.4 (κ = 0.01, t = 10, θ = 0). At
        // x = −1 the sign flips (the three-term form is not periodic; the image sum is).
        let (kappa, t): (f64, f64) = (0.01, 10.0);
        let w: f64 = (4.0 * kappa * t).sqrt();
        let predicted = libm::erfc(1.0 / w);
        let d_plus = exact(1.0, t, kappa, 0.0) - athena_three_term(1.0, t, kappa, 0.0);
        let d_minus = exact(-1.0, t, kappa, 0.0) - athena_three_term(-1.0, t, kappa, 0.0);
        let mut max_abs: f64 = 0.0;
        for i in 0..=2000 {
            let x = -1.0 + 1e-3 * i as f64;
            let d = exact(x, t, kappa, 0.0) - athena_three_term(x, t, kappa, 0.0);
            max_abs = max_abs.max(d.abs());
        }
        // Measured: d(+1) = +0.0253396, d(−1) = −0.0253396, max |d| over [−1, 1] = 0.0253396
        // (at the ends), erfc(1/w) = 0.0253473; the gap 7.7e-6 is erfc(2/w).
        assert!((d_plus - predicted).abs() < 2e-5, "{d_plus} vs {predicted}");
        assert!(
            (d_minus + predicted).abs() < 2e-5,
            "{d_minus} vs {predicted}"
        );
        assert!((max_abs - predicted).abs() < 2e-5, "{max_abs}");
        // At x = 1/2 the difference is erfc(1.5/w) − 2 erfc(2.5/w) + … (image n = 1 and the
        // replaced erf(2.5/w)): measured 7.96e-4, within 3 erfc(2.5/w) ≈ 5e-8 of erfc(1.5/w).
        let mid = exact(0.5, t, kappa, 0.0) - athena_three_term(0.5, t, kappa, 0.0);
        let lead = libm::erfc(1.5 / w);
        assert!(
            (mid - lead).abs() < 3.0 * libm::erfc(2.5 / w) + 1e-13,
            "{mid} vs {lead}"
        );
    }
}
