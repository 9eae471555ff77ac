//! Tests of [`super`]: the pulse's profiles, PDE residuals and conservation, and the image and
//! wave sums against brute force.

use super::*;
use std::f64::consts::PI;

#[test]
fn the_isotropic_pulse_is_the_field_aligned_one_in_1d_and_solves_the_heat_equation_in_2d() {
    // 1D: K = κ x̂x̂ᵀ is κ I, so both formulas sum the same images (to a few ε).
    for &t in &[0.0, 0.3, 3.0] {
        for &x in &[-0.9, -0.2, 0.0, 0.45] {
            let p = [x, 0.0, 0.0];
            let a = exact_isotropic(p, t, 1.0, 0.5, 0.1, 0.01, LO, LEN, 1);
            let b = exact(p, t, 1.0, 0.5, 0.1, 0.01, [1.0, 0.0, 0.0], LO, LEN, 1);
            assert!((a - b).abs() < 8.0 * EPS * 1.5, "t {t} x {x}: {a} vs {b}");
        }
    }
    // 2D: ∂T/∂t = κ∇²T by central differences (h = 1e-3, τ = 1e-3). Truncation: κh²/6·|∂⁴T|
    // + τ²/6·|T_ttt| ≤ A(κh²/6·12/S² + τ²/6·κ³·120/S³) with S ≥ σ² = 0.01: ≈ 2e-4 A/… on
    // this scale; round-off 8ε/h²·κ + 2ε/τ ≈ 1e-12. Bound 1e-3 of the rate scale A κ/S.
    let (amp, sigma, kappa) = (0.5, 0.1, 0.01);
    let (h, tau) = (1e-3, 1e-3);
    let f = |x: f64, y: f64, t: f64| {
        exact_isotropic([x, y, 0.0], t, 1.0, amp, sigma, kappa, LO, LEN, 2)
    };
    for &(x, y, t) in &[(0.05, -0.02, 0.2), (0.9, 0.95, 0.5), (-0.1, 0.12, 1.0)] {
        let dt = (f(x, y, t + tau) - f(x, y, t - tau)) / (2.0 * tau);
        let lap = (f(x + h, y, t) + f(x - h, y, t) + f(x, y + h, t) + f(x, y - h, t)
            - 4.0 * f(x, y, t))
            / (h * h);
        let scale = amp * kappa / (sigma * sigma);
        assert!(
            (dt - kappa * lap).abs() < 1e-3 * scale,
            "({x}, {y}, {t}): {dt} vs {}",
            kappa * lap
        );
    }
}

/// The image sum of the module doc by brute force over |n_i| ≤ 20 (every image the tests'
/// parameters leave out is below e^{−(2·20 − 1)²/(σ² + 4κt)} ≈ e^{−124} at 4κt ≤ 12).
fn brute_force(x: [f64; 3], t: f64, sigma: f64, kappa: f64, b: [f64; 3], dim: usize) -> f64 {
    let (t0, amp) = (1.0, 0.5);
    let s2 = sigma * sigma;
    let spread = 4.0 * kappa * t;
    let b2: f64 = b[..dim].iter().map(|v| v * v).sum();
    let s_par = s2 + spread * b2;
    let range = |i: usize| if i < dim { -20..=20 } else { 0..=0 };
    let mut sum = 0.0;
    for n0 in range(0) {
        for n1 in range(1) {
            for n2 in range(2) {
                let n = [n0, n1, n2];
                let mut y = [0.0; 3];
                for i in 0..dim {
                    y[i] = x[i] - (LO[i] + 0.5 * LEN[i]) + n[i] as f64 * LEN[i];
                }
                // yᵀΣ⁻¹y with Σ⁻¹ = I/σ² − spread b bᵀ/(σ² s_par) (Sherman–Morrison).
                let by: f64 = (0..dim).map(|i| b[i] * y[i]).sum();
                let yy: f64 = y.iter().map(|v| v * v).sum();
                sum += (-(yy / s2 - spread * by * by / (s2 * s_par))).exp();
            }
        }
    }
    t0 + amp * (s2 / s_par).sqrt() * sum
}

#[test]
fn image_and_wave_sums_are_the_same_function() {
    // Each box holds every term above e^{−C} = 1e-17 (module doc), so the two sums of one
    // point differ by the dropped terms (≤ 1e-17 each, a few thousand of them) and the
    // round-off of ≤ 27³ terms of ≤ 1: 1e-12. Here both are summed whatever their counts,
    // in 1D–3D, for unit, non-unit, axis-aligned and zero b; a wrong b_z, m₂ or Σ in the
    // wave sum would be off by far more.
    let directions = [
        ([0.6, 0.0, 0.8], 3),
        ([0.3, -0.7, 1.2], 3),
        ([0.0, 0.0, 1.0], 3),
        ([0.0; 3], 3),
        ([0.75f64.sqrt(), 0.5, 0.0], 2),
        ([1.0, 0.0, 0.0], 1),
    ];
    for &(b, dim) in &directions {
        for &(sigma, t) in &[(0.3, 1.0), (0.3, 30.0), (0.6, 5.0)] {
            for &x in &[[0.05, -0.3, 0.2], [0.9, 0.95, -0.7]] {
                let blob = Blob::new(x, t, sigma, 0.01, b, LO, LEN, dim);
                let (lo, hi) = blob.image_box();
                let waves = blob.wave_box().map(|w| w as i64);
                let (a, w) = (blob.image_sum(lo, hi), blob.wave_sum(waves));
                assert!(
                    (a - w).abs() < 1e-12,
                    "b {b:?} {dim}D σ {sigma} t {t} x {x:?}: {a} vs {w}"
                );
            }
        }
    }
}

#[test]
fn image_and_reciprocal_sums_agree_and_late_times_finish() {
    // The code sums whichever of the image and reciprocal boxes is smaller. σ = 0.1 at
    // κt ≤ 0.3 takes the images; σ = 0.5 at κt = 3 takes the waves in 1D (3 against 22
    // images), in 2D at 30° (117 against 209) and for b = ŷ (45 against 88), and the
    // isotropic pulse's axes; the 3D anisotropic cases stay on the images here (the next
    // test compares the two sums there directly). Every case must be the brute-force
    // image sum to its round-off (≤ 41³ terms of ≤ 1, relative 1e-12). A wrong Poisson
    // prefactor, phase or Σ would be off by O(1e-3) or more.
    let b30 = [0.75f64.sqrt(), 0.5, 0.0];
    let directions = [
        (b30, 2),
        ([0.6, 0.0, 0.8], 3),
        ([1.0, 0.0, 0.0], 1),
        ([0.0, 1.0, 0.0], 2),
        ([0.0, 0.0, 1.0], 3),
        ([0.0; 3], 2),
    ];
    let cases = [
        (0.1, 0.01),
        (0.1, 0.5),
        (0.1, 30.0),
        (0.5, 50.0),
        (0.5, 100.0),
        (0.5, 300.0),
    ];
    for &(sigma, t) in &cases {
        for &x in &[[0.05, -0.3, 0.2], [0.9, 0.95, -0.7], [-0.4, 0.1, 0.0]] {
            for &(b, dim) in &directions {
                let got = exact(x, t, 1.0, 0.5, sigma, 0.01, b, LO, LEN, dim);
                let want = brute_force(x, t, sigma, 0.01, b, dim);
                assert!(
                    (got - want).abs() < 1e-12,
                    "σ {sigma} t {t} b {b:?} {dim}D: {got} vs {want}"
                );
            }
            let iso = exact_isotropic(x, t, 1.0, 0.5, sigma, 0.01, LO, LEN, 3);
            let want = brute_isotropic(x, t, sigma, 0.01);
            assert!(
                (iso - want).abs() < 1e-12,
                "isotropic σ {sigma} t {t}: {iso} vs {want}"
            );
        }
    }
    // κt = 1e300: the images would be ~10¹⁵⁰ per axis. Every wave but k ⊥ b has died. For
    // the isotropic pulse that leaves the mean T₀ + A(πσ²)^{3/2}/V. For b at 30° in the
    // x-y plane (tan 30° irrational: no k in that plane is ⊥ b but 0) the waves along z
    // survive: uniform in x-y, the unspread Gaussian in z, T₀ + A πσ²/(L_x L_y) Σ_n
    // e^{−(z + nL)²/σ²} (Poisson back). Both to round-off of a few terms near 1.
    let x = [0.3, 0.1, -0.2];
    let mean3 = 1.0 + 0.5 * (PI * 0.01f64).powf(1.5) / (LEN[0] * LEN[1] * LEN[2]);
    let late = exact_isotropic(x, 1e300, 1.0, 0.5, 0.1, 1.0, LO, LEN, 3);
    assert!((late - mean3).abs() < 1e-15, "{late} vs {mean3}");
    let z_images: f64 = (-3..=3)
        .map(|n| (-(x[2] + n as f64 * LEN[2]).powi(2) / 0.01).exp())
        .sum();
    let sheet = 1.0 + 0.5 * PI * 0.01 / (LEN[0] * LEN[1]) * z_images;
    let late = exact(x, 1e300, 1.0, 0.5, 0.1, 1.0, b30, LO, LEN, 3);
    assert!((late - sheet).abs() < 1e-15, "{late} vs {sheet}");
    // σ = 1e-300 (σ² underflows to 0: a pulse without heat) gives T₀ without summing
    // ~10³⁰⁰ waves, and a σ whose waves and images both pass MAX_TERMS is NaN, not a hang.
    assert_eq!(
        exact_isotropic(x, 1.0, 1.0, 0.5, 1e-300, 0.01, LO, LEN, 3),
        1.0
    );
    assert_eq!(exact(x, 1.0, 1.0, 0.5, 1e-300, 0.01, b30, LO, LEN, 3), 1.0);
    // At z = 0.2 from the centre no z-image of a σ = 1e-4 sheet is within reach: T₀.
    assert_eq!(exact(x, 1e300, 1.0, 0.5, 1e-4, 1.0, b30, LO, LEN, 3), 1.0);
    assert!(exact([0.3, 0.1, 0.0], 1e300, 1.0, 0.5, 1e-4, 1.0, b30, LO, LEN, 3).is_nan());
}

/// The isotropic pulse by brute force: the product over axes of the 1D image sums.
fn brute_isotropic(x: [f64; 3], t: f64, sigma: f64, kappa: f64) -> f64 {
    let s2 = sigma * sigma;
    let s = s2 + 4.0 * kappa * t;
    let mut product = 1.0;
    for i in 0..3 {
        let d = x[i] - (LO[i] + 0.5 * LEN[i]);
        let images: f64 = (-20..=20)
            .map(|n| (-(d + n as f64 * LEN[i]).powi(2) / s).exp())
            .sum();
        product *= (s2 / s).sqrt() * images;
    }
    1.0 + 0.5 * product
}

const EPS: f64 = f64::EPSILON;
/// Cramér's inequality: |H_n(u)| e^{−u²/2} ≤ 1.086435 √(2ⁿ n!).
const CRAMER: f64 = 1.086435;

fn factorial(n: u32) -> f64 {
    (1..=n).map(f64::from).product()
}

const LO: [f64; 3] = [-1.0, -1.0, -1.0];
const LEN: [f64; 3] = [2.0, 2.0, 2.0];

fn angled(theta: f64) -> [f64; 3] {
    [theta.cos(), theta.sin(), 0.0]
}

#[test]
fn pde_residual_along_b() {
    // ∂T/∂t = ∇·(κ b bᵀ ∇T) = κ (b·∇)²T for constant unit b. (b·∇)²T is the second
    // derivative along the line x + ξ b, taken by a central difference in ξ (step h); ∂T/∂t
    // by a central difference in t (step τ).
    // Bounds: along b each image is A·amp·e^{−p²/σ²}·e^{−ξ²/S}, S = σ² + 4κt, so
    // |∂_ξᵐ| ≤ A S^{−m/2} C √(2ᵐ m!) e^{−|y|²/(2S)} (Cramér; e^{−p²/σ²} ≤ e^{−p²/(2S)}), and
    // the image sum Σ e^{−|y_n|²/(2S)} ≤ Π_i (1 + √(2πS)/L_i) (unimodal sums). Truncation:
    // κ h²/12 · M4 + τ²/6 · κ³ M6 (T_ttt = κ³ ∂_ξ⁶T), S at t − τ for S^{−m/2} and t + τ for
    // the image count; round-off 4δκ/h² + δ/τ with δ = 16ε|T|.
    let (t0, amp, sigma, kappa) = (10.0, 2.0, 0.15, 0.01);
    let (h, tau) = (2e-3, 1e-2);
    let delta = 16.0 * EPS * (t0 + amp);
    let mut worst_rel: f64 = 0.0;
    for dim in 2..=3 {
        let b = if dim == 2 {
            angled(PI / 6.0)
        } else {
            let v = [1.0_f64, 2.0, -0.5];
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            [v[0] / n, v[1] / n, v[2] / n]
        };
        for &t in &[0.5, 5.0, 50.0] {
            let s_lo = sigma * sigma + 4.0 * kappa * (t - tau);
            let s_hi = sigma * sigma + 4.0 * kappa * (t + tau);
            let images: f64 = (0..dim)
                .map(|i| 1.0 + (2.0 * PI * s_hi).sqrt() / LEN[i])
                .product();
            let m_bound = |m: u32| {
                amp * s_lo.powf(-(m as f64) / 2.0)
                    * CRAMER
                    * (2f64.powi(m as i32) * factorial(m)).sqrt()
                    * images
            };
            let tol = kappa * h * h / 12.0 * m_bound(4)
                + tau * tau / 6.0 * kappa.powi(3) * m_bound(6)
                + 4.0 * delta * kappa / (h * h)
                + delta / tau;
            let f = |x: [f64; 3], t: f64| exact(x, t, t0, amp, sigma, kappa, b, LO, LEN, dim);
            let along = |x: [f64; 3], s: f64| [x[0] + s * b[0], x[1] + s * b[1], x[2] + s * b[2]];
            for &x in &[
                [0.0, 0.0, 0.0],
                [0.1, -0.05, 0.02],
                [0.9, 0.85, -0.9],
                [-0.3, 0.2, 0.1],
            ] {
                let tt = (f(x, t + tau) - f(x, t - tau)) / (2.0 * tau);
                let ss = (f(along(x, h), t) - 2.0 * f(x, t) + f(along(x, -h), t)) / (h * h);
                let r = tt - kappa * ss;
                assert!(r.abs() < tol, "dim {dim} t {t} x {x:?}: {r} > {tol}");
                worst_rel = worst_rel.max(r.abs() / tol);
            }
        }
    }
    // Measured: worst |residual| 7.0e-5, at most 0.24 of its tolerance.
    assert!(worst_rel < 1.0);
}

#[test]
fn heat_is_conserved() {
    // ∫_box (T − T₀) = A (√π σ)^dim at all t (the peak factor (σ²/S)^{1/2} exactly pays for
    // the spread along b, and the periodic images tile ℝ^dim). The integrand is smooth and
    // periodic; the midpoint rule errs by aliased Fourier modes, |k| ≥ 2πN/L, damped by
    // e^{−kᵀΣk/4} ≤ e^{−σ²π²N²/4}: with σ = 0.2, L = 2 and N ≥ 40, < e^{−150}. Left:
    // round-off (≈ 16ε per value, summed over N^dim values) and the dropped images
    // (each < 1e-17 A): 1e-12 relative covers both.
    let (t0, amp, sigma, kappa) = (1.0, 3.0, 0.2, 0.01);
    for (dim, n) in [(1, 200), (2, 100), (3, 40)] {
        let b = if dim == 1 {
            [1.0, 0.0, 0.0]
        } else {
            [0.6, 0.8, 0.0]
        };
        let want = amp * (PI.sqrt() * sigma).powi(dim as i32);
        let dx = 2.0 / n as f64;
        let cell = dx.powi(dim as i32);
        let ny = if dim >= 2 { n } else { 1 };
        let nz = if dim >= 3 { n } else { 1 };
        for &t in &[0.0, 1.0, 30.0, 300.0] {
            let mut total = 0.0;
            for i in 0..n {
                for j in 0..ny {
                    for k in 0..nz {
                        let c = |m: usize| -1.0 + (m as f64 + 0.5) * dx;
                        let mut x = [c(i), c(j), c(k)];
                        for v in x.iter_mut().skip(dim) {
                            *v = 0.0;
                        }
                        let v = exact(x, t, t0, amp, sigma, kappa, b, LO, LEN, dim);
                        total += (v - t0) * cell;
                    }
                }
            }
            assert!(
                (total - want).abs() < 1e-12 * want,
                "dim {dim} t {t}: {total} vs {want}"
            );
        }
    }
}

#[test]
fn b_along_x_changes_only_x() {
    // b = x̂: T − T₀ = A f(x, t) g(y) with g(y) = Σ_m e^{−(y + 2m)²/σ²} fixed in time. So the
    // profile in y, normalised by its value at y = 0, is the same at every t and x
    // (a ratio of two sums good to ≈ 16ε: 1e-12 relative), and the marginal ∫(T − T₀) dx
    // at fixed y does not change (midpoint rule, spectrally accurate as above: 1e-12).
    // T₀ = 0 so that the far tails (T − T₀ ~ 1e-11 at y = 0.99) are not lost to cancellation.
    let (t0, amp, sigma, kappa) = (0.0, 2.0, 0.2, 0.01);
    let b = [1.0, 0.0, 0.0];
    let f = |x: f64, y: f64, t: f64| exact([x, y, 0.0], t, t0, amp, sigma, kappa, b, LO, LEN, 2);
    let n = 100;
    let dx = 2.0 / n as f64;
    for &y in &[0.0, 0.1, 0.3, 0.7, 0.99] {
        let ratio0 = (f(0.0, y, 0.0) - t0) / (f(0.0, 0.0, 0.0) - t0);
        let marginal = |t: f64| {
            (0..n)
                .map(|i| (f(-1.0 + (i as f64 + 0.5) * dx, y, t) - t0) * dx)
                .sum::<f64>()
        };
        let m0 = marginal(0.0);
        for &t in &[0.5, 5.0, 50.0] {
            for &x in &[0.0, 0.2, -0.6, 0.95] {
                let ratio = (f(x, y, t) - t0) / (f(x, 0.0, t) - t0);
                assert!(
                    (ratio - ratio0).abs() < 1e-12 * ratio0.max(1e-300),
                    "y {y} t {t} x {x}"
                );
            }
            let m = marginal(t);
            assert!((m - m0).abs() < 1e-12 * m0, "y {y} t {t}: {m} vs {m0}");
        }
    }
    // Along x it does change: the peak falls, here by at least the single-blob factor.
    let fall = (f(0.0, 0.0, 5.0) - t0) / (f(0.0, 0.0, 0.0) - t0);
    assert!(fall < 0.9, "{fall}");
}

#[test]
fn single_blob_profiles() {
    // A box of side 100 puts every image beyond e^{−(50/σ)²}: one blob. Along b the profile
    // is A (σ²/S)^{1/2} e^{−ξ²/S}, S = σ² + 4κt; across b it is the peak times e^{−s²/σ²}
    // (unchanged shape). Closed forms vs the function: a few ulps, tolerance 1e-13.
    let (t0, amp, sigma, kappa, t): (f64, f64, f64, f64, f64) = (0.0, 1.0, 0.1, 0.02, 3.0);
    let lo = [-50.0; 3];
    let len = [100.0; 3];
    let b = angled(0.4);
    let perp = [-b[1], b[0], 0.0];
    let s = sigma * sigma + 4.0 * kappa * t;
    let peak = (sigma * sigma / s).sqrt();
    let at = |v: [f64; 3], a: f64| [a * v[0], a * v[1], a * v[2]];
    for &a in &[0.0, 0.05, 0.2, 0.5] {
        let along = exact(at(b, a), t, t0, amp, sigma, kappa, b, lo, len, 2);
        let want = amp * peak * (-a * a / s).exp();
        assert!((along - want).abs() < 1e-13, "along {a}: {along} vs {want}");
        let across = exact(at(perp, a), t, t0, amp, sigma, kappa, b, lo, len, 2);
        let want = amp * peak * (-a * a / (sigma * sigma)).exp();
        assert!(
            (across - want).abs() < 1e-13,
            "across {a}: {across} vs {want}"
        );
    }
    // The same peak factor in 1D and 3D (b aligned with the first axis).
    for dim in [1, 3] {
        let v = exact(
            [0.0; 3],
            t,
            t0,
            amp,
            sigma,
            kappa,
            [1.0, 0.0, 0.0],
            lo,
            len,
            dim,
        );
        assert!((v - amp * peak).abs() < 1e-13, "dim {dim}: {v}");
    }
    // t = 0: the plain Gaussian.
    let v = exact(
        [0.03, 0.04, 0.0],
        0.0,
        5.0,
        2.0,
        sigma,
        kappa,
        b,
        lo,
        len,
        2,
    );
    assert!((v - 5.0 - 2.0 * (-0.25f64).exp()).abs() < 1e-13, "{v}");
}
