//! Jacobi-preconditioned Krylov solvers over a matrix-free operator: CG and restarted MINRES.

use crate::names::{CG, MINRES};
use crate::SolveError;

/// What an iterative solve returned.
#[derive(Clone, Debug, PartialEq)]
pub struct Krylov {
    /// The solution.
    pub x: Vec<f64>,
    /// Iterations (operator applications after the initial residual).
    pub iterations: usize,
    /// ‖b − A x‖₂ / ‖b‖₂, recomputed from the returned x.
    pub residual: f64,
}

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

pub(crate) fn norm(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// ‖b − A x‖₂ / ‖b‖₂ (‖b − A x‖₂ when b = 0), recomputed from x.
pub(crate) fn true_residual(apply: &dyn Fn(&[f64], &mut [f64]), b: &[f64], x: &[f64]) -> f64 {
    let mut ax = vec![0.0; b.len()];
    apply(x, &mut ax);
    let r: f64 = ax
        .iter()
        .zip(b)
        .map(|(a, b)| (b - a) * (b - a))
        .sum::<f64>()
        .sqrt();
    let nb = norm(b);
    if nb > 0.0 {
        r / nb
    } else {
        r
    }
}

fn check_lengths(
    solver: &'static str,
    diag_inv: &[f64],
    b: &[f64],
    x0: &[f64],
) -> Result<(), SolveError> {
    if diag_inv.len() != b.len() || x0.len() != b.len() {
        return Err(SolveError::Invalid {
            solver,
            message: format!(
                "lengths differ: preconditioner {}, right-hand side {}, start {}",
                diag_inv.len(),
                b.len(),
                x0.len()
            ),
        });
    }
    if let Some(i) = diag_inv.iter().position(|d| !(*d > 0.0 && d.is_finite())) {
        return Err(SolveError::Invalid {
            solver,
            message: format!(
                "preconditioner entry {i} is {} (must be positive)",
                diag_inv[i]
            ),
        });
    }
    Ok(())
}

/// Preconditioned conjugate gradients for A x = b, A symmetric positive definite, with the
/// Jacobi preconditioner `diag_inv` (1/A_ii). Stops when ‖b − A x‖₂ ≤ rel_tol ‖b‖₂ (the
/// recurrence residual, checked against the recomputed one at the end).
///
/// `apply` is a `&dyn Fn` so that this function is compiled here, optimised, whatever the
/// caller's profile; a matrix-free SPH operator passes its rate.
pub fn conjugate_gradient(
    apply: &dyn Fn(&[f64], &mut [f64]),
    diag_inv: &[f64],
    b: &[f64],
    x0: &[f64],
    rel_tol: f64,
    max_iter: usize,
) -> Result<Krylov, SolveError> {
    check_lengths(CG, diag_inv, b, x0)?;
    let n = b.len();
    let nb = norm(b);
    let mut x = x0.to_vec();
    if nb == 0.0 {
        return Ok(Krylov {
            x: vec![0.0; n],
            iterations: 0,
            residual: 0.0,
        });
    }
    let mut r = vec![0.0; n];
    apply(&x, &mut r);
    for i in 0..n {
        r[i] = b[i] - r[i];
    }
    let mut z: Vec<f64> = (0..n).map(|i| diag_inv[i] * r[i]).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut ap = vec![0.0; n];
    let mut iterations = 0;
    while norm(&r) > rel_tol * nb {
        if iterations == max_iter {
            return Err(SolveError::NotConverged {
                solver: CG,
                iterations,
                residual: norm(&r) / nb,
                tolerance: rel_tol,
            });
        }
        apply(&p, &mut ap);
        let pap = dot(&p, &ap);
        if pap.is_nan() || pap <= 0.0 {
            return Err(SolveError::NotPositiveDefinite {
                solver: CG,
                at: format!("iteration {iterations}: pᵀAp = {pap:e}"),
            });
        }
        let alpha = rz / pap;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
            z[i] = diag_inv[i] * r[i];
        }
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
        iterations += 1;
    }
    let residual = true_residual(apply, b, &x);
    Ok(Krylov {
        x,
        iterations,
        residual,
    })
}

/// Preconditioned MINRES (Paige & Saunders 1975) for A x = b with A symmetric, possibly
/// indefinite; the preconditioner `diag_inv` must be positive (use 1/|A_ii|). It minimises
/// the residual in the preconditioner's norm; it stops when that estimate falls below
/// rel_tol times its start and recomputes the 2-norm residual; while that is above rel_tol
/// it restarts from the current x (at most `MINRES_RESTARTS` times). The result must be
/// within 10 rel_tol (the two norms differ by at most √(cond diag) for a Jacobi
/// preconditioner) or the solve is reported as not converged.
pub fn minres(
    apply: &dyn Fn(&[f64], &mut [f64]),
    diag_inv: &[f64],
    b: &[f64],
    x0: &[f64],
    rel_tol: f64,
    max_iter: usize,
) -> Result<Krylov, SolveError> {
    check_lengths(MINRES, diag_inv, b, x0)?;
    let n = b.len();
    let b_norm = norm(b);
    if b_norm == 0.0 {
        return Ok(Krylov {
            x: vec![0.0; n],
            iterations: 0,
            residual: 0.0,
        });
    }
    let mut x = x0.to_vec();
    let mut iterations = 0;
    let mut residual = true_residual(apply, b, &x);
    // The recurrence's residual estimate drifts from the true residual when A is nearly
    // singular (θ dt close to 1/λ₊ for a growing mode): restart from the current x with the
    // tolerance rescaled to the new start, a few times, before giving up.
    for _cycle in 0..MINRES_RESTARTS {
        if residual <= rel_tol || iterations >= max_iter {
            break;
        }
        iterations += minres_cycle(
            apply,
            diag_inv,
            b,
            &mut x,
            rel_tol / residual,
            max_iter - iterations,
        )?;
        residual = true_residual(apply, b, &x);
    }
    if residual > 10.0 * rel_tol {
        return Err(SolveError::NotConverged {
            solver: MINRES,
            iterations,
            residual,
            tolerance: rel_tol,
        });
    }
    Ok(Krylov {
        x,
        iterations,
        residual,
    })
}

/// MINRES restarts allowed after the first cycle stops on its residual estimate.
const MINRES_RESTARTS: usize = 8;

/// One MINRES cycle from `x` until its estimate of the preconditioned residual falls below
/// `rel_tol` times its start or `max_iter` iterations are spent; returns the iterations.
fn minres_cycle(
    apply: &dyn Fn(&[f64], &mut [f64]),
    diag_inv: &[f64],
    b: &[f64],
    x: &mut [f64],
    rel_tol: f64,
    max_iter: usize,
) -> Result<usize, SolveError> {
    let n = b.len();
    // Notation of Saunders' minres.m / SciPy's minres.
    let mut r1 = vec![0.0; n];
    apply(x, &mut r1);
    for i in 0..n {
        r1[i] = b[i] - r1[i];
    }
    let mut y: Vec<f64> = (0..n).map(|i| diag_inv[i] * r1[i]).collect();
    let beta1 = dot(&r1, &y).sqrt();
    let mut r2 = r1.clone();
    let (mut oldb, mut beta, mut dbar, mut epsln, mut phibar) = (0.0, beta1, 0.0, 0.0, beta1);
    let (mut cs, mut sn) = (-1.0f64, 0.0f64);
    let mut w = vec![0.0; n];
    let mut w2 = vec![0.0; n];
    let mut v = vec![0.0; n];
    let mut iterations = 0;
    while phibar > rel_tol * beta1 && iterations < max_iter && beta > 0.0 {
        iterations += 1;
        let s = 1.0 / beta;
        for i in 0..n {
            v[i] = s * y[i];
        }
        apply(&v, &mut y);
        if iterations >= 2 {
            for i in 0..n {
                y[i] -= (beta / oldb) * r1[i];
            }
        }
        let alfa = dot(&v, &y);
        for i in 0..n {
            y[i] -= (alfa / beta) * r2[i];
        }
        std::mem::swap(&mut r1, &mut r2);
        r2.copy_from_slice(&y);
        for i in 0..n {
            y[i] = diag_inv[i] * r2[i];
        }
        oldb = beta;
        let b2 = dot(&r2, &y);
        if b2 < 0.0 {
            return Err(SolveError::Invalid {
                solver: MINRES,
                message: "preconditioner is not positive definite".into(),
            });
        }
        beta = b2.sqrt();
        // Previous rotation, then the new one.
        let oldeps = epsln;
        let delta = cs * dbar + sn * alfa;
        let gbar = sn * dbar - cs * alfa;
        epsln = sn * beta;
        dbar = -cs * beta;
        let gamma = gbar.hypot(beta).max(f64::EPSILON);
        cs = gbar / gamma;
        sn = beta / gamma;
        let phi = cs * phibar;
        phibar *= sn;
        let denom = 1.0 / gamma;
        for i in 0..n {
            let w1 = w2[i];
            w2[i] = w[i];
            w[i] = (v[i] - oldeps * w1 - delta * w2[i]) * denom;
            x[i] += phi * w[i];
        }
        // beta = 0: an exact invariant subspace, x is the solution.
    }
    Ok(iterations)
}
