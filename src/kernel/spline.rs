//! Schoenberg B-splines M4, M5, M6 (Monaghan 1985; Price 2012 §2), as sums of truncated powers.

use super::{pos, Kernel, KernelName};

/// Cubic B-spline: f = ¼[(2 − q)₊³ − 4(1 − q)₊³].
#[derive(Clone, Copy, Debug, Default)]
pub struct M4;

impl Kernel for M4 {
    const NAME: KernelName = KernelName::M4;
    const RADIUS: f64 = 2.0;
    const BREAKS: &'static [f64] = &[1.0];

    fn f(q: f64) -> f64 {
        if q < 1.0 {
            1.0 - 1.5 * q * q + 0.75 * q * q * q
        } else if q < 2.0 {
            0.25 * (2.0 - q).powi(3)
        } else {
            0.0
        }
    }
    fn df(q: f64) -> f64 {
        if q < 1.0 {
            -3.0 * q + 2.25 * q * q
        } else if q < 2.0 {
            -0.75 * (2.0 - q).powi(2)
        } else {
            0.0
        }
    }
    fn d2f(q: f64) -> f64 {
        if q < 1.0 {
            -3.0 + 4.5 * q
        } else if q < 2.0 {
            1.5 * (2.0 - q)
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn f_fast(q: f64) -> f64 {
        let (a, b) = (pos(2.0 - q), pos(1.0 - q));
        0.25 * (a * a * a) - b * b * b
    }
    #[inline(always)]
    fn df_fast(q: f64) -> f64 {
        let (a, b) = (pos(2.0 - q), pos(1.0 - q));
        -0.75 * (a * a) + 3.0 * (b * b)
    }
    #[inline(always)]
    fn d2f_fast(q: f64) -> f64 {
        let (a, b) = (pos(2.0 - q), pos(1.0 - q));
        1.5 * a - 6.0 * b
    }
}

/// Quartic B-spline: f = (5/2 − q)₊⁴ − 5(3/2 − q)₊⁴ + 10(1/2 − q)₊⁴.
#[derive(Clone, Copy, Debug, Default)]
pub struct M5;

impl Kernel for M5 {
    const NAME: KernelName = KernelName::M5;
    const RADIUS: f64 = 2.5;
    const BREAKS: &'static [f64] = &[0.5, 1.5];

    fn f(q: f64) -> f64 {
        let mut s = 0.0;
        if q < 2.5 {
            s += (2.5 - q).powi(4);
        }
        if q < 1.5 {
            s -= 5.0 * (1.5 - q).powi(4);
        }
        if q < 0.5 {
            s += 10.0 * (0.5 - q).powi(4);
        }
        s
    }
    fn df(q: f64) -> f64 {
        let mut s = 0.0;
        if q < 2.5 {
            s -= 4.0 * (2.5 - q).powi(3);
        }
        if q < 1.5 {
            s += 20.0 * (1.5 - q).powi(3);
        }
        if q < 0.5 {
            s -= 40.0 * (0.5 - q).powi(3);
        }
        s
    }
    fn d2f(q: f64) -> f64 {
        let mut s = 0.0;
        if q < 2.5 {
            s += 12.0 * (2.5 - q).powi(2);
        }
        if q < 1.5 {
            s -= 60.0 * (1.5 - q).powi(2);
        }
        if q < 0.5 {
            s += 120.0 * (0.5 - q).powi(2);
        }
        s
    }
    #[inline(always)]
    fn f_fast(q: f64) -> f64 {
        let (a, b, c) = (pos(2.5 - q), pos(1.5 - q), pos(0.5 - q));
        let (a2, b2, c2) = (a * a, b * b, c * c);
        a2 * a2 - 5.0 * (b2 * b2) + 10.0 * (c2 * c2)
    }
    #[inline(always)]
    fn df_fast(q: f64) -> f64 {
        let (a, b, c) = (pos(2.5 - q), pos(1.5 - q), pos(0.5 - q));
        -4.0 * (a * a * a) + 20.0 * (b * b * b) - 40.0 * (c * c * c)
    }
    #[inline(always)]
    fn d2f_fast(q: f64) -> f64 {
        let (a, b, c) = (pos(2.5 - q), pos(1.5 - q), pos(0.5 - q));
        12.0 * (a * a) - 60.0 * (b * b) + 120.0 * (c * c)
    }
}

/// Quintic B-spline: f = (3 − q)₊⁵ − 6(2 − q)₊⁵ + 15(1 − q)₊⁵.
#[derive(Clone, Copy, Debug, Default)]
pub struct M6;

impl Kernel for M6 {
    const NAME: KernelName = KernelName::M6;
    const RADIUS: f64 = 3.0;
    const BREAKS: &'static [f64] = &[1.0, 2.0];

    fn f(q: f64) -> f64 {
        let mut s = 0.0;
        if q < 3.0 {
            s += (3.0 - q).powi(5);
        }
        if q < 2.0 {
            s -= 6.0 * (2.0 - q).powi(5);
        }
        if q < 1.0 {
            s += 15.0 * (1.0 - q).powi(5);
        }
        s
    }
    fn df(q: f64) -> f64 {
        let mut s = 0.0;
        if q < 3.0 {
            s -= 5.0 * (3.0 - q).powi(4);
        }
        if q < 2.0 {
            s += 30.0 * (2.0 - q).powi(4);
        }
        if q < 1.0 {
            s -= 75.0 * (1.0 - q).powi(4);
        }
        s
    }
    fn d2f(q: f64) -> f64 {
        let mut s = 0.0;
        if q < 3.0 {
            s += 20.0 * (3.0 - q).powi(3);
        }
        if q < 2.0 {
            s -= 120.0 * (2.0 - q).powi(3);
        }
        if q < 1.0 {
            s += 300.0 * (1.0 - q).powi(3);
        }
        s
    }
    #[inline(always)]
    fn f_fast(q: f64) -> f64 {
        let (a, b, c) = (pos(3.0 - q), pos(2.0 - q), pos(1.0 - q));
        let (a2, b2, c2) = (a * a, b * b, c * c);
        a2 * a2 * a - 6.0 * (b2 * b2 * b) + 15.0 * (c2 * c2 * c)
    }
    #[inline(always)]
    fn df_fast(q: f64) -> f64 {
        let (a, b, c) = (pos(3.0 - q), pos(2.0 - q), pos(1.0 - q));
        let (a2, b2, c2) = (a * a, b * b, c * c);
        -5.0 * (a2 * a2) + 30.0 * (b2 * b2) - 75.0 * (c2 * c2)
    }
    #[inline(always)]
    fn d2f_fast(q: f64) -> f64 {
        let (a, b, c) = (pos(3.0 - q), pos(2.0 - q), pos(1.0 - q));
        20.0 * (a * a * a) - 120.0 * (b * b * b) + 300.0 * (c * c * c)
    }
}
