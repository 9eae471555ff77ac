//! faer's Krylov solvers (`faer::matrix_free`) with a preconditioner given as a function:
//! CG for SPD systems (with [`crate::Amg`]) and BiCGStab for non-symmetric ones (with
//! [`crate::Ilu0`]). The adapter below turns a slice function into faer's `LinOp`/`Precond`.

use crate::krylov::{true_residual, Krylov};
use crate::names::{AMG_CG, BICGSTAB};
use crate::{sequential, SolveError};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::matrix_free::bicgstab::{
    bicgstab as faer_bicgstab, bicgstab_scratch, BicgError, BicgParams,
};
use faer::matrix_free::conjugate_gradient::{
    conjugate_gradient as faer_cg, conjugate_gradient_scratch, CgError, CgParams,
};
use faer::matrix_free::{InitialGuessStatus, LinOp, Precond};
use faer::{ColMut, ColRef, MatMut, MatRef, Par};

/// y = f(x) on slices, shared across threads.
pub type Apply<'a> = &'a (dyn Fn(&[f64], &mut [f64]) + Sync);

/// A slice function as a faer operator (real, so its conjugate is itself).
struct SliceOperator<'a> {
    n: usize,
    f: Apply<'a>,
}

impl std::fmt::Debug for SliceOperator<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SliceOperator({})", self.n)
    }
}

impl LinOp<f64> for SliceOperator<'_> {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> faer::dyn_stack::StackReq {
        faer::dyn_stack::StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.n
    }
    fn ncols(&self) -> usize {
        self.n
    }
    fn apply(&self, mut out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _s: &mut MemStack) {
        let mut x = vec![0.0; self.n];
        let mut y = vec![0.0; self.n];
        for c in 0..rhs.ncols() {
            // faer's work columns may be strided: copy in and out (n values, against a
            // matrix–vector product's nnz).
            x.iter_mut()
                .zip(rhs.col(c).iter())
                .for_each(|(d, s)| *d = *s);
            (self.f)(&x, &mut y);
            out.as_mut()
                .col_mut(c)
                .iter_mut()
                .zip(&y)
                .for_each(|(d, s)| *d = *s);
        }
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, s: &mut MemStack) {
        self.apply(out, rhs, par, s)
    }
}

impl Precond<f64> for SliceOperator<'_> {}

fn lengths(solver: &'static str, b: &[f64], x0: &[f64]) -> Result<(), SolveError> {
    if b.len() != x0.len() {
        return Err(SolveError::Invalid {
            solver,
            message: format!(
                "right-hand side has {} entries, start {}",
                b.len(),
                x0.len()
            ),
        });
    }
    Ok(())
}

/// Preconditioned CG (faer) for A x = b, A SPD, with the SPD preconditioner `precond`
/// (z = M⁻¹ r): stops at ‖b − A x‖₂ ≤ rel_tol ‖b‖₂ and returns the recomputed residual.
pub fn preconditioned_cg(
    apply: Apply<'_>,
    precond: Apply<'_>,
    b: &[f64],
    x0: &[f64],
    rel_tol: f64,
    max_iter: usize,
) -> Result<Krylov, SolveError> {
    sequential();
    lengths(AMG_CG, b, x0)?;
    let n = b.len();
    let a = SliceOperator { n, f: apply };
    let m = SliceOperator { n, f: precond };
    let mut x = x0.to_vec();
    let params = CgParams {
        initial_guess: InitialGuessStatus::MaybeNonZero,
        rel_tolerance: rel_tol,
        max_iters: max_iter,
        ..Default::default()
    };
    let mut buffer = MemBuffer::new(conjugate_gradient_scratch(&m, &a, 1, Par::Seq));
    let result = faer_cg(
        ColMut::from_slice_mut(&mut x).as_mat_mut(),
        &m,
        &a,
        ColRef::from_slice(b).as_mat(),
        params,
        |_| {},
        Par::Seq,
        MemStack::new(&mut buffer),
    );
    match result {
        Ok(info) => Ok(Krylov {
            residual: true_residual(apply, b, &x),
            x,
            iterations: info.iter_count,
        }),
        Err(CgError::NonPositiveDefiniteOperator) => Err(SolveError::NotPositiveDefinite {
            solver: AMG_CG,
            at: "the operator (pᵀAp ≤ 0)".into(),
        }),
        Err(CgError::NonPositiveDefinitePreconditioner) => Err(SolveError::NotPositiveDefinite {
            solver: AMG_CG,
            at: "the preconditioner (rᵀM⁻¹r ≤ 0)".into(),
        }),
        Err(CgError::NoConvergence { rel_residual, .. }) => Err(SolveError::NotConverged {
            solver: AMG_CG,
            iterations: max_iter,
            residual: rel_residual,
            tolerance: rel_tol,
        }),
    }
}

/// Right-preconditioned BiCGStab (faer) for A x = b, A any non-singular matrix, with the
/// preconditioner `precond` (z ≈ A⁻¹ r).
pub fn bicgstab(
    apply: Apply<'_>,
    precond: Apply<'_>,
    b: &[f64],
    x0: &[f64],
    rel_tol: f64,
    max_iter: usize,
) -> Result<Krylov, SolveError> {
    sequential();
    lengths(BICGSTAB, b, x0)?;
    let n = b.len();
    let a = SliceOperator { n, f: apply };
    let m = SliceOperator { n, f: precond };
    let identity = faer::matrix_free::IdentityPrecond { dim: n };
    let mut x = x0.to_vec();
    let mut buffer = MemBuffer::new(bicgstab_scratch(identity, &m, &a, 1, Par::Seq));
    // In rounds of DIVERGENCE_CHECK iterations, restarted from the last x: a round that ends
    // with the residual above ‖b‖ has diverged, and the solve stops there instead of
    // spending the whole limit (faer's callback cannot stop it). The tolerance is relative
    // to ‖b‖, so a restart keeps the same stopping test; solves shorter than a round (every
    // one measured in BENCHMARKS.md §10) are unchanged.
    let mut done = 0;
    loop {
        let round = (max_iter - done).min(DIVERGENCE_CHECK);
        let params = BicgParams {
            initial_guess: InitialGuessStatus::MaybeNonZero,
            rel_tolerance: rel_tol,
            max_iters: round,
            ..Default::default()
        };
        let result = faer_bicgstab(
            ColMut::from_slice_mut(&mut x).as_mat_mut(),
            identity,
            &m,
            &a,
            ColRef::from_slice(b).as_mat(),
            params,
            |_| {},
            Par::Seq,
            MemStack::new(&mut buffer),
        );
        match result {
            Ok(info) => {
                return Ok(Krylov {
                    residual: true_residual(apply, b, &x),
                    x,
                    iterations: done + info.iter_count,
                })
            }
            Err(BicgError::NoConvergence { rel_residual, .. }) => {
                done += round;
                if done >= max_iter || rel_residual.is_nan() || rel_residual > 1.0 {
                    return Err(SolveError::NotConverged {
                        solver: BICGSTAB,
                        iterations: done,
                        residual: rel_residual,
                        tolerance: rel_tol,
                    });
                }
            }
        }
    }
}

/// BiCGStab iterations between divergence checks ([`bicgstab`]).
const DIVERGENCE_CHECK: usize = 2000;
