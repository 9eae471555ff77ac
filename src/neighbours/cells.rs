//! Periodic cell list, parallel over particles.
//!
//! Cells are at least half the search radius wide, so a particle's neighbours lie in its own
//! cell and the two layers around it, 5^ν cells: (5/2)^ν r^ν of candidates against 3^ν r^ν
//! with cells a whole radius wide (1.7× fewer distance tests in 3D, 1.4× in 2D). With fewer
//! than five cells on an axis those cells repeat; each distinct cell is visited once, so no
//! pair is seen twice.
//!
//! The positions (and h) are copied in cell order, cells numbered x fastest, so the stencil's
//! cells along x are one run of consecutive entries (two where the run wraps round the box)
//! and a particle's candidates are 5^(ν−1) such runs (1, 5 and 25 in 1D, 2D and 3D): the
//! distance tests read memory in order instead of gathering every candidate's position, and
//! accept a candidate without a branch. Measured against the gathering version (3D, 1e5
//! particles, 2 cores): BENCHMARKS.md §14.

use super::{Criterion, NeighbourList};
use crate::error::Result;
use crate::particles::{ParticleSet, PeriodicBox};
use crate::simd::simd_versions;
use rayon::prelude::*;

/// Cells per search radius along each axis (the stencil reaches this many cells each way).
const CELLS_PER_RADIUS: usize = 2;

/// Builds the neighbour list of `set` under `criterion`.
pub fn cell_list(set: &ParticleSet, criterion: Criterion) -> Result<NeighbourList> {
    let radius = criterion.check_box(set)?;
    let grid = Grid::new(set, radius);
    Ok(match set.dim() {
        1 => grid.rows::<1>(set, criterion),
        2 => grid.rows::<2>(set, criterion),
        _ => grid.rows::<3>(set, criterion),
    })
}

/// The particles sorted into cells, with their positions and h in that order.
struct Grid {
    /// Cells along each axis (1 on the axes beyond the dimension).
    nc: [usize; 3],
    /// Each particle's cell, as [x, y, z] cell numbers.
    cell: Vec<[u32; 3]>,
    /// `start[c]..start[c + 1]` are cell c's entries in the arrays below.
    start: Vec<usize>,
    /// The particle of each entry: within a cell in index order.
    members: Vec<u32>,
    /// Positions of the entries, by axis.
    pos: [Vec<f64>; 3],
    /// h of the entries.
    h: Vec<f64>,
}

impl Grid {
    fn new(set: &ParticleSet, radius: f64) -> Grid {
        let d = set.domain;
        let mut nc = [1usize; 3];
        for k in 0..d.dim {
            nc[k] = ((d.len[k] * CELLS_PER_RADIUS as f64 / radius).floor() as usize).max(1);
        }
        let cell: Vec<[u32; 3]> = (0..set.len())
            .into_par_iter()
            .map(|a| {
                let mut c = [0u32; 3];
                for k in 0..d.dim {
                    let x = (set.pos[k][a] - d.lo[k]) / d.len[k] * nc[k] as f64;
                    c[k] = (x as usize).min(nc[k] - 1) as u32;
                }
                c
            })
            .collect();
        // Counting sort into cells; within a cell, particles stay in index order.
        let flat = |c: [u32; 3]| (c[2] as usize * nc[1] + c[1] as usize) * nc[0] + c[0] as usize;
        let mut start = vec![0usize; nc[0] * nc[1] * nc[2] + 1];
        for &c in &cell {
            start[flat(c) + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; set.len()];
        for (a, &c) in cell.iter().enumerate() {
            members[fill[flat(c)]] = a as u32;
            fill[flat(c)] += 1;
        }
        let copy = |v: &[f64]| -> Vec<f64> { members.iter().map(|&a| v[a as usize]).collect() };
        // The axes beyond the dimension are never read.
        let pos = std::array::from_fn(|k| {
            if k < d.dim {
                copy(&set.pos[k])
            } else {
                Vec::new()
            }
        });
        let h = copy(&set.h);
        Grid {
            nc,
            cell,
            start,
            members,
            pos,
            h,
        }
    }

    /// The distinct cell numbers within two cells of `c` along an axis of `n` cells.
    fn reach(c: u32, n: usize) -> impl Iterator<Item = usize> {
        let reach = CELLS_PER_RADIUS as isize;
        // Fewer than 2·reach + 1 cells: the stencil covers the axis, each cell once.
        let all = n < 2 * CELLS_PER_RADIUS + 1;
        let (first, count) = if all {
            (0, n as isize)
        } else {
            (c as isize - reach, 2 * reach + 1)
        };
        (first..first + count).map(move |i| i.rem_euclid(n as isize) as usize)
    }

    /// The runs of entries [from, to) holding the candidates of a particle in cell `c`: for
    /// each distinct (y, z) cell of the stencil, its x cells as one run, or two where they wrap.
    fn runs(&self, c: [u32; 3], out: &mut Vec<(usize, usize)>) {
        out.clear();
        let nc = self.nc;
        let reach = CELLS_PER_RADIUS;
        let (x0, x1, wrapped) = if nc[0] < 2 * reach + 1 {
            (0, nc[0] - 1, None)
        } else {
            let c0 = c[0] as usize;
            if c0 >= reach && c0 + reach < nc[0] {
                (c0 - reach, c0 + reach, None)
            } else if c0 < reach {
                // Cells 0..=c0 + reach, then nc − (reach − c0)..nc.
                (0, c0 + reach, Some((nc[0] + c0 - reach, nc[0] - 1)))
            } else {
                // Cells c0 − reach..nc, then 0..=c0 + reach − nc.
                (c0 - reach, nc[0] - 1, Some((0, c0 + reach - nc[0])))
            }
        };
        for z in Self::reach(c[2], nc[2]) {
            for y in Self::reach(c[1], nc[1]) {
                let row = (z * nc[1] + y) * nc[0];
                out.push((self.start[row + x0], self.start[row + x1 + 1]));
                if let Some((w0, w1)) = wrapped {
                    out.push((self.start[row + w0], self.start[row + w1 + 1]));
                }
            }
        }
    }

    /// Every particle's row, in particle order, `D` the dimension.
    fn rows<const D: usize>(&self, set: &ParticleSet, criterion: Criterion) -> NeighbourList {
        NeighbourList::from_parallel_rows(set.len(), Vec::new, |runs, a, out| {
            self.runs(self.cell[a], runs);
            let before = out.len();
            self.row::<D>(set, criterion, a, runs, out);
            out[before..].sort_unstable();
        })
    }

    /// Appends particle a's neighbours (unsorted) to `out`.
    #[inline(always)]
    fn row<const D: usize>(
        &self,
        set: &ParticleSet,
        criterion: Criterion,
        a: usize,
        runs: &[(usize, usize)],
        out: &mut Vec<u32>,
    ) {
        let d: &PeriodicBox = &set.domain;
        let xa: [f64; D] = std::array::from_fn(|k| set.pos[k][a]);
        let len: [f64; D] = std::array::from_fn(|k| d.len[k]);
        let ha = set.h[a];
        let candidates: usize = runs.iter().map(|(from, to)| to - from).sum();
        let mut kept = out.len();
        out.resize(kept + candidates, 0);
        let mut r2 = [0.0; BLOCK];
        for &(from, to) in runs {
            for block in (from..to).step_by(BLOCK) {
                let end = (block + BLOCK).min(to);
                let pos: [&[f64]; D] = std::array::from_fn(|k| &self.pos[k][block..end]);
                let r2 = &mut r2[..end - block];
                squared_distances::<D>(xa, len, pos, r2);
                let (members, h) = (&self.members[block..end], &self.h[block..end]);
                for ((&b, &hb), &r2) in members.iter().zip(h).zip(r2.iter()) {
                    let keep = b as usize != a && criterion.accepts(r2, ha, hb);
                    // Written always, kept by the count: no branch on a test that passes
                    // about one time in four.
                    out[kept] = b;
                    kept += keep as usize;
                }
            }
        }
        out.truncate(kept);
    }
}

/// Candidates whose r² is computed at once, in lanes, before they are tested.
const BLOCK: usize = 64;

simd_versions! {
    /// r² from `xa` to each position of `pos` (by axis), minimum image in a box of sides
    /// `len`: the same numbers as `super::distance2`, axis by axis (the axes beyond D add +0,
    /// which changes no bit), so a pair at the radius is classified as by the brute-force
    /// oracle.
    fn squared_distances<const D: usize>(
        xa: [f64; D],
        len: [f64; D],
        pos: [&[f64]; D],
        out: &mut [f64],
    ) {
        for (j, r2) in out.iter_mut().enumerate() {
            let mut s = 0.0;
            for k in 0..D {
                let dx = PeriodicBox::minimum_image_axis(xa[k] - pos[k][j], len[k]);
                s += dx * dx;
            }
            *r2 = s;
        }
    }
}
