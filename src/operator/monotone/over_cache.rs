//! The monotone 2FD rate over the cached operator's stored pair vectors
//! ([`super::super::cached`]): the cached gradient pass, a keep pass that forms each pair's
//! share from the stored vectors, then the limiter passes that the on-the-fly path runs too
//! ([`super::limit_kept`]).

use super::super::cached::{dot, row, two_first_gradient_and_flux};
use super::super::{parallel, Context, Rates};
use super::{kept, limit_kept, without_flux, LimiterCount, Particle, StageStart};
use crate::lanes::sum_lanes;
use crate::simd::simd_versions;

/// 2FD's stored pair vectors: the gradient's, the divergence's, and each particle's own term.
pub(crate) type TwoFirstPairs<'a> = (&'a [f64], &'a [f64], &'a [[f64; 3]]);

/// The monotone 2FD rate over the cache (`super` has the scheme): the cached
/// gradient and flux passes, then each pair's share f_ab = Q_a·w_ab r̂_ab/ρ_a + Q_b·v_ab r̂_ab
/// (a's factor m_b F_a/(Ω_a ρ_a²) is the gradient's w_ab/ρ_a) beside the unlimited cached
/// sum, then the limiter passes of the on-the-fly path.
pub(crate) fn over_cache<const D: usize>(
    ctx: &Context,
    pairs: TwoFirstPairs,
    t: &[f64],
    dt: f64,
    passes: usize,
    out: &mut Rates,
) -> LimiterCount {
    two_first_gradient_and_flux::<D>(ctx, pairs.0, t, out);
    let Rates {
        flux,
        gradient: g,
        du_dt,
        limiter,
        ..
    } = out;
    let q = &*flux;
    // Rows whose Q_a and every Q_b are zero, and that have no damped pair, carry no flux (a
    // uniform neighbourhood: on the ring three quarters of the rows): one byte per neighbour
    // read instead of its pair data.
    let mut still = std::mem::take(&mut limiter.still);
    still.resize(q.len(), false);
    parallel(&mut still, |start, o| {
        for (i, s) in o.iter_mut().enumerate() {
            *s = q[start + i] == [0.0; 3];
        }
    });
    let count = limit_kept(
        ctx,
        t,
        g,
        dt,
        passes,
        du_dt,
        limiter,
        |st, first, ps, rs, rows| {
            keep_chunk::<D>(ctx, pairs, q, &still, t, dt, st, first, ps, rs, rows)
        },
    );
    limiter.still = still;
    count
}

simd_versions! {
    /// The limiter's first pass over the rows from `first` ([`over_cache`]): each
    /// pair's share, a's state and first ratios.
    #[allow(clippy::too_many_arguments)]
    fn keep_chunk<const D: usize>(
        ctx: &Context,
        pairs: TwoFirstPairs,
        q: &[[f64; 3]],
        still: &[bool],
        t: &[f64],
        dt: f64,
        start: &StageStart,
        first: usize,
        ps: &mut [Particle],
        rs: &mut [[f64; 2]],
        rows: &mut [f64],
    ) {
        let ((nb, rho), (gradient, divergence, own)) = ((ctx.neighbours, &ctx.set.rho), pairs);
        let base = nb.offsets[first];
        for (i, (p, r)) in ps.iter_mut().zip(rs.iter_mut()).enumerate() {
            let a = first + i;
            let ((idx, w), (_, v)) = (row::<D>(nb, a, gradient), row::<D>(nb, a, divergence));
            if still[a] && idx.iter().all(|&b| still[b as usize]) && !start.has_damping(a) {
                (*p, *r) = without_flux(ctx.c_v, t, a);
                continue;
            }
            let row_a = &mut rows[nb.offsets[a] - base..nb.offsets[a + 1] - base];
            let (qa, inv_rho) = (&q[a], 1.0 / rho[a]);
            // b's halves first, summed in the cached rate's lane order (its bits, without
            // gathering Q_b twice), then a's halves added (f64 addition commutes).
            for (j, f) in row_a.iter_mut().enumerate() {
                *f = dot::<D>(&q[idx[j] as usize], &v[D * j..]);
            }
            let [s] = sum_lanes(idx.len(), |j| [row_a[j]]);
            let unlimited = dot::<D>(qa, &own[a]) + s;
            for (j, f) in row_a.iter_mut().enumerate() {
                *f += dot::<D>(qa, &w[D * j..]) * inv_rho;
            }
            let unlimited = start.damped(ctx, t, a, row_a, unlimited);
            let ua = ctx.c_v.at(a) * t[a];
            (*p, *r) = kept::<4>(dt, ua, start.bounds[a], row_a, unlimited);
        }
    }
}
