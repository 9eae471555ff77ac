//! Cost of the implicit backward-Euler step against N, for every solver: assembly, the
//! factorisation (once; reused while dt and K stay the same), the time per step with the
//! factor reused, the factor's fill-in, and the Krylov solvers' iterations and memory.
//!
//! `cargo run --release --example implicit_speed -- DIM [MAX_N [MIN_N]]`
//! (environment: `SERIES=OPERATOR/SOLVER,…` for some series only, `ROW_SECONDS` for the time
//! stop, `DT_FACTOR` for dt against the explicit limit (100), `TOL` for the Krylov tolerance
//! (1e-10), `JITTER` for the lattice's jitter (0.1))
//!
//! DIM 2: square lattice, sides 32…1024 (1e3 … 1e6 particles); DIM 3: cubic, sides 10…100
//! (1e3 … 1e6). M4, h_fact 1.2, K = I, jitter 0.1, dt = 100 × the forward-Euler limit 2/ρ.
//! Operators and solvers: Brookshaw and 2FD with Cholesky, Jacobi-CG and AMG-CG (both SPD),
//! Español–Revenga with MINRES (its L may be indefinite), the direct operator with LU and
//! ILU(0)-BiCGStab (non-symmetric). For the preconditioned solvers the "factor s" column is
//! the preconditioner's setup. One
//! explicit RK2 step (two fast-path rate evaluations) is timed beside it for the ratio.
//!
//! Each (operator, solver) series stops on its own: a Cholesky whose symbolic analysis
//! predicts more than `FACTOR_BYTES` of factor is not attempted (that is where it stops
//! fitting in memory), and a row predicted (from the last one, time ∝ N^p) to take more
//! than `ROW_SECONDS` is skipped with the prediction printed.

use sph_diffusion::conductivity::Conductivity;
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::OperatorName;
use sph_diffusion::particles::{Lattice, LatticeSpec, SplitMix64};
use sph_diffusion::setup::prepare;
use sph_diffusion::step::explicit::{step as explicit_step, Integrator, Workspace};
use sph_diffusion::step::implicit::{Implicit, ImplicitOptions, Solver};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::Diffusion;
use sph_diffusion::CodePath;
use sph_sparse::Cholesky;
use std::time::Instant;

/// Largest factor attempted: 24 GiB machine, leaving room for L, A and the particles.
const FACTOR_BYTES: f64 = 14e9;
/// Largest predicted wall time of one (operator, solver, N) measurement.
const ROW_SECONDS: f64 = 400.0;
/// Steps timed per solver (after the factorising one); `STEPS` in the environment overrides.
const STEPS: usize = 3;
const SERIES: [(OperatorName, Solver); 9] = [
    (OperatorName::Brookshaw, Solver::Cholesky),
    (OperatorName::Brookshaw, Solver::Cg),
    (OperatorName::Brookshaw, Solver::Amg),
    (OperatorName::TwoFirstDerivatives, Solver::Cholesky),
    (OperatorName::TwoFirstDerivatives, Solver::Cg),
    (OperatorName::TwoFirstDerivatives, Solver::Amg),
    (OperatorName::EspanolRevenga, Solver::Minres),
    (OperatorName::DirectSecondDerivative, Solver::Lu),
    (OperatorName::DirectSecondDerivative, Solver::Bicgstab),
];

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dim: usize = args.get(1).map_or(2, |s| s.parse().expect("DIM is 2 or 3"));
    let max_n: usize = args
        .get(2)
        .map_or(usize::MAX, |s| s.parse().expect("MAX_N"));
    let min_n: usize = args.get(3).map_or(0, |s| s.parse().expect("MIN_N"));
    // `SERIES=two_first_derivatives/cholesky,brookshaw/cg` times those series only.
    let only = std::env::var("SERIES").ok();
    let steps: usize = std::env::var("STEPS")
        .ok()
        .map_or(STEPS, |s| s.parse().expect("STEPS"));
    let row_seconds: f64 = std::env::var("ROW_SECONDS")
        .ok()
        .map_or(ROW_SECONDS, |s| s.parse().expect("ROW_SECONDS"));
    // dt as a multiple of the explicit (forward-Euler) limit 2/ρ.
    let dt_factor: f64 = std::env::var("DT_FACTOR")
        .ok()
        .map_or(100.0, |s| s.parse().expect("DT_FACTOR"));
    let jitter: f64 = std::env::var("JITTER")
        .ok()
        .map_or(0.1, |s| s.parse().expect("JITTER"));
    let tolerance: f64 = std::env::var("TOL")
        .ok()
        .map_or(1e-10, |s| s.parse().expect("TOL"));
    let (lattice, sides): (Lattice, &[usize]) = match dim {
        2 => (Lattice::Square, &[32, 64, 128, 256, 512, 1024]),
        3 => (Lattice::Cubic, &[10, 16, 22, 40, 46, 58, 100]),
        _ => panic!("DIM is 2 or 3"),
    };
    // Direct factorisations cost ~N^1.5 (2D) and ~N^2 (3D) with fill-reducing orderings;
    // Krylov steps ~N × iterations, the iterations roughly fixed at a fixed dt/limit.
    let p_direct = if dim == 2 { 1.5 } else { 2.0 };
    println!(
        "Backward Euler, {dim}D {lattice:?} lattice, M4, h_fact 1.2, K = I, jitter {jitter}, dt = {dt_factor} × explicit limit, Krylov tolerance {tolerance:e}; faer Par::Seq (1 core), assembly, the AMG cycle's products and the explicit step in parallel ({} threads). CPU: {}.\n",
        rayon::current_num_threads(),
        sph_diffusion::bench::cpu_model()
    );
    println!("| operator | solver | N | nnz(L) | assemble s | factor s | implicit step ms | explicit RK2 step ms | implicit/explicit | nnz(factor) | fill | solver MB | matrix A MB | iters/step | AMG levels |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut last: [Option<(usize, f64)>; SERIES.len()] = [None; SERIES.len()];
    for &side in sides {
        let spec = LatticeSpec {
            lattice,
            n: side,
            lo: [-1.0; 3],
            hi: [1.0; 3],
            jitter,
            seed: 1,
            rho0: 1.0,
        };
        let p = prepare(&spec, KernelName::M4, 1.2, CodePath::Fast).expect("lattice");
        let n = p.set.len();
        if n > max_n {
            break;
        }
        if n < min_n {
            continue;
        }
        let k = Conductivity::isotropic(n, dim, 1.0).unwrap();
        let mut rng = SplitMix64::new(7);
        let t0: Vec<f64> = (0..n).map(|_| rng.symmetric()).collect();
        for (series, &(op, solver)) in SERIES.iter().enumerate() {
            let name = format!("{op}/{solver}");
            if only
                .as_ref()
                .is_some_and(|s| !s.split(',').any(|x| x == name))
            {
                continue;
            }
            let mut sys = Diffusion::fixed(
                op,
                CodePath::Fast,
                &p.set,
                &p.neighbours,
                KernelName::M4,
                k.clone(),
            );
            let p_time = if solver.iterative() { 1.2 } else { p_direct };
            if let Some((n_prev, t_prev)) = last[series] {
                if t_prev.is_infinite() {
                    continue; // stopped on memory at a smaller N (printed there)
                }
                let predicted = t_prev * (n as f64 / n_prev as f64).powf(p_time);
                if predicted > row_seconds {
                    println!("| {op} | {solver} | {n} | | | skipped: predicted {predicted:.0} s from the last row (> {row_seconds} s) | | | | | | | |");
                    continue;
                }
            }
            let clock = Instant::now();
            let spectrum = estimate(&mut sys, &t0, 40).unwrap();
            let dt = dt_factor * 2.0 / spectrum.radius;
            // One explicit RK2 step at its own stable dt: the cost an implicit step replaces.
            let mut te = t0.clone();
            let mut ws = Workspace::new(n);
            let e_clock = Instant::now();
            explicit_step(&mut sys, Integrator::Rk2, &mut te, dt / dt_factor, &mut ws).unwrap();
            let explicit = e_clock.elapsed().as_secs_f64();
            let mut opts = ImplicitOptions {
                solver: Some(solver),
                tolerance,
                ..ImplicitOptions::default()
            };
            // AMG_STRENGTH, AMG_DEGREE, AMG_LOWER, AMG_QUOTIENT, AMG_STIFF_QUOTIENT, AMG_DROP:
            // the hierarchy's settings, for tuning;
            // AMG_F64 (set): the cycle multiplies by the f64 matrix, not its f32 copy.
            let env = |k: &str| std::env::var(k).ok().map(|v| v.parse::<f64>().expect(k));
            let mut amg = sph_diffusion::step::implicit::amg_options(op, dim);
            if let Some(v) = env("AMG_STRENGTH") {
                amg.strength = v;
            }
            if let Some(v) = env("AMG_DEGREE") {
                amg.smoother_degree = v as usize;
            }
            if let Some(v) = env("AMG_LOWER") {
                amg.smoother_lower = v;
            }
            if let Some(v) = env("AMG_QUOTIENT") {
                amg.near_null_quotient = v;
            }
            if let Some(v) = env("AMG_STIFF_QUOTIENT") {
                amg.stiff_near_null_quotient = Some(v);
            }
            if let Some(v) = env("AMG_DROP") {
                amg.drop_tolerance = v;
            }
            if std::env::var("AMG_F64").is_ok() {
                amg.single_precision = false;
            }
            opts.amg = Some(amg);
            let a_clock = Instant::now();
            let mut imp = match Implicit::new(&mut sys, &t0, dt, opts) {
                Ok(i) => i,
                Err(e) => {
                    println!("| {op} | {solver} | {n} | | failed: {e} | | | | | | | | |");
                    continue;
                }
            };
            let assemble = a_clock.elapsed().as_secs_f64();
            // L's pattern is the system's.
            let nnz_l = imp.system_matrix().nnz();
            if solver == Solver::Cholesky {
                let predicted = Cholesky::analyse(imp.system_matrix()).unwrap().factor_nnz();
                let bytes = predicted as f64 * 8.0;
                if bytes > FACTOR_BYTES {
                    println!("| {op} | {solver} | {n} | {nnz_l} | {assemble:.2} | stops: the symbolic analysis predicts {predicted} factor entries ({:.1} GB > {:.0} GB) | | | | | | | |", bytes / 1e9, FACTOR_BYTES / 1e9);
                    last[series] = Some((n, f64::INFINITY));
                    continue;
                }
            }
            let mut t = t0.clone();
            let first = Instant::now();
            let r = imp.step(&mut t);
            let first = first.elapsed().as_secs_f64();
            if let Err(e) = r {
                println!("| {op} | {solver} | {n} | {nnz_l} | {assemble:.2} | failed: {e} | | | | | | | |");
                continue;
            }
            let mut iterations = r.unwrap().iterations;
            let s_clock = Instant::now();
            let mut failed = None;
            for s in 0..steps {
                match imp.step(&mut t) {
                    Ok(r) => iterations += r.iterations,
                    Err(e) => {
                        failed = Some(format!("step {} failed: {e}", s + 2));
                        break;
                    }
                }
            }
            if let Some(f) = failed {
                println!("| {op} | {solver} | {n} | {nnz_l} | {assemble:.2} | {first:.2} (first step) | {f} | | | | | | |");
                continue;
            }
            let step = s_clock.elapsed().as_secs_f64() / steps as f64;
            let preconditioned = matches!(solver, Solver::Amg | Solver::Bicgstab);
            let factor = if preconditioned {
                imp.setup_seconds()
            } else if solver.iterative() {
                0.0
            } else {
                first - step
            };
            let lower = (nnz_l + n) / 2;
            let (fnnz, fill, mb) = match imp.factor_nnz() {
                Some(f) => (
                    f.to_string(),
                    format!("{:.1}", f as f64 / lower as f64),
                    f as f64 * 8.0 / 1e6,
                ),
                // Krylov: the preconditioner and about six work vectors (A is its own column).
                None => (
                    String::new(),
                    String::new(),
                    (imp.preconditioner_bytes() + 6 * n * 8) as f64 / 1e6,
                ),
            };
            let a_mb = imp.system_matrix().bytes() as f64 / 1e6;
            let levels = imp
                .hierarchy()
                .map(|h| {
                    format!(
                        "{:?} (complexity {:.2}, {} near-null)",
                        h.level_sizes(),
                        h.operator_complexity(),
                        h.near_null_vectors()
                    )
                })
                .unwrap_or_default();
            let iters = if solver.iterative() {
                format!("{}", iterations / (steps + 1))
            } else {
                String::new()
            };
            println!(
                "| {op} | {solver} | {n} | {nnz_l} | {assemble:.2} | {} | {:.1} | {:.1} | {:.0} | {fnnz} | {fill} | {mb:.0} | {a_mb:.0} | {iters} | {levels} |",
                if solver.iterative() && !preconditioned { "–".to_string() } else { format!("{factor:.2}") },
                step * 1e3,
                explicit * 1e3,
                step / explicit,
            );
            last[series] = Some((n, clock.elapsed().as_secs_f64()));
        }
    }
}
