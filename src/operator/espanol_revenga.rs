//! Español & Revenga (2003) anisotropic second derivative (SPEC §3.2):
//! du_a/dt = Σ_b m_b/(ρ_a ρ_b) [(ν+2) r̂·K̄·r̂ − tr K̄] (T_a − T_b) F̄_ab / r, K̄ = (K_a + K_b)/2.
//! For K = kI it is Brookshaw's operator; for strong anisotropy the bracket changes sign for
//! pairs far from the field direction, which conduct from cold to hot.

use super::pairwise::PairCoefficient;
use super::{Context, Form, Pair};
use crate::conductivity::{quad, trace};

/// c_ab in du_a/dt = Σ_b c_ab (T_a − T_b).
#[inline(always)]
pub(crate) fn coefficient<F: Form>(form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
    let set = ctx.set;
    let (ka, kb) = (&ctx.conductivity.tensor[a], &ctx.conductivity.tensor[b]);
    let mut kbar = [0.0; 6];
    for i in 0..6 {
        kbar[i] = 0.5 * (ka[i] + kb[i]);
    }
    let nu = form.dim() as f64;
    let bracket = (nu + 2.0) * quad(&kbar, pair.rhat) - trace(&kbar);
    let fbar = 0.5 * (form.dw(pair.r, set.h[a]) + form.dw(pair.r, set.h[b]));
    set.mass[b] / (set.rho[a] * set.rho[b]) * bracket * fbar / pair.r
}

/// The operator as a [`PairCoefficient`], for the shared loops in [`super::pairwise`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct EspanolRevenga;

impl PairCoefficient for EspanolRevenga {
    #[inline(always)]
    fn coefficient<F: Form>(self, form: F, ctx: &Context, a: usize, b: usize, pair: &Pair) -> f64 {
        coefficient(form, ctx, a, b, pair)
    }
}
