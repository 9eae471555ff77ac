//! What a limited stage takes from its start before the pair shares are kept: each
//! particle's range of u over its neighbourhood (the limiter's bounds) and, for the
//! [`super::damping`] of grid-scale extrema, each particle's extremum kind and damping sum.

use super::super::{Context, CHUNK};
use super::damping::{self, Damping};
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

/// The bounds, kinds and damping sums of every particle, `W` the lanes of the bounds
/// (1 on the reference path; the same numbers either way, minima and maxima being exact),
/// serially or in parallel. Returns whether any particle is an extremum that the damping
/// looks at (without one, or with β = 0, no damping sums are made and `sums` stays empty).
pub(super) fn stage_start<const W: usize>(
    ctx: &Context,
    t: &[f64],
    gradient: &[[f64; 3]],
    parallel: bool,
    bounds_out: &mut Vec<[f64; 2]>,
    kinds: &mut Vec<i8>,
    sums: &mut Vec<f64>,
) -> bool {
    let n = t.len();
    bounds_out.resize(n, [0.0; 2]);
    kinds.resize(n, 0);
    sums.clear();
    let any = if parallel {
        bounds_out
            .par_chunks_mut(CHUNK)
            .zip(kinds.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (bs, ks))| bounds_chunk::<W>(ctx, t, gradient, c * CHUNK, bs, ks))
            .reduce(|| false, |x, y| x | y)
    } else {
        bounds_chunk::<W>(ctx, t, gradient, 0, bounds_out, kinds)
    };
    let damped = any && ctx.checkerboard_damping > 0.0;
    if damped {
        sums.resize(n, 0.0);
        let kinds = &*kinds;
        let sum = |a: usize| match kinds[a] {
            0 => 0.0,
            _ => damping::relaxation_sum(ctx, kinds, a),
        };
        if parallel {
            sums.par_chunks_mut(CHUNK).enumerate().for_each(|(c, ss)| {
                for (i, s) in ss.iter_mut().enumerate() {
                    *s = sum(c * CHUNK + i);
                }
            });
        } else {
            for (a, s) in sums.iter_mut().enumerate() {
                *s = sum(a);
            }
        }
    }
    damped
}

simd_versions! {
    /// The bounds and [`damping::kind`] of the particles from `first`; whether any kind is
    /// not 0.
    fn bounds_chunk<const W: usize>(
        ctx: &Context,
        t: &[f64],
        gradient: &[[f64; 3]],
        first: usize,
        bounds_out: &mut [[f64; 2]],
        kinds: &mut [i8],
    ) -> bool {
        let (nl, c_v, h) = (ctx.neighbours, ctx.c_v, &ctx.set.h);
        let mut any = false;
        for (i, (b, k)) in bounds_out.iter_mut().zip(kinds.iter_mut()).enumerate() {
            let a = first + i;
            let ua = c_v.at(a) * t[a];
            *b = bounds::<W>(c_v, t, nl.of(a), a, ua);
            let g = gradient[a];
            let slope = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() * h[a] * c_v.at(a);
            *k = damping::kind(ua, *b, slope);
            any |= *k != 0;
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
    kinds: &'a [i8],
    sums: &'a [f64],
) -> StageStart<'a> {
    StageStart {
        bounds,
        damping: damped.then_some(Damping {
            beta: ctx.checkerboard_damping,
            dt,
            kinds,
            sums,
        }),
    }
}
