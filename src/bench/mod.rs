//! `sphdiff bench`: what every stage of a run costs on this machine, fast path against the
//! reference path measured in the same process, so that a user can weigh speed against the
//! accuracy figures of `sphdiff verify`.
//!
//! Each stage is timed `runs` times and the median is reported (the machine may be shared:
//! medians and ratios, never single timings). Throughput is given per particle and per pair
//! (directed neighbour pairs, self excluded); the GFLOP/s figure uses the floating-point
//! operations counted per pair in [`flops_per_pair`] (+, −, ×, ÷ and √ one each; selects and
//! comparisons none), so it is an estimate of useful work, not a hardware counter.

use crate::error::{Error, Result};
use crate::kernel::KernelName;
use crate::operator::OperatorName;
use crate::particles::{Lattice, LatticeSpec};
use crate::setup::prepare;
use crate::CodePath;
use std::time::Instant;

mod stages;
mod table;

use stages::stage_rows;
pub use table::{scaling_exponents, table};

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
    /// Each operator's cached rate (stored pair data, `[operator] cache`) against its
    /// on-the-fly fast rate in the same run (in the reference column), and the cache's build.
    Cached,
}

impl Stage {
    /// Every stage, in pipeline order.
    pub const ALL: [Stage; 9] = [
        Stage::Kernel,
        Stage::Neighbours,
        Stage::Density,
        Stage::Rate,
        Stage::Assembly,
        Stage::Implicit,
        Stage::Step,
        Stage::Monotone,
        Stage::Cached,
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
            Stage::Cached => "cached",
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
                format!("unknown stage `{s}`; expected kernel, neighbours, density, rate, assembly, implicit, step, monotone or cached")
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
    /// Bytes streamed from memory per pair (when the stage is a stream over stored data).
    pub bytes_per_pair: Option<f64>,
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

/// Bytes held per particle by an explicit RK2 run with `op`: the plan's count
/// ([`crate::plan::stepping_bytes_per_particle`]), which `check` prints too.
pub fn bytes_per_particle(op: OperatorName, neighbours: f64) -> f64 {
    crate::plan::stepping_bytes_per_particle(op, neighbours)
}

/// The CPU's model name (Linux `/proc/cpuinfo`), printed above every timing table:
/// timings compare only within one run on one machine.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// The machine's memory bandwidth, bytes/s: a STREAM triad a_i = b_i + s c_i over three
/// arrays of 2²³ f64 (200 MB, far beyond any cache), rayon over all threads, counting 24 B
/// per element as STREAM does; the median of `runs` (at least 3). The bench prints it beside
/// its table so that a stream over stored pair data reads as a fraction of what the memory
/// can give, measured in the same run on the same machine.
pub fn triad_bandwidth(runs: usize) -> f64 {
    use rayon::prelude::*;
    const N: usize = 1 << 23;
    let b = vec![1.0f64; N];
    let c = vec![2.0f64; N];
    let mut a = vec![0.0f64; N];
    let s = std::hint::black_box(3.0);
    let seconds = time(runs.max(3), || {
        a.par_chunks_mut(1 << 14)
            .zip(b.par_chunks(1 << 14))
            .zip(c.par_chunks(1 << 14))
            .for_each(|((a, b), c)| {
                for i in 0..a.len() {
                    a[i] = b[i] + s * c[i];
                }
            });
        std::hint::black_box(&a);
        Ok(())
    })
    .expect("the triad cannot fail");
    24.0 * N as f64 / seconds
}

/// The machine's floating-point peak for the arithmetic the fast paths issue, FLOP/s:
/// separate multiplies and adds (they never fuse them, so that every SIMD version gives the
/// same bits, [`crate::simd`]) in 8 independent chains of [`crate::lanes::LANES`] lanes per
/// thread, in the selected SIMD version, rayon over all threads; the median of `runs` (at
/// least 3). The table reads its GFLOP/s as a fraction of it.
pub fn flop_peak(runs: usize) -> f64 {
    use rayon::prelude::*;
    const ROUNDS: usize = 1 << 18;
    let threads = rayon::current_num_threads();
    let seconds = time(runs.max(3), || {
        let s: f64 = (0..threads)
            .into_par_iter()
            .map(|i| mul_add_chains(ROUNDS, std::hint::black_box(1.0 + i as f64 * 1e-9)))
            .sum();
        std::hint::black_box(s);
        Ok(())
    })
    .expect("the peak loop cannot fail");
    (threads * ROUNDS * CHAINS * crate::lanes::LANES * 2) as f64 / seconds
}

/// Independent multiply–add chains [`flop_peak`] keeps in flight: enough to cover the
/// latency of two pipes on current x86-64 cores, and few enough for the compiler to keep them
/// in registers (measured on an AMD EPYC with AVX-512: 8 chains 54 GFLOP/s on 2 threads, 12
/// and 16 below 3, their arrays left in memory).
const CHAINS: usize = 8;

crate::simd::simd_versions! {
    fn mul_add_chains(rounds: usize, seed: f64) -> f64 {
        const L: usize = crate::lanes::LANES;
        let mut acc = [[seed; L]; CHAINS];
        // x ← 0.999 x + 0.001 stays near 1: no overflow, no subnormals.
        let (m, a) = (std::hint::black_box(0.999), std::hint::black_box(0.001));
        for _ in 0..rounds {
            for c in 0..CHAINS {
                for l in 0..L {
                    acc[c][l] = acc[c][l] * m + a;
                }
            }
        }
        let mut sum = 0.0;
        for c in 0..CHAINS {
            for l in 0..L {
                sum += acc[c][l];
            }
        }
        sum
    }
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

/// Particles along a side of the lattice the bench times for about `n` particles in `dim`
/// dimensions (its N is this to the power `dim`).
pub fn lattice_side(dim: usize, n: usize) -> usize {
    (n as f64).powf(1.0 / dim as f64).round().max(2.0) as usize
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
    Ok(LatticeSpec::unit_box(
        lattice,
        lattice_side(dim, n),
        jitter,
        1,
    ))
}

/// Times every requested stage at every size; `progress` is told what is running and
/// `size_done` gets each size's rows as that size ends.
pub fn run(
    opts: &BenchOptions,
    progress: &mut dyn FnMut(&str),
    size_done: &mut dyn FnMut(&[Row]),
) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for &n in &opts.sizes {
        progress(&format!("preparing {n} particles"));
        let spec = spec(opts.dim, n, opts.jitter)?;
        let p = prepare(&spec, opts.kernel, opts.hfact, CodePath::Fast)?;
        let first = rows.len();
        for &stage in &opts.stages {
            progress(&format!("{} at N = {}", stage.as_str(), p.set.len()));
            stage_rows(opts, stage, &spec, &p, &mut rows)?;
        }
        size_done(&rows[first..]);
    }
    Ok(rows)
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
            bytes_per_pair: None,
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
        let t = table(&[row(1000, 0.001)], None, None);
        // 1000 particles in 1 ms; 1e4 pairs × 50 flops in 1 ms = 0.5 GFLOP/s; ratio 3.
        assert!(t.contains("| 1.000e6 | 1.000e7 | 0.5 |"), "{t}");
        assert!(t.contains("| 3.00 |"), "{t}");
        // Against a peak of 2 GFLOP/s: a quarter.
        let t = table(&[row(1000, 0.001)], None, Some(2e9));
        assert!(t.contains("| 0.5 (25%) |"), "{t}");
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
