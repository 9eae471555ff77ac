//! What each kind of case measures.
//!
//! - `scene`: runs a scene file (`params.scene`, relative to the repository) and yields every
//!   number of its summary (l1, l2, linf, field_min, energy_rel_drift, e_leak, kappa_ratio, …).
//! - `sine_accuracy`: the relative error of an operator's sine-mode rate on a perfect lattice
//!   (lattice sums, SPEC §8) over wavelengths of 64…4096 spacings, fitted as
//!   floor + c (kh)² + d (kh)⁴; yields `floor`, `c`, `order` (from the two finest points) and
//!   `floor_minus_omega` (floor − (Ω − 1)). Params: operator, kernel, lattice, hfact,
//!   angle_deg (K = b bᵀ at that angle; isotropic K when absent).
//! - `spectrum`: the exact spectrum of an operator on a perfect periodic lattice (every λ(k) on
//!   the reciprocal grid of `n` cells a side); yields `lambda_min`, `lambda_max`,
//!   `growth_ratio` = λ_max/|λ_min| and the forward-Euler coefficient
//!   `c_dt` = 2/|λ_min| · κ/(ρ c_v h²) (SPEC §5). Params as for sine_accuracy, plus `n`.

use super::Case;
use crate::conductivity::{field_aligned, isotropic_tensor, quad, Sym3};
use crate::kernel::KernelName;
use crate::lattice_sum::{lattice_state, sine_rate};
use crate::operator::OperatorName;
use crate::particles::Lattice;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

fn param<'a>(case: &'a Case, key: &str) -> Result<&'a toml::Value, String> {
    case.params
        .get(key)
        .ok_or_else(|| format!("case `{}` needs params.{key}", case.name))
}

fn text(case: &Case, key: &str) -> Result<String, String> {
    param(case, key)?
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| format!("params.{key} must be a string"))
}

fn number(case: &Case, key: &str) -> Result<f64, String> {
    match param(case, key)? {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        _ => Err(format!("params.{key} must be a number")),
    }
}

/// The metrics of one case.
pub fn metrics(case: &Case, root: &Path) -> Result<BTreeMap<String, f64>, String> {
    match case.kind.as_str() {
        "scene" => scene(case, root),
        "sine_accuracy" => sine_accuracy(case),
        "spectrum" => spectrum(case),
        k => Err(format!(
            "unknown case kind `{k}`; expected scene, sine_accuracy or spectrum"
        )),
    }
}

fn scene(case: &Case, root: &Path) -> Result<BTreeMap<String, f64>, String> {
    let path = root.join(text(case, "scene")?);
    let sc = crate::scene::load(&path).map_err(|e| e.to_string())?;
    let dir = std::env::temp_dir().join(format!(
        "sphdiff_verify_{}_{}",
        case.name,
        std::process::id()
    ));
    let mut progress = |_: &crate::run::Progress| {};
    let mut warn = |_: &str| {};
    let mut opts = crate::run::RunOptions {
        out_dir: dir.clone(),
        max_steps: None,
        max_wall: None,
        progress: &mut progress,
        warn: &mut warn,
        resume: false,
    };
    let result = crate::run::run(&sc, &mut opts);
    let _ = std::fs::remove_dir_all(&dir);
    let summary = result.map_err(|e| e.to_string())?;
    let json = serde_json::to_value(&summary).map_err(|e| e.to_string())?;
    let mut m = BTreeMap::new();
    if let Some(obj) = json.as_object() {
        for (k, v) in obj {
            if let Some(x) = v.as_f64() {
                m.insert(k.clone(), x);
            }
        }
    }
    m.insert("warnings".into(), summary.warnings.len() as f64);
    Ok(m)
}

struct Setup {
    op: OperatorName,
    kernel: KernelName,
    lattice: Lattice,
    hfact: f64,
    k: Sym3,
}

fn setup(case: &Case) -> Result<Setup, String> {
    let op: OperatorName = text(case, "operator")?.parse()?;
    let kernel: KernelName = text(case, "kernel")?.parse()?;
    let lattice: Lattice = text(case, "lattice")?.parse()?;
    let hfact = number(case, "hfact")?;
    let dim = lattice.dim();
    let k = match case.params.get("angle_deg") {
        Some(_) => {
            let th = number(case, "angle_deg")?.to_radians();
            field_aligned(1.0, 0.0, [th.cos(), th.sin(), 0.0], dim)
        }
        None => isotropic_tensor(1.0, dim),
    };
    Ok(Setup {
        op,
        kernel,
        lattice,
        hfact,
        k,
    })
}

fn sine_accuracy(case: &Case) -> Result<BTreeMap<String, f64>, String> {
    let s = setup(case)?;
    let st = lattice_state(s.kernel, s.lattice, 1.0, s.hfact);
    let mut pts = Vec::new();
    for n in [64.0, 128.0, 256.0, 512.0, 1024.0, 2048.0, 4096.0] {
        let k = [2.0 * PI / n, 0.0, 0.0];
        let exact = -quad(&s.k, k) / st.rho;
        let lambda = sine_rate(s.op, s.kernel, s.lattice, 1.0, &st, &s.k, k);
        pts.push((lambda / exact - 1.0, k[0] * st.h));
    }
    let (floor, c) = fit(&pts);
    let n = pts.len();
    let order = ((pts[n - 2].0 - floor) / (pts[n - 1].0 - floor))
        .abs()
        .log2();
    let mut m = BTreeMap::new();
    m.insert("floor".into(), floor);
    m.insert("c".into(), c);
    m.insert("order".into(), order);
    m.insert("floor_minus_omega".into(), floor - (st.omega - 1.0));
    m.insert("neighbours".into(), st.neighbours as f64);
    Ok(m)
}

/// Least squares of e = floor + c x + d x², x = (kh)²; returns (floor, c).
fn fit(points: &[(f64, f64)]) -> (f64, f64) {
    let mut a = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for &(e, kh) in points {
        let x = kh * kh;
        let b = [1.0, x, x * x];
        for i in 0..3 {
            r[i] += b[i] * e;
            for j in 0..3 {
                a[i][j] += b[i] * b[j];
            }
        }
    }
    for p in 0..3 {
        for q in p + 1..3 {
            let f = a[q][p] / a[p][p];
            for c in p..3 {
                a[q][c] -= f * a[p][c];
            }
            r[q] -= f * r[p];
        }
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        let s: f64 = (i + 1..3).map(|j| a[i][j] * x[j]).sum();
        x[i] = (r[i] - s) / a[i][i];
    }
    (x[0], x[1])
}

fn spectrum(case: &Case) -> Result<BTreeMap<String, f64>, String> {
    let s = setup(case)?;
    let n = number(case, "n")? as i64;
    let st = lattice_state(s.kernel, s.lattice, 1.0, s.hfact);
    let dim = s.lattice.dim();
    // The reciprocal grid of a periodic box of n spacings a side (fcc: n conventional cells
    // of 2 spacings, whose reciprocal cell is covered by k ∈ [0, 2π/1)^3 on a finer grid).
    let period = if s.lattice == Lattice::ClosePacked {
        2.0 * n as f64
    } else {
        n as f64
    };
    let ny = match s.lattice {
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
                    k[1] = if s.lattice == Lattice::Hexagonal {
                        2.0 * PI * j as f64 / (ny * 3f64.sqrt())
                    } else {
                        2.0 * PI * j as f64 / period
                    };
                }
                if dim > 2 {
                    k[2] = 2.0 * PI * l as f64 / period;
                }
                let lambda = sine_rate(s.op, s.kernel, s.lattice, 1.0, &st, &s.k, k);
                lo = lo.min(lambda);
                hi = hi.max(lambda);
            }
        }
    }
    let kmax = crate::conductivity::eigenvalues(&s.k)[2];
    let mut m = BTreeMap::new();
    m.insert("lambda_min".into(), lo);
    m.insert("lambda_max".into(), hi);
    m.insert("growth_ratio".into(), hi / lo.abs());
    m.insert(
        "c_dt".into(),
        2.0 / lo.abs() * kmax / (st.rho * st.h * st.h),
    );
    Ok(m)
}
