//! Two first derivatives (SPEC §3.4), the paper's recommended method:
//! 1. G_a = 1/(Ω_a ρ_a) Σ_b m_b (T_b − T_a) ∇_a W_ab(h_a);
//! 2. Q_a = K_a G_a;
//! 3. du_a/dt = Σ_b m_b [Q_a·∇_a W_ab(h_a)/(Ω_a ρ_a²) + Q_b·∇_a W_ab(h_b)/(Ω_b ρ_b²)].
//!
//! Steps 1 and 3 are negative adjoints in ⟨f, g⟩ = Σ V f g, so Σ m T du/dt = −Σ V G·K·G ≤ 0.
//! (The poster writes ∇_b W_ab in the second term; it must be ∇_a W_ab(h_b), SPEC §9.)

use super::{parallel, serial, Context, Form, Pair, Rates};
use crate::conductivity::apply;
use crate::lanes::sum_lanes;
use multiversion::multiversion;

/// m_b (T_b − T_a) ∇_a W_ab(h_a), before the 1/(Ω_a ρ_a) factor.
#[inline(always)]
fn gradient_term<F: Form>(form: F, ctx: &Context, t: &[f64], a: usize, b: usize) -> [f64; 3] {
    gradient_term_with(form, ctx, a, b, t[b] - t[a])
}

/// [`gradient_term`] with T_b − T_a given (1 gives the gradient matrix's entries exactly).
#[inline(always)]
pub(crate) fn gradient_term_with<F: Form>(
    form: F,
    ctx: &Context,
    a: usize,
    b: usize,
    diff: f64,
) -> [f64; 3] {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    let c = set.mass[b] * diff * form.dw(pair.r, set.h[a]);
    [c * pair.rhat[0], c * pair.rhat[1], c * pair.rhat[2]]
}

/// m_b [Q_a·∇_a W_ab(h_a)/(Ω_a ρ_a²) + Q_b·∇_a W_ab(h_b)/(Ω_b ρ_b²)], as its two halves.
#[inline(always)]
fn divergence_term<F: Form>(
    form: F,
    ctx: &Context,
    q: &[[f64; 3]],
    a: usize,
    b: usize,
) -> [f64; 2] {
    divergence_pair(form, ctx, &q[a], &q[b], a, b)
}

/// [`divergence_term`] with the two fluxes given: unit vectors give the divergence matrix's
/// entries exactly (the dot product with a unit axis is exact).
#[inline(always)]
pub(crate) fn divergence_pair<F: Form>(
    form: F,
    ctx: &Context,
    qa: &[f64; 3],
    qb: &[f64; 3],
    a: usize,
    b: usize,
) -> [f64; 2] {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    let dot = |v: &[f64; 3]| v[0] * pair.rhat[0] + v[1] * pair.rhat[1] + v[2] * pair.rhat[2];
    let ta = dot(qa) * form.dw(pair.r, set.h[a]) / (set.omega[a] * set.rho[a] * set.rho[a]);
    let tb = dot(qb) * form.dw(pair.r, set.h[b]) / (set.omega[b] * set.rho[b] * set.rho[b]);
    [set.mass[b] * ta, set.mass[b] * tb]
}

fn resize(out: &mut Rates, n: usize) {
    out.gradient.resize(n, [0.0; 3]);
    out.flux.resize(n, [0.0; 3]);
}

/// Reference path.
pub(crate) fn reference<F: Form>(form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
    let set = ctx.set;
    let n = t.len();
    resize(out, n);
    let mut grad_abs = vec![0.0; n];
    serial(&mut out.gradient, |a| {
        let mut g = [0.0; 3];
        for &b in ctx.neighbours.of(a) {
            let term = gradient_term(form, ctx, t, a, b as usize);
            for k in 0..3 {
                g[k] += term[k];
                grad_abs[a] += term[k].abs();
            }
        }
        let s = 1.0 / (set.omega[a] * set.rho[a]);
        grad_abs[a] *= s;
        [g[0] * s, g[1] * s, g[2] * s]
    });
    for a in 0..n {
        out.flux[a] = apply(&ctx.conductivity.tensor[a], out.gradient[a]);
    }
    let q = &out.flux;
    // Round-off of Q_a is bounded by ε ‖K_a‖ Σ|gradient terms|; carry it into the scale.
    let q_abs: Vec<f64> = (0..n)
        .map(|a| {
            let kn: f64 = ctx.conductivity.tensor[a].iter().map(|x| x.abs()).sum();
            q[a].iter().map(|x| x.abs()).sum::<f64>() + kn * grad_abs[a]
        })
        .collect();
    let mut mag = vec![0.0; n];
    serial(&mut out.du_dt, |a| {
        let mut s = 0.0;
        for &b in ctx.neighbours.of(a) {
            let b = b as usize;
            let [ta, tb] = divergence_term(form, ctx, q, a, b);
            s += ta + tb;
            let pair = Pair::new(set, a, b);
            mag[a] += set.mass[b]
                * (q_abs[a] * form.dw(pair.r, set.h[a]).abs()
                    / (set.omega[a] * set.rho[a] * set.rho[a])
                    + q_abs[b] * form.dw(pair.r, set.h[b]).abs()
                        / (set.omega[b] * set.rho[b] * set.rho[b]));
        }
        s
    });
    out.magnitude = mag;
}

/// Fast path.
pub(crate) fn fast<F: Form>(form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
    let n = t.len();
    resize(out, n);
    parallel(&mut out.gradient, |start, o| {
        gradient_chunk(form, ctx, t, start, o)
    });
    let g = &out.gradient;
    parallel(&mut out.flux, |start, o| {
        for (i, qa) in o.iter_mut().enumerate() {
            *qa = apply(&ctx.conductivity.tensor[start + i], g[start + i]);
        }
    });
    let q = &out.flux;
    parallel(&mut out.du_dt, |start, o| {
        divergence_chunk(form, ctx, q, start, o)
    });
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn gradient_chunk<F: Form>(form: F, ctx: &Context, t: &[f64], start: usize, out: &mut [[f64; 3]]) {
    let set = ctx.set;
    for (i, o) in out.iter_mut().enumerate() {
        let a = start + i;
        let nb = ctx.neighbours.of(a);
        let g = sum_lanes(nb.len(), |j| gradient_term(form, ctx, t, a, nb[j] as usize));
        let s = 1.0 / (set.omega[a] * set.rho[a]);
        *o = [g[0] * s, g[1] * s, g[2] * s];
    }
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn divergence_chunk<F: Form>(
    form: F,
    ctx: &Context,
    q: &[[f64; 3]],
    start: usize,
    out: &mut [f64],
) {
    for (i, o) in out.iter_mut().enumerate() {
        let a = start + i;
        let nb = ctx.neighbours.of(a);
        let [sa, sb] = sum_lanes(nb.len(), |j| {
            divergence_term(form, ctx, q, a, nb[j] as usize)
        });
        *o = sa + sb;
    }
}
