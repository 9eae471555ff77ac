//! `sphdiff bench`: what every stage of a run costs on this machine, fast path against the
//! reference path measured in the same process, so that a user can weigh speed against the
//! accuracy figures of `sphdiff verify`.
//!
//! Each stage is timed `runs` times and the median is reported (the machine may be shared:
//! medians and ratios, never single timings). Throughput is given per particle and per pair
//! (directed neighbour pairs, self excluded); the GFLOP/s figure uses the floating-point
//! operations counted per pair in [`flops_per_pair`] (+, −, ×, ÷ and √ one each; selects and
//! comparisons none), so it is an estimate of useful work, not a hardware counter.

use crate::assemble::{capacity, operator_matrix};
use crate::conductivity::Conductivity;
use crate::density::{solve_density, DensityOptions};
use crate::error::{Error, Result};
use crate::kernel::batch::{eval_fast, eval_reference, ShapeValues};
use crate::kernel::{with_kernel, KernelName};
use crate::neighbours::{brute_force, cell_list, distance2, Criterion};
use crate::operator::{limited_rate, rate, Context, OperatorName, Rates};
use crate::particles::{Lattice, LatticeSpec, ParticleSet};
use crate::setup::{prepare, Prepared};
use crate::step::explicit::{step, Integrator, Workspace};
use crate::step::Diffusion;
use crate::CodePath;
use std::time::Instant;

/// The stages `sphdiff bench` can time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// f, f′, f″ over every pair's q (one thread, batch forms).
    Kernel,
    /// Neighbour list build (cell list; the O(N²) oracle as reference while N ≤ 20 000).
    Neighbours,
    /// Density and smoothing length (Newton–bisection to 1e-12, with its neighbour search).
    Density,
    /// Each operator's rate du/dt.
    Rate,
    /// Each operator's sparse matrix L.
    Assembly,
    /// Cholesky factorisation of C − dt L and one solve (Brookshaw and 2FD).
    Implicit,
    /// A whole explicit RK2 step (two rate evaluations and the updates).
    Step,
    /// 2FD with `monotone = true` against 2FD, on a step in T with κ_⊥ = 0 (where the
    /// limiter acts): its rate on both paths and a whole RK2 step at the stable dt, with the
    /// ratio to the unlimited step timed in the same run.
    Monotone,
}

impl Stage {
    /// Every stage, in pipeline order.
    pub const ALL: [Stage; 8] = [
        Stage::Kernel,
        Stage::Neighbours,
        Stage::Density,
        Stage::Rate,
        Stage::Assembly,
        Stage::Implicit,
        Stage::Step,
        Stage::Monotone,
    ];

    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::Kernel => "kernel",
            Stage::Neighbours => "neighbours",
            Stage::Density => "density",
            Stage::Rate => "rate",
            Stage::Assembly => "assembly",
            Stage::Implicit => "implicit",
            Stage::Step => "step",
            Stage::Monotone => "monotone",
        }
    }
}

impl std::str::FromStr for Stage {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Stage::ALL
            .into_iter()
            .find(|x| x.as_str() == s)
            .ok_or_else(|| {
                format!("unknown stage `{s}`; expected kernel, neighbours, density, rate, assembly, implicit or step")
            })
    }
}

/// What to time.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// 1, 2 or 3 (line, square, cubic lattice).
    pub dim: usize,
    /// Particle counts to time (lattice side = round(N^(1/ν))).
    pub sizes: Vec<usize>,
    /// Kernel.
    pub kernel: KernelName,
    /// h_fact.
    pub hfact: f64,
    /// Lattice jitter (fraction of the spacing): a little keeps the lists realistic.
    pub jitter: f64,
    /// Timed repetitions per measurement (median reported).
    pub runs: usize,
    /// Operators for the rate, assembly, implicit and step stages.
    pub operators: Vec<OperatorName>,
    /// Stages to time.
    pub stages: Vec<Stage>,
    /// Time the reference path too (it is serial and slow at large N).
    pub reference: bool,
}

/// One measured row.
#[derive(Clone, Debug)]
pub struct Row {
    /// Stage.
    pub stage: Stage,
    /// Operator (or kernel, or solver step) the row is about.
    pub what: String,
    /// Particles.
    pub n: usize,
    /// Directed neighbour pairs.
    pub pairs: usize,
    /// Median seconds, fast path.
    pub fast: f64,
    /// Median seconds, reference path (when timed).
    pub reference: Option<f64>,
    /// Counted floating-point operations per pair of the stage (when known).
    pub flops_per_pair: Option<f64>,
}

/// Largest Cholesky factor the implicit stage times (2.4 GB of values).
const MAX_FACTOR_ENTRIES: usize = 300_000_000;

/// Floating-point operations per directed pair of each operator's fast path, counted from
/// the code (M4): pair geometry 19 (3 differences, 6 for the minimum image, 5 for r², √, 1/r,
/// 3 for r̂), one F = ∂W/∂r 9. Brookshaw: geometry + 2F + mean 4 + coefficient 8 + update 3
/// = 52; Español–Revenga: geometry + 2F + K̄ 12 + bracket 22 + coefficient 7 + update 3 = 81;
/// direct: geometry + F + W″ 7 + the seven sums 66 = 101; 2FD: gradient pass 37 plus
/// divergence pass 59 = 96.
pub fn flops_per_pair(op: OperatorName) -> f64 {
    match op {
        OperatorName::Brookshaw => 52.0,
        OperatorName::EspanolRevenga => 81.0,
        OperatorName::DirectSecondDerivative => 101.0,
        OperatorName::TwoFirstDerivatives => 96.0,
    }
}

/// Bytes held per particle by an explicit RK2 run with `op` (particle arrays, neighbour
/// list, conductivity, field, rate outputs and scratch, stepper workspace), counted from the
/// data structures; `neighbours` is the mean list length.
pub fn bytes_per_particle(op: OperatorName, neighbours: f64) -> f64 {
    let set = 3.0 * 8.0 + 4.0 * 8.0 + 4.0; // positions, m ρ h Ω, id
    let list = 8.0 + 4.0 * neighbours; // offset + u32 indices
    let conductivity = 48.0
        + if op == OperatorName::Brookshaw {
            8.0
        } else {
            0.0
        };
    let field = 8.0; // T
    let rates =
        8.0 + if op == OperatorName::TwoFirstDerivatives {
            48.0 // G and Q
        } else {
            0.0
        } + 16.0; // kernel tables
    let workspace = 16.0; // RK2: k1 and the stage
    set + list + conductivity + field + rates + workspace
}

/// Peak resident memory of this process so far (Linux `VmHWM`), in bytes.
pub fn peak_rss() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(runs: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut v = Vec::with_capacity(runs);
    for _ in 0..runs.max(1) {
        let s = Instant::now();
        f()?;
        v.push(s.elapsed().as_secs_f64());
    }
    Ok(median(v))
}

fn spec(dim: usize, n: usize, jitter: f64) -> Result<LatticeSpec> {
    let lattice = match dim {
        1 => Lattice::Line,
        2 => Lattice::Square,
        3 => Lattice::Cubic,
        _ => {
            return Err(Error::Parameter(format!(
                "bench: dim must be 1, 2 or 3, got {dim}"
            )))
        }
    };
    let side = (n as f64).powf(1.0 / dim as f64).round().max(2.0) as usize;
    Ok(LatticeSpec {
        lattice,
        n: side,
        lo: [0.0; 3],
        hi: [1.0; 3],
        jitter,
        seed: 1,
        rho0: 1.0,
    })
}

/// Times every requested stage at every size; `progress` is told what is running.
pub fn run(opts: &BenchOptions, progress: &mut dyn FnMut(&str)) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for &n in &opts.sizes {
        progress(&format!("preparing {n} particles"));
        let spec = spec(opts.dim, n, opts.jitter)?;
        let p = prepare(&spec, opts.kernel, opts.hfact, CodePath::Fast)?;
        for &stage in &opts.stages {
            progress(&format!("{} at N = {}", stage.as_str(), p.set.len()));
            stage_rows(opts, stage, &spec, &p, &mut rows)?;
        }
    }
    Ok(rows)
}

fn stage_rows(
    opts: &BenchOptions,
    stage: Stage,
    spec: &LatticeSpec,
    p: &Prepared,
    rows: &mut Vec<Row>,
) -> Result<()> {
    let n = p.set.len();
    let pairs = p.neighbours.pairs();
    let row = |what: String, fast: f64, reference: Option<f64>, flops: Option<f64>| Row {
        stage,
        what,
        n,
        pairs,
        fast,
        reference,
        flops_per_pair: flops,
    };
    let dim = p.set.dim();
    let k = Conductivity::isotropic(n, dim, 1.0)?;
    let ctx = Context::new(&p.set, &p.neighbours, opts.kernel, &k);
    let t: Vec<f64> = (0..n)
        .map(|a| (std::f64::consts::TAU * p.set.pos[0][a]).sin())
        .collect();
    match stage {
        Stage::Kernel => {
            // The q of every pair, as the operators see them.
            let q: Vec<f64> = (0..n)
                .flat_map(|a| {
                    let set = &p.set;
                    p.neighbours
                        .of(a)
                        .iter()
                        .map(move |&b| distance2(set, a, b as usize).sqrt() / set.h[a])
                })
                .collect();
            let mut out = ShapeValues::zeros(q.len());
            let (fast, reference) = with_kernel!(opts.kernel, K => (
                time(opts.runs, || { eval_fast::<K>(std::hint::black_box(&q), &mut out); Ok(()) })?,
                if opts.reference {
                    Some(time(opts.runs, || { eval_reference::<K>(std::hint::black_box(&q), &mut out); Ok(()) })?)
                } else { None },
            ));
            rows.push(row(
                format!("{} f, f′, f″ (1 thread)", opts.kernel),
                fast,
                reference,
                None,
            ));
        }
        Stage::Neighbours => {
            let c = Criterion::Symmetric {
                kernel_radius: opts.kernel.radius(),
            };
            let fast = time(opts.runs, || cell_list(&p.set, c).map(|_| ()))?;
            let reference = if opts.reference && n <= 20_000 {
                Some(time(opts.runs.min(3), || {
                    brute_force(&p.set, c).map(|_| ())
                })?)
            } else {
                None
            };
            rows.push(row(
                "cell list (reference: all pairs)".into(),
                fast,
                reference,
                None,
            ));
        }
        Stage::Density => {
            let (fresh, _) = spec.build()?;
            let mut order: ParticleSet = fresh;
            order.sort_by_cell(opts.kernel.radius() * p.set.h[0]);
            let solve = |path: CodePath| {
                let mut s = order.clone();
                solve_density(&mut s, opts.kernel, &DensityOptions::new(opts.hfact), path)
                    .map(|_| ())
            };
            let fast = time(opts.runs, || solve(CodePath::Fast))?;
            let reference = if opts.reference {
                Some(time(opts.runs.min(3), || solve(CodePath::Reference))?)
            } else {
                None
            };
            rows.push(row(
                "ρ, h, Ω and the final list".into(),
                fast,
                reference,
                None,
            ));
        }
        Stage::Rate => {
            for &op in &opts.operators {
                let mut out = Rates::new(n);
                let fast = time(opts.runs, || rate(op, CodePath::Fast, &ctx, &t, &mut out))?;
                let reference = if opts.reference {
                    Some(time(opts.runs, || {
                        rate(op, CodePath::Reference, &ctx, &t, &mut out)
                    })?)
                } else {
                    None
                };
                rows.push(row(
                    op.to_string(),
                    fast,
                    reference,
                    Some(flops_per_pair(op)),
                ));
            }
        }
        Stage::Assembly => {
            for &op in &opts.operators {
                let fast = time(opts.runs, || {
                    operator_matrix(op, CodePath::Fast, &ctx).map(|_| ())
                })?;
                let reference = if opts.reference {
                    Some(time(opts.runs.min(3), || {
                        operator_matrix(op, CodePath::Reference, &ctx).map(|_| ())
                    })?)
                } else {
                    None
                };
                rows.push(row(op.to_string(), fast, reference, None));
            }
        }
        Stage::Implicit => {
            for &op in &opts.operators {
                if !op.properties().negative_semidefinite {
                    continue; // Cholesky needs C − dt L SPD: Brookshaw and 2FD
                }
                let l = operator_matrix(op, CodePath::Fast, &ctx)?.l;
                let cap = capacity(&ctx);
                // dt = 100 × a forward-Euler limit estimated from the diagonal (Gershgorin).
                let diag = l.diagonal();
                let rho = diag
                    .iter()
                    .zip(&cap)
                    .map(|(d, c)| 2.0 * d.abs() / c)
                    .fold(0.0, f64::max);
                let a = l
                    .diagonal_plus_scaled(&cap, -100.0 * 2.0 / rho)
                    .map_err(Error::Solve)?;
                let predicted = sph_sparse::Cholesky::analyse(&a)
                    .map_err(Error::Solve)?
                    .factor_nnz();
                if predicted > MAX_FACTOR_ENTRIES {
                    // 3D fill grows ~N^(4/3) and its cost ~N^2: say so instead of timing it.
                    rows.push(row(
                        format!("{op} Cholesky factor (skipped: {predicted} entries predicted)"),
                        f64::NAN,
                        None,
                        None,
                    ));
                    continue;
                }
                let mut factor = None;
                let tf = time(opts.runs.min(3), || {
                    factor = Some(sph_sparse::Cholesky::factor(&a).map_err(Error::Solve)?);
                    Ok(())
                })?;
                let factor = factor.expect("timed at least once");
                let ts = time(opts.runs, || {
                    std::hint::black_box(factor.solve(&t));
                    Ok(())
                })?;
                rows.push(row(
                    format!("{op} Cholesky factor ({} entries)", factor.factor_nnz()),
                    tf,
                    None,
                    None,
                ));
                rows.push(row(format!("{op} solve with the factor"), ts, None, None));
            }
        }
        Stage::Step => {
            for &op in &opts.operators {
                let mut sys = Diffusion::fixed(
                    op,
                    CodePath::Fast,
                    &p.set,
                    &p.neighbours,
                    opts.kernel,
                    k.clone(),
                );
                let mut ws = Workspace::new(n);
                let mut tt = t.clone();
                let fast = time(opts.runs, || {
                    step(&mut sys, Integrator::Rk2, &mut tt, 1e-9, &mut ws)
                })?;
                rows.push(row(
                    format!("{op} RK2 step"),
                    fast,
                    None,
                    Some(2.0 * flops_per_pair(op)),
                ));
            }
        }
        Stage::Monotone => monotone_rows(opts, p, &row, rows)?,
    }
    Ok(())
}

/// The monotone stage: a step T = 10 + 2 (x > 0) with K = b bᵀ at 30° (κ_⊥ = 0).
fn monotone_rows(
    opts: &BenchOptions,
    p: &Prepared,
    row: &dyn Fn(String, f64, Option<f64>, Option<f64>) -> Row,
    rows: &mut Vec<Row>,
) -> Result<()> {
    let op = OperatorName::TwoFirstDerivatives;
    let (n, dim) = (p.set.len(), p.set.dim());
    let th = 30f64.to_radians();
    let k = Conductivity::constant_tensor(
        n,
        crate::conductivity::field_aligned(1.0, 0.0, [th.cos(), th.sin(), 0.0], dim),
    )?;
    let ctx = Context::new(&p.set, &p.neighbours, opts.kernel, &k);
    let t: Vec<f64> = (0..n)
        .map(|a| 10.0 + 2.0 * ((p.set.pos[0][a] > 0.0) as u8 as f64))
        .collect();
    let mut sys = Diffusion::fixed(
        op,
        CodePath::Fast,
        &p.set,
        &p.neighbours,
        opts.kernel,
        k.clone(),
    );
    let spectrum = crate::step::timestep::estimate(&mut sys, &t, 40)?;
    let dt = 0.9 * 2.0 / spectrum.radius;
    let mut out = Rates::new(n);
    let fast = time(opts.runs, || {
        limited_rate(
            op,
            CodePath::Fast,
            &ctx,
            &t,
            dt,
            sys.limiter_passes,
            &mut out,
        )
        .map(|_| ())
    })?;
    let reference = if opts.reference {
        Some(time(opts.runs, || {
            limited_rate(
                op,
                CodePath::Reference,
                &ctx,
                &t,
                dt,
                sys.limiter_passes,
                &mut out,
            )
            .map(|_| ())
        })?)
    } else {
        None
    };
    let unlimited = time(opts.runs, || rate(op, CodePath::Fast, &ctx, &t, &mut out))?;
    rows.push(row(
        format!("{op} rate, monotone ({:.2}× unlimited)", fast / unlimited),
        fast,
        reference,
        None,
    ));
    let mut ws = Workspace::new(n);
    let mut step_time = |monotone: bool| {
        sys.monotone = monotone;
        let mut tt = t.clone();
        time(opts.runs, || {
            tt.copy_from_slice(&t);
            step(&mut sys, Integrator::Rk2, &mut tt, dt, &mut ws)
        })
    };
    let plain = step_time(false)?;
    let limited = step_time(true)?;
    rows.push(row(
        format!(
            "{op} RK2 step, monotone ({:.2}× unlimited)",
            limited / plain
        ),
        limited,
        None,
        None,
    ));
    Ok(())
}

/// Least-squares slope of log t against log N per (stage, what) over the sizes timed.
pub fn scaling_exponents(rows: &[Row]) -> Vec<(Stage, String, f64)> {
    let mut keys: Vec<(Stage, String)> = Vec::new();
    for r in rows {
        let key = (
            r.stage,
            r.what.split(" (").next().unwrap_or(&r.what).to_string(),
        );
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    keys.into_iter()
        .filter_map(|(stage, what)| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.stage == stage && r.what.split(" (").next() == Some(what.as_str()))
                .filter(|r| r.fast.is_finite())
                .map(|r| ((r.n as f64).ln(), r.fast.ln()))
                .collect();
            (pts.len() >= 2).then(|| {
                let m = pts.len() as f64;
                let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
                let (mx, my) = (sx / m, sy / m);
                let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
                let den: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
                (stage, what, num / den)
            })
        })
        .collect()
}

/// The rows as a markdown table.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| stage | what | N | pairs | fast s | particles/s | pairs/s | GFLOP/s (est.) | reference s | fast/reference |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        if r.fast.is_nan() {
            s += &format!(
                "| {} | {} | {} | {} | – | | | | | |\n",
                r.stage.as_str(),
                r.what,
                r.n,
                r.pairs
            );
            continue;
        }
        let gflops = r.flops_per_pair.map_or(String::new(), |f| {
            format!("{:.1}", f * r.pairs as f64 / r.fast / 1e9)
        });
        let (reference, ratio) = match r.reference {
            Some(t) => (format!("{t:.4}"), format!("{:.2}", t / r.fast)),
            None => (String::new(), String::new()),
        };
        s += &format!(
            "| {} | {} | {} | {} | {:.4} | {:.3e} | {:.3e} | {gflops} | {reference} | {ratio} |\n",
            r.stage.as_str(),
            r.what,
            r.n,
            r.pairs,
            r.fast,
            r.n as f64 / r.fast,
            r.pairs as f64 / r.fast,
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(n: usize, fast: f64) -> Row {
        Row {
            stage: Stage::Rate,
            what: "x (detail)".into(),
            n,
            pairs: 10 * n,
            fast,
            reference: Some(3.0 * fast),
            flops_per_pair: Some(50.0),
        }
    }

    #[test]
    fn scaling_exponent_is_the_log_log_slope() {
        // t = 2e-7 N^1.5 exactly: the fitted slope is 1.5 to round-off of the logs.
        let rows: Vec<Row> = [1e3, 1e4, 1e5]
            .iter()
            .map(|&n| row(n as usize, 2e-7 * f64::powf(n, 1.5)))
            .collect();
        let e = scaling_exponents(&rows);
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].1, "x");
        assert!((e[0].2 - 1.5).abs() < 1e-12, "{}", e[0].2);
    }

    #[test]
    fn table_reports_throughput_and_ratio() {
        let t = table(&[row(1000, 0.001)]);
        // 1000 particles in 1 ms; 1e4 pairs × 50 flops in 1 ms = 0.5 GFLOP/s; ratio 3.
        assert!(t.contains("| 1.000e6 | 1.000e7 | 0.5 |"), "{t}");
        assert!(t.contains("| 3.00 |"), "{t}");
    }

    #[test]
    fn counted_bytes_fit_the_issue_budget() {
        // 2FD in 3D (≈ 58 neighbours): the counted footprint, and the budget of 20 GiB for a
        // 3D 2FD run of 1e7 particles.
        let b = bytes_per_particle(OperatorName::TwoFirstDerivatives, 58.0);
        assert!(b > 300.0 && b < 600.0, "{b}");
        assert!(1e7 * b < 20.0 * 1024f64.powi(3));
    }
}
