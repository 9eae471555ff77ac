//! Strength of connection, Vaněk's aggregation and the smoothed prolongation.

use crate::{Csc, SolveError};

/// Strong neighbours of every row, with their entries: the graph aggregation walks.
pub(super) struct Strength {
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
    /// Diagonal of the filtered matrix: a_ii plus the row's weak off-diagonal entries.
    lumped: Vec<f64>,
}

impl Strength {
    pub(super) fn new(a: &Csc, epsilon: f64) -> Strength {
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
pub(super) fn aggregate(graph: &Strength) -> (Vec<usize>, usize) {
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
pub(super) fn prolongation(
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
