//! The linear solve of one implicit step: the direct factor's solve, or a Krylov solver with
//! its preconditioner, on the current system (the stored A, or (1 − r) C + r A for a step of
//! another length, [`Implicit`]).

use super::{Factor, Implicit, Solver, JACOBI_CUT_STIFFNESS};
use crate::error::Result;
use crate::operator::{rate, Rates};
use crate::CodePath;
use sph_sparse::{bicgstab, conjugate_gradient, minres, names, preconditioned_cg, Krylov};
use std::cell::RefCell;

impl Implicit<'_> {
    /// Whether this step is a cut one that Jacobi-CG solves in place of AMG-CG
    /// ([`JACOBI_CUT_STIFFNESS`]).
    pub(super) fn jacobi_cut(&self) -> bool {
        let r = self.ratio();
        self.solver == Solver::Amg && r < 1.0 && r * self.stiffness <= JACOBI_CUT_STIFFNESS
    }

    /// A x = b with the current matrix; x0 is the start for Krylov solvers.
    pub(super) fn solve(&mut self, b: &[f64], x0: &[f64]) -> Result<Krylov> {
        let jacobi_cut = self.jacobi_cut();
        if !jacobi_cut {
            self.factorise()?;
        }
        let n = b.len();
        let rel = |x: &[f64], me: &Self| {
            let mut ax = vec![0.0; n];
            me.product(x, &mut ax, false);
            let r: f64 = (0..n).map(|i| (b[i] - ax[i]).powi(2)).sum::<f64>().sqrt();
            let nb = b.iter().map(|v| v * v).sum::<f64>().sqrt();
            if nb > 0.0 {
                r / nb
            } else {
                r
            }
        };
        let direct = |x: Vec<f64>, name: &str, me: &Self| -> Result<Krylov> {
            let residual = rel(&x, me);
            if residual.is_nan() || residual > me.options.direct_residual_limit {
                return Err(me.fail(format!(
                    "{name}: relative residual {residual:e} above {:e} (singular or badly conditioned matrix)",
                    me.options.direct_residual_limit
                )));
            }
            Ok(Krylov {
                x,
                iterations: 0,
                residual,
            })
        };
        match (&self.factor, self.solver) {
            (Factor::Cholesky(c), Solver::Cholesky) => direct(c.solve(b), names::CHOLESKY, self),
            (Factor::Lu(l), Solver::Lu) => {
                let x = l.solve(b).map_err(|e| self.solve_error(e))?;
                direct(x, names::LU, self)
            }
            (Factor::Amg(h), Solver::Amg) if !jacobi_cut => {
                // A is symmetric: the gather Aᵀx is A x, in parallel.
                let apply = |x: &[f64], y: &mut [f64]| self.product(x, y, true);
                // Built for A, the stored matrix, and a preconditioner for any step's system.
                let a = &self.a;
                let cycle =
                    |r: &[f64], z: &mut [f64]| h.apply(a, r, z).expect("built for this matrix");
                preconditioned_cg(
                    &apply,
                    &cycle,
                    b,
                    x0,
                    self.options.tolerance,
                    self.options.max_iterations,
                )
                .map_err(|e| self.solve_error(e))
            }
            (Factor::Ilu(ilu), Solver::Bicgstab) => {
                let apply = |x: &[f64], y: &mut [f64]| self.product(x, y, false);
                let precond = |r: &[f64], z: &mut [f64]| ilu.apply(r, z);
                bicgstab(
                    &apply,
                    &precond,
                    b,
                    x0,
                    self.options.tolerance,
                    self.options.max_iterations,
                )
                .map_err(|e| self.solve_error(e))
            }
            (_, solver) => {
                // Jacobi preconditioner on the current system's diagonal (1 − r) C + r A_ii
                // (A_ii itself at r = 1); its modulus keeps it positive for an indefinite A.
                let r = self.ratio();
                let diagonal = self.a.diagonal().into_iter().zip(&self.cap);
                let dinv: Vec<f64> = diagonal
                    .map(|(d, c)| 1.0 / ((1.0 - r) * c + r * d).abs())
                    .collect();
                let rates = RefCell::new(Rates::new(n));
                let theta_dt = self.options.theta * self.dt;
                let ctx = self.ctx(&self.k);
                let matrix_free = |x: &[f64], y: &mut [f64]| {
                    let mut r = rates.borrow_mut();
                    rate(self.op, CodePath::Fast, &ctx, x, &mut r).expect("checked at assembly");
                    for a in 0..n {
                        y[a] = self.cap[a] * x[a] - theta_dt * self.set.mass[a] * r.du_dt[a];
                    }
                };
                // The symmetric systems (Jacobi-CG, MINRES, AMG's short cut steps) take the
                // parallel gather, as AMG-CG does; the scatter A x is serial.
                let symmetric = self.op.properties().symmetric;
                let assembled = |x: &[f64], y: &mut [f64]| self.product(x, y, symmetric);
                let apply: &dyn Fn(&[f64], &mut [f64]) = if self.options.matrix_free {
                    &matrix_free
                } else {
                    &assembled
                };
                // CG for the SPD systems (Jacobi-CG, and AMG's short cut steps).
                let krylov = if solver == Solver::Minres {
                    minres
                } else {
                    conjugate_gradient
                };
                krylov(
                    apply,
                    &dinv,
                    b,
                    x0,
                    self.options.tolerance,
                    self.options.max_iterations,
                )
                .map_err(|e| self.solve_error(e))
            }
        }
    }
}
