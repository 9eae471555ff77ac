//! Two first derivatives (docs/theory.md §3.4), the paper's recommended method:
//! 1. G_a = 1/(Ω_a ρ_a) Σ_b m_b (T_b − T_a) ∇_a W_ab(h_a);
//! 2. Q_a = K_a G_a;
//! 3. du_a/dt = Σ_b m_b [Q_a·∇_a W_ab(h_a)/(Ω_a ρ_a²) + Q_b·∇_a W_ab(h_b)/(Ω_b ρ_b²)].
//!
//! Steps 1 and 3 are negative adjoints in ⟨f, g⟩ = Σ V f g, so Σ m T du/dt = −Σ V G·K·G ≤ 0.
//! (The poster writes ∇_b W_ab in the second term; it must be ∇_a W_ab(h_b), docs/theory.md §9.)

use super::tables::{pair_slot, PairSide};
use super::{parallel, serial, Context, FastForm, Form, KernelTables, Pair, Rates};
use crate::conductivity::apply;
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_position, gather_sum, pack, Packed, PairLanes};
use crate::simd::simd_versions;

/// Pair term of the gradient: m_b (T_b − T_a) ∇_a W_ab(h_a) before the 1/(Ω_a ρ_a) factor,
/// with `diff` = T_b − T_a given (1 gives the gradient matrix's entries exactly).
#[inline(always)]
pub(crate) fn gradient_term<F: Form>(
    form: F,
    ctx: &Context,
    a: usize,
    b: usize,
    diff: f64,
) -> [f64; 3] {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    gradient_numbers(&pair, set.mass[b], diff, form.dw(pair.r, set.h[a]))
}

/// Pair numbers of the gradient: m_b (T_b − T_a) F_a r̂, the one definition both paths and
/// the assembly evaluate.
#[inline(always)]
fn gradient_numbers(pair: &Pair, m_b: f64, diff: f64, f_a: f64) -> [f64; 3] {
    let c = m_b * diff * f_a;
    [c * pair.rhat[0], c * pair.rhat[1], c * pair.rhat[2]]
}

/// Pair term of the divergence: m_b [Q_a·∇_a W_ab(h_a)/(Ω_a ρ_a²) + Q_b·∇_a W_ab(h_b)/(Ω_b ρ_b²)]
/// as its two halves, with the two fluxes given. Their sum is particle a's share of the pair
/// flux (the monotone limiter's F_ab / m_a); unit vectors give the divergence matrix's
/// entries exactly (the dot product with a unit axis is exact).
#[inline(always)]
pub(crate) fn divergence_term<F: Form>(
    form: F,
    ctx: &Context,
    qa: &[f64; 3],
    qb: &[f64; 3],
    a: usize,
    b: usize,
) -> [f64; 2] {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    divergence_numbers(
        &pair,
        qa,
        qb,
        form.dw(pair.r, set.h[a]),
        form.dw(pair.r, set.h[b]),
        [
            1.0 / (set.omega[a] * set.rho[a] * set.rho[a]),
            1.0 / (set.omega[b] * set.rho[b] * set.rho[b]),
        ],
        set.mass[b],
    )
}

/// Pair numbers of the divergence: its two halves from the pair's numbers (`inv` = 1/(Ω ρ²)
/// of each side, which the fast lanes gather from a table of them: one number in place of
/// Ω and ρ, and no division), the one definition both paths and the assembly evaluate.
#[inline(always)]
fn divergence_numbers(
    pair: &Pair,
    qa: &[f64; 3],
    qb: &[f64; 3],
    f_a: f64,
    f_b: f64,
    inv: [f64; 2],
    m_b: f64,
) -> [f64; 2] {
    let dot = |v: &[f64; 3]| v[0] * pair.rhat[0] + v[1] * pair.rhat[1] + v[2] * pair.rhat[2];
    let ta = dot(qa) * f_a * inv[0];
    let tb = dot(qb) * f_b * inv[1];
    [m_b * ta, m_b * tb]
}

/// The pair's factors that do not depend on the field, for the cached operator
/// ([`super::cached`]): the gradient's weight m_b F_a/(Ω_a ρ_a) (of (T_b − T_a) r̂), the
/// divergence's weight of Q_b, m_b F_b/(Ω_b ρ_b²), and of Q_a, m_b F_a/(Ω_a ρ_a²) (each of
/// Q·r̂). The same factors as [`gradient_numbers`] (times 1/(Ω_a ρ_a)) and
/// [`divergence_numbers`].
#[inline(always)]
pub(crate) fn geometry_numbers<F: Form>(
    form: F,
    set: &crate::particles::ParticleSet,
    pair: &Pair,
    a: usize,
    b: usize,
) -> (f64, f64, f64) {
    let m_b = set.mass[b];
    let f_a = form.dw(pair.r, set.h[a]);
    let f_b = form.dw(pair.r, set.h[b]);
    let (oa, ra) = (set.omega[a], set.rho[a]);
    let (ob, rb) = (set.omega[b], set.rho[b]);
    (
        m_b * f_a / (oa * ra),
        m_b * f_b / (ob * rb * rb),
        m_b * f_a / (oa * ra * ra),
    )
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
    gradient_reference(form, ctx, t, &mut out.gradient, &mut grad_abs);
    for a in 0..n {
        out.flux[a] = apply(&ctx.conductivity.tensor()[a], out.gradient[a]);
    }
    let q = &out.flux;
    // Round-off of Q_a is bounded by ε ‖K_a‖ Σ|gradient terms|; carry it into the scale.
    let q_abs: Vec<f64> = (0..n)
        .map(|a| {
            let kn: f64 = ctx.conductivity.tensor()[a].0.iter().map(|x| x.abs()).sum();
            q[a].iter().map(|x| x.abs()).sum::<f64>() + kn * grad_abs[a]
        })
        .collect();
    let mut mag = vec![0.0; n];
    serial(&mut out.du_dt, |a| {
        let mut s = 0.0;
        for &b in ctx.neighbours.of(a) {
            let b = b as usize;
            let [ta, tb] = divergence_term(form, ctx, &q[a], &q[b], a, b);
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

/// The reference gradient pass: G into `out`, and Σ_b |gradient terms|/(Ω_a ρ_a) (the scale
/// of its round-off) into `grad_abs`.
pub(crate) fn gradient_reference<F: Form>(
    form: F,
    ctx: &Context,
    t: &[f64],
    out: &mut [[f64; 3]],
    grad_abs: &mut [f64],
) {
    let set = ctx.set;
    serial(out, |a| {
        let mut g = [0.0; 3];
        for &b in ctx.neighbours.of(a) {
            let b = b as usize;
            let term = gradient_term(form, ctx, a, b, t[b] - t[a]);
            for k in 0..3 {
                g[k] += term[k];
                grad_abs[a] += term[k].abs();
            }
        }
        let s = 1.0 / (set.omega[a] * set.rho[a]);
        grad_abs[a] *= s;
        [g[0] * s, g[1] * s, g[2] * s]
    });
}

/// The fast gradient pass alone: G into `out`.
pub(crate) fn gradient_fast<K: Kernel>(
    form: FastForm<K>,
    ctx: &Context,
    t: &[f64],
    tables: &mut KernelTables,
    out: &mut [[f64; 3]],
) {
    tables.fill(&form.0, &ctx.set.h);
    let mut records = std::mem::take(&mut tables.gradient_records);
    if !t.is_empty() {
        pack(
            &GradientLanes::of(form.0, ctx, tables, t, 0),
            t.len(),
            &mut records,
        );
    }
    let tab = &*tables;
    parallel(out, |start, o| {
        gradient_chunk(form.0, ctx, tab, &records, t, start, o)
    });
    tables.gradient_records = records;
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
    gradient_fast(form, ctx, t, &mut tables, &mut out.gradient);
    tables.fill_divergence(ctx.set);
    let g = &out.gradient;
    parallel(&mut out.flux, |start, o| {
        for (i, qa) in o.iter_mut().enumerate() {
            *qa = apply(&ctx.conductivity.tensor()[start + i], g[start + i]);
        }
    });
    // The divergence pass's records, for 2FD's rate and the monotone limiter's keep pass.
    let mut records = std::mem::take(&mut tables.records);
    if n > 0 {
        let source = DivergenceLanes::of(form.0, ctx, &tables, &out.flux, 0);
        pack(&source, n, &mut records);
    }
    tables.records = records;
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

impl<'a, K: Kernel> GradientLanes<'a, K> {
    /// Particle a's gradient pairs.
    #[inline(always)]
    fn of(
        kern: Normalised<K>,
        ctx: &'a Context<'a>,
        tab: &KernelTables,
        t: &'a [f64],
        a: usize,
    ) -> Self {
        GradientLanes {
            kern,
            ctx,
            t,
            xa: ctx.set.position(a),
            inv_ha: tab.inv_h[a],
            scale_a: tab.dw_scale[a],
            ta: t[a],
        }
    }
}

/// The gathered slots of neighbour b for the gradient pass, after its position in 0–2; a
/// record of 8 ([`Packed`]: the last three unused).
mod gradient_slot {
    pub const MASS: usize = 3;
    pub const T: usize = 4;
    pub const COUNT: usize = 8;
}

impl<K: Kernel> PairLanes<{ gradient_slot::COUNT }, 3> for GradientLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; gradient_slot::COUNT] {
        let set = self.ctx.set;
        let mut g = gather_position(set, b);
        g[gradient_slot::MASS] = at(&set.mass, b);
        g[gradient_slot::T] = at(self.t, b);
        g
    }

    #[inline(always)]
    fn term(&self, g: &[f64; gradient_slot::COUNT]) -> [f64; 3] {
        let pair = Pair::from_lanes(&self.ctx.set.domain, &self.xa, g);
        let f_a = self.kern.dw_from(pair.r, self.inv_ha, self.scale_a);
        let diff = g[gradient_slot::T] - self.ta;
        gradient_numbers(&pair, g[gradient_slot::MASS], diff, f_a)
    }
}

/// Particle a's side of its divergence pairs, and where the neighbours' numbers are.
pub(crate) struct DivergenceLanes<'a, K: Kernel> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    tab: &'a KernelTables,
    q: &'a [[f64; 3]],
    side: PairSide,
    qa: [f64; 3],
    inv_a: f64,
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
            side: PairSide::of(set, tab, a),
            qa: q[a],
            inv_a: tab.inv_omega_rho2[a],
        }
    }
}

/// The gathered slots of neighbour b for the divergence pass: its position, kernel factors
/// and mass ([`pair_slot`]), then 1/(Ω_b ρ_b²) (a [`Packed`] record of 8, one slot unused),
/// then Q_b.
mod divergence_slot {
    pub use super::pair_slot::*;
    pub const INV: usize = NEXT;
    pub const Q: usize = 8;
    pub const COUNT: usize = Q + 3;
}

impl<K: Kernel> PairLanes<{ divergence_slot::COUNT }, 2> for DivergenceLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; divergence_slot::COUNT] {
        use divergence_slot::*;
        let set = self.ctx.set;
        let mut g = PairSide::gather(set, self.tab, b);
        g[MASS] = at(&set.mass, b);
        g[INV] = at(&self.tab.inv_omega_rho2, b);
        g[Q..Q + 3].copy_from_slice(&at(self.q, b));
        g
    }

    #[inline(always)]
    fn term(&self, g: &[f64; divergence_slot::COUNT]) -> [f64; 2] {
        use divergence_slot::*;
        let (pair, f_a, f_b) = self.side.pair_and_f(&self.kern, &self.ctx.set.domain, g);
        let qb = [g[Q], g[Q + 1], g[Q + 2]];
        let inv = [self.inv_a, g[INV]];
        divergence_numbers(&pair, &self.qa, &qb, f_a, f_b, inv, g[MASS])
    }
}

simd_versions! {
    fn gradient_chunk<K: Kernel>(
        kern: Normalised<K>,
        ctx: &Context,
        tab: &KernelTables,
        records: &[[f64; 8]],
        t: &[f64],
        start: usize,
        out: &mut [[f64; 3]],
    ) {
        let set = ctx.set;
        for (i, o) in out.iter_mut().enumerate() {
            let a = start + i;
            let pair = GradientLanes::of(kern, ctx, tab, t, a);
            let g = gather_sum(ctx.neighbours.of(a), &Packed { pair, records });
            let s = 1.0 / (set.omega[a] * set.rho[a]);
            *o = [g[0] * s, g[1] * s, g[2] * s];
        }
    }
}

simd_versions! {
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
            let pair = DivergenceLanes::of(kern, ctx, tab, q, a);
            let records = &tab.records;
            let [sa, sb] = gather_sum(ctx.neighbours.of(a), &Packed { pair, records });
            *o = sa + sb;
        }
    }
}
