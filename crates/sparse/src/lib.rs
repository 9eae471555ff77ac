//! # sph-sparse
//!
//! A small, **non-generic** sparse linear-algebra layer over plain data: a compressed-column
//! matrix ([`Csc`]), faer's sparse Cholesky ([`Cholesky`]) and LU ([`Lu`]), and hand-written
//! Jacobi-preconditioned Krylov solvers ([`conjugate_gradient`], [`minres`]).
//!
//! Why a crate of its own: faer's code is generic and is instantiated in whichever crate calls
//! it, so a debug build of the caller runs faer unoptimised (~700× slower, ENGINEERING.md).
//! Every faer call lives here behind concrete `f64`/`usize` signatures, and the workspace
//! compiles this crate at `opt-level = 3` in every profile. faer runs with `Par::Seq`, so
//! every result is deterministic.

// Index loops over rows and columns read like the formulae they implement.
#![allow(clippy::needless_range_loop)]

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use std::sync::Once;
use thiserror::Error;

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
fn sequential() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| faer::set_global_parallelism(Par::Seq));
}

/// A sparse matrix in compressed-column form: row indices sorted within each column, no
/// duplicates, explicit zeros kept (so a pattern stays fixed when values change).
///
/// The fields are private so that the invariants the unchecked faer view relies on
/// (`col_ptr` of length ncols + 1, monotone, ending at nnz; row indices sorted, unique and
/// below nrows in every column) hold for every value of this type: only the constructors
/// here make one, and they all keep them.
#[derive(Clone, Debug, PartialEq)]
pub struct Csc {
    nrows: usize,
    ncols: usize,
    /// `col_ptr[j]..col_ptr[j + 1]` indexes `row_idx` and `values` for column j.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
}

impl Default for Csc {
    /// The 0 × 0 matrix (its one column pointer keeps the invariants).
    fn default() -> Self {
        Csc {
            nrows: 0,
            ncols: 0,
            col_ptr: vec![0],
            row_idx: Vec::new(),
            values: Vec::new(),
        }
    }
}

impl Csc {
    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.nrows
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.ncols
    }

    /// `col_ptr()[j]..col_ptr()[j + 1]` indexes [`Csc::row_idx`] and [`Csc::values`] for
    /// column j.
    pub fn col_ptr(&self) -> &[usize] {
        &self.col_ptr
    }

    /// Row index of every stored entry.
    pub fn row_idx(&self) -> &[usize] {
        &self.row_idx
    }

    /// Value of every stored entry.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// From (row, column, value) triplets; duplicates are summed in the order given, so the
    /// same triplets in the same order always give the same bits.
    ///
    /// Two stable counting sorts (by row, then by column) cost O(nnz + n) and keep that order.
    pub fn from_triplets(
        nrows: usize,
        ncols: usize,
        triplets: &[(usize, usize, f64)],
    ) -> Result<Csc, SolveError> {
        if let Some(&(i, j, _)) = triplets.iter().find(|t| t.0 >= nrows || t.1 >= ncols) {
            return Err(SolveError::Invalid {
                solver: "csc",
                message: format!("triplet ({i}, {j}) outside a {nrows}×{ncols} matrix"),
            });
        }
        // Stable sort by row, then stable by column: sorted by (column, row), ties in input
        // order.
        let by_row = counting_sort(triplets.len(), nrows, |k| triplets[k].0, |k| k);
        let order = counting_sort(
            by_row.len(),
            ncols,
            |k| triplets[by_row[k]].1,
            |k| by_row[k],
        );
        let mut col_ptr = vec![0usize; ncols + 1];
        let mut row_idx = Vec::with_capacity(triplets.len());
        let mut values = Vec::with_capacity(triplets.len());
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let (i, j, v) = triplets[k];
            if last == Some((i, j)) {
                *values.last_mut().expect("an entry was pushed") += v;
            } else {
                row_idx.push(i);
                values.push(v);
                col_ptr[j + 1] += 1;
                last = Some((i, j));
            }
        }
        for j in 0..ncols {
            col_ptr[j + 1] += col_ptr[j];
        }
        Ok(Csc {
            nrows,
            ncols,
            col_ptr,
            row_idx,
            values,
        })
    }

    /// The n×n diagonal matrix diag(d).
    pub fn diagonal_matrix(d: &[f64]) -> Csc {
        let n = d.len();
        Csc {
            nrows: n,
            ncols: n,
            col_ptr: (0..=n).collect(),
            row_idx: (0..n).collect(),
            values: d.to_vec(),
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Rows and values of column j.
    pub fn column(&self, j: usize) -> (&[usize], &[f64]) {
        let r = self.col_ptr[j]..self.col_ptr[j + 1];
        (&self.row_idx[r.clone()], &self.values[r])
    }

    /// The stored value at (i, j), 0 when not stored (binary search in column j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (rows, vals) = self.column(j);
        rows.binary_search(&i).map(|k| vals[k]).unwrap_or(0.0)
    }

    /// The diagonal (0 where not stored).
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.nrows.min(self.ncols))
            .map(|i| self.get(i, i))
            .collect()
    }

    /// y = A x.
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.ncols, "matvec: x has the wrong length");
        assert_eq!(y.len(), self.nrows, "matvec: y has the wrong length");
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.ncols {
            let xj = x[j];
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                y[self.row_idx[k]] += self.values[k] * xj;
            }
        }
    }

    /// y = |A| |x|, the scale of the round-off of A x.
    pub fn abs_matvec(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.ncols);
        assert_eq!(y.len(), self.nrows);
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.ncols {
            let xj = x[j].abs();
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                y[self.row_idx[k]] += self.values[k].abs() * xj;
            }
        }
    }

    /// |A| entrywise.
    pub fn abs(&self) -> Csc {
        let mut m = self.clone();
        m.values.iter_mut().for_each(|v| *v = v.abs());
        m
    }

    /// Aᵀ (row indices sorted, as every `Csc`).
    pub fn transpose(&self) -> Csc {
        let mut col_ptr = vec![0usize; self.nrows + 1];
        for &i in &self.row_idx {
            col_ptr[i + 1] += 1;
        }
        for i in 0..self.nrows {
            col_ptr[i + 1] += col_ptr[i];
        }
        let mut next = col_ptr.clone();
        let mut row_idx = vec![0usize; self.nnz()];
        let mut values = vec![0.0; self.nnz()];
        for j in 0..self.ncols {
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[k];
                row_idx[next[i]] = j;
                values[next[i]] = self.values[k];
                next[i] += 1;
            }
        }
        Csc {
            nrows: self.ncols,
            ncols: self.nrows,
            col_ptr,
            row_idx,
            values,
        }
    }

    /// A B, by Gustavson's column algorithm: column j of the product is Σ_k B_kj A[:, k],
    /// accumulated in a dense work column (k ascending, so the result is deterministic).
    pub fn matmul(&self, b: &Csc) -> Result<Csc, SolveError> {
        if self.ncols != b.nrows {
            return Err(SolveError::Invalid {
                solver: "csc",
                message: format!(
                    "product of a {}×{} and a {}×{} matrix",
                    self.nrows, self.ncols, b.nrows, b.ncols
                ),
            });
        }
        let mut work = vec![0.0; self.nrows];
        let mut mark = vec![usize::MAX; self.nrows];
        let mut col_ptr = Vec::with_capacity(b.ncols + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::new();
        let mut values = Vec::new();
        let mut rows = Vec::new();
        for j in 0..b.ncols {
            rows.clear();
            for kb in b.col_ptr[j]..b.col_ptr[j + 1] {
                let k = b.row_idx[kb];
                let bkj = b.values[kb];
                for ka in self.col_ptr[k]..self.col_ptr[k + 1] {
                    let i = self.row_idx[ka];
                    if mark[i] != j {
                        mark[i] = j;
                        work[i] = 0.0;
                        rows.push(i);
                    }
                    work[i] += self.values[ka] * bkj;
                }
            }
            rows.sort_unstable();
            for &i in &rows {
                row_idx.push(i);
                values.push(work[i]);
            }
            col_ptr.push(row_idx.len());
        }
        Ok(Csc {
            nrows: self.nrows,
            ncols: b.ncols,
            col_ptr,
            row_idx,
            values,
        })
    }

    /// diag(d) + s A on A's pattern (which must hold the diagonal): the θ-method's
    /// C − θ dt L, with the same pattern for every dt so a symbolic factorisation is reused.
    pub fn diagonal_plus_scaled(&self, d: &[f64], s: f64) -> Result<Csc, SolveError> {
        if self.nrows != self.ncols || d.len() != self.nrows {
            return Err(SolveError::Invalid {
                solver: "csc",
                message: "diagonal_plus_scaled needs a square matrix and a matching diagonal"
                    .into(),
            });
        }
        let mut m = self.clone();
        for j in 0..self.ncols {
            let mut has_diagonal = false;
            for k in m.col_ptr[j]..m.col_ptr[j + 1] {
                m.values[k] *= s;
                if m.row_idx[k] == j {
                    m.values[k] += d[j];
                    has_diagonal = true;
                }
            }
            if !has_diagonal {
                return Err(SolveError::Invalid {
                    solver: "csc",
                    message: format!("column {j} has no stored diagonal entry"),
                });
            }
        }
        Ok(m)
    }

    /// max over stored entries of |A_ij − A_ji| (A square), and the largest |A_ij|.
    pub fn asymmetry(&self) -> (f64, f64) {
        let t = self.transpose();
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        for j in 0..self.ncols {
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[k];
                worst = worst.max((self.values[k] - t.get(i, j)).abs());
                scale = scale.max(self.values[k].abs());
            }
        }
        (worst, scale)
    }

    fn check_square(&self, solver: &'static str, b_len: Option<usize>) -> Result<(), SolveError> {
        if self.nrows != self.ncols {
            return Err(SolveError::Invalid {
                solver,
                message: format!("matrix is {}×{}, not square", self.nrows, self.ncols),
            });
        }
        if let Some(len) = b_len {
            if len != self.nrows {
                return Err(SolveError::Invalid {
                    solver,
                    message: format!("right-hand side has {len} entries for {} rows", self.nrows),
                });
            }
        }
        Ok(())
    }

    fn faer_ref(&self) -> SparseColMatRef<'_, usize, f64> {
        // Safety: `Csc`'s fields are private and every constructor in this file keeps
        // col_ptr of length ncols + 1, monotone with col_ptr[ncols] = nnz, and row indices
        // sorted, unique and below nrows in every column; no method changes the pattern.
        let symbolic = unsafe {
            SymbolicSparseColMatRef::new_unchecked(
                self.nrows,
                self.ncols,
                &self.col_ptr,
                None,
                &self.row_idx,
            )
        };
        SparseColMatRef::new(symbolic, &self.values)
    }
}

/// Indices 0..len stably sorted by `key` (< buckets), mapped through `item`.
fn counting_sort(
    len: usize,
    buckets: usize,
    key: impl Fn(usize) -> usize,
    item: impl Fn(usize) -> usize,
) -> Vec<usize> {
    let mut start = vec![0usize; buckets + 1];
    for k in 0..len {
        start[key(k) + 1] += 1;
    }
    for b in 0..buckets {
        start[b + 1] += start[b];
    }
    let mut out = vec![0usize; len];
    for k in 0..len {
        let b = key(k);
        out[start[b]] = item(k);
        start[b] += 1;
    }
    out
}

const CHOLESKY: &str = "Cholesky (faer sparse LLᵀ)";
const LU: &str = "LU (faer sparse, partial pivoting)";
const CG: &str = "CG (Jacobi-preconditioned)";
const MINRES: &str = "MINRES (Jacobi-preconditioned)";

/// A sparse LLᵀ factorisation (AMD ordering; simplicial or supernodal as faer chooses) of a
/// symmetric positive definite matrix. Only the lower triangle is read.
#[derive(Debug)]
pub struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    numeric: Vec<f64>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

impl Cholesky {
    /// Symbolic analysis and numeric factorisation of `a`.
    pub fn factor(a: &Csc) -> Result<Cholesky, SolveError> {
        let mut c = Self::analyse(a)?;
        c.refactor(a)?;
        Ok(c)
    }

    /// The symbolic analysis alone (AMD ordering and the factor's structure, no numeric
    /// work): [`Self::factor_nnz`] then says how much memory the factor will take before
    /// committing to it, and [`Self::refactor`] completes it without analysing again.
    pub fn analyse(a: &Csc) -> Result<Cholesky, SolveError> {
        sequential();
        a.check_square(CHOLESKY, None)?;
        let symbolic = factorize_symbolic_cholesky(
            a.faer_ref().symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .map_err(|e| SolveError::Invalid {
            solver: CHOLESKY,
            message: format!("symbolic analysis failed: {e:?}"),
        })?;
        Ok(Cholesky {
            numeric: Vec::new(),
            symbolic,
            col_ptr: a.col_ptr.clone(),
            row_idx: a.row_idx.clone(),
        })
    }

    /// New values on the same pattern: reuses the ordering and symbolic structure.
    pub fn refactor(&mut self, a: &Csc) -> Result<(), SolveError> {
        if a.col_ptr != self.col_ptr || a.row_idx != self.row_idx {
            return Err(SolveError::Invalid {
                solver: CHOLESKY,
                message: "refactor: the pattern differs from the analysed one".into(),
            });
        }
        self.numeric.clear();
        self.numeric.resize(self.symbolic.len_val(), 0.0);
        let scratch = self
            .symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
        let mut buffer = MemBuffer::try_new(scratch).map_err(|_| SolveError::Invalid {
            solver: CHOLESKY,
            message: "out of memory for the factorisation workspace".into(),
        })?;
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.numeric,
                a.faer_ref(),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .map_err(|e| SolveError::NotPositiveDefinite {
                solver: CHOLESKY,
                at: format!("{e:?}"),
            })?;
        Ok(())
    }

    /// x with A x = b.
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let n = self.symbolic.nrows();
        assert_eq!(b.len(), n, "Cholesky::solve: right-hand side length");
        assert!(
            !self.numeric.is_empty() || n == 0,
            "Cholesky::solve before the numeric factorisation (analyse, then refactor)"
        );
        let mut x = b.to_vec();
        let scratch = self.symbolic.solve_in_place_scratch::<f64>(1, Par::Seq);
        let mut buffer = MemBuffer::new(scratch);
        LltRef::new(&self.symbolic, &self.numeric).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, n, 1),
            Par::Seq,
            MemStack::new(&mut buffer),
        );
        x
    }

    /// Stored entries of the factor L (its fill-in, against the matrix's lower triangle),
    /// known from the symbolic analysis.
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// The solver's name, for reports and errors.
    pub fn name() -> &'static str {
        CHOLESKY
    }
}

/// A sparse LU factorisation (COLAMD ordering, partial pivoting) of a square matrix.
#[derive(Debug)]
pub struct Lu {
    symbolic: faer::sparse::linalg::solvers::SymbolicLu<usize>,
    numeric: faer::sparse::linalg::solvers::Lu<usize, f64>,
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

impl Lu {
    /// Symbolic analysis and numeric factorisation of `a`.
    pub fn factor(a: &Csc) -> Result<Lu, SolveError> {
        sequential();
        a.check_square(LU, None)?;
        let symbolic = faer::sparse::linalg::solvers::SymbolicLu::try_new(a.faer_ref().symbolic())
            .map_err(|e| SolveError::Invalid {
                solver: LU,
                message: format!("symbolic analysis failed: {e:?}"),
            })?;
        let numeric = Self::numeric(&symbolic, a)?;
        Ok(Lu {
            symbolic,
            numeric,
            n: a.nrows,
            col_ptr: a.col_ptr.clone(),
            row_idx: a.row_idx.clone(),
        })
    }

    fn numeric(
        symbolic: &faer::sparse::linalg::solvers::SymbolicLu<usize>,
        a: &Csc,
    ) -> Result<faer::sparse::linalg::solvers::Lu<usize, f64>, SolveError> {
        faer::sparse::linalg::solvers::Lu::try_new_with_symbolic(symbolic.clone(), a.faer_ref())
            .map_err(|e| SolveError::Singular {
                solver: LU,
                detail: format!("{e:?}"),
            })
    }

    /// New values on the same pattern: reuses the ordering.
    pub fn refactor(&mut self, a: &Csc) -> Result<(), SolveError> {
        if a.col_ptr != self.col_ptr || a.row_idx != self.row_idx {
            return Err(SolveError::Invalid {
                solver: LU,
                message: "refactor: the pattern differs from the analysed one".into(),
            });
        }
        self.numeric = Self::numeric(&self.symbolic, a)?;
        Ok(())
    }

    /// x with A x = b; a zero pivot shows up as non-finite values, reported as singular.
    pub fn solve(&self, b: &[f64]) -> Result<Vec<f64>, SolveError> {
        assert_eq!(b.len(), self.n, "Lu::solve: right-hand side length");
        let mut x = b.to_vec();
        self.numeric.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, self.n, 1),
        );
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(SolveError::Singular {
                solver: LU,
                detail: format!("solution entry {i} is {}", x[i]),
            });
        }
        Ok(x)
    }

    /// The solver's name, for reports and errors.
    pub fn name() -> &'static str {
        LU
    }
}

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

fn norm(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

fn true_residual(apply: &dyn Fn(&[f64], &mut [f64]), b: &[f64], x: &[f64]) -> f64 {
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

/// The MINRES solver's name, for reports and errors.
pub fn minres_name() -> &'static str {
    MINRES
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 1D Dirichlet Laplacian tridiag(−1, 2, −1) plus a shift: SPD, known solve.
    fn laplacian(n: usize, shift: f64) -> Csc {
        let mut t = Vec::new();
        for i in 0..n {
            t.push((i, i, 2.0 + shift));
            if i > 0 {
                t.push((i, i - 1, -1.0));
                t.push((i - 1, i, -1.0));
            }
        }
        Csc::from_triplets(n, n, &t).unwrap()
    }

    fn residual(a: &Csc, x: &[f64], b: &[f64]) -> f64 {
        let mut ax = vec![0.0; b.len()];
        a.matvec(x, &mut ax);
        ax.iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn triplets_sum_duplicates_and_sort() {
        let a = Csc::from_triplets(2, 3, &[(1, 2, 1.0), (0, 2, 2.0), (1, 2, 0.5), (0, 0, 3.0)])
            .unwrap();
        assert_eq!(a.col_ptr, vec![0, 1, 1, 3]);
        assert_eq!(a.row_idx, vec![0, 0, 1]);
        assert_eq!(a.values, vec![3.0, 2.0, 1.5]);
        assert_eq!(a.transpose().transpose(), a);
        assert!(Csc::from_triplets(2, 2, &[(2, 0, 1.0)]).is_err());
    }

    #[test]
    fn matmul_matches_dense() {
        let a = Csc::from_triplets(2, 3, &[(0, 0, 1.0), (1, 1, 2.0), (0, 2, 3.0)]).unwrap();
        let b = Csc::from_triplets(3, 2, &[(0, 0, 4.0), (2, 0, 5.0), (1, 1, 6.0)]).unwrap();
        let c = a.matmul(&b).unwrap();
        // [[1,0,3],[0,2,0]]·[[4,0],[0,6],[5,0]] = [[19,0],[0,12]]
        assert_eq!(c.get(0, 0), 19.0);
        assert_eq!(c.get(1, 1), 12.0);
        assert_eq!(c.nnz(), 2);
    }

    #[test]
    fn direct_and_krylov_solvers_agree() {
        let n = 200;
        let a = laplacian(n, 0.01);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.1).sin()).collect();
        let chol = Cholesky::factor(&a).unwrap();
        let x = chol.solve(&b);
        // Backward stable: residual ~ ε ‖A‖ ‖x‖ (‖A‖ = 4, ‖x‖ ≲ 1e3 here).
        assert!(residual(&a, &x, &b) < 1e-10, "cholesky");
        assert!(chol.factor_nnz() >= 2 * n - 1);
        // The symbolic analysis alone gives the structure the numeric factor then fills, and
        // completing it gives the same solve as a one-call factorisation.
        let mut analysed = Cholesky::analyse(&a).unwrap();
        assert_eq!(analysed.factor_nnz(), chol.factor_nnz());
        analysed.refactor(&a).unwrap();
        assert_eq!(analysed.solve(&b), x);
        let lu = Lu::factor(&a).unwrap();
        assert!(residual(&a, &lu.solve(&b).unwrap(), &b) < 1e-10, "lu");
        let apply = |x: &[f64], y: &mut [f64]| a.matvec(x, y);
        let dinv: Vec<f64> = a.diagonal().iter().map(|d| 1.0 / d).collect();
        let cg = conjugate_gradient(&apply, &dinv, &b, &vec![0.0; n], 1e-12, 10 * n).unwrap();
        assert!(cg.residual <= 1e-11, "cg residual {}", cg.residual);
        let mr = minres(&apply, &dinv, &b, &vec![0.0; n], 1e-12, 10 * n).unwrap();
        assert!(mr.residual <= 1e-11, "minres residual {}", mr.residual);
        // Indefinite and nearly singular (eigenvalues 2 − 2cos θ_k shifted to straddle 0, the
        // nearest 1e-5 from it): the
        // recurrence's estimate drifts from the true residual; restarts bring the true
        // 2-norm residual under the tolerance itself.
        let near = 2.0 - 2.0 * (50.0 * std::f64::consts::PI / (n as f64 + 1.0)).cos();
        let ind = laplacian(n, 1e-5 - near);
        let apply = |x: &[f64], y: &mut [f64]| ind.matvec(x, y);
        let dinv: Vec<f64> = ind.diagonal().iter().map(|d| 1.0 / d.abs()).collect();
        let mr = minres(&apply, &dinv, &b, &vec![0.0; n], 1e-12, 20 * n).unwrap();
        assert!(
            mr.residual <= 1e-12,
            "indefinite minres residual {}",
            mr.residual
        );
        assert!(residual(&ind, &mr.x, &b) <= 1e-12 * norm(&b));
        // Refactor with new values on the same pattern.
        let a2 = laplacian(n, 1.0);
        let mut chol = chol;
        chol.refactor(&a2).unwrap();
        assert!(residual(&a2, &chol.solve(&b), &b) < 1e-10);
    }

    #[test]
    fn failures_name_the_solver() {
        let n = 20;
        let a = laplacian(n, -2.5); // indefinite
        let e = Cholesky::factor(&a).unwrap_err();
        assert!(matches!(e, SolveError::NotPositiveDefinite { .. }), "{e}");
        assert!(e.to_string().contains("Cholesky"));
        let b = vec![1.0; n];
        let apply = |x: &[f64], y: &mut [f64]| a.matvec(x, y);
        let dinv = vec![1.0; n];
        let e = conjugate_gradient(&apply, &dinv, &b, &vec![0.0; n], 1e-12, 100).unwrap_err();
        assert!(e.to_string().contains("CG"), "{e}");
        // MINRES solves the indefinite (nonsingular) system.
        let mr = minres(&apply, &dinv, &b, &vec![0.0; n], 1e-12, 200).unwrap();
        assert!(mr.residual < 1e-10);
        // A singular matrix (a zero column): LU reports it.
        let s = Csc::from_triplets(2, 2, &[(0, 0, 1.0), (1, 0, 1.0), (0, 1, 0.0), (1, 1, 0.0)])
            .unwrap();
        let e = Lu::factor(&s)
            .and_then(|lu| lu.solve(&[1.0, 2.0]))
            .unwrap_err();
        assert!(e.to_string().contains("LU"), "{e}");
        let e = conjugate_gradient(&apply, &dinv, &b, &vec![0.0; n], 1e-12, 1);
        assert!(e.is_err());
    }
}
