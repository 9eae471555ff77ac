//! # sph-sparse
//!
//! A small, **non-generic** sparse linear-algebra layer over plain data: a compressed-column
//! matrix ([`Csc`]), faer's sparse Cholesky ([`Cholesky`]) and LU ([`Lu`]), hand-written
//! Jacobi-preconditioned Krylov solvers ([`conjugate_gradient`], [`minres`]), and faer's CG
//! and BiCGStab ([`preconditioned_cg`], [`bicgstab`]) with the two preconditioners written
//! here: smoothed-aggregation multigrid ([`Amg`]) and ILU(0) ([`Ilu0`]).
//!
//! The files follow faer's seams: `csc.rs` (the matrix), `direct.rs` (factorisations),
//! `krylov.rs` (Jacobi-preconditioned iterative solvers), `preconditioned.rs` (faer's
//! solvers over a preconditioner function), `amg/` and `ilu.rs` (the preconditioners).
//! No well-kept Rust AMG exists; binding hypre or PETSc would need a C
//! tool chain and MPI on every user's machine, so the multigrid is written here, in about
//! 600 lines that follow Vaněk, Mandel & Brezina's algorithm step by step.
//!
//! Every solver is named by one constant in [`names`], used
//! in its errors and in the reports that quote it.
//!
//! Why a crate of its own: faer's code is generic and is instantiated in whichever crate calls
//! it, so a debug build of the caller runs faer unoptimised (measured about 700× slower on a
//! sparse Cholesky factorisation).
//! Every faer call lives here behind concrete `f64`/`usize` signatures, and the workspace
//! compiles this crate at `opt-level = 3` in every profile. faer runs with `Par::Seq`, so
//! every result is deterministic.

// Index loops over rows and columns read like the formulae they implement.
#![allow(clippy::needless_range_loop)]

mod amg;
mod csc;
mod direct;
mod ilu;
mod krylov;
mod preconditioned;
#[cfg(test)]
mod tests;

pub use amg::{Amg, AmgOptions};
pub use csc::Csc;
pub use direct::{Cholesky, Lu};
pub use ilu::Ilu0;
pub use krylov::{conjugate_gradient, minres, Krylov};
pub use preconditioned::{bicgstab, preconditioned_cg, Apply};

use faer::Par;
use std::sync::Once;
use thiserror::Error;

/// The solvers' names, as every error and report quotes them.
pub mod names {
    /// faer's sparse Cholesky.
    pub const CHOLESKY: &str = "Cholesky (faer sparse LLᵀ)";
    /// faer's sparse LU.
    pub const LU: &str = "LU (faer sparse, partial pivoting)";
    /// Jacobi-preconditioned conjugate gradients.
    pub const CG: &str = "CG (Jacobi-preconditioned)";
    /// Jacobi-preconditioned restarted MINRES.
    pub const MINRES: &str = "MINRES (Jacobi-preconditioned)";
    /// Smoothed-aggregation AMG-preconditioned conjugate gradients (faer's CG).
    pub const AMG_CG: &str = "AMG-CG (smoothed aggregation, Chebyshev smoothing)";
    /// ILU(0)-preconditioned BiCGStab (faer's BiCGStab).
    pub const BICGSTAB: &str = "BiCGStab (ILU(0)-preconditioned)";
}

/// Why a solve failed; every variant names the solver.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum SolveError {
    /// Cholesky met a non-positive pivot, or CG a direction with pᵀAp ≤ 0.
    #[error("{solver}: matrix is not positive definite (at {at})")]
    NotPositiveDefinite {
        /// The solver.
        solver: &'static str,
        /// Where it was found (pivot index or iteration).
        at: String,
    },
    /// LU found no usable pivot, or a direct solve produced non-finite values.
    #[error("{solver}: matrix is singular ({detail})")]
    Singular {
        /// The solver.
        solver: &'static str,
        /// What was seen.
        detail: String,
    },
    /// An iterative solver stopped before reaching its tolerance.
    #[error("{solver}: not converged after {iterations} iterations (relative residual {residual:e}, tolerance {tolerance:e})")]
    NotConverged {
        /// The solver.
        solver: &'static str,
        /// Iterations done.
        iterations: usize,
        /// ‖b − A x‖₂ / ‖b‖₂ at the stop.
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
    /// Inputs of the wrong shape, a pattern that does not match, or an allocation failure.
    #[error("{solver}: {message}")]
    Invalid {
        /// The solver (or "csc").
        solver: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// faer's global parallelism is process-wide: set it to sequential once, before any faer call,
/// so factorisations are deterministic (and do not compete with rayon for the 2 cores).
pub(crate) fn sequential() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| faer::set_global_parallelism(Par::Seq));
}
