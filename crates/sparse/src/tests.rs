//! Unit tests of the matrix, the direct solvers and the Krylov solvers.

use super::*;
use crate::krylov::norm;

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
    let a =
        Csc::from_triplets(2, 3, &[(1, 2, 1.0), (0, 2, 2.0), (1, 2, 0.5), (0, 0, 3.0)]).unwrap();
    assert_eq!(a.col_ptr(), [0, 1, 1, 3]);
    assert_eq!(a.row_idx(), [0, 0, 1]);
    assert_eq!(a.values(), [3.0, 2.0, 1.5]);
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
    let s =
        Csc::from_triplets(2, 2, &[(0, 0, 1.0), (1, 0, 1.0), (0, 1, 0.0), (1, 1, 0.0)]).unwrap();
    let e = Lu::factor(&s)
        .and_then(|lu| lu.solve(&[1.0, 2.0]))
        .unwrap_err();
    assert!(e.to_string().contains("LU"), "{e}");
    let e = conjugate_gradient(&apply, &dinv, &b, &vec![0.0; n], 1e-12, 1);
    assert!(e.is_err());
}
