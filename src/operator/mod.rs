//! The diffusion operators for ρ du/dt = ∇·(K∇T) (docs/theory.md §3), each returning du/dt.
//!
//! Every operator file holds its pair interaction once, a serial reference loop and a
//! parallel lane loop over it, in three layers named the same way in every file:
//!
//! | layer | name | what it takes | who calls it |
//! |---|---|---|---|
//! | pair numbers | `<quantity>_numbers` | plain numbers (r̂, r, F, m, ρ, K, ΔT) | the pair term and the fast lanes |
//! | pair term | `<quantity>_term` | a [`Form`], the [`Context`], particles a and b | the reference loop, the matrix assembly |
//! | loops | `reference`, `fast` (with `<quantity>_chunk` and `<Quantity>Lanes`) | the field | [`rate`] |
//!
//! The quantities are: Brookshaw and Español–Revenga `coefficient` (c_ab); the direct second
//! derivative `contributions` (its seven sums, with `conductivity_numbers` and
//! `field_numbers` for its two passes); 2FD `gradient` and `divergence`; artificial
//! conductivity `conduction`. A lane impl names its gathered slots in a `slot` module
//! (position first, in slots 0–2, where [`Pair::from_lanes`] reads it). Fast loops run rayon
//! over chunks of [`CHUNK`] particles ([`parallel`]) and sum each particle's neighbours in
//! list order ([`crate::lanes`]), so results do not depend on the thread count.
//!
//! The [`OperatorName::properties`] table is what the property tests read: they never assume
//! a property an operator does not declare.
//!
//! ## Adding a fifth operator
//! 1. `src/operator/<name>.rs`: its pair numbers, pair term, `reference` and `fast`, the
//!    three layers above; the fast path gathers through [`crate::lanes::PairLanes`].
//! 2. Here: a variant of [`OperatorName`] (with `as_str`, the scene spelling, and its row of
//!    [`OperatorName::properties`]), and its two arms in [`rate`]; [`has_monotone_form`]
//!    and [`pair_diagonal`] if they apply.
//! 3. `src/assemble.rs`: its matrix, from the same pair term, for the implicit stepper.
//! 4. `src/step/timestep.rs` (`paper_coefficient`) and, if its spectrum is complex, the
//!    checks that refuse RKL2 (`src/scene/resolve.rs`) and pick the implicit solver
//!    (`src/step/implicit/`).
//! 5. Tests: `tests/operators.rs` and `tests/assemble.rs` iterate [`OperatorName::ALL`], so
//!    the new operator is compared reference against fast, and matrix against rate, once it
//!    is listed; add its lattice symbol to `src/lattice_sum.rs` and a verification case in
//!    `verification/cases/`.
//! 6. `src/operator/cached.rs`: its arm of the stored-pair rate (or its refusal in
//!    [`cached::refusal`]), so `cache = "auto"` serves it.
//! 7. docs/theory.md §3: its pair form.

pub(crate) mod artificial;
pub(crate) mod brookshaw;
pub mod cached;
pub(crate) mod direct;
pub(crate) mod espanol_revenga;
pub(crate) mod monotone;
mod tables;
pub(crate) mod two_first_derivatives;

pub(crate) use tables::KernelTables;

pub use artificial::ArtificialConductivity;
pub use cached::{CacheMode, CachedOperator};
pub use monotone::{
    LimiterBounds, LimiterCount, BYTES_PER_PARTICLE as LIMITER_BYTES_PER_PARTICLE,
    DEFAULT_CHECKERBOARD_DAMPING, DEFAULT_PASSES as DEFAULT_LIMITER_PASSES,
    MAX_PASSES as MAX_LIMITER_PASSES,
};

use crate::conductivity::Conductivity;
use crate::error::{Error, Result};
use crate::kernel::{with_kernel, Kernel, KernelName, Normalised};
use crate::neighbours::NeighbourList;
use crate::particles::{ParticleSet, PeriodicBox};
use crate::physics::SpecificHeat;
use crate::CodePath;
use std::fmt;
use std::str::FromStr;

/// The operators a scene can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OperatorName {
    /// Brookshaw / Cleary–Monaghan, isotropic K only (docs/theory.md §3.1).
    Brookshaw,
    /// Español–Revenga anisotropic second derivative (docs/theory.md §3.2).
    EspanolRevenga,
    /// Direct second derivative with the kernel Hessian (docs/theory.md §3.3).
    DirectSecondDerivative,
    /// Two first derivatives, the paper's method (docs/theory.md §3.4).
    TwoFirstDerivatives,
}

/// What an operator guarantees; tests read this table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Properties {
    /// Σ_a m_a du_a/dt = 0 to round-off.
    pub conservative: bool,
    /// m_a × (coefficient of T_b in du_a/dt) is symmetric in a, b.
    pub symmetric: bool,
    /// Σ_a m_a T_a du_a/dt ≤ 0 for every T and every PSD K.
    pub negative_semidefinite: bool,
    /// Every off-diagonal coefficient has the diffusive sign (M-matrix): with forward Euler
    /// and dt ≤ 1/max|A_aa| no new extremum appears.
    pub monotone: bool,
    /// Has growing modes for some PSD K (or even for isotropic K).
    pub growing_modes: bool,
}

impl OperatorName {
    /// Every operator.
    pub const ALL: [OperatorName; 4] = [
        OperatorName::Brookshaw,
        OperatorName::EspanolRevenga,
        OperatorName::DirectSecondDerivative,
        OperatorName::TwoFirstDerivatives,
    ];

    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            OperatorName::Brookshaw => "brookshaw",
            OperatorName::EspanolRevenga => "espanol_revenga",
            OperatorName::DirectSecondDerivative => "direct_second_derivative",
            OperatorName::TwoFirstDerivatives => "two_first_derivatives",
        }
    }

    /// The property table (docs/theory.md §3).
    pub fn properties(self) -> Properties {
        use OperatorName::*;
        Properties {
            conservative: self != DirectSecondDerivative,
            symmetric: self != DirectSecondDerivative,
            negative_semidefinite: matches!(self, Brookshaw | TwoFirstDerivatives),
            monotone: self == Brookshaw,
            growing_modes: matches!(self, EspanolRevenga | DirectSecondDerivative),
        }
    }

    /// Whether the operator accepts anisotropic K.
    pub fn anisotropic(self) -> bool {
        self != OperatorName::Brookshaw
    }
}

impl fmt::Display for OperatorName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for OperatorName {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        OperatorName::ALL
            .iter()
            .copied()
            .find(|o| o.as_str() == s)
            .ok_or_else(|| {
                format!("unknown operator `{s}`; expected one of brookshaw, espanol_revenga, direct_second_derivative, two_first_derivatives")
            })
    }
}

/// How a pair interaction evaluates the kernel: the reference or the fast forms.
pub trait Form: Copy + Send + Sync {
    /// W(r, h).
    fn w(&self, r: f64, h: f64) -> f64;
    /// F = ∂W/∂r.
    fn dw(&self, r: f64, h: f64) -> f64;
    /// ∂²W/∂r².
    fn d2w(&self, r: f64, h: f64) -> f64;
    /// Number of dimensions.
    fn dim(&self) -> usize;
}

/// The reference kernel forms (branches, one q at a time).
#[derive(Clone, Copy, Debug)]
pub struct ReferenceForm<K: Kernel>(pub Normalised<K>);

/// The fast kernel forms (branch-free, vectorisable).
#[derive(Clone, Copy, Debug)]
pub struct FastForm<K: Kernel>(pub Normalised<K>);

impl<K: Kernel> Form for ReferenceForm<K> {
    fn w(&self, r: f64, h: f64) -> f64 {
        self.0.w(r, h)
    }
    fn dw(&self, r: f64, h: f64) -> f64 {
        self.0.dw(r, h)
    }
    fn d2w(&self, r: f64, h: f64) -> f64 {
        self.0.d2w(r, h)
    }
    fn dim(&self) -> usize {
        self.0.dim
    }
}

impl<K: Kernel> Form for FastForm<K> {
    #[inline(always)]
    fn w(&self, r: f64, h: f64) -> f64 {
        self.0.w_fast(r, h)
    }
    #[inline(always)]
    fn dw(&self, r: f64, h: f64) -> f64 {
        self.0.dw_fast(r, h)
    }
    #[inline(always)]
    fn d2w(&self, r: f64, h: f64) -> f64 {
        self.0.d2w_fast(r, h)
    }
    #[inline(always)]
    fn dim(&self) -> usize {
        self.0.dim
    }
}

/// Everything an operator reads besides the field.
#[derive(Clone, Copy, Debug)]
pub struct Context<'a> {
    /// Particles with ρ, h, Ω solved.
    pub set: &'a ParticleSet,
    /// Symmetric neighbour list (r < R·max(h_a, h_b)).
    pub neighbours: &'a NeighbourList,
    /// The kernel.
    pub kernel: KernelName,
    /// K of every particle.
    pub conductivity: &'a Conductivity,
    /// u = c_v T (the artificial-conductivity term diffuses u).
    pub c_v: &'a SpecificHeat,
    /// Whose local range the limited rate keeps: T's (the default) or u's.
    pub limiter_bounds: LimiterBounds,
    /// Price (2008) artificial conductivity, off unless a scene asks for it.
    pub artificial: Option<ArtificialConductivity>,
    /// β of the limited rate's damping of grid-scale extrema (2FD's checkerboard mode; 0 turns
    /// it off): read by [`limited_rate`] only (`operator/monotone/damping.rs`).
    pub checkerboard_damping: f64,
}

impl<'a> Context<'a> {
    /// A context with c_v = 1, no artificial conductivity and the default damping of the
    /// limited rate, [`DEFAULT_CHECKERBOARD_DAMPING`] (set those fields for more).
    pub fn new(
        set: &'a ParticleSet,
        neighbours: &'a NeighbourList,
        kernel: KernelName,
        conductivity: &'a Conductivity,
    ) -> Self {
        Context {
            set,
            neighbours,
            kernel,
            conductivity,
            c_v: SpecificHeat::unit(),
            limiter_bounds: LimiterBounds::Field,
            artificial: None,
            checkerboard_damping: DEFAULT_CHECKERBOARD_DAMPING,
        }
    }

    /// A context for the passes that read the particles alone, never K: [`gradient`] (the
    /// radiation model's ∇E, from which its K is then made). Its conductivity is empty, so a
    /// pass that did read K would fail loudly (an index out of bounds), not silently.
    pub fn geometry(
        set: &'a ParticleSet,
        neighbours: &'a NeighbourList,
        kernel: KernelName,
    ) -> Self {
        static NO_K: Conductivity = Conductivity::NONE;
        Context::new(set, neighbours, kernel, &NO_K)
    }
}

/// One pair's geometry: r_ab = r_a − r_b (minimum image), its length, and the unit vector.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pair {
    pub r: f64,
    pub rhat: [f64; 3],
}

impl Pair {
    #[inline(always)]
    pub(crate) fn new(set: &ParticleSet, a: usize, b: usize) -> Pair {
        Pair::from_difference(&set.domain, {
            let (pa, pb) = (set.position(a), set.position(b));
            [pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]]
        })
    }

    /// From particle a's position and a neighbour's position in the first three gathered
    /// lanes: the pair as every fast path forms it.
    #[inline(always)]
    pub(crate) fn from_lanes(domain: &PeriodicBox, xa: &[f64; 3], g: &[f64]) -> Pair {
        Pair::from_difference(domain, [xa[0] - g[0], xa[1] - g[1], xa[2] - g[2]])
    }

    /// From r_a − r_b before the minimum image: the fast paths gather coordinates into
    /// lanes and form the pair there.
    #[inline(always)]
    pub(crate) fn from_difference(domain: &PeriodicBox, d: [f64; 3]) -> Pair {
        let d = domain.minimum_image(d);
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        // Distinct particles only (r > 0); a coincident pair would be a broken particle set.
        let inv = 1.0 / r;
        Pair {
            r,
            rhat: [d[0] * inv, d[1] * inv, d[2] * inv],
        }
    }
}

/// The output of a rate evaluation.
#[derive(Clone, Debug, Default)]
pub struct Rates {
    /// du/dt per particle.
    pub du_dt: Vec<f64>,
    /// The differenced gradient G (two first derivatives only; empty otherwise).
    pub gradient: Vec<[f64; 3]>,
    /// The flux Q = K G (two first derivatives only; empty otherwise).
    pub flux: Vec<[f64; 3]>,
    /// Reference path only: Σ_b |term_ab| per particle, the scale of its round-off.
    pub magnitude: Vec<f64>,
    /// Fast path scratch: per-particle kernel factors, kept so repeated evaluations do not
    /// allocate.
    pub(crate) tables: KernelTables,
    /// Monotone fast path scratch: pair fluxes and per-particle bounds.
    pub(crate) limiter: monotone::LimiterScratch,
}

impl Rates {
    /// Storage for `n` particles.
    pub fn new(n: usize) -> Self {
        Rates {
            du_dt: vec![0.0; n],
            gradient: Vec::new(),
            flux: Vec::new(),
            magnitude: Vec::new(),
            tables: KernelTables::default(),
            limiter: Default::default(),
        }
    }
}

/// Refuses combinations that have no meaning, before any work is done.
pub fn check(op: OperatorName, ctx: &Context) -> Result<()> {
    let n = ctx.set.len();
    if ctx.neighbours.len() != n || ctx.conductivity.tensor().len() != n {
        return Err(Error::Operator(format!(
            "operator input sizes differ: {n} particles, {} neighbour rows, {} conductivities",
            ctx.neighbours.len(),
            ctx.conductivity.tensor().len()
        )));
    }
    if ctx.artificial.is_some() && ctx.c_v.uniform().is_none() {
        return Err(Error::Operator(
            "artificial conductivity diffuses u = c_v T with one c_v; it does not combine with a per-particle c_v (the radiation and dust models)".into(),
        ));
    }
    if op == OperatorName::Brookshaw && ctx.conductivity.scalar().is_none() {
        return Err(Error::Operator(
            "brookshaw is isotropic only: give a scalar conductivity, or use two_first_derivatives for anisotropic K".into(),
        ));
    }
    Ok(())
}

/// The particle count, when the field has one value per particle.
fn check_field(ctx: &Context, t: &[f64]) -> Result<usize> {
    let n = ctx.set.len();
    if t.len() != n {
        return Err(Error::Operator(format!(
            "field has {} values for {n} particles",
            t.len()
        )));
    }
    Ok(n)
}

/// du/dt of `t` with operator `op` on path `path`, plus the artificial-conductivity term
/// when the context asks for it.
pub fn rate(
    op: OperatorName,
    path: CodePath,
    ctx: &Context,
    t: &[f64],
    out: &mut Rates,
) -> Result<()> {
    check(op, ctx)?;
    let n = check_field(ctx, t)?;
    out.du_dt.resize(n, 0.0);
    let reference = path == CodePath::Reference;
    if reference {
        out.magnitude.clear();
        out.magnitude.resize(n, 0.0);
    } else {
        out.magnitude.clear();
    }
    with_kernel!(ctx.kernel, K => {
        let kern = Normalised::<K>::new(ctx.set.dim());
        match (op, path) {
            (OperatorName::Brookshaw, CodePath::Reference) =>
                brookshaw::reference(ReferenceForm(kern), ctx, t, out),
            (OperatorName::Brookshaw, CodePath::Fast) => brookshaw::fast(FastForm(kern), ctx, t, out),
            (OperatorName::EspanolRevenga, CodePath::Reference) =>
                espanol_revenga::reference(ReferenceForm(kern), ctx, t, out),
            (OperatorName::EspanolRevenga, CodePath::Fast) =>
                espanol_revenga::fast(FastForm(kern), ctx, t, out),
            (OperatorName::DirectSecondDerivative, CodePath::Reference) =>
                direct::reference(ReferenceForm(kern), ctx, t, out),
            (OperatorName::DirectSecondDerivative, CodePath::Fast) =>
                direct::fast(FastForm(kern), ctx, t, out),
            (OperatorName::TwoFirstDerivatives, CodePath::Reference) =>
                two_first_derivatives::reference(ReferenceForm(kern), ctx, t, out),
            (OperatorName::TwoFirstDerivatives, CodePath::Fast) =>
                two_first_derivatives::fast(FastForm(kern), ctx, t, out),
        }
        if let Some(ac) = ctx.artificial {
            match path {
                CodePath::Reference => ac.add_reference(ReferenceForm(kern), ctx, t, out),
                CodePath::Fast => ac.add_fast(FastForm(kern), ctx, t, out),
            }
        }
    });
    Ok(())
}

/// G_a = 1/(Ω_a ρ_a) Σ_b m_b (T_b − T_a) ∇_a W_ab(h_a), 2FD's first pass alone, into
/// `out.gradient` (the radiation model's ∇E for R = |∇E|/(κρE)). K is not read.
pub fn gradient(path: CodePath, ctx: &Context, t: &[f64], out: &mut Rates) -> Result<()> {
    let n = check_field(ctx, t)?;
    out.gradient.resize(n, [0.0; 3]);
    with_kernel!(ctx.kernel, K => {
        let kern = Normalised::<K>::new(ctx.set.dim());
        match path {
            CodePath::Reference => two_first_derivatives::gradient_reference(
                ReferenceForm(kern), ctx, t, &mut out.gradient, &mut vec![0.0; n]),
            CodePath::Fast => two_first_derivatives::gradient_fast(
                FastForm(kern), ctx, t, &mut out.tables, &mut out.gradient),
        }
    });
    Ok(())
}

/// The operators that have a monotone (flux-limited) form.
pub fn has_monotone_form(op: OperatorName) -> bool {
    op == OperatorName::TwoFirstDerivatives
}

/// Why `op` (one without [`has_monotone_form`]) cannot take `monotone = true`, and what to use.
pub fn no_monotone_form(op: OperatorName) -> String {
    // Brookshaw's pair couplings are all diffusive, so it keeps the bounds at a short enough
    // step without a limiter; Español–Revenga's and the direct operator's have anti-diffusive
    // couplings at any step.
    let note = if op == OperatorName::Brookshaw {
        " (brookshaw itself, for isotropic K, is monotone for dt ≤ 1/max|A_aa|, about 0.6–0.7 of its stable step)"
    } else {
        ""
    };
    format!("{op} has no monotone form; use two_first_derivatives{note}")
}

/// du/dt of `t` limited so that a forward-Euler step of `dt` (one explicit stage) keeps every
/// particle inside the range of its neighbourhood ([`monotone`] has the scheme), in at most
/// `passes` limiter passes ([`DEFAULT_LIMITER_PASSES`]). Conserves Σ m u like the operator
/// itself; equals [`rate`] wherever every flux went through.
pub fn limited_rate(
    op: OperatorName,
    path: CodePath,
    ctx: &Context,
    t: &[f64],
    dt: f64,
    passes: usize,
    out: &mut Rates,
) -> Result<LimiterCount> {
    limiter_checks(op, ctx, dt, passes)?;
    let n = check_field(ctx, t)?;
    out.du_dt.resize(n, 0.0);
    out.magnitude.clear();
    if path == CodePath::Reference {
        out.magnitude.resize(n, 0.0);
    }
    Ok(with_kernel!(ctx.kernel, K => {
        let kern = Normalised::<K>::new(ctx.set.dim());
        match path {
            CodePath::Reference => monotone::reference(ReferenceForm(kern), ctx, t, dt, passes, out),
            CodePath::Fast => monotone::fast(FastForm(kern), ctx, t, dt, passes, out),
        }
    }))
}

/// What every limited rate requires (the operator has a monotone form, a pass count in range,
/// a positive finite stage step): one statement for the on-the-fly paths and the cached one.
/// Artificial conductivity is limited with 2FD's fluxes: its pair terms are antisymmetric
/// fluxes too.
pub(crate) fn limiter_checks(
    op: OperatorName,
    ctx: &Context,
    dt: f64,
    passes: usize,
) -> Result<()> {
    check(op, ctx)?;
    if !has_monotone_form(op) {
        return Err(Error::Operator(no_monotone_form(op)));
    }
    if !(1..=monotone::MAX_PASSES).contains(&passes) {
        return Err(Error::Operator(format!(
            "the limiter makes 1 to {} passes; got {passes}",
            monotone::MAX_PASSES
        )));
    }
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(Error::Operator(format!(
            "the limited rate needs the stage's step, a positive finite dt; got {dt}"
        )));
    }
    Ok(())
}

/// Runs `body(a)` for every particle into `out[a]`: serially on the reference path.
pub(crate) fn serial<T>(out: &mut [T], mut body: impl FnMut(usize) -> T) {
    for (a, o) in out.iter_mut().enumerate() {
        *o = body(a);
    }
}

/// The reference loop of a rate that is a sum of pair terms, du_a/dt = Σ_b term(a, b):
/// serial, one pair at a time in neighbour-list order, with Σ_b |term(a, b)| (the scale of
/// the round-off) added into `magnitude`.
pub(crate) fn sum_pairs_reference(
    ctx: &Context,
    out: &mut [f64],
    magnitude: &mut [f64],
    mut term: impl FnMut(usize, usize) -> f64,
) {
    serial(out, |a| {
        let mut s = 0.0;
        for &b in ctx.neighbours.of(a) {
            let x = term(a, b as usize);
            s += x;
            magnitude[a] += x.abs();
        }
        s
    });
}

/// Particles per rayon task on the fast paths: large enough to amortise the task, small
/// enough to balance two to a few dozen threads.
pub(crate) const CHUNK: usize = 256;

/// Rayon over chunks of [`CHUNK`] particles; each chunk runs `chunk(start, out_chunk)`.
pub(crate) fn parallel<T: Send>(out: &mut [T], chunk: impl Fn(usize, &mut [T]) + Sync) {
    use rayon::prelude::*;
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, o)| chunk(c * CHUNK, o));
}

/// The diagonal A_aa = Σ_b c_ab of the pairwise operators (du_a/dt = Σ_b c_ab (T_a − T_b)),
/// reference kernel forms: the monotone forward-Euler step is dt ≤ 1/max_a |A_aa| (docs/theory.md §3.1).
/// `None` for the operators that are not a sum of pair coefficients (direct, 2FD).
pub fn pair_diagonal(op: OperatorName, ctx: &Context) -> Result<Option<Vec<f64>>> {
    check(op, ctx)?;
    let n = ctx.set.len();
    Ok(with_kernel!(ctx.kernel, K => {
        let form = ReferenceForm(Normalised::<K>::new(ctx.set.dim()));
        let coefficient = match op {
            OperatorName::Brookshaw => brookshaw::coefficient_term::<ReferenceForm<K>>,
            OperatorName::EspanolRevenga => espanol_revenga::coefficient_term::<ReferenceForm<K>>,
            _ => return Ok(None),
        };
        Some(
            (0..n)
                .map(|a| {
                    ctx.neighbours
                        .of(a)
                        .iter()
                        .map(|&b| coefficient(form, ctx, a, b as usize, &Pair::new(ctx.set, a, b as usize)))
                        .sum()
                })
                .collect(),
        )
    }))
}
