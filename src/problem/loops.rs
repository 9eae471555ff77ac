//! Perpendicular numerical diffusion on circular field lines, "loops" (docs/theory.md §6.5).
//!
//! Box [−1, 1]², b = φ̂, κ_∥ = 1, κ_⊥ = 0, T = 1 + 0.1 exp(−(r − r₀)²/(2σ²)) (r in the x–y
//! plane; standard r₀ = 0.5, σ = 0.1). T is constant along every field line, so the exact
//! solution never changes: any spread in r is numerical perpendicular diffusion.
//!
//! The leak is measured by the radial second moment of the excess,
//! s² = Σ V (T − 1)(r − r₀)² / Σ V (T − 1), and κ_⊥,eff = (s²(t) − s²(0)) / (2t).
//! Why 2t: under ∂T/∂t = κ_⊥ r⁻¹ ∂_r(r ∂_r T), integrating by parts (with the weight r of the
//! area element), d/dt ∫(T − 1)(r − r₀)² r dr = 2κ_⊥ [∫(T − 1) r dr + ∫(T − 1)(r − r₀) dr];
//! the first bracket is the conserved excess and the second vanishes for a profile symmetric
//! about r₀ (up to the e^{−r₀²/(2σ²)} tail at r = 0), so ds²/dt = 2κ_⊥: variance grows as 2κt.

/// Background temperature.
pub const T_BACKGROUND: f64 = 1.0;
/// Amplitude of the Gaussian ring.
pub const AMPLITUDE: f64 = 0.1;
/// Standard ring radius.
pub const R0: f64 = 0.5;
/// Standard ring width.
pub const SIGMA: f64 = 0.1;
/// Standard parallel conductivity.
pub const KAPPA_PAR: f64 = 1.0;

/// Initial (and exact, at all t) field: 1 + 0.1 exp(−(r − r₀)²/(2σ²)), r = √(x² + y²).
pub fn initial(x: [f64; 3], r0: f64, sigma: f64) -> f64 {
    let r = x[0].hypot(x[1]);
    let u = (r - r0) / sigma;
    T_BACKGROUND + AMPLITUDE * (-0.5 * u * u).exp()
}

/// s² = Σ V (T − 1)(r − r₀)² / Σ V (T − 1) over the particles (`r` the cylindrical radii,
/// `volume` V = m/ρ, `t_field` T). NaN if the excess Σ V (T − 1) is zero.
///
/// # Panics
/// If the three slices differ in length.
pub fn second_moment(r: &[f64], volume: &[f64], t_field: &[f64], r0: f64) -> f64 {
    assert_eq!(r.len(), volume.len(), "r and volume lengths differ");
    assert_eq!(r.len(), t_field.len(), "r and t_field lengths differ");
    let mut num = 0.0;
    let mut den = 0.0;
    for ((&ri, &vi), &ti) in r.iter().zip(volume).zip(t_field) {
        let excess = vi * (ti - T_BACKGROUND);
        num += excess * (ri - r0) * (ri - r0);
        den += excess;
    }
    num / den
}

/// κ_⊥,eff = (s²(t) − s²(0)) / (2t).
pub fn kappa_perp_eff(s2_now: f64, s2_initial: f64, t: f64) -> f64 {
    (s2_now - s2_initial) / (2.0 * t)
}

/// κ_∥ / κ_⊥,eff, the figure of merit (larger is better).
///
/// Returns `f64::INFINITY` when κ_⊥,eff ≤ 0 (no measurable leak, or a spread that shrank,
/// which round-off or a non-diffusive scheme can give); a NaN κ_⊥,eff gives NaN.
pub fn kappa_ratio(kappa_par: f64, kappa_perp_eff: f64) -> f64 {
    if kappa_perp_eff <= 0.0 {
        f64::INFINITY
    } else {
        kappa_par / kappa_perp_eff
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = f64::EPSILON;

    #[test]
    fn initial_values() {
        assert_eq!(initial([0.5, 0.0, 0.0], R0, SIGMA), 1.1);
        assert_eq!(initial([0.0, -0.5, 0.0], R0, SIGMA), 1.1);
        // r = r₀ ± σ: 1 + 0.1 e^{−1/2}; the z component is ignored. The radius 0.3²+0.4² → 0.5
        // and the subtraction are good to a few ulps: 4ε.
        let want = 1.0 + 0.1 * (-0.5f64).exp();
        for x in [[0.36, 0.48, 7.0], [0.0, 0.4, 0.0], [-0.6, 0.0, 0.0]] {
            let v = initial(x, R0, SIGMA);
            assert!((v - want).abs() < 4.0 * EPS, "{x:?}: {v}");
        }
    }

    /// Cell centres of an n × n grid on [−a, a]², with radius and cell volume.
    fn grid(n: usize, a: f64) -> (Vec<[f64; 3]>, Vec<f64>, Vec<f64>) {
        let dx = 2.0 * a / n as f64;
        let mut pos = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                pos.push([-a + (i as f64 + 0.5) * dx, -a + (j as f64 + 0.5) * dx, 0.0]);
            }
        }
        let r = pos.iter().map(|x| x[0].hypot(x[1])).collect();
        (pos, r, vec![dx * dx; n * n])
    }

    #[test]
    fn second_moment_of_gaussian_ring() {
        // For T − 1 = a g(r − r₀), g even, s² = ∫ g u² (r₀ + u) du / ∫ g (r₀ + u) du = σ² (the
        // odd moments vanish), up to the cut-off tails: at r = 0 the ring is e^{−12.5} ≈ 4e-6 of
        // its peak and the box edge at 2 is 15σ away. The midpoint rule on a field that is
        // smooth (to the e^{−12.5} kink at r = 0) and negligible at the box edge is spectrally
        // accurate with 800² cells (h = σ/20): the residual is the r = 0 tail, ~1e-6 relative.
        // Measured: 3.0e-7 relative; asserted 1e-5.
        let (pos, r, vol) = grid(800, 2.0);
        let t: Vec<f64> = pos.iter().map(|&x| initial(x, R0, SIGMA)).collect();
        let s2 = second_moment(&r, &vol, &t, R0);
        assert!((s2 - SIGMA * SIGMA).abs() < 1e-5 * SIGMA * SIGMA, "{s2}");
    }

    #[test]
    fn recovers_a_known_perpendicular_diffusivity() {
        // Synthetic leak: the ring after perpendicular diffusion (large-r₀ approximation) is
        // 1 + 0.1 (σ/σ_t) e^{−(r−r₀)²/(2σ_t²)}, σ_t² = σ² + 2κ_⊥t. Its s² is σ_t² (previous
        // test), so κ_perp_eff returns κ_⊥, up to the tail cut off below r = 0: it holds
        // erfc(r₀/(√2σ_t))/2 ≈ 2e-5 of the excess at (r − r₀)² ≳ r₀² ≈ 17σ_t², shifting s² by
        // ≲ 4e-4 relative, and s²(t) − s²(0) is 1/3 of s²(t): ≲ 1.2e-3 on κ. Measured 7e-5;
        // asserted 2e-3.
        let (kappa_perp, time) = (2.5e-3, 1.0);
        let st2 = SIGMA * SIGMA + 2.0 * kappa_perp * time;
        let (pos, r, vol) = grid(800, 2.0);
        let t0: Vec<f64> = pos.iter().map(|&x| initial(x, R0, SIGMA)).collect();
        let t1: Vec<f64> = r
            .iter()
            .map(|&ri| 1.0 + 0.1 * (SIGMA / st2.sqrt()) * (-(ri - R0).powi(2) / (2.0 * st2)).exp())
            .collect();
        let s2_0 = second_moment(&r, &vol, &t0, R0);
        let s2_1 = second_moment(&r, &vol, &t1, R0);
        let k = kappa_perp_eff(s2_1, s2_0, time);
        assert!((k - kappa_perp).abs() < 2e-3 * kappa_perp, "{k}");
        let ratio = kappa_ratio(KAPPA_PAR, k);
        assert!((ratio - 400.0).abs() < 0.8, "{ratio}");
    }

    #[test]
    fn moment_ignores_background_and_volume_scale() {
        // Particles at T = 1 add nothing; scaling every V by a constant cancels.
        let r = [0.4, 0.5, 0.62, 0.9];
        let v = [1.0, 2.0, 0.5, 3.0];
        let t = [1.05, 1.1, 1.02, 1.0];
        let s2 = second_moment(&r, &v, &t, 0.5);
        let want = (0.05 * 0.01 + 1.0 * 0.1 * 0.0 + 0.5 * 0.02 * 0.0144) / (0.05 + 0.2 + 0.01);
        assert!((s2 - want).abs() < 1e-14, "{s2} vs {want}");
        let v2: Vec<f64> = v.iter().map(|x| 7.0 * x).collect();
        assert!((second_moment(&r, &v2, &t, 0.5) - s2).abs() < 1e-15);
        assert!(second_moment(&r, &v, &[1.0; 4], 0.5).is_nan());
    }

    #[test]
    fn kappa_formulae() {
        // 0.012 − 0.01 is inexact in binary: a few ulps of 0.012.
        assert!((kappa_perp_eff(0.012, 0.01, 0.5) - 0.002).abs() < 4.0 * EPS * 0.012);
        assert_eq!(kappa_ratio(1.0, 0.004), 250.0);
        assert_eq!(kappa_ratio(1.0, 0.0), f64::INFINITY);
        assert_eq!(kappa_ratio(1.0, -1e-9), f64::INFINITY);
        assert!(kappa_ratio(1.0, f64::NAN).is_nan());
    }
}
