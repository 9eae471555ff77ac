//! Wendland (1995) C2, C4, C6 functions, the 3D forms used in every dimension (Dehnen & Aly
//! 2012), written in q = r/h with support R = 2, i.e. t = 1 − q/2.
//! Derivatives were derived by hand and are checked against finite differences in the tests.

use super::{pos, Kernel, KernelName};

/// Wendland C2: f = t⁴(2q + 1).
#[derive(Clone, Copy, Debug, Default)]
pub struct WendlandC2;

/// Wendland C4: f = t⁶(35/12 q² + 3q + 1).
#[derive(Clone, Copy, Debug, Default)]
pub struct WendlandC4;

/// Wendland C6: f = t⁸(4q³ + 25/4 q² + 4q + 1).
#[derive(Clone, Copy, Debug, Default)]
pub struct WendlandC6;

// Each shape is written once, over t = (1 − q/2)₊: the reference calls it behind a branch on
// q < 2, the fast form uses the select in `pos` alone.
#[inline(always)]
fn c2(q: f64, t: f64) -> [f64; 3] {
    let t2 = t * t;
    [
        t2 * t2 * (2.0 * q + 1.0),
        -5.0 * q * (t2 * t),
        5.0 * t2 * (2.0 * q - 1.0),
    ]
}
#[inline(always)]
fn c4(q: f64, t: f64) -> [f64; 3] {
    let t2 = t * t;
    let t4 = t2 * t2;
    [
        t4 * t2 * ((35.0 / 12.0 * q + 3.0) * q + 1.0),
        -(14.0 / 3.0) * q * (1.0 + 2.5 * q) * (t4 * t),
        -(14.0 / 3.0) * t4 * (1.0 + 2.0 * q - 8.75 * q * q),
    ]
}
#[inline(always)]
fn c6(q: f64, t: f64) -> [f64; 3] {
    let t2 = t * t;
    let t4 = t2 * t2;
    let t6 = t4 * t2;
    [
        t6 * t2 * (((4.0 * q + 6.25) * q + 4.0) * q + 1.0),
        -5.5 * q * ((4.0 * q + 3.5) * q + 1.0) * (t6 * t),
        -5.5 * t6 * (((-20.0 * q - 3.75) * q + 3.0) * q + 1.0),
    ]
}

macro_rules! wendland {
    ($ty:ident, $name:ident, $shape:ident) => {
        impl Kernel for $ty {
            const NAME: KernelName = KernelName::$name;
            const RADIUS: f64 = 2.0;
            const BREAKS: &'static [f64] = &[];
            fn f(q: f64) -> f64 {
                if q < 2.0 {
                    $shape(q, 1.0 - 0.5 * q)[0]
                } else {
                    0.0
                }
            }
            fn df(q: f64) -> f64 {
                if q < 2.0 {
                    $shape(q, 1.0 - 0.5 * q)[1]
                } else {
                    0.0
                }
            }
            fn d2f(q: f64) -> f64 {
                if q < 2.0 {
                    $shape(q, 1.0 - 0.5 * q)[2]
                } else {
                    0.0
                }
            }
            #[inline(always)]
            fn f_fast(q: f64) -> f64 {
                $shape(q, pos(1.0 - 0.5 * q))[0]
            }
            #[inline(always)]
            fn df_fast(q: f64) -> f64 {
                $shape(q, pos(1.0 - 0.5 * q))[1]
            }
            #[inline(always)]
            fn d2f_fast(q: f64) -> f64 {
                $shape(q, pos(1.0 - 0.5 * q))[2]
            }
        }
    };
}

wendland!(WendlandC2, WendlandC2, c2);
wendland!(WendlandC4, WendlandC4, c4);
wendland!(WendlandC6, WendlandC6, c6);
