//! The operators as sparse matrices (src/assemble.rs): L T equals C times the rate, fast and
//! reference matrices agree, and L has the symmetry and sign its operator declares in
//! `OperatorName::properties()`.
//!
//! Round-off bounds follow tests/operators.rs: a sum of N terms evaluated in two orders differs
//! by ≤ 2(N−1) ε Σ|terms| (Higham 2002, §4.2), and each term's own evaluation adds a few tens of
//! ε; c = 2 N_ngb + 64 covers one level of summation. 2FD's entries are sums over a second
//! neighbour level (L = M D K G), so its bounds use the scale |M D| |K| |G| |T| and twice c.
// Index loops over particles read like the sums they check.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{n_for, prepared, psd_from};
use proptest::prelude::*;
use sph_diffusion::assemble::{capacity, operator_matrix, Csc, OperatorMatrix};
use sph_diffusion::conductivity::{Conductivity, Mean};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::{rate, ArtificialConductivity, Context, OperatorName, Rates};
use sph_diffusion::particles::{Lattice, SplitMix64};
use sph_diffusion::setup::Prepared;
use sph_diffusion::CodePath;
use std::sync::Mutex;

const EPS: f64 = f64::EPSILON;

/// Worst measured error / bound per check, over all cases run (printed with --nocapture).
static WORST: Mutex<[f64; 6]> = Mutex::new([0.0; 6]);
const NAMES: [&str; 6] = [
    "L·T vs C·rate",
    "fast vs reference L",
    "|L_ab − L_ba|",
    "xᵀLx (positive part)",
    "λ_max(L) by power iteration",
    "L·1 (constant field)",
];

fn record(k: usize, ratio: f64) {
    let mut w = WORST.lock().unwrap();
    w[k] = w[k].max(ratio);
}

fn report() {
    let w = WORST.lock().unwrap();
    let s: Vec<String> = NAMES
        .iter()
        .zip(w.iter())
        .map(|(n, r)| format!("{n}: {r:.3e}"))
        .collect();
    println!("worst error/bound so far: {}", s.join("; "));
}

#[derive(Clone, Copy, Debug)]
enum Field {
    /// One random PSD tensor.
    Constant,
    /// k_a I varying by two orders of magnitude, harmonic mean (Brookshaw runs on it).
    VariableIsotropic,
    /// A random PSD tensor per particle (∇·K ≠ 0, so the direct operator's ∇K·∇T term works).
    VariableTensor,
}

use common::OperatorCase as Case;

fn case() -> impl Strategy<Value = Case> {
    common::operator_case(140)
}

/// The conductivity field a case names.
fn field(c: &Case) -> Field {
    [
        Field::Constant,
        Field::VariableIsotropic,
        Field::VariableTensor,
    ][c.field]
}

fn conductivity(c: &Case, p: &Prepared) -> Conductivity {
    let dim = p.set.dim();
    let n = p.set.len();
    match field(c) {
        Field::Constant => Conductivity::constant_tensor(n, psd_from(&c.tensor, dim)).unwrap(),
        Field::VariableIsotropic => {
            let k = (0..n)
                .map(|a| 10f64.powf((p.set.pos[0][a] * 3.0).sin()))
                .collect();
            Conductivity::isotropic_field(k, dim, Mean::Harmonic).unwrap()
        }
        Field::VariableTensor => {
            let mut rng = SplitMix64::new(c.seed);
            let base = psd_from(&c.tensor, dim);
            let t = (0..n)
                .map(|_| {
                    let s = 1.0 + rng.next_f64();
                    let mut k = base;
                    k.0.iter_mut().for_each(|x| *x *= s);
                    for d in 0..dim {
                        k[d] += 0.1 * rng.next_f64(); // + a small isotropic part: still PSD
                    }
                    k
                })
                .collect();
            Conductivity::tensor_field(t).unwrap()
        }
    }
}

fn random(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    (0..n).map(|_| rng.symmetric()).collect()
}

fn operators_for(k: &Conductivity) -> Vec<OperatorName> {
    OperatorName::ALL
        .into_iter()
        .filter(|op| op.anisotropic() || k.scalar().is_some())
        .collect()
}

/// The entrywise round-off scale S of L: |L| for the one-level operators, |M D||K||G| for
/// 2FD (whose entries are sums of products over a second neighbour level).
fn entry_scale(m: &OperatorMatrix) -> Csc {
    match &m.factors {
        Some(f) => {
            let s = f
                .divergence
                .abs()
                .matmul(&f.conductivity.abs().matmul(&f.gradient.abs()).unwrap())
                .unwrap();
            // The artificial term (if any) is added to L after the product.
            let extra = m.l.abs();
            let mut t = Vec::new();
            for mm in [&s, &extra] {
                for j in 0..mm.ncols() {
                    let (r, v) = mm.column(j);
                    t.extend(r.iter().zip(v).map(|(&i, &x)| (i, j, x)));
                }
            }
            Csc::from_triplets(s.nrows(), s.ncols(), &t).unwrap()
        }
        None => m.l.abs(),
    }
}

/// Per-row Σ_b S_ab.
fn row_sums(s: &Csc) -> Vec<f64> {
    let mut out = vec![0.0; s.nrows()];
    s.abs_matvec(&vec![1.0; s.ncols()], &mut out);
    out
}

struct Setup {
    p: Prepared,
    k: Conductivity,
    artificial: Option<ArtificialConductivity>,
    kernel: KernelName,
}

impl Setup {
    fn new(c: &Case) -> Setup {
        let n = n_for(c.lattice, c.kernel, c.hfact, c.jitter);
        let p = prepared(c.lattice, n, c.jitter, c.seed, c.kernel, c.hfact);
        let k = conductivity(c, &p);
        Setup {
            p,
            k,
            artificial: c.artificial.then_some(ArtificialConductivity {
                alpha: 0.5,
                v_sig: 0.3,
            }),
            kernel: c.kernel,
        }
    }

    fn ctx(&self) -> Context<'_> {
        Context {
            artificial: self.artificial,
            ..Context::new(&self.p.set, &self.p.neighbours, self.kernel, &self.k)
        }
    }

    /// c = 2 N_ngb + 64 (module notes).
    fn c_round(&self) -> f64 {
        let n_ngb = (0..self.p.set.len())
            .map(|a| self.p.neighbours.of(a).len())
            .max()
            .unwrap() as f64;
        2.0 * n_ngb + 64.0
    }
}

proptest! {
    #![proptest_config(common::proptest_config(Some(32)))]

    /// L T = C · du/dt of the rate for every operator, and the fast matrix matches the
    /// reference one row by row.
    #[test]
    fn matrix_reproduces_the_rate(c in case()) {
        let s = Setup::new(&c);
        let ctx = s.ctx();
        let n = s.p.set.len();
        let t: Vec<f64> = (0..n)
            .map(|a| s.p.set.pos[0][a].sin() + 0.5 * random(n, c.seed)[a])
            .collect();
        let cap = capacity(&ctx);
        for op in operators_for(&s.k) {
            let reference = operator_matrix(op, CodePath::Reference, &ctx).unwrap();
            let fast = operator_matrix(op, CodePath::Fast, &ctx).unwrap();
            let mut r = Rates::new(n);
            rate(op, CodePath::Reference, &ctx, &t, &mut r).unwrap();
            let scale_matrix = entry_scale(&reference);
            let mut lt = vec![0.0; n];
            let mut lt_scale = vec![0.0; n];
            reference.l.matvec(&t, &mut lt);
            scale_matrix.abs_matvec(&t, &mut lt_scale);
            let levels = if reference.factors.is_some() { 2.0 } else { 1.0 };
            let cr = levels * s.c_round();
            for a in 0..n {
                let want = cap[a] * r.du_dt[a];
                let tol = cr * EPS * (lt_scale[a] + cap[a] * r.magnitude[a]);
                let err = (lt[a] - want).abs();
                record(0, err / tol);
                prop_assert!(err <= tol,
                    "{op} particle {a}: (L T) = {:e}, C du/dt = {want:e} (tol {tol:e})", lt[a]);
            }
            // A constant field: every rate is exactly 0 on the rate path (tests/operators.rs);
            // the rows of L cancel, so L·1 is zero to the round-off of its entries.
            let scale_rows = row_sums(&scale_matrix);
            for m in [&reference, &fast] {
                let mut l1 = vec![0.0; n];
                m.l.matvec(&vec![1.0; n], &mut l1);
                for a in 0..n {
                    let tol = cr * EPS * scale_rows[a];
                    record(5, l1[a].abs() / tol);
                    prop_assert!(l1[a].abs() <= tol, "{op} row {a}: (L 1) = {:e} (tol {tol:e})", l1[a]);
                }
            }
            // Same triplet order on both paths: identical patterns.
            prop_assert_eq!(&fast.l.col_ptr(), &reference.l.col_ptr(), "{} pattern", op);
            prop_assert_eq!(&fast.l.row_idx(), &reference.l.row_idx(), "{} pattern", op);
            // Entries differ only by the kernel forms' round-off: bound per row by the row's
            // scale (the transpose's columns are the rows).
            let rows_scale = row_sums(&scale_matrix.transpose());
            let diff = fast.l.transpose();
            let reft = reference.l.transpose();
            for a in 0..n {
                let (_, fv) = diff.column(a);
                let (_, rv) = reft.column(a);
                let tol = cr * EPS * rows_scale[a];
                for (x, y) in fv.iter().zip(rv) {
                    record(1, (x - y).abs() / tol);
                    prop_assert!((x - y).abs() <= tol, "{op} row {a}: fast {x:e} vs reference {y:e}");
                }
            }
        }
        report();
    }

    /// Symmetry and negative semi-definiteness where `properties()` declares them: the
    /// Rayleigh quotient of random vectors, and the top eigenvalue of L by power iteration on
    /// L + σI (σ = max_a Σ_b |L_ab| ≥ ρ(L) by Gershgorin, so every eigenvalue of L + σI is ≥ 0
    /// and the dominant one is σ + λ_max(L)).
    #[test]
    fn matrix_has_the_declared_symmetry_and_sign(c in case()) {
        let s = Setup::new(&c);
        let ctx = s.ctx();
        let n = s.p.set.len();
        for op in operators_for(&s.k) {
            let props = op.properties();
            let m = operator_matrix(op, CodePath::Fast, &ctx).unwrap();
            let scale = entry_scale(&m);
            let levels = if m.factors.is_some() { 2.0 } else { 1.0 };
            let cr = levels * s.c_round();
            if props.symmetric {
                let lt = m.l.transpose();
                let st = scale.transpose();
                // An entry whose kernel factors sit at q within round-off of the support edge
                // (a lattice shell exactly on R h, e.g. h_fact 1.0 with Wendland C2 on a line)
                // is itself round-off-sized: F there carries an absolute error of order
                // ε max|f″| times the kernel's scale, which is set by the row's largest
                // entries, not by its own size. So the bound adds ε times the row's largest
                // entry scale (found by proptest: entries of 8e-17 differing by 2%).
                let mut row_max = vec![0.0f64; n];
                for j in 0..n {
                    let (rows, vals) = scale.column(j);
                    for (&i, &v) in rows.iter().zip(vals) {
                        row_max[i] = row_max[i].max(v);
                    }
                }
                for j in 0..n {
                    let (rows, vals) = m.l.column(j);
                    for (&i, &v) in rows.iter().zip(vals) {
                        let tol = cr * EPS * (scale.get(i, j) + st.get(i, j) + row_max[i].max(row_max[j]));
                        let err = (v - lt.get(i, j)).abs();
                        record(2, err / tol);
                        prop_assert!(err <= tol,
                            "{op}: L[{i}][{j}] = {v:e} but L[{j}][{i}] = {:e}", lt.get(i, j));
                    }
                }
            }
            if props.negative_semidefinite {
                let mut lx = vec![0.0; n];
                let mut sx = vec![0.0; n];
                for trial in 0..4 {
                    let x = random(n, c.seed * 7 + trial);
                    m.l.matvec(&x, &mut lx);
                    scale.abs_matvec(&x, &mut sx);
                    let q: f64 = (0..n).map(|a| x[a] * lx[a]).sum();
                    let q_scale: f64 = (0..n).map(|a| x[a].abs() * sx[a]).sum();
                    // One more sum of N terms on top of the row sums.
                    let tol = (cr + 2.0 * n as f64) * EPS * q_scale;
                    record(3, q.max(0.0) / tol);
                    prop_assert!(q <= tol, "{op}: xᵀLx = {q:e} > 0 (tol {tol:e})");
                }
                let sigma = row_sums(&m.l).into_iter().fold(0.0, f64::max);
                if sigma == 0.0 {
                    continue; // K = 0 (a rank-0 random tensor): L = 0, nothing to iterate
                }
                let mut x = random(n, c.seed + 99);
                let mut y = vec![0.0; n];
                let mut mu = 0.0;
                for _ in 0..30 {
                    let nx = x.iter().map(|v| v * v).sum::<f64>().sqrt();
                    x.iter_mut().for_each(|v| *v /= nx);
                    m.l.matvec(&x, &mut y);
                    for a in 0..n {
                        y[a] += sigma * x[a];
                    }
                    mu = (0..n).map(|a| x[a] * y[a]).sum::<f64>();
                    std::mem::swap(&mut x, &mut y);
                }
                // The Rayleigh quotient of a unit vector with L + σI, each of its N products
                // accurate to c ε (|L| + σ)|x| ≤ 2 c ε σ, plus the final sum of N terms.
                let lambda_max = mu - sigma;
                let tol = (cr + 2.0 * n as f64) * EPS * 2.0 * sigma;
                record(4, lambda_max.max(0.0) / tol);
                prop_assert!(lambda_max <= tol, "{op}: λ_max(L) ≈ {lambda_max:e} > 0 (σ = {sigma:e})");
            }
        }
        report();
    }
}

/// The 2FD matrix is formed from its factors: its pattern reaches two supports (about 4× the
/// one-level stencil in 2D), and it matches G's and D's shapes.
#[test]
fn two_first_derivatives_matrix_is_the_product_of_its_factors() {
    let p = prepared(Lattice::Square, 16, 0.1, 1, KernelName::M4, 1.2);
    let k = Conductivity::isotropic(p.set.len(), 2, 1.0).unwrap();
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    let n = p.set.len();
    let m = operator_matrix(OperatorName::TwoFirstDerivatives, CodePath::Fast, &ctx).unwrap();
    let f = m.factors.as_ref().unwrap();
    assert_eq!((f.gradient.nrows(), f.gradient.ncols()), (2 * n, n));
    assert_eq!((f.divergence.nrows(), f.divergence.ncols()), (n, 2 * n));
    let b = operator_matrix(OperatorName::Brookshaw, CodePath::Fast, &ctx).unwrap();
    let ratio = m.l.nnz() as f64 / b.l.nnz() as f64;
    println!(
        "N = {n}: nnz(L) 2FD {} vs Brookshaw {} (ratio {ratio:.2}), mean neighbours {:.1}",
        m.l.nnz(),
        b.l.nnz(),
        p.neighbours.mean_count()
    );
    // Twice the radius: ≈ 4× the area in 2D (fewer on a 16² periodic box, which wraps).
    assert!(ratio > 2.5, "2FD stencil too narrow: {ratio}");
}
