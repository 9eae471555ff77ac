//! Damping of 2FD's grid-scale extrema, the one thing the limiter cannot do by itself.
//!
//! 2FD differences T twice over one particle's neighbours, so a field that alternates from
//! particle to particle (the checkerboard of a perfect lattice) has G = 0 everywhere: no pair
//! flux, nothing for the limiter to act on, and the mode never decays (docs/theory.md §3.3).
//! Artificial conductivity damps it, but everywhere, at the price of a κ_⊥ of its own.
//!
//! Here a pair is damped only where the field is rough at the scale of the particles and 2FD
//! does not see it: a is a local maximum of u = c_v T over its neighbourhood (u_a = u^max >
//! u^min, to within [`TIE`] of the range) with a gradient G_a that does not account for the
//! range ([`GRADIENT_FRACTION`]), and b a local minimum of the same kind, or the other way
//! round. A smooth field has no such pair (a crest's neighbours are not minima), and at a
//! jump G is large, so the sine mode, a linear field, the slabs and the ring get 2FD's rate
//! untouched. The pair's share of du_a/dt is
//!
//!   d_ab = θ_ab c_ab (T_b − T_a),  c_ab = −k̄_ab m_b [F_a/(Ω_a ρ_a²) + F_b/(Ω_b ρ_b²)]/r_ab ≥ 0,
//!
//! with k̄_ab = r̂·½(K_a + K_b) r̂ (the conductivity along the pair: nothing across a field line
//! where κ_⊥ = 0) and F = ∂W/∂r. m_a d_ab is antisymmetric, so Σ m u is conserved, and the
//! shares join 2FD's before the limiter, which keeps the bounds as for any flux. θ_ab =
//! min(β, γ / (dt max(S_a, S_b))), S_a = Σ_b c_ab / c_v(a) over a's damped pairs: β (the scene's
//! `operator.checkerboard_damping`) sets the rate on the scale of K, and the cap γ = ½ keeps
//! a stage from moving any particle more than half-way towards its damped neighbours, so
//! a pair never swaps sides (at the cap a perfect checkerboard is flat after one stage).
//!
//! Every path computes these shares with this module's functions, one pair at a time in list
//! order and with the reference kernel forms: the damped pairs are few (on the ring and the
//! slabs a little grid-scale round-off noise), so their cost is in finding them, one byte
//! per neighbour, and the paths give the same shares to the bit.

use super::super::{Context, Pair};
use crate::conductivity::quad;
use crate::kernel::{Kernel, Normalised};
use crate::lanes::at;
use crate::with_kernel;

/// β unless a scene says otherwise. Measured (`verification/monotonicity.md`, 2D, n = 64):
/// at 0.3 the ring's l1 moves by +0.2% and its leak by +0.3%, the 30° slab's l1 falls by a
/// third (the first stage smooths the initial jump as the exact solution does), the sine mode
/// is unchanged to the bit, and a checkerboard is gone after one stage; at 1 the ring loses 4%.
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

/// +1 where u_a is at the top of its neighbourhood's range [lo, hi] (with lo < hi; within
/// [`TIE`] of the range), −1 where it is at the bottom, 0 otherwise (inside, a flat
/// neighbourhood, or where 2FD's gradient `g` = |G_a| h_a c_v,a explains the range,
/// [`GRADIENT_FRACTION`]).
#[inline(always)]
pub(crate) fn kind(ua: f64, [lo, hi]: [f64; 2], g: f64) -> i8 {
    let tie = TIE * (hi - lo);
    // Written so that a NaN anywhere gives 0 (every comparison with NaN is false).
    let rough = lo < hi && g <= GRADIENT_FRACTION * (hi - lo);
    if !rough {
        0
    } else if ua >= hi - tie {
        1
    } else if ua <= lo + tie {
        -1
    } else {
        0
    }
}

/// Whether the pair of kinds is a damped pair: extrema of opposite kinds.
#[inline(always)]
fn damped(ka: i8, kb: i8) -> bool {
    ka as i32 * kb as i32 == -1
}

/// c_ab of the module's formula (β = 1), with the reference kernel form.
#[inline(always)]
fn coefficient<K: Kernel>(kern: Normalised<K>, ctx: &Context, a: usize, b: usize) -> f64 {
    let set = ctx.set;
    let pair = Pair::new(set, a, b);
    let k = ctx.conductivity.tensor();
    let along = 0.5 * (quad(&k[a], pair.rhat) + quad(&k[b], pair.rhat));
    let half = |c: usize| kern.dw(pair.r, set.h[c]) / (set.omega[c] * set.rho[c] * set.rho[c]);
    -along * set.mass[b] * (half(a) + half(b)) / pair.r
}

/// S_a = Σ_b c_ab / c_v(a) over a's damped pairs (0 where a is not an extremum), in list
/// order.
pub(crate) fn relaxation_sum(ctx: &Context, kinds: &[i8], a: usize) -> f64 {
    let ka = kinds[a];
    if ka == 0 {
        return 0.0;
    }
    let nb = ctx.neighbours.of(a);
    if !nb.iter().any(|&b| damped(ka, at(kinds, b as usize))) {
        return 0.0;
    }
    with_kernel!(ctx.kernel, K => {
        let kern = Normalised::<K>::new(ctx.set.dim());
        let mut s = 0.0;
        for &b in nb {
            let b = b as usize;
            if damped(ka, kinds[b]) {
                s += coefficient(kern, ctx, a, b);
            }
        }
        s / ctx.c_v.at(a)
    })
}

/// What one evaluation's damping reads: β, the stage's dt, every particle's kind and S.
#[derive(Clone, Copy)]
pub(crate) struct Damping<'a> {
    /// β (> 0).
    pub beta: f64,
    /// The stage's step.
    pub dt: f64,
    /// Each particle's [`kind`].
    pub kinds: &'a [i8],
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
        let ka = self.kinds[a];
        with_kernel!(ctx.kernel, K => {
            let kern = Normalised::<K>::new(ctx.set.dim());
            let mut total = 0.0;
            for (f, &b) in row.iter_mut().zip(ctx.neighbours.of(a)) {
                let b = b as usize;
                if damped(ka, self.kinds[b]) {
                    let theta = self
                        .beta
                        .min(RELAXATION_CAP / (self.dt * self.sums[a].max(self.sums[b])));
                    let d = theta * coefficient(kern, ctx, a, b) * (t[b] - t[a]);
                    *f += d;
                    total += d;
                }
            }
            total
        })
    }
}
