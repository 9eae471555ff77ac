//! Smoothing kernels W(r, h) = C_ν / h^ν · f(q), q = r / h.
//!
//! Every kernel gives its shape f, f', f'' in two forms:
//! - the **reference** form ([`Kernel::f`], [`Kernel::df`], [`Kernel::d2f`]): the piecewise
//!   formula as written in docs/theory.md §2, one `q` at a time, with branches;
//! - the **fast** form ([`Kernel::f_fast`], …): branch-free (selects and `max` only), so that a
//!   loop over a fixed-size lane array of `q` values compiles to SIMD instructions
//!   (see [`batch`]).
//!
//! The normalisation C_ν is not copied from a table: [`normalisation`] integrates f exactly
//! (Gauss–Legendre on each polynomial piece) so the constants cannot drift from the shape.

pub mod batch;
mod gaussian;
pub mod moments;
pub mod quadrature;
mod spline;
mod wendland;

pub use gaussian::Gaussian;
pub use spline::{M4, M5, M6};
pub use wendland::{WendlandC2, WendlandC4, WendlandC6};

use std::fmt;
use std::str::FromStr;

/// A kernel shape f(q) with compact support q < R.
///
/// Implementors are zero-sized types; the operators are generic over them so the fast paths
/// inline the shape into their neighbour loops.
pub trait Kernel: Copy + Default + Send + Sync + 'static {
    /// The name used in scene files.
    const NAME: KernelName;
    /// Support radius R in units of h.
    const RADIUS: f64;
    /// Interior break points of the piecewise definition (for exact quadrature).
    const BREAKS: &'static [f64];
    /// Reference f(q).
    fn f(q: f64) -> f64;
    /// Reference f'(q).
    fn df(q: f64) -> f64;
    /// Reference f''(q).
    fn d2f(q: f64) -> f64;
    /// Branch-free f(q), for SIMD lanes.
    fn f_fast(q: f64) -> f64;
    /// Branch-free f'(q), for SIMD lanes.
    fn df_fast(q: f64) -> f64;
    /// Branch-free f''(q), for SIMD lanes.
    fn d2f_fast(q: f64) -> f64;
}

/// Truncated power base: max(x, 0), written as a select so that it vectorises.
#[inline(always)]
pub(crate) fn pos(x: f64) -> f64 {
    if x > 0.0 {
        x
    } else {
        0.0
    }
}

/// The kernels a scene can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KernelName {
    /// Cubic B-spline (R = 2).
    M4,
    /// Quartic B-spline (R = 2.5).
    M5,
    /// Quintic B-spline (R = 3).
    M6,
    /// Wendland C2, 3D form in every dimension (R = 2).
    WendlandC2,
    /// Wendland C4 (R = 2).
    WendlandC4,
    /// Wendland C6 (R = 2).
    WendlandC6,
    /// Gaussian exp(−q²) truncated at q = 3 and renormalised.
    Gaussian,
}

impl KernelName {
    /// Every kernel, for registries and tests that iterate over all of them.
    pub const ALL: [KernelName; 7] = [
        KernelName::M4,
        KernelName::M5,
        KernelName::M6,
        KernelName::WendlandC2,
        KernelName::WendlandC4,
        KernelName::WendlandC6,
        KernelName::Gaussian,
    ];

    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            KernelName::M4 => "m4",
            KernelName::M5 => "m5",
            KernelName::M6 => "m6",
            KernelName::WendlandC2 => "wendland_c2",
            KernelName::WendlandC4 => "wendland_c4",
            KernelName::WendlandC6 => "wendland_c6",
            KernelName::Gaussian => "gaussian",
        }
    }

    /// Support radius R.
    pub fn radius(self) -> f64 {
        with_kernel!(self, K => K::RADIUS)
    }

    /// C_ν for `dim` ∈ {1, 2, 3}.
    pub fn normalisation(self, dim: usize) -> f64 {
        with_kernel!(self, K => normalisation::<K>(dim))
    }
}

impl fmt::Display for KernelName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for KernelName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        KernelName::ALL
            .iter()
            .copied()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<_> = KernelName::ALL.iter().map(|k| k.as_str()).collect();
                format!("unknown kernel `{s}`; expected one of {}", names.join(", "))
            })
    }
}

/// Runs `$body` with the type alias `$K` bound to the kernel type named by `$name`.
///
/// This is the one place where a run-time kernel name becomes a compile-time type.
#[macro_export]
macro_rules! with_kernel {
    ($name:expr, $K:ident => $body:expr) => {{
        use $crate::kernel::KernelName as __KN;
        match $name {
            __KN::M4 => {
                type $K = $crate::kernel::M4;
                $body
            }
            __KN::M5 => {
                type $K = $crate::kernel::M5;
                $body
            }
            __KN::M6 => {
                type $K = $crate::kernel::M6;
                $body
            }
            __KN::WendlandC2 => {
                type $K = $crate::kernel::WendlandC2;
                $body
            }
            __KN::WendlandC4 => {
                type $K = $crate::kernel::WendlandC4;
                $body
            }
            __KN::WendlandC6 => {
                type $K = $crate::kernel::WendlandC6;
                $body
            }
            __KN::Gaussian => {
                type $K = $crate::kernel::Gaussian;
                $body
            }
        }
    }};
}
pub use with_kernel;

/// Surface area of the unit sphere in ν dimensions: 2, 2π, 4π.
pub fn unit_sphere_area(dim: usize) -> f64 {
    match dim {
        1 => 2.0,
        2 => 2.0 * std::f64::consts::PI,
        3 => 4.0 * std::f64::consts::PI,
        _ => panic!("dimension must be 1, 2 or 3, got {dim}"),
    }
}

/// ∫₀^R g(q) dq for a function that is smooth on each piece of kernel `K`, exact to round-off
/// for polynomials of degree ≤ 31 on each piece.
pub fn integrate_pieces<K: Kernel>(g: impl Fn(f64) -> f64) -> f64 {
    let mut edges = vec![0.0];
    edges.extend_from_slice(K::BREAKS);
    edges.push(K::RADIUS);
    // Four sub-intervals per piece: exact for the polynomials, and ~1e-16 for the Gaussian.
    let mut total = 0.0;
    for w in edges.windows(2) {
        for s in 0..4 {
            let a = w[0] + (w[1] - w[0]) * s as f64 / 4.0;
            let b = w[0] + (w[1] - w[0]) * (s + 1) as f64 / 4.0;
            total += quadrature::gauss_legendre(a, b, &g);
        }
    }
    total
}

/// C_ν = 1 / (S_ν ∫₀^R f(q) q^(ν−1) dq), so that ∫ W dV = 1.
pub fn normalisation<K: Kernel>(dim: usize) -> f64 {
    let s = unit_sphere_area(dim);
    1.0 / (s * integrate_pieces::<K>(|q| K::f(q) * q.powi(dim as i32 - 1)))
}

/// A kernel with its normalisation for one dimension: evaluates W, ∂W/∂r, ∂²W/∂r², ∂W/∂h.
///
/// `Copy` and two words large, so it is passed by value into the neighbour loops.
#[derive(Clone, Copy, Debug)]
pub struct Normalised<K: Kernel> {
    /// C_ν for this dimension.
    pub c_nu: f64,
    /// ν as an integer.
    pub dim: usize,
    _k: std::marker::PhantomData<K>,
}

impl<K: Kernel> Normalised<K> {
    /// The kernel `K` in `dim` dimensions.
    pub fn new(dim: usize) -> Self {
        Normalised {
            c_nu: normalisation::<K>(dim),
            dim,
            _k: std::marker::PhantomData,
        }
    }

    /// C_ν / h^ν.
    #[inline(always)]
    pub fn scale(&self, h: f64) -> f64 {
        let mut s = self.c_nu;
        for _ in 0..self.dim {
            s /= h;
        }
        s
    }

    /// W(r, h), reference form.
    pub fn w(&self, r: f64, h: f64) -> f64 {
        self.scale(h) * K::f(r / h)
    }

    /// F = ∂W/∂r, reference form.
    pub fn dw(&self, r: f64, h: f64) -> f64 {
        self.scale(h) / h * K::df(r / h)
    }

    /// W'' = ∂²W/∂r², reference form.
    pub fn d2w(&self, r: f64, h: f64) -> f64 {
        self.scale(h) / (h * h) * K::d2f(r / h)
    }

    /// ∂W/∂h = −C_ν / h^(ν+1) (ν f + q f'), reference form.
    pub fn dw_dh(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        -self.scale(h) / h * (self.dim as f64 * K::f(q) + q * K::df(q))
    }

    /// W(r, h), fast form.
    #[inline(always)]
    pub fn w_fast(&self, r: f64, h: f64) -> f64 {
        self.scale(h) * K::f_fast(r / h)
    }

    /// F = ∂W/∂r, fast form.
    #[inline(always)]
    pub fn dw_fast(&self, r: f64, h: f64) -> f64 {
        self.scale(h) / h * K::df_fast(r / h)
    }

    /// W'' = ∂²W/∂r², fast form.
    #[inline(always)]
    pub fn d2w_fast(&self, r: f64, h: f64) -> f64 {
        self.scale(h) / (h * h) * K::d2f_fast(r / h)
    }

    /// C_ν / h^(ν+1): F = this × f′(r/h). The fast paths keep it per particle so a pair's F
    /// costs no division and no power of h.
    #[inline(always)]
    pub fn dw_scale(&self, h: f64) -> f64 {
        self.scale(h) / h
    }

    /// F = ∂W/∂r, fast form, from a particle's 1/h and [`Self::dw_scale`].
    #[inline(always)]
    pub fn dw_from(&self, r: f64, inv_h: f64, dw_scale: f64) -> f64 {
        dw_scale * K::df_fast(r * inv_h)
    }

    /// W'' = ∂²W/∂r², fast form, from 1/h and C_ν/h^(ν+2).
    #[inline(always)]
    pub fn d2w_from(&self, r: f64, inv_h: f64, d2w_scale: f64) -> f64 {
        d2w_scale * K::d2f_fast(r * inv_h)
    }

    /// ∂W/∂h, fast form.
    #[inline(always)]
    pub fn dw_dh_fast(&self, r: f64, h: f64) -> f64 {
        let q = r / h;
        -self.scale(h) / h * (self.dim as f64 * K::f_fast(q) + q * K::df_fast(q))
    }

    /// (W, ∂W/∂h) at any r for one h: [`Self::w_fast`] and [`Self::dw_dh_fast`] to the bit,
    /// with the factors of h alone formed once. The density solve sums both over every
    /// candidate at each trial h; formed per candidate, C_ν/h^ν's ν divisions were most of
    /// the sum and kept it from vectorising.
    #[inline(always)]
    pub fn w_and_dw_dh_fast(&self, h: f64) -> impl Fn(f64) -> (f64, f64) + Copy {
        let scale = self.scale(h);
        let dh_scale = -scale / h;
        let nu = self.dim as f64;
        move |r| {
            let q = r / h;
            let f = K::f_fast(q);
            (scale * f, dh_scale * (nu * f + q * K::df_fast(q)))
        }
    }
}
