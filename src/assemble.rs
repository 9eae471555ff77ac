//! The operators as sparse matrices (docs/theory.md §5): C dT/dt = L T with C = diag(m_a c_v) and
//! L_ab the coefficient of T_b in m_a du_a/dt, for K independent of T (a K(T) is frozen by the
//! caller at the current field).
//!
//! Every entry comes from the operator's own pair functions (src/operator/*), never from a
//! second copy of a formula:
//! - Brookshaw and Español–Revenga are pairwise, du_a/dt = Σ_b c_ab (T_a − T_b):
//!   L_ab = −m_a c_ab (b ≠ a), L_aa = m_a Σ_b c_ab.
//! - Direct: ρ_a du_a/dt = g_a·(Σ_b V_b (T_b − T_a) ∇W_ab) + Σ_b V_b (T_b − T_a) K_a:∇∇W_ab with
//!   g_a = Σ_b V_b (K_b − K_a)∇W_ab independent of T, so the product of the two sums is linear
//!   in T: L_ab = (m_a/ρ_a) V_b [g_a·∇W_ab + K_a:∇∇W_ab] (b ≠ a), L_aa = −Σ_{b≠a} L_ab.
//! - 2FD: L = (M D) K G, a product of the gradient matrix G (νN × N), the block-diagonal
//!   K (νN × νN) and the divergence matrix D (N × νN) scaled by M = diag(m). It is formed with
//!   sparse products, never from per-pair triplets of the product, which would need
//!   N (N_ngb + 1)² entries (docs/theory.md §5).
//! - The artificial conductivity, when the context has it, is pairwise and adds like
//!   Brookshaw's term.
//!
//! The reference path is serial with the reference kernel forms; the fast path runs rayon
//! over rows with the fast forms and concatenates the rows in order, so both emit their
//! triplets in the same order and differ only by the kernel forms' round-off.

use crate::error::{Error, Result};
use crate::kernel::Normalised;
use crate::operator::{
    brookshaw, check, direct, espanol_revenga, rate, two_first_derivatives as tfd, Context,
    FastForm, Form, OperatorName, Pair, Rates, ReferenceForm,
};
use crate::CodePath;
pub use sph_sparse::Csc;

/// The operator matrix, and for 2FD the factors it was multiplied from.
#[derive(Clone, Debug)]
pub struct OperatorMatrix {
    /// L (N × N).
    pub l: Csc,
    /// 2FD only: L = divergence · conductivity · gradient.
    pub factors: Option<TwoFirstFactors>,
}

/// The three factors of the 2FD matrix; the row/column of component d of particle a is
/// a ν + d.
#[derive(Clone, Debug)]
pub struct TwoFirstFactors {
    /// G (νN × N): G T is the differenced gradient of docs/theory.md §3.4 step 1.
    pub gradient: Csc,
    /// Block-diagonal K (νN × νN).
    pub conductivity: Csc,
    /// M D (N × νN): (M D Q)_a = m_a du_a/dt for the flux Q (step 3).
    pub divergence: Csc,
}

/// C = diag(m_a c_v), the heat capacity in C dT/dt = L T.
pub fn capacity(ctx: &Context) -> Vec<f64> {
    ctx.set
        .mass
        .iter()
        .enumerate()
        .map(|(a, m)| m * ctx.c_v.at(a))
        .collect()
}

/// The matrix-free L T: m_a du_a/dt from the operator's rate (fast path), into `out`.
pub fn apply(
    op: OperatorName,
    ctx: &Context,
    t: &[f64],
    rates: &mut Rates,
    out: &mut [f64],
) -> Result<()> {
    rate(op, CodePath::Fast, ctx, t, rates)?;
    for ((o, d), m) in out.iter_mut().zip(&rates.du_dt).zip(&ctx.set.mass) {
        *o = m * d;
    }
    Ok(())
}

/// L for operator `op` on `path` (see the module notes for each operator's entries), with
/// 2FD's factors.
pub fn operator_matrix(op: OperatorName, path: CodePath, ctx: &Context) -> Result<OperatorMatrix> {
    assembled(op, path, ctx, true)
}

/// L alone, as [`operator_matrix`] gives it bit for bit, for the callers that need nothing
/// else (the implicit stepper, the matrix export): 2FD's G and K are dropped once K G is
/// formed and D and K G once L is, and every triplet list once its matrix is built, so the
/// assembly's peak is D, K G and L together (measured, 3D, 2e5 particles: 3.88 GB peak
/// resident with the factors kept to the end).
pub fn operator_l(op: OperatorName, path: CodePath, ctx: &Context) -> Result<Csc> {
    Ok(assembled(op, path, ctx, false)?.l)
}

fn assembled(
    op: OperatorName,
    path: CodePath,
    ctx: &Context,
    keep_factors: bool,
) -> Result<OperatorMatrix> {
    check(op, ctx)?;
    crate::kernel::with_kernel!(ctx.kernel, K => {
        let kern = Normalised::<K>::new(ctx.set.dim());
        match path {
            CodePath::Reference => build(ReferenceForm(kern), op, path, ctx, keep_factors),
            CodePath::Fast => build(FastForm(kern), op, path, ctx, keep_factors),
        }
    })
}

fn sparse_error(e: sph_sparse::SolveError) -> Error {
    Error::Assembly(e)
}

/// Runs `body(a, out)` for a = 0..n, each pushing its rows' triplets (or its pairs' values): serially on the
/// reference path, in rayon chunks concatenated in order on the fast path (same order).
fn rows<T: Send + Clone>(
    n: usize,
    path: CodePath,
    body: impl Fn(usize, &mut Vec<T>) + Sync,
) -> Vec<T> {
    match path {
        CodePath::Reference => {
            let mut out = Vec::new();
            for a in 0..n {
                body(a, &mut out);
            }
            out
        }
        CodePath::Fast => {
            use crate::operator::CHUNK;
            use rayon::prelude::*;
            let parts: Vec<Vec<T>> = (0..n.div_ceil(CHUNK))
                .into_par_iter()
                .map(|c| {
                    let mut v = Vec::new();
                    for a in c * CHUNK..((c + 1) * CHUNK).min(n) {
                        body(a, &mut v);
                    }
                    v
                })
                .collect();
            parts.concat()
        }
    }
}

fn build<F: Form>(
    form: F,
    op: OperatorName,
    path: CodePath,
    ctx: &Context,
    keep_factors: bool,
) -> Result<OperatorMatrix> {
    let n = ctx.set.len();
    // The rows of the operators that are sums over pairs: L_ab from the shared entries,
    // L_aa = −Σ_b L_ab (L 1 = 0).
    let from_entries = |entries: &[f64]| {
        rows(n, path, |a, out| {
            let range = ctx.neighbours.offsets[a]..ctx.neighbours.offsets[a + 1];
            let mut diagonal = 0.0;
            for (&b, &e) in ctx.neighbours.of(a).iter().zip(&entries[range]) {
                out.push((a, b as usize, e));
                diagonal -= e;
            }
            out.push((a, a, diagonal));
        })
    };
    let triplets = match op {
        OperatorName::Brookshaw
        | OperatorName::EspanolRevenga
        | OperatorName::DirectSecondDerivative => from_entries(&entries(form, op, path, ctx)),
        OperatorName::TwoFirstDerivatives => {
            let gradient = gradient_matrix(form, path, ctx)?;
            let conductivity = conductivity_matrix(ctx)?;
            let kg = conductivity.matmul(&gradient).map_err(sparse_error)?;
            // Dropped here unless asked for: D is built after them.
            let kept = keep_factors.then_some((gradient, conductivity));
            let divergence = divergence_matrix(form, path, ctx)?;
            let mut l = divergence.matmul(&kg).map_err(sparse_error)?;
            drop(kg);
            let factors = kept.map(|(gradient, conductivity)| TwoFirstFactors {
                gradient,
                conductivity,
                divergence,
            });
            if ctx.artificial.is_some() {
                let extra = from_entries(&artificial_entries(form, path, ctx));
                let extra = Csc::from_triplets(n, n, &extra).map_err(sparse_error)?;
                l = add(&l, &extra)?;
            }
            return Ok(OperatorMatrix { l, factors });
        }
    };
    Ok(OperatorMatrix {
        l: Csc::from_triplets(n, n, &triplets).map_err(sparse_error)?,
        factors: None,
    })
}

/// The off-diagonal entries L_ab (b ≠ a) of the operators that are sums over pairs
/// (Brookshaw, Español–Revenga, direct, with the artificial conductivity when the context
/// has it), in neighbour-list order: m_a du_a/dt = Σ_b L_ab (T_b − T_a). The assembly's rows
/// and the cached operator ([`crate::operator::cached`]) both read them. Fails for 2FD,
/// whose L couples neighbours of neighbours.
pub fn pair_entries(op: OperatorName, path: CodePath, ctx: &Context) -> Result<Vec<f64>> {
    check(op, ctx)?;
    if op == OperatorName::TwoFirstDerivatives {
        return Err(Error::Operator(
            "two_first_derivatives is not a sum of pair coefficients (its L couples neighbours of neighbours)".into(),
        ));
    }
    Ok(crate::kernel::with_kernel!(ctx.kernel, K => {
        let kern = Normalised::<K>::new(ctx.set.dim());
        match path {
            CodePath::Reference => entries(ReferenceForm(kern), op, path, ctx),
            CodePath::Fast => entries(FastForm(kern), op, path, ctx),
        }
    }))
}

/// The artificial conductivity's entries alone, −m_a c_ab.
fn artificial_entries<F: Form>(form: F, path: CodePath, ctx: &Context) -> Vec<f64> {
    let set = ctx.set;
    rows(set.len(), path, |a, out| {
        for &b in ctx.neighbours.of(a) {
            let c = ctx
                .artificial
                .map_or(0.0, |ac| ac.conduction_term(form, ctx, a, b as usize, 1.0));
            out.push(-set.mass[a] * c);
        }
    })
}

/// [`pair_entries`] for one kernel form.
fn entries<F: Form>(form: F, op: OperatorName, path: CodePath, ctx: &Context) -> Vec<f64> {
    let set = ctx.set;
    let n = set.len();
    // The pairwise artificial conductivity, c_ab in du_a/dt += Σ_b c_ab (T_a − T_b).
    let artificial = |a: usize, b: usize| -> f64 {
        ctx.artificial
            .map_or(0.0, |ac| ac.conduction_term(form, ctx, a, b, 1.0))
    };
    let pairwise = |coefficient: fn(F, &Context, usize, usize, &Pair) -> f64| {
        rows(n, path, |a, out| {
            let ma = set.mass[a];
            for &b in ctx.neighbours.of(a) {
                let b = b as usize;
                let c = coefficient(form, ctx, a, b, &Pair::new(set, a, b)) + artificial(a, b);
                out.push(-ma * c);
            }
        })
    };
    match op {
        OperatorName::Brookshaw => pairwise(brookshaw::coefficient_term::<F>),
        OperatorName::EspanolRevenga => pairwise(espanol_revenga::coefficient_term::<F>),
        OperatorName::DirectSecondDerivative => rows(n, path, |a, out| {
            let nb = ctx.neighbours.of(a);
            // Pass 1: g_a = Σ_b V_b (K_b − K_a)∇_a W_ab, independent of T.
            let mut g = [0.0; 3];
            for &b in nb {
                let p = direct::contributions_term(form, ctx, a, b as usize, 1.0);
                for i in 0..3 {
                    g[i] += p[i];
                }
            }
            // Pass 2: with T_b − T_a = 1 the terms are the coefficients of (T_b − T_a).
            let scale = set.mass[a] / set.rho[a];
            for &b in nb {
                let b = b as usize;
                let p = direct::contributions_term(form, ctx, a, b, 1.0);
                out.push(
                    scale * (g[0] * p[3] + g[1] * p[4] + g[2] * p[5] + p[6])
                        - set.mass[a] * artificial(a, b),
                );
            }
        }),
        OperatorName::TwoFirstDerivatives => unreachable!("refused by pair_entries"),
    }
}

/// A + B (same shape), through triplets: A's entries first, then B's, summed in that order.
fn add(a: &Csc, b: &Csc) -> Result<Csc> {
    let mut t = Vec::with_capacity(a.nnz() + b.nnz());
    for m in [a, b] {
        for j in 0..m.ncols() {
            let (r, v) = m.column(j);
            t.extend(r.iter().zip(v).map(|(&i, &x)| (i, j, x)));
        }
    }
    Csc::from_triplets(a.nrows(), a.ncols(), &t).map_err(sparse_error)
}

/// Index of K^{ij} in [xx, yy, zz, xy, xz, yz].
fn sym_index(i: usize, j: usize) -> usize {
    match (i.min(j), i.max(j)) {
        (0, 0) => 0,
        (1, 1) => 1,
        (2, 2) => 2,
        (0, 1) => 3,
        (0, 2) => 4,
        _ => 5,
    }
}

/// 2FD's G from its pair functions with unit differences (each factor in its own function,
/// so that its triplets are freed as it returns).
fn gradient_matrix<F: Form>(form: F, path: CodePath, ctx: &Context) -> Result<Csc> {
    let set = ctx.set;
    let n = set.len();
    let nu = set.dim();
    let gradient = rows(n, path, |a, out| {
        let s = 1.0 / (set.omega[a] * set.rho[a]);
        let mut diagonal = [0.0; 3];
        for &b in ctx.neighbours.of(a) {
            let b = b as usize;
            // m_b (T_b − T_a) ∇_a W_ab(h_a) with T_b − T_a = 1.
            let g = tfd::gradient_term(form, ctx, a, b, 1.0);
            for d in 0..nu {
                out.push((a * nu + d, b, g[d] * s));
                diagonal[d] -= g[d] * s;
            }
        }
        for d in 0..nu {
            out.push((a * nu + d, a, diagonal[d]));
        }
    });
    Csc::from_triplets(nu * n, n, &gradient).map_err(sparse_error)
}

/// 2FD's block-diagonal K.
fn conductivity_matrix(ctx: &Context) -> Result<Csc> {
    let (n, nu) = (ctx.set.len(), ctx.set.dim());
    let mut kt = Vec::with_capacity(n * nu * nu);
    for a in 0..n {
        let k = &ctx.conductivity.tensor()[a];
        for i in 0..nu {
            for j in 0..nu {
                kt.push((a * nu + i, a * nu + j, k[sym_index(i, j)]));
            }
        }
    }
    Csc::from_triplets(nu * n, nu * n, &kt).map_err(sparse_error)
}

/// 2FD's M D from its pair functions with unit fluxes.
fn divergence_matrix<F: Form>(form: F, path: CodePath, ctx: &Context) -> Result<Csc> {
    let set = ctx.set;
    let n = set.len();
    let nu = set.dim();
    let divergence = rows(n, path, |a, out| {
        let ma = set.mass[a];
        let mut own = [0.0; 3];
        for &b in ctx.neighbours.of(a) {
            let b = b as usize;
            for d in 0..nu {
                let mut e = [0.0; 3];
                e[d] = 1.0;
                let [ta, tb] = tfd::divergence_term(form, ctx, &e, &e, a, b);
                own[d] += ma * ta;
                out.push((a, b * nu + d, ma * tb));
            }
        }
        for d in 0..nu {
            out.push((a, a * nu + d, own[d]));
        }
    });
    Csc::from_triplets(n, nu * n, &divergence).map_err(sparse_error)
}
