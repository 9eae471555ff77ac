//! One step of the scene's stepper: explicit (Euler, RK2, SSPRK(4,2)), RKL2 super-steps or the θ-method,
//! each with the workspace it keeps between steps.

use crate::error::Result;
use crate::scene::{Scene, Stepper};
use crate::step::explicit::{self, Integrator};
use crate::step::implicit::{Implicit, ImplicitOptions};
use crate::step::{rkl2, Diffusion};

/// The scene's stepper and its workspace.
pub(super) enum Stepping<'a> {
    /// Forward Euler, SSP-RK2 or SSPRK(4,2).
    Explicit {
        integrator: Integrator,
        workspace: explicit::Workspace,
    },
    /// RKL2 super-steps; `stages` is the last super-step's stage count.
    Rkl2 {
        workspace: rkl2::Workspace,
        stages: Option<usize>,
    },
    /// The θ-method with its assembled matrix and factor; warns once when near singular.
    Implicit {
        stepper: Box<Implicit<'a>>,
        theta: f64,
        singular_warned: bool,
        /// A step split for K(T)'s Picard iteration was reported.
        split_warned: bool,
        rates: Vec<f64>,
    },
}

/// What a step reports besides the new field.
#[derive(Default)]
pub(super) struct Stepped {
    /// Krylov and Picard iterations of an implicit step.
    pub linear_iterations: usize,
    /// Warnings to raise (each once per run).
    pub warnings: Vec<String>,
    /// Where the step was split into substeps (an implicit K(T) step whose Picard
    /// iteration stalled): how many, and the shortest and longest.
    pub substeps: Option<(usize, f64, f64)>,
}

impl<'a> Stepping<'a> {
    /// The stepper `scene` asks for; the implicit one assembles its matrix at `t`, with
    /// the `planned` solver where the scene names none and the plan chose one (the memory
    /// limit, [`crate::plan::Admission`]).
    pub fn new(
        scene: &Scene,
        sys: &mut Diffusion<'a>,
        t: &[f64],
        planned: Option<crate::step::implicit::Solver>,
    ) -> Result<Self> {
        let n = t.len();
        Ok(match scene.stepper {
            Stepper::Explicit(integrator) => Stepping::Explicit {
                integrator,
                workspace: explicit::Workspace::new(n),
            },
            Stepper::Rkl2 => Stepping::Rkl2 {
                workspace: rkl2::Workspace::new(n),
                stages: None,
            },
            Stepper::Implicit { theta, solver } => {
                let options = ImplicitOptions {
                    theta,
                    solver: solver.or(planned),
                    ..Default::default()
                };
                let dt = scene.dt.expect("an implicit scene has a dt (validated)");
                Stepping::Implicit {
                    stepper: Box::new(Implicit::new(sys, t, dt, options)?),
                    theta,
                    singular_warned: false,
                    split_warned: false,
                    rates: vec![0.0; n],
                }
            }
        })
    }

    /// Advances `t` by `dt`; `stable` is the stable explicit step (RKL2's stage count comes
    /// from it) and `snapshot_next` says a snapshot follows this step (so an implicit
    /// step evaluates the rates the snapshot writes).
    pub fn step(
        &mut self,
        sys: &mut Diffusion,
        t: &mut [f64],
        dt: f64,
        stable: f64,
        snapshot_next: bool,
    ) -> Result<Stepped> {
        match self {
            Stepping::Explicit {
                integrator,
                workspace,
            } => {
                explicit::step(sys, *integrator, t, dt, workspace)?;
                Ok(Stepped::default())
            }
            Stepping::Rkl2 { workspace, stages } => {
                let s = rkl2::stages_for(dt, stable);
                *stages = Some(s);
                rkl2::super_step(sys, t, dt, s, workspace)?;
                Ok(Stepped::default())
            }
            Stepping::Implicit {
                stepper,
                theta,
                singular_warned,
                split_warned,
                rates,
            } => {
                stepper.set_dt(dt)?;
                let report = stepper.step(t)?;
                let mut out = Stepped {
                    linear_iterations: report.iterations + report.picard_iterations,
                    warnings: Vec::new(),
                    substeps: (report.substeps > 1).then_some((
                        report.substeps,
                        report.substep_range.0,
                        report.substep_range.1,
                    )),
                };
                sys.flux_ratio_max = crate::step::larger(sys.flux_ratio_max, report.flux_ratio_max);
                if report.substeps > 1 && !*split_warned {
                    out.warnings.push(format!(
                        "K(T)'s Picard iteration did not converge in a step of dt = {dt:.3e}: the stepper split it into {} substeps (and does so wherever it stalls); a shorter time.dt avoids the retries",
                        report.substeps
                    ));
                    *split_warned = true;
                }
                if report.near_singular && !*singular_warned {
                    out.warnings.push(format!(
                        "θ dt = {:.3e} is within 10% of 1/λ₊ = {:.3e}: backward Euler is near singular for this operator's growing mode",
                        *theta * dt,
                        1.0 / stepper.lambda_plus().unwrap_or(f64::NAN)
                    ));
                    *singular_warned = true;
                }
                if snapshot_next {
                    sys.dtdt(t, rates)?;
                }
                Ok(out)
            }
        }
    }

    /// The implicit stepper, if this is one.
    pub fn implicit(&self) -> Option<&Implicit<'a>> {
        match self {
            Stepping::Implicit { stepper, .. } => Some(stepper),
            _ => None,
        }
    }

    /// RKL2's last stage count.
    pub fn rkl2_stages(&self) -> Option<usize> {
        match self {
            Stepping::Rkl2 { stages, .. } => *stages,
            _ => None,
        }
    }

    /// Whether this is an explicit (Euler / RK2 / SSPRK(4,2)) stepper, the one a step above the stable
    /// limit makes grow.
    pub fn is_explicit(&self) -> bool {
        matches!(self, Stepping::Explicit { .. })
    }
}
