//! Español & Revenga (2003) anisotropic second derivative (SPEC §3.2):
//! du_a/dt = Σ_b m_b/(ρ_a ρ_b) [(ν+2) r̂·K̄·r̂ − tr K̄] (T_a − T_b) F̄_ab / r, K̄ = (K_a + K_b)/2.
//! For K = kI it is Brookshaw's operator; for strong anisotropy the bracket changes sign for
//! pairs far from the field direction, which conduct from cold to hot.

use super::pairwise::PairCoefficient;
use super::{parallel, Context, FastForm, Form, KernelTables, Pair, Rates};
use crate::conductivity::{quad, trace, Sym3};
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_sum, PairLanes};
use multiversion::multiversion;

/// c_ab from the pair's numbers: the one definition both paths and the assembly evaluate.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_coefficient(
    nu: f64,
    m_b: f64,
    rho_a: f64,
    rho_b: f64,
    ka: &Sym3,
    kb: &Sym3,
    f_a: f64,
    f_b: f64,
    pair: &Pair,
) -> f64 {
    let mut kbar = [0.0; 6];
    for i in 0..6 {
        kbar[i] = 0.5 * (ka[i] + kb[i]);
    }
    let bracket = (nu + 2.0) * quad(&kbar, pair.rhat) - trace(&kbar);
    let fbar = 0.5 * (f_a + f_b);
    m_b / (rho_a * rho_b) * bracket * fbar / pair.r
}

/// c_ab in du_a/dt = Σ_b c_ab (T_a − T_b).
#[inline(always)]
pub(crate) fn coefficient<F: Form>(form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
    let set = ctx.set;
    pair_coefficient(
        form.dim() as f64,
        set.mass[b],
        set.rho[a],
        set.rho[b],
        &ctx.conductivity.tensor[a],
        &ctx.conductivity.tensor[b],
        form.dw(pair.r, set.h[a]),
        form.dw(pair.r, set.h[b]),
        pair,
    )
}

/// The operator as a [`PairCoefficient`], for the shared reference loop in [`super::pairwise`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct EspanolRevenga;

impl PairCoefficient for EspanolRevenga {
    #[inline(always)]
    fn coefficient<F: Form>(self, form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
        coefficient(form, ctx, a, b, pair)
    }
}

/// Fast path: rayon over particle chunks; per chunk of neighbours, gather then SIMD lanes.
pub(crate) fn fast<K: Kernel>(form: FastForm<K>, ctx: &Context, t: &[f64], out: &mut Rates) {
    let mut tables = std::mem::take(&mut out.tables);
    tables.fill(&form.0, &ctx.set.h);
    let tab = &tables;
    parallel(&mut out.du_dt, |s, o| chunk(form.0, ctx, tab, t, s, o));
    out.tables = tables;
}

/// Particle a's side of its pairs, and where the neighbours' numbers are.
struct Lanes<'a, K: Kernel> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    tab: &'a KernelTables,
    t: &'a [f64],
    nu: f64,
    xa: [f64; 3],
    inv_ha: f64,
    scale_a: f64,
    rho_a: f64,
    ka: Sym3,
    ta: f64,
}

impl<K: Kernel> Lanes<'_, K> {
    /// Position, 1/h, C_ν/h^(ν+1), m, ρ and T of neighbour b.
    #[inline(always)]
    fn gather_common(&self, b: usize) -> [f64; 8] {
        let set = self.ctx.set;
        [
            at(&set.pos[0], b),
            at(&set.pos[1], b),
            at(&set.pos[2], b),
            at(&self.tab.inv_h, b),
            at(&self.tab.dw_scale, b),
            at(&set.mass, b),
            at(&set.rho, b),
            at(self.t, b),
        ]
    }

    #[inline(always)]
    fn term_with(&self, g: &[f64], kb: &Sym3) -> [f64; 1] {
        let pair = Pair::from_lanes(&self.ctx.set.domain, &self.xa, g);
        let f_a = self.kern.dw_from(pair.r, self.inv_ha, self.scale_a);
        let f_b = self.kern.dw_from(pair.r, g[3], g[4]);
        let c = pair_coefficient(
            self.nu, g[5], self.rho_a, g[6], &self.ka, kb, f_a, f_b, &pair,
        );
        [c * (self.ta - g[7])]
    }
}

impl<K: Kernel> PairLanes<14, 1> for Lanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; 14] {
        let c = self.gather_common(b);
        let kb = at(&self.ctx.conductivity.tensor, b);
        [
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], kb[0], kb[1], kb[2], kb[3], kb[4],
            kb[5],
        ]
    }

    #[inline(always)]
    fn term(&self, g: &[f64; 14]) -> [f64; 1] {
        self.term_with(g, &[g[8], g[9], g[10], g[11], g[12], g[13]])
    }
}

/// Uniform K: K̄ = (K_a + K_a)/2 = K_a exactly, so K_b is not gathered (same numbers).
struct UniformLanes<'a, K: Kernel>(Lanes<'a, K>);

impl<K: Kernel> PairLanes<8, 1> for UniformLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; 8] {
        let g = self.0.gather_common(b);
        [g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7]]
    }

    #[inline(always)]
    fn term(&self, g: &[f64; 8]) -> [f64; 1] {
        self.0.term_with(g, &self.0.ka)
    }
}

#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
fn chunk<K: Kernel>(
    kern: Normalised<K>,
    ctx: &Context,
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
            tab,
            t,
            nu: kern.dim as f64,
            xa: set.position(a),
            inv_ha: tab.inv_h[a],
            scale_a: tab.dw_scale[a],
            rho_a: set.rho[a],
            ka: ctx.conductivity.tensor[a],
            ta: t[a],
        };
        let nb = ctx.neighbours.of(a);
        let [s] = if ctx.conductivity.uniform {
            gather_sum(nb, &UniformLanes(lanes))
        } else {
            gather_sum(nb, &lanes)
        };
        *o = s;
    }
}
