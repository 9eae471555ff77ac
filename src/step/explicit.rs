//! Forward Euler, SSP-RK2 (Heun) and SSPRK(4,2). Euler and RK2 are stable on the negative
//! real axis for dt |λ| ≤ 2, SSPRK(4,2) for dt |λ| ≤ 6, so the stable step is
//! safety · [`Integrator::stability_interval`] / ρ(A).
//!
//! SSPRK(4,2) (Kraaijevanger 1991; Ketcheson 2008's SSPRK(s,2) with s = 4) takes three
//! forward-Euler stages of dt/3 and averages the fourth with the start: u_{n+1} = u_n/4 +
//! 3/4 (u₃ + dt/3 L(u₃)). Its amplification 1/4 + 3/4 (1 + z/3)⁴ lies in [1/4, 1] on
//! z ∈ [−6, 0], so four evaluations go three times RK2's step: 1.5× fewer evaluations per
//! unit of time at the same forward-Euler stage length, which is what sets the flux
//! limiter's clipping (`verification/monotonicity.md`).

use super::Diffusion;
use crate::error::Result;
use std::str::FromStr;

/// The explicit integrators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// First order, one rate evaluation per step.
    Euler,
    /// Second order, strong-stability-preserving (Shu & Osher), two evaluations per step.
    Rk2,
    /// Second order, strong-stability-preserving, four evaluations per step of up to three
    /// times RK2's (SSPRK(4,2)).
    SspRk42,
}

impl FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "euler" => Ok(Integrator::Euler),
            "rk2" => Ok(Integrator::Rk2),
            "ssprk42" => Ok(Integrator::SspRk42),
            _ => Err(format!(
                "unknown integrator `{s}`; expected euler, rk2 or ssprk42"
            )),
        }
    }
}

impl Integrator {
    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Integrator::Euler => "euler",
            Integrator::Rk2 => "rk2",
            Integrator::SspRk42 => "ssprk42",
        }
    }

    /// The stable dt |λ| on the negative real axis: the stable step is this over ρ(A).
    pub fn stability_interval(self) -> f64 {
        match self {
            Integrator::Euler | Integrator::Rk2 => 2.0,
            Integrator::SspRk42 => 6.0,
        }
    }

    /// The length of each forward-Euler stage of a step `dt` (what the flux limiter's bound
    /// is counted for): dt, or dt/3 for SSPRK(4,2).
    pub fn stage_length(self, dt: f64) -> f64 {
        match self {
            Integrator::SspRk42 => dt / 3.0,
            Integrator::Euler | Integrator::Rk2 => dt,
        }
    }

    /// Rate evaluations per step.
    pub fn evaluations(self) -> usize {
        match self {
            Integrator::Euler => 1,
            Integrator::Rk2 => 2,
            Integrator::SspRk42 => 4,
        }
    }
}

/// Work arrays, allocated once per run.
#[derive(Clone, Debug)]
pub struct Workspace {
    k1: Vec<f64>,
    stage: Vec<f64>,
}

impl Workspace {
    /// For `n` particles.
    pub fn new(n: usize) -> Self {
        Workspace {
            k1: vec![0.0; n],
            stage: vec![0.0; n],
        }
    }
}

/// Advances `t` by `dt`. Each stage is a forward-Euler step (of `dt` for Euler and RK2, whose
/// second is averaged with the start; of dt/3 for SSPRK(4,2), whose fourth is), so a monotone
/// system keeps every stage inside its bounds.
pub fn step(
    sys: &mut Diffusion,
    integrator: Integrator,
    t: &mut [f64],
    dt: f64,
    ws: &mut Workspace,
) -> Result<()> {
    // Every stage's forward-Euler length, which the flux limiter's room is counted for.
    let h = integrator.stage_length(dt);
    sys.dtdt_stage(t, h, &mut ws.k1)?;
    match integrator {
        Integrator::Euler => {
            for (x, k) in t.iter_mut().zip(&ws.k1) {
                *x += dt * k;
            }
        }
        Integrator::Rk2 => {
            for a in 0..t.len() {
                ws.stage[a] = t[a] + dt * ws.k1[a];
            }
            sys.dtdt_stage(&ws.stage, dt, &mut ws.k1)?;
            for a in 0..t.len() {
                t[a] = 0.5 * t[a] + 0.5 * (ws.stage[a] + dt * ws.k1[a]);
            }
        }
        Integrator::SspRk42 => {
            for a in 0..t.len() {
                ws.stage[a] = t[a] + h * ws.k1[a];
            }
            for _ in 0..2 {
                sys.dtdt_stage(&ws.stage, h, &mut ws.k1)?;
                for (x, k) in ws.stage.iter_mut().zip(&ws.k1) {
                    *x += h * k;
                }
            }
            sys.dtdt_stage(&ws.stage, h, &mut ws.k1)?;
            for a in 0..t.len() {
                t[a] = 0.25 * t[a] + 0.75 * (ws.stage[a] + h * ws.k1[a]);
            }
        }
    }
    Ok(())
}
