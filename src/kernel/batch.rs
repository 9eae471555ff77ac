//! Batch evaluation of a kernel shape over many q values.
//!
//! The reference is a plain loop over [`Kernel::f`] and friends. The fast path maps the
//! branch-free forms over the slice, compiled for AVX-512, AVX2 and the baseline and picked at
//! run time ([`crate::simd`]), so the loop becomes SIMD code without `-C target-cpu` (which would
//! vectorise the reference too). No multiply-add is fused (Rust never contracts `a * b + c`), so
//! each lane computes exactly what the scalar fast form computes.

use super::Kernel;
use crate::simd::simd_versions;

/// Values of f, f', f'' at a batch of q.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShapeValues {
    /// f(q).
    pub f: Vec<f64>,
    /// f'(q).
    pub df: Vec<f64>,
    /// f''(q).
    pub d2f: Vec<f64>,
}

impl ShapeValues {
    /// Zeroed storage for `n` values.
    pub fn zeros(n: usize) -> Self {
        ShapeValues {
            f: vec![0.0; n],
            df: vec![0.0; n],
            d2f: vec![0.0; n],
        }
    }
}

/// Reference path: one q at a time through the branching reference forms.
pub fn eval_reference<K: Kernel>(q: &[f64], out: &mut ShapeValues) {
    for (i, &qi) in q.iter().enumerate() {
        out.f[i] = K::f(qi);
        out.df[i] = K::df(qi);
        out.d2f[i] = K::d2f(qi);
    }
}

/// Fast path: the branch-free forms, vectorised.
pub fn eval_fast<K: Kernel>(q: &[f64], out: &mut ShapeValues) {
    assert!(out.f.len() >= q.len() && out.df.len() >= q.len() && out.d2f.len() >= q.len());
    eval_fast_lanes::<K>(q, &mut out.f, &mut out.df, &mut out.d2f);
}

simd_versions! {
    fn eval_fast_lanes<K: Kernel>(q: &[f64], f: &mut [f64], df: &mut [f64], d2f: &mut [f64]) {
        let (f, df, d2f) = (&mut f[..q.len()], &mut df[..q.len()], &mut d2f[..q.len()]);
        for i in 0..q.len() {
            f[i] = K::f_fast(q[i]);
            df[i] = K::df_fast(q[i]);
            d2f[i] = K::d2f_fast(q[i]);
        }
    }
}
