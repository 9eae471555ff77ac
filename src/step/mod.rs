//! Time integration of C dT/dt = L T (C = diag(m c_v)): the rate evaluation shared by every
//! stepper, the stable-step estimate, explicit forward Euler, SSP-RK2 and SSPRK(4,2), RKL2
//! super-time-stepping, and the implicit θ-method on the assembled matrix.

pub mod explicit;
pub mod implicit;
pub mod rkl2;
pub mod timestep;

use crate::conductivity::{Conductivity, NonlinearK};
use crate::error::{Error, Result};
use crate::kernel::KernelName;
use crate::neighbours::NeighbourList;
use crate::operator::{
    limited_rate, rate, ArtificialConductivity, CachedOperator, Context, LimiterCount,
    OperatorName, Rates,
};
use crate::particles::ParticleSet;
use crate::physics::{Dust, Model, Radiation, SpecificHeat};
use crate::CodePath;

/// Where K comes from.
#[derive(Clone, Debug)]
pub enum ConductivitySource {
    /// K fixed in time.
    Fixed(Conductivity),
    /// K = k(T) I, re-evaluated from the field at every rate evaluation.
    Nonlinear(NonlinearK),
    /// Radiation: K = cλ(R)/(κρ) I from E = T and its SPH gradient, at every evaluation.
    Radiation(Radiation),
    /// Dust: K = ε t_s I from ε = c_v T + 1, at every evaluation.
    Dust(Dust),
}

impl ConductivitySource {
    /// Whether K changes with the field (so it is re-evaluated, the spectrum re-estimated and
    /// the implicit stepper iterates).
    pub fn depends_on_field(&self) -> bool {
        !matches!(self, ConductivitySource::Fixed(_))
    }

    /// K for the field `t` on `ctx`'s particles (a [`Context::geometry`]: its K is not read), with the largest
    /// |F|/(cE) for radiation; `scratch.gradient` receives ∇E for radiation, streamed from
    /// 2FD's `cache` where there is one, else computed on `path`.
    pub fn evaluate(
        &self,
        ctx: &Context,
        path: CodePath,
        cache: Option<&CachedOperator>,
        t: &[f64],
        scratch: &mut Rates,
    ) -> Result<(Conductivity, Option<f64>)> {
        let set = ctx.set;
        Ok(match self {
            ConductivitySource::Fixed(k) => (k.clone(), None),
            ConductivitySource::Nonlinear(nl) => (nl.conductivity(t, set.dim())?, None),
            ConductivitySource::Dust(d) => (d.conductivity(set, t)?, None),
            ConductivitySource::Radiation(r) => {
                field_gradient(ctx, path, cache, t, scratch)?;
                let (k, worst) = r.conductivity(set, t, &scratch.gradient)?;
                (k, Some(worst))
            }
        })
    }
}

/// 2FD's gradient of `t` into `scratch.gradient`: streamed from 2FD's cache where there is
/// one (the same pair numbers), else on `path` on the fly.
fn field_gradient(
    ctx: &Context,
    path: CodePath,
    cache: Option<&CachedOperator>,
    t: &[f64],
    scratch: &mut Rates,
) -> Result<()> {
    match cache.and_then(|c| c.gradient(ctx, t, scratch)) {
        Some(done) => done,
        None => crate::operator::gradient(path, ctx, t, scratch),
    }
}

/// The semi-discrete system dT/dt = f(T) of one scene.
#[derive(Debug)]
pub struct Diffusion<'a> {
    /// The operator.
    pub op: OperatorName,
    /// Reference or fast path.
    pub path: CodePath,
    /// Particles with density solved.
    pub set: &'a ParticleSet,
    /// Their neighbour list.
    pub neighbours: &'a NeighbourList,
    /// The kernel.
    pub kernel: KernelName,
    /// K.
    pub conductivity: ConductivitySource,
    /// Specific heat (u = c_v T), per particle for the radiation and dust models.
    pub c_v: SpecificHeat,
    /// Optional artificial conductivity.
    pub artificial: Option<ArtificialConductivity>,
    /// Rate evaluations so far.
    pub evaluations: usize,
    /// The last evaluation's output (du/dt, and G for 2FD).
    pub rates: Rates,
    /// Explicit stages use the monotone (flux-limited) rate ([`limited_rate`], or
    /// [`CachedOperator::limited_rate`] over the cache).
    pub monotone: bool,
    /// Limiter passes per limited evaluation.
    pub limiter_passes: usize,
    /// β of the limited evaluations' damping of grid-scale extrema
    /// ([`crate::operator::Context::checkerboard_damping`]).
    pub checkerboard_damping: f64,
    /// What the limiter did, summed over the limited evaluations.
    pub limiter: LimiterCount,
    /// What the scene models: maps T onto the reported field ([`Self::primary`]).
    pub model: Model,
    /// Radiation: the largest |F|/(cE) over every rate evaluation so far.
    pub flux_ratio_max: Option<f64>,
    /// The stored pair data that evaluations (unlimited and limited) stream over instead of
    /// evaluating every pair ([`Self::enable_cache`]).
    cache: Option<CachedOperator>,
    current_k: Option<Conductivity>,
}

impl<'a> Diffusion<'a> {
    /// A system; nothing is evaluated yet.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        op: OperatorName,
        path: CodePath,
        set: &'a ParticleSet,
        neighbours: &'a NeighbourList,
        kernel: KernelName,
        conductivity: ConductivitySource,
        c_v: f64,
        artificial: Option<ArtificialConductivity>,
    ) -> Self {
        Diffusion {
            op,
            path,
            set,
            neighbours,
            kernel,
            conductivity,
            c_v: SpecificHeat::Uniform(c_v),
            artificial,
            evaluations: 0,
            rates: Rates::new(set.len()),
            monotone: false,
            limiter_passes: crate::operator::DEFAULT_LIMITER_PASSES,
            checkerboard_damping: crate::operator::DEFAULT_CHECKERBOARD_DAMPING,
            limiter: LimiterCount::default(),
            model: Model::Heat,
            flux_ratio_max: None,
            cache: None,
            current_k: None,
        }
    }

    /// The common system: a fixed K, c_v = 1, no artificial conductivity.
    pub fn fixed(
        op: OperatorName,
        path: CodePath,
        set: &'a ParticleSet,
        neighbours: &'a NeighbourList,
        kernel: KernelName,
        k: Conductivity,
    ) -> Self {
        Diffusion::new(
            op,
            path,
            set,
            neighbours,
            kernel,
            ConductivitySource::Fixed(k),
            1.0,
            None,
        )
    }

    /// The conductivity in force for field `t` (for K(T), evaluated from `t`).
    pub fn conductivity_at(&self, t: &[f64]) -> Result<Conductivity> {
        let ctx = Context::geometry(self.set, self.neighbours, self.kernel);
        let mut scratch = Rates::new(0);
        Ok(self
            .conductivity
            .evaluate(&ctx, self.path, self.cache.as_ref(), t, &mut scratch)?
            .0)
    }

    /// dT/dt = (du/dt)/c_v into `out`: the operator's own rate, never limited (the spectrum
    /// estimate and the implicit stepper use it; an explicit run's snapshots carry the last
    /// stage's rate instead, which is the limited one in a monotone run).
    pub fn dtdt(&mut self, t: &[f64], out: &mut [f64]) -> Result<()> {
        self.evaluate(t, None, out)
    }

    /// dT/dt for one forward-Euler stage of length `dt`: limited when [`Self::monotone`] is
    /// set, so the stage keeps every particle inside its neighbourhood's range.
    pub fn dtdt_stage(&mut self, t: &[f64], dt: f64, out: &mut [f64]) -> Result<()> {
        self.evaluate(t, self.monotone.then_some(dt), out)
    }

    /// Computes the pair data that the particles never change once (the operator's pair
    /// coefficients for a fixed K, 2FD's pair geometry for any K); every later evaluation,
    /// limited or not, streams over it. `t` gives K(T) its field for the checks. Returns the bytes
    /// held. Refused on the reference path, which is the definition and evaluates each pair.
    pub fn enable_cache(&mut self, t: &[f64]) -> Result<usize> {
        let fixed = !self.conductivity.depends_on_field();
        if let Some(why) =
            crate::operator::cached::refusal(self.path, self.op, fixed, self.artificial.is_some())
        {
            return Err(Error::Operator(why));
        }
        let k = self.conductivity_at(t)?;
        let ctx = Context {
            c_v: &self.c_v,
            artificial: self.artificial,
            ..Context::new(self.set, self.neighbours, self.kernel, &k)
        };
        let cache = CachedOperator::new(self.op, &ctx)?;
        let bytes = cache.bytes();
        self.cache = Some(cache);
        Ok(bytes)
    }

    /// The cache, when [`Self::enable_cache`] built one.
    pub fn cache(&self) -> Option<&CachedOperator> {
        self.cache.as_ref()
    }

    /// Drops the cache: evaluations go back to the on-the-fly path.
    pub fn disable_cache(&mut self) {
        self.cache = None;
    }

    fn evaluate(&mut self, t: &[f64], limit_dt: Option<f64>, out: &mut [f64]) -> Result<()> {
        self.evaluations += 1;
        if self.conductivity.depends_on_field() {
            let ctx = Context::geometry(self.set, self.neighbours, self.kernel);
            let (k, flux_ratio) = self.conductivity.evaluate(
                &ctx,
                self.path,
                self.cache.as_ref(),
                t,
                &mut self.rates,
            )?;
            self.flux_ratio_max = larger(self.flux_ratio_max, flux_ratio);
            self.current_k = Some(k);
        }
        let k = match (&self.conductivity, &self.current_k) {
            (ConductivitySource::Fixed(k), _) => k,
            (_, Some(k)) => k,
            _ => unreachable!("set above"),
        };
        let ctx = Context {
            c_v: &self.c_v,
            artificial: self.artificial,
            checkerboard_damping: self.checkerboard_damping,
            limiter_bounds: self.model.limiter_bounds(),
            ..Context::new(self.set, self.neighbours, self.kernel, k)
        };
        match (limit_dt, &self.cache) {
            (None, Some(cache)) => cache.rate(&ctx, t, &mut self.rates)?,
            (None, None) => rate(self.op, self.path, &ctx, t, &mut self.rates)?,
            (Some(dt), Some(cache)) => {
                let count =
                    cache.limited_rate(&ctx, t, dt, self.limiter_passes, &mut self.rates)?;
                self.limiter.add(count);
            }
            (Some(dt), None) => {
                let count = limited_rate(
                    self.op,
                    self.path,
                    &ctx,
                    t,
                    dt,
                    self.limiter_passes,
                    &mut self.rates,
                )?;
                self.limiter.add(count);
            }
        }
        match &self.c_v {
            SpecificHeat::Uniform(c) => {
                let inv = 1.0 / c;
                for (o, d) in out.iter_mut().zip(&self.rates.du_dt) {
                    *o = d * inv;
                }
            }
            SpecificHeat::PerParticle(c) => {
                for ((o, d), c) in out.iter_mut().zip(&self.rates.du_dt).zip(c) {
                    *o = d / c;
                }
            }
        }
        Ok(())
    }

    /// The conserved quantity Σ_a m_a (c_v,a T_a + o), o the model's offset
    /// ([`Model::conserved_offset`]): Σ m c_v T for heat, Σ m ξ for radiation, Σ m ε for dust
    /// (the dust mass, not Σ m (ε − 1), whose −Σ m would hide its drift).
    pub fn energy(&self, t: &[f64]) -> f64 {
        self.conserved_terms(t).sum()
    }

    /// m_a (c_v,a T_a + o) of every particle: [`Self::energy`]'s terms.
    fn conserved_terms<'t>(&'t self, t: &'t [f64]) -> impl Iterator<Item = f64> + 't {
        let offset = self.model.conserved_offset();
        self.set
            .mass
            .iter()
            .zip(t)
            .enumerate()
            .map(move |(a, (m, x))| m * (self.c_v.at(a) * x + offset))
    }

    /// The field the model reports (T, E or ε) of every particle.
    pub fn primary(&self, t: &[f64]) -> Vec<f64> {
        t.iter()
            .zip(&self.set.rho)
            .map(|(&x, &rho)| self.model.primary(rho, x))
            .collect()
    }

    /// The fields the model adds to a snapshot of `t`: for radiation E, ξ = E/ρ, λ, R and
    /// |F|/(cE) (∇E computed afresh), for dust ε and its coefficient ε t_s; none for heat.
    pub fn model_fields(&self, t: &[f64]) -> Result<Vec<(&'static str, Vec<f64>)>> {
        let set = self.set;
        Ok(match self.model {
            Model::Heat => Vec::new(),
            Model::Radiation(r) => {
                let ctx = Context::geometry(set, self.neighbours, self.kernel);
                let mut scratch = Rates::new(0);
                field_gradient(&ctx, self.path, self.cache.as_ref(), t, &mut scratch)?;
                let local: Vec<_> = (0..set.len())
                    .map(|a| {
                        r.local(
                            set.rho[a],
                            t[a],
                            crate::physics::radiation::norm(scratch.gradient[a]),
                        )
                    })
                    .collect();
                vec![
                    ("E", t.to_vec()),
                    ("xi", (0..set.len()).map(|a| t[a] / set.rho[a]).collect()),
                    ("lambda", local.iter().map(|l| l.lambda).collect()),
                    ("R", local.iter().map(|l| l.r).collect()),
                    ("flux_ratio", local.iter().map(|l| l.flux_ratio).collect()),
                ]
            }
            Model::Dust(d) => vec![
                ("epsilon", self.primary(t)),
                (
                    "dust_coefficient",
                    (0..set.len())
                        .map(|a| d.coefficient(set.rho[a], t[a]))
                        .collect(),
                ),
            ],
        })
    }

    /// (min, max) of the reported field.
    pub fn primary_range(&self, t: &[f64]) -> (f64, f64) {
        t.iter()
            .zip(&self.set.rho)
            .map(|(&x, &rho)| self.model.primary(rho, x))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            })
    }

    /// Σ_a m_a |c_v,a T_a + o| ([`Self::energy`]'s terms), the scale that its drift is
    /// measured against.
    pub fn energy_scale(&self, t: &[f64]) -> f64 {
        self.conserved_terms(t).map(f64::abs).sum()
    }
}

/// Stops a run on the first non-finite value, naming the particle.
pub fn check_finite(t: &[f64], time: f64, set: &ParticleSet, field: &str) -> Result<()> {
    if let Some(a) = t.iter().position(|x| !x.is_finite()) {
        return Err(Error::NonFinite {
            field: field.to_string(),
            particle: a,
            position: set.position(a),
            time,
            value: t[a],
        });
    }
    Ok(())
}

/// The larger of two optional figures (either one where the other is `None`): how a run's
/// largest flux ratio takes in each K evaluation's.
pub(crate) fn larger(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, b) => a.or(b),
    }
}
