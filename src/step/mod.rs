//! Time integration of C dT/dt = L T (C = diag(m c_v)): the rate evaluation shared by every
//! stepper, the stable-step estimate, explicit forward Euler and SSP-RK2, RKL2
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
use crate::CodePath;

/// Where K comes from.
#[derive(Clone, Debug)]
pub enum ConductivitySource {
    /// K fixed in time.
    Fixed(Conductivity),
    /// K = k(T) I, re-evaluated from the field at every rate evaluation.
    Nonlinear(NonlinearK),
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
    /// Specific heat (u = c_v T).
    pub c_v: f64,
    /// Optional artificial conductivity.
    pub artificial: Option<ArtificialConductivity>,
    /// Rate evaluations so far.
    pub evaluations: usize,
    /// The last evaluation's output (du/dt, and G for 2FD).
    pub rates: Rates,
    /// Explicit stages use the monotone (flux-limited) rate ([`limited_rate`]).
    pub monotone: bool,
    /// Limiter passes per limited evaluation.
    pub limiter_passes: usize,
    /// What the limiter did, summed over the limited evaluations.
    pub limiter: LimiterCount,
    /// The stored pair data that unlimited evaluations stream over instead of evaluating
    /// every pair ([`Self::enable_cache`]).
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
            c_v,
            artificial,
            evaluations: 0,
            rates: Rates::new(set.len()),
            monotone: false,
            limiter_passes: crate::operator::DEFAULT_LIMITER_PASSES,
            limiter: LimiterCount::default(),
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
        match &self.conductivity {
            ConductivitySource::Fixed(k) => Ok(k.clone()),
            ConductivitySource::Nonlinear(nl) => nl.conductivity(t, self.set.dim()),
        }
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
    /// coefficients for a fixed K, 2FD's pair geometry for any K); every later unlimited
    /// evaluation streams over it. `t` gives K(T) its field for the checks. Returns the bytes
    /// held. Refused on the reference path, which is the definition and evaluates each pair.
    pub fn enable_cache(&mut self, t: &[f64]) -> Result<usize> {
        if self.path == CodePath::Reference {
            return Err(Error::Operator(
                "the reference path evaluates every pair on the fly (it is the definition); the cache serves the fast path".into(),
            ));
        }
        let fixed = matches!(self.conductivity, ConductivitySource::Fixed(_));
        if let Some(why) =
            crate::operator::cached::cannot_cache(self.op, fixed, self.artificial.is_some())
        {
            return Err(Error::Operator(why));
        }
        let k = self.conductivity_at(t)?;
        let ctx = Context {
            c_v: self.c_v,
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
        if let ConductivitySource::Nonlinear(nl) = &self.conductivity {
            self.current_k = Some(nl.conductivity(t, self.set.dim())?);
        }
        let k = match (&self.conductivity, &self.current_k) {
            (ConductivitySource::Fixed(k), _) => k,
            (ConductivitySource::Nonlinear(_), Some(k)) => k,
            _ => unreachable!("set above"),
        };
        let ctx = Context {
            c_v: self.c_v,
            artificial: self.artificial,
            ..Context::new(self.set, self.neighbours, self.kernel, k)
        };
        match (limit_dt, &self.cache) {
            (None, Some(cache)) => cache.rate(&ctx, t, &mut self.rates)?,
            (None, None) => rate(self.op, self.path, &ctx, t, &mut self.rates)?,
            (Some(dt), _) => {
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
        let inv = 1.0 / self.c_v;
        for (o, d) in out.iter_mut().zip(&self.rates.du_dt) {
            *o = d * inv;
        }
        Ok(())
    }

    /// Σ_a m_a c_v T_a, the conserved energy.
    pub fn energy(&self, t: &[f64]) -> f64 {
        self.set
            .mass
            .iter()
            .zip(t)
            .map(|(m, x)| m * self.c_v * x)
            .sum()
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
