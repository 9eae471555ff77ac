//! `sphdiff bench`: parses the options and prints the tables.

use std::io::{IsTerminal, Write as _};
use std::process::ExitCode;

#[allow(clippy::too_many_arguments)]
pub(crate) fn bench_options(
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
    // Sizes are rounded to a lattice: two that round to the same one would be timed twice
    // and their scaling read NaN.
    for (i, &a) in sizes.iter().enumerate() {
        let side = sph_diffusion::bench::lattice_side(dim, a);
        if let Some(&b) = sizes[..i]
            .iter()
            .find(|&&b| sph_diffusion::bench::lattice_side(dim, b) == side)
        {
            return Err(format!(
                "--n: {b} and {a} give the same lattice, {side}^{dim} = {} particles: give sizes that differ",
                side.pow(dim as u32)
            ));
        }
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
    let operators = names("--operator", operator, &OperatorName::ALL)?;
    let stages = names("--stage", stage, &Stage::ALL)?;
    let kernel: sph_diffusion::kernel::KernelName =
        kernel.parse().map_err(|e| format!("--kernel: {e}"))?;
    // Before any work (a support wider than half the periodic lattice was found only after
    // the setup, with advice about a box the bench does not take): in lattice spacings, the
    // support R·h_fact against half the particles along a side.
    // A support not beyond the closest two jittered particles, (1 − 2 jitter) spacings,
    // leaves them without neighbours, and the density solve failed as a run error (exit 1)
    // with h driven to 1e-33.
    let closest = 1.0 - 2.0 * jitter;
    if kernel.radius() * hfact <= closest {
        return Err(format!(
            "--hfact {hfact} gives a kernel support of {:.3} spacings, not beyond the particle spacing: particles would have no neighbour ({kernel} needs --hfact > {:.3} at --jitter {jitter})",
            kernel.radius() * hfact,
            closest / kernel.radius()
        ));
    }
    for &n in &sizes {
        let side = (n as f64).powf(1.0 / dim as f64);
        let support = kernel.radius() * hfact;
        if 2.0 * support > side {
            return Err(format!(
                "--hfact {hfact} gives a kernel support of {support:.3} spacings, more than half the {side:.1} particles along a side at --n {n}: lower --hfact or raise --n"
            ));
        }
    }
    Ok(BenchOptions {
        dim,
        sizes,
        kernel,
        hfact,
        jitter,
        runs,
        operators,
        stages,
        reference,
    })
}

pub(crate) fn bench(opts: &sph_diffusion::bench::BenchOptions) -> ExitCode {
    use sph_diffusion::bench;
    let cpu = bench::cpu_model();
    out!(
        "sphdiff bench: {}D, {}, h_fact {}, jitter {}, K = I; {} threads on {cpu}; SIMD version {} (this CPU's best: {}); median of {} runs; release build: {}\n",
        opts.dim,
        opts.kernel,
        opts.hfact,
        opts.jitter,
        rayon::current_num_threads(),
        sph_diffusion::simd::selected(),
        sph_diffusion::simd::detected(),
        opts.runs,
        !cfg!(debug_assertions)
    );
    let mut progress = |what: &str| {
        if std::io::stderr().is_terminal() {
            let _ = write!(std::io::stderr(), "\r\x1b[K  {what} …");
        }
    };
    // Each size's rows as soon as they are timed (on stderr, without the fractions of the
    // bandwidth and peak measured at the end): a run stopped before its last size had
    // printed nothing of the sizes it had finished.
    let sizes = opts.sizes.len();
    let mut size_done = |rows: &[bench::Row]| {
        if sizes > 1 {
            if std::io::stderr().is_terminal() {
                let _ = write!(std::io::stderr(), "\r\x1b[K");
            }
            let n = rows.first().map_or(0, |r| r.n);
            err!("N = {n} timed (the full table follows the last size):");
            err_raw!("{}", bench::table(rows, None, None));
        }
    };
    let rows = match bench::run(opts, &mut progress, &mut size_done) {
        Ok(r) => r,
        // The lattice's density solve fails only for a support too short to reach
        // neighbours: bad input, as the same failure of a scene's is.
        Err(e @ sph_diffusion::error::Error::DensityNotConverged { .. }) => {
            err!(
                "\nerror: {e}: --hfact {} leaves the particles with too few neighbours; raise --hfact",
                opts.hfact
            );
            return ExitCode::from(2);
        }
        Err(e) => {
            err!("\nerror: {e}");
            return ExitCode::from(1);
        }
    };
    if std::io::stderr().is_terminal() {
        let _ = write!(std::io::stderr(), "\r\x1b[K");
    }
    // Measured after the stages, in the same process, so the table's fractions compare
    // like with like.
    let triad = bench::triad_bandwidth(opts.runs);
    let peak = bench::flop_peak(opts.runs);
    out!(
        "memory bandwidth: STREAM triad {:.2} GB/s ({} threads, {cpu})",
        triad / 1e9,
        rayon::current_num_threads()
    );
    out!(
        "floating-point peak: {:.1} GFLOP/s of separate multiplies and adds, as the fast paths issue them ({} threads, SIMD version {})\n",
        peak / 1e9,
        rayon::current_num_threads(),
        sph_diffusion::simd::selected()
    );
    out_raw!("{}", bench::table(&rows, Some(triad), Some(peak)));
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
        out!("\nMemory of an explicit RK2 run, counted from the data structures ({mean:.1} neighbours), on the fly and with the cached operator that a run takes where it fits (`[operator] cache = \"auto\"`); 20 GiB is issue 14's budget for a 1e7-particle run:\n");
        out!("| operator | bytes/particle, on the fly | particles in 20 GiB | bytes/particle, cached | particles in 20 GiB |\n|---|---|---|---|---|");
        let budget = 20.0 * 1024f64.powi(3);
        for &op in &opts.operators {
            let b = bench::bytes_per_particle(op, mean);
            let cached =
                b + sph_diffusion::operator::cached::predicted_bytes(op, opts.dim, 1.0, mean);
            out!(
                "| {op} | {b:.0} | {:.2e} | {cached:.0} | {:.2e} |",
                budget / b,
                budget / cached
            );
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

/// The values a comma-separated flag names, or all of them for `all`.
fn names<T: std::str::FromStr<Err = String> + Copy>(
    flag: &str,
    given: &[String],
    all: &[T],
) -> Result<Vec<T>, String> {
    if given.iter().any(|g| g == "all") {
        return Ok(all.to_vec());
    }
    given
        .iter()
        .map(|g| g.parse::<T>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{flag}: {e}"))
}
