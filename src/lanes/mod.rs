//! Sums over neighbour lists in SIMD lanes.
//!
//! A floating-point reduction is never vectorised by the compiler on its own (that would
//! reorder the additions). Here the order is chosen explicitly: term i goes to lane i mod
//! [`LANES`], the lanes are added in a fixed tree at the end and the tail is added last. The
//! straight-line body over one chunk of lanes is what the SLP vectoriser turns into vector
//! instructions inside each SIMD version of a fast-path function ([`crate::simd`]). The order
//! depends only on the list, never on the thread count, so results are deterministic.

mod transpose;

/// Lanes per chunk: one AVX-512 register of f64, or two AVX2 registers.
pub const LANES: usize = 8;

/// Σᵢ term(i) for i in 0..n, for `M` sums at once, in lane order (see the module docs).
#[inline(always)]
pub fn sum_lanes<const M: usize>(n: usize, mut term: impl FnMut(usize) -> [f64; M]) -> [f64; M] {
    let mut acc = [[0.0; LANES]; M];
    let chunks = n / LANES;
    for c in 0..chunks {
        let base = c * LANES;
        let mut t = [[0.0; M]; LANES];
        for (l, tl) in t.iter_mut().enumerate() {
            *tl = term(base + l);
        }
        for m in 0..M {
            for l in 0..LANES {
                acc[m][l] += t[l][m];
            }
        }
    }
    let mut out = reduce(&acc);
    for i in chunks * LANES..n {
        let t = term(i);
        for m in 0..M {
            out[m] += t[m];
        }
    }
    out
}

/// A pair term evaluated in two phases, for [`gather_sum`]: `gather(b)` copies the `G`
/// numbers the pair needs from neighbour b (scalar, bounds-checked loads), `term` computes the
/// `M` summands from those numbers alone. A trait with `#[inline(always)]` methods rather than
/// closures: closures inside a SIMD-versioned function (`simd_versions!`) are compiled once, without its target
/// features, and called instead of inlined (measured: that alone kept the lanes scalar).
pub trait PairLanes<const G: usize, const M: usize> {
    /// The numbers of neighbour `b`: b's alone, the same whichever particle's sum it is in
    /// (what lets [`pack`] gather them once for every particle).
    fn gather(&self, b: usize) -> [f64; G];
    /// The pair's summands from the gathered numbers.
    fn term(&self, g: &[f64; G]) -> [f64; M];

    /// The numbers of a chunk of neighbours, slot by slot: `lanes[g][l]` is slot g of
    /// neighbour `chunk[l]`. By default each neighbour's [`PairLanes::gather`], set into the
    /// lanes one number at a time; [`Packed`] records are transposed in vector registers.
    #[inline(always)]
    fn lanes(&self, chunk: &[u32; LANES]) -> [[f64; LANES]; G] {
        let mut lanes = [[0.0; LANES]; G];
        for (l, &b) in chunk.iter().enumerate() {
            let v = self.gather(b as usize);
            for g in 0..G {
                lanes[g][l] = v[g];
            }
        }
        lanes
    }
}

/// Whether the selected SIMD version's lanes read [`Packed`] records (AVX-512), so that
/// [`pack`] fills them: what the memory estimate counts.
pub fn records_in_use() -> bool {
    transpose::in_use()
}

/// A pair lane whose neighbours' first 8 numbers were packed beforehand ([`pack`]), one
/// record of 8 f64 (one cache line) per particle: a chunk's gather of those slots is then
/// [`LANES`] record loads transposed into lanes in vector registers (`transpose`), instead of
/// 8 scalar loads from as many arrays per neighbour. Slots from 8 on (a conductivity tensor,
/// a flux) are still `pair`'s own gather. The terms are `pair`'s, so the sums are its own bit
/// for bit.
pub struct Packed<'a, P> {
    /// The lane whose terms these are.
    pub pair: P,
    /// Every particle's first 8 numbers, `pair.gather(b)[..8]` at index b.
    pub records: &'a [[f64; 8]],
}

impl<P: PairLanes<G, M>, const G: usize, const M: usize> PairLanes<G, M> for Packed<'_, P> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; G] {
        // The same numbers as the record's.
        self.pair.gather(b)
    }

    #[inline(always)]
    fn term(&self, g: &[f64; G]) -> [f64; M] {
        self.pair.term(g)
    }

    #[inline(always)]
    fn lanes(&self, chunk: &[u32; LANES]) -> [[f64; LANES]; G] {
        const { assert!(G >= 8, "a packed lane has at least a record's 8 slots") };
        let Some(head) = transpose::records_to_lanes(self.records, chunk) else {
            return self.pair.lanes(chunk);
        };
        let mut out = [[0.0; LANES]; G];
        out[..8].copy_from_slice(&head);
        if G > 8 {
            for (l, &b) in chunk.iter().enumerate() {
                // The first 8 loads are dead (the record has them) and are dropped.
                let v = self.pair.gather(b as usize);
                for g in 8..G {
                    out[g][l] = v[g];
                }
            }
        }
        out
    }
}

/// Fills `records` with the first 8 numbers of `source.gather(b)` for b in 0..n, in parallel
/// (or empties it where the SIMD version does not read records, `transpose::in_use`):
/// once per evaluation (T may change between evaluations), so that every particle's pair
/// lanes read [`Packed`] records. `source` is any particle's lane: a gather reads neighbour
/// b's numbers alone, never the particle whose sum it is.
pub fn pack<const G: usize, const M: usize, P: PairLanes<G, M> + Sync>(
    source: &P,
    n: usize,
    records: &mut Vec<[f64; 8]>,
) {
    use rayon::prelude::*;
    if !transpose::in_use() {
        records.clear();
        return;
    }
    records.resize(n, [0.0; 8]);
    records
        .par_iter_mut()
        .enumerate()
        .with_min_len(4096)
        .for_each(|(b, r)| r.copy_from_slice(&source.gather(b)[..8]));
}

/// A gather of `G` numbers of neighbour b with its position in slots 0–2, where
/// `Pair::from_lanes` reads it, and zeros in the slots the caller fills by name.
#[inline(always)]
pub fn gather_position<const G: usize>(set: &crate::particles::ParticleSet, b: usize) -> [f64; G] {
    let mut g = [0.0; G];
    g[0] = at(&set.pos[0], b);
    g[1] = at(&set.pos[1], b);
    g[2] = at(&set.pos[2], b);
    g
}

/// `field[b]`, or 0 when b is out of range: a load the compiler can turn into a (masked)
/// vector gather, where an indexing panic would be a branch per lane. The neighbour lists are
/// built in range, so the 0 is never read in practice; an out-of-range list gives wrong
/// numbers here and a panic on the reference path, which the tests compare against.
#[inline(always)]
pub fn at<T: Copy + Default>(field: &[T], b: usize) -> T {
    field.get(b).copied().unwrap_or_default()
}

/// The same sum as [`sum_lanes`] over a neighbour list, in two phases per chunk of
/// [`LANES`]: gather every lane's numbers, then run the term on the lane arrays. The second
/// phase has no loads through indices, no bounds checks and no branches, which is what lets
/// the compiler turn it into vector instructions; the summation order is [`sum_lanes`]'.
#[inline(always)]
pub fn gather_sum<const G: usize, const M: usize, P: PairLanes<G, M>>(
    neighbours: &[u32],
    pair: &P,
) -> [f64; M] {
    gather_sum_each(neighbours, pair, &mut ())
}

/// Where [`gather_sum_each`] hands each pair's summands, by the pair's position in the list
/// (the flux limiter keeps them; `()` drops them).
pub trait PairSink<const M: usize> {
    /// Pair `k` of the list gave the summands `t`.
    fn put(&mut self, k: usize, t: &[f64; M]);
}

impl<const M: usize> PairSink<M> for () {
    #[inline(always)]
    fn put(&mut self, _: usize, _: &[f64; M]) {}
}

/// [`gather_sum`], also handing every pair's summands to `sink`: the same terms in the same
/// order, so the sum is bit for bit [`gather_sum`]'s.
#[inline(always)]
pub fn gather_sum_each<const G: usize, const M: usize, P: PairLanes<G, M>, S: PairSink<M>>(
    neighbours: &[u32],
    pair: &P,
    sink: &mut S,
) -> [f64; M] {
    let mut acc = [[0.0; LANES]; M];
    let chunks = neighbours.chunks_exact(LANES);
    let tail = chunks.remainder();
    for (c, chunk) in chunks.enumerate() {
        let terms = lane_terms(pair, chunk.try_into().expect("a chunk of LANES"));
        for (l, t) in terms.iter().enumerate() {
            sink.put(c * LANES + l, t);
            for m in 0..M {
                acc[m][l] += t[m];
            }
        }
    }
    let mut out = reduce(&acc);
    if !tail.is_empty() {
        // The tail in lanes too, the spare lanes repeating its first pair (finite numbers,
        // dropped), so it runs as vector code like a chunk. Its terms are added one by one in
        // list order after the lanes, as scalar terms would be: the same bits, where a scalar
        // tail was up to a fifth of a 2D list (about 20 neighbours) at several times a lane's
        // cost.
        let mut padded = [tail[0]; LANES];
        padded[..tail.len()].copy_from_slice(tail);
        let first = neighbours.len() - tail.len();
        for (i, t) in lane_terms(pair, &padded)
            .iter()
            .take(tail.len())
            .enumerate()
        {
            sink.put(first + i, t);
            for m in 0..M {
                out[m] += t[m];
            }
        }
    }
    out
}

/// The terms of the pairs with neighbours `chunk`, one per lane: every lane's numbers
/// gathered first, then the term on the lane arrays (no loads through indices, no bounds
/// checks, no branches: what the compiler turns into vector instructions).
#[inline(always)]
fn lane_terms<const G: usize, const M: usize, P: PairLanes<G, M>>(
    pair: &P,
    chunk: &[u32; LANES],
) -> [[f64; M]; LANES] {
    let lanes = pair.lanes(chunk);
    // Plain loops, not `array::from_fn`: a closure is not inlined into the SIMD versions.
    let mut terms = [[0.0; M]; LANES];
    for (l, t) in terms.iter_mut().enumerate() {
        let mut v = [0.0; G];
        for g in 0..G {
            v[g] = lanes[g][l];
        }
        *t = pair.term(&v);
    }
    terms
}

/// The lanes of each sum added in a fixed tree.
#[inline(always)]
fn reduce<const M: usize>(acc: &[[f64; LANES]; M]) -> [f64; M] {
    let mut out = [0.0; M];
    for m in 0..M {
        let a = &acc[m];
        out[m] = ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_sum_equals_exact_integer_sum() {
        // Integers below 2⁵³ add exactly in any order, so the lane order must give the exact sum.
        for n in 0..40 {
            let s = sum_lanes(n, |i| [i as f64, (i * i) as f64]);
            let exact0 = (n * n.saturating_sub(1) / 2) as f64;
            let exact1: f64 = (0..n).map(|i| (i * i) as f64).sum();
            assert_eq!(s, [exact0, exact1], "n = {n}");
        }
    }

    #[test]
    fn gathered_sum_equals_the_lane_sum_bit_for_bit() {
        // Same terms, same order: the two must agree exactly, with a non-associative sum.
        let values: Vec<f64> = (0..100).map(|i| 1.0 / (1.0 + i as f64).sqrt()).collect();
        for n in 0..40 {
            let list: Vec<u32> = (0..n).map(|i| (i * 7 % 100) as u32).collect();
            struct Cube<'a>(&'a [f64]);
            impl PairLanes<1, 1> for Cube<'_> {
                fn gather(&self, b: usize) -> [f64; 1] {
                    [self.0[b]]
                }
                fn term(&self, g: &[f64; 1]) -> [f64; 1] {
                    [g[0].powi(3)]
                }
            }
            let lane = sum_lanes(n, |i| [values[list[i] as usize].powi(3)]);
            let gathered = gather_sum(&list, &Cube(&values));
            assert_eq!(lane[0].to_bits(), gathered[0].to_bits(), "n = {n}");
        }
    }
}
