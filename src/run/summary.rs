//! `summary.json`: what a run measured, and the figures computed from the final field.

use super::state::RunState;
use super::stepping::Stepping;
use crate::particles::ParticleSet;
use crate::scene::{ConductivitySpec, ProblemSpec, Scene, Stepper};
use crate::setup::Prepared;
use crate::step::timestep::paper_coefficient;
use crate::step::Diffusion;
use serde::Serialize;

/// The `summary.json` contract (field names are relied on outside the repository: add, never
/// rename). Non-finite numbers are written as null.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Bumped when a field changes meaning.
    pub schema_version: u32,
    /// Scene name.
    pub name: String,
    /// Problem preset.
    pub problem: String,
    /// `[physics] model`: heat | radiation | dust (`field_min`, `field_max` and the errors are
    /// those of T, E or ε).
    pub model: String,
    /// Dimension.
    pub dim: usize,
    /// Particle count.
    pub n_particles: usize,
    /// Mean neighbours, self excluded.
    pub neighbours_mean: f64,
    /// Operator.
    pub operator: String,
    /// Kernel.
    pub kernel: String,
    /// h_fact.
    pub hfact: f64,
    /// Path (fast | reference).
    pub path: String,
    /// Stepper.
    pub stepper: String,
    /// Steps taken (super-steps for RKL2).
    pub steps: usize,
    /// Rate evaluations, the spectrum estimates included.
    pub rate_evaluations: usize,
    /// Smallest step taken (steps shortened to land on an output time included).
    pub dt_min: Option<f64>,
    /// Largest step taken.
    pub dt_max: Option<f64>,
    /// Time reached.
    pub t_end: f64,
    /// Wall-clock seconds of the whole run.
    pub wall_seconds: f64,
    /// The conserved Σ m u at the start: Σ m c_v T (heat), Σ m ξ (radiation), Σ m ε (dust).
    pub energy_initial: Option<f64>,
    /// The same at the end.
    pub energy_final: Option<f64>,
    /// (final − initial) / Σ m |u₀| (u = c_v T, ξ or ε).
    pub energy_rel_drift: Option<f64>,
    /// Smallest value of the field (T; E for radiation, ε for dust) over all particles and
    /// every step (not only the snapshots).
    pub field_min: Option<f64>,
    /// Largest value of the field over all particles and every step.
    pub field_max: Option<f64>,
    /// Σ V|e| / Σ V at t_end, e = T − T_ref.
    pub l1: Option<f64>,
    /// (Σ V e² / Σ V)^½.
    pub l2: Option<f64>,
    /// max |e|.
    pub linf: Option<f64>,
    /// Ring: Σ_{r ∉ (0.5, 0.7)} V (T − 10). The problem's own keys (the ring's three, the
    /// loops' ratio) hold their value even where it is not finite, which JSON writes as null.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_leak: Option<f64>,
    /// Ring: Σ_{r ∉ (0.5, 0.7)} V |T − 10| (undershoots no longer cancel leaked heat).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_leak_abs: Option<f64>,
    /// Ring: Σ_{r ∉ (0.5, 0.7)} V max(T − 10, 0), the heat found outside the annulus
    /// (undershoots left out, where `e_leak` subtracts them).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_leak_heat: Option<f64>,
    /// Loops: κ_∥ / κ_⊥,eff.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kappa_ratio: Option<f64>,
    /// Radiation: the largest |F|/(cE) = λ(R) R over every rate evaluation of the run (this
    /// process's part of a resumed run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flux_ratio_max: Option<f64>,
    /// radiation_front: the largest distance from the centre at which E exceeds
    /// cold + 10⁻³ (hot − cold), at t_end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub front_radius: Option<f64>,
    /// Spectral radius estimate of dT/dt = A T at the start.
    pub spectral_radius: Option<f64>,
    /// Largest eigenvalue estimate (> 0: growing modes).
    pub lambda_max: Option<f64>,
    /// The stable explicit step of the scene's integrator: 2/ρ(A) for forward Euler and RK2
    /// (and the step RKL2 and implicit runs are counted against), 6/ρ(A) for SSPRK(4,2).
    pub dt_stable: Option<f64>,
    /// The paper's C h²/κ_max for comparison (docs/theory.md §5): a forward-Euler step, so
    /// compare it with `dt_stable` of Euler or RK2 (SSPRK(4,2)'s is 3× that).
    pub dt_paper: Option<f64>,
    /// RKL2 stages per super-step (last one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rkl2_stages: Option<usize>,
    /// Implicit: the linear solver used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    /// Implicit: Krylov and Picard iterations, summed over steps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub linear_iterations: Option<usize>,
    /// Implicit, Cholesky: the entries its supernodal factor stores (the fill-in, with the
    /// zeros inside its dense blocks: it can exceed N(N + 1)/2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub factor_nnz: Option<usize>,
    /// Implicit: the linear solver's preconditioner: `none` (direct solvers), `jacobi` (cg,
    /// minres), `amg` (smoothed aggregation), `ilu0` (bicgstab).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preconditioner: Option<String>,
    /// Implicit: wall seconds this process spent building factors and preconditioners
    /// (included in `seconds_per_step`, which counts whole steps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub setup_seconds: Option<f64>,
    /// Implicit AMG-CG: levels of the hierarchy, finest first, as unknowns per level.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amg_levels: Option<Vec<usize>>,
    /// Implicit AMG-CG: near-null vectors the hierarchy represents, the constant included
    /// (more than 1 where the lattice's parity patterns are near-null, as for 2FD).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amg_near_null_vectors: Option<usize>,
    /// Implicit: bytes of the factor or preconditioner (0 for Jacobi).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preconditioner_bytes: Option<usize>,
    /// Monotone runs: the mean fraction of pair fluxes (with a non-zero flux) that the
    /// limiter reduced, over every limited rate evaluation; null when the option is off.
    pub limited_fraction: Option<f64>,
    /// `[operator] monotone`: whether the explicit stages were flux-limited.
    pub monotone: bool,
    /// Monotone runs: `[operator] limiter_passes`, the limiter's passes per rate evaluation;
    /// null when the option is off.
    pub limiter_passes: Option<usize>,
    /// Monotone runs: `[operator] checkerboard_damping`, β of the damping of grid-scale
    /// extrema (0: off); null when the option is off.
    pub checkerboard_damping: Option<f64>,
    /// `on` when the rate evaluations streamed over the cached operator (stored pair data,
    /// `[operator] cache`), `off` when every pair was evaluated on the fly.
    pub cache: String,
    /// Bytes of the cached operator (0 when off).
    pub cache_bytes: usize,
    /// Why the cache is on or off (the scene's setting, the stepper, the memory budget).
    pub cache_reason: String,
    /// The SIMD version the fast paths ran (`avx512`, `avx2`, `portable`: the CPU's best
    /// unless `SPHDIFF_SIMD` forced a lower one; the numbers are the same).
    pub simd_version: String,
    /// Wall seconds from the start of the run to its first step: admission, particles,
    /// density, conductivity, the cache, the spectrum estimate, the first snapshot and
    /// checkpoint.
    pub seconds_before_first_step: Option<f64>,
    /// Wall seconds of the initial spectrum estimate (Lanczos; made even where a dt is given,
    /// for the stability warning and `dt_stable`), part of `seconds_before_first_step`; 0 on
    /// a resumed run, which reads the saved spectrum.
    pub spectrum_seconds: Option<f64>,
    /// Mean wall seconds inside one step (the stepper alone: no setup, snapshots or
    /// checkpoints), over the steps this process took.
    pub seconds_per_step: Option<f64>,
    /// Peak resident memory of the process (VmHWM, Linux), bytes: what `check`'s memory
    /// estimate is measured against.
    pub peak_memory_bytes: Option<f64>,
    /// Snapshots written.
    pub snapshots: usize,
    /// Warnings raised.
    pub warnings: Vec<String>,
    /// The field blew up: its range over the run grew to more than 10× its width at t = 0,
    /// which only a growing mode does (the warnings say which). `sphdiff run` then exits 1
    /// after writing everything.
    pub blown_up: bool,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// What the loop measured besides its state.
pub(super) struct Measured {
    /// Wall seconds of the whole run.
    pub wall_seconds: f64,
    /// Wall seconds inside steps in this process.
    pub stepping_seconds: f64,
    /// Wall seconds from the start of the run to its first step.
    pub before_first_step: f64,
    /// Wall seconds of the initial spectrum estimate (0 on a resume, which reads it).
    pub spectrum_seconds: f64,
    /// Steps this process took (a resumed run counts its own).
    pub steps_here: usize,
    /// The paper's step at t = 0 (K of the initial field).
    pub dt_paper: Option<f64>,
    /// Why the operator is or is not cached.
    pub cache_reason: String,
    /// Warnings raised.
    pub warnings: Vec<String>,
}

/// The summary of a run that ended in `state` with field `t`.
pub(super) fn summarise(
    scene: &Scene,
    p: &Prepared,
    sys: &Diffusion,
    stepping: &Stepping,
    state: &RunState,
    t: &[f64],
    measured: Measured,
) -> Summary {
    let set = &p.set;
    let time = state.time;
    let energy_final = sys.energy(t);
    let errs = errors(scene, set, t, time);
    let mut warnings = measured.warnings;
    if errs.is_some_and(|e| !e.2.is_finite()) {
        // A NaN reference leaves every norm out: an l∞ over the finite particles alone
        // would read as a measurement.
        warnings.push(format!(
            "the exact solution is not finite at some particle at t = {time:e}: l1, l2 and linf are left out"
        ));
    }
    let leak =
        matches!(scene.problem, ProblemSpec::Ring).then(|| crate::problem::ring::leak(set, t));
    let implicit = stepping.implicit();
    let first = &state.first_spectrum;
    Summary {
        schema_version: 1,
        name: scene.name.clone(),
        problem: scene.problem.name().into(),
        model: scene.model.name().into(),
        dim: scene.dim,
        n_particles: set.len(),
        neighbours_mean: p.neighbours.mean_count(),
        operator: scene.operator.to_string(),
        kernel: scene.kernel.to_string(),
        hfact: scene.hfact,
        path: scene.path.as_str().into(),
        stepper: match scene.stepper {
            Stepper::Explicit(i) => format!("explicit({})", i.as_str()),
            s => s.as_str().to_string(),
        },
        steps: state.steps,
        rate_evaluations: sys.evaluations,
        dt_min: finite(state.dt_range.0),
        dt_max: finite(state.dt_range.1).filter(|&d| d > 0.0),
        t_end: time,
        wall_seconds: measured.wall_seconds,
        energy_initial: finite(state.energy_initial),
        energy_final: finite(energy_final),
        energy_rel_drift: finite((energy_final - state.energy_initial) / state.energy_abs),
        field_min: finite(state.field_range.0),
        field_max: finite(state.field_range.1),
        l1: errs.and_then(|e| finite(e.0)),
        l2: errs.and_then(|e| finite(e.1)),
        linf: errs.and_then(|e| finite(e.2)),
        // The problem's own keys are written for their problem whatever their value: a
        // non-finite one as JSON null (serde_json's form of NaN and ±∞), not left out.
        e_leak: leak.map(|l| l.signed),
        e_leak_abs: leak.map(|l| l.abs),
        e_leak_heat: leak.map(|l| l.heat),
        kappa_ratio: loops_ratio(scene, set, t, time),
        flux_ratio_max: sys.flux_ratio_max,
        front_radius: front_radius(scene, set, t),
        spectral_radius: finite(first.radius),
        lambda_max: finite(first.lambda_max),
        dt_stable: finite(crate::plan::StepPlan::new(scene, first.radius, scene.every).limit),
        dt_paper: measured.dt_paper.and_then(finite),
        rkl2_stages: stepping.rkl2_stages(),
        solver: implicit.map(|i| i.solver().as_str().to_string()),
        linear_iterations: implicit.map(|_| state.linear_iterations),
        factor_nnz: implicit.and_then(|i| i.factor_nnz()),
        preconditioner: implicit.map(|i| i.solver().preconditioner().to_string()),
        setup_seconds: implicit.map(|i| i.setup_seconds()),
        amg_levels: implicit
            .and_then(|i| i.hierarchy())
            .map(|h| h.level_sizes()),
        amg_near_null_vectors: implicit
            .and_then(|i| i.hierarchy())
            .map(|h| h.near_null_vectors()),
        preconditioner_bytes: implicit.map(|i| i.preconditioner_bytes()),
        limited_fraction: scene.monotone.then(|| sys.limiter.fraction()),
        monotone: scene.monotone,
        limiter_passes: scene.monotone.then_some(scene.limiter_passes),
        checkerboard_damping: scene.monotone.then_some(scene.checkerboard_damping),
        cache: if sys.cache().is_some() { "on" } else { "off" }.into(),
        cache_bytes: sys.cache().map_or(0, |c| c.bytes()),
        cache_reason: measured.cache_reason,
        simd_version: crate::simd::selected().to_string(),
        seconds_before_first_step: finite(measured.before_first_step),
        spectrum_seconds: finite(measured.spectrum_seconds),
        seconds_per_step: finite(measured.stepping_seconds / measured.steps_here.max(1) as f64),
        peak_memory_bytes: crate::bench::peak_rss(),
        snapshots: state.snapshots,
        warnings,
        blown_up: state.blown_up(),
    }
}

/// Error norms of the reported field (T, E or ε) of `t` against the scene's reference at
/// `time`.
pub fn errors(scene: &Scene, set: &ParticleSet, t: &[f64], time: f64) -> Option<(f64, f64, f64)> {
    let rho_cv = scene.exact_rho_cv();
    let (mut s1, mut s2, mut vol, mut linf) = (0.0, 0.0, 0.0, 0.0f64);
    for a in 0..set.len() {
        let x = set.position(a);
        let r = scene
            .problem
            .error_reference(x, time, &set.domain, &scene.conductivity, rho_cv)?;
        let e = scene.model.primary(set.rho[a], t[a]) - r;
        let v = set.volume(a);
        s1 += v * e.abs();
        s2 += v * e * e;
        vol += v;
        // f64::max drops a NaN; the norm of a NaN error is NaN.
        linf = if e.is_nan() || linf.is_nan() {
            f64::NAN
        } else {
            linf.max(e.abs())
        };
    }
    Some((s1 / vol, (s2 / vol).sqrt(), linf))
}

/// The paper's explicit step C h²/κ_max with κ_max the largest eigenvalue of K/(ρ c_v).
pub(super) fn paper_dt(scene: &Scene, p: &Prepared, sys: &Diffusion, t: &[f64]) -> Option<f64> {
    let k = sys.conductivity_at(t).ok()?;
    let set = &p.set;
    let mut worst = f64::INFINITY;
    for a in 0..set.len() {
        let kmax =
            crate::conductivity::eigenvalues(&k.tensor()[a])[2] / (set.rho[a] * sys.c_v.at(a));
        if kmax > 0.0 {
            worst = worst.min(set.h[a] * set.h[a] / kmax);
        }
    }
    Some(paper_coefficient(scene.operator, scene.dim) * worst)
}

/// radiation_front: the largest |x − c| where E > cold + 10⁻³ (hot − cold).
pub fn front_radius(scene: &Scene, set: &ParticleSet, t: &[f64]) -> Option<f64> {
    let ProblemSpec::RadiationFront { hot, cold, .. } = scene.problem else {
        return None;
    };
    let threshold = cold + 1e-3 * (hot - cold);
    let centre: Vec<f64> = (0..set.dim())
        .map(|i| set.domain.lo[i] + 0.5 * set.domain.len[i])
        .collect();
    Some(
        (0..set.len())
            .filter(|&a| t[a] > threshold)
            .map(|a| {
                let x = set.position(a);
                (0..set.dim())
                    .map(|i| (x[i] - centre[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max),
    )
}

fn loops_ratio(scene: &Scene, set: &ParticleSet, t: &[f64], time: f64) -> Option<f64> {
    let (r0, sigma) = match scene.problem {
        ProblemSpec::Loops { r0, sigma } => (r0, sigma),
        _ => return None,
    };
    let kappa_par = match scene.conductivity {
        ConductivitySpec::Azimuthal { kappa_parallel, .. } => kappa_parallel,
        _ => return None,
    };
    let r: Vec<f64> = (0..set.len())
        .map(|a| (set.pos[0][a].powi(2) + set.pos[1][a].powi(2)).sqrt())
        .collect();
    let v: Vec<f64> = (0..set.len()).map(|a| set.volume(a)).collect();
    let t0: Vec<f64> = (0..set.len())
        .map(|a| crate::problem::loops::initial(set.position(a), r0, sigma))
        .collect();
    let s2 = crate::problem::loops::second_moment(&r, &v, t, r0);
    let s2_0 = crate::problem::loops::second_moment(&r, &v, &t0, r0);
    let k_eff = crate::problem::loops::kappa_perp_eff(s2, s2_0, time);
    Some(crate::problem::loops::kappa_ratio(kappa_par, k_eff))
}
