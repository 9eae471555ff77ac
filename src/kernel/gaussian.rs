//! Gaussian exp(−q²) truncated at q = 3. It does not vanish at the cut
//! (W(3)/W(0) = e⁻⁹ ≈ 1.2e-4), so its invariants hold only to ~1e-3 (docs/theory.md §2).

use super::{Kernel, KernelName};

/// Truncated Gaussian, renormalised on q < 3 by [`super::normalisation`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Gaussian;

impl Kernel for Gaussian {
    const NAME: KernelName = KernelName::Gaussian;
    const RADIUS: f64 = 3.0;
    const BREAKS: &'static [f64] = &[1.0, 2.0];

    fn f(q: f64) -> f64 {
        if q < 3.0 {
            (-q * q).exp()
        } else {
            0.0
        }
    }
    fn df(q: f64) -> f64 {
        if q < 3.0 {
            -2.0 * q * (-q * q).exp()
        } else {
            0.0
        }
    }
    fn d2f(q: f64) -> f64 {
        if q < 3.0 {
            (4.0 * q * q - 2.0) * (-q * q).exp()
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn f_fast(q: f64) -> f64 {
        inside(q, exp_neg(q * q))
    }
    #[inline(always)]
    fn df_fast(q: f64) -> f64 {
        inside(q, -2.0 * q * exp_neg(q * q))
    }
    #[inline(always)]
    fn d2f_fast(q: f64) -> f64 {
        inside(q, (4.0 * q * q - 2.0) * exp_neg(q * q))
    }
}

#[inline(always)]
fn inside(q: f64, v: f64) -> f64 {
    if q < 3.0 {
        v
    } else {
        0.0
    }
}

/// e^(−x) for x ≥ 0, branch-free so that it vectorises; relative error ≤ 2 ulp on [0, 9].
///
/// Cody–Waite reduction −x = n ln2 + r with |r| ≤ ln2/2, a degree-13 Taylor polynomial for e^r
/// (truncation r¹⁴/14! < 1e-17), and 2ⁿ built from its exponent bits. Arguments past 700 are
/// clamped (the result there is below 1e-304 and is used only outside the kernel's support).
#[inline(always)]
pub(crate) fn exp_neg(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 · 2⁵², rounds to the nearest integer
    let y = -(if x < 700.0 { x } else { 700.0 });
    let n_shifted = y * std::f64::consts::LOG2_E + SHIFT;
    let n = n_shifted - SHIFT;
    let r = (y - n * LN2_HI) - n * LN2_LO;
    // Horner from the highest term; the loop has a constant trip count and is unrolled.
    let mut p = INV_FACTORIAL[13];
    for k in (0..13).rev() {
        p = p * r + INV_FACTORIAL[k];
    }
    // n ∈ [−1010, 0]: the low bits of n_shifted hold n + 2⁵¹ (two's complement of the offset).
    let bits = (n_shifted.to_bits() as i64 - SHIFT.to_bits() as i64 + 1023) as u64;
    p * f64::from_bits(bits << 52)
}

/// 1/k! for k = 0..=13.
const INV_FACTORIAL: [f64; 14] = {
    let mut t = [1.0; 14];
    let mut k = 1;
    while k < 14 {
        t[k] = t[k - 1] / k as f64;
        k += 1;
    }
    t
};
