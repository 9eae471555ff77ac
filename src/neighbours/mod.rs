//! Neighbour search in a periodic box.
//!
//! [`cell_list`] is the fast path (rayon over particles); [`brute_force`] is the O(N²) oracle.
//! Both decide membership with [`Criterion::accepts`] on the separation from
//! [`PeriodicBox::separation`](crate::particles::PeriodicBox::separation), so they agree
//! bit for bit, and both return each particle's neighbours sorted by index (self excluded):
//! every sum over a list has a fixed order, whatever the thread count.

mod brute;
mod cells;

pub use brute::brute_force;
pub use cells::cell_list;

use crate::error::{Error, Result};
use crate::particles::ParticleSet;

/// Which pairs are neighbours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Criterion {
    /// r < radius, the same for every particle (candidate lists for the h iteration).
    Fixed(f64),
    /// r < R·max(h_a, h_b): the symmetric rule the conservative operators need.
    Symmetric {
        /// Kernel support radius R.
        kernel_radius: f64,
    },
}

impl Criterion {
    /// Largest distance at which any pair can be accepted.
    pub fn max_radius(&self, set: &ParticleSet) -> f64 {
        match *self {
            Criterion::Fixed(r) => r,
            Criterion::Symmetric { kernel_radius } => {
                kernel_radius * set.h.iter().copied().fold(0.0, f64::max)
            }
        }
    }

    /// Whether a pair at squared distance `r2` is accepted.
    #[inline(always)]
    pub fn accepts(&self, r2: f64, h_a: f64, h_b: f64) -> bool {
        let s = match *self {
            Criterion::Fixed(r) => r,
            Criterion::Symmetric { kernel_radius } => kernel_radius * h_a.max(h_b),
        };
        r2 < s * s
    }

    /// Refuses boxes in which a pair could interact through two periodic images.
    pub fn check_box(&self, set: &ParticleSet) -> Result<f64> {
        let radius = self.max_radius(set);
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(Error::Parameter(format!(
                "neighbour search radius must be positive and finite, got {radius}"
            )));
        }
        let d = set.domain;
        for axis in 0..d.dim {
            // With L ≥ 2s at most one image of b lies within s of a (strict r < s).
            if d.len[axis] < 2.0 * radius {
                return Err(Error::BoxTooNarrow {
                    axis,
                    length: d.len[axis],
                    needed: 2.0 * radius,
                    support: radius,
                });
            }
        }
        Ok(radius)
    }
}

/// Particles per parallel task of [`NeighbourList::from_parallel_rows`].
const ROWS_PER_TASK: usize = 512;

/// Squared minimum-image distance between particles `a` and `b`.
#[inline(always)]
pub fn distance2(set: &ParticleSet, a: usize, b: usize) -> f64 {
    let d = set.domain.separation(set.position(a), set.position(b));
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Neighbour lists in compressed-row form, sorted by index, self excluded.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NeighbourList {
    /// `offsets[a]..offsets[a + 1]` indexes `indices` for particle a.
    pub offsets: Vec<usize>,
    /// Neighbour indices.
    pub indices: Vec<u32>,
}

impl NeighbourList {
    /// The neighbours of particle `a`.
    #[inline(always)]
    pub fn of(&self, a: usize) -> &[u32] {
        &self.indices[self.offsets[a]..self.offsets[a + 1]]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when the list covers no particles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total number of (directed) pairs.
    pub fn pairs(&self) -> usize {
        self.indices.len()
    }

    /// Mean neighbour count, excluding self.
    pub fn mean_count(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            self.pairs() as f64 / self.len() as f64
        }
    }

    /// The pairs of this list that `criterion` accepts, when this list holds every pair
    /// closer than `radius` (a [`Criterion::Fixed`] list): the same list [`cell_list`] builds
    /// for `criterion`, without searching again. Where `criterion` could accept a pair at
    /// `radius` or beyond (some R h_a reaches it), the list is searched afresh instead.
    pub fn filtered(
        &self,
        set: &ParticleSet,
        criterion: Criterion,
        radius: f64,
    ) -> Result<NeighbourList> {
        let widest = criterion.check_box(set)?;
        // accepts() compares r² < s²: s² ≤ radius² means every accepted pair has
        // r² < radius², so it is in this list (the comparison in the same floating point).
        if self.len() != set.len() || widest * widest > radius * radius {
            return cell_list(set, criterion);
        }
        Ok(NeighbourList::from_parallel_rows(
            set.len(),
            || (),
            |(), a, out| {
                out.extend(self.of(a).iter().copied().filter(|&b| {
                    let b = b as usize;
                    criterion.accepts(distance2(set, a, b), set.h[a], set.h[b])
                }))
            },
        ))
    }

    /// Builds the list of `n` particles in parallel: `row(scratch, a, out)` appends particle
    /// a's neighbours, sorted, to `out`. Rows are collected [`ROWS_PER_TASK`] particles to a
    /// task in one buffer, not one vector each (the allocations had the workers waiting on the
    /// allocator's lock), each task with its own `scratch` from `init`.
    pub(crate) fn from_parallel_rows<S>(
        n: usize,
        init: impl Fn() -> S + Sync,
        row: impl Fn(&mut S, usize, &mut Vec<u32>) + Sync,
    ) -> Self {
        use rayon::prelude::*;
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(ROWS_PER_TASK))
            .into_par_iter()
            .map(|task| {
                let first = task * ROWS_PER_TASK;
                let end = (first + ROWS_PER_TASK).min(n);
                let (mut indices, mut counts) = (Vec::new(), Vec::with_capacity(end - first));
                let mut scratch = init();
                for a in first..end {
                    let before = indices.len();
                    row(&mut scratch, a, &mut indices);
                    counts.push((indices.len() - before) as u32);
                }
                (indices, counts)
            })
            .collect();
        let pairs = chunks.iter().map(|(i, _)| i.len()).sum();
        let mut offsets = Vec::with_capacity(n + 1);
        let mut indices = Vec::with_capacity(pairs);
        offsets.push(0);
        for (entries, counts) in &chunks {
            for &c in counts {
                offsets.push(offsets[offsets.len() - 1] + c as usize);
            }
            indices.extend_from_slice(entries);
        }
        NeighbourList { offsets, indices }
    }

    /// Builds the list from per-particle vectors (each already sorted).
    pub(crate) fn from_rows(rows: impl IntoIterator<Item = Vec<u32>>) -> Self {
        let mut offsets = vec![0];
        let mut indices = Vec::new();
        for row in rows {
            indices.extend_from_slice(&row);
            offsets.push(indices.len());
        }
        NeighbourList { offsets, indices }
    }
}
