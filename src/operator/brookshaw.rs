//! Brookshaw (1985) / Cleary & Monaghan (1999), isotropic K = k I (SPEC §3.1):
//! du_a/dt = Σ_b m_b/(ρ_a ρ_b) · 2 k̄_ab (T_a − T_b) F̄_ab / r.
//! Every pair coefficient is ≤ 0 (F ≤ 0): heat flows from hot to cold pair by pair.

use super::pairwise::PairCoefficient;
use super::{parallel, Context, FastForm, Form, KernelTables, Pair, Rates};
use crate::conductivity::Mean;
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_sum, PairLanes};
use multiversion::multiversion;

/// c_ab from the pair's numbers (F_a, F_b = ∂W/∂r at h_a, h_b): the one definition that the
/// reference, the fast lanes and the matrix assembly all evaluate.
#[inline(always)]
fn pair_coefficient(
    m_b: f64,
    rho_a: f64,
    rho_b: f64,
    kbar: f64,
    f_a: f64,
    f_b: f64,
    r: f64,
) -> f64 {
    let fbar = 0.5 * (f_a + f_b);
    m_b / (rho_a * rho_b) * 2.0 * kbar * fbar / r
}

/// c_ab in du_a/dt = Σ_b c_ab (T_a − T_b); c_ab ≤ 0.
#[inline(always)]
pub(crate) fn coefficient<F: Form>(form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
    let set = ctx.set;
    let (k, mean) = ctx
        .conductivity
        .scalar
        .as_ref()
        .expect("checked: isotropic");
    pair_coefficient(
        set.mass[b],
        set.rho[a],
        set.rho[b],
        mean.of(k[a], k[b]),
        form.dw(pair.r, set.h[a]),
        form.dw(pair.r, set.h[b]),
        pair.r,
    )
}

/// The operator as a [`PairCoefficient`], for the shared reference loop in [`super::pairwise`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Brookshaw;

impl PairCoefficient for Brookshaw {
    #[inline(always)]
    fn coefficient<F: Form>(self, form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
        coefficient(form, ctx, a, b, pair)
    }
}

/// The pair mean as a type, so the lanes carry no branch on it.
trait MeanRule: Copy + Send + Sync {
    fn of(ka: f64, kb: f64) -> f64;
}

#[derive(Clone, Copy)]
struct Arithmetic;
#[derive(Clone, Copy)]
struct Harmonic;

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
    let (k, mean) = ctx
        .conductivity
        .scalar
        .as_ref()
        .expect("checked: isotropic");
    let mut tables = std::mem::take(&mut out.tables);
    tables.fill(&form.0, &ctx.set.h);
    let tab = &tables;
    match mean {
        Mean::Arithmetic => parallel(&mut out.du_dt, |s, o| {
            chunk(form.0, Arithmetic, ctx, k, tab, t, s, o)
        }),
        Mean::Harmonic => parallel(&mut out.du_dt, |s, o| {
            chunk(form.0, Harmonic, ctx, k, tab, t, s, o)
        }),
    }
    out.tables = tables;
}

/// Particle a's side of its pairs, and where the neighbours' numbers are.
struct Lanes<'a, K: Kernel, M: MeanRule> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    k: &'a [f64],
    tab: &'a KernelTables,
    t: &'a [f64],
    xa: [f64; 3],
    inv_ha: f64,
    scale_a: f64,
    rho_a: f64,
    ka: f64,
    ta: f64,
    _mean: M,
}

impl<K: Kernel, M: MeanRule> PairLanes<9, 1> for Lanes<'_, K, M> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; 9] {
        let set = self.ctx.set;
        [
            at(&set.pos[0], b),
            at(&set.pos[1], b),
            at(&set.pos[2], b),
            at(&self.tab.inv_h, b),
            at(&self.tab.dw_scale, b),
            at(&set.mass, b),
            at(&set.rho, b),
            at(self.k, b),
            at(self.t, b),
        ]
    }

    #[inline(always)]
    fn term(&self, g: &[f64; 9]) -> [f64; 1] {
        let pair = Pair::from_lanes(&self.ctx.set.domain, &self.xa, g);
        let f_a = self.kern.dw_from(pair.r, self.inv_ha, self.scale_a);
        let f_b = self.kern.dw_from(pair.r, g[3], g[4]);
        let c = pair_coefficient(
            g[5],
            self.rho_a,
            g[6],
            M::of(self.ka, g[7]),
            f_a,
            f_b,
            pair.r,
        );
        [c * (self.ta - g[8])]
    }
}

#[allow(clippy::too_many_arguments)]
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn chunk<K: Kernel, M: MeanRule>(
    kern: Normalised<K>,
    mean: M,
    ctx: &Context,
    k: &[f64],
    tab: &KernelTables,
    t: &[f64],
    start: usize,
    out: &mut [f64],
) {
    let set = ctx.set;
    for (i, o) in out.iter_mut().enumerate() {
        let a = start + i;
        let lanes = Lanes {
            kern,
            ctx,
            k,
            tab,
            t,
            xa: set.position(a),
            inv_ha: tab.inv_h[a],
            scale_a: tab.dw_scale[a],
            rho_a: set.rho[a],
            ka: k[a],
            ta: t[a],
            _mean: mean,
        };
        let [s] = gather_sum(ctx.neighbours.of(a), &lanes);
        *o = s;
    }
}
