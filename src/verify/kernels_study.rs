//! Study 1, kernels.
//!
//! - `kernel_shapes`: each kernel's dimensionless W h^ν = C_ν f(q), F h^(ν+1) = C_ν f′ and
//!   W″ h^(ν+2) = C_ν f″ (docs/theory.md §2) as series `f`, `df`, `d2f` against q, and the same as
//!   `f_r2`, `df_r2`, `d2f_r2` against r/s with s² = ⟨r²⟩ (ordinates scaled by s^ν, s^(ν+1),
//!   s^(ν+2)), so that kernels are compared at equal width. Metrics: `r2_KERNEL_Nd` = ⟨q²⟩ in
//!   N = 1, 2, 3 dimensions and `centre_KERNEL` = σ₀² = −f(0)/f″(0). Params: dim (default 3),
//!   kernels (default all), points (default 301).
//! - `kernel_errors`: the relative error of each isotropic operator's sine-mode rate at a
//!   wavelength of `wavelength` spacings on a perfect lattice, for every kernel at h_fact
//!   chosen so that a width matches the reference kernel's at `hfact`: `ngb` (equal support
//!   R h, hence equal neighbour number), `r2` (equal ⟨r²⟩), `centre` (equal σ₀², the inner
//!   shape). Metrics: `e_OP_KERNEL_MATCH`, `spread_OP_MATCH` = max/min of |e| over the
//!   kernels, `spread_ratio_OP` = spread at equal ⟨r²⟩ / spread at equal neighbour number and
//!   `outer_vs_inner_OP` = spread at equal ⟨r²⟩ / spread at equal σ₀². Series: one group per
//!   operator (|e| against the kernel's index, a labelled scatter per matching). Params:
//!   lattice, hfact, wavelength, reference (default m4), kernels, operators.

use super::measured::{Output, Series, Style, Table};
use super::params::{self, number, number_or};
use super::Case;
use crate::conductivity::isotropic_tensor;
use crate::kernel::moments::{central_width2, moment};
use crate::kernel::{with_kernel, Kernel, KernelName};
use crate::lattice_sum::{lattice_state, sine_error};
use crate::operator::OperatorName;

fn shape_values<K: Kernel>(q: f64) -> [f64; 3] {
    [K::f(q), K::df(q), K::d2f(q)]
}

/// Series of kernel shapes and their widths.
pub fn shapes(case: &Case) -> Result<Output, String> {
    let dim = number_or(case, "dim", 3.0)?;
    if ![1.0, 2.0, 3.0].contains(&dim) {
        return Err(format!(
            "case `{}`: params.dim must be 1, 2 or 3",
            case.name
        ));
    }
    let dim = dim as usize;
    let n = number_or(case, "points", 301.0)?;
    if !(2.0..=100_000.0).contains(&n) {
        return Err(format!(
            "case `{}`: params.points must be 2 … 100000",
            case.name
        ));
    }
    let n = n as usize;
    let kernels = params::parsed_list(case, "kernels", &KernelName::ALL)?;
    let mut out = Output::default();
    for &k in &kernels {
        for d in 1..=3 {
            out.put(format!("r2_{k}_{d}d"), moment(k, d, 2));
        }
        out.put(format!("centre_{k}"), central_width2(k));
    }
    // Twice: against q, and against r/s with s² = ⟨r²⟩ (groups `*_r2`), where the kernels
    // are compared at equal width. All kernels share an abscissa: the widest reach sets it.
    for by_r2 in [false, true] {
        let sigma = |k: KernelName| if by_r2 { moment(k, dim, 2).sqrt() } else { 1.0 };
        let xmax = kernels
            .iter()
            .map(|&k| k.radius() / sigma(k))
            .fold(0.0, f64::max);
        for (g, group) in ["f", "df", "d2f"].iter().enumerate() {
            let group = if by_r2 {
                format!("{group}_r2")
            } else {
                group.to_string()
            };
            for &k in &kernels {
                let (c, s) = (k.normalisation(dim), sigma(k));
                let x: Vec<f64> = (0..n).map(|i| xmax * i as f64 / (n - 1) as f64).collect();
                let y = x
                    .iter()
                    .map(|&u| {
                        let v = with_kernel!(k, K => shape_values::<K>(u * s));
                        c * v[g] * s.powi(dim as i32 + g as i32)
                    })
                    .collect();
                out.series.push(Series::new(
                    &group,
                    k.as_str(),
                    k.as_str(),
                    Style::Line,
                    x,
                    y,
                ));
            }
        }
    }
    Ok(out)
}

const MATCHES: [(&str, &str); 3] = [
    ("ngb", "equal neighbour number"),
    ("r2", "equal <r^2>"),
    ("centre", "equal centre width"),
];

/// h_fact giving kernel `k` the reference's width of kind `how` in `dim` dimensions.
fn matched_hfact(how: &str, k: KernelName, reference: KernelName, hfact: f64, dim: usize) -> f64 {
    match how {
        "ngb" => hfact * reference.radius() / k.radius(),
        "r2" => hfact * (moment(reference, dim, 2) / moment(k, dim, 2)).sqrt(),
        _ => hfact * (central_width2(reference) / central_width2(k)).sqrt(),
    }
}

fn spread(e: &[f64]) -> f64 {
    let a = e.iter().map(|x| x.abs());
    a.clone().fold(0.0, f64::max) / a.fold(f64::INFINITY, f64::min)
}

/// Errors of each operator for each kernel at matched widths.
pub fn errors(case: &Case) -> Result<Output, String> {
    let lattice = params::lattice(case)?;
    let hfact = number(case, "hfact")?;
    let wavelength = number(case, "wavelength")?;
    if !(hfact > 0.0 && wavelength >= 2.0) {
        return Err(format!(
            "case `{}`: params.hfact must be > 0 and params.wavelength ≥ 2 spacings",
            case.name
        ));
    }
    let reference = match case.params.get("reference") {
        None => KernelName::M4,
        Some(_) => params::text(case, "reference")?
            .parse()
            .map_err(|e| format!("case `{}`: params.reference: {e}", case.name))?,
    };
    let kernels = params::parsed_list(case, "kernels", &KernelName::ALL)?;
    if kernels.len() < 2 {
        return Err(format!(
            "case `{}`: params.kernels needs two or more kernels",
            case.name
        ));
    }
    let ops = params::parsed_list(
        case,
        "operators",
        &[
            OperatorName::Brookshaw,
            OperatorName::DirectSecondDerivative,
            OperatorName::TwoFirstDerivatives,
        ],
    )?;
    let dim = lattice.dim();
    let kt = isotropic_tensor(1.0, dim);
    let mut out = Output::default();
    let mut header = vec!["kernel".to_string(), "<q^2>".into(), "σ0²".into()];
    let mut rows: Vec<Vec<String>> = kernels
        .iter()
        .map(|&k| {
            vec![
                k.to_string(),
                format!("{:.4}", moment(k, dim, 2)),
                format!("{:.4}", central_width2(k)),
            ]
        })
        .collect();
    // e[op][match][kernel]
    let mut e = vec![vec![vec![0.0; kernels.len()]; MATCHES.len()]; ops.len()];
    for (m, (how, _)) in MATCHES.iter().enumerate() {
        header.push(format!("h_fact ({how})"));
        for (i, &k) in kernels.iter().enumerate() {
            let hf = matched_hfact(how, k, reference, hfact, dim);
            rows[i].push(format!("{hf:.4}"));
            let st = lattice_state(k, lattice, 1.0, hf);
            for (o, &op) in ops.iter().enumerate() {
                let err = sine_error(op, k, lattice, &st, &kt, wavelength).1;
                e[o][m][i] = err;
                out.put(format!("e_{op}_{k}_{how}"), err);
            }
        }
        for (o, &op) in ops.iter().enumerate() {
            header.push(format!("e {op} ({how})"));
            for i in 0..kernels.len() {
                rows[i].push(format!("{:+.3e}", e[o][m][i]));
            }
        }
    }
    for (o, &op) in ops.iter().enumerate() {
        let s: Vec<f64> = (0..MATCHES.len()).map(|m| spread(&e[o][m])).collect();
        for (m, (how, _)) in MATCHES.iter().enumerate() {
            out.put(format!("spread_{op}_{how}"), s[m]);
        }
        out.put(format!("spread_ratio_{op}"), s[1] / s[0]);
        out.put(format!("outer_vs_inner_{op}"), s[1] / s[2]);
        for (m, (how, what)) in MATCHES.iter().enumerate() {
            let x = (1..=kernels.len()).map(|i| i as f64).collect();
            let y = e[o][m].iter().map(|v| v.abs()).collect();
            let mut series = Series::new(op.as_str(), what, how, Style::Points, x, y);
            // Kernel names beside the first matching only: the others share the abscissae.
            if m == 0 {
                series.point_labels = kernels.iter().map(|k| k.to_string()).collect();
            }
            out.series.push(series);
        }
    }
    out.tables.push(Table {
        title: format!(
            "Kernels at matched widths ({lattice}, reference {reference} at h_fact {hfact}): \
             relative error of the sine-mode rate at a wavelength of {wavelength} spacings"
        ),
        header,
        rows,
    });
    Ok(out)
}
