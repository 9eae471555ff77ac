//! The counters and figures a run carries from step to step: exactly what a checkpoint keeps,
//! so that a resumed run continues as the uninterrupted one would have.

use crate::checkpoint::Checkpoint;
use crate::step::timestep::Spectrum;
use crate::step::Diffusion;

/// How many times its initial width a field's range must grow to for the run to count as
/// blown up ([`RunState::blown_up`]).
pub(super) const BLOWN_UP_WIDTH: f64 = 10.0;

/// The state of a run between steps (the field itself and the rate counters in the system
/// aside).
#[derive(Clone, Debug)]
pub(super) struct RunState {
    /// Simulated time.
    pub time: f64,
    /// Steps taken (super-steps for RKL2).
    pub steps: usize,
    /// Snapshots written.
    pub snapshots: usize,
    /// Implicit stepper: Krylov and Picard iterations so far.
    pub linear_iterations: usize,
    /// The next output time.
    pub next_output: f64,
    /// Smallest and largest step taken.
    pub dt_range: (f64, f64),
    /// Smallest and largest T over every particle and step so far.
    pub field_range: (f64, f64),
    /// Smallest and largest T at t = 0 (what [`RunState::blown_up`] measures against).
    pub initial_range: (f64, f64),
    /// Σ m c_v T at t = 0.
    pub energy_initial: f64,
    /// Σ m c_v |T| at t = 0 (the scale of the drift).
    pub energy_abs: f64,
    /// The spectrum estimate in use.
    pub spectrum: Spectrum,
    /// The spectrum at t = 0 (for the summary).
    pub first_spectrum: Spectrum,
    /// The scene's (t_end, every), which a checkpoint keeps to tell whether a resume changed
    /// them.
    pub schedule: (f64, f64),
}

impl RunState {
    /// The state of a run about to take its first step.
    pub fn start(
        (t_end, every): (f64, f64),
        energy: (f64, f64),
        range: (f64, f64),
        spectrum: Spectrum,
    ) -> Self {
        RunState {
            schedule: (t_end, every),
            time: 0.0,
            steps: 0,
            snapshots: 0,
            linear_iterations: 0,
            next_output: super::next_snapshot(every, t_end),
            dt_range: (f64::INFINITY, 0.0),
            field_range: range,
            initial_range: range,
            energy_initial: energy.0,
            energy_abs: energy.1,
            spectrum,
            first_spectrum: spectrum,
        }
    }

    /// The state a checkpoint saved; the system gets back its rate and limiter counts and
    /// the largest flux ratio.
    pub fn resume(cp: &Checkpoint, sys: &mut Diffusion) -> Self {
        sys.evaluations = cp.evaluations as usize;
        sys.limiter = cp.limiter;
        sys.flux_ratio_max = cp.flux_ratio_max;
        RunState {
            schedule: cp.schedule,
            time: cp.time,
            steps: cp.steps as usize,
            snapshots: cp.snapshots as usize,
            linear_iterations: cp.linear_iterations as usize,
            next_output: cp.next_output,
            dt_range: (cp.dt_min, cp.dt_max),
            field_range: (cp.field_min, cp.field_max),
            initial_range: cp.initial_range,
            energy_initial: cp.energy_initial,
            energy_abs: cp.energy_abs,
            spectrum: cp.spectrum,
            first_spectrum: cp.first_spectrum,
        }
    }

    /// The checkpoint of this state with field `t`, the scene's fingerprint and fields, and
    /// the run's `warnings` so far.
    pub fn checkpoint(
        &self,
        (fingerprint, scene): (u64, &crate::checkpoint::SceneFields),
        sys: &Diffusion,
        t: &[f64],
        warnings: &[String],
    ) -> Checkpoint {
        Checkpoint {
            fingerprint,
            time: self.time,
            steps: self.steps as u64,
            snapshots: self.snapshots as u64,
            evaluations: sys.evaluations as u64,
            linear_iterations: self.linear_iterations as u64,
            limiter: sys.limiter,
            next_output: self.next_output,
            dt_min: self.dt_range.0,
            dt_max: self.dt_range.1,
            field_min: self.field_range.0,
            field_max: self.field_range.1,
            initial_range: self.initial_range,
            energy_initial: self.energy_initial,
            energy_abs: self.energy_abs,
            flux_ratio_max: sys.flux_ratio_max,
            schedule: self.schedule,
            spectrum: self.spectrum,
            first_spectrum: self.first_spectrum,
            field: t.to_vec(),
            warnings: warnings.to_vec(),
            scene: scene.clone(),
        }
    }

    /// Whether the field blew up: its range over the run is more than [`BLOWN_UP_WIDTH`]
    /// times as wide as at t = 0, or than 1e-6 of its magnitude for a field that starts
    /// (nearly) uniform: an implicit solve's errors (its tolerance times the condition number)
    /// moved a uniform field by 8e-9 over 200 steps at 100× the explicit limit. A
    /// diffusion operator keeps T inside its initial range, and a stable but non-monotone one
    /// overshoots by a fraction of it (2FD on the ring: 16%), so only a growing mode gets
    /// there.
    pub fn blown_up(&self) -> bool {
        let (lo0, hi0) = self.initial_range;
        let (lo, hi) = self.field_range;
        let scale = (hi0 - lo0).max(1e-6 * lo0.abs().max(hi0.abs()));
        // NaN (a field that overflowed) is caught as non-finite before it is recorded.
        hi - lo > BLOWN_UP_WIDTH * scale
    }

    /// Records `count` steps, the shortest and longest given, that ended with the reported
    /// field in (`lo`, `hi`).
    pub fn record_steps(
        &mut self,
        count: usize,
        (shortest, longest): (f64, f64),
        (lo, hi): (f64, f64),
    ) {
        self.steps += count;
        self.dt_range = (self.dt_range.0.min(shortest), self.dt_range.1.max(longest));
        self.field_range = (self.field_range.0.min(lo), self.field_range.1.max(hi));
    }
}
