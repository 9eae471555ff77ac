//! `hfact_sweep` (studies 2 and 3): error and stability of each operator across h_fact on a
//! perfect lattice, from the exact lattice sums.
//!
//! For each h_fact of the grid `hfact = [start, stop, step]` and each operator: the relative
//! error of the sine-mode rate at a wavelength of `wavelength` spacings along x, and (unless
//! `stability = false`) the exact spectrum on the reciprocal grid of `n` cells a side: the
//! forward-Euler C and the growth ratio λ_max/|λ_min|.
//!
//! Series (x = h_fact, or the expected neighbour number V_ν (R h_fact)^ν with
//! `x = "neighbours"`): groups `error` (|e|), `c_dt`, `growth_ratio`, one series per operator.
//! Metrics, per operator OP: `e_OP_hfact_X`, `c_dt_OP_hfact_X`, `growth_OP_hfact_X` at each X
//! of `at` (computed there, on or off the grid); over the grid `max_growth_OP`,
//! `first_growth_hfact_OP` (the first grid h_fact with a growing mode, λ_max > 1e-12 |λ_min|;
//! one step past the grid's end when there is none), `best_hfact_OP` and `best_e_OP` (the
//! smallest |e|); and `er_minus_brookshaw` = max |e_ER − e_Brookshaw| when K is isotropic and
//! both run; `e_2fd_over_best_other_hfact_X` = |e_2FD| / the smallest |e| of the other
//! operators at X (below 1: 2FD is the most accurate there). Params: lattice, kernel, hfact, wavelength, n, operators (default all four),
//! at (default none), x, stability, angle_deg.

use super::measured::{Output, Series, Style};
use super::params::{self, grid, number, numbers};
use super::studies::{spectrum_bounds, tensor};
use super::Case;
use crate::conductivity::Sym3;
use crate::kernel::KernelName;
use crate::lattice_sum::{lattice_state, sine_error};
use crate::operator::OperatorName;
use crate::particles::Lattice;

/// Growth below this fraction of |λ_min| is round-off (the constant mode's λ = 0).
const GROWTH_TOL: f64 = 1e-12;

struct Point {
    e: f64,
    c_dt: f64,
    growth: f64,
}

struct Sweep {
    lattice: Lattice,
    kernel: KernelName,
    kt: Sym3,
    wavelength: f64,
    n: i64,
    stability: bool,
}

impl Sweep {
    fn at(&self, op: OperatorName, hfact: f64) -> Result<Point, String> {
        let st = lattice_state(self.kernel, self.lattice, 1.0, hfact);
        // Below some h_fact a peaked kernel's self term alone exceeds the density h_fact asks
        // for: the h–ρ equation has no solution with a neighbour inside, and no rate exists.
        if st.neighbours == 0 {
            return Err(format!(
                "h_fact {hfact} leaves no neighbour inside the {} support on the {} lattice; start the grid higher",
                self.kernel, self.lattice
            ));
        }
        let e = sine_error(
            op,
            self.kernel,
            self.lattice,
            &st,
            &self.kt,
            self.wavelength,
        )
        .1;
        let (c_dt, growth) = if self.stability {
            let b = spectrum_bounds(op, self.kernel, self.lattice, hfact, &self.kt, self.n);
            (b.c_dt, b.growth_ratio)
        } else {
            (f64::NAN, f64::NAN)
        };
        Ok(Point { e, c_dt, growth })
    }
}

fn flag(case: &Case, key: &str, default: bool) -> Result<bool, String> {
    match case.params.get(key) {
        None => Ok(default),
        Some(v) => v
            .as_bool()
            .ok_or_else(|| format!("case `{}`: params.{key} must be true or false", case.name)),
    }
}

/// Runs the sweep.
pub fn run(case: &Case) -> Result<Output, String> {
    let lattice = params::lattice(case)?;
    let kernel = params::kernel(case)?;
    let hfacts = grid(case, "hfact")?;
    let wavelength = number(case, "wavelength")?;
    let stability = flag(case, "stability", true)?;
    let n = if stability { number(case, "n")? } else { 1.0 };
    if hfacts[0] <= 0.0 || wavelength < 2.0 || !(1.0..=4096.0).contains(&n) {
        return Err(format!(
            "case `{}`: needs params.hfact > 0, params.wavelength ≥ 2 spacings and params.n in 1 … 4096",
            case.name
        ));
    }
    let by_ngb = match case.params.get("x") {
        None => false,
        Some(_) => match params::text(case, "x")?.as_str() {
            "hfact" => false,
            "neighbours" => true,
            o => {
                return Err(format!(
                    "case `{}`: params.x must be \"hfact\" or \"neighbours\", not \"{o}\"",
                    case.name
                ))
            }
        },
    };
    let at = match case.params.get("at") {
        None => Vec::new(),
        Some(_) => numbers(case, "at")?,
    };
    let ops = params::parsed_list(case, "operators", &OperatorName::ALL)?;
    let dim = lattice.dim();
    let sw = Sweep {
        lattice,
        kernel,
        kt: tensor(case, dim)?,
        wavelength,
        n: n as i64,
        stability,
    };
    let volume = [2.0, std::f64::consts::PI, 4.0 * std::f64::consts::PI / 3.0][dim - 1];
    let x: Vec<f64> = hfacts
        .iter()
        .map(|&hf| {
            if by_ngb {
                volume * (kernel.radius() * hf).powi(dim as i32)
            } else {
                hf
            }
        })
        .collect();
    let mut out = Output::default();
    let mut errors = Vec::new();
    let step = if hfacts.len() > 1 {
        hfacts[1] - hfacts[0]
    } else {
        0.0
    };
    for &op in &ops {
        let pts = hfacts
            .iter()
            .map(|&hf| sw.at(op, hf))
            .collect::<Result<Vec<Point>, String>>()
            .map_err(|e| format!("case `{}`: {e}", case.name))?;
        let abs: Vec<f64> = pts.iter().map(|p| p.e.abs()).collect();
        let best = (0..pts.len())
            .min_by(|&a, &b| abs[a].total_cmp(&abs[b]))
            .unwrap_or(0);
        out.put(format!("best_hfact_{op}"), hfacts[best]);
        out.put(format!("best_e_{op}"), pts[best].e);
        out.series.push(Series::new(
            "error",
            op.as_str(),
            op.as_str(),
            Style::Line,
            x.clone(),
            abs,
        ));
        if stability {
            let growth: Vec<f64> = pts.iter().map(|p| p.growth).collect();
            out.put(
                format!("max_growth_{op}"),
                growth.iter().copied().fold(0.0, f64::max),
            );
            let first = growth
                .iter()
                .position(|&g| g > GROWTH_TOL)
                .map_or(hfacts[hfacts.len() - 1] + step, |i| hfacts[i]);
            out.put(format!("first_growth_hfact_{op}"), first);
            let c = pts.iter().map(|p| p.c_dt).collect();
            out.series.push(Series::new(
                "c_dt",
                op.as_str(),
                op.as_str(),
                Style::Line,
                x.clone(),
                c,
            ));
            out.series.push(Series::new(
                "growth_ratio",
                op.as_str(),
                op.as_str(),
                Style::Line,
                x.clone(),
                growth,
            ));
        }
        for &hf in &at {
            let p = sw
                .at(op, hf)
                .map_err(|e| format!("case `{}`: {e}", case.name))?;
            out.put(format!("e_{op}_hfact_{hf}"), p.e);
            if stability {
                out.put(format!("c_dt_{op}_hfact_{hf}"), p.c_dt);
                out.put(format!("growth_{op}_hfact_{hf}"), p.growth);
            }
        }
        errors.push((op, pts));
    }
    // Is 2FD the most accurate operator at each X of `at`? |e_2FD| / min over the others.
    if ops.contains(&OperatorName::TwoFirstDerivatives) && ops.len() > 1 {
        for &hf in &at {
            let e = |op: OperatorName| out.metrics[&format!("e_{op}_hfact_{hf}")].abs();
            let others = ops
                .iter()
                .filter(|&&o| o != OperatorName::TwoFirstDerivatives)
                .map(|&o| e(o))
                .fold(f64::INFINITY, f64::min);
            let ratio = e(OperatorName::TwoFirstDerivatives) / others;
            out.put(format!("e_2fd_over_best_other_hfact_{hf}"), ratio);
        }
    }
    let er = errors
        .iter()
        .find(|(o, _)| *o == OperatorName::EspanolRevenga);
    let br = errors.iter().find(|(o, _)| *o == OperatorName::Brookshaw);
    if let (Some((_, er)), Some((_, br)), false) = (er, br, case.params.contains_key("angle_deg")) {
        let d = er
            .iter()
            .zip(br)
            .map(|(a, b)| (a.e - b.e).abs())
            .fold(0.0, f64::max);
        out.put("er_minus_brookshaw", d);
    }
    Ok(out)
}
