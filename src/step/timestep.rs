//! The stable explicit step from the operator itself (docs/theory.md §5): its spectral radius on the
//! actual particle set, estimated with a few dozen rate evaluations.
//!
//! For the symmetric operators (Brookshaw, Español–Revenga, 2FD) A = C⁻¹L is self-adjoint in
//! ⟨x, y⟩ = Σ m c_v x y, so Lanczos in that inner product gives Ritz values inside the
//! spectrum whose extremes converge fast (Kaniel–Paige); the direct operator is not symmetric
//! and gets power iteration, plus a second, shifted one for its largest (growing) eigenvalue.
//! Both under-estimate |λ| slightly, which the safety factor covers.

use super::Diffusion;
use crate::error::Result;
use crate::particles::SplitMix64;

/// Extreme eigenvalue estimates of dT/dt = A T.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spectrum {
    /// Most negative eigenvalue estimate.
    pub lambda_min: f64,
    /// Most positive eigenvalue estimate (> 0 means growing modes).
    pub lambda_max: f64,
    /// max |λ|.
    pub radius: f64,
    /// Rate evaluations used.
    pub evaluations: usize,
}

/// Lanczos (symmetric operators) or power iteration (others), `iterations` rate evaluations,
/// started from a fixed pseudo-random vector so the estimate is reproducible. The operator is
/// linear in T here: for K(T) it is frozen at `t_frozen`.
pub fn estimate(sys: &mut Diffusion, t_frozen: &[f64], iterations: usize) -> Result<Spectrum> {
    estimate_with(sys, t_frozen, iterations, None)
}

/// Where [`estimate_with`] may stop early: after `at` Lanczos iterations, if `enough` of the
/// spectral radius found so far.
pub struct EarlyStop<'a> {
    /// The iteration count at which the estimate is judged.
    pub at: usize,
    /// Whether that estimate will do.
    pub enough: &'a dyn Fn(f64) -> bool,
}

/// As [`estimate`], but a symmetric operator's Lanczos iteration stops after `early.at`
/// iterations where `early.enough(ρ)` holds: the result is then exactly what `early.at`
/// iterations give.
pub fn estimate_with(
    sys: &mut Diffusion,
    t_frozen: &[f64],
    iterations: usize,
    early: Option<EarlyStop>,
) -> Result<Spectrum> {
    let n = sys.set.len();
    let frozen = sys.conductivity_at(t_frozen)?;
    let saved = std::mem::replace(
        &mut sys.conductivity,
        super::ConductivitySource::Fixed(frozen),
    );
    let weight: Vec<f64> = (0..n).map(|a| sys.set.mass[a] * sys.c_v.at(a)).collect();
    let dot = |x: &[f64], y: &[f64]| -> f64 { (0..n).map(|a| weight[a] * x[a] * y[a]).sum() };
    let mut rng = SplitMix64::new(0x5EED);
    let mut v: Vec<f64> = (0..n).map(|_| rng.symmetric()).collect();
    let norm = dot(&v, &v).sqrt();
    v.iter_mut().for_each(|x| *x /= norm);
    let mut w = vec![0.0; n];
    let result = if sys.op.properties().symmetric {
        let mut v_prev = vec![0.0; n];
        let (mut alphas, mut betas) = (Vec::new(), Vec::new());
        let mut beta = 0.0;
        for _ in 0..iterations.min(n) {
            sys.dtdt(&v, &mut w)?;
            let alpha = dot(&w, &v);
            for a in 0..n {
                w[a] -= alpha * v[a] + beta * v_prev[a];
            }
            alphas.push(alpha);
            beta = dot(&w, &w).sqrt();
            if beta <= 1e-14 * alpha.abs().max(f64::MIN_POSITIVE) {
                break; // an invariant subspace: the Ritz values are exact
            }
            betas.push(beta);
            std::mem::swap(&mut v_prev, &mut v);
            for a in 0..n {
                v[a] = w[a] / beta;
            }
            if let Some(stop) = early.as_ref().filter(|e| e.at == alphas.len()) {
                let (lo, hi) = tridiagonal_extremes(&alphas, &betas[..alphas.len() - 1]);
                if (stop.enough)(lo.abs().max(hi.abs())) {
                    break;
                }
            }
        }
        betas.truncate(alphas.len().saturating_sub(1));
        let (lo, hi) = tridiagonal_extremes(&alphas, &betas);
        Spectrum {
            lambda_min: lo,
            lambda_max: hi,
            radius: lo.abs().max(hi.abs()),
            evaluations: alphas.len(),
        }
    } else {
        let mut growth = 0.0;
        let mut evaluations = 0usize;
        for _ in 0..iterations {
            sys.dtdt(&v, &mut w)?;
            evaluations += 1;
            growth = dot(&w, &w).sqrt();
            if growth == 0.0 {
                break;
            }
            for a in 0..n {
                v[a] = w[a] / growth;
            }
        }
        // Power iteration gives |λ| of the dominant mode; its sign from the Rayleigh quotient.
        sys.dtdt(&v, &mut w)?;
        let rq = dot(&w, &v);
        evaluations += 1;
        let mut lambda_max = if rq > 0.0 { growth } else { 0.0 };
        if rq < 0.0 && growth > 0.0 {
            // Growing modes hide behind the dominant decaying one. A + ρI maps the spectrum
            // to λ + ρ ≥ 0 with the decaying end near 0, so its dominant eigenvalue is
            // λ_max + ρ: a second power iteration finds the largest (real part of) λ.
            // The constant field (λ = 0) sits next to the top of A + ρI and would take most
            // of the iterations: it is projected out of every iterate.
            let total: f64 = weight.iter().sum();
            let deflate = |u: &mut [f64]| {
                let mean = (0..n).map(|a| weight[a] * u[a]).sum::<f64>() / total;
                u.iter_mut().for_each(|x| *x -= mean);
            };
            let mut u: Vec<f64> = (0..n).map(|_| rng.symmetric()).collect();
            deflate(&mut u);
            let norm = dot(&u, &u).sqrt();
            u.iter_mut().for_each(|x| *x /= norm);
            let mut mu = 0.0;
            for _ in 0..2 * iterations {
                sys.dtdt(&u, &mut w)?;
                evaluations += 1;
                for a in 0..n {
                    w[a] += growth * u[a];
                }
                deflate(&mut w);
                mu = dot(&w, &u);
                let len = dot(&w, &w).sqrt();
                if len == 0.0 {
                    break;
                }
                for a in 0..n {
                    u[a] = w[a] / len;
                }
            }
            lambda_max = mu - growth;
        }
        Spectrum {
            lambda_min: if rq < 0.0 { -growth } else { rq.min(0.0) },
            lambda_max,
            radius: growth,
            evaluations,
        }
    };
    sys.conductivity = saved;
    // An overflowing rate (κ = 1e308 is a legal f64) would give dt = 2/ρ = ∞ or NaN and a run
    // that fails only at its first step: said here, before anything runs.
    if !(result.radius.is_finite()
        && result.lambda_min.is_finite()
        && result.lambda_max.is_finite())
    {
        return Err(crate::error::Error::Operator(format!(
            "the rate's spectrum estimate is not finite (λ ∈ [{}, {}]): the rate overflows f64 \
             at this conductivity and spacing (K/h² must stay well below 1e308); rescale K, \
             the box or the time unit",
            result.lambda_min, result.lambda_max
        )));
    }
    Ok(result)
}

/// Smallest and largest eigenvalues of the symmetric tridiagonal matrix (diagonal `a`,
/// off-diagonal `b`) by Sturm-sequence bisection.
pub fn tridiagonal_extremes(a: &[f64], b: &[f64]) -> (f64, f64) {
    if a.is_empty() {
        return (0.0, 0.0);
    }
    let n = a.len();
    // Gershgorin bounds bracket every eigenvalue.
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for i in 0..n {
        let r = if i > 0 { b[i - 1].abs() } else { 0.0 } + if i + 1 < n { b[i].abs() } else { 0.0 };
        lo = lo.min(a[i] - r);
        hi = hi.max(a[i] + r);
    }
    // Number of eigenvalues below x.
    let count = |x: f64| {
        let mut c = 0;
        let mut d = 1.0;
        for i in 0..n {
            let off = if i > 0 { b[i - 1] * b[i - 1] } else { 0.0 };
            d = a[i] - x - if i > 0 { off / d } else { 0.0 };
            if d == 0.0 {
                d = f64::MIN_POSITIVE;
            }
            if d < 0.0 {
                c += 1;
            }
        }
        c
    };
    let bisect = |k: usize| {
        let (mut l, mut h) = (lo, hi);
        for _ in 0..200 {
            let m = 0.5 * (l + h);
            if count(m) > k {
                h = m
            } else {
                l = m
            }
        }
        0.5 * (l + h)
    };
    (bisect(0), bisect(n - 1))
}

/// The paper's explicit step coefficients C in dt = C h²/κ_max (docs/theory.md §5), by operator and
/// dimension, reported beside the measured step.
pub fn paper_coefficient(op: crate::operator::OperatorName, dim: usize) -> f64 {
    use crate::operator::OperatorName::*;
    let row = match op {
        Brookshaw | EspanolRevenga => [0.15, 0.18, 0.2],
        DirectSecondDerivative => [0.2, 0.35, 0.4],
        TwoFirstDerivatives => [0.6, 1.2, 1.6],
    };
    row[dim - 1]
}
