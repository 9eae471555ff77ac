//! Español & Revenga (2003) anisotropic second derivative (docs/theory.md §3.2):
//! du_a/dt = Σ_b m_b/(ρ_a ρ_b) [(ν+2) r̂·K̄·r̂ − tr K̄] (T_a − T_b) F̄_ab / r, K̄ = (K_a + K_b)/2.
//! For K = kI it is Brookshaw's operator; for strong anisotropy the bracket changes sign for
//! pairs far from the field direction, which conduct from cold to hot.

use super::tables::{pair_slot, PairSide};
use super::{parallel, sum_pairs_reference, Context, FastForm, Form, KernelTables, Pair, Rates};
use crate::conductivity::{quad, trace, Sym3};
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_sum, pack, Packed, PairLanes};
use crate::simd::simd_versions;

/// Pair numbers: c_ab from the pair's numbers (its weight m_b/(ρ_a ρ_b), formed as in
/// Brookshaw's: m_b/(ρ_a ρ_b) by the reference and the assembly, (m_b/ρ_b)(1/ρ_a) by the fast
/// lanes), the one definition both paths and the assembly evaluate.
#[inline(always)]
fn coefficient_numbers(
    nu: f64,
    weight: f64,
    ka: &Sym3,
    kb: &Sym3,
    f_a: f64,
    f_b: f64,
    pair: &Pair,
) -> f64 {
    let mut kbar = Sym3::default();
    for i in 0..6 {
        kbar[i] = 0.5 * (ka[i] + kb[i]);
    }
    let bracket = (nu + 2.0) * quad(&kbar, pair.rhat) - trace(&kbar);
    let fbar = 0.5 * (f_a + f_b);
    weight * bracket * fbar / pair.r
}

/// Pair term: c_ab in du_a/dt = Σ_b c_ab (T_a − T_b), read from particles a and b.
#[inline(always)]
pub(crate) fn coefficient_term<F: Form>(
    form: F,
    ctx: &Context,
    a: usize,
    b: usize,
    pair: &Pair,
) -> f64 {
    let set = ctx.set;
    coefficient_numbers(
        form.dim() as f64,
        set.mass[b] / (set.rho[a] * set.rho[b]),
        &ctx.conductivity.tensor()[a],
        &ctx.conductivity.tensor()[b],
        form.dw(pair.r, set.h[a]),
        form.dw(pair.r, set.h[b]),
        pair,
    )
}

/// Reference path: serial, one pair at a time.
pub(crate) fn reference<F: Form>(form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
    sum_pairs_reference(ctx, &mut out.du_dt, &mut out.magnitude, |a, b| {
        coefficient_term(form, ctx, a, b, &Pair::new(ctx.set, a, b)) * (t[a] - t[b])
    });
}

/// Fast path: rayon over particle chunks; per chunk of neighbours, gather then SIMD lanes.
pub(crate) fn fast<K: Kernel>(form: FastForm<K>, ctx: &Context, t: &[f64], out: &mut Rates) {
    let mut tables = std::mem::take(&mut out.tables);
    tables.fill(&form.0, &ctx.set.h);
    tables.fill_volume(ctx.set);
    let mut records = std::mem::take(&mut tables.records);
    if !t.is_empty() {
        let source = RateLanes::of(form.0, ctx, &tables, t, 0);
        pack(&UniformLanes(source), t.len(), &mut records);
    }
    let tab = &tables;
    parallel(&mut out.du_dt, |s, o| {
        rate_chunk(form.0, ctx, tab, &records, t, s, o)
    });
    tables.records = records;
    out.tables = tables;
}

/// Particle a's side of its pairs, and where the neighbours' numbers are.
struct RateLanes<'a, K: Kernel> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    tab: &'a KernelTables,
    t: &'a [f64],
    nu: f64,
    side: PairSide,
    ka: Sym3,
    ta: f64,
    inv_rho_a: f64,
}

/// The gathered slots of neighbour b: its position and kernel factors ([`pair_slot`]), its
/// volume m_b/ρ_b in the mass slot and T_b (a [`Packed`] record of 8, one slot unused), then
/// K_b's six components when K varies.
mod slot {
    pub use super::pair_slot::*;
    pub const VOLUME: usize = MASS;
    pub const T: usize = NEXT;
    pub const COMMON: usize = 8;
    pub const K: usize = COMMON;
    pub const COUNT: usize = K + 6;
}

impl<'a, K: Kernel> RateLanes<'a, K> {
    /// Particle a's lanes.
    #[inline(always)]
    fn of(
        kern: Normalised<K>,
        ctx: &'a Context<'a>,
        tab: &'a KernelTables,
        t: &'a [f64],
        a: usize,
    ) -> Self {
        RateLanes {
            kern,
            ctx,
            tab,
            t,
            nu: kern.dim as f64,
            side: PairSide::of(ctx.set, tab, a),
            ka: ctx.conductivity.tensor()[a],
            ta: t[a],
            inv_rho_a: 1.0 / ctx.set.rho[a],
        }
    }

    /// Position, 1/h, C_ν/h^(ν+1), m/ρ and T of neighbour b, in the first `G` slots.
    #[inline(always)]
    fn gather_common<const G: usize>(&self, b: usize) -> [f64; G] {
        let mut g = PairSide::gather(self.ctx.set, self.tab, b);
        g[slot::VOLUME] = at(&self.tab.volume, b);
        g[slot::T] = at(self.t, b);
        g
    }

    #[inline(always)]
    fn term_with(&self, g: &[f64], kb: &Sym3) -> [f64; 1] {
        let (pair, f_a, f_b) = self.side.pair_and_f(&self.kern, &self.ctx.set.domain, g);
        let c = coefficient_numbers(
            self.nu,
            g[slot::VOLUME] * self.inv_rho_a,
            &self.ka,
            kb,
            f_a,
            f_b,
            &pair,
        );
        [c * (self.ta - g[slot::T])]
    }
}

impl<K: Kernel> PairLanes<{ slot::COUNT }, 1> for RateLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; slot::COUNT] {
        let mut g = self.gather_common(b);
        let kb = at(self.ctx.conductivity.tensor(), b);
        g[slot::K..slot::K + 6].copy_from_slice(&kb.0);
        g
    }

    #[inline(always)]
    fn term(&self, g: &[f64; slot::COUNT]) -> [f64; 1] {
        let mut kb = Sym3::default();
        kb.0.copy_from_slice(&g[slot::K..slot::K + 6]);
        self.term_with(g, &kb)
    }
}

/// Uniform K: K̄ = (K_a + K_a)/2 = K_a exactly, so K_b is not gathered (same numbers).
struct UniformLanes<'a, K: Kernel>(RateLanes<'a, K>);

impl<K: Kernel> PairLanes<{ slot::COMMON }, 1> for UniformLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; slot::COMMON] {
        self.0.gather_common(b)
    }

    #[inline(always)]
    fn term(&self, g: &[f64; slot::COMMON]) -> [f64; 1] {
        self.0.term_with(g, &self.0.ka)
    }
}

simd_versions! {
    fn rate_chunk<K: Kernel>(
        kern: Normalised<K>,
        ctx: &Context,
        tab: &KernelTables,
        records: &[[f64; 8]],
        t: &[f64],
        start: usize,
        out: &mut [f64],
    ) {
        for (i, o) in out.iter_mut().enumerate() {
            let a = start + i;
            let lanes = RateLanes::of(kern, ctx, tab, t, a);
            let nb = ctx.neighbours.of(a);
            let [s] = if ctx.conductivity.is_uniform() {
                let pair = UniformLanes(lanes);
                gather_sum(nb, &Packed { pair, records })
            } else {
                gather_sum(nb, &Packed { pair: lanes, records })
            };
            *o = s;
        }
    }
}
