//! Periodic cell list, parallel over particles.
//!
//! Cells are at least the search radius wide, so a particle's neighbours lie in its own cell
//! and the 3^ν around it. With fewer than three cells on an axis those 3^ν cells repeat; the
//! stencil is de-duplicated so no pair is seen twice.

use super::{distance2, Criterion, NeighbourList};
use crate::error::Result;
use crate::particles::ParticleSet;
use rayon::prelude::*;

/// Builds the neighbour list of `set` under `criterion`.
pub fn cell_list(set: &ParticleSet, criterion: Criterion) -> Result<NeighbourList> {
    let radius = criterion.check_box(set)?;
    let d = set.domain;
    let mut nc = [1usize; 3];
    for k in 0..d.dim {
        nc[k] = ((d.len[k] / radius).floor() as usize).max(1);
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
        let range = |k: usize| -> Vec<isize> {
            if k < d.dim {
                vec![-1, 0, 1]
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

    let rows: Vec<Vec<u32>> = (0..set.len())
        .into_par_iter()
        .map_init(Vec::new, |stencil: &mut Vec<usize>, a| {
            let c = cell_of(a);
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
            let mut row = Vec::new();
            for &cell in stencil.iter() {
                for &b in &members[start[cell]..start[cell + 1]] {
                    let b = b as usize;
                    if b != a && criterion.accepts(distance2(set, a, b), set.h[a], set.h[b]) {
                        row.push(b as u32);
                    }
                }
            }
            row.sort_unstable();
            row
        })
        .collect();
    Ok(NeighbourList::from_rows(rows))
}
