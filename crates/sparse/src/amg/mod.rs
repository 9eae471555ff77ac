//! Smoothed-aggregation algebraic multigrid (Vaněk, Mandel & Brezina 1996), applied as one
//! symmetric V-cycle: the preconditioner of CG for the SPD systems C − θ dt L.
//!
//! - **Strength.** j is a strong neighbour of i when |a_ij| ≥ ε √(a_ii a_jj). The measure is
//!   symmetric and scale-free, so along a field line of an anisotropic K (κ_⊥ = 0) the
//!   coupling is strong and across it weak: aggregates follow the field, which is what
//!   keeps the iteration count low for the ring. ε halves on each coarser level (Vaněk et al.).
//!   A coarse level with several unknowns per node (one per near-null vector of an
//!   aggregate) tests the Frobenius norms of the node blocks instead.
//! - **Aggregation.** The three greedy passes of Vaněk et al. over the nodes: whole free
//!   neighbourhoods first, then leftovers join a neighbouring aggregate, then what is still
//!   free forms new ones. Serial and in index order, so the hierarchy is the same for any
//!   thread count.
//! - **Near-null vectors.** The constant (C − θ dt L → −θ dt L as dt grows, and L 1 = 0) and
//!   those offered vectors whose Rayleigh quotient is low ([`Amg::with_near_null`]).
//! - **Prolongation.** The tentative P is the QR of the near-null vectors on each aggregate
//!   (one coarse unknown per kept vector; with the constant alone, Vaněk's b_i / ‖b_I‖), then
//!   one damped-Jacobi step on the filtered matrix (weak entries lumped onto the diagonal)
//!   smooths it, with ω = 4/(3 ρ(D⁻¹A_F)). Filtering keeps P as sparse as the strong graph:
//!   2FD's matrix couples neighbours of neighbours, most of them weakly.
//! - **Coarse levels.** A_c = Pᵀ A P (Galerkin), symmetrised to the last bit, down to
//!   `max_coarse` unknowns, solved there by sparse Cholesky (faer).
//! - **Smoother.** Chebyshev polynomials in D⁻¹A (Adams et al. 2003): a fixed polynomial
//!   is symmetric in the A inner product and needs only matrix–vector products, which run
//!   in parallel with a fixed order per row. The same polynomial before and after the
//!   coarse correction makes the V-cycle a symmetric operator, and positive definite while
//!   |1 − λ q(λ)| < 1 on the spectrum, which the upper end of the Chebyshev interval
//!   (1.1 × the top Lanczos Ritz value, capped by Gershgorin's bound) ensures.
//!
//! Files: `mod.rs` the hierarchy and its cycle, `aggregation.rs` strength, aggregates and
//! prolongation, `chebyshev.rs` the smoother and its spectral bound, `compact.rs` the finest
//! matrix's f32 copy for the cycle's products.

mod aggregation;
mod chebyshev;
mod compact;
mod weak;

use crate::names::AMG_CG;
use crate::{Cholesky, Csc, SolveError};
use aggregation::{aggregate, prolongation, symmetrised, NearNull, Nodes, Strength};
use chebyshev::{Chebyshev, SmootherScratch};
use compact::{Compact, Product};
use std::sync::Mutex;

/// Settings of the hierarchy. Non-exhaustive, so a later setting is not a breaking change:
/// start from [`AmgOptions::default`] and set the fields you need.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct AmgOptions {
    /// Strength threshold ε on the finest level (halved on each coarser one).
    pub strength: f64,
    /// Coarsening stops at this many unknowns; that level is solved by Cholesky.
    pub max_coarse: usize,
    /// At most this many levels (the finest included).
    pub max_levels: usize,
    /// Degree of the Chebyshev smoother: matrix–vector products per pre- or post-smoothing.
    pub smoother_degree: usize,
    /// Lower end of the Chebyshev interval, as a fraction of the upper end: the smoother
    /// damps the part of the spectrum above it, the coarse levels the part below.
    pub smoother_lower: f64,
    /// A near-null vector offered to [`Amg::with_near_null`] is kept when its Rayleigh
    /// quotient xᵀAx / xᵀDx is at most this fraction of the smoother's lower end. Nearer
    /// that end the smoother damps the vector, slowly, and representing it on the coarse
    /// levels costs more than it saves (2FD on a lattice with jitter 0.1: its parity
    /// patterns sit at 0.6–1.6% of λ_max(D⁻¹A); kept with their envelopes, they cut the
    /// iterations at 10⁴× the explicit limit from 56 to 28 in 2D and 79 to 61 in 3D, at
    /// about 2× the time per iteration, BENCHMARKS.md §10. Without jitter they are exact
    /// null vectors: 264 to 43 in 2D).
    pub near_null_quotient: f64,
    /// In place of `near_null_quotient` where the system is much stiffer than its mass
    /// matrix: where the constant vector's Rayleigh quotient is at most [`AmgOptions::STIFF_SYSTEM`] of
    /// the smoother's lower end (2FD in 2D: from θ dt about 900× the explicit limit; that
    /// quotient falls as 1/(θ dt), and is 0.46 of the lower end at 100× with θ = 1). There the spectrum
    /// reaches far below the smoother, and vectors near its lower end are slow modes of the
    /// cycle too. None (the default) is `near_null_quotient`; 2FD in 2D keeps its parity
    /// patterns up to 2× the lower end there (the implicit stepper's `amg_options`; on a
    /// lattice with jitter 0.1 they sit at 0.56–1.95× it: half the iterations at 10³× and
    /// 10⁴× the limit for about the same time per step, BENCHMARKS.md §10).
    pub stiff_near_null_quotient: Option<f64>,
    /// The cycle multiplies by an f32 copy of the finest matrix with 32-bit indices (8 bytes
    /// per entry instead of 16; the products are bandwidth-bound). CG itself multiplies by
    /// the f64 matrix, so the solution's tolerance is unchanged.
    pub single_precision: bool,
    /// Build the hierarchy and the finest smoother from A without its weak couplings
    /// (|a_ij| below this fraction of √(a_ii a_jj), added to the diagonal so that the
    /// matrix stays SPD and above A: `weak.rs`); 0 keeps every entry. CG still multiplies
    /// by A, so only the preconditioner changes. Not applied where near-null vectors other
    /// than the constant are kept (they are null in A, not in Ã).
    pub drop_tolerance: f64,
}

impl AmgOptions {
    /// A system is stiff for [`AmgOptions::stiff_near_null_quotient`] where the constant
    /// vector's Rayleigh quotient xᵀAx / xᵀDx (for C − θ dt L about the mass matrix's share
    /// of the diagonal) is at most this fraction of the smoother's lower end.
    pub const STIFF_SYSTEM: f64 = 0.05;
}

impl Default for AmgOptions {
    fn default() -> Self {
        AmgOptions {
            strength: 0.08,
            max_coarse: 1000,
            max_levels: 20,
            smoother_degree: 2,
            smoother_lower: 1.0 / 30.0,
            near_null_quotient: 0.1,
            stiff_near_null_quotient: None,
            single_precision: true,
            drop_tolerance: 0.0,
        }
    }
}

/// The coarsest level's solve.
#[derive(Debug)]
enum Coarsest {
    /// Sparse Cholesky of the coarsest matrix.
    Direct(Box<Cholesky>),
    /// Coarsening stalled above `max_coarse` (a matrix so diagonally dominant that no
    /// coupling is strong, e.g. a tiny dt): the smoother alone, which converges fast there.
    Smoother,
}

/// The multigrid hierarchy of one SPD matrix A. It does not keep A itself (the caller has
/// it, and for 2FD it is the largest object of the run): [`Amg::apply`] takes it again and
/// checks that its shape matches.
#[derive(Debug)]
pub struct Amg {
    /// Rows and entries of the finest matrix, to recognise it at [`Amg::apply`].
    fine: (usize, usize),
    /// Smoothers of levels 0..L (the coarsest included, used when it is not solved directly).
    smoothers: Vec<Chebyshev>,
    /// P of levels 0..L−1 (n_l × n_{l+1}) and its transpose.
    prolongations: Vec<(Csc, Csc)>,
    /// Matrices of levels 1..L.
    coarse: Vec<Csc>,
    coarsest: Coarsest,
    /// Near-null vectors kept (the constant included).
    near_null_vectors: usize,
    /// The finest matrix in f32 for the cycle's products (`AmgOptions::single_precision`):
    /// A's, or Ã's where weak couplings are dropped (`AmgOptions::drop_tolerance`).
    compact: Option<Compact>,
    /// Ã in f64 where weak couplings are dropped and there is no f32 copy.
    filtered: Option<Csc>,
    /// Where A's row indices were when the hierarchy was built, where the f32 copy is of A
    /// (not of Ã), so that A's products may read its 32-bit indices (an identity, never read).
    copy_of: Option<usize>,
    /// The cycle's vectors, one set per level, kept between applications: a V-cycle at 1e6
    /// unknowns would otherwise allocate (and the kernel zero) about six vectors of 8 MB each
    /// on the finest level alone, every CG iteration. Behind a mutex so that `apply` keeps
    /// `&self` (the hierarchy is shared, read-only, by the solver).
    scratch: Mutex<Vec<LevelScratch>>,
}

/// One level's vectors of the V-cycle (see [`Amg::apply`]), sized on first use.
#[derive(Debug, Default)]
struct LevelScratch {
    /// The residual on this level.
    r: Vec<f64>,
    /// The restricted residual and the coarse correction (the next level's b and x).
    rc: Vec<f64>,
    xc: Vec<f64>,
    /// The prolonged correction.
    correction: Vec<f64>,
    /// The smoother's search direction and its product with A.
    smoother: SmootherScratch,
}

impl Amg {
    /// Builds the hierarchy of `a`, which must be symmetric with a positive diagonal, with
    /// the constant vector as the only near-null vector.
    pub fn new(a: &Csc, options: AmgOptions) -> Result<Amg, SolveError> {
        Amg::with_near_null(a, options, &[])
    }

    /// Builds the hierarchy of `a` with the constant vector and those of `offered` whose
    /// Rayleigh quotient is low (`AmgOptions::near_null_quotient`, or
    /// `stiff_near_null_quotient` where the system is stiff) as near-null vectors, so
    /// that the coarse levels can represent low-energy modes that are not smooth (2FD's
    /// lattice parity modes). Each aggregate then carries one coarse unknown per kept
    /// vector (multi-vector smoothed aggregation).
    pub fn with_near_null(
        a: &Csc,
        options: AmgOptions,
        offered: &[Vec<f64>],
    ) -> Result<Amg, SolveError> {
        a.check_square(AMG_CG, None)?;
        check_symmetric_positive_diagonal(a)?;
        let n = a.nrows();
        if let Some(v) = offered.iter().find(|v| v.len() != n) {
            return Err(SolveError::Invalid {
                solver: AMG_CG,
                message: format!(
                    "a near-null vector has {} entries for a {n}-row matrix",
                    v.len()
                ),
            });
        }
        // The preconditioner's matrix: A, or Ã ⪰ A without A's weak couplings.
        let mut filtered = if options.drop_tolerance > 0.0 {
            Some(weak::without_weak(a, options.drop_tolerance)?)
        } else {
            None
        };
        let mut finest = Chebyshev::new(filtered.as_ref().unwrap_or(a), &options)?;
        let lower = finest.lower();
        // Judged in A's energy: CG's slow modes are A's.
        let diagonal = a.diagonal();
        let mut vectors = vec![vec![1.0; n]];
        let keep =
            if rayleigh_quotient(a, &diagonal, &vectors[0]) <= AmgOptions::STIFF_SYSTEM * lower {
                options
                    .stiff_near_null_quotient
                    .unwrap_or(options.near_null_quotient)
            } else {
                options.near_null_quotient
            };
        vectors.extend(
            offered
                .iter()
                .filter(|v| rayleigh_quotient(a, &diagonal, v) <= keep * lower)
                .cloned(),
        );
        if vectors.len() > 1 && filtered.is_some() {
            // Null vectors of A beside the constant (2FD's parity patterns on an unjittered
            // lattice) are not null in Ã, whose compensation gives them the dropped couplings'
            // energy: a hierarchy of Ã then barely carries them (3D, 16³, 10⁴× the limit: 300
            // iterations against 121 with A's). Such a hierarchy is built from A.
            filtered = None;
            finest = Chebyshev::new(a, &options)?;
        }
        let m = filtered.as_ref().unwrap_or(a);
        let mut amg = Amg::build(m, options, finest, &vectors)?;
        // Recognised by A's shape, which the solver passes to `apply`.
        amg.fine = (a.nrows(), a.nnz());
        amg.copy_of = filtered.is_none().then_some(a.row_idx().as_ptr() as usize);
        if amg.compact.is_none() {
            amg.filtered = filtered;
        }
        Ok(amg)
    }

    /// The hierarchy for the given near-null vectors (the constant first).
    fn build(
        a: &Csc,
        options: AmgOptions,
        finest: Chebyshev,
        vectors: &[Vec<f64>],
    ) -> Result<Amg, SolveError> {
        let n = a.nrows();
        let mut smoothers = vec![finest];
        let k = vectors.len();
        let mut near_null = NearNull {
            k,
            values: (0..n * k).map(|e| vectors[e % k][e / k]).collect(),
        };
        let mut nodes = Nodes::singletons(n);
        let mut prolongations = Vec::new();
        let mut coarse: Vec<Csc> = Vec::new();
        let mut strength = options.strength;
        loop {
            let m = coarse.last().unwrap_or(a);
            if m.nrows() <= options.max_coarse || smoothers.len() == options.max_levels {
                break;
            }
            let graph = Strength::new(m, &nodes, strength);
            let (aggregate, count) = aggregate(&graph);
            // Coarsening that keeps over 90% of the unknowns would only add cost.
            if count as f64 > 0.9 * nodes.count() as f64 {
                break;
            }
            let next = prolongation(m, &graph, &nodes, &aggregate, count, &near_null)?;
            if next.p.ncols() as f64 > 0.9 * m.nrows() as f64 {
                break;
            }
            let pt = next.p.transpose();
            let ac = symmetrised(&pt.matmul(&m.matmul(&next.p)?)?)?;
            smoothers.push(Chebyshev::new(&ac, &options)?);
            prolongations.push((next.p, pt));
            coarse.push(ac);
            nodes = next.nodes;
            near_null = next.near_null;
            strength *= 0.5;
        }
        let last = coarse.last().unwrap_or(a);
        let coarsest = if last.nrows() <= 4 * options.max_coarse {
            Coarsest::Direct(Box::new(Cholesky::factor(last).map_err(|e| {
                SolveError::NotPositiveDefinite {
                    solver: AMG_CG,
                    at: format!("the coarsest level ({} unknowns): {e}", last.nrows()),
                }
            })?))
        } else {
            Coarsest::Smoother
        };
        Ok(Amg {
            fine: (a.nrows(), a.nnz()),
            smoothers,
            prolongations,
            coarse,
            coarsest,
            near_null_vectors: k,
            compact: if options.single_precision {
                Compact::new(a)
            } else {
                None
            },
            filtered: None,
            copy_of: None,
            scratch: Mutex::new(Vec::new()),
        })
    }

    /// Near-null vectors the hierarchy represents (the constant included).
    pub fn near_null_vectors(&self) -> usize {
        self.near_null_vectors
    }

    /// Levels, the finest included.
    pub fn levels(&self) -> usize {
        self.smoothers.len()
    }

    /// Unknowns on each level, finest first.
    pub fn level_sizes(&self) -> Vec<usize> {
        std::iter::once(self.fine.0)
            .chain(self.coarse.iter().map(Csc::nrows))
            .collect()
    }

    /// Σ nnz(A_l) / nnz(A_0): the operator complexity (how much more a V-cycle's matrix
    /// products cost than one on the finest level alone).
    pub fn operator_complexity(&self) -> f64 {
        let coarse: usize = self.coarse.iter().map(Csc::nnz).sum();
        (self.fine.1 + coarse) as f64 / self.fine.1.max(1) as f64
    }

    /// Bytes the hierarchy holds (coarse matrices, prolongations, smoothers, the coarsest
    /// factor, the finest matrix's f32 copy), not counting the finest matrix, which the caller owns.
    pub fn bytes(&self) -> usize {
        let matrices: usize = self.coarse.iter().map(Csc::bytes).sum::<usize>()
            + self
                .prolongations
                .iter()
                .map(|(p, pt)| p.bytes() + pt.bytes())
                .sum::<usize>();
        let smoothers: usize = self.smoothers.iter().map(|s| 8 * s.dinv.len()).sum();
        let factor = match &self.coarsest {
            Coarsest::Direct(c) => c.factor_bytes(),
            Coarsest::Smoother => 0,
        };
        matrices
            + smoothers
            + factor
            + self.compact.as_ref().map_or(0, Compact::bytes)
            + self.filtered.as_ref().map_or(0, Csc::bytes)
    }

    /// y = A x for the matrix `a` the hierarchy was built from, bit for bit
    /// `a.matvec_transpose(x, y)` (A x, A being symmetric), reading the f32 copy's 32-bit row
    /// indices with A's values where [`Amg::reads_copy_indices`]: CG's product is
    /// bandwidth-bound, and its 16 bytes an entry become 12.
    pub fn product(&self, a: &Csc, x: &[f64], y: &mut [f64]) {
        match &self.compact {
            Some(c) if self.reads_copy_indices(a) => c.product_with(a.values(), x, y),
            _ => a.matvec_transpose(x, y),
        }
    }

    /// Whether [`Amg::product`] reads the f32 copy's row indices for `a`: the copy is of A
    /// (not of the filtered Ã), and `a` is A itself, the same row-index storage the hierarchy
    /// was built from, with its shape and column pointers. Another matrix of the same size,
    /// whose product through these indices would be wrong, or a copy of A, gets its own
    /// product. (The stepper passes only the matrix the hierarchy was built from, and drops
    /// the hierarchy when it assembles another.)
    pub fn reads_copy_indices(&self, a: &Csc) -> bool {
        self.copy_of == Some(a.row_idx().as_ptr() as usize)
            && (a.nrows(), a.nnz()) == self.fine
            && self
                .compact
                .as_ref()
                .is_some_and(|c| c.has_col_ptr(a.col_ptr()))
    }

    /// z = M⁻¹ r, one V-cycle from a zero start, for the matrix `a` the hierarchy was built
    /// from (checked by its shape).
    pub fn apply(&self, a: &Csc, r: &[f64], z: &mut [f64]) -> Result<(), SolveError> {
        if (a.nrows(), a.nnz()) != self.fine || r.len() != self.fine.0 || z.len() != r.len() {
            return Err(SolveError::Invalid {
                solver: AMG_CG,
                message: format!(
                    "the hierarchy was built for a {}-row matrix with {} entries, applied to {} rows, {} entries, vectors of {} and {}",
                    self.fine.0,
                    self.fine.1,
                    a.nrows(),
                    a.nnz(),
                    r.len(),
                    z.len()
                ),
            });
        }
        let finest: &dyn Product = match (&self.compact, &self.filtered) {
            (Some(c), _) => c,
            (None, Some(f)) => f,
            (None, None) => a,
        };
        // A poisoned lock only means a panic elsewhere mid-cycle: the vectors are scratch,
        // overwritten before they are read, so they are still fine to use.
        let mut scratch = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        scratch.resize_with(self.smoothers.len(), LevelScratch::default);
        self.cycle(0, finest, r, z, &mut scratch);
        Ok(())
    }

    /// x = one V-cycle for A x = b on `level` from x = 0; `scratch[0]` is this level's vectors,
    /// the rest the coarser levels'. Every vector is written in full before it is read, so
    /// what an earlier application left in them never matters.
    fn cycle(
        &self,
        level: usize,
        a: &dyn Product,
        b: &[f64],
        x: &mut [f64],
        scratch: &mut [LevelScratch],
    ) {
        let smoother = &self.smoothers[level];
        let (mine, coarser) = scratch.split_first_mut().expect("one scratch per level");
        if let (true, Coarsest::Direct(c)) = (level == self.prolongations.len(), &self.coarsest) {
            x.copy_from_slice(&c.solve(b));
            return;
        }
        let r = &mut mine.r;
        r.clear();
        r.extend_from_slice(b);
        if level == self.prolongations.len() {
            // The coarsest level, not solved directly: the smoother from x = 0.
            x.iter_mut().for_each(|v| *v = 0.0);
            smoother.smooth(a, x, r, false, &mut mine.smoother);
            return;
        }
        // Pre-smoothing from x = 0 leaves the residual in r.
        x.iter_mut().for_each(|v| *v = 0.0);
        smoother.smooth(a, x, r, true, &mut mine.smoother);
        let (p, pt) = &self.prolongations[level];
        let (rc, xc) = (&mut mine.rc, &mut mine.xc);
        rc.resize(p.ncols(), 0.0);
        xc.resize(p.ncols(), 0.0);
        p.matvec_transpose(r, rc);
        self.cycle(level + 1, &self.coarse[level], rc, xc, coarser);
        let correction = &mut mine.correction;
        correction.resize(p.nrows(), 0.0);
        pt.matvec_transpose(xc, correction);
        for (xi, ci) in x.iter_mut().zip(correction.iter()) {
            *xi += ci;
        }
        // Post-smoothing: the same polynomial, from the residual of the corrected x.
        a.product(x, r);
        for (ri, bi) in r.iter_mut().zip(b) {
            *ri = bi - *ri;
        }
        smoother.smooth(a, x, r, false, &mut mine.smoother);
    }
}

/// xᵀAx / xᵀDx, D = diag(A) (`diagonal`): where x sits in the spectrum of D⁻¹A.
fn rayleigh_quotient(a: &Csc, diagonal: &[f64], x: &[f64]) -> f64 {
    let mut ax = vec![0.0; x.len()];
    a.matvec_transpose(x, &mut ax);
    let energy: f64 = x.iter().zip(&ax).map(|(p, q)| p * q).sum();
    let weight: f64 = x.iter().zip(diagonal).map(|(p, d)| p * p * d).sum();
    energy / weight
}

fn check_symmetric_positive_diagonal(a: &Csc) -> Result<(), SolveError> {
    let mut scale = 0.0f64;
    for j in 0..a.ncols() {
        let (_, vals) = a.column(j);
        scale = vals.iter().fold(scale, |s, v| s.max(v.abs()));
    }
    for j in 0..a.ncols() {
        let d = a.get(j, j);
        if !(d > 0.0 && d.is_finite()) {
            return Err(SolveError::NotPositiveDefinite {
                solver: AMG_CG,
                at: format!("diagonal entry {j} is {d:e}; AMG needs an SPD matrix"),
            });
        }
        let (rows, vals) = a.column(j);
        for (&i, &v) in rows.iter().zip(vals) {
            // Far above the assembly's round-off (~N_ngb² ε of the largest entry), far
            // below a real asymmetry (the direct operator's is O(1)).
            if (v - a.get(j, i)).abs() > 1e-10 * scale {
                return Err(SolveError::Invalid {
                    solver: AMG_CG,
                    message: format!(
                        "the matrix is not symmetric (entries ({i}, {j}) = {v:e} and ({j}, {i}) = {:e}); AMG-CG needs an SPD matrix: use bicgstab or lu",
                        a.get(j, i)
                    ),
                });
            }
        }
    }
    Ok(())
}
