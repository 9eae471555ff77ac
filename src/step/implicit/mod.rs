//! The implicit θ-method (docs/theory.md §5) on the assembled operator matrix:
//! (C − θ dt L) T^{n+1} = (C + (1−θ) dt L) T^n, θ = 1 backward Euler, θ = ½ Crank–Nicolson,
//! C = diag(m c_v), L from [`crate::assemble`].
//!
//! The solver follows from the operator's declared properties: symmetric negative
//! semi-definite L (Brookshaw, 2FD) makes C − θ dt L SPD for every dt (Cholesky); symmetric
//! L with growing modes (Español–Revenga) makes it indefinite once θ dt λ₊ > 1 (MINRES);
//! non-symmetric L (direct) needs LU. Where a factor would not fit, iterative solvers take
//! over: AMG-preconditioned CG for the SPD systems (Cholesky's predicted fill above
//! `max_fill`), ILU(0)-preconditioned BiCGStab for the direct operator (above
//! `max_lu_particles`). A factorisation is kept while dt and K are unchanged, a hierarchy or
//! ILU(0) while K is (a step of another length is preconditioned by it, see [`Implicit`]), and
//! a change only refactors numerically: the pattern of L depends on the neighbour list alone,
//! so the symbolic analysis (ordering, elimination tree) is reused.
//!
//! For K(T) every step runs Picard iterations: L is assembled at the latest iterate for the
//! implicit part (the explicit part uses L(T^n)), until successive iterates agree to
//! `picard_tolerance` relative to max |T|.

use super::larger;
use super::{ConductivitySource, Diffusion};
use crate::assemble::{capacity, operator_l, Csc};
use crate::conductivity::Conductivity;
use crate::error::{Error, Result};
use crate::kernel::KernelName;
use crate::neighbours::NeighbourList;
use crate::operator::{ArtificialConductivity, Context, OperatorName, Rates};
use crate::particles::ParticleSet;
use crate::physics::SpecificHeat;
use crate::CodePath;
use sph_sparse::{Amg, Cholesky, Ilu0, Lu, SolveError};

mod near_null;
mod solve;
mod solver;

pub use solver::{amg_options, amg_options_for, bicgstab_converges, ImplicitOptions, Solver};

use std::fmt;

/// Halvings at most of a K(T) step whose Picard iteration stalls: down to dt/64.
pub const MAX_PICARD_SPLITS: u32 = 6;

/// Why [`Implicit::step_once`] failed: a Picard iteration that did not converge (a shorter
/// step may), or anything else.
enum StepFailure {
    Stalled(String),
    Failed(Error),
}
use StepFailure::{Failed, Stalled};

impl From<Error> for StepFailure {
    fn from(e: Error) -> Self {
        Failed(e)
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// The solver used.
    pub solver: Solver,
    /// Krylov iterations summed over the step's solves (0 for direct solvers).
    pub iterations: usize,
    /// Relative residual ‖b − A x‖₂/‖b‖₂ of the last solve, recomputed from x.
    pub residual: f64,
    /// Picard iterations (1 for a linear K).
    pub picard_iterations: usize,
    /// Whether the matrix was (re)factorised in this step.
    pub factorised: bool,
    /// θ dt is within 10% of 1/λ₊ (λ₊ > 0 the largest growing rate): C − θ dt L is nearly
    /// singular there, and beyond it the step hides the growth (docs/theory.md §5).
    pub near_singular: bool,
    /// Substeps the step took: 1, or more where K(T)'s Picard iteration stalled at dt.
    pub substeps: usize,
    /// The shortest and longest of those substeps (dt, dt for an unsplit step).
    pub substep_range: (f64, f64),
    /// Radiation: the largest |F|/(cE) of the K evaluations the step made (its start and
    /// each Picard iterate); `None` for the other models.
    pub flux_ratio_max: Option<f64>,
}

impl StepReport {
    /// This step followed by `next` as one step: their work summed, the later state kept.
    fn then(self, next: StepReport) -> StepReport {
        StepReport {
            iterations: self.iterations + next.iterations,
            picard_iterations: self.picard_iterations + next.picard_iterations,
            factorised: self.factorised || next.factorised,
            substeps: self.substeps + next.substeps,
            substep_range: (
                self.substep_range.0.min(next.substep_range.0),
                self.substep_range.1.max(next.substep_range.1),
            ),
            flux_ratio_max: larger(self.flux_ratio_max, next.flux_ratio_max),
            ..next
        }
    }
}

enum Factor {
    None,
    Cholesky(Cholesky),
    Lu(Lu),
    Amg(Amg),
    Ilu(Ilu0),
}

/// The θ-method stepper for one system; holds C − θ dt L, assembled at one dt, and its
/// factor or preconditioner. L itself is not kept (at 1e6 particles in 3D, 2FD's L is 6.5 GB):
/// a step of another length dt' (one cut to land on a snapshot) solves with
/// C − θ dt' L = (1 − r) C + r (C − θ dt L), r = dt'/dt, the Krylov solvers' products formed
/// that way from the stored matrix and preconditioned by its hierarchy or ILU(0) (still SPD,
/// only less exact), the direct solvers refactorising that combination; and L T for
/// Crank–Nicolson's explicit part is (C T − (C − θ dt L) T)/(θ dt).
pub struct Implicit<'a> {
    op: OperatorName,
    path: CodePath,
    set: &'a ParticleSet,
    neighbours: &'a NeighbourList,
    kernel: KernelName,
    source: ConductivitySource,
    c_v: SpecificHeat,
    artificial: Option<ArtificialConductivity>,
    options: ImplicitOptions,
    solver: Solver,
    /// The current step.
    dt: f64,
    cap: Vec<f64>,
    /// C − θ a_dt L at the K it was assembled for.
    a: Csc,
    /// The step `a` was assembled for.
    a_dt: f64,
    factor: Factor,
    /// The factor or preconditioner matches the current system (a direct solver's: the
    /// current dt; a Krylov solver's preconditioner serves any dt, as it is built from `a`).
    factor_valid: bool,
    /// Largest positive eigenvalue of C⁻¹L when the operator has growing modes, else None.
    lambda_plus: Option<f64>,
    /// The K that L was assembled with (K(T): the last Picard iterate's).
    k: Conductivity,
    steps: usize,
    /// Wall seconds spent building factors and preconditioners.
    setup_seconds: f64,
    /// max_a (A_aa/C_a − 1), about θ a_dt ρ(C⁻¹L)/2: how far A is from C.
    stiffness: f64,
}

/// A step cut so short that its system (1 − r) C + r A is this close to C (r × max_a
/// (A_aa/C_a − 1) at most this) is solved by Jacobi-CG rather than with the hierarchy of A,
/// which preconditions such a system poorly. Measured (2FD, jitter 0.1, 64² and 20³, at 100×
/// and 10⁴× the explicit limit, cuts r = 0.5 to 0.001): with A's hierarchy 21–94 iterations
/// of about 4 products' bytes each (six f32 and one f64, the coarse levels besides), Jacobi-CG
/// 6–427 of one; Jacobi
/// was cheaper in every cut at up to 10× the explicit limit (this measure 5.7–9), AMG in every
/// one from 50× (28–45).
pub const JACOBI_CUT_STIFFNESS: f64 = 10.0;

impl<'a> Implicit<'a> {
    /// A stepper for `sys` with step `dt`. L is assembled at K(t) (a fixed K ignores `t`);
    /// for operators with growing modes λ₊ is estimated with Lanczos / power iteration
    /// (`timestep::estimate`) so the near-singular warning can be raised.
    pub fn new(
        sys: &mut Diffusion<'a>,
        t: &[f64],
        dt: f64,
        options: ImplicitOptions,
    ) -> Result<Implicit<'a>> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(Error::Parameter(format!(
                "implicit step: dt = {dt} must be positive"
            )));
        }
        if !(0.5..=1.0).contains(&options.theta) {
            return Err(Error::Parameter(format!(
                "implicit step: θ = {} must be in [0.5, 1] (unconditionally stable range)",
                options.theta
            )));
        }
        let lambda_plus = if sys.op.properties().growing_modes {
            let s = super::timestep::estimate(sys, t, 60)?;
            // Lanczos returns round-off (~1e-16 ρ) for a zero top eigenvalue: count only a
            // clearly positive one.
            (s.lambda_max > 1e-10 * s.radius).then_some(s.lambda_max)
        } else {
            None
        };
        let k = sys.conductivity_at(t)?;
        let mut me = Implicit {
            op: sys.op,
            path: sys.path,
            set: sys.set,
            neighbours: sys.neighbours,
            kernel: sys.kernel,
            source: sys.conductivity.clone(),
            c_v: sys.c_v.clone(),
            artificial: sys.artificial,
            options,
            solver: options.solver.unwrap_or(Solver::automatic(sys.op)),
            dt,
            cap: Vec::new(),
            a: Csc::default(),
            a_dt: dt,
            factor: Factor::None,
            factor_valid: false,
            lambda_plus,
            k: k.clone(),
            steps: 0,
            setup_seconds: 0.0,
            stiffness: 0.0,
        };
        if let Some(why) = me.solver.refusal(me.op) {
            return Err(Error::Parameter(format!("implicit step: {why}")));
        }
        if let Some(why) = me.solver.indefinite_at(options.theta, dt, lambda_plus) {
            return Err(Error::Parameter(format!("implicit step: {why}")));
        }
        me.cap = capacity(&me.ctx(&k));
        me.assemble(k)?;
        if options.solver.is_none() && me.solver == Solver::Cholesky {
            // The analysis is kept: the first factorisation only adds the numeric part.
            let analysed = Cholesky::analyse(&me.a).map_err(|e| me.solve_error(e))?;
            let lower = (me.a.nnz() + me.a.nrows()) / 2;
            if analysed.factor_nnz() as f64 > options.max_fill * lower as f64 {
                me.solver = Solver::Amg;
            } else {
                me.factor = Factor::Cholesky(analysed);
            }
        }
        // Past θ dt λ₊ = 1 a growing mode makes the non-symmetric system indefinite, where
        // BiCGStab diverges (tests/amg.rs): LU stays the choice there at any size.
        let definite = solver::bicgstab_converges(options.theta, dt, lambda_plus);
        if options.solver.is_none()
            && me.solver == Solver::Lu
            && me.cap.len() > options.max_lu_particles
            && definite
        {
            me.solver = Solver::Bicgstab;
        }
        Ok(me)
    }

    fn ctx<'c>(&'c self, k: &'c Conductivity) -> Context<'c> {
        Context {
            c_v: &self.c_v,
            artificial: self.artificial,
            ..Context::new(self.set, self.neighbours, self.kernel, k)
        }
    }

    /// C − θ dt L at K = `k` and the current dt, L turned into it in place.
    fn assemble(&mut self, k: Conductivity) -> Result<()> {
        // The old matrix, and a preconditioner that is rebuilt from the new one anyway, are
        // freed before the new L is formed (a K(T) run assembles at every Picard iterate).
        // Cholesky and LU keep theirs: it holds the symbolic analysis that is reused.
        self.a = Csc::default();
        if matches!(self.factor, Factor::Amg(_) | Factor::Ilu(_)) {
            self.factor = Factor::None;
        }
        self.factor_valid = false;
        let l = operator_l(self.op, self.path, &self.ctx(&k))?;
        self.k = k;
        self.a = l
            .into_diagonal_plus_scaled(&self.cap, -self.options.theta * self.dt)
            .map_err(Error::Assembly)?;
        self.a_dt = self.dt;
        let diagonal = self.a.diagonal();
        self.stiffness = diagonal
            .iter()
            .zip(&self.cap)
            .map(|(d, c)| d / c - 1.0)
            .fold(0.0, f64::max);
        Ok(())
    }

    /// r = dt/a_dt: the current system is (1 − r) C + r A.
    fn ratio(&self) -> f64 {
        self.dt / self.a_dt
    }

    /// y = ((1 − r) C + r A) x, the current step's C − θ dt L x (A x itself where r = 1, the
    /// steps of the length A was assembled for, bit for bit). `gather`: A's product as the
    /// parallel gather Aᵀx, which is A x for the symmetric systems.
    fn product(&self, x: &[f64], y: &mut [f64], gather: bool) {
        match &self.factor {
            // The same numbers, from 32-bit indices where the hierarchy keeps them.
            Factor::Amg(h) if gather => h.product(&self.a, x, y),
            _ if gather => self.a.matvec_transpose(x, y),
            _ => self.a.matvec(x, y),
        }
        let r = self.ratio();
        if r != 1.0 {
            for ((y, x), c) in y.iter_mut().zip(x).zip(&self.cap) {
                *y = (1.0 - r) * c * x + r * *y;
            }
        }
    }

    /// The solver in use.
    pub fn solver(&self) -> Solver {
        self.solver
    }

    /// The step.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The largest growing rate λ₊ of C⁻¹L, when the operator has growing modes and one was
    /// found.
    pub fn lambda_plus(&self) -> Option<f64> {
        self.lambda_plus
    }

    /// Stored entries of the Cholesky factor, known once the matrix is analysed (None before
    /// that or for another solver): its fill-in against `system_matrix().nnz()`.
    pub fn factor_nnz(&self) -> Option<usize> {
        match &self.factor {
            Factor::Cholesky(c) => Some(c.factor_nnz()),
            _ => None,
        }
    }

    /// The AMG hierarchy, once built (AMG-CG only).
    pub fn hierarchy(&self) -> Option<&Amg> {
        match &self.factor {
            Factor::Amg(h) => Some(h),
            _ => None,
        }
    }

    /// Bytes of the preconditioner or factor (0 for Jacobi), once built.
    pub fn preconditioner_bytes(&self) -> usize {
        match &self.factor {
            Factor::None => 0,
            Factor::Cholesky(c) => c.factor_bytes(),
            // faer's sparse LU does not report its factor's size (README: not measured).
            Factor::Lu(_) => 0,
            Factor::Amg(h) => h.bytes(),
            Factor::Ilu(i) => i.bytes(),
        }
    }

    /// Wall seconds spent so far building factors and preconditioners.
    pub fn setup_seconds(&self) -> f64 {
        self.setup_seconds
    }

    /// The assembled C − θ dt L, at the dt it was assembled for (the stepper's first, or for
    /// K(T) the current step's; L has its pattern).
    pub fn system_matrix(&self) -> &Csc {
        &self.a
    }

    /// A new step. A direct solver refactorises at the next step (the same pattern); a
    /// Krylov solver keeps its preconditioner, built for the stored matrix (see [`Implicit`]).
    pub fn set_dt(&mut self, dt: f64) -> Result<()> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(self.fail(format!("dt = {dt} must be positive and finite")));
        }
        if dt != self.dt {
            self.dt = dt;
            if matches!(self.solver, Solver::Cholesky | Solver::Lu) {
                self.factor_valid = false;
            }
        }
        Ok(())
    }

    /// Whether θ dt is within 10% of 1/λ₊.
    pub fn near_singular(&self) -> bool {
        self.lambda_plus
            .is_some_and(|lp| (self.options.theta * self.dt * lp - 1.0).abs() < 0.1)
    }

    fn fail(&self, what: impl fmt::Display) -> Error {
        Error::ImplicitStep {
            step: self.steps + 1,
            dt: self.dt,
            theta: self.options.theta,
            reason: what.to_string(),
        }
    }

    /// Factorises C − θ dt L if the current factor is stale, reusing the symbolic analysis.
    fn factorise(&mut self) -> Result<bool> {
        if self.factor_valid || !self.solver.needs_setup() {
            return Ok(false);
        }
        let start = std::time::Instant::now();
        // A direct solver factorises the current system: A, or (1 − r) C + r A for a step of
        // another length (a transient copy: the direct solvers serve the sizes that fit).
        let r = self.ratio();
        let direct = matches!(self.solver, Solver::Cholesky | Solver::Lu);
        let owned = if direct && r != 1.0 {
            let d: Vec<f64> = self.cap.iter().map(|c| (1.0 - r) * c).collect();
            Some(
                self.a
                    .diagonal_plus_scaled(&d, r)
                    .map_err(Error::Assembly)?,
            )
        } else {
            None
        };
        let system = owned.as_ref().unwrap_or(&self.a);
        let result = match (&mut self.factor, self.solver) {
            (_, Solver::Amg) => Amg::with_near_null(
                &self.a,
                self.options.amg.unwrap_or_else(|| {
                    let mut o = amg_options_for(self.op, self.set.dim(), &self.k);
                    // K(T) rebuilds the hierarchy at every Picard iterate, where the
                    // patterns' setup (2.2–3.6× the constants') costs more than their
                    // iterations save (setup and solve 10.8 against 6.4 s at 2.6e5).
                    if self.source.depends_on_field() {
                        o.stiff_near_null_quotient = None;
                    }
                    o
                }),
                // Recomputed at each setup rather than kept: 2^ν − 1 + 2ν vectors (100 MB at
                // 1e6 particles in 3D) against a pass over the positions, small beside the
                // hierarchy's setup.
                &near_null::lattice_parity(self.set),
            )
            .map(|h| {
                self.factor = Factor::Amg(h);
            }),
            (_, Solver::Bicgstab) => Ilu0::new(&self.a).map(|i| {
                self.factor = Factor::Ilu(i);
            }),
            (Factor::Cholesky(c), Solver::Cholesky) => c.refactor(system),
            (Factor::Lu(l), Solver::Lu) => l.refactor(system),
            (_, Solver::Cholesky) => Cholesky::factor(system).map(|c| {
                self.factor = Factor::Cholesky(c);
            }),
            _ => Lu::factor(system).map(|l| {
                self.factor = Factor::Lu(l);
            }),
        };
        self.setup_seconds += start.elapsed().as_secs_f64();
        result.map_err(|e| self.solve_error(e))?;
        self.factor_valid = true;
        Ok(true)
    }

    fn solve_error(&self, e: SolveError) -> Error {
        let hint = if self.near_singular() {
            " (θ dt is within 10% of 1/λ₊: the system is nearly singular)".to_string()
        } else {
            match e {
                // The residual grew past the right-hand side's size: the iteration diverged,
                // and more iterations will not help.
                SolveError::NotConverged { residual, .. } if residual > 1.0 => format!(
                    " (the residual grew: the solver diverged on this system; {})",
                    match self.solver {
                        Solver::Bicgstab => "solver = \"lu\" solves it directly, or a smaller time.dt makes it better conditioned",
                        _ => "a direct solver (cholesky, lu) or a smaller time.dt",
                    }
                ),
                SolveError::NotConverged { .. } => {
                    " (a smaller time.dt or a direct solver, cholesky or lu, converges)".into()
                }
                _ => String::new(),
            }
        };
        self.fail(format!("{e}{hint}"))
    }

    /// Advances `t` by one step of dt. For K(T), a step whose Picard iteration does not
    /// converge is split in two halves, and so on down to [`MAX_PICARD_SPLITS`] halvings,
    /// since the fixed point contracts faster over a shorter step (the radiation front at
    /// 16× its explicit step converged at 8×); dt itself is unchanged for the next step.
    pub fn step(&mut self, t: &mut [f64]) -> Result<StepReport> {
        let dt = self.dt;
        let report = self.step_split(t, dt, 0);
        self.set_dt(dt)?;
        report
    }

    /// A step of `dt`, split in halves where Picard stalls (`depth` halvings so far).
    fn step_split(&mut self, t: &mut [f64], dt: f64, depth: u32) -> Result<StepReport> {
        self.set_dt(dt)?;
        match self.step_once(t) {
            Err(Stalled(_)) if depth < MAX_PICARD_SPLITS => {
                let first = self.step_split(t, dt / 2.0, depth + 1)?;
                let second = self.step_split(t, dt / 2.0, depth + 1)?;
                Ok(first.then(second))
            }
            Err(Stalled(why)) => Err(self.fail(format!(
                "{why}, in substeps of dt/{} (the step split {MAX_PICARD_SPLITS} times); reduce time.dt",
                1u64 << depth
            ))),
            Err(Failed(e)) => Err(e),
            Ok(report) => Ok(report),
        }
    }

    /// One step of the current dt; a stalled Picard iteration is told apart from a failure.
    fn step_once(&mut self, t: &mut [f64]) -> std::result::Result<StepReport, StepFailure> {
        let n = t.len();
        if n != self.cap.len() {
            return Err(Failed(self.fail(format!(
                "field has {n} values for {} particles",
                self.cap.len()
            ))));
        }
        let nonlinear = self.source.depends_on_field();
        let mut flux_ratio_max = None;
        if nonlinear {
            // The explicit part and the first Picard iterate use K(T^n).
            let (k, flux_ratio) = self.conductivity_at(t)?;
            flux_ratio_max = larger(flux_ratio_max, flux_ratio);
            self.assemble(k)?;
        }
        // b = C T^n + (1 − θ) dt L(T^n) T^n, with θ a_dt L T^n = C T^n − A T^n from the
        // stored A = C − θ a_dt L (none for backward Euler).
        let theta = self.options.theta;
        let b: Vec<f64> = if theta == 1.0 {
            (0..n).map(|a| self.cap[a] * t[a]).collect()
        } else {
            let mut at = vec![0.0; n];
            self.a.matvec(t, &mut at);
            let explicit = (1.0 - theta) / theta * self.ratio();
            (0..n)
                .map(|a| {
                    let ct = self.cap[a] * t[a];
                    ct + explicit * (ct - at[a])
                })
                .collect()
        };
        let mut factorised = false;
        let mut iterations = 0;
        let mut picard = 0;
        let mut x_prev = t.to_vec();
        let last = loop {
            picard += 1;
            factorised |= !self.factor_valid && self.solver.needs_setup() && !self.jacobi_cut();
            let sol = self.solve(&b, &x_prev)?;
            iterations += sol.iterations;
            if !nonlinear {
                break sol;
            }
            let scale = sol.x.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let change = sol
                .x
                .iter()
                .zip(&x_prev)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            if change <= self.options.picard_tolerance * scale {
                break sol;
            }
            if picard == self.options.max_picard {
                return Err(Stalled(format!(
                    "{} with Picard iteration for K(T): no convergence after {picard} iterations (max |ΔT| = {change:e}, relative {:e}, tolerance {:e})",
                    self.solver,
                    change / scale,
                    self.options.picard_tolerance
                )));
            }
            // Implicit part at the new iterate: K changes, the pattern does not.
            let (k, flux_ratio) = self.conductivity_at(&sol.x)?;
            flux_ratio_max = larger(flux_ratio_max, flux_ratio);
            self.assemble(k)?;
            x_prev = sol.x;
        };
        if let Some(a) = last.x.iter().position(|v| !v.is_finite()) {
            return Err(Failed(self.fail(format!(
                "{}: non-finite T at particle {a} (residual {:e})",
                self.solver, last.residual
            ))));
        }
        t.copy_from_slice(&last.x);
        self.steps += 1;
        Ok(StepReport {
            solver: self.solver,
            iterations,
            residual: last.residual,
            picard_iterations: picard,
            factorised,
            near_singular: self.near_singular(),
            substeps: 1,
            substep_range: (self.dt, self.dt),
            flux_ratio_max,
        })
    }

    /// K for field `t`, and radiation's largest |F|/(cE) in it.
    fn conductivity_at(&self, t: &[f64]) -> Result<(Conductivity, Option<f64>)> {
        let mut scratch = Rates::new(0);
        self.source
            .evaluate(&self.ctx(&self.k), self.path, None, t, &mut scratch)
    }
}
