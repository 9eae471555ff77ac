//! Same-run A/B of 2FD's AMG-CG step with the hierarchy built from A without its weak
//! couplings (`AmgOptions::drop_tolerance`) and from A itself: one particle set and system,
//! two steppers, their timed steps alternated so that both see the same machine load.
//!
//! `cargo run --release --example amg_drop -- DIM SIDE [DT_FACTOR [ROUNDS [TAU [DEGREE]]]]`
//! (backward Euler, M4, h_fact 1.2, K = I, jitter 0.1, tolerance 1e-10; DT_FACTOR × the
//! explicit limit, 100 by default; ROUNDS alternations, 5; TAU the drop tolerance, 1e-3;
//! DEGREE the first stepper's Chebyshev degree, the default's unless given; the second
//! stepper keeps every entry and the default degree). With `STIFF_OFF` set in the
//! environment, the second stepper also has the stiff rule off
//! (`AmgOptions::stiff_near_null_quotient`): with TAU = 0 the pair is the rule against
//! without it, in one run.

use sph_diffusion::conductivity::Conductivity;
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::OperatorName;
use sph_diffusion::particles::{Lattice, LatticeSpec, SplitMix64};
use sph_diffusion::setup::prepare;
use sph_diffusion::step::implicit::{amg_options, Implicit, ImplicitOptions, Solver};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::Diffusion;
use sph_diffusion::CodePath;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, default: f64| {
        args.get(i)
            .map_or(default, |s| s.parse().expect("a number"))
    };
    let dim = arg(1, 3.0) as usize;
    let side = arg(2, 58.0) as usize;
    let dt_factor = arg(3, 100.0);
    let rounds = arg(4, 5.0) as usize;
    let tau = arg(5, 1e-3);
    let degree = args.get(6).map(|s| s.parse::<usize>().expect("DEGREE"));
    let lattice = if dim == 2 {
        Lattice::Square
    } else {
        Lattice::Cubic
    };
    let spec = LatticeSpec {
        lattice,
        n: side,
        lo: [-1.0; 3],
        hi: [1.0; 3],
        jitter: 0.1,
        seed: 1,
        rho0: 1.0,
    };
    let p = prepare(&spec, KernelName::M4, 1.2, CodePath::Fast).expect("lattice");
    let n = p.set.len();
    let op = OperatorName::TwoFirstDerivatives;
    let k = Conductivity::isotropic(n, dim, 1.0).unwrap();
    let mut sys = Diffusion::fixed(op, CodePath::Fast, &p.set, &p.neighbours, KernelName::M4, k);
    let mut rng = SplitMix64::new(7);
    let t0: Vec<f64> = (0..n).map(|_| rng.symmetric()).collect();
    let dt = dt_factor * 2.0 / estimate(&mut sys, &t0, 40).unwrap().radius;
    let stiff_off = std::env::var("STIFF_OFF").is_ok();
    let options = |tau: f64, degree: Option<usize>, stiff: bool| {
        let mut amg = amg_options(op, dim);
        amg.drop_tolerance = tau;
        if !stiff {
            amg.stiff_near_null_quotient = None;
        }
        if let Some(d) = degree {
            amg.smoother_degree = d;
        }
        ImplicitOptions {
            solver: Some(Solver::Amg),
            tolerance: 1e-10,
            amg: Some(amg),
            ..ImplicitOptions::default()
        }
    };
    let mut steppers = [
        Implicit::new(&mut sys, &t0, dt, options(tau, degree, true)).expect("stepper"),
        Implicit::new(&mut sys, &t0, dt, options(0.0, None, !stiff_off)).expect("stepper"),
    ];
    let mut fields = [t0.clone(), t0.clone()];
    let mut times: [Vec<f64>; 2] = Default::default();
    let mut iterations = [0; 2];
    // The first step of each builds its hierarchy (setup_seconds); the rounds reuse it.
    for round in 0..=rounds {
        for (s, (imp, t)) in steppers.iter_mut().zip(fields.iter_mut()).enumerate() {
            let clock = Instant::now();
            let report = imp.step(t).expect("step");
            if round > 0 {
                times[s].push(clock.elapsed().as_secs_f64());
                iterations[s] = report.iterations;
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "2FD backward Euler, {dim}D {lattice:?}, N = {n}, jitter 0.1, dt = {dt_factor} × the explicit limit, AMG-CG to 1e-10, {rounds} alternated steps each, {} threads. CPU: {}.\n",
        rayon::current_num_threads(),
        sph_diffusion::bench::cpu_model()
    );
    println!("| hierarchy of | iterations/step | step ms (median) | setup s | hierarchy MB |");
    println!("|---|---|---|---|---|");
    let mut medians = [0.0; 2];
    let first = match (degree, tau > 0.0) {
        (Some(d), true) => format!("Ã (τ = {tau:e}), degree {d}"),
        (Some(d), false) => format!("A, degree {d}"),
        (None, true) => format!("Ã (τ = {tau:e})"),
        (None, false) => "A".to_string(),
    };
    let second = if stiff_off { "A, stiff rule off" } else { "A" };
    for (s, label) in [first, second.to_string()].iter().enumerate() {
        medians[s] = median(&mut times[s]);
        let imp = &steppers[s];
        println!(
            "| {label} | {} | {:.1} | {:.2} | {:.0} |",
            iterations[s],
            1e3 * medians[s],
            imp.setup_seconds(),
            imp.preconditioner_bytes() as f64 / 1e6
        );
    }
    let diff = fields[0]
        .iter()
        .zip(&fields[1])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "\nstep Ã / A: {:.3} (same run); max |T_Ã − T_A| after {} steps: {diff:.1e}",
        medians[0] / medians[1],
        rounds + 1
    );
}
