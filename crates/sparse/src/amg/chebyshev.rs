//! The Chebyshev smoother of one level and the bound of λ_max(D⁻¹A) it needs.

use super::compact::Product;
use super::AmgOptions;
use crate::krylov::norm;
use crate::{Csc, SolveError};

/// The smoother's vectors kept between calls: the search direction and its product with A.
#[derive(Debug, Default)]
pub(super) struct SmootherScratch {
    d: Vec<f64>,
    ad: Vec<f64>,
}

/// A Chebyshev smoother on one level: D⁻¹ and the interval [lower, upper] of D⁻¹A it damps.
#[derive(Clone, Debug)]
pub(super) struct Chebyshev {
    pub(super) dinv: Vec<f64>,
    lower: f64,
    upper: f64,
    degree: usize,
}

impl Chebyshev {
    pub(super) fn new(a: &Csc, options: &AmgOptions) -> Result<Chebyshev, SolveError> {
        let diagonal = a.diagonal();
        let dinv: Vec<f64> = diagonal.iter().map(|d| 1.0 / d).collect();
        let upper = spectral_bound(a, &dinv);
        Ok(Chebyshev {
            dinv,
            lower: options.smoother_lower * upper,
            upper,
            degree: options.smoother_degree.max(1),
        })
    }

    /// The lower end of the interval: below it the smoother leaves the error to the
    /// coarse levels.
    pub(super) fn lower(&self) -> f64 {
        self.lower
    }

    /// x += q(D⁻¹A) D⁻¹ r, with r = b − A x on entry (Chebyshev's three-term recurrence):
    /// `degree` − 1 products with A, and one more to leave r = b − A x on exit when
    /// `residual` is asked for (pre-smoothing; post-smoothing does not need it).
    /// `scratch` holds the direction and its product between calls (written before read).
    pub(super) fn smooth(
        &self,
        a: &dyn Product,
        x: &mut [f64],
        r: &mut [f64],
        residual: bool,
        scratch: &mut SmootherScratch,
    ) {
        let n = x.len();
        let theta = 0.5 * (self.upper + self.lower);
        let delta = 0.5 * (self.upper - self.lower);
        let sigma = theta / delta;
        let mut rho = 1.0 / sigma;
        let SmootherScratch { d, ad } = scratch;
        d.clear();
        d.extend((0..n).map(|i| self.dinv[i] * r[i] / theta));
        ad.resize(n, 0.0);
        for k in 0..self.degree {
            for i in 0..n {
                x[i] += d[i];
            }
            if k + 1 == self.degree && !residual {
                break;
            }
            a.product(d, ad);
            for i in 0..n {
                r[i] -= ad[i];
            }
            if k + 1 == self.degree {
                break;
            }
            let rho_next = 1.0 / (2.0 * sigma - rho);
            for i in 0..n {
                d[i] = rho_next * rho * d[i] + 2.0 * rho_next / delta * self.dinv[i] * r[i];
            }
            rho = rho_next;
        }
    }
}

/// An upper bound of λ_max(D⁻¹A): 1.1 × the largest Ritz value of 20 Lanczos steps on
/// D^{-½} A D^{-½} (from below, within a few per cent: power iteration was 19% low after 15
/// steps on a 3D 2FD level, enough to make the smoother amplify), capped by Gershgorin's
/// max_i Σ_j |a_ij| / a_ii (from above), so the smoother never amplifies.
fn spectral_bound(a: &Csc, dinv: &[f64]) -> f64 {
    let n = a.nrows();
    let mut gershgorin = 0.0f64;
    for j in 0..n {
        let (_, vals) = a.column(j);
        gershgorin = gershgorin.max(vals.iter().map(|v| v.abs()).sum::<f64>() * dinv[j]);
    }
    let scale: Vec<f64> = dinv.iter().map(|d| d.sqrt()).collect();
    // A fixed pseudo-random start (no thread or seed dependence).
    let mut v: Vec<f64> = (0..n)
        .map(|i| {
            ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64
                - 0.5
        })
        .collect();
    let length = norm(&v);
    v.iter_mut().for_each(|x| *x /= length);
    let mut previous = vec![0.0; n];
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let (mut scaled, mut w) = (vec![0.0; n], vec![0.0; n]);
    let mut last_beta = 0.0;
    for _ in 0..20.min(n) {
        for i in 0..n {
            scaled[i] = scale[i] * v[i];
        }
        a.matvec_transpose(&scaled, &mut w);
        for i in 0..n {
            w[i] = scale[i] * w[i] - last_beta * previous[i];
        }
        let aj: f64 = w.iter().zip(&v).map(|(p, q)| p * q).sum();
        for i in 0..n {
            w[i] -= aj * v[i];
        }
        alpha.push(aj);
        let bj = norm(&w);
        // An invariant subspace: the Ritz values are eigenvalues.
        if bj.is_nan() || bj <= 1e-12 * aj.abs() {
            break;
        }
        beta.push(bj);
        std::mem::swap(&mut previous, &mut v);
        for i in 0..n {
            v[i] = w[i] / bj;
        }
        last_beta = bj;
    }
    beta.truncate(alpha.len().saturating_sub(1));
    (1.1 * largest_eigenvalue(&alpha, &beta))
        .min(gershgorin)
        .max(f64::MIN_POSITIVE)
}

/// The largest eigenvalue of the symmetric tridiagonal matrix with diagonal `alpha` and
/// off-diagonal `beta`, by bisection on Sturm counts.
fn largest_eigenvalue(alpha: &[f64], beta: &[f64]) -> f64 {
    let k = alpha.len();
    if k == 0 {
        return 0.0;
    }
    let off = |i: usize| -> f64 {
        let left = if i > 0 { beta[i - 1].abs() } else { 0.0 };
        let right = if i < beta.len() { beta[i].abs() } else { 0.0 };
        left + right
    };
    let mut hi = (0..k).map(|i| alpha[i] + off(i)).fold(f64::MIN, f64::max);
    let mut lo = (0..k).map(|i| alpha[i] - off(i)).fold(f64::MAX, f64::min);
    // Eigenvalues below x: the negative pivots of T − x I.
    let below = |x: f64| -> usize {
        let mut count = 0;
        let mut q = alpha[0] - x;
        for i in 0..k {
            if i > 0 {
                q = alpha[i] - x - beta[i - 1] * beta[i - 1] / q;
            }
            if q == 0.0 {
                q = f64::EPSILON * (alpha[i].abs() + 1.0);
            }
            if q < 0.0 {
                count += 1;
            }
        }
        count
    };
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if below(mid) == k {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}
