//! What each kind of case measures (the kinds of studies 1-3 are in their own files:
//! [`super::kernels_study`], [`super::sweep`], [`super::classes`]; study 6 on particle sets in
//! [`super::convergence`]).
//!
//! - `scene`: runs a scene file (`params.scene`, relative to the repository) and yields every
//!   number of its summary (l1, l2, linf, field_min, energy_rel_drift, e_leak, kappa_ratio, …).
//! - `sine_accuracy`: the relative error of an operator's sine-mode rate on a perfect lattice
//!   (lattice sums, docs/theory.md §8) over wavelengths of 64…4096 spacings, fitted as
//!   floor + c (kh)² + d (kh)⁴; yields `floor`, `c`, `order` (from the two finest points) and
//!   `floor_minus_omega` (floor − (Ω − 1)); for isotropic K also `c_continuum`, the
//!   lattice-free value of c (−α⟨q²⟩/ν, α = 1/4, 1/2, 1 for Brookshaw/ER, direct, 2FD), and
//!   `c_rel_continuum` = c/c_continuum − 1. Series: `error` (|e| against kh, points) and
//!   `fit` (|floor + c (kh)²|, dashed). Params: operator, kernel, lattice, hfact,
//!   angle_deg (K = b bᵀ at that angle; isotropic K when absent).
//! - `spectrum`: the exact spectrum of an operator on a perfect periodic lattice (every λ(k) on
//!   the reciprocal grid of `n` cells a side); yields `lambda_min`, `lambda_max`,
//!   `growth_ratio` = λ_max/|λ_min| and the forward-Euler coefficient
//!   `c_dt` = 2/|λ_min| · κ/(ρ c_v h²) (docs/theory.md §5). Params as for sine_accuracy, plus `n`.

use super::measured::{Output, Series, Style};
use super::params::{self, number};
use super::Case;
use crate::conductivity::{field_aligned, isotropic_tensor, Sym3};
use crate::kernel::KernelName;
use crate::lattice_sum::{fit_error, lattice_state, sine_error, sine_rate};
use crate::operator::OperatorName;
use crate::particles::Lattice;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

/// Runs one case: its metrics, series and tables.
pub fn run(case: &Case, root: &Path) -> Result<Output, String> {
    match case.kind.as_str() {
        "scene" => scene(case, root).map(Output::from_metrics),
        "sine_accuracy" => sine_accuracy(case),
        "spectrum" => spectrum(case).map(Output::from_metrics),
        "kernel_shapes" => super::kernels_study::shapes(case),
        "kernel_errors" => super::kernels_study::errors(case),
        "hfact_sweep" => super::hfact_sweep::run(case),
        "neighbour_classes" => super::classes::run(case),
        "tradeoff" => super::tradeoff::run(case, root),
        "checkerboard" => super::checkerboard::run(case),
        "convergence" => super::convergence::run(case),
        "scene_sweep" => super::scene_sweep::run(case, root),
        "history" => super::history::run(case, root),
        k => Err(format!(
            "case `{}`: unknown kind `{k}`; expected scene, sine_accuracy, spectrum, \
             kernel_shapes, kernel_errors, hfact_sweep, neighbour_classes, tradeoff, checkerboard, convergence, scene_sweep or history",
            case.name
        )),
    }
}

fn scene(case: &Case, root: &Path) -> Result<BTreeMap<String, f64>, String> {
    let path = params::scene_path(case, root)?;
    let sc = crate::scene::load(&path).map_err(|e| e.to_string())?;
    let summary = run_scene(case, "scene", &sc)?;
    let mut m = summary_numbers(&summary)?;
    m.insert("warnings".into(), summary.warnings.len() as f64);
    Ok(m)
}

/// Runs `sc` into a scratch directory and returns its summary; `tag` keeps the directories
/// of one case's several runs apart.
pub(super) fn run_scene(
    case: &Case,
    tag: &str,
    sc: &crate::scene::Scene,
) -> Result<crate::run::Summary, String> {
    crate::run::run_in_scratch(sc, &format!("verify_{}_{tag}", case.name), &mut |_| {})
        .map(|(summary, _, _)| summary)
        .map_err(|e| format!("case `{}` ({tag}): {e}", case.name))
}

/// Every number of a summary (and its flags as 0 or 1), by its `summary.json` name.
pub(super) fn summary_numbers(
    summary: &crate::run::Summary,
) -> Result<BTreeMap<String, f64>, String> {
    let json = serde_json::to_value(summary).map_err(|e| e.to_string())?;
    Ok(json
        .as_object()
        .map(|obj| {
            obj.iter()
                // A flag (blown_up) is a number a gate can read: 0 or 1.
                .filter_map(|(k, v)| {
                    let x = v
                        .as_f64()
                        .or_else(|| v.as_bool().map(|b| f64::from(u8::from(b))));
                    x.map(|x| (k.clone(), x))
                })
                .collect()
        })
        .unwrap_or_default())
}

/// K = b bᵀ with b at `params.angle_deg` in the x–y plane, or K = I when absent.
pub fn tensor(case: &Case, dim: usize) -> Result<Sym3, String> {
    Ok(match case.params.get("angle_deg") {
        Some(_) => {
            let th = number(case, "angle_deg")?.to_radians();
            field_aligned(1.0, 0.0, [th.cos(), th.sin(), 0.0], dim)
        }
        None => isotropic_tensor(1.0, dim),
    })
}

/// α in the lattice-free smoothing error e ≈ −α (kh)² ⟨q²⟩/ν of isotropic diffusion:
/// expanding 1 − cos k·s in each operator's integral gives −k²(1 − k²⟨r²⟩/(4ν)) for
/// Brookshaw (= ER with K = kI), −k² Ŵ(k) for the direct Hessian and −k² Ŵ(k)² for 2FD, with
/// Ŵ(k) ≈ 1 − k²⟨r²⟩/(2ν) the kernel's Fourier transform.
pub fn continuum_alpha(op: OperatorName) -> f64 {
    match op {
        OperatorName::Brookshaw | OperatorName::EspanolRevenga => 0.25,
        OperatorName::DirectSecondDerivative => 0.5,
        OperatorName::TwoFirstDerivatives => 1.0,
    }
}

struct Setup {
    op: OperatorName,
    kernel: KernelName,
    lattice: Lattice,
    hfact: f64,
    k: Sym3,
}

fn setup(case: &Case) -> Result<Setup, String> {
    let op = params::operator(case)?;
    let kernel = params::kernel(case)?;
    let lattice = params::lattice(case)?;
    let hfact = number(case, "hfact")?;
    let k = tensor(case, lattice.dim())?;
    Ok(Setup {
        op,
        kernel,
        lattice,
        hfact,
        k,
    })
}

/// Wavelengths of 64 … 4096 spacings: kh from ~0.15 to ~0.002, where the (kh)⁶ term left
/// after the fit is below 1e-9.
const SWEEP: [f64; 7] = [64.0, 128.0, 256.0, 512.0, 1024.0, 2048.0, 4096.0];

fn sine_accuracy(case: &Case) -> Result<Output, String> {
    let s = setup(case)?;
    let st = lattice_state(s.kernel, s.lattice, 1.0, s.hfact);
    let pts: Vec<(f64, f64)> = SWEEP
        .iter()
        .map(|&n| sine_error(s.op, s.kernel, s.lattice, &st, &s.k, n))
        .collect();
    let f = fit_error(&pts);
    let n = pts.len();
    let order = ((pts[n - 2].1 - f.floor) / (pts[n - 1].1 - f.floor))
        .abs()
        .log2();
    let mut out = Output::default();
    out.put("floor", f.floor);
    out.put("c", f.c);
    out.put("order", order);
    out.put("floor_minus_omega", f.floor - (st.omega - 1.0));
    out.put("neighbours", st.neighbours as f64);
    if !case.params.contains_key("angle_deg") {
        let dim = s.lattice.dim();
        let mu = crate::kernel::moments::moment(s.kernel, dim, 2);
        let cc = -continuum_alpha(s.op) * mu / dim as f64;
        out.put("c_continuum", cc);
        out.put("c_rel_continuum", f.c / cc - 1.0);
    }
    let (kh, e): (Vec<f64>, Vec<f64>) = pts.iter().map(|&(k, e)| (k, e.abs())).unzip();
    out.series
        .push(Series::new("error", "", "", Style::Points, kh, e));
    // The model on a log-spaced grid over the measured kh, so it reads as a line on log axes.
    let (a, b) = (pts[n - 1].0.ln(), pts[0].0.ln());
    let x: Vec<f64> = (0..=40)
        .map(|i| (a + (b - a) * i as f64 / 40.0).exp())
        .collect();
    let y = x.iter().map(|&k| f.leading(k).abs()).collect();
    let label = format!(
        "fit: floor {:+.1e}, c {:+.3}, order {order:.2}",
        f.floor, f.c
    );
    out.series
        .push(Series::new("fit", &label, "", Style::Dashed, x, y));
    Ok(out)
}

fn spectrum(case: &Case) -> Result<BTreeMap<String, f64>, String> {
    let s = setup(case)?;
    let n = number(case, "n")?;
    if !(1.0..=4096.0).contains(&n) {
        return Err(format!("case `{}`: params.n must be 1 … 4096", case.name));
    }
    let b = spectrum_bounds(s.op, s.kernel, s.lattice, s.hfact, &s.k, n as i64);
    let mut m = BTreeMap::new();
    m.insert("lambda_min".into(), b.lambda_min);
    m.insert("lambda_max".into(), b.lambda_max);
    m.insert("growth_ratio".into(), b.growth_ratio);
    m.insert("c_dt".into(), b.c_dt);
    Ok(m)
}

/// The extreme eigenvalues of an operator on a perfect periodic lattice and what follows.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    /// Most negative λ(k).
    pub lambda_min: f64,
    /// Largest λ(k) (0 for the constant mode unless a mode grows).
    pub lambda_max: f64,
    /// λ_max/|λ_min|.
    pub growth_ratio: f64,
    /// Forward-Euler C = 2/|λ_min| · κ/(ρ c_v h²) (docs/theory.md §5).
    pub c_dt: f64,
}

/// Every λ(k) on the reciprocal grid of a periodic box of `n` cells a side.
pub fn spectrum_bounds(
    op: OperatorName,
    kernel: KernelName,
    lattice: Lattice,
    hfact: f64,
    kt: &Sym3,
    n: i64,
) -> Bounds {
    let st = lattice_state(kernel, lattice, 1.0, hfact);
    let dim = lattice.dim();
    // The reciprocal grid of a periodic box of n spacings a side (fcc: n conventional cells
    // of 2 spacings, whose reciprocal cell is covered by k ∈ [0, 2π/1)^3 on a finer grid).
    let period = if lattice == Lattice::ClosePacked {
        2.0 * n as f64
    } else {
        n as f64
    };
    let ny = match lattice {
        Lattice::Hexagonal => (n as f64 / 3f64.sqrt()).round().max(1.0),
        _ => n as f64,
    };
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    let axis = |d: usize| if d < dim { n } else { 1 };
    for i in 0..axis(0) {
        for j in 0..axis(1) {
            for l in 0..axis(2) {
                let mut k = [0.0; 3];
                k[0] = 2.0 * PI * i as f64 / period;
                if dim > 1 {
                    k[1] = if lattice == Lattice::Hexagonal {
                        2.0 * PI * j as f64 / (ny * 3f64.sqrt())
                    } else {
                        2.0 * PI * j as f64 / period
                    };
                }
                if dim > 2 {
                    k[2] = 2.0 * PI * l as f64 / period;
                }
                let lambda = sine_rate(op, kernel, lattice, 1.0, &st, kt, k);
                lo = lo.min(lambda);
                hi = hi.max(lambda);
            }
        }
    }
    let kmax = crate::conductivity::eigenvalues(kt)[2];
    Bounds {
        lambda_min: lo,
        lambda_max: hi,
        growth_ratio: hi / lo.abs(),
        c_dt: 2.0 / lo.abs() * kmax / (st.rho * st.h * st.h),
    }
}
