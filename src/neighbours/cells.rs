//! Periodic cell list, parallel over particles.
//!
//! Cells are at least half the search radius wide, so a particle's neighbours lie in its own
//! cell and the two layers around it, 5^ν cells: (5/2)^ν r^ν of candidates against 3^ν r^ν
//! with cells a whole radius wide (1.7× fewer distance tests in 3D, 1.4× in 2D). With fewer
//! than five cells on an axis those cells repeat; the stencil is de-duplicated so no pair is
//! seen twice.

use super::{distance2, Criterion, NeighbourList};
use crate::error::Result;
use crate::particles::ParticleSet;
use rayon::prelude::*;

/// Cells per search radius along each axis (the stencil reaches this many cells each way).
const CELLS_PER_RADIUS: usize = 2;

/// Builds the neighbour list of `set` under `criterion`.
pub fn cell_list(set: &ParticleSet, criterion: Criterion) -> Result<NeighbourList> {
    let radius = criterion.check_box(set)?;
    let d = set.domain;
    let mut nc = [1usize; 3];
    for k in 0..d.dim {
        nc[k] = ((d.len[k] * CELLS_PER_RADIUS as f64 / radius).floor() as usize).max(1);
    }
    let n_cells = nc[0] * nc[1] * nc[2];
    let cell_of = |a: usize| -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..d.dim {
            let x = (set.pos[k][a] - d.lo[k]) / d.len[k] * nc[k] as f64;
            c[k] = (x as usize).min(nc[k] - 1);
        }
        c
    };
    let flat = |c: [usize; 3]| (c[2] * nc[1] + c[1]) * nc[0] + c[0];

    // Counting sort of particles into cells; within a cell, particles stay in index order.
    let cells: Vec<usize> = (0..set.len())
        .into_par_iter()
        .map(|a| flat(cell_of(a)))
        .collect();
    let mut start = vec![0usize; n_cells + 1];
    for &c in &cells {
        start[c + 1] += 1;
    }
    for c in 0..n_cells {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; set.len()];
    for (a, &c) in cells.iter().enumerate() {
        members[fill[c]] = a as u32;
        fill[c] += 1;
    }

    let offsets_1d: Vec<[isize; 3]> = {
        let reach = CELLS_PER_RADIUS as isize;
        let range = |k: usize| -> Vec<isize> {
            if k < d.dim {
                (-reach..=reach).collect()
            } else {
                vec![0]
            }
        };
        let mut v = Vec::new();
        for &k in &range(2) {
            for &j in &range(1) {
                for &i in &range(0) {
                    v.push([i, j, k]);
                }
            }
        }
        v
    };

    // Each worker keeps the last cell's stencil: particles sorted by cell (as a run sorts
    // them) mostly follow one another within a cell.
    let rows: Vec<Vec<u32>> = (0..set.len())
        .into_par_iter()
        .map_init(
            || (usize::MAX, Vec::new(), 0),
            |(last, stencil, width): &mut (usize, Vec<usize>, usize), a| {
                let c = cell_of(a);
                if flat(c) != *last {
                    *last = flat(c);
                    stencil.clear();
                    for o in &offsets_1d {
                        let mut cc = [0usize; 3];
                        for k in 0..3 {
                            cc[k] = (c[k] as isize + o[k]).rem_euclid(nc[k] as isize) as usize;
                        }
                        stencil.push(flat(cc));
                    }
                    stencil.sort_unstable();
                    stencil.dedup();
                }
                // The last row's length: rows grow once or not at all instead of doubling.
                let mut row = Vec::with_capacity(*width + 8);
                for &cell in stencil.iter() {
                    for &b in &members[start[cell]..start[cell + 1]] {
                        let b = b as usize;
                        if b != a && criterion.accepts(distance2(set, a, b), set.h[a], set.h[b]) {
                            row.push(b as u32);
                        }
                    }
                }
                row.sort_unstable();
                *width = row.len();
                row
            },
        )
        .collect();
    Ok(NeighbourList::from_rows(rows))
}
