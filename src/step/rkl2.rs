//! RKL2 super-time-stepping (Meyer, Balsara & Aslam 2012, MNRAS 422, 2102; 2014, JCP 257, 594):
//! s stages of a Runge–Kutta–Legendre recursion, second order, stable for a super-step
//! τ ≤ dt_FE (s² + s − 2)/4 where dt_FE = 2/ρ(A) is the forward-Euler limit. It needs a real,
//! non-positive spectrum (Brookshaw, 2FD; ER only with isotropic K).

use super::Diffusion;
use crate::error::Result;

/// Most stages per super-step. Beyond a few hundred stages the recursion's round-off grows
/// (Meyer et al. 2014 use s ≲ 100); a longer super-step is split into several.
pub const MAX_STAGES: usize = 500;

/// Super-steps over a run that sets no `dt`: the default super-step is t_end /
/// [`DEFAULT_SUPER_STEPS`] (or the snapshot interval, if shorter). RKL2's stability
/// polynomial R_s(z) = a_s + b_s T_s(1 + w₁ z) stays in [2/(s(s+1)), 1] on the stiff part of
/// the spectrum: it is stable there but barely damps some stiff modes, which should have
/// decayed like e^(−λτ). What is left of a sharp initial field's high-frequency content after
/// a few super-steps is therefore error, and only the number of super-steps, not their stage
/// count, removes it. Measured on the RKL2 fixtures against explicit RK2 (l1 at t_end):
///
/// | fixture | 4 super-steps (τ = every) | 8 | 16 |
/// |---|---|---|---|
/// | ring, n = 64 | +41% | +2.0% | +0.01% |
/// | ring, n = 128 | +98% | +6.0% | +0.004% |
/// | slab 30°, n = 64 | +26% | +0.9% | −0.01% |
///
/// 16 is the smallest power of two that keeps every fixture within the 5% that a user who
/// sets no dt may lose (docs/theory.md §5).
pub const DEFAULT_SUPER_STEPS: f64 = 16.0;

/// Super-steps by default when K changes with the field (K(T), radiation, dust): the stages
/// then also follow K, and the moving kink of a porous-medium front is a time-accuracy limit.
/// Measured on dust_diffusion_1d against explicit RK2: 16 super-steps +77%, 32 +16%, 64 +4.4%,
/// 128 +1.1% (second order in τ); 64 is the first within 5%.
pub const DEFAULT_SUPER_STEPS_FIELD_DEPENDENT: f64 = 64.0;

/// The default number of super-steps for a run whose K does or does not follow the field.
pub fn default_super_steps(field_dependent: bool) -> f64 {
    if field_dependent {
        DEFAULT_SUPER_STEPS_FIELD_DEPENDENT
    } else {
        DEFAULT_SUPER_STEPS
    }
}

/// The longest super-step [`MAX_STAGES`] stages allow: dt_FE (s² + s − 2)/4.
pub fn max_super_step(dt_fe: f64) -> f64 {
    let s = MAX_STAGES as f64;
    dt_fe * (s * s + s - 2.0) / 4.0
}

/// Stages needed for a super-step `tau` given the forward-Euler limit `dt_fe`: the smallest
/// s ≥ 2 with (s² + s − 2)/4 ≥ τ/dt_FE, at most [`MAX_STAGES`] (so τ must not exceed
/// [`max_super_step`]). Computed in floating point, so a huge ratio cannot overflow.
pub fn stages_for(tau: f64, dt_fe: f64) -> usize {
    let ratio = tau / dt_fe;
    let enough = |s: f64| (s * s + s - 2.0) / 4.0 >= ratio;
    let mut s = ((-1.0 + (9.0 + 16.0 * ratio).sqrt()) / 2.0)
        .ceil()
        .clamp(2.0, MAX_STAGES as f64);
    while !enough(s) && s < MAX_STAGES as f64 {
        s += 1.0;
    }
    s as usize
}

/// Work arrays.
#[derive(Clone, Debug)]
pub struct Workspace {
    y0: Vec<f64>,
    l0: Vec<f64>,
    y_prev: Vec<f64>,
    y_prev2: Vec<f64>,
    l: Vec<f64>,
}

impl Workspace {
    /// For `n` particles.
    pub fn new(n: usize) -> Self {
        Workspace {
            y0: vec![0.0; n],
            l0: vec![0.0; n],
            y_prev: vec![0.0; n],
            y_prev2: vec![0.0; n],
            l: vec![0.0; n],
        }
    }
}

fn b(j: usize) -> f64 {
    if j < 2 {
        1.0 / 3.0
    } else {
        let j = j as f64;
        (j * j + j - 2.0) / (2.0 * j * (j + 1.0))
    }
}

/// One super-step of length `tau` with `s` stages (s ≥ 2); `s` rate evaluations.
pub fn super_step(
    sys: &mut Diffusion,
    t: &mut [f64],
    tau: f64,
    s: usize,
    ws: &mut Workspace,
) -> Result<()> {
    assert!(s >= 2, "RKL2 needs at least two stages");
    let n = t.len();
    let sf = s as f64;
    let w1 = 4.0 / (sf * sf + sf - 2.0);
    ws.y0.copy_from_slice(t);
    sys.dtdt(&ws.y0, &mut ws.l0)?;
    // Y1 = Y0 + μ̃₁ τ L(Y0), μ̃₁ = b₁ w₁.
    let mu1 = b(1) * w1;
    ws.y_prev2.copy_from_slice(&ws.y0);
    for a in 0..n {
        ws.y_prev[a] = ws.y0[a] + mu1 * tau * ws.l0[a];
    }
    for j in 2..=s {
        let jf = j as f64;
        let mu = (2.0 * jf - 1.0) / jf * b(j) / b(j - 1);
        let nu = -(jf - 1.0) / jf * b(j) / b(j - 2);
        let mu_t = mu * w1;
        let gamma_t = -(1.0 - b(j - 1)) * mu_t;
        sys.dtdt(&ws.y_prev, &mut ws.l)?;
        for a in 0..n {
            let y = mu * ws.y_prev[a]
                + nu * ws.y_prev2[a]
                + (1.0 - mu - nu) * ws.y0[a]
                + mu_t * tau * ws.l[a]
                + gamma_t * tau * ws.l0[a];
            ws.y_prev2[a] = ws.y_prev[a];
            ws.y_prev[a] = y;
        }
    }
    t.copy_from_slice(&ws.y_prev);
    Ok(())
}
