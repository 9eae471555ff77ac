//! Incomplete LU with no fill, ILU(0) (Saad, *Iterative Methods*, §10.3): the preconditioner
//! of BiCGStab for the non-symmetric direct operator, whose LU factor fills in too much to
//! reach 1e6 particles.

use crate::names::BICGSTAB;
use crate::{Csc, SolveError};

/// L U ≈ A on A's own pattern (L unit lower, U upper), stored by rows.
#[derive(Clone, Debug)]
pub struct Ilu0 {
    /// A by rows: `ptr[i]..ptr[i + 1]` indexes `cols` and `vals` of row i, columns ascending;
    /// after the factorisation the entries left of the diagonal are L's, the rest U's.
    ptr: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    /// Position of each row's diagonal entry.
    diag: Vec<usize>,
}

impl Ilu0 {
    /// Factorises `a` (square, every diagonal entry stored).
    pub fn new(a: &Csc) -> Result<Ilu0, SolveError> {
        a.check_square(BICGSTAB, None)?;
        let n = a.nrows();
        // The columns of Aᵀ are the rows of A, with column indices sorted.
        let rows = a.transpose();
        let ptr = rows.col_ptr().to_vec();
        let cols = rows.row_idx().to_vec();
        let mut vals = rows.values().to_vec();
        let mut diag = vec![0; n];
        for i in 0..n {
            let row = &cols[ptr[i]..ptr[i + 1]];
            diag[i] = ptr[i]
                + row.binary_search(&i).map_err(|_| SolveError::Singular {
                    solver: BICGSTAB,
                    detail: format!("ILU(0): row {i} has no stored diagonal entry"),
                })?;
        }
        // Row i, IKJ order: for each k < i in the row, l_ik = a_ik / u_kk, then subtract
        // l_ik × (row k of U) where row i has an entry (no fill).
        let mut position = vec![usize::MAX; n];
        for i in 0..n {
            for q in ptr[i]..ptr[i + 1] {
                position[cols[q]] = q;
            }
            for q in ptr[i]..diag[i] {
                let k = cols[q];
                let pivot = vals[diag[k]];
                let l = vals[q] / pivot;
                vals[q] = l;
                for s in diag[k] + 1..ptr[k + 1] {
                    let target = position[cols[s]];
                    if target != usize::MAX {
                        vals[target] -= l * vals[s];
                    }
                }
            }
            for q in ptr[i]..ptr[i + 1] {
                position[cols[q]] = usize::MAX;
            }
            let u = vals[diag[i]];
            if !(u.abs() > 0.0 && u.is_finite()) {
                return Err(SolveError::Singular {
                    solver: BICGSTAB,
                    detail: format!("ILU(0): pivot {i} is {u:e}"),
                });
            }
        }
        Ok(Ilu0 {
            ptr,
            cols,
            vals,
            diag,
        })
    }

    /// z = U⁻¹ L⁻¹ r (two triangular solves, serial: each row needs the ones before it).
    pub fn apply(&self, r: &[f64], z: &mut [f64]) {
        let n = self.diag.len();
        assert_eq!(r.len(), n, "Ilu0::apply: right-hand side length");
        assert_eq!(z.len(), n, "Ilu0::apply: solution length");
        for i in 0..n {
            let mut s = r[i];
            for q in self.ptr[i]..self.diag[i] {
                s -= self.vals[q] * z[self.cols[q]];
            }
            z[i] = s;
        }
        for i in (0..n).rev() {
            let mut s = z[i];
            for q in self.diag[i] + 1..self.ptr[i + 1] {
                s -= self.vals[q] * z[self.cols[q]];
            }
            z[i] = s / self.vals[self.diag[i]];
        }
    }

    /// Stored bytes.
    pub fn bytes(&self) -> usize {
        8 * (self.ptr.len() + self.cols.len() + self.vals.len() + self.diag.len())
    }
}
