//! Brookshaw (1985) / Cleary & Monaghan (1999), isotropic K = k I (SPEC §3.1):
//! du_a/dt = Σ_b m_b/(ρ_a ρ_b) · 2 k̄_ab (T_a − T_b) F̄_ab / r.
//! Every pair coefficient is ≤ 0 (F ≤ 0): heat flows from hot to cold pair by pair.

use super::pairwise::PairCoefficient;
use super::{Context, Form, Pair};

/// c_ab in du_a/dt = Σ_b c_ab (T_a − T_b); c_ab ≤ 0.
#[inline(always)]
pub(crate) fn coefficient<F: Form>(form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
    let set = ctx.set;
    let (k, mean) = ctx
        .conductivity
        .scalar
        .as_ref()
        .expect("checked: isotropic");
    let kbar = mean.of(k[a], k[b]);
    let fbar = 0.5 * (form.dw(pair.r, set.h[a]) + form.dw(pair.r, set.h[b]));
    set.mass[b] / (set.rho[a] * set.rho[b]) * 2.0 * kbar * fbar / pair.r
}

/// The operator as a [`PairCoefficient`], for the shared loops in [`super::pairwise`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct Brookshaw;

impl PairCoefficient for Brookshaw {
    #[inline(always)]
    fn coefficient<F: Form>(self, form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
        coefficient(form, ctx, a, b, pair)
    }
}
