//! Smoothed-aggregation algebraic multigrid (Vaněk, Mandel & Brezina 1996), applied as one
//! symmetric V-cycle: the preconditioner of CG for the SPD systems C − θ dt L.
//!
//! - **Strength.** j is a strong neighbour of i when |a_ij| ≥ ε √(a_ii a_jj). The measure is
//!   symmetric and scale-free, so along a field line of an anisotropic K (κ_⊥ = 0) the
//!   coupling is strong and across it weak: aggregates follow the field, which is what
//!   keeps the iteration count low for the ring. ε halves on each coarser level (Vaněk et al.).
//! - **Aggregation.** The three greedy passes of Vaněk et al.: whole free neighbourhoods
//!   first, then leftovers join a neighbouring aggregate, then what is still free forms new
//!   ones. Serial and in index order, so the hierarchy is the same for any thread count.
//! - **Prolongation.** The tentative P interpolates the near-null vector (constants on the
//!   finest level: C − θ dt L → −θ dt L as dt grows, and L 1 = 0), then one damped-Jacobi
//!   step on the filtered matrix (weak entries lumped onto the diagonal) smooths it, with
//!   ω = 4/(3 ρ(D⁻¹A_F)). Filtering keeps P as sparse as the strong graph: 2FD's matrix
//!   couples neighbours of neighbours, most of them weakly.
//! - **Coarse levels.** A_c = Pᵀ A P (Galerkin), symmetrised to the last bit, down to
//!   `max_coarse` unknowns, solved there by sparse Cholesky (faer).
//! - **Smoother.** Chebyshev polynomials in D⁻¹A (Adams et al. 2003): a fixed polynomial
//!   is symmetric in the A inner product and needs only matrix–vector products, which run
//!   in parallel with a fixed order per row. The same polynomial before and after the
//!   coarse correction makes the V-cycle a symmetric operator, and positive definite while
//!   |1 − λ q(λ)| < 1 on the spectrum, which the upper end of the Chebyshev interval
//!   (power iteration × 1.1, capped by Gershgorin's bound) ensures.

use crate::names::AMG_CG;
use crate::{Cholesky, Csc, SolveError};

/// Settings of the hierarchy.
#[derive(Clone, Copy, Debug, PartialEq)]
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
}

impl Default for AmgOptions {
    fn default() -> Self {
        AmgOptions {
            strength: 0.08,
            max_coarse: 1000,
            max_levels: 20,
            smoother_degree: 2,
            smoother_lower: 1.0 / 30.0,
        }
    }
}

/// A Chebyshev smoother on one level: D⁻¹ and the interval [lower, upper] of D⁻¹A it damps.
#[derive(Clone, Debug)]
struct Chebyshev {
    dinv: Vec<f64>,
    lower: f64,
    upper: f64,
    degree: usize,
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
}

/// Strong neighbours of every row, with their entries: the graph aggregation walks.
struct Strength {
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
    /// Diagonal of the filtered matrix: a_ii plus the row's weak off-diagonal entries.
    lumped: Vec<f64>,
}

impl Amg {
    /// Builds the hierarchy of `a`, which must be symmetric with a positive diagonal.
    pub fn new(a: &Csc, options: AmgOptions) -> Result<Amg, SolveError> {
        a.check_square(AMG_CG, None)?;
        check_symmetric_positive_diagonal(a)?;
        let mut smoothers = Vec::new();
        let mut prolongations = Vec::new();
        let mut coarse: Vec<Csc> = Vec::new();
        let mut near_null = vec![1.0; a.nrows()];
        let mut strength = options.strength;
        loop {
            let m = coarse.last().unwrap_or(a);
            smoothers.push(Chebyshev::new(m, &options)?);
            if m.nrows() <= options.max_coarse || smoothers.len() == options.max_levels {
                break;
            }
            let graph = Strength::new(m, strength);
            let (aggregate, count) = aggregate(&graph);
            // Coarsening that keeps over 90% of the unknowns would only add cost.
            if count as f64 > 0.9 * m.nrows() as f64 {
                break;
            }
            let (p, next_null) = prolongation(m, &graph, &aggregate, count, &near_null)?;
            let pt = p.transpose();
            let ac = symmetrised(&pt.matmul(&m.matmul(&p)?)?)?;
            prolongations.push((p, pt));
            coarse.push(ac);
            near_null = next_null;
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
        })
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
    /// factor), not counting the finest matrix, which the caller owns.
    pub fn bytes(&self) -> usize {
        let matrices: usize = self.coarse.iter().map(Csc::bytes).sum::<usize>()
            + self
                .prolongations
                .iter()
                .map(|(p, pt)| p.bytes() + pt.bytes())
                .sum::<usize>();
        let smoothers: usize = self.smoothers.iter().map(|s| 8 * s.dinv.len()).sum();
        let factor = match &self.coarsest {
            Coarsest::Direct(c) => 16 * c.factor_nnz(),
            Coarsest::Smoother => 0,
        };
        matrices + smoothers + factor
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
        self.cycle(0, a, r, z);
        Ok(())
    }

    fn cycle(&self, level: usize, a: &Csc, b: &[f64], x: &mut [f64]) {
        let smoother = &self.smoothers[level];
        if level == self.prolongations.len() {
            match &self.coarsest {
                Coarsest::Direct(c) => x.copy_from_slice(&c.solve(b)),
                Coarsest::Smoother => {
                    x.iter_mut().for_each(|v| *v = 0.0);
                    let mut r = b.to_vec();
                    smoother.smooth(a, x, &mut r, false);
                }
            }
            return;
        }
        // Pre-smoothing from x = 0 leaves the residual in r.
        x.iter_mut().for_each(|v| *v = 0.0);
        let mut r = b.to_vec();
        smoother.smooth(a, x, &mut r, true);
        let (p, pt) = &self.prolongations[level];
        let mut rc = vec![0.0; p.ncols()];
        p.matvec_transpose(&r, &mut rc);
        let mut xc = vec![0.0; p.ncols()];
        self.cycle(level + 1, &self.coarse[level], &rc, &mut xc);
        let mut correction = vec![0.0; p.nrows()];
        pt.matvec_transpose(&xc, &mut correction);
        for (xi, ci) in x.iter_mut().zip(&correction) {
            *xi += ci;
        }
        // Post-smoothing: the same polynomial, from the residual of the corrected x.
        a.matvec_transpose(x, &mut r);
        for (ri, bi) in r.iter_mut().zip(b) {
            *ri = bi - *ri;
        }
        smoother.smooth(a, x, &mut r, false);
    }
}

impl Chebyshev {
    fn new(a: &Csc, options: &AmgOptions) -> Result<Chebyshev, SolveError> {
        let diagonal = a.diagonal();
        let dinv: Vec<f64> = diagonal.iter().map(|d| 1.0 / d).collect();
        let upper = spectral_bound(a, &dinv);
        Ok(Chebyshev {
            dinv,
            lower: options.smoother_lower * upper,
            upper,
            degree: options.smoother_degree.max(1),
        })
    }

    /// x += q(D⁻¹A) D⁻¹ r, with r = b − A x on entry (Chebyshev's three-term recurrence):
    /// `degree` − 1 products with A, and one more to leave r = b − A x on exit when
    /// `residual` is asked for (pre-smoothing; post-smoothing does not need it).
    fn smooth(&self, a: &Csc, x: &mut [f64], r: &mut [f64], residual: bool) {
        let n = x.len();
        let theta = 0.5 * (self.upper + self.lower);
        let delta = 0.5 * (self.upper - self.lower);
        let sigma = theta / delta;
        let mut rho = 1.0 / sigma;
        let mut d: Vec<f64> = (0..n).map(|i| self.dinv[i] * r[i] / theta).collect();
        let mut ad = vec![0.0; n];
        for k in 0..self.degree {
            for i in 0..n {
                x[i] += d[i];
            }
            if k + 1 == self.degree && !residual {
                break;
            }
            a.matvec_transpose(&d, &mut ad);
            for i in 0..n {
                r[i] -= ad[i];
            }
            if k + 1 == self.degree {
                break;
            }
            let rho_next = 1.0 / (2.0 * sigma - rho);
            for i in 0..n {
                d[i] = rho_next * rho * d[i] + 2.0 * rho_next / delta * self.dinv[i] * r[i];
            }
            rho = rho_next;
        }
    }
}

/// An upper bound of λ_max(D⁻¹A): 1.1 × the largest Ritz value of 20 Lanczos steps on
/// D^{-½} A D^{-½} (from below, within a few per cent: power iteration was 19% low after 15
/// steps on a 3D 2FD level, enough to make the smoother amplify), capped by Gershgorin's
/// max_i Σ_j |a_ij| / a_ii (from above), so the smoother never amplifies.
fn spectral_bound(a: &Csc, dinv: &[f64]) -> f64 {
    let n = a.nrows();
    let mut gershgorin = 0.0f64;
    for j in 0..n {
        let (_, vals) = a.column(j);
        gershgorin = gershgorin.max(vals.iter().map(|v| v.abs()).sum::<f64>() * dinv[j]);
    }
    let scale: Vec<f64> = dinv.iter().map(|d| d.sqrt()).collect();
    // A fixed pseudo-random start (no thread or seed dependence).
    let mut v: Vec<f64> = (0..n)
        .map(|i| {
            ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64
                - 0.5
        })
        .collect();
    let length = norm(&v);
    v.iter_mut().for_each(|x| *x /= length);
    let mut previous = vec![0.0; n];
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let (mut scaled, mut w) = (vec![0.0; n], vec![0.0; n]);
    let mut last_beta = 0.0;
    for _ in 0..20.min(n) {
        for i in 0..n {
            scaled[i] = scale[i] * v[i];
        }
        a.matvec_transpose(&scaled, &mut w);
        for i in 0..n {
            w[i] = scale[i] * w[i] - last_beta * previous[i];
        }
        let aj: f64 = w.iter().zip(&v).map(|(p, q)| p * q).sum();
        for i in 0..n {
            w[i] -= aj * v[i];
        }
        alpha.push(aj);
        let bj = norm(&w);
        // An invariant subspace: the Ritz values are eigenvalues.
        if bj.is_nan() || bj <= 1e-12 * aj.abs() {
            break;
        }
        beta.push(bj);
        std::mem::swap(&mut previous, &mut v);
        for i in 0..n {
            v[i] = w[i] / bj;
        }
        last_beta = bj;
    }
    beta.truncate(alpha.len().saturating_sub(1));
    (1.1 * largest_eigenvalue(&alpha, &beta))
        .min(gershgorin)
        .max(f64::MIN_POSITIVE)
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The largest eigenvalue of the symmetric tridiagonal matrix with diagonal `alpha` and
/// off-diagonal `beta`, by bisection on Sturm counts.
fn largest_eigenvalue(alpha: &[f64], beta: &[f64]) -> f64 {
    let k = alpha.len();
    if k == 0 {
        return 0.0;
    }
    let off = |i: usize| -> f64 {
        let left = if i > 0 { beta[i - 1].abs() } else { 0.0 };
        let right = if i < beta.len() { beta[i].abs() } else { 0.0 };
        left + right
    };
    let mut hi = (0..k).map(|i| alpha[i] + off(i)).fold(f64::MIN, f64::max);
    let mut lo = (0..k).map(|i| alpha[i] - off(i)).fold(f64::MAX, f64::min);
    // Eigenvalues below x: the negative pivots of T − x I.
    let below = |x: f64| -> usize {
        let mut count = 0;
        let mut q = alpha[0] - x;
        for i in 0..k {
            if i > 0 {
                q = alpha[i] - x - beta[i - 1] * beta[i - 1] / q;
            }
            if q == 0.0 {
                q = f64::EPSILON * (alpha[i].abs() + 1.0);
            }
            if q < 0.0 {
                count += 1;
            }
        }
        count
    };
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if below(mid) == k {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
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

impl Strength {
    fn new(a: &Csc, epsilon: f64) -> Strength {
        let n = a.nrows();
        let diagonal = a.diagonal();
        let mut ptr = Vec::with_capacity(n + 1);
        ptr.push(0);
        let (mut idx, mut val) = (Vec::new(), Vec::new());
        let mut lumped = diagonal.clone();
        for i in 0..n {
            // Column i is row i (A symmetric).
            let (rows, vals) = a.column(i);
            for (&j, &v) in rows.iter().zip(vals) {
                if j == i {
                    continue;
                }
                if v.abs() >= epsilon * (diagonal[i] * diagonal[j]).abs().sqrt() {
                    idx.push(j);
                    val.push(v);
                } else {
                    lumped[i] += v;
                }
            }
            ptr.push(idx.len());
        }
        // Lumping keeps A_F 1 = A 1; where it would leave too small a diagonal (positive
        // weak entries of 2FD on one side), the unfiltered one keeps D⁻¹A_F bounded.
        for i in 0..n {
            if lumped[i] < 0.1 * diagonal[i] {
                lumped[i] = diagonal[i];
            }
        }
        Strength {
            ptr,
            idx,
            val,
            lumped,
        }
    }

    fn neighbours(&self, i: usize) -> &[usize] {
        &self.idx[self.ptr[i]..self.ptr[i + 1]]
    }
}

/// Vaněk's three greedy passes; returns each row's aggregate and the number of aggregates.
fn aggregate(graph: &Strength) -> (Vec<usize>, usize) {
    const FREE: usize = usize::MAX;
    let n = graph.ptr.len() - 1;
    let mut agg = vec![FREE; n];
    let mut count = 0;
    // 1: every free row whose strong neighbours are all free seeds an aggregate of them.
    for i in 0..n {
        if agg[i] == FREE && graph.neighbours(i).iter().all(|&j| agg[j] == FREE) {
            agg[i] = count;
            for &j in graph.neighbours(i) {
                agg[j] = count;
            }
            count += 1;
        }
    }
    // 2: a leftover joins the aggregate of its strongest aggregated neighbour (pass-1
    // aggregates only, so the aggregates do not creep).
    let first = agg.clone();
    for i in 0..n {
        if agg[i] != FREE {
            continue;
        }
        let (lo, hi) = (graph.ptr[i], graph.ptr[i + 1]);
        let best = (lo..hi)
            .filter(|&k| first[graph.idx[k]] != FREE)
            .max_by(|&k, &l| {
                graph.val[k]
                    .abs()
                    .total_cmp(&graph.val[l].abs())
                    .then(l.cmp(&k))
            });
        if let Some(k) = best {
            agg[i] = first[graph.idx[k]];
        }
    }
    // 3: what is still free forms aggregates with its free strong neighbours.
    for i in 0..n {
        if agg[i] == FREE {
            agg[i] = count;
            for &j in graph.neighbours(i) {
                if agg[j] == FREE {
                    agg[j] = count;
                }
            }
            count += 1;
        }
    }
    (agg, count)
}

/// The smoothed prolongation P = (I − ω D_F⁻¹ A_F) P_tent and the coarse near-null vector.
fn prolongation(
    a: &Csc,
    graph: &Strength,
    agg: &[usize],
    count: usize,
    near_null: &[f64],
) -> Result<(Csc, Vec<f64>), SolveError> {
    let n = a.nrows();
    // P_tent: row i has the one entry b_i / ‖b restricted to its aggregate‖.
    let mut coarse_null = vec![0.0; count];
    for i in 0..n {
        coarse_null[agg[i]] += near_null[i] * near_null[i];
    }
    coarse_null.iter_mut().for_each(|v| *v = v.sqrt());
    let tentative: Vec<f64> = (0..n).map(|i| near_null[i] / coarse_null[agg[i]]).collect();
    // ρ(D_F⁻¹ A_F) by power iteration on the filtered matrix, applied from the graph.
    let filtered = |x: &[f64], y: &mut [f64]| {
        for i in 0..n {
            let mut s = graph.lumped[i] * x[i];
            for k in graph.ptr[i]..graph.ptr[i + 1] {
                s += graph.val[k] * x[graph.idx[k]];
            }
            y[i] = s / graph.lumped[i];
        }
    };
    let mut x: Vec<f64> = (0..n)
        .map(|i| if i % 2 == 0 { 1.0 } else { -0.7 })
        .collect();
    let mut y = vec![0.0; n];
    let mut rho = 1.0;
    for _ in 0..15 {
        filtered(&x, &mut y);
        let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        let before = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && before > 0.0) {
            break;
        }
        rho = norm / before;
        x.iter_mut().zip(&y).for_each(|(p, q)| *p = q / norm);
    }
    let omega = 4.0 / (3.0 * rho);
    // Row i of P: Σ_j (δ_ij − ω A_F,ij / D_F,i) P_tent[j, agg_j], over j ∈ {i} ∪ strong(i).
    // Built row by row, i.e. as the columns of Pᵀ.
    let mut ptr = Vec::with_capacity(n + 1);
    ptr.push(0);
    let (mut cols, mut vals) = (Vec::new(), Vec::<f64>::new());
    let mut row: Vec<(usize, f64)> = Vec::new();
    for i in 0..n {
        row.clear();
        row.push((agg[i], (1.0 - omega) * tentative[i]));
        for k in graph.ptr[i]..graph.ptr[i + 1] {
            let j = graph.idx[k];
            row.push((
                agg[j],
                -omega * graph.val[k] / graph.lumped[i] * tentative[j],
            ));
        }
        row.sort_by_key(|e| e.0);
        let start = cols.len();
        for &(c, v) in &row {
            if cols.len() > start && *cols.last().expect("pushed") == c {
                *vals.last_mut().expect("pushed") += v;
            } else {
                cols.push(c);
                vals.push(v);
            }
        }
        ptr.push(cols.len());
    }
    let pt = Csc::from_parts(count, n, ptr, cols, vals)?;
    Ok((pt.transpose(), coarse_null))
}

/// (A + Aᵀ)/2 on A's pattern (which is symmetric for a Galerkin product of a symmetric A).
fn symmetrised(a: &Csc) -> Result<Csc, SolveError> {
    let mut values = Vec::with_capacity(a.nnz());
    for j in 0..a.ncols() {
        let (rows, vals) = a.column(j);
        for (&i, &v) in rows.iter().zip(vals) {
            values.push(0.5 * (v + a.get(j, i)));
        }
    }
    Csc::from_parts(
        a.nrows(),
        a.ncols(),
        a.col_ptr().to_vec(),
        a.row_idx().to_vec(),
        values,
    )
}
