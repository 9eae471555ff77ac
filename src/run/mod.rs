//! Runs a scene: particles → density → conductivity → stepper → snapshots and summary.
//! Nothing here prints; progress goes to a callback and the CLI decides how to show it.
//!
//! The files follow the run's seams: `system.rs` (scene → particles, initial field,
//! conductivity), `stepping.rs` (one step of the scene's stepper), `state.rs` (what a
//! checkpoint keeps), `snapshot.rs` (the `.vtu` files and the `.pvd`), `summary.rs`
//! (`summary.json`), and this file, the loop that ties them together.

mod export;
mod snapshot;
mod state;
mod stepping;
mod summary;
mod system;

pub use export::{export_matrix, MatrixExport};
pub use snapshot::{checkpoint_path, earlier_outputs, pvd_path, resumable_series, snapshot_name};
pub use summary::{errors, Summary};
pub use system::{
    check_initial_bounds, conductivity, initial_field, particles, setup_error, system,
};

use crate::plan::StepPlan;
use snapshot::Writer;
use state::RunState;
use stepping::Stepping;
use summary::{paper_dt, summarise, Measured};

use crate::checkpoint::Checkpoint;
use crate::error::{Error, Result};
use crate::output::pvd::Collection;
use crate::scene::Scene;
use crate::setup::Prepared;
use crate::step::check_finite;
use std::path::PathBuf;
use std::time::Instant;

pub use crate::plan::SPECTRUM_ITERATIONS;
/// RK2 steps between re-estimates of the spectrum when K depends on T.
pub const RESTIMATE_EVERY: usize = 20;

/// Steps between re-estimates of the spectrum when K depends on T. For the explicit
/// integrators, as much simulated time as [`RESTIMATE_EVERY`] RK2 steps, so one with a longer
/// stable step (SSPRK(4,2)'s is three times RK2's) does not let K drift three times as far on
/// a stale estimate; RKL2 and the implicit stepper keep [`RESTIMATE_EVERY`] steps.
pub fn restimate_every(stepper: crate::scene::Stepper) -> usize {
    // RK2's interval is 2; RKL2 and the implicit stepper count against that one too.
    let steps = RESTIMATE_EVERY as f64 * 2.0 / stepper.stability_interval();
    (steps.round() as usize).max(1)
}

/// What the run reports as it goes.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Simulated time.
    pub time: f64,
    /// End time.
    pub t_end: f64,
    /// Steps (super-steps for RKL2).
    pub steps: usize,
    /// Last step.
    pub dt: f64,
    /// Wall time so far, setup included.
    pub wall: f64,
    /// Wall time since the first step of this process began (setup excluded): with
    /// `time_start`, what an estimate of the time left should use.
    pub stepping_wall: f64,
    /// Simulated time the stepping of this process started from (0, or a resumed run's).
    pub time_start: f64,
    /// Smallest T now (after this step).
    pub field_min: f64,
    /// Largest T now.
    pub field_max: f64,
}

/// How to run.
pub struct RunOptions<'a> {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Stop after this many steps (an error, so the run is not mistaken for complete).
    pub max_steps: Option<usize>,
    /// Stop after this many wall seconds.
    pub max_wall: Option<f64>,
    /// Called after every step.
    pub progress: &'a mut dyn FnMut(&Progress),
    /// Warnings for the user (an explicit dt above the stable limit, box adjusted, …).
    pub warn: &'a mut dyn FnMut(&str),
    /// Continue from the checkpoint in `out_dir` instead of starting at t = 0.
    pub resume: bool,
    /// Memory the run may use, bytes (None: MemAvailable); a scene estimated above it is
    /// refused before anything is allocated ([`crate::plan::admit`]).
    pub memory_limit: Option<f64>,
    /// Stop after the step in progress once this is set (the binary sets it on SIGINT and
    /// SIGTERM), as `--max-wall` does: with a checkpoint of that step, an error.
    pub interrupt: Option<&'a std::sync::atomic::AtomicBool>,
    /// Remove this scene's earlier outputs in `out_dir` (`--force`), just before the first
    /// snapshot: a run refused on its particles (a K negative somewhere) keeps them.
    pub replace_earlier: bool,
}

/// Runs `scene` to its end time and returns the summary (also written as `summary.json`).
pub fn run(scene: &Scene, opts: &mut RunOptions) -> Result<Summary> {
    run_with_field(scene, opts).map(|(s, _, _)| s)
}

/// Runs `scene` into a fresh scratch directory (the system's temporary directory, named by
/// `tag` and the process id; removed afterwards, whatever happened), with warnings told to
/// `warn` and no progress: for callers that want the numbers, not the files (the
/// verification suite, the tests).
pub fn run_in_scratch(
    scene: &Scene,
    tag: &str,
    warn: &mut dyn FnMut(&str),
) -> Result<(Summary, Prepared, Vec<f64>)> {
    run_in_scratch_watched(scene, tag, warn, &mut |_| {})
}

/// As [`run_in_scratch`], also calling `progress` after every step.
pub fn run_in_scratch_watched(
    scene: &Scene,
    tag: &str,
    warn: &mut dyn FnMut(&str),
    progress: &mut dyn FnMut(&Progress),
) -> Result<(Summary, Prepared, Vec<f64>)> {
    let dir = std::env::temp_dir().join(format!("sphdiff_{tag}_{}", std::process::id()));
    let mut opts = RunOptions {
        out_dir: dir.clone(),
        max_steps: None,
        max_wall: None,
        progress,
        warn,
        resume: false,
        memory_limit: None,
        interrupt: None,
        replace_earlier: false,
    };
    let result = run_with_field(scene, &mut opts);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// As [`run`], also returning the particles and the final field.
pub fn run_with_field(
    scene: &Scene,
    opts: &mut RunOptions,
) -> Result<(Summary, Prepared, Vec<f64>)> {
    let start = Instant::now();
    // Each warning once, in the order given; a resumed run starts from its checkpoint's list
    // (which holds the warnings this process repeats), so its summary lists what the
    // uninterrupted run's would.
    let warnings = std::cell::RefCell::new(Vec::<String>::new());
    let warn = |w: String, opts: &mut RunOptions| {
        (opts.warn)(&w);
        let mut list = warnings.borrow_mut();
        if !list.contains(&w) {
            list.push(w);
        }
    };
    // Refused scenes allocate nothing and write nothing (not even the output directory).
    let admission = crate::plan::admit(scene, &opts.out_dir, opts.memory_limit)?;
    for w in admission.warnings {
        warn(w, opts);
    }
    let p = particles(scene).map_err(|e| setup_error(scene, e))?;
    // A field that is not finite, or outside the model's range, is bad input: refused before
    // the output directory exists.
    let t0 = initial_field(scene, &p);
    check_initial_bounds(scene, &p, &t0)?;
    if p.lattice.box_adjusted {
        warn(
            format!(
                "box adjusted to whole lattice periods: lengths {:?}",
                &p.set.domain.len[..scene.dim]
            ),
            opts,
        );
    }
    let source = conductivity(scene, &p)?;
    let set = &p.set;
    let n = set.len();
    let mut t = t0;
    let noise = variance_noise_floor(
        set,
        &t,
        matches!(scene.stepper, crate::scene::Stepper::Implicit { .. }),
    );
    let mut sys = system(scene, &p, source);
    if admission.cache.on {
        sys.enable_cache(&t)?;
    }
    let (fingerprint, scene_fields) = crate::checkpoint::identity(scene);
    let state_path = checkpoint_path(scene, &opts.out_dir);
    let out_dir = opts.out_dir.clone();
    let mut writer = Writer {
        scene,
        dir: &out_dir,
        pvd: Collection::new(),
        count: 0,
    };
    // Before a resume replaces the field: the paper's step is that of K at t = 0.
    let mut spectrum_seconds = 0.0;
    let spectrum_iterations = crate::plan::spectrum_iterations(scene, sys.op);
    let dt_paper = paper_dt(scene, &p, &sys, &t);
    // A resume whose scene ends at another t_end or snapshots at another interval.
    let mut rescheduled = false;
    let mut state = if opts.resume {
        let cp = Checkpoint::read(&state_path)?;
        if cp.fingerprint != fingerprint || cp.field.len() != n {
            // The key that changed, and where the particles differ in number, both counts.
            let key = crate::checkpoint::first_difference(&cp.scene, &scene_fields);
            let count = (cp.field.len() != n).then(|| {
                format!(
                    "{} particles in the checkpoint, {n} in the scene",
                    cp.field.len()
                )
            });
            let changed = match (key, count) {
                (Some(k), Some(c)) => Some(format!("{k}; {c}")),
                (k, c) => k.or(c),
            };
            return Err(Error::CheckpointMismatch {
                path: state_path,
                changed: changed.map(|c| format!(" ({c})")).unwrap_or_default(),
            });
        }
        t.copy_from_slice(&cp.field);
        // Snapshots the interrupted run wrote after its last checkpoint are dropped.
        writer.pvd = resumable_series(scene, &out_dir, cp.time).map_err(Error::ResumeSeries)?;
        {
            let mut list = warnings.borrow_mut();
            let here = std::mem::replace(&mut *list, cp.warnings.clone());
            for w in here {
                if !list.contains(&w) {
                    list.push(w);
                }
            }
        }
        if cp.time > scene.t_end * (1.0 + 1e-14) {
            return Err(Error::ResumePastEnd {
                path: state_path,
                time: cp.time,
                t_end: scene.t_end,
            });
        }
        // The saved spectrum, so the resumed run takes exactly the uninterrupted run's steps.
        let mut state = RunState::resume(&cp, &mut sys);
        state.next_output = continued_output(state.time, state.next_output, scene);
        state.schedule = (scene.t_end, scene.every);
        rescheduled = cp.schedule != state.schedule;
        if rescheduled && state.spectrum.evaluations < spectrum_iterations {
            // An estimate cut short for the old schedule (a given dt's few steps, or
            // snapshots that cut every step) may be a few percent low: the new schedule's
            // steps are taken from one of its own length.
            let spectrum_start = Instant::now();
            state.spectrum =
                crate::plan::estimate_spectrum(scene, &mut sys, &t, spectrum_iterations)?;
            spectrum_seconds = spectrum_start.elapsed().as_secs_f64();
        }
        if rescheduled && before_end(state.time, scene) {
            // Its summary described the run that ended earlier: a continuation stopped
            // before its new end must not leave it beside the longer series (where a later
            // resume would read the run as complete).
            let _ = std::fs::remove_file(out_dir.join("summary.json"));
        }
        state
    } else {
        let energy_abs = sys.energy_scale(&t);
        let spectrum_start = Instant::now();
        let spectrum = crate::plan::estimate_spectrum(scene, &mut sys, &t, spectrum_iterations)?;
        spectrum_seconds = spectrum_start.elapsed().as_secs_f64();
        let energy = (sys.energy(&t), energy_abs);
        let range = sys.primary_range(&t);
        RunState::start((scene.t_end, scene.every), energy, range, spectrum)
    };
    writer.count = state.snapshots;
    let fresh = !opts.resume;
    let spectrum = state.spectrum;
    if (fresh || rescheduled) && spectrum.radius > 0.0 {
        let dt = StepPlan::new(scene, spectrum.radius, scene.every).wanted;
        if let Some(e) = crate::plan::step_refusal(scene, dt) {
            return Err(Error::Scene(e));
        }
        for w in crate::plan::step_warnings(scene, dt) {
            warn(w, opts);
        }
    }
    if fresh && spectrum.lambda_max > 1e-8 * spectrum.radius {
        warn(format!(
            "{} has growing modes on these particles: largest eigenvalue {:+.3e} (e-folding time {:.3e}) against a decay rate scale {:.3e}",
            scene.operator, spectrum.lambda_max, 1.0 / spectrum.lambda_max, spectrum.radius
        ), opts);
    }
    if fresh {
        // Created only now: a run refused or failed before its first snapshot (a K that is
        // negative somewhere, a spectrum that overflows) leaves no empty directory behind.
        std::fs::create_dir_all(&opts.out_dir)
            .map_err(|e| Error::Io(format!("cannot create {}: {e}", opts.out_dir.display())))?;
        if opts.replace_earlier {
            // Only now, with the scene's particles, K and spectrum found good, so a run
            // refused on them leaves the earlier results.
            for file in earlier_outputs(scene, &opts.out_dir) {
                std::fs::remove_file(&file).map_err(|e| {
                    Error::Io(format!("cannot remove the earlier {}: {e}", file.display()))
                })?;
            }
        }
        sys.dtdt(&t, &mut vec![0.0; n])?; // fills du/dt and G for the first snapshot
        if let (Some(f), crate::scene::Stepper::Implicit { .. }) =
            (sys.flux_ratio_max, scene.stepper)
        {
            // Free streaming somewhere (λR near its limit 1): the θ-method's solve reaches
            // every particle in one step, so the front outruns c·t.
            if f > 0.5 {
                warn(format!(
                    "the radiation flux is near its free-streaming limit (|F|/(cE) = {f:.3}) and the implicit stepper does not keep the front within c·t: the θ-method's solve carries energy ahead of it in every step (radiation_front_1d: backward Euler's front at 0.867 with dt = 0.002, about the explicit step, and 0.930 at dt = 0.01, Crank–Nicolson's at 0.836 and 0.852, against 0.836 explicit); the explicit steppers and RKL2 keep it at any dt"
                ), opts);
            }
        }
        writer.write(&p, &sys, &t, 0.0)?;
        state.snapshots = writer.count;
        state
            .checkpoint((fingerprint, &scene_fields), &sys, &t, &warnings.borrow())
            .write(&state_path)?;
    }
    let mut stepping = Stepping::new(scene, &mut sys, &t, admission.solver)?;
    let mut prev_variance = variance(set, &t);
    // Said once per run: a resumed run whose checkpoint has it does not say it again.
    let mut growth_reported = warnings.borrow().iter().any(|w| w.starts_with(GROWTH));
    // A resumed run whose field had already left the range warned before the checkpoint.
    let mut bounds_warned = opts.resume
        && scene
            .model
            .bounds()
            .is_some_and(|(min, max, _)| outside_bounds((min, max), state.field_range));
    // Bounded models also say once where the field leaves its initial range (diffusion makes
    // no new extrema: E above its start's maximum is the operator's or the stepper's).
    let mut range_warned = opts.resume
        && scene.model.bounds().is_some()
        && outside_bounds(state.initial_range, state.field_range);
    // Time inside the steps of this process (a resumed run reports its own part).
    let mut stepping_seconds = 0.0;
    let (steps_before, time_before) = (state.steps, state.time);
    // K(T) moves the spectrum: re-estimated where it sets the step.
    let re_estimate =
        sys.conductivity.depends_on_field() && !crate::plan::estimate_checks_only(scene);
    // Explicit runs given a dt only (the function says nothing otherwise).
    let limit = StepPlan::new(scene, state.spectrum.radius, scene.every).limit;
    for w in crate::plan::given_step_warnings(scene, limit, spectrum_iterations) {
        warn(w, opts);
    }
    let stepping_start = Instant::now();
    let before_first_step = start.elapsed().as_secs_f64();
    // A run stopped by a limit or an interrupt keeps its steps since the last snapshot: the
    // checkpoint of the step it stops at resumes exactly there (a checkpoint holds everything
    // the loop carries from one step to the next, at any step as at a snapshot).
    let halt = |checkpoint: crate::checkpoint::Checkpoint, limit: String| {
        let time = checkpoint.time;
        match checkpoint.write(&state_path) {
            Ok(()) => Error::Stopped {
                limit,
                time,
                t_end: scene.t_end,
            },
            Err(e) => e,
        }
    };
    while before_end(state.time, scene) {
        // Before the step, so a resumed run whose checkpoint already has the steps stops
        // at once, as the uninterrupted run would have.
        if let Some(max) = opts.max_steps {
            if state.steps >= max {
                let cp =
                    state.checkpoint((fingerprint, &scene_fields), &sys, &t, &warnings.borrow());
                return Err(halt(cp, format!("--max-steps {max}")));
            }
        }
        if re_estimate && state.steps > 0 && state.steps % restimate_every(scene.stepper) == 0 {
            state.spectrum =
                crate::plan::estimate_spectrum(scene, &mut sys, &t, spectrum_iterations)?;
        }
        let to_output = state.next_output - state.time;
        let StepPlan {
            limit,
            stable,
            wanted,
            step: dt,
        } = StepPlan::new(scene, state.spectrum.radius, to_output);
        let lands_on_output = state.time + dt >= state.next_output * (1.0 - 1e-14);
        let step_start = Instant::now();
        let stepped = stepping.step(&mut sys, &mut t, dt, stable, lands_on_output)?;
        stepping_seconds += step_start.elapsed().as_secs_f64();
        state.linear_iterations += stepped.linear_iterations;
        for w in stepped.warnings {
            warn(w, opts);
        }
        state.time = if dt < wanted {
            state.next_output
        } else {
            state.time + dt
        };
        let range = sys.primary_range(&t);
        match stepped.substeps {
            // A split step's substeps are the steps taken (steps, dt_min and dt_max count them).
            Some((count, shortest, longest)) => {
                state.record_steps(count, (shortest, longest), range)
            }
            None => state.record_steps(1, (dt, dt), range),
        }
        let time = state.time;
        check_finite(&t, time, set, "T")?;
        // A diffusion operator never increases Σ m (T − mean)²; if it does, a growing mode is
        // at work: say so once, with the measured growth rate.
        let now = variance(set, &t);
        if !growth_reported && now > prev_variance * (1.0 + 1e-10) && prev_variance > noise {
            let rate = (now / prev_variance).ln() / (2.0 * dt);
            // An explicit step above its stable limit grows every operator's top mode: say
            // which of the two is unstable.
            let cause = if stepping.is_explicit() && dt > limit {
                format!("the explicit step dt = {dt:.3e} is above its stable limit {limit:.3e}")
            } else {
                format!("{} is not stable here", scene.operator)
            };
            warn(format!(
                "{GROWTH} by a factor {:.6} in one step at t = {time:.4e}: a growing mode with rate ≈ {rate:.3e} is active ({cause})",
                now / prev_variance
            ), opts);
            growth_reported = true;
        }
        prev_variance = now;
        let (lo, hi) = range;
        if let (Some((min, max, what)), false) = (scene.model.bounds(), bounds_warned) {
            if outside_bounds((min, max), range) {
                let cure = if sys.monotone {
                    "the limiter bounds each stage to its neighbourhood's range, so this is round-off beyond 1e-12 of the field or a bug: please report it".to_string()
                } else {
                    format!("{what}; [operator] monotone = true (two_first_derivatives with euler, rk2 or ssprk42) keeps it")
                };
                warn(
                    format!(
                    "{} left [{min}, {max}] at t = {time:.4e}: range [{lo:.6e}, {hi:.6e}] ({cure})",
                    scene.model.primary_name()
                ),
                    opts,
                );
                bounds_warned = true;
            } else if !range_warned && outside_bounds(state.initial_range, range) {
                let (lo0, hi0) = state.initial_range;
                let cure = if sys.monotone {
                    "the limiter bounds each stage to its neighbourhood's range, so this is round-off beyond 1e-12 of the field or a bug: please report it"
                } else {
                    "the unlimited operator's or this stepper's overshoot; [operator] monotone = true (two_first_derivatives with euler, rk2 or ssprk42) keeps it"
                };
                warn(
                    format!(
                        "{} left its initial range [{lo0:.6e}, {hi0:.6e}] at t = {time:.4e}: range [{lo:.6e}, {hi:.6e}] (diffusion makes no new extrema: {cure})",
                        scene.model.primary_name()
                    ),
                    opts,
                );
                range_warned = true;
            }
        }
        (opts.progress)(&Progress {
            time,
            t_end: scene.t_end,
            steps: state.steps,
            dt,
            wall: start.elapsed().as_secs_f64(),
            stepping_wall: stepping_start.elapsed().as_secs_f64(),
            time_start: time_before,
            field_min: lo,
            field_max: hi,
        });
        if time >= state.next_output * (1.0 - 1e-14) {
            writer.write(&p, &sys, &t, time)?;
            state.snapshots = writer.count;
            state.next_output = next_snapshot(state.next_output + scene.every, scene.t_end);
            state
                .checkpoint((fingerprint, &scene_fields), &sys, &t, &warnings.borrow())
                .write(&state_path)?;
        }
        let limit = match opts.max_wall {
            Some(max) if start.elapsed().as_secs_f64() > max => Some(format!("--max-wall {max} s")),
            _ if opts
                .interrupt
                .is_some_and(|i| i.load(std::sync::atomic::Ordering::Relaxed)) =>
            {
                Some("an interrupt (SIGINT or SIGTERM)".to_string())
            }
            _ => None,
        };
        if let Some(limit) = limit {
            let cp = state.checkpoint((fingerprint, &scene_fields), &sys, &t, &warnings.borrow());
            return Err(halt(cp, limit));
        }
    }
    let measured = Measured {
        wall_seconds: start.elapsed().as_secs_f64(),
        stepping_seconds,
        before_first_step,
        spectrum_seconds,
        steps_here: state.steps - steps_before,
        dt_paper,
        cache_reason: admission.cache.reason,
        warnings: warnings.take(),
    };
    let summary = summarise(scene, &p, &sys, &stepping, &state, &t, measured);
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    crate::output::write_atomically(&opts.out_dir.join("summary.json"), |w| {
        w.write_all(json.as_bytes())
    })
    .map_err(|e| Error::Io(format!("writing summary.json: {e}")))?;
    drop(stepping);
    drop(sys);
    Ok((summary, p, t))
}

/// The next snapshot time of a resumed run, whose scene may end at another `t_end` or
/// snapshot at another `every` than the one that wrote the checkpoint: the first time of the
/// scene's own schedule past `time`, summed as the loop sums it. For an unchanged scene that
/// is the checkpoint's next time to the bit; a run extended from one of its snapshot times
/// then takes the steps of one run to the new end, and a changed `every` applies from the
/// resume on. `saved` (the checkpoint's) serves where the snapshots are too many to sum.
pub(crate) fn continued_output(time: f64, saved: f64, scene: &Scene) -> f64 {
    let reached = |next: f64| time >= next * (1.0 - 1e-14);
    let next = if time / scene.every < 1e7 {
        // The loop's own sums (every, every + every, …), so an unchanged scene gets the
        // checkpoint's next time to the bit and a changed one the new schedule's.
        let mut next = next_snapshot(scene.every, scene.t_end);
        while reached(next) && next < scene.t_end {
            next = next_snapshot(next + scene.every, scene.t_end);
        }
        next
    } else if !reached(saved) {
        // Too many snapshots to sum one by one: the checkpoint's while it is ahead,
        saved
    } else {
        // else the first multiple past `time`.
        ((time / scene.every).floor() + 1.0) * scene.every
    };
    next.min(scene.t_end)
}

/// The snapshot time `summed` (the last one plus `every`), or t_end where it is within
/// round-off of it or past it: a schedule summed hundreds of times drifts by a few ulps (every
/// = 0.05 to t_end = 40 ended the run at 39.999999999999865, which its summary reported as
/// its end), and a run ends at its scene's t_end.
pub(crate) fn next_snapshot(summed: f64, t_end: f64) -> f64 {
    if summed >= t_end * (1.0 - 1e-12) {
        t_end
    } else {
        summed
    }
}

/// Whether `time` has not yet reached the scene's end (the step loop's test).
fn before_end(time: f64, scene: &Scene) -> bool {
    time < scene.t_end * (1.0 - 1e-14)
}

/// How the growth warning starts (a resumed run finds it in its checkpoint's list).
const GROWTH: &str = "the field's variance grew";

/// Whether the field's range (`lo`, `hi`) leaves [`min`, `max`] by more than round-off:
/// 1e-12 of the range's own magnitude (E in cgs units is ~1e-15, so no absolute slack).
fn outside_bounds((min, max): (f64, f64), (lo, hi): (f64, f64)) -> bool {
    let slack = 1e-12 * lo.abs().max(hi.abs());
    lo < min - slack || hi > max + slack
}

/// The variance below which its growth is not reported: 1e-16 of the initial field's (its
/// fluctuations down by 1e8, where an implicit solve's tolerance or the steps' round-off set
/// what is left) plus (εT)² Σ m T₀² for a field that starts uniform, with ε = 1e-12 for the
/// explicit steppers (round-off) and 1e-7 for the implicit one, whose solves leave errors
/// of their tolerance times the system's condition number (a uniform field drifted by 8e-9
/// over 200 steps at 100× the explicit limit). A mode that really grows passes it and is
/// reported; a decayed field's round-off wobble (Brookshaw's sine at 1e-15 of its start read
/// as "not stable here") is not.
fn variance_noise_floor(set: &crate::particles::ParticleSet, t0: &[f64], implicit: bool) -> f64 {
    let square: f64 = set.mass.iter().zip(t0).map(|(m, x)| m * x * x).sum();
    let relative: f64 = if implicit { 1e-7 } else { 1e-12 };
    1e-16 * variance(set, t0) + relative * relative * square
}

/// Σ m (T − T̄)² with T̄ the mass-weighted mean.
fn variance(set: &crate::particles::ParticleSet, t: &[f64]) -> f64 {
    let m: f64 = set.mass.iter().sum();
    let mean = set.mass.iter().zip(t).map(|(m, x)| m * x).sum::<f64>() / m;
    set.mass
        .iter()
        .zip(t)
        .map(|(m, x)| m * (x - mean) * (x - mean))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Stepper;
    use crate::step::explicit::Integrator;

    #[test]
    fn re_estimates_come_after_the_same_simulated_time_for_every_integrator() {
        // The stable step is interval/ρ, so n steps span n × interval/ρ: RK2's 20 × 2, to the
        // rounding of n (half a step).
        for i in [Integrator::Euler, Integrator::Rk2, Integrator::SspRk42] {
            let n = restimate_every(Stepper::Explicit(i));
            let span = n as f64 * i.stability_interval();
            let rk2 = RESTIMATE_EVERY as f64 * 2.0;
            assert!(
                (span - rk2).abs() <= 0.5 * i.stability_interval(),
                "{i:?}: {n} steps span {span}/ρ against RK2's {rk2}/ρ"
            );
        }
        assert_eq!(restimate_every(Stepper::Explicit(Integrator::SspRk42)), 7);
    }
}
