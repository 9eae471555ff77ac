//! One particle's row of the limiter (`super` has the scheme): its state, the ratios R^± of
//! its room over what flows, α for each pair, and one pass over the row, shared by the
//! reference path (one pair at a time) and the fast paths (lanes of `W` pairs).

use super::LimiterBounds;
use crate::lanes::at;
use crate::physics::SpecificHeat;

/// A particle's side of the limiter.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Particle {
    /// [u^min, u^max] of u = c_v T over the particle and its neighbours at the stage's start.
    pub(super) bounds: [f64; 2],
    /// Rate let through so far.
    pub(super) accepted: f64,
    /// The path's own unlimited sum (the unlimited rate bit for bit: 2FD's, plus artificial
    /// conductivity's where there is one, plus the particle's damped shares where it has any).
    pub(super) unlimited: f64,
    /// Pairs of the row with a non-zero flux.
    pub(super) flowing: u32,
    /// Some share of the row is non-zero (still to be limited): a pass over a row of zeros
    /// lets nothing through and leaves its ratios at [1, 1], so it is skipped. Most rows
    /// settle in the first pass, and rows in a uniform field have nothing to limit at all.
    pub(super) open: bool,
    /// Some share of the row is still held back: the rate is what went through. Otherwise
    /// every share went through and the rate is the unlimited sum (the same number up to its
    /// order of addition), so a field the limiter leaves alone gets the unlimited rate exactly.
    pub(super) cut: bool,
}

/// min(1, room/flow), 1 where nothing flows: the share of a particle's inflow (or outflow)
/// that fits inside its bound. `room` and `flow` have the same sign (or room is 0).
#[inline(always)]
fn ratio(room: f64, flow: f64) -> f64 {
    if flow == 0.0 {
        1.0
    } else {
        (room / flow).min(1.0)
    }
}

/// α_ab for a's share `f` of the pair flux, from a's and b's [R^+, R^−]: min(R_a^+, R_b^−)
/// where f > 0, min(R_a^−, R_b^+) otherwise. The choice is a bit mask, not an `if`: the sign
/// of f varies from pair to pair, and the compiler had turned the `if` into a branch over
/// which of b's ratios to load, whose mispredictions took a third of a limiter pass (`perf
/// annotate`, the n = 128 ring).
#[inline(always)]
fn alpha(f: f64, ra: [f64; 2], rb: [f64; 2]) -> f64 {
    let up = 0u64.wrapping_sub((f > 0.0) as u64);
    let pick = |when_up: f64, otherwise: f64| {
        f64::from_bits((when_up.to_bits() & up) | (otherwise.to_bits() & !up))
    };
    pick(ra[0], ra[1]).min(pick(rb[1], rb[0]))
}

/// [P^+, P^−] of a row of shares, and how many of them are non-zero (one pass over the row),
/// share k summed in lane k mod `W`, the lanes added in order at the end: `W = 1` is the
/// reference path's list order; the fast paths' `W = 4` breaks the chain of dependent
/// additions (measured: the flows were a seventh of the cached keep pass with one chain).
#[inline(always)]
fn flows<const W: usize>(row: &[f64]) -> ([f64; 2], u32) {
    let (mut inflow, mut outflow, mut flowing) = ([0.0; W], [0.0; W], 0);
    let mut shares = row.chunks_exact(W);
    for fs in &mut shares {
        for k in 0..W {
            inflow[k] += fs[k].max(0.0);
            outflow[k] += fs[k].min(0.0);
            flowing += (fs[k] != 0.0) as u32;
        }
    }
    for (k, &f) in shares.remainder().iter().enumerate() {
        inflow[k] += f.max(0.0);
        outflow[k] += f.min(0.0);
        flowing += (f != 0.0) as u32;
    }
    let add = |x: [f64; W]| x.into_iter().fold(0.0, |s, v| s + v);
    ([add(inflow), add(outflow)], flowing)
}

/// Particle a's bounds [lo, hi] of u = c_v T (at u_a = `ua`) over a and its neighbours `nb`:
/// c_v,a times the range of T for [`LimiterBounds::Field`], the range of u for
/// [`LimiterBounds::Evolved`] (the same numbers where c_v is one number: rounding c x is
/// monotone in x for c > 0). Minima and maxima are exact in any order, so every path gets the
/// same bounds; the fast paths' `W > 1` takes T's in `W` independent lanes, where the
/// reference's one chain of NaN-aware min/max was a quarter of the cached keep pass.
#[inline(always)]
pub(super) fn bounds<const W: usize>(
    c_v: &SpecificHeat,
    kind: LimiterBounds,
    t: &[f64],
    nb: &[u32],
    a: usize,
    ua: f64,
) -> [f64; 2] {
    let scale = match (kind, c_v.uniform()) {
        (LimiterBounds::Field, _) => Some(c_v.at(a)),
        (LimiterBounds::Evolved, uniform) => uniform,
    };
    match scale {
        Some(c) if c > 0.0 && W > 1 => {
            let (mut lo, mut hi) = ([t[a]; W], [t[a]; W]);
            let mut lists = nb.chunks_exact(W);
            for bs in &mut lists {
                for k in 0..W {
                    let x = at(t, bs[k] as usize);
                    lo[k] = if x < lo[k] { x } else { lo[k] };
                    hi[k] = if x > hi[k] { x } else { hi[k] };
                }
            }
            for (k, &b) in lists.remainder().iter().enumerate() {
                let x = at(t, b as usize);
                lo[k] = if x < lo[k] { x } else { lo[k] };
                hi[k] = if x > hi[k] { x } else { hi[k] };
            }
            let low = lo.into_iter().fold(t[a], |m, x| if x < m { x } else { m });
            let high = hi.into_iter().fold(t[a], |m, x| if x > m { x } else { m });
            [c * low, c * high]
        }
        Some(c) if c > 0.0 => {
            let (mut lo, mut hi) = (t[a], t[a]);
            for &b in nb {
                let tb = at(t, b as usize);
                lo = lo.min(tb);
                hi = hi.max(tb);
            }
            [c * lo, c * hi]
        }
        _ => {
            let (mut lo, mut hi) = (ua, ua);
            for &b in nb {
                let b = b as usize;
                let ub = c_v.at(b) * at(t, b);
                lo = lo.min(ub);
                hi = hi.max(ub);
            }
            [lo, hi]
        }
    }
}

/// [R^+, R^−] of a particle at u_a = `u` once `accepted` of rate went through: the `share`
/// of its room [Q^+, Q^−] = (bound − u_a)/dt − accepted (rate units, shares f = F/m_a;
/// clamped at 0, where round-off in what was accepted would flip its sign) over the inflow
/// and outflow [P^+, P^−] still held back. The first pass offers the whole room (`share` 1,
/// exact), later passes [`LATER_PASS_ROOM`](super::LATER_PASS_ROOM) of what is left.
#[inline(always)]
fn ratios(
    dt: f64,
    u: f64,
    [lo, hi]: [f64; 2],
    accepted: f64,
    [inflow, outflow]: [f64; 2],
    share: f64,
) -> [f64; 2] {
    let room_up = ((hi - u) / dt - accepted).max(0.0) * share;
    let room_down = ((lo - u) / dt - accepted).min(0.0) * share;
    [ratio(room_up, inflow), ratio(room_down, outflow)]
}

/// Particle a before the first pass, once its row of shares f_ab is kept in `row`: its state
/// (`bounds`, the range of u = c_v T over a and its neighbours at the stage's start, from
/// [`bounds`], and `unlimited`, the rate it gets if nothing is held back), and its ratios with
/// nothing accepted. `W`: the lanes of the row's sums ([`flows`]; 1 on the reference path).
#[inline(always)]
pub(crate) fn kept<const W: usize>(
    dt: f64,
    ua: f64,
    bounds: [f64; 2],
    row: &[f64],
    unlimited: f64,
) -> (Particle, [f64; 2]) {
    let ([inflow, outflow], flowing) = flows::<W>(row);
    let p = Particle {
        bounds,
        accepted: 0.0,
        unlimited,
        flowing,
        open: flowing > 0,
        cut: false,
    };
    (p, ratios(dt, ua, bounds, 0.0, [inflow, outflow], 1.0))
}

/// What [`kept`] gives particle a when its row of shares is all zero because Q is zero at a
/// and at every neighbour (a uniform neighbourhood, like the ring's field outside the
/// annulus), without the row: never limited, and a rate of +0 (what the cached unlimited sum
/// of such a row gives: its sums start at +0, and +0 + −0 = +0).
#[inline(always)]
pub(crate) fn without_flux(c_v: &SpecificHeat, t: &[f64], a: usize) -> (Particle, [f64; 2]) {
    let ua = c_v.at(a) * t[a];
    let p = Particle {
        bounds: [ua, ua],
        accepted: 0.0,
        unlimited: 0.0,
        flowing: 0,
        open: false,
        cut: false,
    };
    (p, [1.0; 2])
}

/// What one pass did over some rows.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Pass {
    /// Pairs still held back in part.
    pub(super) held: u64,
    /// Some share went through.
    pub(super) moved: bool,
}

impl Pass {
    pub(super) fn join(self, o: Pass) -> Pass {
        Pass {
            held: self.held + o.held,
            moved: self.moved || o.moved,
        }
    }
}

/// One limiter pass over particle a's row (`row`, the shares still held back, keeps what
/// this pass holds back): α from a's and its neighbours' ratios in `old`; updates a's state
/// `p` and returns a's ratios for the next pass. The row's pairs are taken `W` at a time, each
/// of the `W` lanes summing its own pairs, the lanes added in order at the end: `W = 1` is
/// the reference path's one pair at a time in list order; the fast path's `W = 4` gives the
/// CPU four independent chains of additions to overlap (the code stays mostly scalar: the
/// gather and the selects do not vectorise), its sums as deterministic, in another order.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn pass_particle<const W: usize>(
    c_v: f64,
    dt: f64,
    t: &[f64],
    nb: &[u32],
    a: usize,
    row: &mut [f64],
    p: &mut Particle,
    old: &[[f64; 2]],
) -> ([f64; 2], Pass) {
    if !p.open {
        // What the loop below gives for a row of zeros, without reading it.
        return ([1.0; 2], Pass::default());
    }
    let ra = old[a];
    let (mut through, mut inflow, mut outflow) = ([0.0; W], [0.0; W], [0.0; W]);
    let (mut held, mut moved_any) = ([0u64; W], [false; W]);
    // No branch on f: its sign and whether it is 0 vary from pair to pair, and a
    // mispredicted branch cost more than the gather (a zero share moves 0 and holds 0, the
    // same numbers as skipping it).
    let mut pair = |k: usize, g: &mut f64, rb: [f64; 2]| {
        let f = *g;
        let moved = alpha(f, ra, rb) * f;
        through[k] += moved;
        moved_any[k] |= moved != 0.0;
        let rest = f - moved;
        *g = rest;
        held[k] += (rest != 0.0) as u64;
        inflow[k] += rest.max(0.0);
        outflow[k] += rest.min(0.0);
    };
    let mut rows = row.chunks_exact_mut(W);
    let mut lists = nb.chunks_exact(W);
    for (fs, bs) in (&mut rows).zip(&mut lists) {
        let rb: [[f64; 2]; W] = std::array::from_fn(|k| at(old, bs[k] as usize));
        for (k, (g, rb)) in fs.iter_mut().zip(rb).enumerate() {
            pair(k, g, rb);
        }
    }
    let tail = rows.into_remainder().iter_mut().zip(lists.remainder());
    for (k, (g, &b)) in tail.enumerate() {
        pair(k, g, at(old, b as usize));
    }
    let add = |x: [f64; W]| x.into_iter().fold(0.0, |s, v| s + v);
    let pass = Pass {
        held: held.iter().sum(),
        moved: moved_any.iter().any(|&m| m),
    };
    p.accepted += add(through);
    p.cut = pass.held > 0;
    p.open = p.cut;
    let next = ratios(
        dt,
        c_v * t[a],
        p.bounds,
        p.accepted,
        [add(inflow), add(outflow)],
        super::LATER_PASS_ROOM,
    );
    (next, pass)
}

/// Whether a's row passes whole: a's and every neighbour's ratios are [1, 1], so every
/// α_ab = 1. Most rows of a run's field are such rows (measured on `ring_n128` at t = 50: 62%
/// in the first pass, 97% of the particles at [1, 1]): checking them reads a flag per
/// neighbour (`whole`: its ratios are [1, 1]), where the pass would read its ratios and read,
/// update and write the row's shares. The
/// result is the pass's own, bit for bit, for finite shares (a NaN share counts as flowing but
/// adds nothing to P^±; the run stops at such a field anyway, `check_finite`).
#[inline(always)]
pub(super) fn passes_whole(whole: &[bool], a: usize, nb: &[u32]) -> bool {
    // No early exit: where the first neighbour below 1 sits varies from row to row, and the
    // mispredicted exits cost more than the rest of the row's loads.
    whole[a] && nb.iter().fold(true, |all, &b| all & at(whole, b as usize))
}
