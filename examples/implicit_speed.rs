//! Cost of the implicit backward-Euler step against N (2D square lattice, M4, h_fact 1.2,
//! K = I): assembly, Cholesky factorisation (once) and solve (each step), the factor's fill-in,
//! and Jacobi-preconditioned CG on the same system for comparison.
//!
//! `cargo run --release --example implicit_speed [max_side]` prints a markdown table. N grows
//! by 4× per row until one row (both operators) takes more than `BUDGET` seconds: the next
//! would take ≳ 4× longer (Cholesky of a 2D problem costs ~N^1.5 with nested-dissection-like
//! orderings, AMD is no better).

use sph_diffusion::assemble::operator_matrix;
use sph_diffusion::conductivity::Conductivity;
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::{Context, OperatorName};
use sph_diffusion::particles::{Lattice, LatticeSpec, SplitMix64};
use sph_diffusion::setup::prepare;
use sph_diffusion::step::implicit::{Implicit, ImplicitOptions, Solver};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::{ConductivitySource, Diffusion};
use sph_diffusion::Path;
use std::time::Instant;

/// Seconds one row may take before the sweep stops.
const BUDGET: f64 = 60.0;
/// Steps timed per solver.
const STEPS: usize = 5;
/// dt as a multiple of the explicit (forward-Euler) limit 2/ρ.
const DT_FACTOR: f64 = 100.0;

fn main() {
    let max_side: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1024);
    println!("Backward Euler, 2D square lattice, M4, h_fact 1.2, K = I, dt = {DT_FACTOR} × explicit limit, {STEPS} steps each; faer Par::Seq, assembly on the fast path (rayon, 2 cores).\n");
    println!("| operator | N | nnz(L) | assemble s | factor s | solve ms/step | nnz(factor) | fill nnz(factor)/nnz(lower L) | factor MB | CG iters/step | CG ms/step | CG MB |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut side = 32;
    while side <= max_side {
        let row = Instant::now();
        let spec = LatticeSpec {
            lattice: Lattice::Square,
            n: side,
            lo: [-1.0, -1.0, 0.0],
            hi: [1.0, 1.0, 0.0],
            jitter: 0.1,
            seed: 1,
            rho0: 1.0,
        };
        let p = prepare(&spec, KernelName::M4, 1.2, Path::Fast).expect("lattice");
        let n = p.set.len();
        let k = Conductivity::isotropic(n, 2, 1.0).unwrap();
        for op in [OperatorName::Brookshaw, OperatorName::TwoFirstDerivatives] {
            let mut sys = Diffusion::new(
                op,
                Path::Fast,
                &p.set,
                &p.neighbours,
                KernelName::M4,
                ConductivitySource::Fixed(k.clone()),
                1.0,
                None,
            );
            let mut rng = SplitMix64::new(7);
            let t0: Vec<f64> = (0..n).map(|_| rng.symmetric()).collect();
            let dt = DT_FACTOR * 2.0 / estimate(&mut sys, &t0, 40).unwrap().radius;
            let ctx = Context {
                set: &p.set,
                neighbours: &p.neighbours,
                kernel: KernelName::M4,
                conductivity: &k,
                c_v: 1.0,
                artificial: None,
            };
            let clock = Instant::now();
            let l = operator_matrix(op, Path::Fast, &ctx).unwrap().l;
            let assemble = clock.elapsed().as_secs_f64();
            let lower = (l.nnz() + n) / 2;
            // Cholesky: the first step factors (the factor time is that step minus a solve).
            let mut imp = Implicit::new(&mut sys, &t0, dt, ImplicitOptions::default()).unwrap();
            let mut t = t0.clone();
            let clock = Instant::now();
            imp.step(&mut t).unwrap();
            let first = clock.elapsed().as_secs_f64();
            let clock = Instant::now();
            for _ in 0..STEPS {
                imp.step(&mut t).unwrap();
            }
            let solve = clock.elapsed().as_secs_f64() / STEPS as f64;
            let factor = first - solve;
            let fnnz = imp.factor_nnz().unwrap();
            // CG on the same matrix.
            let opts = ImplicitOptions {
                solver: Some(Solver::Cg),
                ..ImplicitOptions::default()
            };
            let mut cg = Implicit::new(&mut sys, &t0, dt, opts).unwrap();
            let mut t = t0.clone();
            let mut iters = 0;
            let clock = Instant::now();
            for _ in 0..STEPS {
                iters += cg.step(&mut t).unwrap().iterations;
            }
            let cg_time = clock.elapsed().as_secs_f64() / STEPS as f64;
            // CG keeps the matrix (values + row indices) and five work vectors.
            let cg_mb = (l.nnz() * 16 + 6 * n * 8) as f64 / 1e6;
            println!(
                "| {op} | {n} | {} | {assemble:.3} | {factor:.3} | {:.2} | {fnnz} | {:.1} | {:.1} | {} | {:.2} | {cg_mb:.1} |",
                l.nnz(),
                solve * 1e3,
                fnnz as f64 / lower as f64,
                fnnz as f64 * 8.0 / 1e6,
                iters / STEPS,
                cg_time * 1e3,
            );
        }
        let spent = row.elapsed().as_secs_f64();
        if spent > BUDGET {
            println!("\nStopped after N = {}: that row took {spent:.0} s (budget {BUDGET} s); the next (4× N) would take several times longer.", side * side);
            return;
        }
        side *= 2;
    }
    println!("\nStopped at the requested largest side {max_side}.");
}
