//! The compressed-column matrix and its constructors.

use crate::SolveError;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};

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

    /// y = Aᵀ x, one column of A per entry of y: each y_j is summed over column j in a fixed
    /// order (four interleaved partial sums, [`lanes_dot`]), so the bits do not depend on
    /// how rayon splits the columns. For a symmetric A this is A x, computed as a gather that
    /// runs in parallel.
    pub fn matvec_transpose(&self, x: &[f64], y: &mut [f64]) {
        use rayon::prelude::*;
        assert_eq!(
            x.len(),
            self.nrows,
            "matvec_transpose: x has the wrong length"
        );
        assert_eq!(
            y.len(),
            self.ncols,
            "matvec_transpose: y has the wrong length"
        );
        let column = |j: usize| -> f64 {
            let range = self.col_ptr[j]..self.col_ptr[j + 1];
            lanes_dot(
                &self.row_idx[range.clone()],
                &self.values[range],
                x,
                |i| i,
                |v| v,
            )
        };
        // Below a few thousand entries the fork costs more than the sums.
        if self.nnz() < 1 << 15 {
            y.iter_mut().enumerate().for_each(|(j, v)| *v = column(j));
        } else {
            y.par_chunks_mut(1024).enumerate().for_each(|(c, out)| {
                for (i, v) in out.iter_mut().enumerate() {
                    *v = column(c * 1024 + i);
                }
            });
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
        // A symbolic pass first counts each column's rows, so that the product is allocated
        // once at its size: grown by doubling, its vectors held up to 3× its bytes while they
        // were copied, and kept up to 2× as spare capacity (2FD's assembly, L = D (K G), peaked
        // at twice the bytes it was estimated at; measured on the n = 128 ring).
        let mut mark = vec![usize::MAX; self.nrows];
        let mut nnz = 0;
        for j in 0..b.ncols {
            for &k in &b.row_idx[b.col_ptr[j]..b.col_ptr[j + 1]] {
                for &i in &self.row_idx[self.col_ptr[k]..self.col_ptr[k + 1]] {
                    if mark[i] != j {
                        mark[i] = j;
                        nnz += 1;
                    }
                }
            }
        }
        mark.iter_mut().for_each(|m| *m = usize::MAX);
        let mut work = vec![0.0; self.nrows];
        let mut col_ptr = Vec::with_capacity(b.ncols + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::with_capacity(nnz);
        let mut values = Vec::with_capacity(nnz);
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
        self.clone().into_diagonal_plus_scaled(d, s)
    }

    /// [`Csc::diagonal_plus_scaled`] in place: the same bits without a second matrix (the
    /// implicit stepper turns L into C − θ dt L so that the two are never held together).
    pub fn into_diagonal_plus_scaled(self, d: &[f64], s: f64) -> Result<Csc, SolveError> {
        if self.nrows != self.ncols || d.len() != self.nrows {
            return Err(SolveError::Invalid {
                solver: "csc",
                message: "diagonal_plus_scaled needs a square matrix and a matching diagonal"
                    .into(),
            });
        }
        let mut m = self;
        for j in 0..m.ncols {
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

    /// A matrix from its compressed columns, checked: `col_ptr` of length ncols + 1,
    /// monotone from 0 to nnz, row indices strictly increasing and below nrows in each
    /// column (the invariants [`Self::faer_ref`] relies on).
    pub(crate) fn from_parts(
        nrows: usize,
        ncols: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        values: Vec<f64>,
    ) -> Result<Csc, SolveError> {
        let bad = |message: String| SolveError::Invalid {
            solver: "csc",
            message,
        };
        if col_ptr.len() != ncols + 1 || col_ptr[0] != 0 || col_ptr[ncols] != row_idx.len() {
            return Err(bad("column pointers do not span the entries".into()));
        }
        if values.len() != row_idx.len() {
            return Err(bad("values and row indices differ in length".into()));
        }
        for j in 0..ncols {
            if col_ptr[j] > col_ptr[j + 1] {
                return Err(bad(format!("column pointer {j} decreases")));
            }
            let rows = &row_idx[col_ptr[j]..col_ptr[j + 1]];
            if rows.windows(2).any(|w| w[0] >= w[1]) || rows.last().is_some_and(|&i| i >= nrows) {
                return Err(bad(format!(
                    "column {j}: rows not increasing or out of range"
                )));
            }
        }
        Ok(Csc {
            nrows,
            ncols,
            col_ptr,
            row_idx,
            values,
        })
    }

    /// Stored bytes (indices and values).
    pub fn bytes(&self) -> usize {
        8 * (self.col_ptr.len() + self.row_idx.len() + self.values.len())
    }

    pub(crate) fn check_square(
        &self,
        solver: &'static str,
        b_len: Option<usize>,
    ) -> Result<(), SolveError> {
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

    pub(crate) fn faer_ref(&self) -> SparseColMatRef<'_, usize, f64> {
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

/// Σ_k value_k x[index_k] in four interleaved partial sums, added in a fixed order at the
/// end. One running sum makes every entry wait for the previous addition (the gather
/// products were latency-bound on that chain, `perf annotate`); four hide the latency, and
/// the order is still the same for any thread count.
#[inline(always)]
pub(crate) fn lanes_dot<I: Copy, V: Copy>(
    index: &[I],
    value: &[V],
    x: &[f64],
    to_index: impl Fn(I) -> usize,
    to_f64: impl Fn(V) -> f64,
) -> f64 {
    let mut acc = [0.0f64; 4];
    let (mut ci, mut cv) = (index.chunks_exact(4), value.chunks_exact(4));
    for (i4, v4) in (&mut ci).zip(&mut cv) {
        for l in 0..4 {
            acc[l] += to_f64(v4[l]) * x[to_index(i4[l])];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (&i, &v) in ci.remainder().iter().zip(cv.remainder()) {
        s += to_f64(v) * x[to_index(i)];
    }
    s
}
