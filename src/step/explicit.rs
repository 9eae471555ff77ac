//! Forward Euler and SSP-RK2 (Heun). Both are stable on the negative real axis for
//! dt |λ| ≤ 2, so the stable step is safety · 2 / ρ(A).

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
}

impl FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "euler" => Ok(Integrator::Euler),
            "rk2" => Ok(Integrator::Rk2),
            _ => Err(format!("unknown integrator `{s}`; expected euler or rk2")),
        }
    }
}

impl Integrator {
    /// The scene-file spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Integrator::Euler => "euler",
            Integrator::Rk2 => "rk2",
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

/// Advances `t` by `dt`. Each stage is a forward-Euler step of `dt` (SSP-RK2's second is
/// averaged with the start), so a monotone system keeps every stage inside its bounds.
pub fn step(
    sys: &mut Diffusion,
    integrator: Integrator,
    t: &mut [f64],
    dt: f64,
    ws: &mut Workspace,
) -> Result<()> {
    sys.dtdt_stage(t, dt, &mut ws.k1)?;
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
    }
    Ok(())
}
