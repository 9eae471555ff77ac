//! What a limited stage takes from its start before the pair shares are kept: each
//! particle's range of u over its neighbourhood (the limiter's bounds) and, for the
//! [`super::damping`] of grid-scale extrema, each particle's extremum kind and damping sum.

use super::super::{Context, CHUNK};
use super::damping::{self, Damping, Extremum};
use super::row::bounds;
use crate::simd::simd_versions;
use rayon::prelude::*;

/// What the keep pass reads besides the shares: each particle's bounds at the stage's start,
/// and the damping of grid-scale extrema where the context asks for it.
#[derive(Clone, Copy)]
pub(crate) struct StageStart<'a> {
    /// [u^min, u^max] over each particle's neighbourhood.
    pub bounds: &'a [[f64; 2]],
    /// `None` where `checkerboard_damping` is 0.
    pub damping: Option<Damping<'a>>,
}

impl StageStart<'_> {
    /// Adds a's damped shares to its row of shares and returns `unlimited` with their sum
    /// (unchanged, bit for bit, where a has none).
    #[inline(always)]
    pub(crate) fn damped(
        &self,
        ctx: &Context,
        t: &[f64],
        a: usize,
        row: &mut [f64],
        unlimited: f64,
    ) -> f64 {
        match self.damping {
            Some(d) if d.sums[a] != 0.0 => unlimited + d.add_to_row(ctx, t, a, row),
            _ => unlimited,
        }
    }

    /// Whether a's row has damped shares.
    #[inline(always)]
    pub(crate) fn has_damping(&self, a: usize) -> bool {
        self.damping.is_some_and(|d| d.sums[a] != 0.0)
    }
}

/// The damping's per-particle numbers, kept between evaluations so a run allocates them once.
#[derive(Clone, Debug, Default)]
pub(crate) struct DampingScratch {
    /// Each particle's extremum (first only whether it is a candidate, as its kind).
    extrema: Vec<Extremum>,
    /// Each particle's damping sum S.
    sums: Vec<f64>,
}

impl DampingScratch {
    /// The bytes per particle it holds while damping acts.
    pub(crate) const BYTES_PER_PARTICLE: f64 = 16.0 + 8.0;
}

/// Runs `body(a, &mut out[a], buffer)` for every particle, serially or in parallel, each
/// chunk of [`CHUNK`] particles with a buffer of its own (allocated once per chunk, and only
/// if `body` uses it).
fn each<T: Send>(
    out: &mut [T],
    parallel: bool,
    body: impl Fn(usize, &mut T, &mut Vec<f64>) + Sync,
) {
    let chunk = |c: usize, o: &mut [T]| {
        let mut buffer = Vec::new();
        for (i, x) in o.iter_mut().enumerate() {
            body(c * CHUNK + i, x, &mut buffer);
        }
    };
    if parallel {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, o)| chunk(c, o));
    } else {
        chunk(0, out);
    }
}

/// The bounds of every particle, `W` the lanes of the bounds (1 on the reference path; the
/// same numbers either way, minima and maxima being exact), serially or in parallel, and,
/// where β > 0 and some particle is a damping candidate ([`damping::candidate`]), every
/// particle's [`Extremum`] and damping sum. Returns whether the damping acts in this stage (otherwise
/// `scratch` is not read).
pub(super) fn stage_start<const W: usize>(
    ctx: &Context,
    t: &[f64],
    gradient: &[[f64; 3]],
    parallel: bool,
    bounds_out: &mut Vec<[f64; 2]>,
    scratch: &mut DampingScratch,
) -> bool {
    let n = t.len();
    bounds_out.resize(n, [0.0; 2]);
    let extrema = &mut scratch.extrema;
    extrema.resize(n, Extremum::default());
    let look = ctx.checkerboard_damping > 0.0;
    let any = if parallel {
        bounds_out
            .par_chunks_mut(CHUNK)
            .zip(extrema.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (bs, es))| bounds_chunk::<W>(ctx, t, gradient, look, c * CHUNK, bs, es))
            .reduce(|| false, |x, y| x | y)
    } else {
        bounds_chunk::<W>(ctx, t, gradient, look, 0, bounds_out, extrema)
    };
    if !any {
        return false;
    }
    // A candidate's extremum reads the field and the geometry only, not the others', so the
    // candidates are replaced in place.
    each(extrema, parallel, |a, e, k| {
        if e.kind != 0 {
            *e = damping::aligned_kind(ctx, t, a, k);
        }
    });
    let extrema = &*extrema;
    scratch.sums.resize(n, 0.0);
    each(&mut scratch.sums, parallel, |a, s, _| {
        *s = damping::relaxation_sum(ctx, extrema, t, a);
    });
    true
}

simd_versions! {
    /// The bounds of the particles from `first`, and where `look` (the damping is on) each
    /// candidate's extremum marked by kind 1; whether any is a candidate.
    fn bounds_chunk<const W: usize>(
        ctx: &Context,
        t: &[f64],
        gradient: &[[f64; 3]],
        look: bool,
        first: usize,
        bounds_out: &mut [[f64; 2]],
        extrema: &mut [Extremum],
    ) -> bool {
        let (nl, c_v, h) = (ctx.neighbours, ctx.c_v, &ctx.set.h);
        let mut any = false;
        for (i, (b, e)) in bounds_out.iter_mut().zip(extrema.iter_mut()).enumerate() {
            let a = first + i;
            let ua = c_v.at(a) * t[a];
            *b = bounds::<W>(c_v, ctx.limiter_bounds, t, nl.of(a), a, ua);
            let g = gradient[a];
            let slope = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() * h[a] * c_v.at(a);
            let candidate = look && damping::candidate(ua, *b, slope);
            *e = Extremum { kind: candidate as i8, most: 0.0 };
            any |= candidate;
        }
        any
    }
}

/// The keep pass's inputs from [`stage_start`]'s output (`damped`: its result).
pub(super) fn start_of<'a>(
    ctx: &Context,
    dt: f64,
    damped: bool,
    bounds: &'a [[f64; 2]],
    scratch: &'a DampingScratch,
) -> StageStart<'a> {
    StageStart {
        bounds,
        damping: damped.then_some(Damping {
            beta: ctx.checkerboard_damping,
            dt,
            extrema: &scratch.extrema,
            sums: &scratch.sums,
        }),
    }
}
