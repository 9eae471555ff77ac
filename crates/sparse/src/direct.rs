//! faer's sparse direct solvers behind concrete signatures: Cholesky (LLᵀ) and LU.

use crate::names::{CHOLESKY, LU};
use crate::{sequential, Csc, SolveError};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::{Conj, MatMut, Par, Side};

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
            col_ptr: a.col_ptr().to_vec(),
            row_idx: a.row_idx().to_vec(),
        })
    }

    /// New values on the same pattern: reuses the ordering and symbolic structure.
    pub fn refactor(&mut self, a: &Csc) -> Result<(), SolveError> {
        if a.col_ptr() != self.col_ptr || a.row_idx() != self.row_idx {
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
                at: match e {
                    faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                        format!("pivot {index}, a non-positive one")
                    }
                },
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

    /// Bytes of the factor: its values and the row indices of its structure, which a
    /// supernodal factor stores once per supernode rather than once per entry (faer chooses
    /// supernodal for the fill of 2D and 3D operators; 16 bytes an entry would count a
    /// simplicial factor's indices for it, up to 1.4× the whole process's peak).
    pub fn factor_bytes(&self) -> usize {
        use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
        let indices = match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => s.row_idx().len() + s.col_ptr().len(),
            SymbolicCholeskyRaw::Supernodal(s) => {
                s.row_idx().len() + s.col_ptr_for_row_idx().len() + s.col_ptr_for_val().len()
            }
        };
        8 * self.symbolic.len_val() + std::mem::size_of::<usize>() * indices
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
            n: a.nrows(),
            col_ptr: a.col_ptr().to_vec(),
            row_idx: a.row_idx().to_vec(),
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
        if a.col_ptr() != self.col_ptr || a.row_idx() != self.row_idx {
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
}
