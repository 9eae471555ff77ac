//! Two first derivatives (SPEC §3.4), the paper's recommended method:
//! 1. G_a = 1/(Ω_a ρ_a) Σ_b m_b (T_b − T_a) ∇_a W_ab(h_a);
//! 2. Q_a = K_a G_a;
//! 3. du_a/dt = Σ_b m_b [Q_a·∇_a W_ab(h_a)/(Ω_a ρ_a²) + Q_b·∇_a W_ab(h_b)/(Ω_b ρ_b²)].
//!
//! Steps 1 and 3 are negative adjoints in ⟨f, g⟩ = Σ V f g, so Σ m T du/dt = −Σ V G·K·G ≤ 0.
//! (The poster writes ∇_b W_ab in the second term; it must be ∇_a W_ab(h_b), SPEC §9.)

use super::{parallel, serial, Context, FastForm, Form, KernelTables, Pair, Rates};
use crate::conductivity::apply;
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_sum, PairLanes};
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
    gradient_from(&pair, set.mass[b], diff, form.dw(pair.r, set.h[a]))
}

/// m_b (T_b − T_a) F_a r̂ from the pair's numbers: the one definition both paths and the
/// assembly evaluate.
#[inline(always)]
fn gradient_from(pair: &Pair, m_b: f64, diff: f64, f_a: f64) -> [f64; 3] {
    let c = m_b * diff * f_a;
    [c * pair.rhat[0], c * pair.rhat[1], c * pair.rhat[2]]
}

/// m_b [Q_a·∇_a W_ab(h_a)/(Ω_a ρ_a²) + Q_b·∇_a W_ab(h_b)/(Ω_b ρ_b²)], as its two halves:
/// their sum is particle a's share of the pair flux (the monotone limiter's F_ab / m_a).
#[inline(always)]
pub(crate) fn divergence_term<F: Form>(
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
    divergence_from(
        &pair,
        qa,
        qb,
        form.dw(pair.r, set.h[a]),
        form.dw(pair.r, set.h[b]),
        [set.omega[a], set.rho[a]],
        [set.omega[b], set.rho[b]],
        set.mass[b],
    )
}

/// The two halves of the divergence term from the pair's numbers (`ob` = [Ω, ρ] of each
/// side): the one definition both paths and the assembly evaluate.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn divergence_from(
    pair: &Pair,
    qa: &[f64; 3],
    qb: &[f64; 3],
    f_a: f64,
    f_b: f64,
    oa: [f64; 2],
    ob: [f64; 2],
    m_b: f64,
) -> [f64; 2] {
    let dot = |v: &[f64; 3]| v[0] * pair.rhat[0] + v[1] * pair.rhat[1] + v[2] * pair.rhat[2];
    let ta = dot(qa) * f_a / (oa[0] * oa[1] * oa[1]);
    let tb = dot(qb) * f_b / (ob[0] * ob[1] * ob[1]);
    [m_b * ta, m_b * tb]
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

/// Fast path: rayon over particle chunks; per chunk of neighbours, gather then SIMD lanes,
/// in three passes (gradient, flux, divergence).
pub(crate) fn fast<K: Kernel>(form: FastForm<K>, ctx: &Context, t: &[f64], out: &mut Rates) {
    let tables = gradient_and_flux_fast(form, ctx, t, out);
    let (tab, q) = (&tables, &out.flux);
    parallel(&mut out.du_dt, |start, o| {
        divergence_chunk(form.0, ctx, tab, q, start, o)
    });
    out.tables = tables;
}

/// The fast path's first two passes: G into `out.gradient`, Q = K G into `out.flux`. Returns
/// the filled kernel tables (taken from `out`; give them back when done).
pub(crate) fn gradient_and_flux_fast<K: Kernel>(
    form: FastForm<K>,
    ctx: &Context,
    t: &[f64],
    out: &mut Rates,
) -> KernelTables {
    let n = t.len();
    resize(out, n);
    out.du_dt.resize(n, 0.0);
    let mut tables = std::mem::take(&mut out.tables);
    tables.fill(&form.0, &ctx.set.h);
    let tab = &tables;
    parallel(&mut out.gradient, |start, o| {
        gradient_chunk(form.0, ctx, tab, t, start, o)
    });
    let g = &out.gradient;
    parallel(&mut out.flux, |start, o| {
        for (i, qa) in o.iter_mut().enumerate() {
            *qa = apply(&ctx.conductivity.tensor[start + i], g[start + i]);
        }
    });
    tables
}

/// Particle a's side of its gradient pairs, and where the neighbours' numbers are.
struct GradientLanes<'a, K: Kernel> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    t: &'a [f64],
    xa: [f64; 3],
    inv_ha: f64,
    scale_a: f64,
    ta: f64,
}

impl<K: Kernel> PairLanes<5, 3> for GradientLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; 5] {
        let set = self.ctx.set;
        [
            at(&set.pos[0], b),
            at(&set.pos[1], b),
            at(&set.pos[2], b),
            at(&set.mass, b),
            at(self.t, b),
        ]
    }

    #[inline(always)]
    fn term(&self, g: &[f64; 5]) -> [f64; 3] {
        let pair = Pair::from_lanes(&self.ctx.set.domain, &self.xa, g);
        let f_a = self.kern.dw_from(pair.r, self.inv_ha, self.scale_a);
        gradient_from(&pair, g[3], g[4] - self.ta, f_a)
    }
}

/// Particle a's side of its divergence pairs, and where the neighbours' numbers are.
pub(crate) struct DivergenceLanes<'a, K: Kernel> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    tab: &'a KernelTables,
    q: &'a [[f64; 3]],
    xa: [f64; 3],
    inv_ha: f64,
    scale_a: f64,
    qa: [f64; 3],
    oa: [f64; 2],
}

impl<'a, K: Kernel> DivergenceLanes<'a, K> {
    /// Particle a's divergence pairs over the fluxes `q`.
    #[inline(always)]
    pub(crate) fn of(
        kern: Normalised<K>,
        ctx: &'a Context<'a>,
        tab: &'a KernelTables,
        q: &'a [[f64; 3]],
        a: usize,
    ) -> Self {
        let set = ctx.set;
        DivergenceLanes {
            kern,
            ctx,
            tab,
            q,
            xa: set.position(a),
            inv_ha: tab.inv_h[a],
            scale_a: tab.dw_scale[a],
            qa: q[a],
            oa: [set.omega[a], set.rho[a]],
        }
    }
}

impl<K: Kernel> PairLanes<11, 2> for DivergenceLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; 11] {
        let set = self.ctx.set;
        let qb = at(self.q, b);
        [
            at(&set.pos[0], b),
            at(&set.pos[1], b),
            at(&set.pos[2], b),
            at(&self.tab.inv_h, b),
            at(&self.tab.dw_scale, b),
            at(&set.omega, b),
            at(&set.rho, b),
            at(&set.mass, b),
            qb[0],
            qb[1],
            qb[2],
        ]
    }

    #[inline(always)]
    fn term(&self, g: &[f64; 11]) -> [f64; 2] {
        let pair = Pair::from_lanes(&self.ctx.set.domain, &self.xa, g);
        let f_a = self.kern.dw_from(pair.r, self.inv_ha, self.scale_a);
        let f_b = self.kern.dw_from(pair.r, g[3], g[4]);
        let qb = [g[8], g[9], g[10]];
        divergence_from(&pair, &self.qa, &qb, f_a, f_b, self.oa, [g[5], g[6]], g[7])
    }
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn gradient_chunk<K: Kernel>(
    kern: Normalised<K>,
    ctx: &Context,
    tab: &KernelTables,
    t: &[f64],
    start: usize,
    out: &mut [[f64; 3]],
) {
    let set = ctx.set;
    for (i, o) in out.iter_mut().enumerate() {
        let a = start + i;
        let lanes = GradientLanes {
            kern,
            ctx,
            t,
            xa: set.position(a),
            inv_ha: tab.inv_h[a],
            scale_a: tab.dw_scale[a],
            ta: t[a],
        };
        let g = gather_sum(ctx.neighbours.of(a), &lanes);
        let s = 1.0 / (set.omega[a] * set.rho[a]);
        *o = [g[0] * s, g[1] * s, g[2] * s];
    }
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn divergence_chunk<K: Kernel>(
    kern: Normalised<K>,
    ctx: &Context,
    tab: &KernelTables,
    q: &[[f64; 3]],
    start: usize,
    out: &mut [f64],
) {
    for (i, o) in out.iter_mut().enumerate() {
        let a = start + i;
        let lanes = DivergenceLanes::of(kern, ctx, tab, q, a);
        let [sa, sb] = gather_sum(ctx.neighbours.of(a), &lanes);
        *o = sa + sb;
    }
}
