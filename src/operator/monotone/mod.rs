//! Monotone two first derivatives: flux-corrected transport (Zalesak 1979) on 2FD's own pair
//! fluxes, with a low-order flux of zero.
//!
//! 2FD's rate is a sum of antisymmetric pair fluxes: m_a du_a/dt = Σ_b F_ab with
//! F_ab = m_a m_b [Q_a·∇_a W_ab(h_a)/(Ω_a ρ_a²) + Q_b·∇_a W_ab(h_b)/(Ω_b ρ_b²)] = −F_ba. A
//! forward-Euler step of length dt (one stage of an explicit integrator) is limited pair by pair:
//! 1. the bounds u_a^max, u_a^min of u = c_v T at the start of the stage: c_v,a times the range
//!    of T over a and its neighbours for heat and radiation (T, E: the maximum principle of
//!    the field), the range of u itself for dust (ε − 1, whose [0, 1] the range of T would not
//!    keep where ρ varies; [`LimiterBounds`]);
//! 2. the inflow and outflow P_a^± = Σ_b max(F_ab, 0), Σ_b min(F_ab, 0), and the room left
//!    Q_a^± = m_a (u_a^max − u_a)/dt, m_a (u_a^min − u_a)/dt;
//! 3. R_a^± = min(1, Q_a^±/P_a^±), 1 where P_a^± = 0;
//! 4. α_ab = min(R_a^+, R_b^−) where F_ab > 0, min(R_a^−, R_b^+) otherwise: symmetric, so
//!    Σ m u is conserved exactly as by 2FD itself;
//! 5. m_a du_a/dt = Σ_b α_ab F_ab.
//!
//! The inflow that reaches a is at most R_a^+ P_a^+ ≤ Q_a^+, and the outflow at least Q_a^−,
//! so the stage ends inside [u_a^min, u_a^max] for any dt (to the round-off of the sums): a
//! discrete maximum principle without a smaller step.
//!
//! Zalesak's bound is the worst case (every outflow cut while every inflow arrives). 2FD's
//! pair fluxes are individually large and cancel in the sum, so on a smooth field one pass
//! already cuts most of them (a sine mode: 80% of the pairs, 18× the error). The limiter is
//! therefore iterated (Schär & Smolarkiewicz 1996; Kuzmin's iterative FCT): what a pass let
//! through is added to the rate, the room left is recomputed from it, and the fluxes still
//! held back are limited again, up to a given number of passes ([`DEFAULT_PASSES`]; the scene
//! key `operator.limiter_passes`) or until a pass lets nothing more
//! through. Every pass keeps the bound and the symmetry of α, so the stage stays bounded and
//! conservative. A later pass offers only a share ([`LATER_PASS_ROOM`], a half) of the room
//! left: the first pass frees what Zalesak's worst case held back needlessly, the second
//! lets the rest through only as far as half-way to the bounds, so that a stage does not
//! fill every particle's range to its edge where 2FD's disorder and jump noise would take it.
//!
//! A particle whose shares all went through by the last pass gets the unlimited rate (2FD's,
//! plus artificial conductivity's where the scene adds it, plus its damped shares where it
//! has any, [`damping`]) bit for bit (each path returns its own unlimited sum). Everything here is divided by m_a (the shares
//! f_ab = F_ab/m_a that 2FD's divergence pass sums), which leaves every R and α unchanged.
//!
//! Artificial conductivity, where the scene adds it, is limited with 2FD: its pair terms are
//! antisymmetric fluxes too, so they join f_ab before step 2 (it damps every mode everywhere;
//! [`damping`] damps only the grid-scale extrema that 2FD cannot see, its checkerboard).
//!
//! Why this form (`verification/monotonicity.md` has the measurements): a linear stencil
//! cannot be monotone for κ_⊥ = 0 (Huang 2015), so the limiter is nonlinear; a zero low-order
//! flux adds no diffusion across the field, unlike a Brookshaw-type low-order flux, and keeps
//! 2FD's stable step. The cost is 8 bytes per pair and, per rate evaluation, one pass that
//! keeps the pair fluxes plus a light pass (two gathers per pair) per limiter pass: measured
//! (BENCHMARKS.md §8) 1.3–1.5× an unlimited step on the fly, 3.3–4× over the cache, whose
//! unlimited rate is much cheaper (a cached row whose Q is zero at a and every neighbour is
//! skipped, [`without_flux`]). The bounds (and the damping's candidates) take a pass of their
//! own before the keep pass (`start.rs`: 7% of a limited ring run over the cache).

use super::artificial;
use super::two_first_derivatives::{self, DivergenceLanes};
use super::{Context, FastForm, Form, Rates, CHUNK};
use crate::kernel::Kernel;
use crate::lanes::{gather_sum_each, Packed, PairSink};
use crate::physics::SpecificHeat;
use crate::simd::simd_versions;
pub use damping::DEFAULT_CHECKERBOARD_DAMPING;
pub(crate) use over_cache::over_cache;
use rayon::prelude::*;
pub(crate) use row::{kept, without_flux, Particle};
use row::{pass_particle, passes_whole, Pass};
use start::{stage_start, start_of};
pub(crate) use start::{DampingScratch, StageStart};

mod damping;
mod over_cache;
mod row;
mod start;

/// Limiter passes at most per rate evaluation unless a scene says otherwise; each lets through
/// a share of what the last one held back. Measured (`verification/monotonicity.md`): one pass
/// holds back 80% of a sine mode's pairs (l1 18× 2FD's), two 3% (l1 +0.5%, the second pass
/// offering [`LATER_PASS_ROOM`]); passes beyond two change the ring's and the slab's l1 by
/// under 1% and cost 10% of a step each.
pub const DEFAULT_PASSES: usize = 2;

/// The limiter's memory: 8 bytes per neighbour pair (the held shares) and this many per
/// particle (its state, two sets of ratios, the flags, the stage start's bounds, and the
/// damping's extremum and sum).
pub const BYTES_PER_PARTICLE: f64 = 112.0 + 16.0 + DampingScratch::BYTES_PER_PARTICLE;

/// The most passes a scene may ask for (more change nothing measurable).
pub const MAX_PASSES: usize = 16;

/// The share of the room left that each pass after the first may fill (the first fills
/// all of it). Any share in [0, 1] keeps the bounds (a smaller room only lets less through):
/// 0 is one pass, 1 the plain iteration. Measured (`verification/monotonicity.md`, 2D,
/// n = 64 unless said), l1 against the plain iteration: the 30° slab 0.00399 against
/// 0.02853 (unlimited 2FD 0.02541), the ring 0.00638 against 0.00697, the jittered ring
/// (0.2, n = 128) 0.0105 against 0.0150, the sine mode 0.001956 against 0.001946 (+0.5%):
/// a half clips what 2FD's noise would add near the bounds and leaves smooth fields
/// almost alone; 0.4 clips the sine mode by 2.6%, 0.6 helps the slab half as much.
pub const LATER_PASS_ROOM: f64 = 0.5;

/// Whose local range the limiter keeps each particle in: the operator's field T, or the
/// evolved variable u = c_v T. The two are the same where c_v is one number (heat).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LimiterBounds {
    /// T_a stays within the range of T over a and its neighbours: the maximum principle of
    /// ρ c_v ∂T/∂t = ∇·(K∇T) for T (heat's T; radiation's E, whose ξ = E/ρ has no maximum
    /// principle where ρ varies). Particle a's bounds of u are c_v,a times T's range.
    #[default]
    Field,
    /// u_a = c_v,a T_a stays within the range of u (dust's ε − 1): what keeps 0 ≤ ε ≤ 1 where ρ
    /// varies, and T's range would not (a denser neighbour's T = (ε − 1)ρc_s² can lie below
    /// −ρ_a c_s², which is ε_a < 0).
    Evolved,
}

/// What the limiter did in one rate evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LimiterCount {
    /// Directed pairs (a, b) with a non-zero flux.
    pub pairs: u64,
    /// Those whose flux the limiter reduced (held back in part after the last pass).
    pub limited: u64,
}

impl LimiterCount {
    /// Adds another evaluation's counts.
    pub fn add(&mut self, other: LimiterCount) {
        self.pairs += other.pairs;
        self.limited += other.limited;
    }

    /// limited / pairs, or 0 when no pair had a flux.
    pub fn fraction(&self) -> f64 {
        if self.pairs == 0 {
            0.0
        } else {
            self.limited as f64 / self.pairs as f64
        }
    }
}

/// Fast-path storage, kept between evaluations so a run allocates it once.
#[derive(Clone, Debug, Default)]
pub(crate) struct LimiterScratch {
    /// The share f_ab still held back, for every entry of the neighbour list, in its order.
    held: Vec<f64>,
    /// Each particle's state.
    particles: Vec<Particle>,
    /// Each particle's [R^+, R^−], and the next pass's (its neighbours read the old ones).
    ratios: [Vec<[f64; 2]>; 2],
    /// Q is zero at the particle, for the cached path's rows without flux
    /// ([`without_flux`]), kept here so an evaluation does not allocate it.
    pub(crate) still: Vec<bool>,
    /// The particle's first ratios are [1, 1]: the first pass's test of a whole row reads a
    /// byte per neighbour instead of its two ratios.
    whole: Vec<bool>,
    /// Each particle's range of u over its neighbourhood at the stage's start.
    bounds: Vec<[f64; 2]>,
    /// The damping's per-particle numbers ([`damping`]).
    damping: DampingScratch,
}

/// The passes over `ratios` (the particles' ratios, and room for the next pass's):
/// `each_pass(old, new, first)` runs one pass over every particle and reports it (`first`:
/// the first pass). Returns the pairs still held back after the last pass.
fn iterate(
    max_passes: usize,
    state: &mut [Vec<[f64; 2]>; 2],
    mut each_pass: impl FnMut(&[[f64; 2]], &mut [[f64; 2]], bool) -> Pass,
) -> u64 {
    let mut held = 0;
    for i in 0..max_passes.max(1) {
        let [old, new] = state;
        let pass = each_pass(old, new, i == 0);
        state.swap(0, 1);
        held = pass.held;
        if pass.held == 0 || !pass.moved {
            break;
        }
    }
    held
}

/// Reference path: 2FD's reference passes for Q, then the limiter one pair at a time, in list
/// order, serially. `out.magnitude` keeps 2FD's round-off scale.
pub(crate) fn reference<F: Form>(
    form: F,
    ctx: &Context,
    t: &[f64],
    dt: f64,
    max_passes: usize,
    out: &mut Rates,
) -> LimiterCount {
    two_first_derivatives::reference(form, ctx, t, out);
    if let Some(ac) = ctx.artificial {
        ac.add_reference(form, ctx, t, out);
    }
    let (n, nl, c_v) = (t.len(), ctx.neighbours, ctx.c_v);
    let (q, unlimited) = (&out.flux, &out.du_dt);
    let mut held = vec![0.0; nl.pairs()];
    let mut particles = Vec::with_capacity(n);
    let mut ratios = [Vec::with_capacity(n), vec![[1.0; 2]; n]];
    let (mut bounds, mut scratch) = (Vec::new(), DampingScratch::default());
    let damped = stage_start::<1>(ctx, t, &out.gradient, false, &mut bounds, &mut scratch);
    let start = start_of(ctx, dt, damped, &bounds, &scratch);
    for a in 0..n {
        let row = &mut held[nl.offsets[a]..nl.offsets[a + 1]];
        for (g, &b) in row.iter_mut().zip(nl.of(a)) {
            let b = b as usize;
            let [ta, tb] = two_first_derivatives::divergence_term(form, ctx, &q[a], &q[b], a, b);
            *g = ta + tb;
            if let Some(ac) = ctx.artificial {
                *g += ac.conduction_term(form, ctx, a, b, t[a] - t[b]);
            }
        }
        let unlimited = start.damped(ctx, t, a, row, unlimited[a]);
        let (p, r) = kept::<1>(dt, c_v.at(a) * t[a], bounds[a], row, unlimited);
        particles.push(p);
        ratios[0].push(r);
    }
    let limited = iterate(max_passes, &mut ratios, |old, new, _| {
        let mut total = Pass::default();
        for a in 0..n {
            let row = &mut held[nl.offsets[a]..nl.offsets[a + 1]];
            let (r, pass) =
                pass_particle::<1>(c_v.at(a), dt, t, nl.of(a), a, row, &mut particles[a], old);
            new[a] = r;
            total = total.join(pass);
        }
        total
    });
    for (d, p) in out.du_dt.iter_mut().zip(&particles) {
        *d = if p.cut { p.accepted } else { p.unlimited };
    }
    LimiterCount {
        pairs: particles.iter().map(|p| p.flowing as u64).sum(),
        limited,
    }
}

/// The neighbour-list entries of each chunk of [`CHUNK`] particles, as disjoint slices.
fn rows_by_chunk<'a>(held: &'a mut [f64], offsets: &[usize]) -> Vec<&'a mut [f64]> {
    let n = offsets.len() - 1;
    let mut rest = held;
    let mut pieces = Vec::with_capacity(n.div_ceil(CHUNK));
    for first in (0..n).step_by(CHUNK) {
        let end = (first + CHUNK).min(n);
        let (piece, tail) = std::mem::take(&mut rest).split_at_mut(offsets[end] - offsets[first]);
        pieces.push(piece);
        rest = tail;
    }
    pieces
}

/// Fast path: 2FD's gradient and flux passes, one lane pass that keeps every f_ab (and 2FD's
/// unlimited sum), then the limiter passes ([`limit_kept`]).
pub(crate) fn fast<K: Kernel>(
    form: FastForm<K>,
    ctx: &Context,
    t: &[f64],
    dt: f64,
    max_passes: usize,
    out: &mut Rates,
) -> LimiterCount {
    let tables = two_first_derivatives::gradient_and_flux_fast(form, ctx, t, out);
    let Rates {
        flux,
        gradient,
        du_dt,
        limiter,
        ..
    } = out;
    let q = &*flux;
    let count = limit_kept(
        ctx,
        t,
        gradient,
        dt,
        max_passes,
        du_dt,
        limiter,
        // Two instances: the artificial-conductivity branch in the loop, even untaken, made
        // the plain one 2.6× slower (measured, 2D 1e5 on the Xeon).
        |start, first, o, r, rows| {
            if ctx.artificial.is_some() {
                keep_chunk::<K, WithArtificial>(
                    form.0, ctx, &tables, q, t, dt, start, first, o, r, rows,
                )
            } else {
                keep_chunk::<K, NoArtificial>(
                    form.0, ctx, &tables, q, t, dt, start, first, o, r, rows,
                )
            }
        },
    );
    out.tables = tables;
    count
}

/// The fast paths' limiter (on the fly, and over the cached pair data,
/// [`super::cached`]), from 2FD's first pass (`gradient`, G): the bounds at the stage's
/// start ([`StageStart`]), then
/// `keep(start, first, particles, ratios, rows)` fills, for the chunk of [`CHUNK`] particles
/// from `first`, each particle's row of shares (its entries of the neighbour list, damped
/// shares included, [`StageStart::damped`]), its state and first ratios ([`kept`]); then the
/// limiter passes, rayon over particle chunks, and the rate into `du_dt`. Every sum runs over one particle's row in a
/// fixed order (the passes' four lanes), so the result is the same for any thread count.
#[allow(clippy::too_many_arguments)]
pub(crate) fn limit_kept(
    ctx: &Context,
    t: &[f64],
    gradient: &[[f64; 3]],
    dt: f64,
    max_passes: usize,
    du_dt: &mut [f64],
    storage: &mut LimiterScratch,
    keep: impl Fn(&StageStart, usize, &mut [Particle], &mut [[f64; 2]], &mut [f64]) + Sync,
) -> LimiterCount {
    let mut scratch = std::mem::take(storage);
    let (n, nl, c_v) = (t.len(), ctx.neighbours, ctx.c_v);
    scratch.held.resize(nl.pairs(), 0.0);
    scratch.particles.resize(n, Particle::default());
    for r in &mut scratch.ratios {
        r.resize(n, [1.0; 2]);
    }
    let (mut bounds, mut damping) = (
        std::mem::take(&mut scratch.bounds),
        std::mem::take(&mut scratch.damping),
    );
    let damped = stage_start::<4>(ctx, t, gradient, true, &mut bounds, &mut damping);
    let start = start_of(ctx, dt, damped, &bounds, &damping);
    scratch
        .particles
        .par_chunks_mut(CHUNK)
        .zip(scratch.ratios[0].par_chunks_mut(CHUNK))
        .zip(rows_by_chunk(&mut scratch.held, &nl.offsets))
        .enumerate()
        .for_each(|(c, ((o, r), rows))| keep(&start, c * CHUNK, o, r, rows));
    (scratch.bounds, scratch.damping) = (bounds, damping);
    scratch.whole.resize(n, false);
    let ratios = &scratch.ratios[0];
    scratch
        .whole
        .par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, w)| {
            for (i, w) in w.iter_mut().enumerate() {
                *w = ratios[c * CHUNK + i] == [1.0; 2];
            }
        });
    let (held, particles, whole) = (&mut scratch.held, &mut scratch.particles, &scratch.whole);
    let limited = iterate(max_passes, &mut scratch.ratios, |old, new, first_pass| {
        let whole = first_pass.then_some(whole.as_slice());
        particles
            .par_chunks_mut(CHUNK)
            .zip(new.par_chunks_mut(CHUNK))
            .zip(rows_by_chunk(held, &nl.offsets))
            .enumerate()
            .map(|(c, ((p, r), rows))| {
                pass_chunk(c_v, dt, t, nl, old, c * CHUNK, p, r, rows, whole)
            })
            .reduce(Pass::default, Pass::join)
    });
    let state = &scratch.particles;
    du_dt
        .par_iter_mut()
        .zip(state.par_iter())
        .for_each(|(d, p)| *d = if p.cut { p.accepted } else { p.unlimited });
    let pairs = state.iter().map(|p| p.flowing as u64).sum();
    *storage = scratch;
    LimiterCount { pairs, limited }
}

/// Keeps a's shares f_ab = ta + tb in its row.
struct Keep<'a>(&'a mut [f64]);

impl PairSink<2> for Keep<'_> {
    #[inline(always)]
    fn put(&mut self, k: usize, t: &[f64; 2]) {
        if let Some(f) = self.0.get_mut(k) {
            *f = t[0] + t[1];
        }
    }
}

/// Whether [`keep_chunk`] adds artificial conductivity's pair terms, as a type so that each
/// case is compiled on its own.
trait ArtificialTerms {
    const ON: bool;
}

/// With artificial conductivity's pair terms.
struct WithArtificial;

impl ArtificialTerms for WithArtificial {
    const ON: bool = true;
}

/// 2FD's pair terms alone.
struct NoArtificial;

impl ArtificialTerms for NoArtificial {
    const ON: bool = false;
}

simd_versions! {
    #[allow(clippy::too_many_arguments)]
    fn keep_chunk<K: Kernel, A: ArtificialTerms>(
        kern: crate::kernel::Normalised<K>,
        ctx: &Context,
        tab: &super::KernelTables,
        q: &[[f64; 3]],
        t: &[f64],
        dt: f64,
        start: &StageStart,
        first: usize,
        out: &mut [Particle],
        out_ratios: &mut [[f64; 2]],
        rows: &mut [f64],
    ) {
        let offsets = &ctx.neighbours.offsets;
        let base = offsets[first];
        for (i, o) in out.iter_mut().enumerate() {
            let a = first + i;
            let nb = ctx.neighbours.of(a);
            let row = &mut rows[offsets[a] - base..offsets[a + 1] - base];
            let pair = DivergenceLanes::of(kern, ctx, tab, q, a);
            let lanes = Packed { pair, records: &tab.records };
            // The same sum as 2FD's divergence pass: the unlimited rate bit for bit.
            let [sa, sb] = gather_sum_each(nb, &lanes, &mut Keep(row));
            let mut unlimited = sa + sb;
            if let (true, Some(ac)) = (A::ON, ctx.artificial) {
                // Its pair terms join the limited shares; the sum is the unlimited term's own.
                unlimited += artificial::add_to_row(ac, FastForm(kern), ctx, t, a, row);
            }
            let unlimited = start.damped(ctx, t, a, row, unlimited);
            let ua = ctx.c_v.at(a) * t[a];
            (*o, out_ratios[i]) = kept::<4>(dt, ua, start.bounds[a], row, unlimited);
        }
    }
}

simd_versions! {
    #[allow(clippy::too_many_arguments)]
    fn pass_chunk(
        c_v: &SpecificHeat,
        dt: f64,
        t: &[f64],
        nl: &crate::neighbours::NeighbourList,
        old: &[[f64; 2]],
        first: usize,
        particles: &mut [Particle],
        new: &mut [[f64; 2]],
        rows: &mut [f64],
        whole: Option<&[bool]>,
    ) -> Pass {
        let base = nl.offsets[first];
        let mut total = Pass::default();
        for (i, (p, r)) in particles.iter_mut().zip(new.iter_mut()).enumerate() {
            let a = first + i;
            let row = &mut rows[nl.offsets[a] - base..nl.offsets[a + 1] - base];
            let (c, nb) = (c_v.at(a), nl.of(a));
            // In the first pass, where it was measured (6% of the passes' time, same-run A/B
            // on `ring_n128`); later passes are over the fewer rows still open, each holding
            // some share back.
            if whole.is_some_and(|w| p.open && passes_whole(w, a, nb)) {
                // What pass_particle finds for such a row, without its shares: every α is
                // 1, so every share goes through (α f = f, nothing held) and the rate is the
                // unlimited sum; some share moved, since an open row holds a non-zero one.
                p.cut = false;
                p.open = false;
                *r = [1.0; 2];
                total.moved = true;
                continue;
            }
            let (next, pass) = pass_particle::<4>(c, dt, t, nb, a, row, p, old);
            *r = next;
            total = total.join(pass);
        }
        total
    }
}
