//! The finest matrix without its weak couplings, for the hierarchy and its smoother.
//!
//! 2FD's matrix couples neighbours of neighbours, and most of those couplings are tiny: in
//! 3D (M4, h_fact 1.2, jitter 0.1, dt = 100× the explicit limit) 48% of the 403 entries a
//! row are below 10⁻³ √(a_ii a_jj), in 2D 30% of 69. The V-cycle streams the finest matrix
//! six times per CG iteration (degree-3 Chebyshev before and after), so building the
//! preconditioner from the matrix without them halves the bytes of its products while CG
//! still multiplies by A itself (BENCHMARKS.md §10: 3D 2e5, 27 → 29 iterations, 2.8–3.1 →
//! 2.0–2.1 s per step).

use crate::{Csc, SolveError};
use rayon::prelude::*;

/// Ã: the symmetric part S = ½(A + Aᵀ) of a square A with a positive diagonal, with each
/// off-diagonal s_ij below τ √(a_ii a_jj) in modulus dropped and |s_ij| added to the
/// diagonal (the same decision for (i, j) and (j, i), so Ã is exactly symmetric).
///
/// Ã − S = diag(Σ_j |e_ij|) − E, with E the dropped entries, is symmetric and diagonally
/// dominant with a non-negative diagonal, so it is positive semi-definite: Ã ⪰ S, and Ã is
/// SPD wherever S is. The compensation is what makes Ã ⪰ S; it also raises Ã's row sums by
/// twice the moduli of the dropped negative couplings, so a smooth vector's energy is higher
/// in Ã than in S (the constant's by 2 Σ |e_ij| over those), and more so as dt grows. It is
/// kept small by τ (the dropped couplings are below 10⁻³ of their diagonals), and measured
/// to cost 2 iterations in 29 at 100× the explicit limit (BENCHMARKS.md §10); it is why the
/// hierarchy is built from A wherever null vectors beyond the constant are kept (`super`).
pub(super) fn without_weak(a: &Csc, tau: f64) -> Result<Csc, SolveError> {
    let n = a.nrows();
    let diagonal = a.diagonal();
    if let Some(j) = (0..n).find(|&j| !(diagonal[j] > 0.0 && diagonal[j].is_finite())) {
        return Err(SolveError::NotPositiveDefinite {
            solver: crate::names::AMG_CG,
            at: format!("diagonal entry {j} is {:e}", diagonal[j]),
        });
    }
    // Column j's entry (i, v) as Ã has it: (kept, s_ij), the diagonal kept as it is.
    let entry = |i: usize, j: usize, v: f64| -> (bool, f64) {
        if i == j {
            return (true, v);
        }
        let s = 0.5 * (v + a.get(j, i));
        (s.abs() >= tau * (diagonal[i] * diagonal[j]).sqrt(), s)
    };
    // Two passes, so that Ã's arrays are the only copy beside A (at 1e6 particles in 3D a
    // list of kept entries per column beside them took 3.4 GB more): count, then fill.
    let counts: Vec<usize> = (0..n)
        .into_par_iter()
        .map(|j| {
            let (rows, vals) = a.column(j);
            rows.iter()
                .zip(vals)
                .filter(|&(&i, &v)| entry(i, j, v).0)
                .count()
        })
        .collect();
    let mut col_ptr = Vec::with_capacity(n + 1);
    col_ptr.push(0);
    for c in &counts {
        col_ptr.push(col_ptr.last().unwrap() + c);
    }
    let nnz = col_ptr[n];
    let (mut row_idx, mut values) = (vec![0usize; nnz], vec![0.0f64; nnz]);
    // Each column's slices of the output, so the columns fill in parallel.
    let mut columns = Vec::with_capacity(n);
    let (mut rows_rest, mut vals_rest) = (row_idx.as_mut_slice(), values.as_mut_slice());
    for (j, &c) in counts.iter().enumerate() {
        let (r, r_tail) = rows_rest.split_at_mut(c);
        let (v, v_tail) = vals_rest.split_at_mut(c);
        columns.push((j, r, v));
        (rows_rest, vals_rest) = (r_tail, v_tail);
    }
    columns.par_iter_mut().for_each(|(j, out_rows, out_vals)| {
        let j = *j;
        let (rows, vals) = a.column(j);
        let (mut k, mut dropped, mut diagonal_at) = (0, 0.0, None);
        for (&i, &v) in rows.iter().zip(vals) {
            match entry(i, j, v) {
                (true, s) => {
                    if i == j {
                        diagonal_at = Some(k);
                    }
                    out_rows[k] = i;
                    out_vals[k] = s;
                    k += 1;
                }
                (false, s) => dropped += s.abs(),
            }
        }
        // The diagonal is there: checked positive above.
        out_vals[diagonal_at.expect("a stored diagonal")] += dropped;
    });
    drop(columns);
    Csc::from_parts(n, n, col_ptr, row_idx, values)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric test matrix with couplings of every size, and a round-off asymmetry.
    fn matrix(n: usize) -> Csc {
        let mut triplets = Vec::new();
        for i in 0..n {
            triplets.push((i, i, 2.0 + (i as f64 * 0.31).sin().abs()));
            for (d, size) in [(1, 0.5), (3, 1e-2), (11, 1e-4), (29, 1e-6)] {
                let j = (i + d) % n;
                let v = -size * (1.0 + 0.5 * ((i * d) as f64 * 0.7).cos());
                triplets.push((i, j, v));
                triplets.push((j, i, v * (1.0 + 1e-15)));
            }
        }
        Csc::from_triplets(n, n, &triplets).unwrap()
    }

    /// Each off-diagonal entry is kept (as ½(a_ij + a_ji)) exactly when it reaches the
    /// threshold, the diagonal gains the dropped moduli, and the result is exactly symmetric.
    #[test]
    fn drops_exactly_the_weak_couplings_onto_the_diagonal() {
        let a = matrix(200);
        let tau = 1e-3;
        let f = without_weak(&a, tau).unwrap();
        let d = a.diagonal();
        for j in 0..a.ncols() {
            let (rows, vals) = a.column(j);
            let mut dropped = 0.0;
            for (&i, &v) in rows.iter().zip(vals) {
                if i == j {
                    continue;
                }
                let s = 0.5 * (v + a.get(j, i));
                if s.abs() >= tau * (d[i] * d[j]).sqrt() {
                    assert_eq!(f.get(i, j), s, "({i}, {j}) kept as the symmetric part");
                } else {
                    assert_eq!(f.get(i, j), 0.0, "({i}, {j}) dropped");
                    dropped += s.abs();
                }
                assert_eq!(f.get(i, j), f.get(j, i), "exactly symmetric");
            }
            assert!(
                dropped > 0.0,
                "column {j}: the test matrix has weak entries"
            );
            // The same additions in the same order as the construction.
            assert_eq!(f.get(j, j), a.get(j, j) + dropped);
        }
        assert!(f.nnz() < a.nnz());
    }

    /// Ã ⪰ S: xᵀ Ã x ≥ xᵀ A x for any x, up to the round-off of the two sums: a row's
    /// product sums at most 9 terms and xᵀy 300, so each energy is within (9 + 300) ε of
    /// Σ |a_ij x_i x_j| (first order; 310 ε taken). Without the compensation the test fails
    /// for some x (checked below).
    #[test]
    fn the_filtered_matrix_dominates_the_symmetric_part() {
        let a = matrix(300);
        let f = without_weak(&a, 1e-3).unwrap();
        let energy = |m: &Csc, x: &[f64]| -> (f64, f64) {
            let mut y = vec![0.0; x.len()];
            m.matvec(x, &mut y);
            let mut scale = vec![0.0; x.len()];
            m.abs_matvec(&x.iter().map(|v| v.abs()).collect::<Vec<_>>(), &mut scale);
            (
                x.iter().zip(&y).map(|(p, q)| p * q).sum(),
                x.iter().zip(&scale).map(|(p, q)| p.abs() * q).sum(),
            )
        };
        let gain: Vec<f64> = (0..300).map(|j| f.get(j, j) - a.get(j, j)).collect();
        let mut uncompensated_below = 0;
        for seed in 0..20u64 {
            let x: Vec<f64> = (0..300)
                .map(|i| (((i as u64 + 1) * (seed + 3) * 2654435761) % 1000) as f64 / 500.0 - 1.0)
                .collect();
            let ((ea, sa), (ef, sf)) = (energy(&a, &x), energy(&f, &x));
            let tolerance = 310.0 * f64::EPSILON * (sa + sf);
            assert!(ef >= ea - tolerance, "seed {seed}: {ef} < {ea}");
            let without: f64 = ef - (0..300).map(|j| gain[j] * x[j] * x[j]).sum::<f64>();
            uncompensated_below += (without < ea - tolerance) as usize;
        }
        assert!(
            uncompensated_below > 0,
            "the test cannot tell the compensation is there"
        );
    }

    /// A hierarchy built with `drop_tolerance` streams Ã (fewer entries in its f32 copy)
    /// and, as an SPD preconditioner of A, still takes CG to A's solution: the residual that
    /// CG recomputes from x is A's, within the tolerance asked for.
    #[test]
    fn the_hierarchy_of_the_filtered_matrix_preconditions_a() {
        use crate::{preconditioned_cg, Amg, AmgOptions};
        let a = matrix(400);
        let keep = AmgOptions {
            max_coarse: 40,
            ..AmgOptions::default()
        };
        let drop = AmgOptions {
            drop_tolerance: 1e-3,
            ..keep
        };
        let b: Vec<f64> = (0..400).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut bytes = Vec::new();
        for options in [keep, drop] {
            let h = Amg::new(&a, options).unwrap();
            bytes.push(h.bytes());
            let apply = |x: &[f64], y: &mut [f64]| a.matvec(x, y);
            let cycle = |r: &[f64], z: &mut [f64]| h.apply(&a, r, z).unwrap();
            let sol = preconditioned_cg(&apply, &cycle, &b, &vec![0.0; 400], 1e-10, 200).unwrap();
            assert!(sol.residual <= 1e-10, "residual {:e}", sol.residual);
        }
        assert!(
            bytes[1] < bytes[0],
            "the dropped hierarchy holds {} against {}",
            bytes[1],
            bytes[0]
        );
    }
}
