#![forbid(unsafe_code)]
//! `sphdiff`: run, check and create SPH diffusion scenes. Parsing and printing only; the work
//! is in the library.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sph_diffusion::run::{run, Progress, RunOptions};
use sph_diffusion::scene::{self, presets};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Prints to stdout, ignoring a closed pipe (`sphdiff check … | head` must not panic).
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// As [`out!`] without the newline.
macro_rules! out_raw {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

#[derive(Parser)]
#[command(
    name = "sphdiff",
    version,
    about = "Isotropic and anisotropic diffusion ρ du/dt = ∇·(K∇T) with SPH",
    long_about = "Isotropic and anisotropic diffusion ρ du/dt = ∇·(K∇T) with smoothed particle \
                  hydrodynamics (Biriukov & Price 2019).\n\n\
                  A scene (TOML) names a problem preset, particles, kernel, operator, conductivity, \
                  stepper and output; `sphdiff new PROBLEM` prints one with every default written out.\n\n\
                  Exit status: 0 success, 1 the run failed (NaN, solver, I/O), 2 bad input (scene, flags)."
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
        /// Stop with an error after this many steps.
        #[arg(long)]
        max_steps: Option<usize>,
        /// Stop with an error after this many wall-clock seconds.
        #[arg(long)]
        max_wall: Option<f64>,
        /// Continue an interrupted run from the last complete snapshot in DIR (its output
        /// directory); the result equals an uninterrupted run bit for bit.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "force"])]
        resume: Option<PathBuf>,
        /// Memory the run may use (8G, 512M, 1.5e9; default: MemAvailable). A scene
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
        /// Memory a run may use (8G, 512M, 1.5e9; default: MemAvailable).
        #[arg(long, value_name = "SIZE", value_parser = memory_size)]
        memory: Option<f64>,
    },
    /// Run the verification suite (cases and gates in verification/cases/*.toml): writes
    /// report.md, results.json and figures/*.svg, exits 1 on any unexpected result (a gate failing, or an
    /// expected failure passing).
    Verify {
        /// Only the cases marked quick (what CI runs).
        #[arg(long, conflicts_with = "full")]
        quick: bool,
        /// Every case.
        #[arg(long)]
        full: bool,
        /// Only the named case(s).
        #[arg(long)]
        case: Vec<String>,
        /// Where the cases are (default: verification/cases).
        #[arg(long, default_value = "verification/cases")]
        cases: PathBuf,
        /// Where report.md and results.json go (default: verification/ for --full,
        /// out/verify otherwise).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Time every stage (kernel, neighbours, density, rate, assembly, implicit, step) on a
    /// lattice, the fast path against the reference in the same run; prints a markdown table
    /// with particles/s, pairs/s, a GFLOP/s estimate, bytes per particle and, for two or more
    /// sizes, the scaling exponent of each stage.
    #[command(
        long_about = "Time every stage of a run on a jittered lattice (M4, h_fact 1.2, K = I by default): \
                      kernel batches, neighbour list, density/h, each operator's rate and matrix, \
                      Cholesky factor and solve, and a whole explicit RK2 step. Each figure is the \
                      median of --runs repetitions; the reference path is timed in the same process \
                      so the fast/reference ratio is not skewed by a busy machine.\n\n\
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
    /// Print a commented scene for a preset: sine, slab, gaussian_pulse, ring, loops, barenblatt, custom.
    New {
        /// The preset.
        problem: String,
        /// Dimension (default: 2).
        #[arg(long, default_value_t = 2)]
        dim: usize,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::New { problem, dim } => match presets::template(&problem, dim) {
            Ok(t) => {
                out_raw!("{t}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        Command::Check { scene, memory } => check(&scene, memory),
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
            let parsed = bench_options(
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
                    if let Some(t) = threads {
                        if t == 0 {
                            eprintln!("error: --threads must be at least 1");
                            return ExitCode::from(2);
                        }
                        rayon::ThreadPoolBuilder::new()
                            .num_threads(t)
                            .build_global()
                            .expect("thread pool");
                    }
                    bench(&opts)
                }
                Err(e) => {
                    eprintln!("error: {e}");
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
        } => verify(quick, full, &case, &cases, out),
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
            if let Some(n) = threads {
                if n == 0 {
                    eprintln!("error: --threads must be at least 1");
                    return ExitCode::from(2);
                }
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .expect("thread pool");
            }
            run_scene(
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

fn memory_size(s: &str) -> Result<f64, String> {
    sph_diffusion::plan::parse_bytes(s)
}

#[allow(clippy::too_many_arguments)]
fn bench_options(
    dim: usize,
    n: &[String],
    kernel: &str,
    hfact: f64,
    jitter: f64,
    runs: usize,
    operator: &[String],
    stage: &[String],
    reference: bool,
) -> Result<sph_diffusion::bench::BenchOptions, String> {
    use sph_diffusion::bench::{BenchOptions, Stage};
    use sph_diffusion::operator::OperatorName;
    if !(1..=3).contains(&dim) {
        return Err(format!("--dim must be 1, 2 or 3, got {dim}"));
    }
    let mut sizes = Vec::new();
    for s in n {
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| format!("--n: `{s}` is not a number"))?;
        if !(8.0..=1e9).contains(&x) {
            return Err(format!("--n: {s} must be between 8 and 1e9 particles"));
        }
        sizes.push(x.round() as usize);
    }
    if !(hfact > 0.0 && hfact.is_finite()) {
        return Err(format!("--hfact must be positive, got {hfact}"));
    }
    if !(0.0..0.5).contains(&jitter) {
        return Err(format!("--jitter must be in [0, 0.5), got {jitter}"));
    }
    if runs == 0 {
        return Err("--runs must be at least 1".into());
    }
    let operators = if operator.iter().any(|o| o == "all") {
        OperatorName::ALL.to_vec()
    } else {
        operator
            .iter()
            .map(|o| o.parse::<OperatorName>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("--operator: {e}"))?
    };
    let stages = if stage.iter().any(|s| s == "all") {
        Stage::ALL.to_vec()
    } else {
        stage
            .iter()
            .map(|s| s.parse::<Stage>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("--stage: {e}"))?
    };
    Ok(BenchOptions {
        dim,
        sizes,
        kernel: kernel.parse().map_err(|e| format!("--kernel: {e}"))?,
        hfact,
        jitter,
        runs,
        operators,
        stages,
        reference,
    })
}

fn bench(opts: &sph_diffusion::bench::BenchOptions) -> ExitCode {
    use sph_diffusion::bench;
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    out!(
        "sphdiff bench: {}D, {}, h_fact {}, jitter {}, K = I; {} threads on {cpu}; median of {} runs; release build: {}\n",
        opts.dim,
        opts.kernel,
        opts.hfact,
        opts.jitter,
        rayon::current_num_threads(),
        opts.runs,
        !cfg!(debug_assertions)
    );
    let mut progress = |what: &str| {
        if std::io::stderr().is_terminal() {
            eprint!("\r\x1b[K  {what} …");
        }
    };
    let rows = match bench::run(opts, &mut progress) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("\nerror: {e}");
            return ExitCode::from(1);
        }
    };
    if std::io::stderr().is_terminal() {
        eprint!("\r\x1b[K");
    }
    out_raw!("{}", bench::table(&rows));
    let exponents = bench::scaling_exponents(&rows);
    if !exponents.is_empty() {
        out!("\nScaling exponent p of the fast path's time ∝ N^p over the sizes timed:\n");
        out!("| stage | what | p |\n|---|---|---|");
        for (stage, what, p) in exponents {
            out!("| {} | {what} | {p:.2} |", stage.as_str());
        }
    }
    if let Some(last) = rows.last() {
        let mean = last.pairs as f64 / last.n as f64;
        out!("\nMemory of an explicit RK2 run, counted from the data structures ({mean:.1} neighbours):\n");
        out!("| operator | bytes/particle | particles in 20 GiB |\n|---|---|---|");
        for &op in &opts.operators {
            let b = bench::bytes_per_particle(op, mean);
            out!("| {op} | {b:.0} | {:.2e} |", 20.0 * 1024f64.powi(3) / b);
        }
        if let Some(peak) = bench::peak_rss() {
            out!(
                "\nPeak resident memory of this process: {:.0} MB ({:.0} bytes per particle at N = {}, including the benchmark's own copies).",
                peak / 1e6,
                peak / last.n as f64,
                last.n
            );
        }
    }
    ExitCode::SUCCESS
}

fn verify(
    quick: bool,
    full: bool,
    names: &[String],
    dir: &std::path::Path,
    out: Option<PathBuf>,
) -> ExitCode {
    use sph_diffusion::verify;
    let all = match verify::load_cases(dir) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    for n in names {
        if !all.iter().any(|c| &c.name == n) {
            eprintln!("error: no case named `{n}` in {}", dir.display());
            return ExitCode::from(2);
        }
    }
    let selected: Vec<_> = all
        .iter()
        .filter(|c| {
            if !names.is_empty() {
                names.contains(&c.name)
            } else {
                full || c.quick || !quick
            }
        })
        .collect();
    let mode = if full {
        "full"
    } else if quick {
        "quick"
    } else if names.is_empty() {
        "full"
    } else {
        "case"
    };
    // Scene paths in the cases are relative to the repository: the parent of verification/.
    let root = dir
        .parent()
        .and_then(|p| p.parent())
        .unwrap_or(std::path::Path::new("."));
    let mut results = Vec::new();
    for c in selected {
        let r = verify::run_case(c, root);
        let status = if verify::unexpected(&r) {
            "UNEXPECTED"
        } else {
            "ok"
        };
        out!("{status:>10}  {} ({:.2} s)", r.name, r.seconds);
        for g in r.gates.iter().filter(|g| g.unexpected) {
            let value = g
                .value
                .map_or("missing".to_string(), |v| format!("{v:.6e}"));
            eprintln!(
                "  case {}: {} = {value} {} the gate (min {:?}, max {:?}, abs max {:?}): {}",
                r.name,
                g.gate.metric,
                if g.passed {
                    "unexpectedly passes"
                } else {
                    "fails"
                },
                g.gate.min,
                g.gate.max,
                g.gate.abs_max,
                g.gate.reason
            );
        }
        if let Some(e) = &r.error {
            eprintln!("  case {}: error: {e}", r.name);
        }
        results.push(r);
    }
    let out_dir = out.unwrap_or_else(|| {
        if mode == "full" {
            dir.parent().unwrap_or(dir).to_path_buf()
        } else {
            PathBuf::from("out/verify")
        }
    });
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        eprintln!("error: cannot create {}: {e}", out_dir.display());
        return ExitCode::from(1);
    }
    let figures = match verify::write_figures(&results, &out_dir) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let report = verify::report(&results, mode, &figures);
    let json = serde_json::to_string_pretty(&results).expect("results serialise");
    for (name, body) in [("report.md", report), ("results.json", json)] {
        let path = out_dir.join(name);
        if let Err(e) =
            sph_diffusion::output::write_atomically(&path, |w| w.write_all(body.as_bytes()))
        {
            eprintln!("error: writing {}: {e}", path.display());
            return ExitCode::from(1);
        }
    }
    let bad = results.iter().filter(|r| verify::unexpected(r)).count();
    let gates: usize = results.iter().map(|r| r.gates.len()).sum();
    let expected: usize = results
        .iter()
        .flat_map(|r| &r.gates)
        .filter(|g| g.gate.expected_failure)
        .count();
    out!(
        "verify: {} passed, {} failed ({} cases, {gates} gates, {expected} expected failures); report in {}",
        results.len() - bad,
        bad,
        results.len(),
        out_dir.join("report.md").display()
    );
    if bad > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

fn load(path: &std::path::Path) -> Result<scene::Scene, ExitCode> {
    scene::load(path).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}

fn check(path: &std::path::Path, memory: Option<f64>) -> ExitCode {
    let sc = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let start = Instant::now();
    // From counts alone, before any particle exists.
    let est = sph_diffusion::plan::estimate(&sc);
    let b = sph_diffusion::plan::bytes;
    out!(
        "estimate     {:.4e} particles, {:.1} neighbours each expected; memory ≈ {} ({:.0} bytes per particle: {}); output ≈ {} ({:.4e} snapshots of {})",
        est.particles,
        est.neighbours,
        b(est.memory_bytes()),
        est.bytes_per_particle(),
        est.memory
            .iter()
            .map(|(w, x)| format!("{w} {}", b(*x)))
            .collect::<Vec<_>>()
            .join(", "),
        b(est.output_bytes),
        est.snapshots,
        b(est.snapshot_bytes)
    );
    let out_dir = PathBuf::from(&sc.output_dir);
    match sph_diffusion::plan::admit(&sc, &out_dir, memory) {
        Ok(a) => {
            for w in a.warnings {
                out!("warning      {w}");
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    let p = match sph_diffusion::run::particles(&sc) {
        Ok(p) => p,
        Err(e) => {
            eprintln!(
                "error: {}",
                sph_diffusion::run::setup_error(&sc, e)
                    .to_string()
                    .replace('\n', " ")
            );
            return ExitCode::from(2);
        }
    };
    let n = p.set.len();
    out!(
        "scene        {} ({}, {}D)",
        sc.name,
        sc.problem.name(),
        sc.dim
    );
    match &sc.particle_file {
        Some(f) => out!("particles    {n} from {}", f.path),
        None => out!(
            "particles    {n} on a {} lattice, n = {} along x, spacing {:.4e}, jitter {}",
            sc.lattice.lattice,
            sc.lattice.n,
            p.lattice.spacing,
            sc.lattice.jitter
        ),
    }
    let d = p.set.domain;
    let sides: Vec<String> = (0..sc.dim)
        .map(|k| format!("[{:.6}, {:.6}]", d.lo[k], d.lo[k] + d.len[k]))
        .collect();
    out!(
        "box          {}{}",
        sides.join(" × "),
        if p.lattice.box_adjusted {
            "  (adjusted to whole lattice periods)"
        } else {
            ""
        }
    );
    out!(
        "kernel       {} at hfact {}: {:.1} neighbours on average (self excluded)",
        sc.kernel,
        sc.hfact,
        p.neighbours.mean_count()
    );
    out!("operator     {} ({} path)", sc.operator, sc.path.as_str());
    out!(
        "conductivity {:?}{}",
        sc.conductivity,
        if sc.artificial.is_some() {
            " + artificial conductivity"
        } else {
            ""
        }
    );
    let source = match sph_diffusion::run::conductivity(&sc, &p) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let rho_cv = sc.rho0 * sc.c_v;
    let t: Vec<f64> = (0..n)
        .map(|a| {
            sc.problem
                .initial(p.set.position(a), &d, &sc.conductivity, rho_cv)
        })
        .collect();
    let mut sys = sph_diffusion::step::Diffusion::new(
        sc.operator,
        sc.path,
        &p.set,
        &p.neighbours,
        sc.kernel,
        source,
        sc.c_v,
        sc.artificial,
    );
    let stable = match sph_diffusion::step::timestep::estimate(
        &mut sys,
        &t,
        sph_diffusion::run::SPECTRUM_ITERATIONS,
    ) {
        Ok(s) => {
            let dt_fe = 2.0 / s.radius;
            out!(
                "spectrum     λ ∈ [{:.4e}, {:.4e}]: stable explicit dt = 2/ρ = {dt_fe:.4e}",
                s.lambda_min,
                s.lambda_max
            );
            if s.lambda_max > 1e-8 * s.radius {
                out!(
                    "warning      growing modes: largest eigenvalue {:+.3e}",
                    s.lambda_max
                );
            }
            let stable = sc.safety * dt_fe;
            let dt = sph_diffusion::plan::wanted_step(&sc, stable, sc.every);
            let steps = match sc.stepper {
                scene::Stepper::Rkl2 => {
                    // A given super-step is still cut to land on each snapshot.
                    let tau = dt.min(sc.every);
                    let s = sph_diffusion::step::rkl2::stages_for(tau, stable);
                    format!("{} super-steps of {s} stages", (sc.t_end / tau).ceil())
                }
                _ => format!("{} steps of dt = {dt:.4e}", (sc.t_end / dt).ceil()),
            };
            out!(
                "stepper      {} to t = {}: about {steps}, {:.4e} snapshots",
                sc.stepper.as_str(),
                sc.t_end,
                est.snapshots
            );
            for w in sph_diffusion::plan::step_warnings(&sc, dt) {
                out!("warning      {w}");
            }
            Some(stable)
        }
        Err(e) => {
            out!("spectrum     could not be estimated: {e}");
            None
        }
    };
    let limiter_bytes = if sc.monotone {
        // The stage length the limiter works with: the run's step (1 if none is known).
        let dt = stable.map_or(1.0, |s| sph_diffusion::plan::wanted_step(&sc, s, sc.every));
        monotone_cost(&mut sys, &t, dt)
    } else {
        out!("monotone     off: T may leave its neighbourhood's range ([operator] monotone = true bounds it, two_first_derivatives with euler or rk2)");
        0.0
    };
    let fields: Vec<&str> = sph_diffusion::plan::snapshot_field_names(&sc)
        .into_iter()
        .map(|(name, _)| name)
        .collect();
    out!(
        "output       {} every {} (fields {})",
        sc.output_dir,
        sc.every,
        fields.join(", ")
    );
    // SoA state (pos 3, m, ρ, h, Ω, id) + neighbour list + T, K (6), rates and stepper work.
    let per_particle =
        8.0 * (3.0 + 4.0 + 1.0 + 6.0 + 8.0) + 4.0 * p.neighbours.mean_count() + 8.0 + limiter_bytes;
    out!(
        "memory       ≈ {:.1} MiB ({per_particle:.0} bytes per particle); checked in {:.2} s",
        per_particle * n as f64 / 1048576.0,
        start.elapsed().as_secs_f64()
    );
    ExitCode::SUCCESS
}

/// Prints what the monotone option costs on this scene: one limited rate evaluation against
/// an unlimited one (medians of 5, this machine, the initial field at the stable step), and
/// returns the limiter's bytes per particle (a pair flux per neighbour, two particle states).
fn monotone_cost(sys: &mut sph_diffusion::step::Diffusion, t: &[f64], dt: f64) -> f64 {
    let bytes = 8.0 * sys.neighbours.mean_count() + 2.0 * 56.0;
    sys.monotone = true;
    let mut out = vec![0.0; t.len()];
    let mut median = |limited: bool| -> Option<f64> {
        let mut v = Vec::new();
        for _ in 0..5 {
            let start = Instant::now();
            let r = if limited {
                sys.dtdt_stage(t, dt, &mut out)
            } else {
                sys.dtdt(t, &mut out)
            };
            r.ok()?;
            v.push(start.elapsed().as_secs_f64());
        }
        v.sort_by(f64::total_cmp);
        Some(v[2])
    };
    match (median(false), median(true)) {
        (Some(plain), Some(limited)) => out!(
            "monotone     on: 2FD pair fluxes limited (Zalesak FCT, up to {} passes) so no particle leaves its neighbourhood's range; a limited rate evaluation takes {:.2} ms against {:.2} ms unlimited ({:.2}×) on the initial field, {bytes:.0} more bytes per particle",
            sys.limiter_passes,
            1e3 * limited,
            1e3 * plain,
            limited / plain
        ),
        _ => out!("monotone     on (its cost could not be measured on the initial field)"),
    }
    bytes
}

fn run_scene(
    path: &std::path::Path,
    out: Option<PathBuf>,
    force: bool,
    max_steps: Option<usize>,
    max_wall: Option<f64>,
    resume: bool,
    memory: Option<f64>,
) -> ExitCode {
    let sc = match load(path) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let out_dir = out.unwrap_or_else(|| PathBuf::from(&sc.output_dir));
    // Before --force removes anything: a refused scene leaves the directory as it was.
    if let Err(e) = sph_diffusion::plan::admit(&sc, &out_dir, memory) {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    if !resume
        && out_dir.exists()
        && std::fs::read_dir(&out_dir)
            .map(|mut d| d.next().is_some())
            .unwrap_or(true)
        && !force
    {
        eprintln!(
            "error: output directory {} exists and is not empty; pass --force to overwrite it",
            out_dir.display()
        );
        return ExitCode::from(2);
    }
    if force && !resume {
        // Remove this scene's earlier outputs (and nothing else), so the new .pvd never sits
        // beside stale snapshots of a longer run.
        if let Ok(entries) = std::fs::read_dir(&out_dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                let ours = name == "summary.json"
                    || name == format!("{}.checkpoint", sc.name)
                    || name == format!("{}.pvd", sc.name)
                    || (name.starts_with(&format!("{}_", sc.name)) && name.ends_with(".vtu"));
                if ours {
                    if let Err(err) = std::fs::remove_file(e.path()) {
                        eprintln!(
                            "error: cannot remove the earlier {}: {err}",
                            e.path().display()
                        );
                        return ExitCode::from(1);
                    }
                }
            }
        }
    }
    let terminal = std::io::stderr().is_terminal();
    let bar = terminal.then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:40} {percent:>3}% t = {msg} [{elapsed_precise} < {eta_precise}]",
            )
            .expect("template"),
        );
        b
    });
    let mut last_log = Instant::now();
    let mut last_fraction = 0.0;
    let mut progress = |p: &Progress| {
        let fraction = p.time / p.t_end;
        if let Some(b) = &bar {
            b.set_position((fraction * 1000.0) as u64);
            b.set_message(format!("{:.4e} step {} dt {:.3e}", p.time, p.steps, p.dt));
        } else if fraction - last_fraction >= 0.1
            || last_log.elapsed().as_secs_f64() > 10.0
            || fraction >= 1.0
        {
            let eta = if fraction > 0.0 {
                p.wall * (1.0 - fraction) / fraction
            } else {
                0.0
            };
            eprintln!(
                "t = {:.4e} / {:.4e} ({:.0}%), step {}, dt {:.3e}, wall {:.1} s, eta {:.1} s",
                p.time,
                p.t_end,
                100.0 * fraction,
                p.steps,
                p.dt,
                p.wall,
                eta
            );
            last_log = Instant::now();
            last_fraction = fraction;
        }
    };
    let mut warn = |w: &str| eprintln!("warning: {w}");
    let mut opts = RunOptions {
        out_dir: out_dir.clone(),
        max_steps,
        max_wall,
        progress: &mut progress,
        warn: &mut warn,
        resume,
        memory_limit: memory,
    };
    let result = run(&sc, &mut opts);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(s) => {
            out!(
                "{}: {} particles, {} steps, t = {:.6e}, wall {:.2} s",
                s.name,
                s.n_particles,
                s.steps,
                s.t_end,
                s.wall_seconds
            );
            let show = |x: Option<f64>| x.map_or("null".to_string(), |v| format!("{v:.4e}"));
            out!(
                "l1 {} l2 {} linf {} field_min {} field_max {} energy drift {}",
                show(s.l1),
                show(s.l2),
                show(s.linf),
                show(s.field_min),
                show(s.field_max),
                show(s.energy_rel_drift)
            );
            if let Some(e) = s.e_leak {
                out!("e_leak {e:.4e}");
            }
            if let Some(k) = s.kappa_ratio {
                out!("kappa_ratio {k:.4e}");
            }
            out!(
                "wrote {} snapshots and summary.json to {}",
                s.snapshots,
                out_dir.display()
            );
            ExitCode::SUCCESS
        }
        Err(sph_diffusion::Error::Scene(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e}");
            eprintln!(
                "snapshots written before the failure are kept in {}",
                out_dir.display()
            );
            ExitCode::from(1)
        }
    }
}
