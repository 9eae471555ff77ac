//! Artificial conductivity (Price 2008), isotropic, added on top of any operator:
//! du_a/dt += Σ_b m_b α v_sig (u_a − u_b) F̄_ab / ρ̄_ab, u = c_v T, ρ̄ = (ρ_a + ρ_b)/2.
//! It damps the 2FD checkerboard null mode, and adds a κ_⊥ of its own.

use super::{parallel, sum_pairs_reference, Context, Form, Pair, Rates};
use crate::lanes::sum_lanes;
use crate::simd::simd_versions;

/// The term's parameters; v_sig is a constant signal speed (pure diffusion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArtificialConductivity {
    /// α.
    pub alpha: f64,
    /// Signal speed.
    pub v_sig: f64,
}

impl ArtificialConductivity {
    /// Pair term: the pair's share of du_a/dt with T_a − T_b given; 1 gives its coefficient
    /// c_ab exactly (du_a/dt += Σ_b c_ab (T_a − T_b)), which the matrix assembly reads.
    #[inline(always)]
    pub(crate) fn conduction_term<F: Form>(
        &self,
        form: F,
        ctx: &Context,
        a: usize,
        b: usize,
        diff: f64,
    ) -> f64 {
        let set = ctx.set;
        let pair = Pair::new(set, a, b);
        let fbar = 0.5 * (form.dw(pair.r, set.h[a]) + form.dw(pair.r, set.h[b]));
        let rhobar = 0.5 * (set.rho[a] + set.rho[b]);
        set.mass[b] * self.alpha * self.v_sig * ctx.c_v.at(a) * diff * fbar / rhobar
    }

    pub(crate) fn add_reference<F: Form>(
        &self,
        form: F,
        ctx: &Context,
        t: &[f64],
        out: &mut Rates,
    ) {
        let mut extra = vec![0.0; t.len()];
        sum_pairs_reference(ctx, &mut extra, &mut out.magnitude, |a, b| {
            self.conduction_term(form, ctx, a, b, t[a] - t[b])
        });
        for (d, e) in out.du_dt.iter_mut().zip(extra) {
            *d += e;
        }
    }

    pub(crate) fn add_fast<F: Form>(&self, form: F, ctx: &Context, t: &[f64], out: &mut Rates) {
        parallel(&mut out.du_dt, |start, o| {
            ac_chunk(*self, form, ctx, t, start, o)
        });
    }
}

simd_versions! {
    fn ac_chunk<F: Form>(
        ac: ArtificialConductivity,
        form: F,
        ctx: &Context,
        t: &[f64],
        start: usize,
        out: &mut [f64],
    ) {
        for (i, o) in out.iter_mut().enumerate() {
            *o += particle_sum(ac, form, ctx, t, start + i, |_, _| {});
        }
    }
}

/// Particle a's term, Σ_b c_ab (T_a − T_b), with each pair's summand handed to `each(j, c)`
/// (j its place in a's neighbour list) as it is added.
#[inline(always)]
fn particle_sum<F: Form>(
    ac: ArtificialConductivity,
    form: F,
    ctx: &Context,
    t: &[f64],
    a: usize,
    mut each: impl FnMut(usize, f64),
) -> f64 {
    let nb = ctx.neighbours.of(a);
    let [s] = sum_lanes(nb.len(), |j| {
        let b = nb[j] as usize;
        let c = ac.conduction_term(form, ctx, a, b, t[a] - t[b]);
        each(j, c);
        [c]
    });
    s
}

/// Adds a's pair terms to `row` (a's entries of the neighbour list: the monotone limiter's
/// shares) and returns their sum, bit for bit the fast path's term for a.
#[inline(always)]
pub(crate) fn add_to_row<F: Form>(
    ac: ArtificialConductivity,
    form: F,
    ctx: &Context,
    t: &[f64],
    a: usize,
    row: &mut [f64],
) -> f64 {
    particle_sum(ac, form, ctx, t, a, |j, c| row[j] += c)
}
