#![forbid(unsafe_code)]
#![warn(missing_docs)]
//! `sphdiff`: run, check and create SPH diffusion scenes. Parsing and printing only; the work
//! is in the library.

//!
//! One file per verb: `check.rs`, `run.rs`, `verify.rs`, `bench.rs`; this one parses the
//! command line and dispatches.

use clap::{Parser, Subcommand};
use sph_diffusion::scene;
use std::path::PathBuf;
use std::process::ExitCode;

/// Prints to stdout, ignoring a closed pipe (`sphdiff check … | head` must not panic).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `eprintln!` that ignores a closed stderr (`sphdiff run … 2>&1 | head` must not abort a
/// long run with a panic on its next progress line).
macro_rules! err {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

/// As [`out!`] without the newline.
macro_rules! out_raw {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

/// As [`err!`] without the newline.
macro_rules! err_raw {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stderr(), $($t)*);
    }};
}

mod bench;
mod check;
mod run;
mod verify;

/// `--max-wall`: seconds, finite and ≥ 0 (0 stops after the first step; NaN used to mean no
/// limit, and −1 passed for 0).
fn wall_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v >= 0.0 && v.is_finite() => Ok(v),
        Ok(v) => Err(format!(
            "must be a finite number of seconds ≥ 0 (leave the flag out for no limit), got {v}"
        )),
        Err(e) => Err(e.to_string()),
    }
}

/// `--max-steps`: a whole number of steps, at least 1 (0 used to take one step anyway).
fn at_least_one_step(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

#[derive(Parser)]
#[command(
    name = "sphdiff",
    version,
    about = "Isotropic and anisotropic diffusion ρ du/dt = ∇·(K∇T) with SPH",
    long_about = "Isotropic and anisotropic diffusion ρ du/dt = ∇·(K∇T) with smoothed particle \
                  hydrodynamics (Biriukov & Price 2019).\n\n\
                  A scene (TOML) names a problem preset, particles, kernel, operator, conductivity, \
                  stepper and output; `sphdiff new PROBLEM` prints one with its stepper's defaults written out and the other steppers' keys as comments.\n\n\
                  Environment: SPHDIFF_SIMD = avx512 | avx2 | portable forces a lower SIMD version of \
                  the fast paths than the CPU's best (the same numbers, bit for bit; for testing and \
                  timing).\n\n\
                  Exit status: 0 success, 1 the run failed (NaN, a field that blew up, solver, I/O) or --max-steps/--max-wall stopped it (resumable with --resume), 2 bad input (scene, flags), 130 an interrupt (SIGINT, SIGTERM) stopped it after its step, with a checkpoint of that step."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene: writes VTK snapshots (.vtu + .pvd) and summary.json to the output directory.
    Run {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Output directory (default: the scene's [output] dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Overwrite an existing, non-empty output directory.
        #[arg(long)]
        force: bool,
        /// Stop with an error after this many steps (at least 1; a resumed run counts the
        /// steps its checkpoint had taken), writing a checkpoint of the last one.
        #[arg(long, value_parser = at_least_one_step)]
        max_steps: Option<usize>,
        /// Stop with an error after this many wall-clock seconds (≥ 0; 0 stops after the
        /// first step), writing a checkpoint of the last step: under a batch queue's limit,
        /// --resume then loses nothing.
        #[arg(long, value_parser = wall_seconds)]
        max_wall: Option<f64>,
        /// Continue an interrupted run from its last checkpoint in DIR (its output directory:
        /// written with every snapshot and where --max-steps, --max-wall or an interrupt
        /// stopped it); the result equals an uninterrupted run bit for bit. A finished run is
        /// left as it is, unless the scene's time.t_end is now later: it goes on from its end
        /// (time.t_end and output.every are the keys that may change on resume).
        #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "force"])]
        resume: Option<PathBuf>,
        /// Memory the run may use (8G, 512M, 1.5e9: k, M, G, T are powers of 1024, as in
        /// GiB; sizes are printed in decimal units, 1 MB = 10⁶ bytes; default: MemAvailable).
        /// A scene
        /// estimated above it is refused (exit 2) before anything is allocated or written.
        #[arg(long, value_name = "SIZE", value_parser = memory_size)]
        memory: Option<f64>,
    },
    /// Validate a scene and print what would be computed (particles, neighbours, fields,
    /// stable step, steps, snapshots, memory and output estimates) without running it. The
    /// estimates come first, from counts alone: a scene that cannot fit is refused (exit 2)
    /// before anything is allocated.
    Check {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Memory a run may use (8G, 512M, 1.5e9: k, M, G, T are powers of 1024, as in GiB;
        /// sizes are printed in decimal units, 1 MB = 10⁶ bytes; default: MemAvailable).
        #[arg(long, value_name = "SIZE", value_parser = memory_size)]
        memory: Option<f64>,
    },
    /// Run the verification suite (cases and gates in verification/cases/*.toml): writes
    /// report.md, results.json and figures/*.svg, exits 1 on any unexpected result (a gate failing, or an
    /// expected failure passing, or a case that cannot run, a gate on a metric it does not
    /// produce included) and 2 on bad input (a case file or gate that cannot be read or
    /// can never be met, an unknown --case).
    Verify {
        /// Only the cases marked quick (what CI runs).
        #[arg(long, conflicts_with = "full")]
        quick: bool,
        /// Every case, and the report replaces the committed one (neither flag: every case
        /// too, the report in out/verify).
        #[arg(long)]
        full: bool,
        /// Only the named case (repeat the flag for several: --case a --case b; a comma-separated
        /// list a,b works too).
        #[arg(long, value_delimiter = ',')]
        case: Vec<String>,
        /// Where the cases are (default: verification/cases). A case's `params.scene` is
        /// relative to the repository, taken as this directory's grandparent.
        #[arg(long, default_value = "verification/cases")]
        cases: PathBuf,
        /// Where report.md and results.json go (default: for --full the cases directory's
        /// parent, verification/; out/verify otherwise). The directory is locked while the
        /// suite runs: a second verify or run into it is refused (exit 2). Nothing is written
        /// until every case has run, so an interrupt (exit 130) leaves no partial report.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the results as JUnit XML to FILE, for CI test reporters (GitLab,
        /// Jenkins, GitHub): a test case per gate, failures with the metric, value,
        /// threshold and reason, expected failures as skipped.
        #[arg(long, value_name = "FILE")]
        junit: Option<PathBuf>,
    },
    /// Time every stage (kernel, neighbours, density, rate, assembly, implicit, step,
    /// monotone, cached) on a lattice, the fast path against the reference in the same run;
    /// prints the machine's STREAM triad bandwidth and a markdown table with particles/s,
    /// pairs/s, a GFLOP/s estimate, the streaming stages' GB/s as a fraction of the triad,
    /// bytes per particle and, for two or more sizes, the scaling exponent of each stage.
    #[command(
        long_about = "Time every stage of a run on a jittered lattice (M4, h_fact 1.2, K = I by default): \
                      kernel batches, neighbour list, density/h, each operator's rate and matrix, \
                      Cholesky factor and solve, a whole explicit RK2 step, the monotone limiter, and \
                      the cached operator (stored pair data, `[operator] cache`) against the on-the-fly \
                      fast rate, which it shows in the reference column. Each figure is the \
                      median of --runs repetitions; the reference path is timed in the same process \
                      so the fast/reference ratio is not skewed by a busy machine. A STREAM triad \
                      and a multiply–add loop measured in the same run give the machine's memory \
                      bandwidth and floating-point peak that the table's fractions are of.\n\n\
                      Columns: pairs are directed neighbour pairs (self excluded); fast s and \
                      reference s are medians in seconds; particles/s and pairs/s are N and pairs over \
                      fast s; GFLOP/s (est., of peak) counts the +, −, ×, ÷ and √ per pair that the \
                      code issues (Brookshaw 52, Español–Revenga 81, direct 101, 2FD 96 on the fly; \
                      3, or 6ν + 1 for 2FD, over the cache) against the measured peak of separate \
                      multiplies and adds; GB/s (of triad) counts the bytes streamed per pair (the \
                      u32 neighbour list on the fly, 4 B, 8 B an RK2 step; the stored pair numbers \
                      and index over the cache, 12 B, or 2 (8ν + 4) B for 2FD), not the gathered \
                      neighbour fields, which mostly hit the caches; fast/reference is the same-run \
                      ratio. The memory table counts an explicit RK2 run's data structures with and \
                      without the cached operator.\n\n\
                      Example: sphdiff bench --dim 3 --n 1e4,1e5 --stage rate,step"
    )]
    Bench {
        /// 1 (line), 2 (square) or 3 (cubic lattice).
        #[arg(long, default_value_t = 3)]
        dim: usize,
        /// Particle counts, comma-separated (1e3,1e4,...); each is rounded to a whole lattice
        /// side N^(1/dim).
        #[arg(long, value_delimiter = ',', default_value = "1e5")]
        n: Vec<String>,
        /// Kernel: m4, m5, m6, wendland_c2, wendland_c4, wendland_c6, gaussian.
        #[arg(long, default_value = "m4")]
        kernel: String,
        /// h_fact.
        #[arg(long, default_value_t = 1.2)]
        hfact: f64,
        /// Lattice jitter as a fraction of the spacing.
        #[arg(long, default_value_t = 0.05)]
        jitter: f64,
        /// Repetitions per measurement; the median is reported.
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Operators, comma-separated, or `all`.
        #[arg(long, value_delimiter = ',', default_value = "all")]
        operator: Vec<String>,
        /// Stages, comma-separated, or `all`.
        #[arg(long, value_delimiter = ',', default_value = "all")]
        stage: Vec<String>,
        /// Skip the reference path (serial, and slow at large N).
        #[arg(long)]
        no_reference: bool,
        /// Worker threads for the fast path (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Write the assembled operator of a scene's initial state as Matrix Market files
    /// (L.mtx, capacity.mtx, T0.mtx, positions.mtx) with a README of the convention,
    /// C dT/dt = L T, C = diag(m c_v), for SciPy, PETSc or one's own solver.
    Matrix {
        /// The scene file (TOML).
        scene: PathBuf,
        /// The directory to write into (created; the four files and README.md in it are
        /// replaced, nothing else is touched).
        #[arg(long)]
        out: PathBuf,
        /// Memory the assembly may use (8G, 512M, 1.5e9: k, M, G, T are powers of 1024, as in
        /// GiB; sizes are printed in decimal units; default: MemAvailable). A scene
        /// whose L is estimated above it, or whose files would not fit the disk, is refused
        /// (exit 2) before anything is allocated or written.
        #[arg(long, value_name = "SIZE", value_parser = memory_size)]
        memory: Option<f64>,
    },
    /// Print a commented scene for a preset: sine, slab, gaussian_pulse, ring, loops, barenblatt,
    /// custom, radiation_diffusion, radiation_front, dust_diffusion.
    New {
        /// The preset: sine, slab, gaussian_pulse, ring, loops, barenblatt, custom,
        /// radiation_diffusion, radiation_front or dust_diffusion.
        problem: String,
        /// Dimension (default: 2).
        #[arg(long, default_value_t = 2)]
        dim: usize,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Only where something is computed: writing a template needs no SIMD version.
    let computes = !matches!(cli.command, Command::New { .. });
    if let (true, Err(e)) = (computes, sph_diffusion::simd::from_env()) {
        err!("error: {e}");
        return ExitCode::from(2);
    }
    match cli.command {
        Command::New { problem, dim } => match scene::template::template(&problem, dim) {
            Ok(t) => {
                out_raw!("{t}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                err!("error: {e}");
                ExitCode::from(2)
            }
        },
        Command::Check { scene, memory } => check::check(&scene, memory),
        Command::Matrix { scene, out, memory } => matrix(&scene, &out, memory),
        Command::Bench {
            dim,
            n,
            kernel,
            hfact,
            jitter,
            runs,
            operator,
            stage,
            no_reference,
            threads,
        } => {
            let parsed = bench::bench_options(
                dim,
                &n,
                &kernel,
                hfact,
                jitter,
                runs,
                &operator,
                &stage,
                !no_reference,
            );
            match parsed {
                Ok(opts) => {
                    if let Err(code) = set_threads(threads) {
                        return code;
                    }
                    bench::bench(&opts)
                }
                Err(e) => {
                    err!("error: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Verify {
            quick,
            full,
            case,
            cases,
            out,
            junit,
        } => verify::verify(quick, full, &case, &cases, out, junit),
        Command::Run {
            scene,
            out,
            threads,
            force,
            max_steps,
            max_wall,
            resume,
            memory,
        } => {
            if let Err(code) = set_threads(threads) {
                return code;
            }
            run::run_scene(
                &scene,
                out.or(resume.clone()),
                force,
                max_steps,
                max_wall,
                resume.is_some(),
                memory,
            )
        }
    }
}

/// `sphdiff matrix`: exit 2 for a scene without a matrix, 1 for a failure writing it.
fn matrix(path: &std::path::Path, out: &std::path::Path, memory: Option<f64>) -> ExitCode {
    let sc = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    if let Err(e) = sph_diffusion::plan::admit_matrix(&sc, out, memory) {
        err!("error: {e}");
        return ExitCode::from(2);
    }
    match sph_diffusion::run::export_matrix(&sc, out) {
        Ok(m) => {
            out!(
                "{}: L is {} x {} with {} entries; wrote {}",
                sc.name,
                m.n,
                m.n,
                m.nnz,
                m.files
                    .iter()
                    .map(|f| f.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            ExitCode::SUCCESS
        }
        Err(e @ sph_diffusion::Error::Scene(_)) => {
            err!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            err!("error: {e}");
            ExitCode::from(1)
        }
    }
}

/// The global rayon pool with `threads` workers (None: one per core, or rayon's
/// `RAYON_NUM_THREADS`); 0 is bad input, and so is either asking for more than 16 a core.
fn set_threads(threads: Option<usize>) -> Result<(), ExitCode> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let cores_word = if cores == 1 { "core" } else { "cores" };
    // More workers than cores give the same numbers, only slower (measured: 1000 threads on
    // 2 cores made a 0.17 s run take 6.6 s); a hundred thousand ran for minutes where one
    // took 0.2 s: refused, not warned about.
    let too_many = |n: usize, given: &str| {
        err!("error: {given} {n} is more than 16× the {cores} {cores_word} available: the results are the same for any count, and each worker beyond the cores only adds scheduling (1000 made a 0.2 s run take 11 s)");
        ExitCode::from(2)
    };
    let Some(n) = threads else {
        // rayon reads it when the pool starts (0 or an unreadable value: one per core).
        let env = std::env::var("RAYON_NUM_THREADS").ok();
        match env.and_then(|v| v.trim().parse::<usize>().ok()) {
            Some(n) if n > 16 * cores => return Err(too_many(n, "RAYON_NUM_THREADS =")),
            _ => return Ok(()),
        }
    };
    if n == 0 {
        err!("error: --threads must be at least 1");
        return Err(ExitCode::from(2));
    }
    if n > 16 * cores {
        return Err(too_many(n, "--threads"));
    }
    if n > cores {
        err!("warning: --threads {n} is more than the {cores} cores available: the results are the same, the run slower");
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
        .expect("the global pool is built once, before any parallel work");
    Ok(())
}

fn memory_size(s: &str) -> Result<f64, String> {
    sph_diffusion::plan::parse_bytes(s)
}

/// Loads a scene, printing its error (exit 2: bad input).
pub(crate) fn load(path: &std::path::Path) -> Result<scene::Scene, ExitCode> {
    scene::load(path).map_err(|e| {
        err!("error: {e}");
        ExitCode::from(2)
    })
}
