//! The loops shared by the operators that are a sum of pair coefficients,
//! du_a/dt = Σ_b c_ab (T_a − T_b) (Brookshaw, Español–Revenga): one serial reference loop and
//! one lane loop, generic over the coefficient so it is inlined into the SIMD lanes.

use super::{parallel, serial, Context, Form, Pair, Rates};
use crate::lanes::sum_lanes;
use multiversion::multiversion;

/// An operator given by its pair coefficient c_ab.
pub(crate) trait PairCoefficient: Copy + Send + Sync {
    /// c_ab in du_a/dt = Σ_b c_ab (T_a − T_b).
    fn coefficient<F: Form>(self, form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64;
}

/// Reference path: serial, one pair at a time; also Σ_b |term_ab| per particle.
pub(crate) fn reference<C: PairCoefficient, F: Form>(
    op: C,
    form: F,
    ctx: &Context,
    t: &[f64],
    out: &mut Rates,
) {
    let mut mag = vec![0.0; t.len()];
    serial(&mut out.du_dt, |a| {
        let mut s = 0.0;
        for &b in ctx.neighbours.of(a) {
            let b = b as usize;
            let term = op.coefficient(form, ctx, a, b, &Pair::new(ctx.set, a, b)) * (t[a] - t[b]);
            s += term;
            mag[a] += term.abs();
        }
        s
    });
    out.magnitude = mag;
}

/// Fast path: rayon over particle chunks, SIMD lanes over neighbours.
pub(crate) fn fast<C: PairCoefficient, F: Form>(
    op: C,
    form: F,
    ctx: &Context,
    t: &[f64],
    out: &mut Rates,
) {
    parallel(&mut out.du_dt, |start, o| chunk(op, form, ctx, t, start, o));
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn chunk<C: PairCoefficient, F: Form>(
    op: C,
    form: F,
    ctx: &Context,
    t: &[f64],
    start: usize,
    out: &mut [f64],
) {
    for (i, o) in out.iter_mut().enumerate() {
        let a = start + i;
        let nb = ctx.neighbours.of(a);
        let [s] = sum_lanes(nb.len(), |j| {
            let b = nb[j] as usize;
            [op.coefficient(form, ctx, a, b, &Pair::new(ctx.set, a, b)) * (t[a] - t[b])]
        });
        *o = s;
    }
}
