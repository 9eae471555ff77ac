//! Damping of 2FD's grid-scale extrema, the one thing the limiter cannot do by itself.
//!
//! 2FD differences T twice over one particle's neighbours, so a field that alternates from
//! particle to particle (the checkerboard of a perfect lattice) has G = 0 everywhere: no pair
//! flux, nothing for the limiter to act on, and the mode never decays (docs/theory.md §3.3).
//! Artificial conductivity damps it, but everywhere, at the price of a κ_⊥ of its own.
//!
//! Here a pair is damped only where the field is rough along K at the scale of the particles
//! and 2FD does not see it:
//! - a is a *candidate* ([`candidate`]): it is at the top or bottom of its neighbourhood's
//!   range [u^min, u^max] of u = c_v T, the range is not flat (nor round-off, [`NOISE`]), and
//!   2FD's gradient does not account for it ([`GRADIENT_FRACTION`]);
//! - a candidate is a maximum (minimum) when u_a is at the top (bottom), to within [`TIE`], of
//!   the range over its *aligned* neighbours, those along K: r̂·K̄ r̂ ≥ [`ALIGNED`] M_a, M_a
//!   the largest r̂·K̄ r̂ over a's neighbours (K's largest eigenvalue as a's neighbourhood
//!   samples it; every neighbour for an isotropic K);
//! - the pair is aligned, a and b are extrema of opposite kinds, and T_a − T_b has the sign of
//!   a's kind.
//!
//! A smooth field has no such pair (a crest's neighbours are not minima), and at a jump or on
//! a slope G is large. A field that varies only across the field lines (rows alternating
//! across b, the checkerboard with b along a lattice diagonal) is a steady solution of
//! ρ du/dt = ∇·(K∇T), and its aligned neighbours are equal, so it is left alone. The pair's
//! share of du_a/dt is
//!
//!   d_ab = θ_ab c_ab (T_b − T_a),  c_ab = −k̄_ab m_b [F_a/(Ω_a ρ_a²) + F_b/(Ω_b ρ_b²)]/r_ab ≥ 0,
//!
//! with k̄_ab = r̂·½(K_a + K_b) r̂ (≥ 0, clamped against a K that is positive semi-definite only
//! to round-off) and F = ∂W/∂r. m_a d_ab is antisymmetric, so Σ m u is conserved, and the
//! shares join 2FD's before the limiter, which keeps the bounds as for any flux. θ_ab =
//! min(β, γ / (dt max(S_a, S_b))), S_a = Σ_b c_ab / c_v(a) over a's damped pairs: β (the scene's
//! `operator.checkerboard_damping`) sets the rate on the scale of K, and the cap γ = ½ keeps
//! a stage from moving any particle more than half-way towards its damped neighbours, so
//! a pair never swaps sides (at the cap a perfect checkerboard is flat after one stage).
//!
//! Every path computes these shares with this module's functions, one pair at a time in list
//! order and with the reference kernel forms, so given the same kinds the paths give the
//! same shares to the bit. (The candidate test reads G, whose round-off differs between the
//! paths, so a particle exactly at the threshold could be a candidate on one path only.) In
//! the runs measured the damped particles are few (on the n = 128 ring a few hundred
//! candidates and about twenty damped particles per stage, where the limiter's clipping leaves
//! grid-scale extrema): the cost is the pass that finds the candidates. Where every particle
//! is one (an exact checkerboard) a stage costs several times more until the mode is gone.

use super::super::{Context, Pair};
use super::LimiterBounds;
use crate::conductivity::quad;
use crate::kernel::{Kernel, Normalised};
use crate::lanes::at;
use crate::with_kernel;

/// β unless a scene says otherwise. With the cap ([`RELAXATION_CAP`]) it decides little: a 2D
/// checkerboard is flat after one stage at 0.3 as at 1000 (`tests/monotone.rs`), and the
/// other cases of `verification/monotonicity.md` move by under 1% in l1.
pub const DEFAULT_CHECKERBOARD_DAMPING: f64 = 0.3;

/// γ: the most a stage may move a particle towards its damped neighbours, as a fraction of
/// the way.
pub const RELAXATION_CAP: f64 = 0.5;

/// How close to the top (bottom) of its neighbourhood's range a particle must be to count as
/// a maximum (minimum), as a fraction of the range. Not 0: after a stage that damps a
/// checkerboard part-way, particles of one sign are equal only up to round-off, and a
/// maximum that its equal neighbour out-rounds by one ulp would no longer be one (measured,
/// 3D: the mode stalled at 8% of its amplitude after the first step with exact ties).
pub(crate) const TIE: f64 = 0.01;

/// The most 2FD's gradient may account for of a damped particle's range: |G_a| h_a c_v,a ≤
/// this fraction of u^max − u^min. 2FD sees a jump or a slope (G is about a quarter of the
/// range over h and more), so its fluxes are the right ones there, and damping them too adds
/// transport across the field (measured: the 90° slab, whose exact answer 2FD keeps, lost
/// it through the oblique pairs across its jump). What 2FD cannot see is a field that varies
/// from particle to particle with G ≈ 0: the checkerboard, G = 0 to round-off.
pub(crate) const GRADIENT_FRACTION: f64 = 0.05;

/// How close to K's direction a neighbour must lie to count as aligned: r̂·K̄ r̂ ≥ this
/// fraction of M, the largest over the neighbourhood (within 12.9° of the best-aligned
/// neighbour for a rank-one K). Not 0.9: on a square lattice with b along the diagonal, the
/// (2, 1) neighbours sit at exactly 0.9, where round-off would decide.
pub(crate) const ALIGNED: f64 = 0.95;

/// The smallest range of u, relative to |u|, that the damping looks at. Below it a
/// neighbourhood's variation is the round-off that a long run leaves on a uniform field
/// (about 1e-11 of it outside the ring's annulus), whose 2FD rate is round-off too: damping it
/// changes nothing a user can see, and measured, finding and sorting such particles was a
/// third of a limited ring run (every particle of the flat field outside the annulus).
pub(crate) const NOISE: f64 = 1e-9;

/// Whether particle a, at u_a = `ua`, is a candidate for the damping: its neighbourhood's
/// range [lo, hi] of u is not flat (above [`NOISE`], and finite), u_a is at its top or bottom
/// ([`kind`]; a particle at the top of its aligned neighbours but not of all is no
/// checkerboard), and 2FD's gradient `g` = |G_a| h_a c_v,a does not explain the range
/// ([`GRADIENT_FRACTION`]). Written so that a NaN anywhere gives false.
#[inline(always)]
pub(crate) fn candidate(ua: f64, [lo, hi]: [f64; 2], g: f64) -> bool {
    let range = hi - lo;
    range > NOISE * lo.abs().max(hi.abs())
        && range.is_finite()
        && g <= GRADIENT_FRACTION * range
        && kind(ua, [lo, hi]) != 0
}

/// +1 where u_a is at the top of the range [lo, hi] (within [`TIE`] of it), −1 at the bottom,
/// 0 otherwise (inside, or a flat range).
#[inline(always)]
fn kind(ua: f64, [lo, hi]: [f64; 2]) -> i8 {
    let (tie, flat) = (
        TIE * (hi - lo),
        hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater),
    );
    if flat {
        0
    } else if ua >= hi - tie {
        1
    } else if ua <= lo + tie {
        -1
    } else {
        0
    }
}

/// K̄_ab along the pair, r̂·½(K_a + K_b) r̂, clamped at 0.
#[inline(always)]
fn along(ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
    let k = ctx.conductivity.tensor();
    (0.5 * (quad(&k[a], pair.rhat) + quad(&k[b], pair.rhat))).max(0.0)
}

/// A particle's side of the damping: its extremum kind (+1, −1, or 0 where it is none) and
/// M, the largest K̄ along a pair of its (0 where it is no candidate), from [`aligned_kind`].
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Extremum {
    /// +1, −1 or 0.
    pub kind: i8,
    /// M.
    pub most: f64,
}

/// K̄_ab along the pair where it is aligned with K for both: at least [`ALIGNED`] of
/// ½(M_a + M_b); `None` otherwise.
#[inline(always)]
fn aligned(ctx: &Context, ext: &[Extremum], a: usize, b: usize, pair: &Pair) -> Option<f64> {
    let k = along(ctx, a, b, pair);
    (k > 0.0 && k >= ALIGNED * 0.5 * (ext[a].most + ext[b].most)).then_some(k)
}

/// A candidate's kind ([`kind`]) over its aligned neighbours (K̄ along the pair at least
/// [`ALIGNED`] of M_a), and M_a, the largest K̄ along a pair of a's; `k` holds the row's K̄
/// (a buffer the caller reuses, so the search allocates nothing per candidate).
pub(crate) fn aligned_kind(ctx: &Context, t: &[f64], a: usize, k: &mut Vec<f64>) -> Extremum {
    let (c_v, set, nb) = (ctx.c_v, ctx.set, ctx.neighbours.of(a));
    k.clear();
    k.extend(
        nb.iter()
            .map(|&b| along(ctx, a, b as usize, &Pair::new(set, a, b as usize))),
    );
    let most = k.iter().copied().fold(0.0, f64::max);
    let ua = c_v.at(a) * t[a];
    let (mut lo, mut hi) = (ua, ua);
    for (&b, &k) in nb.iter().zip(k.iter()) {
        if k >= ALIGNED * most {
            // The limiter's variable (its bounds, `LimiterBounds`), seen from a.
            let ub = match ctx.limiter_bounds {
                LimiterBounds::Field => c_v.at(a) * t[b as usize],
                LimiterBounds::Evolved => c_v.at(b as usize) * t[b as usize],
            };
            lo = lo.min(ub);
            hi = hi.max(ub);
        }
    }
    Extremum {
        kind: if most > 0.0 { kind(ua, [lo, hi]) } else { 0 },
        most,
    }
}

/// Whether (a, b) may be a damped pair by their kinds: extrema of opposite kinds, T_a − T_b of
/// the sign of a's kind (the same condition seen from b).
#[inline(always)]
fn damped(ka: i8, kb: i8, t: &[f64], a: usize, b: usize) -> bool {
    ka as i32 * kb as i32 == -1 && ka as f64 * (t[a] - t[b]) > 0.0
}

/// c_ab of the module's formula (β = 1), with the reference kernel form; 0 where the pair is
/// not aligned with K.
#[inline(always)]
fn coefficient<K: Kernel>(
    kern: Normalised<K>,
    ctx: &Context,
    ext: &[Extremum],
    a: usize,
    b: usize,
) -> f64 {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    let Some(along) = aligned(ctx, ext, a, b, &pair) else {
        return 0.0;
    };
    let half = |c: usize| kern.dw(pair.r, set.h[c]) / (set.omega[c] * set.rho[c] * set.rho[c]);
    // F ≤ 0 and Ω > 0 for a solved particle set; the clamp keeps c ≥ 0 whatever the round-off.
    (-along * set.mass[b] * (half(a) + half(b)) / pair.r).max(0.0)
}

/// S_a = Σ_b c_ab / c_v(a) over a's damped pairs (0 where a is not an extremum), in list
/// order.
pub(crate) fn relaxation_sum(ctx: &Context, ext: &[Extremum], t: &[f64], a: usize) -> f64 {
    let ka = ext[a].kind;
    if ka == 0 {
        return 0.0;
    }
    let nb = ctx.neighbours.of(a);
    if !nb
        .iter()
        .any(|&b| damped(ka, at(ext, b as usize).kind, t, a, b as usize))
    {
        return 0.0;
    }
    with_kernel!(ctx.kernel, K => {
        let kern = Normalised::<K>::new(ctx.set.dim());
        let mut s = 0.0;
        for &b in nb {
            let b = b as usize;
            if damped(ka, ext[b].kind, t, a, b) {
                s += coefficient(kern, ctx, ext, a, b);
            }
        }
        s / ctx.c_v.at(a)
    })
}

/// What one evaluation's damping reads: β, the stage's dt, every particle's extremum and S.
#[derive(Clone, Copy)]
pub(crate) struct Damping<'a> {
    /// β (> 0).
    pub beta: f64,
    /// The stage's step.
    pub dt: f64,
    /// Each particle's [`Extremum`]: [`aligned_kind`] for the candidates, 0 for the rest.
    pub extrema: &'a [Extremum],
    /// Each particle's [`relaxation_sum`].
    pub sums: &'a [f64],
}

impl Damping<'_> {
    /// Adds a's damped shares d_ab to `row` (a's entries of the neighbour list) and returns
    /// their sum in list order; 0, with the row untouched, where a has no damped pair.
    pub(crate) fn add_to_row(&self, ctx: &Context, t: &[f64], a: usize, row: &mut [f64]) -> f64 {
        if self.sums[a] == 0.0 {
            return 0.0;
        }
        let ka = self.extrema[a].kind;
        with_kernel!(ctx.kernel, K => {
            let kern = Normalised::<K>::new(ctx.set.dim());
            let mut total = 0.0;
            for (f, &b) in row.iter_mut().zip(ctx.neighbours.of(a)) {
                let b = b as usize;
                if damped(ka, self.extrema[b].kind, t, a, b) {
                    let theta = self
                        .beta
                        .min(RELAXATION_CAP / (self.dt * self.sums[a].max(self.sums[b])));
                    let d = theta * coefficient(kern, ctx, self.extrema, a, b) * (t[b] - t[a]);
                    *f += d;
                    total += d;
                }
            }
            total
        })
    }
}
