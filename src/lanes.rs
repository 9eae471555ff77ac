//! Sums over neighbour lists in SIMD lanes.
//!
//! A floating-point reduction is never vectorised by the compiler on its own (that would
//! reorder the additions). Here the order is chosen explicitly: term i goes to lane i mod
//! [`LANES`], the lanes are added in a fixed tree at the end and the tail is added last. The
//! straight-line body over one chunk of lanes is what the SLP vectoriser turns into vector
//! instructions inside a [`multiversion`](multiversion::multiversion) function. The order
//! depends only on the list, never on the thread count, so results are deterministic.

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
    let mut out = [0.0; M];
    for m in 0..M {
        let a = &acc[m];
        out[m] = ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]));
    }
    for i in chunks * LANES..n {
        let t = term(i);
        for m in 0..M {
            out[m] += t[m];
        }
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
}
