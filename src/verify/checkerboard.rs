//! Study 7, the checkerboard mode: T = cos(π (x + y [+ z]) / dx) at the cell centres, ±1 on alternate particles of a
//! square or cubic lattice. 2FD differences T over 2 dx first, and sin(π n) = 0 on every lattice
//! vector, so on a perfect lattice its gradient — and so its decay — is exactly zero (docs/theory.md §8):
//! a null mode that neither a larger h_fact nor time stepping removes. Artificial conductivity
//! (Price 2008) damps it; particle disorder breaks the exact cancellation.
//!
//! Params: operator, kernel, lattice (square | cubic), hfact, n (particles a side), jitter
//! (default 0), `artificial = { alpha, v_sig }` (optional), and `monotone = true` with an
//! optional `checkerboard_damping` (β, default the scene default): the limited rate of a
//! forward-Euler stage at 0.9 of the stable step instead (2FD only). The rate is evaluated once on
//! the particles (fast path). Metrics: `decay` = −⟨T du/dt⟩/⟨T²⟩ in units of κ/(ρ h²) (κ = 1,
//! ρ and h the means) and `eigen_residual` = ‖du/dt + decay T‖/‖du/dt‖ (0 when the checkerboard
//! is an eigenmode; undefined, reported as 0, when du/dt = 0); with `monotone`, also
//! `amplitude_after_stage` = max |T + dt du/dt|, the mode's amplitude after the stage.

use super::measured::Output;
use super::params::{number, number_or, text};
use super::Case;
use crate::conductivity::Conductivity;
use crate::kernel::KernelName;
use crate::operator::{
    limited_rate, rate, ArtificialConductivity, Context, OperatorName, Rates,
    DEFAULT_CHECKERBOARD_DAMPING, DEFAULT_LIMITER_PASSES,
};
use crate::particles::{Lattice, LatticeSpec};
use crate::plan::SPECTRUM_ITERATIONS;
use crate::setup::prepare;
use crate::step::timestep::estimate;
use crate::step::Diffusion;
use crate::CodePath;

/// Evaluates the checkerboard's decay for the case.
pub fn run(case: &Case) -> Result<Output, String> {
    let bad = |what: &str| format!("case `{}`: params.{what}", case.name);
    let op: OperatorName = text(case, "operator")?
        .parse()
        .map_err(|e| bad(&format!("operator: {e}")))?;
    let kernel: KernelName = text(case, "kernel")?
        .parse()
        .map_err(|e| bad(&format!("kernel: {e}")))?;
    let lattice: Lattice = text(case, "lattice")?
        .parse()
        .map_err(|e| bad(&format!("lattice: {e}")))?;
    if !matches!(lattice, Lattice::Square | Lattice::Cubic) {
        return Err(bad("lattice: the checkerboard needs square or cubic"));
    }
    let hfact = number(case, "hfact")?;
    let n = number(case, "n")?;
    if !(4.0..=128.0).contains(&n) || n.fract() != 0.0 || !(n as usize).is_multiple_of(2) {
        return Err(bad("n must be an even whole number from 4 to 128"));
    }
    let jitter = number_or(case, "jitter", 0.0)?;
    let artificial = match case.params.get("artificial") {
        None => None,
        Some(v) => {
            let t = v
                .as_table()
                .ok_or_else(|| bad("artificial must be { alpha, v_sig }"))?;
            let get = |k: &str| {
                t.get(k)
                    .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
                    .filter(|x| *x >= 0.0)
                    .ok_or_else(|| bad(&format!("artificial.{k} must be a number ≥ 0")))
            };
            Some(ArtificialConductivity {
                alpha: get("alpha")?,
                v_sig: get("v_sig")?,
            })
        }
    };
    let monotone = match case.params.get("monotone") {
        None => false,
        Some(v) => v
            .as_bool()
            .ok_or_else(|| bad("monotone must be true or false"))?,
    };
    let damping = number_or(case, "checkerboard_damping", DEFAULT_CHECKERBOARD_DAMPING)?;
    if !(damping >= 0.0 && damping.is_finite()) {
        return Err(bad("checkerboard_damping must be a finite number ≥ 0"));
    }
    if case.params.contains_key("checkerboard_damping") && !monotone {
        return Err(bad(
            "checkerboard_damping applies with monotone = true only",
        ));
    }
    let dim = lattice.dim();
    let spec = LatticeSpec::unit_box(lattice, n as usize, jitter, 1);
    let p = prepare(&spec, kernel, hfact, CodePath::Fast).map_err(|e| bad(&e.to_string()))?;
    let np = p.set.len();
    let dx = 1.0 / n;
    // The lattice cell of each particle decides its sign, (−1)^(i+j[+k]) = cos(π Σ x/dx) at
    // the cell centres: jitter below ½ keeps every particle in its cell, so T is ±1 exactly.
    let t: Vec<f64> = (0..np)
        .map(|a| {
            let cells: i64 = (0..dim)
                .map(|d| ((p.set.pos[d][a] - p.set.domain.lo[d]) / dx).floor() as i64)
                .sum();
            if cells % 2 == 0 {
                1.0
            } else {
                -1.0
            }
        })
        .collect();
    let k = Conductivity::isotropic(np, dim, 1.0).map_err(|e| e.to_string())?;
    let ctx = Context {
        artificial,
        checkerboard_damping: damping,
        ..Context::new(&p.set, &p.neighbours, kernel, &k)
    };
    let mut out = Rates::new(np);
    let mut stage_dt = None;
    if monotone {
        // The stage a run would take: 0.9 of the unlimited operator's stable forward-Euler step.
        let (set, nl) = (&p.set, &p.neighbours);
        let mut sys = Diffusion::fixed(op, CodePath::Fast, set, nl, kernel, k.clone());
        sys.artificial = artificial;
        let spectrum = estimate(&mut sys, &t, SPECTRUM_ITERATIONS).map_err(|e| e.to_string())?;
        let dt = 0.9 * 2.0 / spectrum.radius;
        limited_rate(
            op,
            CodePath::Fast,
            &ctx,
            &t,
            dt,
            DEFAULT_LIMITER_PASSES,
            &mut out,
        )
        .map_err(|e| bad(&e.to_string()))?;
        stage_dt = Some(dt);
    } else {
        rate(op, CodePath::Fast, &ctx, &t, &mut out).map_err(|e| bad(&e.to_string()))?;
    }
    let tt: f64 = t.iter().map(|x| x * x).sum();
    let tr: f64 = t.iter().zip(&out.du_dt).map(|(x, r)| x * r).sum();
    let decay = -tr / tt;
    let rr: f64 = out.du_dt.iter().map(|r| r * r).sum::<f64>().sqrt();
    let res: f64 = t
        .iter()
        .zip(&out.du_dt)
        .map(|(x, r)| (r + decay * x).powi(2))
        .sum::<f64>()
        .sqrt();
    let rho = p.set.rho.iter().sum::<f64>() / np as f64;
    let h = p.set.h.iter().sum::<f64>() / np as f64;
    let mut o = Output::default();
    o.put("decay", decay * rho * h * h);
    o.put("eigen_residual", if rr > 0.0 { res / rr } else { 0.0 });
    if let Some(dt) = stage_dt {
        let left = t
            .iter()
            .zip(&out.du_dt)
            .map(|(x, r)| (x + dt * r).abs())
            .fold(0.0, f64::max);
        o.put("amplitude_after_stage", left);
    }
    Ok(o)
}
