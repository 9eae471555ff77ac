//! Study 6, convergence on particle sets (kind `convergence`): unlike `sine_accuracy`, which
//! uses exact lattice sums, this builds the particles at each resolution (perfect or jittered
//! lattice), solves ρ, h, Ω, evaluates the operator's rate once and compares du/dt with the
//! exact ∇·(K∇T)/ρ_a, ρ_a the summation density of each particle (docs/theory.md §8: compared with ρ₀
//! the rate carries ρ₀/ρ − 1 on top).
//!
//! Problems (`params.problem`):
//! - `sine` (default): T = sin(k·x), k = 2π (wave) on the unit periodic box (`wave` integer
//!   wave numbers, default [1, 0, 0]); K = I, or K = b bᵀ with b at `angle_deg` in the x–y
//!   plane. Exact du/dt = −(k·K·k) T/ρ_a.
//! - `manufactured` (docs/theory.md §6.8): K = k(x) I with k = 1 + A sin(2πx) (1D) or
//!   1 + A sin(2πx) cos(2πy) (2D, 3D), A = `amplitude` (default 0.5),
//!   T = Σ_d sin(2π x_d) over the dimensions; ∇·(k∇T) = ∇k·∇T + k ΔT in closed form.
//!   Brookshaw averages k over a pair with `mean` (harmonic, default, or arithmetic); 2FD uses
//!   each particle's own K_a (Q_a = K_a G_a), so the mean does not enter.
//!
//! The error at each n is the relative L2 error
//! e = (Σ_a V_a (du_a − exact_a)²)^½ / (Σ_a V_a exact_a²)^½.
//!
//! Params: operator, kernel, lattice, hfact, n (list of particle counts along x, increasing),
//! jitter (fraction of the spacing, default 0), seed (default 1), hfact_exponent p (default 0:
//! h_fact(n) = hfact · (n/n₀)^p with n₀ the first n, so the neighbour number grows with
//! resolution when p > 0), problem, wave, angle_deg, amplitude, mean.
//!
//! Besides it, `projected` = ⟨du, exact⟩/⟨exact, exact⟩ − 1 (same weights), the signed error of
//! the rate projected on the exact field: for the sine mode, the error of its decay rate. On a
//! jittered lattice the pointwise error is mostly particle-scale noise, which the projection
//! removes.
//!
//! Metrics: `error_n{n}`, `projected_n{n}` and `neighbours_n{n}` (mean neighbour number) at each n,
//! `hfact_n{n}` when p ≠ 0, `order` (log(e₋₂/e₋₁)/log(dx₋₂/dx₋₁), the two finest points),
//! `order_coarse` (the two coarsest), `order_fit` (least-squares slope of log e against log dx
//! over every n; the legend shows it), `error_finest`, `error_coarsest` and `error_ratio` =
//! e_finest/e_coarsest (< 1 when the error falls), `error_max_fine` (the largest error over the
//! finer half of the n list), `projected_order` (from |projected| at the two finest points), and
//! on perfect lattices with problem `sine`, `projected_minus_lattice_sum`: the largest
//! |projected − e| over n, e the same error from the exact lattice sums
//! ([`crate::lattice_sum::sine_rate`]) — an independent check of the particle run. Series: `error` against the spacing dx = 1/n
//! (line with points), `projected` (|projected| against dx) and `order2`, a dashed slope-2 guide through the coarsest point.

use super::measured::{Output, Series, Style};
use super::params::{self, choice, number, number_or, numbers};
use super::Case;
use crate::conductivity::{Conductivity, Mean};
use crate::lattice_sum::{lattice_state, sine_rate};
use crate::operator::{rate, Context, OperatorName, Rates};
use crate::particles::LatticeSpec;
use crate::setup::prepare;
use crate::CodePath;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Problem {
    Sine,
    Manufactured,
}

/// Runs a `convergence` case.
pub fn run(case: &Case) -> Result<Output, String> {
    let op = params::operator(case)?;
    let kernel = params::kernel(case)?;
    let lattice = params::lattice(case)?;
    let dim = lattice.dim();
    let hfact0 = number(case, "hfact")?;
    if !(hfact0 > 0.0 && hfact0.is_finite()) {
        return Err(format!("case `{}`: params.hfact must be > 0", case.name));
    }
    let ns = numbers(case, "n")?;
    if ns.len() < 2
        || ns
            .iter()
            .any(|&n| !(2.0..=4096.0).contains(&n) || n.fract() != 0.0)
        || ns.windows(2).any(|w| w[1] <= w[0])
    {
        return Err(format!(
            "case `{}`: params.n must be at least two increasing whole numbers in 2 … 4096",
            case.name
        ));
    }
    let jitter = number_or(case, "jitter", 0.0)?;
    if !(0.0..0.5).contains(&jitter) {
        return Err(format!(
            "case `{}`: params.jitter must be in [0, 0.5) of the spacing, got {jitter}",
            case.name
        ));
    }
    let seed = number_or(case, "seed", 1.0)?;
    if seed < 0.0 || seed.fract() != 0.0 {
        return Err(format!(
            "case `{}`: params.seed must be a whole number ≥ 0",
            case.name
        ));
    }
    let p = number_or(case, "hfact_exponent", 0.0)?;
    if !(-1.0..=1.0).contains(&p) {
        return Err(format!(
            "case `{}`: params.hfact_exponent must be in [-1, 1]",
            case.name
        ));
    }
    let problem = choice(
        case,
        "problem",
        &[
            ("sine", Problem::Sine),
            ("manufactured", Problem::Manufactured),
        ],
        Problem::Sine,
    )?;
    let wave = match case.params.get("wave") {
        None => [1.0, 0.0, 0.0],
        Some(_) => {
            let w = numbers(case, "wave")?;
            if w.len() != dim || w.iter().any(|x| x.fract() != 0.0) || w.iter().all(|&x| x == 0.0) {
                return Err(format!(
                    "case `{}`: params.wave must be {dim} whole wave numbers, not all zero",
                    case.name
                ));
            }
            let mut k = [0.0; 3];
            k[..dim].copy_from_slice(&w);
            k
        }
    };
    let kvec = wave.map(|w| 2.0 * PI * w);
    let angle = case.params.contains_key("angle_deg");
    let mean = choice(
        case,
        "mean",
        &[
            ("harmonic", Mean::Harmonic),
            ("arithmetic", Mean::Arithmetic),
        ],
        Mean::Harmonic,
    )?;
    let amplitude = number_or(case, "amplitude", 0.5)?;
    if problem == Problem::Manufactured {
        if angle || case.params.contains_key("wave") {
            return Err(format!(
                "case `{}`: params.angle_deg and params.wave belong to problem `sine`",
                case.name
            ));
        }
        if !(0.0..1.0).contains(&amplitude) {
            return Err(format!(
                "case `{}`: params.amplitude must be in [0, 1) so that k > 0",
                case.name
            ));
        }
    }
    if op == OperatorName::Brookshaw && angle {
        return Err(format!(
            "case `{}`: params.angle_deg: brookshaw is isotropic only (use two_first_derivatives)",
            case.name
        ));
    }
    let kt = super::studies::tensor(case, dim)?;

    let mut out = Output::default();
    let mut dx = Vec::new();
    let mut err = Vec::new();
    let mut projected = Vec::new();
    let mut lattice_gap = 0.0f64;
    for &n in &ns {
        let hfact = hfact0 * (n / ns[0]).powf(p);
        let spec = LatticeSpec::unit_box(lattice, n as usize, jitter, seed as u64);
        let fail = |e: crate::Error| format!("case `{}`: n = {n}: {e}", case.name);
        let pr = prepare(&spec, kernel, hfact, CodePath::Fast).map_err(fail)?;
        let set = &pr.set;
        let np = set.len();
        let pos = |a: usize| set.position(a);
        let (t, exact, cond): (Vec<f64>, Vec<f64>, Conductivity) = match problem {
            Problem::Sine => {
                let kk = crate::conductivity::quad(&kt, kvec);
                let t: Vec<f64> = (0..np)
                    .map(|a| {
                        let x = pos(a);
                        (kvec[0] * x[0] + kvec[1] * x[1] + kvec[2] * x[2]).sin()
                    })
                    .collect();
                let exact = (0..np).map(|a| -kk * t[a] / set.rho[a]).collect();
                let cond = if angle {
                    Conductivity::constant_tensor(np, kt)
                } else {
                    Conductivity::isotropic(np, dim, 1.0)
                }
                .map_err(fail)?;
                (t, exact, cond)
            }
            Problem::Manufactured => {
                let mut t = Vec::with_capacity(np);
                let mut exact = Vec::with_capacity(np);
                let mut k = Vec::with_capacity(np);
                for a in 0..np {
                    let (ka, div, ta) = manufactured(pos(a), dim, amplitude);
                    k.push(ka);
                    t.push(ta);
                    exact.push(div / set.rho[a]);
                }
                let cond = Conductivity::isotropic_field(k, dim, mean).map_err(fail)?;
                (t, exact, cond)
            }
        };
        let ctx = Context::new(set, &pr.neighbours, kernel, &cond);
        let mut rates = Rates::new(np);
        rate(op, CodePath::Fast, &ctx, &t, &mut rates).map_err(fail)?;
        let (mut num, mut den, mut dot) = (0.0, 0.0, 0.0);
        for a in 0..np {
            let v = set.volume(a);
            num += v * (rates.du_dt[a] - exact[a]).powi(2);
            den += v * exact[a].powi(2);
            dot += v * rates.du_dt[a] * exact[a];
        }
        let e = (num / den).sqrt();
        let proj = dot / den - 1.0;
        let tag = format!("n{}", n as usize);
        out.put(format!("error_{tag}"), e);
        out.put(format!("projected_{tag}"), proj);
        if problem == Problem::Sine && jitter == 0.0 {
            // The same number from the exact lattice sums (infinite perfect lattice).
            let d = 1.0 / n;
            let st = lattice_state(kernel, lattice, d, hfact);
            let lambda = sine_rate(op, kernel, lattice, d, &st, &kt, kvec);
            let kk = crate::conductivity::quad(&kt, kvec);
            let e_ls = lambda / (-kk / st.rho) - 1.0;
            lattice_gap = lattice_gap.max((proj - e_ls).abs());
        }
        out.put(
            format!("neighbours_{tag}"),
            pr.neighbours.indices.len() as f64 / np as f64,
        );
        if p != 0.0 {
            out.put(format!("hfact_{tag}"), hfact);
        }
        dx.push(1.0 / n);
        err.push(e);
        projected.push(proj.abs());
    }
    let m = err.len();
    let order_of = |i: usize, j: usize| (err[i] / err[j]).ln() / (dx[i] / dx[j]).ln();
    let order = order_of(m - 2, m - 1);
    out.put("order", order);
    out.put("order_coarse", order_of(0, 1));
    out.put("error_finest", err[m - 1]);
    out.put("error_coarsest", err[0]);
    out.put("error_ratio", err[m - 1] / err[0]);
    out.put(
        "error_max_fine",
        err[m / 2..].iter().copied().fold(0.0, f64::max),
    );
    out.put(
        "projected_order",
        (projected[m - 2] / projected[m - 1]).ln() / (dx[m - 2] / dx[m - 1]).ln(),
    );
    if problem == Problem::Sine && jitter == 0.0 {
        out.put("projected_minus_lattice_sum", lattice_gap);
    }
    // Least-squares slope of log e against log dx over every point: the legend's order, steadier
    // than the two finest points where an error crosses zero.
    let (lx, ly): (Vec<f64>, Vec<f64>) = dx.iter().zip(&err).map(|(d, e)| (d.ln(), e.ln())).unzip();
    let (mx, my) = (
        lx.iter().sum::<f64>() / m as f64,
        ly.iter().sum::<f64>() / m as f64,
    );
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    let order_fit = sxy / sxx;
    out.put("order_fit", order_fit);
    let label = format!("fitted order {order_fit:.2}");
    let guide: Vec<f64> = dx.iter().map(|&d| err[0] * (d / dx[0]).powi(2)).collect();
    out.series.push(Series::new(
        "error",
        &label,
        "",
        Style::LinePoints,
        dx.clone(),
        err,
    ));
    out.series.push(Series::new(
        "projected",
        "",
        "",
        Style::LinePoints,
        dx.clone(),
        projected,
    ));
    out.series.push(Series::new(
        "order2",
        "slope 2",
        "",
        Style::Dashed,
        dx,
        guide,
    ));
    Ok(out)
}

/// The manufactured problem at x: (k, ∇·(k∇T), T).
pub fn manufactured(x: [f64; 3], dim: usize, amplitude: f64) -> (f64, f64, f64) {
    let w = 2.0 * PI;
    let (sx, cx) = (w * x[0]).sin_cos();
    let (sy, cy) = (w * x[1]).sin_cos();
    // k and ∇k.
    let (k, dk) = if dim == 1 {
        (1.0 + amplitude * sx, [amplitude * w * cx, 0.0, 0.0])
    } else {
        (
            1.0 + amplitude * sx * cy,
            [amplitude * w * cx * cy, -amplitude * w * sx * sy, 0.0],
        )
    };
    let mut t = 0.0;
    let mut grad = [0.0; 3];
    for d in 0..dim {
        let (s, c) = (w * x[d]).sin_cos();
        t += s;
        grad[d] = w * c;
    }
    let lap = -w * w * t;
    let div = dk[0] * grad[0] + dk[1] * grad[1] + dk[2] * grad[2] + k * lap;
    (k, div, t)
}
