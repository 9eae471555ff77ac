//! The steps a scene takes, from the spectrum estimate: the stable explicit step, the step the
//! scene asks for, RKL2's super-step and stage count, and the warnings they raise. One
//! definition for the run loop, its warnings, `check` and the summary, so they cannot drift.

use super::MANY_STEPS;
use crate::scene::{Scene, Stepper};

/// The steps of a scene at one spectrum estimate, as the run takes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepPlan {
    /// The stable explicit step: 2/ρ(A) for forward Euler, RK2 and the steppers that count
    /// against it (RKL2, implicit), 6/ρ(A) for SSPRK(4,2); infinite when ρ(A) = 0.
    pub limit: f64,
    /// The scene's safety fraction of it: the explicit step, and the step RKL2's stage count
    /// is counted against.
    pub stable: f64,
    /// The step the scene asks for ([`wanted_step`]), before it is cut to land on a snapshot.
    pub wanted: f64,
    /// The step taken towards a snapshot `to_output` away: `wanted`, cut to land on it.
    pub step: f64,
}

impl StepPlan {
    /// The plan at spectral radius `radius` with the next snapshot `to_output` away.
    pub fn new(scene: &Scene, radius: f64, to_output: f64) -> Self {
        let limit = if radius > 0.0 {
            scene.stepper.stability_interval() / radius
        } else {
            f64::INFINITY
        };
        let stable = scene.safety * limit;
        let wanted = wanted_step(scene, stable, to_output);
        StepPlan {
            limit,
            stable,
            wanted,
            step: wanted.min(to_output),
        }
    }

    /// RKL2's stage count for [`step`](Self::step).
    pub fn rkl2_stages(&self) -> usize {
        crate::step::rkl2::stages_for(self.step, self.stable)
    }
}

/// The step a run asks for before it is cut to land on a snapshot: the scene's `dt`, or
/// `stable` (the safety fraction of the stable explicit step); for RKL2 the super-step (the
/// scene's `dt`, or t_end / [`DEFAULT_SUPER_STEPS`](crate::step::rkl2::DEFAULT_SUPER_STEPS)
/// but not below `stable`, and at most `to_output`, the time to the next snapshot), capped
/// where RKL2's stage count
/// stays accurate. One definition for the run loop, its warnings and `check`.
pub fn wanted_step(scene: &Scene, stable: f64, to_output: f64) -> f64 {
    match scene.stepper {
        Stepper::Explicit(_) => scene.dt.unwrap_or(stable),
        Stepper::Rkl2 => scene
            .dt
            .unwrap_or_else(|| {
                // Never shorter than the explicit step: two stages there cost what an RK2
                // step does, where a shorter super-step would cost more.
                let steps = crate::step::rkl2::default_super_steps(scene.field_dependent_k());
                to_output.min((scene.t_end / steps).max(stable))
            })
            .min(crate::step::rkl2::max_super_step(stable)),
        // The scene validation makes dt required for the implicit stepper.
        Stepper::Implicit { .. } => scene.dt.unwrap_or(stable),
    }
}

/// Warnings once the step is known: very many steps, or snapshots closer than the step (then
/// every step is cut to land on one, and the run takes one step per snapshot).
pub fn step_warnings(scene: &Scene, dt: f64) -> Vec<String> {
    let mut w = Vec::new();
    let steps = (scene.t_end / dt).ceil();
    let snapshots = (scene.t_end / scene.every).ceil();
    // An unbounded step (nothing diffuses: K = 0 everywhere) is one step per snapshot by
    // design, not a cut.
    if snapshots > steps && dt.is_finite() {
        w.push(format!(
            "output.every = {:e} is shorter than the step {dt:.4e}: every step is cut to land on a snapshot, so the run takes {snapshots:.0} steps instead of {steps:.0}",
            scene.every
        ));
    }
    if let (Stepper::Rkl2, Some(given)) = (scene.stepper, scene.dt) {
        // Only where the cap binds: a super-step that snapshots cut shorter anyway is not
        // limited by the stages.
        let interval = scene.every.min(scene.t_end);
        if dt < given * (1.0 - 1e-12) && dt < interval * (1.0 - 1e-12) {
            w.push(format!(
                "time.dt = {given:e} is longer than the longest super-step {} RKL2 stages allow at this spectrum: the run takes super-steps of {dt:.4e}",
                crate::step::rkl2::MAX_STAGES
            ));
        }
    }
    if steps.max(snapshots) > MANY_STEPS {
        w.push(format!(
            "about {:.4e} steps to t_end = {:e} (more than {MANY_STEPS:e}): check time.t_end, time.dt and output.every",
            steps.max(snapshots),
            scene.t_end
        ));
    }
    w
}

/// More steps than any run can take (at a microsecond a step, 11 days; the fastest step of
/// the fixtures takes about 10 µs): a scene asking for them is refused, not left to run until
/// `--max-wall` stops it.
pub const MAX_STEPS: f64 = 1e12;

/// The refusal of a scene whose step `dt` gives more than [`MAX_STEPS`] steps to t_end (or
/// infinitely many: t_end = 1e308), naming `time.dt` where the scene gives it and `time.t_end`
/// otherwise. One test for `run` and `check`.
pub fn step_refusal(scene: &Scene, dt: f64) -> Option<crate::scene::SceneError> {
    let steps = scene.t_end / dt;
    if steps <= MAX_STEPS {
        return None;
    }
    let key = if scene.dt.is_some() { "dt" } else { "t_end" };
    // An explicit step is held at the stable one: a longer dt would only blow up.
    let remedy = match scene.stepper {
        crate::scene::Stepper::Explicit(_) => {
            "a shorter time.t_end, or stepper = \"rkl2\" or \"implicit\", whose steps may be far longer than the explicit limit"
        }
        _ => "a longer time.dt or a shorter time.t_end",
    };
    Some(scene.error(
        "time",
        key,
        format!(
            "t_end = {:e} in steps of {dt:.4e} is {steps:.4e} steps, more than any run can take ({MAX_STEPS:e}); give {remedy}",
            scene.t_end
        ),
    ))
}

/// Steps of length `step` to `t_end` when each snapshot interval `every` ends a step (the
/// run cuts the step that would pass a snapshot time, `StepPlan::step`): ⌈every/step⌉ per
/// whole interval and ⌈rest/step⌉ for a last partial one, with the run's relative tolerance
/// 1e-14 on landing. `check` counts a run's steps this way.
pub fn steps_with_snapshots(t_end: f64, every: f64, step: f64) -> f64 {
    // An unbounded step (nothing diffuses: K = 0) takes one step per snapshot interval.
    if step.is_nan() || step <= 0.0 {
        return f64::INFINITY;
    }
    let every = every.min(t_end);
    let per = |length: f64| (length / step * (1.0 - 1e-14)).ceil().max(1.0);
    let whole = (t_end / every * (1.0 + 1e-14)).floor();
    let rest = t_end - whole * every;
    let last = if rest > 1e-14 * t_end { per(rest) } else { 0.0 };
    whole * per(every) + last
}

/// The warnings about an explicit run's given `time.dt` against the stable step `limit` that
/// an estimate of `iterations` Lanczos steps found: above it (growth), or within
/// [`SPECTRUM_CHECK_MARGIN`] below it where fewer iterations than [`SPECTRUM_ITERATIONS`] may
/// have over-estimated it. One text for `run` (stderr and `summary.json`) and `check`.
pub fn given_step_warnings(scene: &Scene, limit: f64, iterations: usize) -> Vec<String> {
    let (Some(given), Stepper::Explicit(_)) = (scene.dt, scene.stepper) else {
        return Vec::new();
    };
    // The longest step the run takes: snapshots closer than the given dt cut every step to
    // them (step_warnings says so), and a cut step below the limit does not grow.
    let dt = given.min(scene.every.min(scene.t_end));
    let what = if dt < given {
        format!("dt = {given:e}, cut to {dt:e} by output.every,")
    } else {
        format!("dt = {dt:e}")
    };
    if dt > limit && scene.monotone {
        // The limiter holds every stage inside its bounds at any dt, by cutting fluxes.
        vec![format!(
            "{what} is above the stable explicit step {limit:.3e}: the monotone limiter keeps the bounds, but by cutting most fluxes (a ring at 10× the step: limited_fraction 0.99, l1 3.5× the default step's); a step at or below the limit keeps the accuracy"
        )]
    } else if dt > limit {
        vec![format!(
            "{what} is above the stable explicit step {limit:.3e}: expect growth"
        )]
    } else if iterations < SPECTRUM_ITERATIONS && dt > (1.0 - SPECTRUM_CHECK_MARGIN) * limit {
        vec![format!(
            "{what} is within {:.0}% of the stable explicit step {limit:.3e}, which {iterations} Lanczos steps may over-estimate by that much: it may be above the limit",
            100.0 * SPECTRUM_CHECK_MARGIN
        )]
    } else {
        Vec::new()
    }
}

/// Lanczos iterations (rate evaluations) of the spectrum estimate where it sets the step.
pub const SPECTRUM_ITERATIONS: usize = 40;

/// The fewest a given step's check takes. Against 80 iterations, 12 under-estimate ρ by at
/// most 2.98% on every fixture and model scene (`gaussian_pulse_3d`; 1.3% or less on all but
/// it and `ring_3d`, 40 iterations within 0.09% everywhere; measured 2026-12-24), so a step
/// 5% above the limit is still flagged.
pub const SPECTRUM_ITERATIONS_CHECK: usize = 12;

/// The share of a run's planned rate evaluations that the estimate may cost where it only
/// checks a given step.
pub const SPECTRUM_SHARE: f64 = 0.05;

/// How much the check's fewer iterations may under-estimate ρ (2.98% measured at the floor,
/// [`SPECTRUM_ITERATIONS_CHECK`]): a given dt this close below the limit they report is
/// warned about too.
pub const SPECTRUM_CHECK_MARGIN: f64 = 0.04;

/// Where snapshots come at most this fraction of the stable step apart (at
/// [`SPECTRUM_ITERATIONS_CHECK`] iterations), the estimate stops there
/// ([`spectrum_settles_steps`]): the full estimate would have to find ρ more than 25% larger,
/// where 2.98% is the most measured, to take other steps.
pub const SPECTRUM_SETTLE_FRACTION: f64 = 0.8;

/// Whether a spectrum estimate of [`SPECTRUM_ITERATIONS_CHECK`] iterations at spectral radius
/// `radius` already fixes every step of the run, so that the estimate can stop there: an
/// explicit run without `time.dt`, of an operator without growing modes, whose snapshots (or
/// t_end) come at most [`SPECTRUM_SETTLE_FRACTION`] of the stable step apart. Every step is then cut to land on
/// a snapshot, at most `output.every` long, and the full estimate would cut it the same way
/// unless it found ρ 25% larger: the run takes the same steps to the bit, and only its
/// reported ρ and `dt_stable` come from fewer iterations (within 3% on the fixtures).
pub fn spectrum_settles_steps(scene: &Scene, radius: f64) -> bool {
    let (Stepper::Explicit(_), None) = (scene.stepper, scene.dt) else {
        return false;
    };
    // Español–Revenga's and the direct operator's growing modes need every iteration to be
    // found (review: ER's λ_max came out −8.6e-3 instead of +1.3e-4 at 12, and the run lost
    // its growing-modes warning).
    if scene.operator.properties().growing_modes {
        return false;
    }
    let longest = scene.every.min(scene.t_end);
    let stable = StepPlan::new(scene, radius, longest).stable;
    longest <= SPECTRUM_SETTLE_FRACTION * stable
}

/// The run's spectrum estimate: `iterations` ([`spectrum_iterations`]) rate evaluations,
/// or [`SPECTRUM_ITERATIONS_CHECK`] where those already fix every step
/// ([`spectrum_settles_steps`]). `run` and `check` both take it, so `check` prints the run's dt.
pub fn estimate_spectrum(
    scene: &Scene,
    sys: &mut crate::step::Diffusion,
    t: &[f64],
    iterations: usize,
) -> crate::error::Result<crate::step::timestep::Spectrum> {
    let enough = |radius: f64| spectrum_settles_steps(scene, radius);
    let early = crate::step::timestep::EarlyStop {
        at: SPECTRUM_ITERATIONS_CHECK,
        enough: &enough,
    };
    crate::step::timestep::estimate_with(sys, t, iterations, Some(early))
}

/// Whether the spectrum estimate only checks a step the scene gives (an explicit integrator or
/// implicit with `time.dt`) rather than setting one (no dt, or RKL2's stage count). Then a
/// K(T) run does not re-estimate it as K changes: nothing but a warning would use it.
pub fn estimate_checks_only(scene: &Scene) -> bool {
    scene.dt.is_some() && !matches!(scene.stepper, Stepper::Rkl2)
}

/// Rate evaluations the spectrum estimate takes. Where it sets the step (no `time.dt`) or
/// the operator has growing modes (Español–Revenga's top Ritz value and the direct
/// operator's power iteration need every iteration to find them), [`SPECTRUM_ITERATIONS`].
/// Where a run is given its dt, the estimate is held to [`SPECTRUM_SHARE`] of the run's
/// planned rate evaluations, and at least [`SPECTRUM_ITERATIONS_CHECK`]:
/// - an explicit run (Euler, RK2, SSPRK(4,2)) or an implicit one only checks that step and
///   reports ρ(A) (an implicit step is counted as one evaluation, the least a solve costs);
/// - an RKL2 run's given super-step still takes its stage count from ρ, against the safety
///   fraction of the stable step; each super-step is counted as two evaluations (its fewest
///   stages, so the budget is never over-counted). The floor's under-estimate of ρ (within
///   [`SPECTRUM_CHECK_MARGIN`]) is covered by that fraction, so a scene whose `time.safety`
///   leaves less than the margin keeps every iteration.
///
/// Lanczos's extreme Ritz values converge from inside the spectrum, so fewer iterations can
/// only under-estimate ρ, by what the floor allows. The share is per estimate: an RKL2 run
/// whose K follows the field re-estimates every 20 super-steps at this count too.
pub fn spectrum_iterations(scene: &Scene, op: crate::operator::OperatorName) -> usize {
    let p = op.properties();
    let (Some(dt), true) = (scene.dt, p.symmetric && !p.growing_modes) else {
        return SPECTRUM_ITERATIONS;
    };
    let evaluations_per_step = match scene.stepper {
        Stepper::Explicit(i) => i.evaluations() as f64,
        Stepper::Rkl2 if scene.safety > 1.0 - SPECTRUM_CHECK_MARGIN => {
            return SPECTRUM_ITERATIONS;
        }
        Stepper::Rkl2 => 2.0,
        Stepper::Implicit { .. } => 1.0,
    };
    let steps = (scene.t_end / dt)
        .ceil()
        .max((scene.t_end / scene.every).ceil());
    let budget = (SPECTRUM_SHARE * evaluations_per_step * steps).floor();
    if budget >= SPECTRUM_ITERATIONS as f64 {
        SPECTRUM_ITERATIONS
    } else {
        (budget as usize).max(SPECTRUM_ITERATIONS_CHECK)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::OperatorName::{Brookshaw, DirectSecondDerivative, EspanolRevenga};

    fn scene(time: &str) -> Scene {
        scene_every(time, 0.5)
    }

    fn scene_every(time: &str, every: f64) -> Scene {
        let text = format!(
            "name = \"s\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 16\n[operator]\nname = \"brookshaw\"\n[time]\nt_end = 1.0\n{time}\n[output]\nevery = {every}\n"
        );
        crate::scene::parse("test.toml", &text).unwrap()
    }

    #[test]
    fn steps_count_the_cuts_that_land_on_snapshots() {
        // dt 2.18e-3 with snapshots every 2.5e-3 to t = 0.01: two steps per interval, 8 in
        // all (the review's case, where t_end/dt gave 5).
        assert_eq!(steps_with_snapshots(0.01, 2.5e-3, 2.18e-3), 8.0);
        // A step that divides the interval: no cut.
        assert_eq!(steps_with_snapshots(1.0, 0.25, 0.05), 20.0);
        // Snapshots closer than the step: one step per interval.
        assert_eq!(steps_with_snapshots(1.0, 0.1, 0.3), 10.0);
        // A last partial interval: t_end = 1, every 0.3: three whole (4 steps each of 0.08)
        // and 0.1 left (2 steps).
        assert_eq!(steps_with_snapshots(1.0, 0.3, 0.08), 14.0);
        assert!(steps_with_snapshots(1.0, 0.5, 0.0).is_infinite());
        // Nothing diffuses (K = 0): one step per snapshot interval, as the run takes.
        assert_eq!(steps_with_snapshots(1.0, 0.25, f64::INFINITY), 4.0);
    }

    #[test]
    fn a_given_step_is_checked_with_fewer_iterations_on_short_runs_only() {
        // No dt: the estimate sets the step and takes every iteration.
        assert_eq!(
            spectrum_iterations(&scene(""), Brookshaw),
            SPECTRUM_ITERATIONS
        );
        // 1000 Euler steps: 5% is 50 evaluations, more than the 40 that set a step.
        let long = scene("integrator = \"euler\"\ndt = 1e-3");
        assert_eq!(spectrum_iterations(&long, Brookshaw), SPECTRUM_ITERATIONS);
        // 500 RK2 steps plan 1000 evaluations: the same.
        let rk2 = scene("integrator = \"rk2\"\ndt = 2e-3");
        assert_eq!(spectrum_iterations(&rk2, Brookshaw), SPECTRUM_ITERATIONS);
        // 100 SSPRK(4,2) steps plan 400 evaluations: 5% is 20.
        let ssp = scene("integrator = \"ssprk42\"\ndt = 1e-2");
        assert_eq!(spectrum_iterations(&ssp, Brookshaw), 20);
        // 500 Euler steps: 25 evaluations; 100 steps: 5, raised to the floor.
        let short = scene("integrator = \"euler\"\ndt = 2e-3");
        assert_eq!(spectrum_iterations(&short, Brookshaw), 25);
        let shorter = scene("integrator = \"euler\"\ndt = 1e-2");
        assert_eq!(
            spectrum_iterations(&shorter, Brookshaw),
            SPECTRUM_ITERATIONS_CHECK
        );
        // Operators with growing modes keep every iteration to find them.
        for op in [EspanolRevenga, DirectSecondDerivative] {
            assert_eq!(spectrum_iterations(&short, op), SPECTRUM_ITERATIONS);
        }
        // A given RKL2 super-step is counted as two evaluations: 100 super-steps are 200,
        // 5% of them 10, raised to the floor; 1000 super-steps give 100, capped at 40. No
        // dt: the estimate sets the super-step and takes every iteration. A safety that
        // leaves less than the floor's margin keeps every iteration.
        let rkl2 = scene("stepper = \"rkl2\"\ndt = 1e-2");
        assert_eq!(
            spectrum_iterations(&rkl2, Brookshaw),
            SPECTRUM_ITERATIONS_CHECK
        );
        let rkl2_many = scene("stepper = \"rkl2\"\ndt = 1e-3");
        assert_eq!(
            spectrum_iterations(&rkl2_many, Brookshaw),
            SPECTRUM_ITERATIONS
        );
        let rkl2_300 = scene("stepper = \"rkl2\"\ndt = 3.3e-3");
        assert_eq!(spectrum_iterations(&rkl2_300, Brookshaw), 30);
        let rkl2_no_dt = scene("stepper = \"rkl2\"");
        assert_eq!(
            spectrum_iterations(&rkl2_no_dt, Brookshaw),
            SPECTRUM_ITERATIONS
        );
        let rkl2_edge = scene("stepper = \"rkl2\"\ndt = 1e-2\nsafety = 0.99");
        assert_eq!(
            spectrum_iterations(&rkl2_edge, Brookshaw),
            SPECTRUM_ITERATIONS
        );
        for op in [EspanolRevenga, DirectSecondDerivative] {
            assert_eq!(spectrum_iterations(&rkl2, op), SPECTRUM_ITERATIONS);
        }
        // An implicit step is counted as one evaluation.
        let implicit = scene("stepper = \"implicit\"\ndt = 2e-3");
        assert_eq!(spectrum_iterations(&implicit, Brookshaw), 25);
        // Snapshots closer than the step cut every step at one: 500 snapshots of 100-step
        // Euler are 500 steps, 25 evaluations.
        let cut = scene_every("integrator = \"euler\"\ndt = 1e-2", 2e-3);
        assert_eq!(spectrum_iterations(&cut, Brookshaw), 25);
        assert!(estimate_checks_only(&cut) && !estimate_checks_only(&rkl2));
        assert!(!estimate_checks_only(&scene("")));
    }

    /// The estimate stops at 12 iterations only where an explicit run without a dt has its
    /// snapshots at most 0.8 of the stable step apart (RK2: 0.9 · 2/ρ). With every = 0.5 and
    /// t_end = 1, ρ = 2.88 puts them at 0.8 of it; a larger ρ (a shorter stable step) does not.
    #[test]
    fn the_estimate_settles_the_steps_only_where_snapshots_cut_every_step() {
        let every = scene("");
        let edge = 0.9 * 2.0 * SPECTRUM_SETTLE_FRACTION / 0.5;
        assert!(spectrum_settles_steps(&every, edge * (1.0 - 1e-9)));
        assert!(spectrum_settles_steps(&every, 0.01));
        assert!(!spectrum_settles_steps(&every, edge * (1.0 + 1e-9)));
        // t_end shorter than every: the one step is t_end.
        let short = scene_every("", 5.0);
        let edge = 0.9 * 2.0 * SPECTRUM_SETTLE_FRACTION / 1.0;
        assert!(spectrum_settles_steps(&short, edge * (1.0 - 1e-9)));
        assert!(!spectrum_settles_steps(&short, edge * (1.0 + 1e-9)));
        // Nor an operator whose growing modes the later iterations find.
        for op in ["espanol_revenga", "direct_second_derivative"] {
            let mut growing = scene("");
            growing.operator = op.parse().unwrap();
            assert!(!spectrum_settles_steps(&growing, 0.01), "{op}");
        }
        // A given dt, RKL2 (its stage count needs ρ) and implicit runs never stop early.
        for time in [
            "dt = 1e-3",
            "stepper = \"rkl2\"",
            "stepper = \"implicit\"\ndt = 1e-3",
        ] {
            assert!(!spectrum_settles_steps(&scene(time), 0.01), "{time}");
        }
    }
}
