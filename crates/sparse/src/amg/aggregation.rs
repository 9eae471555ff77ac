//! Strength of connection, Vaněk's aggregation and the smoothed prolongation, for one or
//! several near-null vectors per unknown (multi-vector smoothed aggregation: Vaněk, Mandel
//! & Brezina 1996 §4; the QR of the tentative prolongator as in Brezina et al. 2004).

use crate::krylov::norm;
use crate::{Csc, SolveError};

/// The unknowns of a level grouped into nodes: node a owns unknowns `ptr[a]..ptr[a + 1]`.
/// On the finest level every unknown is a node; on a coarser one a node is an aggregate of
/// the level above, with one unknown per near-null vector the aggregate kept. Aggregation
/// walks nodes, so the unknowns of one node never end up in different aggregates.
#[derive(Clone, Debug)]
pub(super) struct Nodes {
    pub(super) ptr: Vec<usize>,
}

impl Nodes {
    pub(super) fn singletons(n: usize) -> Nodes {
        Nodes {
            ptr: (0..=n).collect(),
        }
    }

    pub(super) fn count(&self) -> usize {
        self.ptr.len() - 1
    }

    fn of_unknowns(&self) -> Vec<usize> {
        let mut node = vec![0; *self.ptr.last().unwrap_or(&0)];
        for a in 0..self.count() {
            node[self.ptr[a]..self.ptr[a + 1]].fill(a);
        }
        node
    }
}

/// The near-null vectors of a level, `k` values per unknown, unknown-major.
#[derive(Clone, Debug)]
pub(super) struct NearNull {
    pub(super) k: usize,
    pub(super) values: Vec<f64>,
}

/// The strong graph of a level: between nodes (what aggregation walks) and between unknowns
/// (the filtered matrix the prolongation is smoothed with).
pub(super) struct Strength {
    /// Strong neighbour nodes of every node, with the Frobenius norms of their blocks.
    node_ptr: Vec<usize>,
    node_idx: Vec<usize>,
    node_val: Vec<f64>,
    /// Off-diagonal entries of each unknown's row kept in the filtered matrix A_F: those of
    /// its own node and of strong neighbour nodes.
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
    /// Diagonal of A_F: a_ii plus the row's weak off-diagonal entries.
    lumped: Vec<f64>,
}

impl Strength {
    /// Node J is a strong neighbour of node I when ‖A_IJ‖_F ≥ ε √(‖A_II‖_F ‖A_JJ‖_F). For
    /// one unknown per node that is |a_ij| ≥ ε √(|a_ii a_jj|): symmetric and scale-free.
    pub(super) fn new(a: &Csc, nodes: &Nodes, epsilon: f64) -> Strength {
        let count = nodes.count();
        let node_of = nodes.of_unknowns();
        let diagonal = a.diagonal();
        let own = |node: usize| nodes.ptr[node]..nodes.ptr[node + 1];
        // Column j is row j (A symmetric), and a node's unknowns are contiguous.
        let block_norm: Vec<f64> = (0..count)
            .map(|node| {
                let mut s = 0.0;
                for j in own(node) {
                    let (rows, vals) = a.column(j);
                    for (&i, &v) in rows.iter().zip(vals) {
                        if node_of[i] == node {
                            s += v * v;
                        }
                    }
                }
                s.sqrt()
            })
            .collect();
        let mut graph = Strength {
            node_ptr: vec![0],
            node_idx: Vec::new(),
            node_val: Vec::new(),
            ptr: vec![0],
            idx: Vec::new(),
            val: Vec::new(),
            lumped: diagonal.clone(),
        };
        let mut squares = vec![0.0; count];
        let (mut seen, mut strong) = (vec![false; count], vec![false; count]);
        let mut touched = Vec::new();
        for node in 0..count {
            for j in own(node) {
                let (rows, vals) = a.column(j);
                for (&i, &v) in rows.iter().zip(vals) {
                    let other = node_of[i];
                    if other != node {
                        if !seen[other] {
                            seen[other] = true;
                            touched.push(other);
                        }
                        squares[other] += v * v;
                    }
                }
            }
            // Ascending, so that aggregation's ties break the same way for any block layout.
            touched.sort_unstable();
            for &other in &touched {
                let norm = squares[other].sqrt();
                if norm >= epsilon * (block_norm[node] * block_norm[other]).sqrt() {
                    graph.node_idx.push(other);
                    graph.node_val.push(norm);
                    strong[other] = true;
                }
            }
            graph.node_ptr.push(graph.node_idx.len());
            for i in own(node) {
                let (cols, vals) = a.column(i);
                for (&j, &v) in cols.iter().zip(vals) {
                    if j == i {
                        continue;
                    }
                    if node_of[j] == node || strong[node_of[j]] {
                        graph.idx.push(j);
                        graph.val.push(v);
                    } else {
                        graph.lumped[i] += v;
                    }
                }
                graph.ptr.push(graph.idx.len());
            }
            for &other in &touched {
                squares[other] = 0.0;
                seen[other] = false;
                strong[other] = false;
            }
            touched.clear();
        }
        // Lumping keeps A_F 1 = A 1; where it would leave too small a diagonal (positive
        // weak entries of 2FD on one side), the unfiltered one keeps D⁻¹A_F bounded.
        for (l, d) in graph.lumped.iter_mut().zip(&diagonal) {
            if *l < 0.1 * d {
                *l = *d;
            }
        }
        graph
    }

    fn neighbours(&self, node: usize) -> &[usize] {
        &self.node_idx[self.node_ptr[node]..self.node_ptr[node + 1]]
    }
}

/// Vaněk's three greedy passes over the nodes; returns each node's aggregate and the number
/// of aggregates.
pub(super) fn aggregate(graph: &Strength) -> (Vec<usize>, usize) {
    const FREE: usize = usize::MAX;
    let n = graph.node_ptr.len() - 1;
    let mut agg = vec![FREE; n];
    let mut count = 0;
    // 1: every free node whose strong neighbours are all free seeds an aggregate of them.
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
        let (lo, hi) = (graph.node_ptr[i], graph.node_ptr[i + 1]);
        let best = (lo..hi)
            .filter(|&k| first[graph.node_idx[k]] != FREE)
            .max_by(|&k, &l| {
                graph.node_val[k]
                    .total_cmp(&graph.node_val[l])
                    .then(l.cmp(&k))
            });
        if let Some(k) = best {
            agg[i] = first[graph.node_idx[k]];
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

/// A column of B restricted to an aggregate that keeps less than this fraction of its norm
/// after the earlier columns are projected out is numerically in their span, and dropped.
const DEPENDENT: f64 = 1e-8;

/// The coarse level that aggregation and the near-null vectors define.
pub(super) struct Coarse {
    /// The smoothed prolongation P = (I − ω D_F⁻¹ A_F) P_tent.
    pub(super) p: Csc,
    /// The coarse unknowns of each aggregate.
    pub(super) nodes: Nodes,
    /// B_c, with P_tent B_c = B.
    pub(super) near_null: NearNull,
}

/// The tentative prolongator of an aggregation: row i holds the Q_I entries of unknown i in
/// the columns of its aggregate.
struct Tentative {
    /// Aggregate of each unknown.
    aggregate: Vec<usize>,
    /// `k` entries per unknown, the first `coarse.ptr[c + 1] − coarse.ptr[c]` used.
    values: Vec<f64>,
    coarse: Nodes,
    coarse_null: Vec<f64>,
}

/// The QR of B on each aggregate, B_I = Q_I R_I: Q_I are the tentative prolongator's
/// columns (so P_tentᵀ P_tent = I and B = P_tent B_c), R_I the coarse near-null vectors B_c.
/// One vector per unknown gives Vaněk's b_i / ‖b_I‖ and ‖b_I‖.
fn tentative(nodes: &Nodes, agg: &[usize], count: usize, near_null: &NearNull) -> Tentative {
    let node_of = nodes.of_unknowns();
    let n = node_of.len();
    let k = near_null.k;
    let aggregate: Vec<usize> = node_of.iter().map(|&node| agg[node]).collect();
    // The unknowns of each aggregate in index order (a counting sort).
    let mut start = vec![0usize; count + 1];
    for &c in &aggregate {
        start[c + 1] += 1;
    }
    for c in 0..count {
        start[c + 1] += start[c];
    }
    let mut members = vec![0; n];
    let mut fill = start.clone();
    for (i, &c) in aggregate.iter().enumerate() {
        members[fill[c]] = i;
        fill[c] += 1;
    }
    let mut values = vec![0.0; n * k];
    let mut coarse = Nodes { ptr: vec![0] };
    let mut coarse_null = Vec::new();
    for c in 0..count {
        let rows = &members[start[c]..start[c + 1]];
        let mut q: Vec<Vec<f64>> = Vec::new();
        let mut r = vec![0.0; k * k];
        for col in 0..k {
            let mut v: Vec<f64> = rows
                .iter()
                .map(|&i| near_null.values[i * k + col])
                .collect();
            let length = norm(&v);
            // Modified Gram–Schmidt, twice ("twice is enough" for orthogonality).
            for _ in 0..2 {
                for (p, qp) in q.iter().enumerate() {
                    let d: f64 = qp.iter().zip(&v).map(|(x, y)| x * y).sum();
                    r[p * k + col] += d;
                    v.iter_mut().zip(qp).for_each(|(x, y)| *x -= d * y);
                }
                if q.is_empty() {
                    break;
                }
            }
            let rest = norm(&v);
            if q.len() < rows.len() && rest > 0.0 && rest > DEPENDENT * length {
                r[q.len() * k + col] = rest;
                v.iter_mut().for_each(|x| *x /= rest);
                q.push(v);
            }
        }
        for (p, qp) in q.iter().enumerate() {
            for (&i, &value) in rows.iter().zip(qp) {
                values[i * k + p] = value;
            }
            coarse_null.extend_from_slice(&r[p * k..(p + 1) * k]);
        }
        coarse.ptr.push(coarse.ptr[c] + q.len());
    }
    Tentative {
        aggregate,
        values,
        coarse,
        coarse_null,
    }
}

/// The smoothed prolongation of an aggregation and the coarse level it defines.
pub(super) fn prolongation(
    a: &Csc,
    graph: &Strength,
    nodes: &Nodes,
    agg: &[usize],
    count: usize,
    near_null: &NearNull,
) -> Result<Coarse, SolveError> {
    let n = a.nrows();
    let k = near_null.k;
    let Tentative {
        aggregate,
        values: tentative,
        coarse,
        coarse_null,
    } = self::tentative(nodes, agg, count, near_null);
    let agg_of = |i: usize| aggregate[i];
    let columns = coarse.ptr[count];
    let omega = 4.0 / (3.0 * filtered_radius(graph));
    // Row i of P: Σ_j (δ_ij − ω A_F,ij / D_F,i) P_tent[j, ·], over j ∈ {i} ∪ strong(i).
    // Built row by row, i.e. as the columns of Pᵀ.
    let mut ptr = Vec::with_capacity(n + 1);
    ptr.push(0);
    let (mut cols, mut vals) = (Vec::new(), Vec::<f64>::new());
    let mut row: Vec<(usize, f64)> = Vec::new();
    let tentative_row = |row: &mut Vec<(usize, f64)>, j: usize, s: f64| {
        let c = agg_of(j);
        for (p, col) in (coarse.ptr[c]..coarse.ptr[c + 1]).enumerate() {
            row.push((col, s * tentative[j * k + p]));
        }
    };
    for i in 0..n {
        row.clear();
        tentative_row(&mut row, i, 1.0 - omega);
        for e in graph.ptr[i]..graph.ptr[i + 1] {
            tentative_row(
                &mut row,
                graph.idx[e],
                -omega * graph.val[e] / graph.lumped[i],
            );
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
    let pt = Csc::from_parts(columns, n, ptr, cols, vals)?;
    Ok(Coarse {
        p: pt.transpose(),
        nodes: coarse,
        near_null: NearNull {
            k,
            values: coarse_null,
        },
    })
}

/// ρ(D_F⁻¹ A_F) by 15 steps of power iteration on the filtered matrix, applied from the graph.
fn filtered_radius(graph: &Strength) -> f64 {
    let n = graph.lumped.len();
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
        let (after, before) = (norm(&y), norm(&x));
        if !(after > 0.0 && before > 0.0) {
            break;
        }
        rho = after / before;
        x.iter_mut().zip(&y).for_each(|(p, q)| *p = q / after);
    }
    rho
}

/// (A + Aᵀ)/2 on A's pattern (which is symmetric for a Galerkin product of a symmetric A).
pub(super) fn symmetrised(a: &Csc) -> Result<Csc, SolveError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// B = P_tent B_c on every unknown and the columns of P_tent are orthonormal, on
    /// aggregates of 1, 2 and 5 unknowns with four vectors of which the fourth is in the span
    /// of the first two: each keeps min(size, 3) (the size limit on the first two, the
    /// dependence test on the third). Round-off: a four-column QR of at most five entries of
    /// size ≤ 7, a few ε of |B| (1e-14 allows 45 ε).
    #[test]
    fn the_tentative_prolongator_reproduces_the_near_null_vectors() {
        let n = 8;
        let nodes = Nodes::singletons(n);
        let agg = [0, 1, 1, 2, 2, 2, 2, 2];
        let count = 3;
        // 1, (−1)^i, i, and 2·1 − (−1)^i (in the span of the first two: dropped).
        let k = 4;
        let b = |i: usize, c: usize| -> f64 {
            let parity = if i % 2 == 0 { 1.0 } else { -1.0 };
            [1.0, parity, i as f64, 2.0 - parity][c]
        };
        let near_null = NearNull {
            k,
            values: (0..n * k).map(|e| b(e / k, e % k)).collect(),
        };
        let t = tentative(&nodes, &agg, count, &near_null);
        assert_eq!(
            t.coarse.ptr,
            vec![0, 1, 3, 6],
            "coarse unknowns per aggregate"
        );
        for c in 0..count {
            let kept = t.coarse.ptr[c + 1] - t.coarse.ptr[c];
            for p in 0..kept {
                for q in 0..kept {
                    let dot: f64 = (0..n)
                        .filter(|&i| t.aggregate[i] == c)
                        .map(|i| t.values[i * k + p] * t.values[i * k + q])
                        .sum();
                    let expected = if p == q { 1.0 } else { 0.0 };
                    assert!((dot - expected).abs() < 1e-14, "QᵀQ[{p},{q}] = {dot}");
                }
            }
        }
        for i in 0..n {
            let c = t.aggregate[i];
            for col in 0..k {
                let rebuilt: f64 = (t.coarse.ptr[c]..t.coarse.ptr[c + 1])
                    .enumerate()
                    .map(|(p, row)| t.values[i * k + p] * t.coarse_null[row * k + col])
                    .sum();
                assert!(
                    (rebuilt - b(i, col)).abs() < 1e-14 * (1.0 + b(i, col).abs()),
                    "B[{i},{col}] = {} rebuilt as {rebuilt}",
                    b(i, col)
                );
            }
        }
    }
}
