//! The finest matrix in single precision with 32-bit indices, for the smoother's products.
//!
//! A V-cycle's products are bandwidth-bound, and on the finest level they stream the whole
//! matrix: 16 bytes per entry in [`Csc`] (a usize index and an f64 value), 8 here. The
//! preconditioner only has to be a fixed symmetric positive definite operator, not A itself:
//! the copy holds (a_ij + a_ji)/2 rounded to f32, exactly symmetric even where the assembly
//! left a round-off asymmetry (2FD's L = D K G is a matrix product), and it moves the
//! spectrum by about 6e-8 relative, far inside the 10% margin of the Chebyshev interval's
//! upper end. CG still multiplies by A in double precision, so the solution and its
//! tolerance are unchanged; only the preconditioner differs, by that relative 6e-8.

use crate::Csc;

/// A symmetric matrix's columns (its rows) with u32 row indices and f32 values.
#[derive(Debug)]
pub(super) struct Compact {
    col_ptr: Vec<usize>,
    row_idx: Vec<u32>,
    values: Vec<f32>,
}

impl Compact {
    /// The compact copy of `a` (square, with a symmetric pattern, as the hierarchy's
    /// matrices are), or `None` when its rows do not fit 32-bit indices.
    pub(super) fn new(a: &Csc) -> Option<Compact> {
        u32::try_from(a.nrows()).ok()?;
        Some(Compact {
            col_ptr: a.col_ptr().to_vec(),
            // In range: every row index is below nrows, which fits in u32 (checked above).
            row_idx: a.row_idx().iter().map(|&i| i as u32).collect(),
            values: (0..a.ncols())
                .flat_map(|j| {
                    let (rows, vals) = a.column(j);
                    rows.iter()
                        .zip(vals)
                        .map(move |(&i, &v)| (0.5 * (v + a.get(j, i))) as f32)
                })
                .collect(),
        })
    }

    pub(super) fn bytes(&self) -> usize {
        8 * self.col_ptr.len() + 4 * self.row_idx.len() + 4 * self.values.len()
    }
}

/// y = A x for the symmetric matrices of the hierarchy, as a gather over A's columns with a
/// fixed order in each (so the bits do not depend on the thread count).
pub(super) trait Product {
    fn product(&self, x: &[f64], y: &mut [f64]);
}

impl Product for Csc {
    fn product(&self, x: &[f64], y: &mut [f64]) {
        self.matvec_transpose(x, y);
    }
}

impl Compact {
    /// Whether the copy has these column pointers.
    pub(super) fn has_col_ptr(&self, col_ptr: &[usize]) -> bool {
        self.col_ptr == col_ptr
    }

    /// y = A x with A's own values (`values`, in the order of the matrix the copy was made
    /// from, whose pattern it keeps): A's product bit for bit (the same terms summed in the
    /// same order), reading 32-bit row indices, 12 bytes an entry instead of 16.
    pub(super) fn product_with(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        assert_eq!(
            values.len(),
            self.row_idx.len(),
            "product_with: values of another pattern"
        );
        self.gather(values, |v| v, x, y);
    }

    fn gather<V: Copy + Sync>(
        &self,
        values: &[V],
        to_f64: impl Fn(V) -> f64 + Sync,
        x: &[f64],
        y: &mut [f64],
    ) {
        use rayon::prelude::*;
        assert_eq!(
            x.len() + 1,
            self.col_ptr.len(),
            "product: x has the wrong length"
        );
        assert_eq!(
            y.len() + 1,
            self.col_ptr.len(),
            "product: y has the wrong length"
        );
        let column = |j: usize| -> f64 {
            let range = self.col_ptr[j]..self.col_ptr[j + 1];
            crate::csc::lanes_dot(
                &self.row_idx[range.clone()],
                &values[range],
                x,
                |i| i as usize,
                &to_f64,
            )
        };
        // The same split as Csc::matvec_transpose.
        if self.values.len() < 1 << 15 {
            y.iter_mut().enumerate().for_each(|(j, v)| *v = column(j));
        } else {
            y.par_chunks_mut(1024).enumerate().for_each(|(c, out)| {
                for (i, v) in out.iter_mut().enumerate() {
                    *v = column(c * 1024 + i);
                }
            });
        }
    }
}

impl Product for Compact {
    fn product(&self, x: &[f64], y: &mut [f64]) {
        self.gather(&self.values, f64::from, x, y);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The f32 copy's product differs from the f64 one by the rounding of the values only:
    /// |Ã x − A x|_i ≤ 2⁻²⁴ Σ_j |a_ij x_j| (one f32 rounding per value, the sums in f64
    /// with the same order), plus the f64 sums' own round-off, far below. A copy that
    /// dropped or misplaced an entry misses it by O(|a_ij x_j|).
    #[test]
    fn the_single_precision_product_is_the_f64_one_to_f32_rounding() {
        let n = 300;
        let mut triplets = Vec::new();
        for i in 0..n {
            triplets.push((i, i, 4.0 + (i as f64 * 0.37).sin()));
            for d in [1, 7, 45] {
                let v = -0.1 - 0.3 * ((i * d) as f64 * 0.11).cos().abs();
                triplets.push((i, (i + d) % n, v));
                triplets.push(((i + d) % n, i, v));
            }
        }
        let a = Csc::from_triplets(n, n, &triplets).unwrap();
        let compact = Compact::new(&a).unwrap();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.73).sin() * 1e3).collect();
        let (mut exact, mut single) = (vec![0.0; n], vec![0.0; n]);
        a.product(&x, &mut exact);
        compact.product(&x, &mut single);
        let mut scale = vec![0.0; n];
        a.abs_matvec(&x.iter().map(|v| v.abs()).collect::<Vec<_>>(), &mut scale);
        let mut largest = 0.0f64;
        for i in 0..n {
            let bound = 2f64.powi(-24) * scale[i] * (1.0 + 1e-6);
            assert!(
                (single[i] - exact[i]).abs() <= bound,
                "row {i}: {} against {} (bound {bound:e})",
                single[i],
                exact[i]
            );
            largest = largest.max((single[i] - exact[i]).abs() / scale[i]);
        }
        assert!(largest > 0.0, "the values were not rounded");
        assert_eq!(compact.bytes(), 8 * (n + 1) + 8 * a.nnz());
        // With A's own values the 32-bit indices give A's product to the bit (the same
        // terms in the same order); a misplaced index or value would not.
        let mut with_values = vec![0.0; n];
        compact.product_with(a.values(), &x, &mut with_values);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&with_values), bits(&exact));
    }
}
