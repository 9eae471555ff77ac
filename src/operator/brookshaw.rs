//! Brookshaw (1985) / Cleary & Monaghan (1999), isotropic K = k I (SPEC §3.1):
//! du_a/dt = Σ_b m_b/(ρ_a ρ_b) · 2 k̄_ab (T_a − T_b) F̄_ab / r.
//! Every pair coefficient is ≤ 0 (F ≤ 0): heat flows from hot to cold pair by pair.

use super::{parallel, serial, Context, Form, Pair, Rates};
use crate::lanes::sum_lanes;
use multiversion::multiversion;

/// c_ab in du_a/dt = Σ_b c_ab (T_a − T_b); c_ab ≤ 0.
#[inline(always)]
pub(crate) fn coefficient<F: Form>(form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
    let set = ctx.set;
    let (k, mean) = ctx
        .conductivity
        .scalar
        .as_ref()
        .expect("checked: isotropic");
    let kbar = mean.of(k[a], k[b]);
    let fbar = 0.5 * (form.dw(pair.r, set.h[a]) + form.dw(pair.r, set.h[b]));
    set.mass[b] / (set.rho[a] * set.rho[b]) * 2.0 * kbar * fbar / pair.r
}

/// Reference path.
pub(crate) fn reference<F: Form>(form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
    let mut mag = vec![0.0; t.len()];
    serial(&mut out.du_dt, |a| {
        let mut s = 0.0;
        for &b in ctx.neighbours.of(a) {
            let b = b as usize;
            let term = coefficient(form, ctx, a, b, &Pair::new(ctx.set, a, b)) * (t[a] - t[b]);
            s += term;
            mag[a] += term.abs();
        }
        s
    });
    out.magnitude = mag;
}

/// Fast path.
pub(crate) fn fast<F: Form>(form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
    parallel(&mut out.du_dt, |start, o| chunk(form, ctx, t, start, o));
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn chunk<F: Form>(form: F, ctx: &Context, t: &[f64], start: usize, out: &mut [f64]) {
    for (i, o) in out.iter_mut().enumerate() {
        let a = start + i;
        let nb = ctx.neighbours.of(a);
        let [s] = sum_lanes(nb.len(), |j| {
            let b = nb[j] as usize;
            [coefficient(form, ctx, a, b, &Pair::new(ctx.set, a, b)) * (t[a] - t[b])]
        });
        *o = s;
    }
}
