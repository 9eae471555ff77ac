//! Neighbour records to lanes: `lanes[g][l] = records[chunk[l]][g]`, the step between
//! gathering [`LANES`] neighbours' numbers and computing their terms in vector registers.
//!
//! Where an operator packs each particle's first 8 numbers into one record of 8 f64 (one cache
//! line, [`super::Packed`]), a chunk of neighbours is 8 records, transposed with 8 vector
//! loads, 24 shuffles and 8 stores on AVX-512. Left to itself, the compiler built each lane
//! vector from 8 scalar loads with a broadcast and a masked blend each: on Brookshaw's
//! `rate_chunk` (2D, 1e5, one thread) the broadcasts alone were 31% of its samples, and the
//! rate took 2.2× as long (`BENCHMARKS.md` §13).
//!
//! Only the AVX-512 version transposes ([`in_use`]). Under AVX2 (four 4 × 4 blocks of 256-bit
//! loads, unpacks and lane permutes) and SSE2 (2 × 2 blocks) the transposition measured slower
//! than setting each number into its lane from the particle arrays, which those versions keep
//! (2D 1e5, 2FD: AVX2 29–98 ms against 27–54 ms, SSE2 43 ms against 27–35 ms). The lanes get
//! the same bits either way.

use super::LANES;
use crate::simd::{selected, SimdVersion};

/// Whether the selected SIMD version transposes records in vector registers: AVX-512 only
/// (see the module's notes), so that under the others [`super::Packed`] gathers from the
/// particle arrays and [`super::pack`] packs nothing.
#[inline(always)]
pub(crate) fn in_use() -> bool {
    #[cfg(target_arch = "x86_64")]
    match selected() {
        SimdVersion::Avx512 => return std::arch::is_x86_feature_detected!("avx512f"),
        SimdVersion::Avx2 | SimdVersion::Portable => {}
    }
    let _ = selected;
    false
}

/// `out[g][l] = records[chunk[l]][g]` in the selected SIMD version's vector instructions, or
/// None where it has none ([`in_use`]) or no records were packed. An index out of range reads
/// the last record (the lists are built in range; as with [`super::at`], a broken list gives
/// wrong numbers here, not a panic, and the reference path panics).
#[inline(always)]
pub(crate) fn records_to_lanes(
    records: &[[f64; 8]],
    chunk: &[u32; LANES],
) -> Option<[[f64; LANES]; 8]> {
    let last = records.len().checked_sub(1)?;
    let rows: [&[f64; 8]; LANES] = std::array::from_fn(|l| &records[(chunk[l] as usize).min(last)]);
    let mut out = [[0.0; LANES]; 8];
    #[cfg(target_arch = "x86_64")]
    if selected() == SimdVersion::Avx512 && x86::avx512(&rows, &mut out) {
        return Some(out);
    }
    let _ = (rows, &mut out);
    None
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use std::arch::x86_64::*;

    /// An 8 × 8 block, `cols[g][l] = rows[l][g]`, in AVX-512 F (8 loads, three rounds of 8
    /// shuffles, 8 stores), where this CPU has it; false, with `cols` untouched, where not.
    #[inline(always)]
    pub(super) fn avx512(rows: &[&[f64; 8]; 8], cols: &mut [[f64; 8]; 8]) -> bool {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            return false;
        }
        // SAFETY: this CPU has AVX-512 F (checked just above, which also checks that the
        // operating system saves its registers), the only feature `block512` needs.
        unsafe { block512(rows, cols) };
        true
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn block512(rows: &[&[f64; 8]; 8], cols: &mut [[f64; 8]; 8]) {
        // SAFETY: every pointer comes from a reference to 8 f64, so each 64-byte unaligned
        // load (`loadu`) reads, and each store writes, memory that the reference owns.
        let ld = |l: usize| unsafe { _mm512_loadu_pd(rows[l].as_ptr()) };
        // Round 1, within 128-bit blocks: [x0 y0 | x2 y2 | x4 y4 | x6 y6] and the odd slots.
        let (r0, r1, r2, r3) = (ld(0), ld(1), ld(2), ld(3));
        let (r4, r5, r6, r7) = (ld(4), ld(5), ld(6), ld(7));
        let a0 = _mm512_unpacklo_pd(r0, r1);
        let a1 = _mm512_unpackhi_pd(r0, r1);
        let a2 = _mm512_unpacklo_pd(r2, r3);
        let a3 = _mm512_unpackhi_pd(r2, r3);
        let a4 = _mm512_unpacklo_pd(r4, r5);
        let a5 = _mm512_unpackhi_pd(r4, r5);
        let a6 = _mm512_unpacklo_pd(r6, r7);
        let a7 = _mm512_unpackhi_pd(r6, r7);
        // Rounds 2 and 3 move 128-bit blocks: `even` takes blocks 0 and 2 of each source,
        // `odd` blocks 1 and 3.
        let even = |x, y| _mm512_shuffle_f64x2::<0b10_00_10_00>(x, y);
        let odd = |x, y| _mm512_shuffle_f64x2::<0b11_01_11_01>(x, y);
        // Slots (0, 4), (1, 5), (2, 6), (3, 7) of lanes 0–3, then of lanes 4–7.
        let (b0, b1, b2, b3) = (even(a0, a2), even(a1, a3), odd(a0, a2), odd(a1, a3));
        let (b4, b5, b6, b7) = (even(a4, a6), even(a5, a7), odd(a4, a6), odd(a5, a7));
        let out = [
            even(b0, b4),
            even(b1, b5),
            even(b2, b6),
            even(b3, b7),
            odd(b0, b4),
            odd(b1, b5),
            odd(b2, b6),
            odd(b3, b7),
        ];
        for (c, v) in cols.iter_mut().zip(out) {
            // SAFETY: as the loads: `c` is a reference to 8 f64.
            unsafe { _mm512_storeu_pd(c.as_mut_ptr(), v) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::{available, force};

    #[test]
    fn every_version_transposes_like_the_plain_loop() {
        // The forms only move numbers: each must put record b's slot g at lane l of slot g,
        // for records of distinct numbers (their own coordinates), so any misplaced slot
        // shows; an index out of range reads the last record.
        let r: Vec<[f64; 8]> = (0..10)
            .map(|b| std::array::from_fn(|g| (100 * b + g) as f64 + 0.5))
            .collect();
        let chunk = [3, 1, 99, 0, 5, 7, 6, 3];
        let mut expected = [[0.0; LANES]; 8];
        for (l, &b) in chunk.iter().enumerate() {
            for g in 0..8 {
                expected[g][l] = r[(b as usize).min(9)][g];
            }
        }
        for v in available() {
            force(Some(v)).unwrap();
            let lanes = records_to_lanes(&r, &chunk);
            assert_eq!(lanes.is_some(), in_use(), "{v}");
            assert_eq!(in_use(), v == SimdVersion::Avx512, "{v}");
            if let Some(lanes) = lanes {
                assert_eq!(lanes, expected, "{v}");
            }
        }
        force(None).unwrap();
        assert_eq!(records_to_lanes(&[], &chunk), None);
    }
}
