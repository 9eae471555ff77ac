//! The cached operator: a fixed particle set never changes its positions, h, ρ, Ω or
//! neighbours, so every kernel value and gradient, and for a fixed K every pair coefficient,
//! is the same at every rate evaluation of a run. This computes them once and turns a rate
//! evaluation into streaming sums over stored pair data aligned with the neighbour list
//! (docs/theory.md §12):
//!
//! - **Pairwise** (Brookshaw, Español–Revenga, direct, each with the artificial conductivity
//!   when the scene has it): the off-diagonal entries L_ab of the assembled operator, one f64
//!   per pair, and du_a/dt = (1/m_a) Σ_b L_ab (T_b − T_a). This is a sparse matrix–vector
//!   product whose pattern is the neighbour list itself (u32 indices, compressed rows), in
//!   the difference form: L's rows sum to zero, so the diagonal is not stored, and the
//!   round-off scales with T_b − T_a as on the on-the-fly paths, not with T.
//! - **Two first derivatives**: per pair the gradient's vector w_ab r̂_ab and the
//!   divergence's vector v_ab r̂_ab, in two arrays so that each of the two passes streams
//!   only its own ν f64 per pair; K applied per evaluation, so a variable or T-dependent
//!   K is served too and the gradient G and flux Q come out for the snapshots. In 3D this
//!   is 48 B per pair against the 403 entries per row (≈ 7 per pair, 12 B each) of the
//!   assembled 2FD matrix, which couples neighbours of neighbours.
//!
//! Each particle's sum runs over its neighbours in the fixed lane order of
//! [`crate::lanes::sum_lanes`] (eight partial sums, so the additions do not wait on each
//! other), rayon over chunks of particles, so the result does not depend on the thread count. The stored numbers are the
//! operators' own pair functions on the fast kernel forms (the assembly's entries, from
//! [`crate::assemble::pair_entries`], and 2FD's pair numbers): the cached rate agrees with
//! the reference path to the same round-off bound as the on-the-fly fast path
//! (`tests/operators.rs`).

use super::two_first_derivatives::geometry_numbers;
use super::{parallel, Context, FastForm, OperatorName, Pair, Rates};
use crate::conductivity::apply;
use crate::error::{Error, Result};
use crate::kernel::{with_kernel, Normalised};
use crate::lanes::sum_lanes;
use crate::simd::simd_versions;
use crate::CodePath;
use std::fmt;
use std::str::FromStr;

/// The scene's `[operator] cache`: compute what the particles never change once.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CacheMode {
    /// Cache where it can serve the run and fits the memory budget.
    #[default]
    Auto,
    /// Always cache; refuse a scene it cannot serve.
    On,
    /// Evaluate every pair on the fly.
    Off,
}

impl CacheMode {
    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            CacheMode::Auto => "auto",
            CacheMode::On => "on",
            CacheMode::Off => "off",
        }
    }
}

impl fmt::Display for CacheMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for CacheMode {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(CacheMode::Auto),
            "on" => Ok(CacheMode::On),
            "off" => Ok(CacheMode::Off),
            _ => Err(format!(
                "unknown cache mode `{s}`; expected auto, on or off"
            )),
        }
    }
}

/// Why an operator and conductivity cannot be cached, or `None` when they can. `fixed_k`
/// says whether K stays the same for the whole run (false for K(T)).
pub fn cannot_cache(op: OperatorName, fixed_k: bool, artificial: bool) -> Option<String> {
    refusal(CodePath::Fast, op, fixed_k, artificial)
}

/// Why the cache cannot serve a run's evaluations, or None: the one rule behind
/// `[operator] cache = "on"`'s refusal, the automatic choice ([`crate::plan`]) and
/// [`crate::step::Diffusion::enable_cache`]. The reference path is the definition and
/// evaluates every pair; the pairwise operators fold K into their coefficients, so only 2FD
/// caches under a K that follows the field; 2FD's cache holds no artificial-conductivity
/// term. Monotone stages limit the pair fluxes that 2FD's cache gives
/// ([`CachedOperator::limited_rate`]), so they take the cache too.
pub fn refusal(
    path: CodePath,
    op: OperatorName,
    fixed_k: bool,
    artificial: bool,
) -> Option<String> {
    if path == CodePath::Reference {
        return Some(
            "the reference path evaluates every pair on the fly (it is the definition)".into(),
        );
    }
    match op {
        OperatorName::TwoFirstDerivatives if artificial => Some(
            "two_first_derivatives with artificial conductivity is evaluated on the fly (the cache stores 2FD's pair geometry only)".into(),
        ),
        OperatorName::TwoFirstDerivatives => None,
        _ if !fixed_k => Some(format!(
            "{op} folds K into its pair coefficients, which a K that follows the field (K(T), radiation, dust) changes at every evaluation (two_first_derivatives caches its geometry and applies K per evaluation)"
        )),
        _ => None,
    }
}

/// Bytes of the cache of `op` for `particles` particles with `neighbours` each (self
/// excluded) in `dim` dimensions, from counts alone: what `check` and the memory budget use.
pub fn predicted_bytes(op: OperatorName, dim: usize, particles: f64, neighbours: f64) -> f64 {
    let pairs = particles * neighbours;
    match op {
        OperatorName::TwoFirstDerivatives => pairs * 16.0 * dim as f64 + particles * 24.0,
        _ => pairs * 8.0 + particles * 8.0,
    }
}

/// The stored pair data.
#[derive(Clone, Debug)]
enum Stored {
    /// L_ab in neighbour-list order, and 1/m_a.
    Pairwise {
        entries: Vec<f64>,
        inv_mass: Vec<f64>,
    },
    /// Per pair, ν f64 each: the gradient's w_ab r̂_ab with w_ab = m_b F_a/(Ω_a ρ_a), and the
    /// divergence's v_ab r̂_ab with v_ab = m_b F_b/(Ω_b ρ_b²) (the weight of Q_b); per
    /// particle c_a = Σ_b m_b F_a r̂_ab/(Ω_a ρ_a²) (the weight of Q_a).
    TwoFirst {
        gradient: Vec<f64>,
        divergence: Vec<f64>,
        own: Vec<[f64; 3]>,
    },
}

/// An operator's pair data for one fixed particle set (and, for the pairwise operators, one
/// fixed K).
#[derive(Clone, Debug)]
pub struct CachedOperator {
    op: OperatorName,
    dim: usize,
    stored: Stored,
}

impl CachedOperator {
    /// Computes the pair data of `op` on `ctx` (fast kernel forms, in parallel).
    pub fn new(op: OperatorName, ctx: &Context) -> Result<CachedOperator> {
        super::check(op, ctx)?;
        if let Some(why) = cannot_cache(op, true, ctx.artificial.is_some()) {
            return Err(Error::Operator(why));
        }
        let set = ctx.set;
        let dim = set.dim();
        let stored = match op {
            OperatorName::TwoFirstDerivatives => with_kernel!(ctx.kernel, K => {
                two_first(FastForm(Normalised::<K>::new(dim)), ctx)
            }),
            _ => Stored::Pairwise {
                entries: crate::assemble::pair_entries(op, CodePath::Fast, ctx)?,
                inv_mass: set.mass.iter().map(|m| 1.0 / m).collect(),
            },
        };
        Ok(CachedOperator { op, dim, stored })
    }

    /// The operator it caches.
    pub fn operator(&self) -> OperatorName {
        self.op
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        match &self.stored {
            Stored::Pairwise { entries, inv_mass } => 8 * (entries.len() + inv_mass.len()),
            Stored::TwoFirst {
                gradient,
                divergence,
                own,
            } => 8 * (gradient.len() + divergence.len()) + 24 * own.len(),
        }
    }

    /// What it stores, for `check` and the summary.
    pub fn describe(&self) -> String {
        match &self.stored {
            Stored::Pairwise { .. } => format!(
                "{}'s pair coefficients L_ab over the neighbour list (1 f64 per pair)",
                self.op
            ),
            Stored::TwoFirst { .. } => format!(
                "2FD's pair gradient and divergence vectors ({} f64 per pair), K applied per evaluation",
                2 * self.dim
            ),
        }
    }

    /// du/dt of `t` into `out` (and G, Q for 2FD). `ctx` must be the particles and neighbours
    /// the cache was built on; its K is applied for 2FD (the pairwise operators hold theirs).
    pub fn rate(&self, ctx: &Context, t: &[f64], out: &mut Rates) -> Result<()> {
        let n = ctx.set.len();
        if t.len() != n || ctx.neighbours.len() != n {
            return Err(Error::Operator(format!(
                "cached rate: field has {} values, neighbour list {} rows, for {n} particles",
                t.len(),
                ctx.neighbours.len()
            )));
        }
        out.du_dt.resize(n, 0.0);
        out.magnitude.clear();
        let nb = ctx.neighbours;
        match &self.stored {
            Stored::Pairwise { entries, inv_mass } => {
                if entries.len() != nb.pairs() {
                    return Err(Error::Operator(
                        "cached rate: the neighbour list is not the one the cache was built on"
                            .into(),
                    ));
                }
                parallel(&mut out.du_dt, |start, o| {
                    pairwise_chunk(nb, entries, inv_mass, t, start, o)
                });
            }
            Stored::TwoFirst {
                gradient,
                divergence,
                own,
            } => {
                no_artificial_beside_two_first(ctx)?;
                if gradient.len() != self.dim * nb.pairs() {
                    return Err(Error::Operator(
                        "cached rate: the neighbour list is not the one the cache was built on"
                            .into(),
                    ));
                }
                let data = (gradient.as_slice(), divergence.as_slice(), own.as_slice());
                match self.dim {
                    1 => two_first_rate::<1>(ctx, data, t, out),
                    2 => two_first_rate::<2>(ctx, data, t, out),
                    _ => two_first_rate::<3>(ctx, data, t, out),
                }
            }
        }
        Ok(())
    }

    /// 2FD's gradient G of `t` into `out.gradient` from the stored gradient vectors (the
    /// radiation model's ∇E, streamed instead of evaluated on the fly); None when this cache
    /// is not 2FD's. It is the first pass of [`Self::rate`], so the same numbers.
    pub fn gradient(&self, ctx: &Context, t: &[f64], out: &mut Rates) -> Option<Result<()>> {
        let Stored::TwoFirst { gradient, .. } = &self.stored else {
            return None;
        };
        let n = ctx.set.len();
        if t.len() != n
            || ctx.neighbours.len() != n
            || gradient.len() != self.dim * ctx.neighbours.pairs()
        {
            return Some(Err(Error::Operator(
                "cached gradient: the field or neighbour list is not the one the cache was built on"
                    .into(),
            )));
        }
        match self.dim {
            1 => two_first_gradient::<1>(ctx, gradient, t, out),
            2 => two_first_gradient::<2>(ctx, gradient, t, out),
            _ => two_first_gradient::<3>(ctx, gradient, t, out),
        }
        Some(Ok(()))
    }

    /// The monotone (flux-limited) 2FD rate of a stage of length `dt` over the cached pair
    /// data, in at most `passes` limiter passes: the on-the-fly fast path's scheme and bounds
    /// ([`super::limited_rate`]), with the pair fluxes streamed from the cache; a field the
    /// limiter leaves alone, and that has no pair to damp (`monotone/damping.rs`), gets the
    /// cached rate bit for bit.
    pub fn limited_rate(
        &self,
        ctx: &Context,
        t: &[f64],
        dt: f64,
        passes: usize,
        out: &mut Rates,
    ) -> Result<super::LimiterCount> {
        super::limiter_checks(self.op, ctx, dt, passes)?;
        no_artificial_beside_two_first(ctx)?;
        let n = super::check_field(ctx, t)?;
        let Stored::TwoFirst {
            gradient,
            divergence,
            own,
        } = &self.stored
        else {
            return Err(Error::Operator(format!("{} has no monotone form", self.op)));
        };
        if ctx.neighbours.len() != n || gradient.len() != self.dim * ctx.neighbours.pairs() {
            return Err(Error::Operator(
                "cached rate: the neighbour list is not the one the cache was built on".into(),
            ));
        }
        out.du_dt.resize(n, 0.0);
        out.magnitude.clear();
        let data = (gradient.as_slice(), divergence.as_slice(), own.as_slice());
        Ok(match self.dim {
            1 => super::monotone::over_cache::<1>(ctx, data, t, dt, passes, out),
            2 => super::monotone::over_cache::<2>(ctx, data, t, dt, passes, out),
            _ => super::monotone::over_cache::<3>(ctx, data, t, dt, passes, out),
        })
    }
}

/// Particle a's neighbours and its rows of a pair array with `D` f64 per pair.
#[inline(always)]
pub(super) fn row<'d, const D: usize>(
    nb: &'d crate::neighbours::NeighbourList,
    a: usize,
    data: &'d [f64],
) -> (&'d [u32], &'d [f64]) {
    let (lo, hi) = (nb.offsets[a], nb.offsets[a + 1]);
    (&nb.indices[lo..hi], &data[D * lo..D * hi])
}

/// q·v over the first `D` components.
#[inline(always)]
pub(super) fn dot<const D: usize>(q: &[f64; 3], v: &[f64]) -> f64 {
    let mut s = 0.0;
    for d in 0..D {
        s += q[d] * v[d];
    }
    s
}

/// 2FD's cached gradient pass over the gradient vectors, and Q = K G.
pub(super) fn two_first_gradient_and_flux<const D: usize>(
    ctx: &Context,
    gradient: &[f64],
    t: &[f64],
    out: &mut Rates,
) {
    two_first_gradient::<D>(ctx, gradient, t, out);
    let k = ctx.conductivity.tensor();
    out.flux.resize(t.len(), [0.0; 3]);
    let g = &out.gradient;
    parallel(&mut out.flux, |start, o| {
        for (i, q) in o.iter_mut().enumerate() {
            *q = apply(&k[start + i], g[start + i]);
        }
    });
}

/// 2FD's cached gradient pass: G_a = Σ_b (T_b − T_a) w_ab r̂_ab into `out.gradient`.
fn two_first_gradient<const D: usize>(ctx: &Context, gradient: &[f64], t: &[f64], out: &mut Rates) {
    let nb = ctx.neighbours;
    out.gradient.resize(t.len(), [0.0; 3]);
    parallel(&mut out.gradient, |start, o| {
        gradient_chunk::<D>(nb, gradient, t, start, o)
    });
}

// The streaming loops, each compiled for every SIMD version (`crate::simd`) like the
// on-the-fly chunks, the same numbers in each. Their closures are inlined into each version
// (no call in the AVX2 code's disassembly); the loops stay mostly scalar or two-wide, as
// their gathers set the pace, so the gain is small (BENCHMARKS.md §13).

simd_versions! {
    /// The pairwise operators' rows from `start`: du_a/dt = Σ_b L_ab (T_b − T_a) / m_a.
    fn pairwise_chunk(
        nb: &crate::neighbours::NeighbourList,
        entries: &[f64],
        inv_mass: &[f64],
        t: &[f64],
        start: usize,
        out: &mut [f64],
    ) {
        for (i, d) in out.iter_mut().enumerate() {
            let a = start + i;
            let range = nb.offsets[a]..nb.offsets[a + 1];
            let (idx, l) = (&nb.indices[range.clone()], &entries[range]);
            let ta = t[a];
            let [s] = sum_lanes(idx.len(), |j| [l[j] * (t[idx[j] as usize] - ta)]);
            *d = s * inv_mass[a];
        }
    }
}

simd_versions! {
    /// 2FD's gradient rows from `start`: G_a = Σ_b (T_b − T_a) w_ab r̂_ab.
    fn gradient_chunk<const D: usize>(
        nb: &crate::neighbours::NeighbourList,
        gradient: &[f64],
        t: &[f64],
        start: usize,
        out: &mut [[f64; 3]],
    ) {
        for (i, g) in out.iter_mut().enumerate() {
            let a = start + i;
            let ta = t[a];
            let (idx, w) = row::<D>(nb, a, gradient);
            let s: [f64; D] = sum_lanes(idx.len(), |j| {
                let dt = t[idx[j] as usize] - ta;
                std::array::from_fn(|d| w[D * j + d] * dt)
            });
            *g = [0.0; 3];
            g[..D].copy_from_slice(&s);
        }
    }
}

simd_versions! {
    /// 2FD's unlimited rate rows from `start` ([`two_first_divergence`]).
    fn divergence_chunk<const D: usize>(
        nb: &crate::neighbours::NeighbourList,
        divergence: &[f64],
        own: &[[f64; 3]],
        q: &[[f64; 3]],
        start: usize,
        out: &mut [f64],
    ) {
        for (i, du) in out.iter_mut().enumerate() {
            *du = two_first_divergence::<D>(nb, (divergence, own), q, start + i);
        }
    }
}

/// Particle a's unlimited 2FD rate from the cache: Q_a·c_a + Σ_b Q_b·v_ab r̂_ab, the sum in
/// the fixed lane order.
#[inline(always)]
fn two_first_divergence<const D: usize>(
    nb: &crate::neighbours::NeighbourList,
    (divergence, own): (&[f64], &[[f64; 3]]),
    q: &[[f64; 3]],
    a: usize,
) -> f64 {
    let (idx, v) = row::<D>(nb, a, divergence);
    let [s] = sum_lanes(idx.len(), |j| [dot::<D>(&q[idx[j] as usize], &v[D * j..])]);
    dot::<D>(&q[a], &own[a]) + s
}

/// 2FD's cached rate in `D` dimensions (each pair's vectors have a compile-time length): the
/// gradient pass over the gradient vectors, Q = K G, the divergence pass over the divergence
/// vectors.
fn two_first_rate<const D: usize>(
    ctx: &Context,
    (gradient, divergence, own): (&[f64], &[f64], &[[f64; 3]]),
    t: &[f64],
    out: &mut Rates,
) {
    two_first_gradient_and_flux::<D>(ctx, gradient, t, out);
    let (nb, q) = (ctx.neighbours, &out.flux);
    parallel(&mut out.du_dt, |start, o| {
        divergence_chunk::<D>(nb, divergence, own, q, start, o)
    });
}

/// 2FD's stored pair data from its pair numbers.
fn two_first<F: super::Form>(form: F, ctx: &Context) -> Stored {
    let set = ctx.set;
    let nb = ctx.neighbours;
    let n = set.len();
    let dim = set.dim();
    let mut gradient = vec![0.0; dim * nb.pairs()];
    let mut divergence = vec![0.0; dim * nb.pairs()];
    let mut own = vec![[0.0; 3]; n];
    // Split the pair arrays at particle boundaries so each rayon task writes its own rows.
    let mut rows = Vec::with_capacity(n);
    let (mut g_rest, mut d_rest): (&mut [f64], &mut [f64]) = (&mut gradient, &mut divergence);
    for (a, o) in own.iter_mut().enumerate() {
        let len = dim * nb.of(a).len();
        let (g, g_tail) = g_rest.split_at_mut(len);
        let (d, d_tail) = d_rest.split_at_mut(len);
        rows.push((g, d, o, a));
        (g_rest, d_rest) = (g_tail, d_tail);
    }
    use rayon::prelude::*;
    rows.par_iter_mut().for_each(|(g, d, o, a)| {
        let a = *a;
        let mut c = [0.0; 3];
        for (j, &b) in nb.of(a).iter().enumerate() {
            let b = b as usize;
            let pair = Pair::new(set, a, b);
            let (w, v, u) = geometry_numbers(form, set, &pair, a, b);
            for k in 0..dim {
                g[dim * j + k] = w * pair.rhat[k];
                d[dim * j + k] = v * pair.rhat[k];
                c[k] += u * pair.rhat[k];
            }
        }
        **o = c;
    });
    Stored::TwoFirst {
        gradient,
        divergence,
        own,
    }
}

/// 2FD's cache holds its pair geometry only: a context with artificial conductivity would
/// have it silently dropped (the pairwise caches fold it into their coefficients instead).
fn no_artificial_beside_two_first(ctx: &Context) -> Result<()> {
    match ctx.artificial {
        Some(_) => Err(Error::Operator(
            "cached rate: the cache stores 2FD's pair geometry only, not artificial conductivity"
                .into(),
        )),
        None => Ok(()),
    }
}
