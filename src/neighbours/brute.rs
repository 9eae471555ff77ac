//! The O(N²) oracle.

use super::{distance2, Criterion, NeighbourList};
use crate::error::Result;
use crate::particles::ParticleSet;

/// Every pair tested, serially, in index order.
pub fn brute_force(set: &ParticleSet, criterion: Criterion) -> Result<NeighbourList> {
    criterion.check_box(set)?;
    let n = set.len();
    let rows = (0..n).map(|a| {
        (0..n)
            .filter(|&b| b != a && criterion.accepts(distance2(set, a, b), set.h[a], set.h[b]))
            .map(|b| b as u32)
            .collect()
    });
    Ok(NeighbourList::from_rows(rows))
}
