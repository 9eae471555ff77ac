//! Direct second derivative with the kernel Hessian (docs/theory.md §3.3), W_ab = W(r_ab, h_a):
//! ρ_a du_a/dt = (Σ_b V_b (K_b − K_a)·∇_a W_ab)·(Σ_b V_b (T_b − T_a) ∇_a W_ab)
//!             + Σ_b V_b (T_b − T_a) K_a : ∇∇W_ab,
//! with K:∇∇W = W'' r̂·K·r̂ + (F/r)(tr K − r̂·K·r̂). Not pairwise antisymmetric (energy is not
//! conserved exactly) and with growing modes even for isotropic K: measured, never assumed stable.

use super::{parallel, serial, Context, FastForm, Form, Pair, Rates};
use crate::conductivity::{apply, quad, trace, Sym3};
use crate::kernel::{Kernel, Normalised};
use crate::lanes::{at, gather_position, gather_sum, pack, Packed, PairLanes};
use crate::simd::simd_versions;

/// Pair term: one pair's contributions [∇K·∇W (3), (T_b − T_a)∇W (3), (T_b − T_a) K_a:∇∇W],
/// each × V_b, with the difference `diff` = T_b − T_a given: with 1 (exact in every product)
/// the last four are the pair's coefficients, which the matrix assembly reads.
#[inline(always)]
pub(crate) fn contributions_term<F: Form>(
    form: F,
    ctx: &Context,
    a: usize,
    b: usize,
    diff: f64,
) -> [f64; 7] {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    let h = set.h[a];
    contributions_numbers(
        &pair,
        form.dw(pair.r, h),
        form.d2w(pair.r, h),
        set.mass[b] / set.rho[b],
        &ctx.conductivity.tensor()[a],
        &ctx.conductivity.tensor()[b],
        diff,
    )
}

/// Pair numbers: the pair's seven numbers from F, W'' (at h_a), V_b, K_a, K_b and
/// T_b − T_a, the one definition both paths and the assembly evaluate (the ∇K part, then
/// the T part).
#[inline(always)]
fn contributions_numbers(
    pair: &Pair,
    f: f64,
    d2: f64,
    vb: f64,
    ka: &Sym3,
    kb: &Sym3,
    diff: f64,
) -> [f64; 7] {
    let [g0, g1, g2] = conductivity_numbers(pair, f, vb, ka, kb);
    let [t0, t1, t2, t3] = field_numbers(pair, f, d2, vb, ka, diff);
    [g0, g1, g2, t0, t1, t2, t3]
}

/// Pair numbers of the ∇K part: V_b (K_b − K_a)·∇_a W_ab, zero when K is uniform.
#[inline(always)]
fn conductivity_numbers(pair: &Pair, f: f64, vb: f64, ka: &Sym3, kb: &Sym3) -> [f64; 3] {
    let grad = [pair.rhat[0] * f, pair.rhat[1] * f, pair.rhat[2] * f];
    let mut dk = Sym3::default();
    for i in 0..6 {
        dk[i] = kb[i] - ka[i];
    }
    let gk = apply(&dk, grad);
    [vb * gk[0], vb * gk[1], vb * gk[2]]
}

/// Pair numbers of the T part: V_b (T_b − T_a) ∇_a W_ab and V_b (T_b − T_a) K_a:∇∇W_ab.
#[inline(always)]
fn field_numbers(pair: &Pair, f: f64, d2: f64, vb: f64, ka: &Sym3, diff: f64) -> [f64; 4] {
    let grad = [pair.rhat[0] * f, pair.rhat[1] * f, pair.rhat[2] * f];
    let rkr = quad(ka, pair.rhat);
    let hess = d2 * rkr + f / pair.r * (trace(ka) - rkr);
    [
        vb * diff * grad[0],
        vb * diff * grad[1],
        vb * diff * grad[2],
        vb * diff * hess,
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
            let b = b as usize;
            let p = contributions_term(form, ctx, a, b, t[b] - t[a]);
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

/// Fast path: rayon over particle chunks; per chunk of neighbours, gather then SIMD lanes.
/// Every kernel value is at h_a, so the factors of h are per particle, not per pair.
pub(crate) fn fast<K: Kernel>(form: FastForm<K>, ctx: &Context, t: &[f64], out: &mut Rates) {
    let mut records = std::mem::take(&mut out.tables.records);
    if !t.is_empty() {
        pack(&FieldLanes::of(form.0, ctx, t, 0), t.len(), &mut records);
    }
    parallel(&mut out.du_dt, |start, o| {
        rate_chunk(form.0, ctx, &records, t, start, o)
    });
    out.tables.records = records;
}

/// Particle a's side of its pairs (every kernel value is at h_a), and where the
/// neighbours' numbers are. The ∇K sums and the T sums are two passes over the neighbours:
/// each alone vectorises (one pass of all seven did not), and the first is skipped when K is
/// uniform, where every one of its terms is exactly zero.
struct FieldLanes<'a, K: Kernel> {
    kern: Normalised<K>,
    ctx: &'a Context<'a>,
    t: &'a [f64],
    xa: [f64; 3],
    inv_h: f64,
    dw_scale: f64,
    d2w_scale: f64,
    ka: Sym3,
    ta: f64,
}

/// The gathered slots of neighbour b, after its position in slots 0–2: mass and density
/// (its volume) and T_b (a [`Packed`] record of 8, two slots unused, that both passes read),
/// then K_b's six components for the ∇K pass.
mod slot {
    pub const MASS: usize = 3;
    pub const RHO: usize = 4;
    pub const T: usize = 5;
    pub const FIELD_COUNT: usize = 8;
    pub const K: usize = 8;
    pub const CONDUCTIVITY_COUNT: usize = K + 6;
}

impl<'a, K: Kernel> FieldLanes<'a, K> {
    /// Particle a's lanes.
    #[inline(always)]
    fn of(kern: Normalised<K>, ctx: &'a Context<'a>, t: &'a [f64], a: usize) -> Self {
        let h = ctx.set.h[a];
        FieldLanes {
            kern,
            ctx,
            t,
            xa: ctx.set.position(a),
            inv_h: 1.0 / h,
            dw_scale: kern.dw_scale(h),
            d2w_scale: kern.scale(h) / (h * h),
            ka: ctx.conductivity.tensor()[a],
            ta: t[a],
        }
    }
}

/// The ∇K pass.
struct ConductivityLanes<'a, K: Kernel>(FieldLanes<'a, K>);

impl<K: Kernel> PairLanes<{ slot::CONDUCTIVITY_COUNT }, 3> for ConductivityLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; slot::CONDUCTIVITY_COUNT] {
        let mut g = [0.0; slot::CONDUCTIVITY_COUNT];
        g[..slot::FIELD_COUNT].copy_from_slice(&self.0.gather(b));
        let kb = at(self.0.ctx.conductivity.tensor(), b);
        g[slot::K..slot::K + 6].copy_from_slice(&kb.0);
        g
    }

    #[inline(always)]
    fn term(&self, g: &[f64; slot::CONDUCTIVITY_COUNT]) -> [f64; 3] {
        let l = &self.0;
        let pair = Pair::from_lanes(&l.ctx.set.domain, &l.xa, g);
        let f = l.kern.dw_from(pair.r, l.inv_h, l.dw_scale);
        let mut kb = Sym3::default();
        kb.0.copy_from_slice(&g[slot::K..slot::K + 6]);
        conductivity_numbers(&pair, f, g[slot::MASS] / g[slot::RHO], &l.ka, &kb)
    }
}

impl<K: Kernel> PairLanes<{ slot::FIELD_COUNT }, 4> for FieldLanes<'_, K> {
    #[inline(always)]
    fn gather(&self, b: usize) -> [f64; slot::FIELD_COUNT] {
        let set = self.ctx.set;
        let mut g = gather_position(set, b);
        g[slot::MASS] = at(&set.mass, b);
        g[slot::RHO] = at(&set.rho, b);
        g[slot::T] = at(self.t, b);
        g
    }

    #[inline(always)]
    fn term(&self, g: &[f64; slot::FIELD_COUNT]) -> [f64; 4] {
        let pair = Pair::from_lanes(&self.ctx.set.domain, &self.xa, g);
        let f = self.kern.dw_from(pair.r, self.inv_h, self.dw_scale);
        let d2 = self.kern.d2w_from(pair.r, self.inv_h, self.d2w_scale);
        let vb = g[slot::MASS] / g[slot::RHO];
        field_numbers(&pair, f, d2, vb, &self.ka, g[slot::T] - self.ta)
    }
}

simd_versions! {
    fn rate_chunk<K: Kernel>(
        kern: Normalised<K>,
        ctx: &Context,
        records: &[[f64; 8]],
        t: &[f64],
        start: usize,
        out: &mut [f64],
    ) {
        let uniform = ctx.conductivity.is_uniform();
        for (i, o) in out.iter_mut().enumerate() {
            let a = start + i;
            let pair = FieldLanes::of(kern, ctx, t, a);
            let nb = ctx.neighbours.of(a);
            let [t0, t1, t2, t3] = gather_sum(nb, &Packed { pair, records });
            let [g0, g1, g2] = if uniform {
                [0.0; 3]
            } else {
                let pair = ConductivityLanes(FieldLanes::of(kern, ctx, t, a));
                gather_sum(nb, &Packed { pair, records })
            };
            *o = combine(&[g0, g1, g2, t0, t1, t2, t3], ctx.set.rho[a]);
        }
    }
}
