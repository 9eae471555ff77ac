//! The reference loop shared by the operators that are a sum of pair coefficients,
//! du_a/dt = Σ_b c_ab (T_a − T_b) (Brookshaw, Español–Revenga): serial, one pair at a time.
//! Their fast paths (in each operator's file) evaluate the same coefficient on gathered lanes.

use super::{serial, Context, Form, Pair, Rates};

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
