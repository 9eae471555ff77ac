//! The steps a scene takes, from the spectrum estimate: the stable explicit step, the step the
//! scene asks for, RKL2's super-step and stage count, and the warnings they raise. One
//! definition for the run loop, its warnings, `check` and the summary, so they cannot drift.

use super::MANY_STEPS;
use crate::scene::{Scene, Stepper};

/// The steps of a scene at one spectrum estimate, as the run takes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepPlan {
    /// The stable forward-Euler (and RK2) step 2/ρ(A); infinite when ρ(A) = 0.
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
            2.0 / radius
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
/// and at most `to_output`, the time to the next snapshot), capped where RKL2's stage count
/// stays accurate. One definition for the run loop, its warnings and `check`.
pub fn wanted_step(scene: &Scene, stable: f64, to_output: f64) -> f64 {
    match scene.stepper {
        Stepper::Explicit(_) => scene.dt.unwrap_or(stable),
        Stepper::Rkl2 => scene
            .dt
            .unwrap_or_else(|| {
                let steps = crate::step::rkl2::default_super_steps(scene.field_dependent_k());
                to_output.min(scene.t_end / steps)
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
    if snapshots > steps {
        w.push(format!(
            "output.every = {:e} is shorter than the step {dt:.4e}: every step is cut to land on a snapshot, so the run takes {snapshots:.4e} steps instead of {steps:.4e}",
            scene.every
        ));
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
