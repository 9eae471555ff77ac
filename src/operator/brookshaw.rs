//! Brookshaw (1985) / Cleary & Monaghan (1999), isotropic K = k I (docs/theory.md §3.1):
//! du_a/dt = Σ_b m_b/(ρ_a ρ_b) · 2 k̄_ab (T_a − T_b) F̄_ab / r.
//! Every pair coefficient is ≤ 0 (F ≤ 0): heat flows from hot to cold pair by pair.

use super::tables::{pair_slot, PairSide};
use super::{parallel, sum_pairs_reference, Context, FastForm, Form, KernelTables, Pair, Rates};
use crate::conductivity::Mean;
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_sum, pack, Packed, PairLanes};
use crate::simd::simd_versions;

/// Pair numbers: c_ab from the pair's numbers (its weight m_b/(ρ_a ρ_b), F_a, F_b = ∂W/∂r at
/// h_a, h_b), the one definition that the reference, the fast lanes and the matrix assembly
/// all evaluate. The reference and the assembly form the weight as m_b/(ρ_a ρ_b), the fast
/// lanes as (m_b/ρ_b)(1/ρ_a) from a gathered volume and a's 1/ρ_a (one gather in place of two
/// and no division: 2D 1e5, 5.3 → 4.5 ms), which differ in the last bit.
#[inline(always)]
fn coefficient_numbers(weight: f64, kbar: f64, f_a: f64, f_b: f64, r: f64) -> f64 {
    let fbar = 0.5 * (f_a + f_b);
    weight * 2.0 * kbar * fbar / r
}

/// Pair term: c_ab in du_a/dt = Σ_b c_ab (T_a − T_b), read from particles a and b; c_ab ≤ 0.
#[inline(always)]
pub(crate) fn coefficient_term<F: Form>(
    form: F,
    ctx: &Context,
    a: usize,
    b: usize,
    pair: &Pair,
) -> f64 {
    let set = ctx.set;
    let (k, mean) = ctx.conductivity.scalar().expect("checked: isotropic");
    coefficient_numbers(
        set.mass[b] / (set.rho[a] * set.rho[b]),
        mean.of(k[a], k[b]),
        form.dw(pair.r, set.h[a]),
        form.dw(pair.r, set.h[b]),
        pair.r,
    )
}

/// Reference path: serial, one pair at a time.
pub(crate) fn reference<F: Form>(form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
    sum_pairs_reference(ctx, &mut out.du_dt, &mut out.magnitude, |a, b| {
        coefficient_term(form, ctx, a, b, &Pair::new(ctx.set, a, b)) * (t[a] - t[b])
    });
}

/// The pair mean as a type, so the lanes carry no branch on it.
trait MeanRule: Copy + Send + Sync {
    /// Whether the mean reads k_b (a lane then gathers it).
    const READS_KB: bool = true;
    fn of(ka: f64, kb: f64) -> f64;
}

#[derive(Clone, Copy)]
struct Arithmetic;
#[derive(Clone, Copy)]
struct Harmonic;
/// The arithmetic mean of a K that is the same at every particle: k_a itself, which is
/// what ½(k_a + k_b) gives for k_b = k_a bit for bit (k + k and the halving are exact), so
/// the lanes need not gather k_b.
#[derive(Clone, Copy)]
struct UniformArithmetic;

impl MeanRule for UniformArithmetic {
    const READS_KB: bool = false;
    #[inline(always)]
    fn of(ka: f64, _: f64) -> f64 {
        ka
    }
}

impl MeanRule for Arithmetic {
    #[inline(always)]
    fn of(ka: f64, kb: f64) -> f64 {
        Mean::Arithmetic.of(ka, kb)
    }
}

impl MeanRule for Harmonic {
    #[inline(always)]
    fn of(ka: f64, kb: f64) -> f64 {
        Mean::Harmonic.of(ka, kb)
    }
}

/// Fast path: rayon over particle chunks; per chunk of neighbours, gather then SIMD lanes.
pub(crate) fn fast<K: Kernel>(form: FastForm<K>, ctx: &Context, t: &[f64], out: &mut Rates) {
    let (k, mean) = ctx.conductivity.scalar().expect("checked: isotropic");
    let mut tables = std::mem::take(&mut out.tables);
    tables.fill(&form.0, &ctx.set.h);
    tables.fill_volume(ctx.set);
    match mean {
        // ½(k + k) overflows for k above f64::MAX/2, where the general mean gives ∞.
        Mean::Arithmetic
            if ctx.conductivity.is_uniform()
                && k.first().is_none_or(|k| k.abs() <= f64::MAX / 2.0) =>
        {
            rate(
                form.0,
                UniformArithmetic,
                ctx,
                k,
                &mut tables,
                t,
                &mut out.du_dt,
            )
        }
        Mean::Arithmetic => rate(form.0, Arithmetic, ctx, k, &mut tables, t, &mut out.du_dt),
        Mean::Harmonic => rate(form.0, Harmonic, ctx, k, &mut tables, t, &mut out.du_dt),
    }
    out.tables = tables;
}

/// The fast rate for one pair mean: the neighbours' records packed, then the rows.
fn rate<K: Kernel, M: MeanRule>(
    kern: Normalised<K>,
    mean: M,
    ctx: &Context,
    k: &[f64],
    tables: &mut KernelTables,
    t: &[f64],
    du_dt: &mut [f64],
) {
    let mut records = std::mem::take(&mut tables.records);
    if !t.is_empty() {
        let source = RateLanes::of(kern, mean, ctx, k, tables, t, 0);
        pack(&source, t.len(), &mut records);
    }
    let tab = &*tables;
    parallel(du_dt, |s, o| {
        rate_chunk(kern, mean, ctx, k, tab, &records, t, s, o)
    });
    tables.records = records;
}

/// Particle a's side of its pairs, and where the neighbours' numbers are.
struct RateLanes<'a, K: Kernel, M: MeanRule> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    k: &'a [f64],
    tab: &'a KernelTables,
    t: &'a [f64],
    side: PairSide,
    ka: f64,
    ta: f64,
    inv_rho_a: f64,
    _mean: M,
}

impl<'a, K: Kernel, M: MeanRule> RateLanes<'a, K, M> {
    /// Particle a's lanes.
    #[inline(always)]
    fn of(
        kern: Normalised<K>,
        mean: M,
        ctx: &'a Context<'a>,
        k: &'a [f64],
        tab: &'a KernelTables,
        t: &'a [f64],
        a: usize,
    ) -> Self {
        RateLanes {
            kern,
            ctx,
            k,
            tab,
            t,
            side: PairSide::of(ctx.set, tab, a),
            ka: k[a],
            ta: t[a],
            inv_rho_a: 1.0 / ctx.set.rho[a],
            _mean: mean,
        }
    }
}

/// The gathered slots of neighbour b: its position and kernel factors ([`pair_slot`]), its
/// volume m_b/ρ_b in the mass slot, then k_b and T_b.
mod slot {
    pub use super::pair_slot::*;
    pub const VOLUME: usize = MASS;
    pub const K: usize = NEXT;
    pub const T: usize = NEXT + 1;
    pub const COUNT: usize = NEXT + 2;
}

impl<K: Kernel, M: MeanRule> PairLanes<{ slot::COUNT }, 1> for RateLanes<'_, K, M> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; slot::COUNT] {
        let mut g = PairSide::gather(self.ctx.set, self.tab, b);
        g[slot::VOLUME] = at(&self.tab.volume, b);
        if M::READS_KB {
            g[slot::K] = at(self.k, b);
        }
        g[slot::T] = at(self.t, b);
        g
    }

    #[inline(always)]
    fn term(&self, g: &[f64; slot::COUNT]) -> [f64; 1] {
        let (pair, f_a, f_b) = self.side.pair_and_f(&self.kern, &self.ctx.set.domain, g);
        let c = coefficient_numbers(
            g[slot::VOLUME] * self.inv_rho_a,
            M::of(self.ka, g[slot::K]),
            f_a,
            f_b,
            pair.r,
        );
        [c * (self.ta - g[slot::T])]
    }
}

simd_versions! {
    #[allow(clippy::too_many_arguments)]
    fn rate_chunk<K: Kernel, M: MeanRule>(
        kern: Normalised<K>,
        mean: M,
        ctx: &Context,
        k: &[f64],
        tab: &KernelTables,
        records: &[[f64; 8]],
        t: &[f64],
        start: usize,
        out: &mut [f64],
    ) {
        for (i, o) in out.iter_mut().enumerate() {
            let pair = RateLanes::of(kern, mean, ctx, k, tab, t, start + i);
            let [s] = gather_sum(ctx.neighbours.of(start + i), &Packed { pair, records });
            *o = s;
        }
    }
}
