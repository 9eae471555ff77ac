//! Diffusion along circular field lines: the ring of Parrish & Stone (2005) and Sharma &
//! Hammett (2007), AthenaPK convention (docs/theory.md §6.4).
//!
//! Periodic box [−1, 1]², b = φ̂, κ_∥ = 0.01, κ_⊥ = 0. Initially T = 12 in the patch
//! 0.5 < r < 0.7, |φ| < π/12 (φ = atan2(y, x)), T = 10 elsewhere. With K = κ φ̂φ̂ᵀ,
//! φ̂·∇T = r⁻¹ ∂T/∂φ and ∇·(φ̂ f) = r⁻¹ ∂f/∂φ, so each circle evolves on its own:
//!
//! ∂T/∂t = (κ/r²) ∂²T/∂φ².
//!
//! The patch is a box of width w = π/6 in φ; its Fourier series on [−π, π) is
//! w/(2π) + Σ_{n≥1} (2 sin(n w/2)/(nπ)) cos(nφ), and each mode decays as e^{−κn²t/r²}:
//!
//! T = 10 + 2 [w/(2π) + Σ_{n≥1} 2 sin(n w/2)/(nπ) cos(nφ) exp(−κ n² t / r²)]  (0.5 < r < 0.7),
//! T = 10 elsewhere.
//!
//! As t → ∞, T → 10 + 2w/(2π) = 10 + 1/6 in the annulus ([`late_time_reference`]). At
//! t = 200 (the usual end time) the slowest mode is still e^{−κt/r²} ≈ 0.017 at r = 0.7, so
//! the exact solution there differs from the late-time reference (mean |difference| over the
//! box 2.3e-4 on a 256² grid; see the tests).

use std::f64::consts::PI;

/// Background temperature.
pub const T_BACKGROUND: f64 = 10.0;
/// Temperature inside the initial patch.
pub const T_PATCH: f64 = 12.0;
/// Inner radius of the annulus.
pub const R_INNER: f64 = 0.5;
/// Outer radius of the annulus.
pub const R_OUTER: f64 = 0.7;
/// Angular width of the patch, w = π/6 (|φ| < π/12).
pub const WIDTH: f64 = PI / 6.0;
/// Parallel conductivity of the standard problem.
pub const KAPPA_PAR: f64 = 0.01;
/// Usual end time.
pub const T_END: f64 = 200.0;
/// Fourier modes whose decay factor is below this are dropped.
pub const MODE_CUTOFF: f64 = 1e-17;
/// Largest mode number summed (reached only when κt/r² < 3.9e-9, i.e. ln 1e17 / N_MAX²).
pub const N_MAX: u32 = 100_000;

/// Grid L1 references (Balsara, Tilley & Howk 2008): (cells a side, mean |T − T_ref|).
pub const GRID_L1: [(usize, f64); 4] = [(32, 0.0407), (64, 0.0326), (128, 0.0237), (256, 0.0150)];
/// Grid L2 references (Balsara, Tilley & Howk 2008): (cells a side, RMS of T − T_ref).
pub const GRID_L2: [(usize, f64); 4] = [(32, 0.0526), (64, 0.0443), (128, 0.0343), (256, 0.0264)];

fn radius(x: [f64; 3]) -> f64 {
    x[0].hypot(x[1])
}

/// 0.5 < r < 0.7 (the same set as |r − 0.6| < 0.1, written so that r = 0.5 and r = 0.7 are
/// excluded in floating point too).
fn in_annulus(r: f64) -> bool {
    r > R_INNER && r < R_OUTER
}

/// What lies outside the annulus at the end of a ring run ([`leak`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Leak {
    /// Σ_{r ∉ (0.5, 0.7)} V_a (T_a − 10): undershoots below 10 cancel heat that leaked out.
    pub signed: f64,
    /// Σ_{r ∉ (0.5, 0.7)} V_a |T_a − 10|: neither cancels the other.
    pub abs: f64,
    /// Σ_{r ∉ (0.5, 0.7)} V_a max(T_a − 10, 0): the heat found outside, undershoots left
    /// out. A scheme that keeps T ≥ 10 has all three equal; for one that undershoots, the
    /// signed sum is this heat less the undershoots, so it reads small where the scheme
    /// both leaks and undershoots.
    pub heat: f64,
}

/// [`Leak`] of the field `t`. In 3D (the ring extruded along z) each is per unit length in
/// z, so it compares with 2D's.
pub fn leak(set: &crate::particles::ParticleSet, t: &[f64]) -> Leak {
    let length = if set.dim() == 3 {
        set.domain.len[2]
    } else {
        1.0
    };
    let mut sums = [0.0; 3];
    for a in (0..set.len()).filter(|&a| !in_annulus(radius(set.position(a)))) {
        let e = set.volume(a) * (t[a] - T_BACKGROUND);
        sums[0] += e;
        sums[1] += e.abs();
        sums[2] += e.max(0.0);
    }
    Leak {
        signed: sums[0] / length,
        abs: sums[1] / length,
        heat: sums[2] / length,
    }
}

/// Initial condition: 12 where 0.5 < r < 0.7 and |φ| < π/12, else 10.
pub fn initial(x: [f64; 3]) -> f64 {
    let phi = x[1].atan2(x[0]);
    if in_annulus(radius(x)) && phi.abs() < WIDTH / 2.0 {
        T_PATCH
    } else {
        T_BACKGROUND
    }
}

/// Exact solution (Fourier series in φ) inside 0.5 < r < 0.7, 10 elsewhere.
///
/// t = 0 returns [`initial`] (the series converges only conditionally there). For t > 0 the
/// modes n = 1, 2, … are summed until exp(−κn²t/r²) < 1e-17 or n = [`N_MAX`]; the dropped
/// tail is then below Σ_{n>N} (4/(nπ)) e^{−κn²t/r²}. Needs t ≥ 0.
pub fn exact(x: [f64; 3], t: f64, kappa: f64) -> f64 {
    if t == 0.0 {
        return initial(x);
    }
    let r = radius(x);
    if !in_annulus(r) {
        return T_BACKGROUND;
    }
    let phi = x[1].atan2(x[0]);
    let rate = kappa * t / (r * r);
    let mut sum = WIDTH / (2.0 * PI);
    for n in 1..=N_MAX {
        let nf = f64::from(n);
        let decay = (-rate * nf * nf).exp();
        if decay < MODE_CUTOFF {
            break;
        }
        let coeff = 2.0 * (nf * WIDTH / 2.0).sin() / (nf * PI);
        sum += coeff * (nf * phi).cos() * decay;
    }
    T_BACKGROUND + (T_PATCH - T_BACKGROUND) * sum
}

/// The step reference of the grid studies: 10 + 1/6 inside 0.5 < r < 0.7, 10 elsewhere
/// (the t → ∞ limit of [`exact`]).
pub fn late_time_reference(x: [f64; 3]) -> f64 {
    if in_annulus(radius(x)) {
        T_BACKGROUND + (T_PATCH - T_BACKGROUND) * WIDTH / (2.0 * PI)
    } else {
        T_BACKGROUND
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = f64::EPSILON;

    fn polar(r: f64, phi: f64) -> [f64; 3] {
        [r * phi.cos(), r * phi.sin(), 0.0]
    }

    /// The same solution by the method of images on the circle: diffusivity D = κ/r² in φ,
    /// T = 10 + Σ_m [erf((φ + w/2 + 2πm)/ℓ) − erf((φ − w/2 + 2πm)/ℓ)], ℓ = √(4κt)/r.
    /// (Poisson summation turns this into the Fourier series; it converges fast at small t.)
    fn by_images(r: f64, phi: f64, t: f64, kappa: f64) -> f64 {
        let ell = (4.0 * kappa * t).sqrt() / r;
        let mut sum = 0.0;
        for m in -200..=200 {
            let c = phi + 2.0 * PI * f64::from(m);
            sum += libm::erf((c + WIDTH / 2.0) / ell) - libm::erf((c - WIDTH / 2.0) / ell);
        }
        T_BACKGROUND + sum
    }

    /// Four particles with volumes 1/2 (m = 1, ρ = 2): one inside the annulus (never
    /// counted), one on its inner edge r = 0.5 (outside: the annulus is open), two beyond.
    /// Every number is a sum of halves of small dyadic values, so the sums are exact.
    #[test]
    fn the_leak_separates_the_heat_outside_from_the_undershoots() {
        let domain = crate::particles::PeriodicBox::new(2, [-1.0; 3], [1.0; 3]);
        let positions = [
            polar(0.6, 0.3),
            [0.5, 0.0, 0.0],
            polar(0.3, 1.0),
            polar(0.9, 2.0),
        ];
        let mut set =
            crate::particles::ParticleSet::from_positions(domain, &positions, vec![1.0; 4]);
        set.rho = vec![2.0; 4];
        let t = [11.5, 10.25, 9.5, 10.75];
        let leak = leak(&set, &t);
        // Outside: V (T − 10) = 0.125, −0.25, 0.375.
        assert_eq!(leak.signed, 0.25);
        assert_eq!(leak.abs, 0.75);
        assert_eq!(leak.heat, 0.5);
        // A field at or above the background has the three equal.
        let above = [12.0, 10.25, 10.0, 10.75];
        let l = super::leak(&set, &above);
        assert_eq!((l.signed, l.abs), (l.heat, l.heat));
    }

    #[test]
    fn series_matches_image_sum() {
        // Two independent representations of the same function. The image sum with |m| ≤ 200
        // is complete as long as ℓ ≪ 400π (t ≤ 1e4 here gives ℓ ≤ 40); the series drops
        // modes below 1e-17 with coefficients ≤ 4/π. Round-off: ≲ 1e3 terms of size ≤ 1 in the
        // series and 400 erf differences: 1e-12 absolute is ≈ 50 ulps of 12 with margin.
        for &t in &[1e-3, 0.1, 1.0, 200.0, 1e4] {
            for &r in &[0.51, 0.6, 0.69] {
                for i in 0..48 {
                    let phi = -PI + (i as f64 + 0.37) * PI / 24.0;
                    let a = exact(polar(r, phi), t, KAPPA_PAR);
                    let b = by_images(r, phi, t, KAPPA_PAR);
                    assert!((a - b).abs() < 1e-12, "t {t} r {r} φ {phi}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn late_time_limit() {
        // At t = 1e6 the slowest mode is e^{−κt/r²} ≤ e^{−20408} = 0: exact = 10 + 1/6 to
        // round-off (a handful of ulps), and exactly 10 outside the annulus.
        for i in 0..50 {
            let x = [-0.95 + 0.039 * i as f64, 0.3 - 0.011 * i as f64, 0.0];
            let a = exact(x, 1e6, KAPPA_PAR);
            let b = late_time_reference(x);
            assert!((a - b).abs() < 8.0 * EPS * 12.0, "{x:?}: {a} vs {b}");
        }
        assert!(
            (late_time_reference(polar(0.6, 2.0)) - (10.0 + 1.0 / 6.0)).abs() < 4.0 * EPS * 12.0
        );
        assert_eq!(late_time_reference(polar(0.75, 0.0)), 10.0);
        assert_eq!(late_time_reference(polar(0.5, 0.0)), 10.0);
    }

    #[test]
    fn small_time_close_to_initial() {
        // At t = 1e-3 the diffusion length in φ is ℓ = √(4κt)/r ≤ 0.0124 (r > 0.51). At an
        // angular distance d ≥ 0.05 from both patch edges the nearer edge contributes at most
        // erfc(d/ℓ) ≤ erfc(4.0) ≈ 1.5e-8 (and the far edge and other images much less), plus
        // the round-off of ≈ 1200 series terms (< 1e-12). Near an edge the value is mid-way.
        let t = 1e-3;
        let edge = WIDTH / 2.0;
        let bound = libm::erfc(0.05 / ((4.0 * KAPPA_PAR * t).sqrt() / 0.51)) + 1e-12;
        let mut worst: f64 = 0.0;
        for &r in &[0.51, 0.6, 0.69] {
            for i in 0..720 {
                let phi = -PI + (i as f64 + 0.5) * PI / 360.0;
                if (phi.abs() - edge).abs() < 0.05 {
                    continue;
                }
                let x = polar(r, phi);
                let d = (exact(x, t, KAPPA_PAR) - initial(x)).abs();
                assert!(d < bound, "r {r} φ {phi}: {d} > {bound}");
                worst = worst.max(d);
            }
            let at_edge = exact(polar(r, edge), t, KAPPA_PAR);
            assert!((at_edge - 11.0).abs() < 1e-6, "edge {at_edge}");
        }
        assert!(worst > 0.0);
        // t = 0 is the initial condition itself; outside the annulus nothing ever changes.
        assert_eq!(exact(polar(0.6, 0.1), 0.0, KAPPA_PAR), 12.0);
        assert_eq!(exact(polar(0.3, 0.0), 5.0, KAPPA_PAR), 10.0);
        assert_eq!(exact(polar(0.8, 0.0), 5.0, KAPPA_PAR), 10.0);
        assert_eq!(exact([0.0; 3], 5.0, KAPPA_PAR), 10.0);
    }

    #[test]
    fn pde_residual_in_annulus() {
        // ∂T/∂t = (κ/r²) ∂²T/∂φ² by central differences (h in φ, τ in t), at points off the
        // patch edges. Truncation ≤ (κ/r²) h²/12 M4 + τ²/6 M_ttt with spectral bounds from the
        // series itself: M4 = Σ |c_n| n⁴ e^{−κn²(t−τ)/r²}, M_ttt = Σ |c_n| (κn²/r²)³ e^{…},
        // |c_n| ≤ 4/(nπ) (height 2 included). Round-off: 4δκ/(r²h²) + δ/τ, δ = 64ε·12 for a
        // sum of up to a few hundred terms.
        let (h, tau) = (1e-3, 1e-3);
        let delta = 64.0 * EPS * 12.0;
        for &t in &[0.5, 10.0, 200.0] {
            for &r in &[0.52, 0.6, 0.68] {
                let d = KAPPA_PAR / (r * r);
                let spectral = |p: i32, q: f64| {
                    (1..100_000)
                        .map(|n| {
                            let nf = f64::from(n);
                            4.0 / (nf * PI) * nf.powi(p) * (-d * nf * nf * (t - tau)).exp()
                        })
                        .sum::<f64>()
                        * q
                };
                let tol = d * h * h / 12.0 * spectral(4, 1.0)
                    + tau * tau / 6.0 * spectral(6, d.powi(3))
                    + 4.0 * delta * d / (h * h)
                    + delta / tau;
                for i in 0..24 {
                    let phi = -PI + (i as f64 + 0.3) * PI / 12.0;
                    let f = |phi: f64, t: f64| exact(polar(r, phi), t, KAPPA_PAR);
                    let tt = (f(phi, t + tau) - f(phi, t - tau)) / (2.0 * tau);
                    let pp = (f(phi + h, t) - 2.0 * f(phi, t) + f(phi - h, t)) / (h * h);
                    let res = tt - d * pp;
                    assert!(res.abs() < tol, "t {t} r {r} φ {phi}: {res} > {tol}");
                }
            }
        }
        // Measured: worst |residual| 4.6e-6 (t = 0.5), at most 0.40 of its tolerance. A wrong
        // decay rate (κt/r for κt/r²) fails here by orders of magnitude.
    }

    #[test]
    fn annulus_heat_is_conserved() {
        // ∫∫_annulus (T − 10) r dr dφ = 2 w ∫_{0.5}^{0.7} r dr = 2 (π/6)(0.12) = 0.04π at all t.
        // The M-point midpoint rule in φ integrates cos(nφ) to 0 except n = M, 2M, …, whose
        // total weight is ≤ Σ_j 4/(jMπ) e^{−κ(jM)²t/r²} · 2π; the midpoint rule in r is exact
        // for the linear weight r of the surviving n = 0 term. With M = 2000 and t ≥ 0.5 the
        // aliasing is < e^{−1e3}; round-off of 2000 × 200 terms: 1e-12 relative.
        let want = 2.0 * WIDTH * (R_OUTER * R_OUTER - R_INNER * R_INNER) / 2.0;
        let (nr, nphi) = (200, 2000);
        let dr = (R_OUTER - R_INNER) / nr as f64;
        let dphi = 2.0 * PI / nphi as f64;
        for &t in &[0.5, 10.0, 200.0, 1e5] {
            let mut total = 0.0;
            for i in 0..nr {
                let r = R_INNER + (i as f64 + 0.5) * dr;
                for j in 0..nphi {
                    let phi = -PI + (j as f64 + 0.5) * dphi;
                    total += (exact(polar(r, phi), t, KAPPA_PAR) - 10.0) * r * dr * dphi;
                }
            }
            assert!(
                (total - want).abs() < 1e-12 * want,
                "t {t}: {total} vs {want}"
            );
        }
    }

    #[test]
    fn end_time_differs_from_late_reference() {
        // Informational figure for the verification suite: at t = 200 the exact solution is
        // not yet the step reference. Mean |exact − reference| over the 256² cell centres of
        // [−1, 1]² is dominated by the n = 1 mode 2·(2 sin(w/2)/π) cos φ e^{−κt/r²}; the modes
        // n ≥ 2 change it by at most (annulus area fraction) × Σ_{n≥2} (4/(nπ)) |sin(nw/2)|
        // e^{−κn²t/r²} at r = 0.7 (≈ 5e-9): compare with the n = 1 mode alone to that bound.
        let n = 256;
        let dx = 2.0 / n as f64;
        let mut l1 = 0.0;
        let mut l1_mode1 = 0.0;
        for i in 0..n {
            for j in 0..n {
                let x = [
                    -1.0 + (i as f64 + 0.5) * dx,
                    -1.0 + (j as f64 + 0.5) * dx,
                    0.0,
                ];
                l1 += (exact(x, T_END, KAPPA_PAR) - late_time_reference(x)).abs();
                let r = x[0].hypot(x[1]);
                if r > R_INNER && r < R_OUTER {
                    let decay = (-KAPPA_PAR * T_END / (r * r)).exp();
                    let cos_phi = x[0] / r;
                    l1_mode1 += (4.0 * (WIDTH / 2.0).sin() / PI * cos_phi * decay).abs();
                }
            }
        }
        l1 /= (n * n) as f64;
        l1_mode1 /= (n * n) as f64;
        let frac = PI * (R_OUTER * R_OUTER - R_INNER * R_INNER) / 4.0;
        let d = KAPPA_PAR * T_END / (R_OUTER * R_OUTER);
        let higher: f64 = (2..1000)
            .map(|m| {
                let nf = f64::from(m);
                4.0 / (nf * PI) * (nf * WIDTH / 2.0).sin().abs() * (-d * nf * nf).exp()
            })
            .sum();
        // Measured: l1 = 2.325e-4 (n = 1 alone: the same to 5e-9). Small against the finest
        // grid reference 0.015, so comparing a t = 200 run with the step reference is fair to
        // ≈ 2e-4; the window asserted is ±12% around the measurement.
        assert!(
            (l1 - l1_mode1).abs() < frac * 1.01 * higher + 1e-14,
            "{l1} vs {l1_mode1}"
        );
        assert!(l1 > 2.0e-4 && l1 < 2.6e-4, "{l1}");
    }

    #[test]
    fn grid_reference_tables() {
        // For one error field RMS ≥ mean |·| (Cauchy–Schwarz), and both fall with resolution:
        // a transcription slip in either table would likely break one of these.
        for i in 0..4 {
            assert_eq!(GRID_L1[i].0, GRID_L2[i].0);
            assert_eq!(GRID_L1[i].0, 32 << i);
            assert!(GRID_L2[i].1 >= GRID_L1[i].1);
            if i > 0 {
                assert!(GRID_L1[i].1 < GRID_L1[i - 1].1);
                assert!(GRID_L2[i].1 < GRID_L2[i - 1].1);
            }
        }
    }
}
