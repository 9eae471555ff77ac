//! Porous-medium (nonlinear) diffusion: the Barenblatt solution (docs/theory.md §6.6).
//!
//! ∂T/∂t = ∇·(η T ∇T) (K = η max(T, 0), ρ c_v = 1) in ν = `dim` dimensions, r = |x|:
//!
//! T = max(0, A s^{−ν/(ν+2)} − r²/s),  s = 2(ν+2) η t + B.
//!
//! **Derivation** (re-done here; docs/theory.md §6.6). Try T = a(t) − b(t) r². Then
//! T∇T = −2b r (a − b r²) r̂ and, with ∇·(f r̂) = r^{1−ν} d(r^{ν−1} f)/dr,
//! ∇·(η T ∇T) = η [−2νab + 2(ν+2) b² r²]. Matching ∂T/∂t = a' − b' r²:
//! - r²: b' = −2(ν+2)η b², so 1/b = 2(ν+2)η t + B = s, i.e. b = 1/s;
//! - r⁰: a' = −2νη a/s; with ds = 2(ν+2)η dt this is d ln a = −(ν/(ν+2)) d ln s, so
//!   a = A s^{−ν/(ν+2)}.
//!
//! The closed form of docs/theory.md §6.6 is therefore right (3D: A (10ηt + B)^{−3/5} − r²/(10ηt + B)). Where the
//! parabola is negative T = 0, and the kink at the front carries zero flux (T∇T = 0 there), so
//! the clipped profile is the weak solution.
//!
//! Front: r_f² = a s = A s^{2/(ν+2)}, r_f = √A s^{1/(ν+2)} (∝ t^{1/(ν+2)} once 2(ν+2)ηt ≫ B).
//! Mass: ∫T dV = S_ν ∫₀^{r_f} (a − r²/s) r^{ν−1} dr = S_ν a r_f^ν · 2/(ν(ν+2))
//! = S_ν A^{(ν+2)/2} · 2/(ν(ν+2)), independent of t (S_ν = 2, 2π, 4π).

use std::f64::consts::PI;

/// s = 2(ν+2) η t + B.
fn s_of(t: f64, eta: f64, b: f64, dim: usize) -> f64 {
    let nu = dim as f64;
    // η·t first: at t = 0 that is 0 for any finite η (2(ν+2)·1e308 would be ∞, and ∞·0 NaN).
    2.0 * (nu + 2.0) * (eta * t) + b
}

/// Barenblatt profile T = max(0, A s^{−ν/(ν+2)} − r²/s), s = 2(ν+2)ηt + B.
///
/// `r` is the distance from the centre (|x| in 1D), `dim` = ν ≥ 1. Needs s > 0; returns NaN
/// otherwise.
pub fn exact(r: f64, t: f64, eta: f64, a: f64, b: f64, dim: usize) -> f64 {
    let nu = dim as f64;
    let s = s_of(t, eta, b, dim);
    if s.is_nan() || s <= 0.0 {
        return f64::NAN;
    }
    let peak = a * s.powf(-nu / (nu + 2.0));
    (peak - r * r / s).max(0.0)
}

/// Front radius r_f = √A s^{1/(ν+2)} where T first reaches 0 (0 if A ≤ 0; NaN if s ≤ 0).
pub fn front_radius(t: f64, eta: f64, a: f64, b: f64, dim: usize) -> f64 {
    let nu = dim as f64;
    let s = s_of(t, eta, b, dim);
    if s.is_nan() || s <= 0.0 {
        return f64::NAN;
    }
    if a <= 0.0 {
        return 0.0;
    }
    a.sqrt() * s.powf(1.0 / (nu + 2.0))
}

/// Total heat ∫T dV = S_ν A^{(ν+2)/2} · 2/(ν(ν+2)) (constant in time; S_ν = 2, 2π, 4π for
/// ν = 1, 2, 3). 0 if A ≤ 0.
pub fn mass(a: f64, dim: usize) -> f64 {
    if a <= 0.0 {
        return 0.0;
    }
    let nu = dim as f64;
    let surface = match dim {
        1 => 2.0,
        2 => 2.0 * PI,
        _ => 4.0 * PI,
    };
    surface * a.powf((nu + 2.0) / 2.0) * 2.0 / (nu * (nu + 2.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = f64::EPSILON;

    #[test]
    fn pde_residual_where_positive() {
        // ∇·(ηT∇T) = (η/2)∇²(T²) exactly (T∇T = ∇(T²)/2); radial form (η/2)(u'' + (ν−1)u'/r)
        // with u = T². Where T > 0, u = (a − r²/s)² is a quartic in r with leading coefficient
        // 1/s², so the central differences err by exactly h²u''''/12 = 2h²/s² (u'') and
        // h²u'''/6 = 4h²r/s² (u'): the spatial truncation is exactly η(2ν − 1)h²/s², which is
        // removed. What is left must be within the time truncation τ²/6 max|T_ttt|, with
        // T_ttt = c³[−p(p+1)(p+2)A s^{−p−3} + 6r²/s⁴], c = 2(ν+2)η, p = ν/(ν+2), bounded at
        // s(t − τ), plus round-off (η/2)(4/h² + (ν−1)/(r h)) δ_u + δ_T/τ with δ_T = 8ε·peak,
        // δ_u = 2·peak·δ_T. The balanced terms are O(1), the tolerance ≈ 1e-8: a wrong
        // exponent (say −ν/(ν+1)) or a wrong s (say 2νηt) leaves O(0.1).
        let (eta, a, b) = (0.7, 1.3, 0.8);
        let (h, tau) = (1e-3, 1e-5);
        for dim in 1..=3 {
            let nu = dim as f64;
            let p = nu / (nu + 2.0);
            let c = 2.0 * (nu + 2.0) * eta;
            for &t in &[0.0, 0.05, 0.5, 3.0] {
                let s = s_of(t, eta, b, dim);
                let s_lo = s - c * tau;
                let rf_lo = front_radius(t - tau, eta, a, b, dim);
                let peak = a * s_lo.powf(-p);
                for i in 1..20 {
                    // Up to 0.95 r_f(t − τ): T > 0 at every stencil point.
                    let r = 0.05 * rf_lo * i as f64;
                    let f = |r: f64, t: f64| exact(r, t, eta, a, b, dim);
                    let u = |r: f64| f(r, t).powi(2);
                    let tt = (f(r, t + tau) - f(r, t - tau)) / (2.0 * tau);
                    let upp = (u(r + h) - 2.0 * u(r) + u(r - h)) / (h * h);
                    let up = (u(r + h) - u(r - h)) / (2.0 * h);
                    let truncation = eta * (2.0 * nu - 1.0) * h * h / (s * s);
                    let res = tt - 0.5 * eta * (upp + (nu - 1.0) * up / r) + truncation;
                    let t_ttt = c.powi(3)
                        * (p * (p + 1.0) * (p + 2.0) * a * s_lo.powf(-p - 3.0)
                            + 6.0 * r * r / s_lo.powi(4));
                    let dt = 8.0 * EPS * peak;
                    let du = 2.0 * peak * dt;
                    let tol = tau * tau / 6.0 * t_ttt
                        + 0.5 * eta * (4.0 / (h * h) + (nu - 1.0) / (r * h)) * du
                        + dt / tau;
                    assert!(res.abs() < tol, "dim {dim} t {t} r {r}: {res} > {tol}");
                }
            }
        }
    }

    #[test]
    fn three_d_form_of_the_spec() {
        // The explicit 3D form of docs/theory.md §6.6, A (10ηt + B)^{−3/5} − r²/(10ηt + B): same up to round-off of
        // powf (a few ulps of values ≤ 2).
        let (eta, a, b): (f64, f64, f64) = (0.3, 2.0, 0.5);
        for &t in &[0.0, 0.2, 4.0] {
            for &r in &[0.0, 0.3, 0.9, 1.4] {
                let s = 10.0 * eta * t + b;
                let want = (a * s.powf(-0.6) - r * r / s).max(0.0);
                let got = exact(r, t, eta, a, b, 3);
                assert!(
                    (got - want).abs() < 8.0 * EPS * 2.0,
                    "t {t} r {r}: {got} vs {want}"
                );
            }
        }
    }

    /// 3-point Gauss–Legendre on n equal panels of [0, r_f]: exact for the degree-(ν+1)
    /// polynomial T r^{ν−1}.
    fn mass_gauss(t: f64, eta: f64, a: f64, b: f64, dim: usize) -> f64 {
        let rf = front_radius(t, eta, a, b, dim);
        let nodes = [-(0.6f64).sqrt(), 0.0, (0.6f64).sqrt()];
        let weights = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
        let panels = 8;
        let hp = rf / panels as f64;
        let surface = [2.0, 2.0 * PI, 4.0 * PI][dim - 1];
        let mut total = 0.0;
        for k in 0..panels {
            let mid = (k as f64 + 0.5) * hp;
            for (x, w) in nodes.iter().zip(weights) {
                let r = mid + 0.5 * hp * x;
                total += w * 0.5 * hp * exact(r, t, eta, a, b, dim) * r.powi(dim as i32 - 1);
            }
        }
        surface * total
    }

    #[test]
    fn mass_is_conserved() {
        // (i) Gauss–Legendre up to the front (exact for the polynomial integrand): round-off
        // only, 1e-13 relative, against the closed form `mass`, at several t.
        // (ii) Independently of front_radius: the midpoint rule on [0, 5] with N = 2e5 cells.
        // Smooth cells err by ≤ r_f h²/24 max|f''|; the cell holding the kink by ≤ h² max|f'|,
        // with f = S_ν T r^{ν−1}, |f'| ≤ S_ν((ν−1) a r_f^{ν−2} + (ν+1) r_f^ν/s),
        // |f''| ≤ S_ν((ν−1)|ν−2| a r_f^{ν−3} + ν(ν+1) r_f^{ν−1}/s), a = A s^{−ν/(ν+2)}.
        let (eta, a, b) = (0.5, 1.2, 0.3);
        for dim in 1..=3 {
            let nu = dim as f64;
            let want = mass(a, dim);
            for &t in &[0.0, 0.1, 1.0, 10.0] {
                let g = mass_gauss(t, eta, a, b, dim);
                assert!(
                    (g - want).abs() < 1e-13 * want,
                    "dim {dim} t {t}: {g} vs {want}"
                );
                let s = s_of(t, eta, b, dim);
                let rf = front_radius(t, eta, a, b, dim);
                let peak = a * s.powf(-nu / (nu + 2.0));
                let surface = [2.0, 2.0 * PI, 4.0 * PI][dim - 1];
                let (len, n) = (5.0, 200_000);
                assert!(rf < len);
                let h = len / n as f64;
                let mid: f64 = (0..n)
                    .map(|i| {
                        let r = (i as f64 + 0.5) * h;
                        exact(r, t, eta, a, b, dim) * r.powi(dim as i32 - 1) * h
                    })
                    .sum::<f64>()
                    * surface;
                let f1 = surface
                    * ((nu - 1.0) * peak * rf.powf(nu - 2.0) + (nu + 1.0) * rf.powf(nu) / s);
                let f2 = surface
                    * ((nu - 1.0) * (nu - 2.0).abs() * peak * rf.powf(nu - 3.0)
                        + nu * (nu + 1.0) * rf.powf(nu - 1.0) / s);
                let tol = rf * h * h / 24.0 * f2 + h * h * f1 + 1e-12 * want;
                assert!(
                    (mid - want).abs() < tol,
                    "dim {dim} t {t}: {mid} vs {want} (tol {tol})"
                );
            }
        }
    }

    #[test]
    fn front_grows_as_t_to_one_over_nu_plus_two() {
        // With B = 0, s = 2(ν+2)ηt and r_f ∝ t^{1/(ν+2)} exactly: r_f(8t)/r_f(t) = 8^{1/(ν+2)}
        // to powf round-off (1e-14). With B > 0 the log-slope d ln r_f / d ln t =
        // (1/(ν+2)) · (s − B)/s tends to 1/(ν+2); checked by a central difference in ln t
        // (step 0.01: O(1e-4) relative truncation against the closed form).
        let (eta, a) = (0.4, 0.9);
        for dim in 1..=3 {
            let nu = dim as f64;
            let expo = 1.0 / (nu + 2.0);
            for &t in &[1e-3, 0.2, 5.0] {
                let ratio =
                    front_radius(8.0 * t, eta, a, 0.0, dim) / front_radius(t, eta, a, 0.0, dim);
                assert!(
                    (ratio - 8f64.powf(expo)).abs() < 1e-14,
                    "dim {dim}: {ratio}"
                );
            }
            let b = 0.5;
            for &t in &[0.1, 10.0, 1e4] {
                let dl: f64 = 0.01;
                let slope = (front_radius(t * dl.exp(), eta, a, b, dim).ln()
                    - front_radius(t * (-dl).exp(), eta, a, b, dim).ln())
                    / (2.0 * dl);
                let s = s_of(t, eta, b, dim);
                let want = expo * (s - b) / s;
                assert!(
                    (slope - want).abs() < 1e-4 * expo,
                    "dim {dim} t {t}: {slope} vs {want}"
                );
            }
            // At t = 1e4 the slope is within 1e-4 of 1/(ν+2) itself.
            let t = 1e4;
            let s = s_of(t, eta, b, dim);
            assert!(expo * b / s < 1e-4);
        }
    }

    #[test]
    fn front_is_where_profile_vanishes() {
        // Just inside the front T > 0, at and beyond it T = 0 (the clip). T ≈ 2 r_f δr / s
        // near the front, so 1e-9 inside gives T ≈ 1e-9, far above round-off of a ≈ 1e-16.
        let (eta, a, b) = (1.0, 1.0, 1.0);
        for dim in 1..=3 {
            for &t in &[0.0, 0.5, 20.0] {
                let rf = front_radius(t, eta, a, b, dim);
                assert!(exact(rf * (1.0 - 1e-9), t, eta, a, b, dim) > 0.0);
                assert!(exact(rf * (1.0 + 1e-12), t, eta, a, b, dim) == 0.0);
                assert!(exact(2.0 * rf, t, eta, a, b, dim) == 0.0);
            }
        }
        assert_eq!(front_radius(1.0, eta, -1.0, b, 2), 0.0);
        assert_eq!(exact(0.0, 1.0, eta, -1.0, b, 2), 0.0);
        assert!(exact(0.0, -10.0, eta, a, b, 2).is_nan());
    }
}
