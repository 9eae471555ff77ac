//! Gauss–Legendre quadrature, used to derive kernel normalisations and to check moments.

use std::sync::OnceLock;

/// Number of Gauss–Legendre points: exact for polynomials of degree ≤ 2·N − 1 = 31.
pub const N: usize = 16;

/// Nodes and weights on [−1, 1], computed once by Newton iteration on P_N.
pub fn nodes_weights() -> &'static ([f64; N], [f64; N]) {
    static TABLE: OnceLock<([f64; N], [f64; N])> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut x = [0.0; N];
        let mut w = [0.0; N];
        for i in 0..N {
            // Chebyshev-like first guess, then Newton on the Legendre recurrence.
            let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (N as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, z);
                for k in 2..=N {
                    let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = N as f64 * (z * p1 - p0) / (z * z - 1.0);
                let dz = p1 / dp;
                z -= dz;
                if dz.abs() < 1e-16 {
                    break;
                }
            }
            x[i] = z;
            w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        }
        (x, w)
    })
}

/// ∫ₐᵇ g(x) dx with one N-point Gauss–Legendre rule.
pub fn gauss_legendre(a: f64, b: f64, g: impl Fn(f64) -> f64) -> f64 {
    let (x, w) = nodes_weights();
    let mid = 0.5 * (a + b);
    let half = 0.5 * (b - a);
    let mut s = 0.0;
    for i in 0..N {
        s += w[i] * g(mid + half * x[i]);
    }
    s * half
}
