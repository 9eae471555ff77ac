//! Direct second derivative with the kernel Hessian (SPEC §3.3), W_ab = W(r_ab, h_a):
//! ρ_a du_a/dt = (Σ_b V_b (K_b − K_a)·∇_a W_ab)·(Σ_b V_b (T_b − T_a) ∇_a W_ab)
//!             + Σ_b V_b (T_b − T_a) K_a : ∇∇W_ab,
//! with K:∇∇W = W'' r̂·K·r̂ + (F/r)(tr K − r̂·K·r̂). Not pairwise antisymmetric (energy is not
//! conserved exactly) and with growing modes even for isotropic K: measured, never assumed stable.

use super::{parallel, serial, Context, Form, Pair, Rates};
use crate::conductivity::{apply, quad, trace};
use crate::lanes::sum_lanes;
use multiversion::multiversion;

/// One pair's contributions: [∇K·∇W (3), (T_b − T_a)∇W (3), (T_b − T_a) K_a:∇∇W], each × V_b.
#[inline(always)]
fn pair_terms<F: Form>(form: F, ctx: &Context, t: &[f64], a: usize, b: usize) -> [f64; 7] {
    pair_terms_with(form, ctx, a, b, t[b] - t[a])
}

/// [`pair_terms`] with the difference T_b − T_a given: with `dt = 1` (exact in every product)
/// the last four are the pair's coefficients, which the matrix assembly reads.
#[inline(always)]
pub(crate) fn pair_terms_with<F: Form>(
    form: F,
    ctx: &Context,
    a: usize,
    b: usize,
    dt: f64,
) -> [f64; 7] {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    let h = set.h[a];
    let f = form.dw(pair.r, h);
    let vb = set.mass[b] / set.rho[b];
    let grad = [pair.rhat[0] * f, pair.rhat[1] * f, pair.rhat[2] * f];
    let ka = &ctx.conductivity.tensor[a];
    let kb = &ctx.conductivity.tensor[b];
    let mut dk = [0.0; 6];
    for i in 0..6 {
        dk[i] = kb[i] - ka[i];
    }
    let gk = apply(&dk, grad);
    let rkr = quad(ka, pair.rhat);
    let hess = form.d2w(pair.r, h) * rkr + f / pair.r * (trace(ka) - rkr);
    [
        vb * gk[0],
        vb * gk[1],
        vb * gk[2],
        vb * dt * grad[0],
        vb * dt * grad[1],
        vb * dt * grad[2],
        vb * dt * hess,
    ]
}

#[inline(always)]
fn combine(s: &[f64; 7], rho: f64) -> f64 {
    (s[0] * s[3] + s[1] * s[4] + s[2] * s[5] + s[6]) / rho
}

/// Reference path.
pub(crate) fn reference<F: Form>(form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
    let mut mag = vec![0.0; t.len()];
    serial(&mut out.du_dt, |a| {
        let mut s = [0.0; 7];
        let mut abs = [0.0; 3]; // Σ|∇K term|, Σ|∇T term|, Σ|Hessian term|
        for &b in ctx.neighbours.of(a) {
            let p = pair_terms(form, ctx, t, a, b as usize);
            for i in 0..7 {
                s[i] += p[i];
            }
            abs[0] += p[0].abs() + p[1].abs() + p[2].abs();
            abs[1] += p[3].abs() + p[4].abs() + p[5].abs();
            abs[2] += p[6].abs();
        }
        mag[a] = (abs[0] * abs[1] + abs[2]) / ctx.set.rho[a];
        combine(&s, ctx.set.rho[a])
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
        let s = sum_lanes(nb.len(), |j| pair_terms(form, ctx, t, a, nb[j] as usize));
        *o = combine(&s, ctx.set.rho[a]);
    }
}
