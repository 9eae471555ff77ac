//! The implicit θ-method (src/step/implicit/): exact amplification and observed order on a
//! lattice eigenmode, agreement with explicit RK2, conservation and L2 decay far beyond the
//! explicit limit, the maximum principle of backward Euler with Brookshaw, K(T) by Picard,
//! and failures that name the solver.

mod common;

use common::prepared;
use sph_diffusion::conductivity::{field_aligned, isotropic_tensor, Conductivity, NonlinearK};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::lattice_sum::sine_rate;
use sph_diffusion::operator::OperatorName;
use sph_diffusion::particles::{Lattice, SplitMix64};
use sph_diffusion::setup::Prepared;
use sph_diffusion::step::explicit::{self, Integrator};
use sph_diffusion::step::implicit::{Implicit, ImplicitOptions, Solver};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::{ConductivitySource, Diffusion};
use sph_diffusion::CodePath;
use std::f64::consts::PI;

fn system(p: &Prepared, op: OperatorName, k: Conductivity) -> Diffusion<'_> {
    Diffusion::fixed(op, CodePath::Fast, &p.set, &p.neighbours, KernelName::M4, k)
}

fn iso(p: &Prepared) -> Conductivity {
    Conductivity::isotropic(p.set.len(), p.set.dim(), 1.0).unwrap()
}

fn options(theta: f64) -> ImplicitOptions {
    ImplicitOptions {
        theta,
        ..ImplicitOptions::default()
    }
}

fn l2(p: &Prepared, t: &[f64]) -> f64 {
    t.iter().zip(&p.set.mass).map(|(x, m)| m * x * x).sum()
}

fn energy(p: &Prepared, t: &[f64]) -> f64 {
    t.iter().zip(&p.set.mass).map(|(x, m)| m * x).sum()
}

/// The sine mode of the perfect 1D lattice, its rate λ, and the particles.
fn mode(op: OperatorName) -> (Prepared, Vec<f64>, f64) {
    let p = prepared(Lattice::Line, 32, 0.0, 0, KernelName::M4, 1.2);
    let kx = 2.0 * PI / p.set.domain.len[0];
    let st = common::lattice_state(&p);
    let lambda = sine_rate(
        op,
        KernelName::M4,
        Lattice::Line,
        p.lattice.spacing,
        &st,
        &isotropic_tensor(1.0, 1),
        [kx, 0.0, 0.0],
    );
    let t0 = (0..p.set.len())
        .map(|a| (kx * p.set.pos[0][a]).sin())
        .collect();
    (p, t0, lambda)
}

/// Runs `steps` θ-steps over one e-folding; returns (error against the exact semi-discrete
/// decay e^{λt}, error against the scheme's own amplification factor g^n).
fn run_mode(op: OperatorName, theta: f64, steps: usize) -> (f64, f64) {
    let (p, t0, lambda) = mode(op);
    let mut sys = system(&p, op, iso(&p));
    let t_end = 1.0 / lambda.abs();
    let dt = t_end / steps as f64;
    let mut imp = Implicit::new(&mut sys, &t0, dt, options(theta)).unwrap();
    let mut t = t0.clone();
    for _ in 0..steps {
        imp.step(&mut t).unwrap();
    }
    let z = lambda * dt;
    let g = (1.0 + (1.0 - theta) * z) / (1.0 - theta * z);
    let exact = (lambda * t_end).exp();
    let scheme = g.powi(steps as i32);
    let err = |f: f64| {
        t.iter()
            .zip(&t0)
            .map(|(x, x0)| (x - f * x0).abs())
            .fold(0.0, f64::max)
    };
    (err(exact), err(scheme))
}

#[test]
fn theta_method_has_its_amplification_and_order() {
    for op in [OperatorName::TwoFirstDerivatives, OperatorName::Brookshaw] {
        for (theta, order) in [(1.0, 1.0), (0.5, 2.0)] {
            let runs: Vec<(f64, f64)> = [20, 40, 80]
                .iter()
                .map(|&s| run_mode(op, theta, s))
                .collect();
            let errs: Vec<f64> = runs.iter().map(|r| r.0).collect();
            let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
            let own = runs.iter().map(|r| r.1).fold(0.0, f64::max);
            println!(
                "{op} θ = {theta}: errors {errs:?}, observed orders {orders:.3?}, max deviation from g^n {own:.1e}"
            );
            // The mode is an exact eigenvector of C⁻¹L on the perfect lattice, so the step
            // multiplies it by g = (1 + (1−θ)λdt)/(1 − θλdt) up to the direct solve's round-off
            // (~ε cond(C − θ dt L) per step, ≤ 80 steps of a well-conditioned system).
            assert!(
                own < 1e-12,
                "{op} θ = {theta}: deviates from g^n by {own:e}"
            );
            for o in orders {
                // Asymptotic order ± 0.1: the next term is O(λ dt) ≤ 0.05 smaller.
                assert!((o - order).abs() < 0.1, "{op} θ = {theta}: order {o}");
            }
        }
    }
}

#[test]
fn crank_nicolson_and_rk2_agree_at_small_dt() {
    let p = prepared(Lattice::Square, 24, 0.2, 5, KernelName::M4, 1.2);
    let op = OperatorName::TwoFirstDerivatives;
    let mut sys = system(&p, op, iso(&p));
    let t0: Vec<f64> = (0..p.set.len())
        .map(|a| (PI * p.set.pos[0][a]).sin() * (PI * p.set.pos[1][a]).cos())
        .collect();
    let limit = 2.0 / estimate(&mut sys, &t0, 80).unwrap().radius;
    let t_end = 40.0 * limit;
    let mut diffs = Vec::new();
    for steps in [400, 800] {
        let dt = t_end / steps as f64;
        let mut a = t0.clone();
        let mut b = t0.clone();
        let mut imp = Implicit::new(&mut sys, &t0, dt, options(0.5)).unwrap();
        let mut ws = explicit::Workspace::new(a.len());
        for _ in 0..steps {
            imp.step(&mut a).unwrap();
            explicit::step(&mut sys, Integrator::Rk2, &mut b, dt, &mut ws).unwrap();
        }
        let scale = b.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let d = common::max_abs_diff(&a, &b);
        diffs.push(d / scale);
    }
    let ratio = diffs[0] / diffs[1];
    println!("CN vs RK2 at dt = 0.1 / 0.05 of the explicit limit: max relative difference {diffs:?}, ratio {ratio:.2}");
    // Both are second order, so their difference is C dt² + O(dt³): halving dt divides it by
    // 4 up to the next term (|λ dt| ≤ 0.2 for the highest mode: a ±25% band), and it is small.
    assert!(diffs[0] < 1e-3, "CN and RK2 differ by {:e}", diffs[0]);
    assert!((3.0..5.0).contains(&ratio), "difference ratio {ratio}");
}

#[test]
fn steps_of_1e3_and_1e4_times_the_limit_conserve_energy_and_never_grow_l2() {
    let p = prepared(Lattice::Square, 24, 0.2, 3, KernelName::M4, 1.2);
    for (op, solver) in [
        (OperatorName::TwoFirstDerivatives, Solver::Cholesky),
        (OperatorName::Brookshaw, Solver::Cholesky),
        (OperatorName::TwoFirstDerivatives, Solver::Cg),
        (OperatorName::TwoFirstDerivatives, Solver::Amg),
        (OperatorName::Brookshaw, Solver::Amg),
    ] {
        let mut sys = system(&p, op, iso(&p));
        let mut rng = SplitMix64::new(4);
        let t: Vec<f64> = (0..p.set.len()).map(|_| rng.symmetric()).collect();
        let limit = 2.0 / estimate(&mut sys, &t, 80).unwrap().radius;
        // No growth up to 1e4× the explicit limit; 1e3× is where the Jacobi-CG figures were taken.
        for (factor, theta) in [(1e3, 1.0), (1e3, 0.5), (1e4, 1.0), (1e4, 0.5)] {
            let dt = factor * limit;
            let opts = ImplicitOptions {
                theta,
                solver: Some(solver),
                ..ImplicitOptions::default()
            };
            let mut tt = t.clone();
            let mut imp = Implicit::new(&mut sys, &tt, dt, opts).unwrap();
            let e0 = energy(&p, &tt);
            let scale: f64 = tt.iter().zip(&p.set.mass).map(|(x, m)| (m * x).abs()).sum();
            let mut prev = l2(&p, &tt);
            let mut worst_drift = 0.0f64;
            let mut iterations = 0;
            for _ in 0..10 {
                let r = imp.step(&mut tt).unwrap();
                iterations += r.iterations;
                let now = l2(&p, &tt);
                // Backward Euler and CN both have |g| ≤ 1 on λ ≤ 0: the discrete L2 norm in
                // the C inner product cannot grow (to the solve's relative residual).
                assert!(
                    now <= prev * (1.0 + 1e-10),
                    "{op} {solver} θ = {theta}: Σ m T² grew {prev:e} → {now:e}"
                );
                prev = now;
                worst_drift = worst_drift.max((energy(&p, &tt) - e0).abs() / scale);
            }
            println!(
                "{op} {solver} θ = {theta}: dt = {factor:e} × explicit limit, 10 steps, Σ m T drift {worst_drift:.1e} of Σ|m T|, Σ m T² → {prev:.3e}, {iterations} Krylov iterations{}",
                imp.factor_nnz().map_or(String::new(), |f| format!(", factor nnz {f} vs matrix {}", imp.system_matrix().nnz()))
            );
            // 1ᵀL = 0 (symmetric with zero row sums), so 1ᵀC T^{n+1} = 1ᵀ b = 1ᵀC T^n up to the
            // solve's residual, which scales with ‖A‖ ~ 1 + dt ρ = 1 + 2 × factor: round-off
            // (ε‖A‖ ≈ 2e-16 × 2 × factor per step) for Cholesky, 1e-15 × factor over 10 steps;
            // for CG the relative residual tolerance 1e-12 times cond(A) ~ 1 + 2 × factor,
            // summed over 10 steps, with a factor 2 of margin.
            let tol = if solver.iterative() {
                1e-12 * (1.0 + 2.0 * factor) * 10.0 * 2.0
            } else {
                1e-15 * factor
            };
            assert!(
                worst_drift < tol,
                "{op} {solver}: Σ m T drifted by {worst_drift:e}"
            );
        }
    }
}

#[test]
fn backward_euler_with_brookshaw_has_a_maximum_principle() {
    // C − dt L is an M-matrix (positive diagonal, non-positive off-diagonals, A·1 = C·1 > 0),
    // so T^{n+1} = A⁻¹ C T^n is a weighted mean of T^n: no new extremum at any dt.
    let p = prepared(Lattice::Hexagonal, 20, 0.25, 8, KernelName::M4, 1.2);
    let op = OperatorName::Brookshaw;
    let mut sys = system(&p, op, iso(&p));
    let mut t = vec![0.0; p.set.len()];
    t[p.set.len() / 3] = 1.0; // a hot spike
    t[2 * p.set.len() / 3] = -1.0; // and a cold one
    let limit = 2.0 / estimate(&mut sys, &t, 80).unwrap().radius;
    for factor in [0.5, 10.0, 1000.0] {
        let mut tt = t.clone();
        let mut imp = Implicit::new(&mut sys, &tt, factor * limit, options(1.0)).unwrap();
        let (mut hi, mut lo) = (1.0f64, -1.0f64);
        for _ in 0..20 {
            imp.step(&mut tt).unwrap();
            let new_hi = tt.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let new_lo = tt.iter().copied().fold(f64::INFINITY, f64::min);
            // Round-off of the solve: a few ε of max |T| (1e-14 leaves a factor ~50).
            assert!(
                new_hi <= hi + 1e-14 && new_lo >= lo - 1e-14,
                "dt = {factor} × limit: range [{lo}, {hi}] → [{new_lo}, {new_hi}]"
            );
            hi = new_hi;
            lo = new_lo;
        }
        println!("Brookshaw backward Euler at dt = {factor} × explicit limit: after 20 steps T ∈ [{lo:.3e}, {hi:.3e}]");
    }
    // 2FD is not monotone (docs/theory.md §3.4): the same spike undershoots, which the test shows is
    // specific to Brookshaw's M-matrix.
    let mut sys = system(&p, OperatorName::TwoFirstDerivatives, iso(&p));
    let mut tt = vec![0.0; p.set.len()];
    tt[p.set.len() / 3] = 1.0;
    let mut imp = Implicit::new(&mut sys, &tt, 10.0 * limit, options(1.0)).unwrap();
    imp.step(&mut tt).unwrap();
    let lo = tt.iter().copied().fold(f64::INFINITY, f64::min);
    println!("2FD backward Euler, one step of 10 × Brookshaw's limit: min T = {lo:.3e}");
    assert!(lo < 0.0, "2FD expected to undershoot");
}

#[test]
fn automatic_solvers_follow_the_properties() {
    assert_eq!(Solver::automatic(OperatorName::Brookshaw), Solver::Cholesky);
    assert_eq!(
        Solver::automatic(OperatorName::TwoFirstDerivatives),
        Solver::Cholesky
    );
    assert_eq!(
        Solver::automatic(OperatorName::EspanolRevenga),
        Solver::Minres
    );
    assert_eq!(
        Solver::automatic(OperatorName::DirectSecondDerivative),
        Solver::Lu
    );
    // Every solver gives the same backward-Euler step (to its tolerance) where it applies.
    let p = prepared(Lattice::Square, 16, 0.2, 2, KernelName::M4, 1.2);
    let mut rng = SplitMix64::new(1);
    let t0: Vec<f64> = (0..p.set.len()).map(|_| rng.symmetric()).collect();
    for op in [
        OperatorName::EspanolRevenga,
        OperatorName::DirectSecondDerivative,
    ] {
        let mut sys = system(&p, op, iso(&p));
        let solvers: &[Solver] = if op == OperatorName::EspanolRevenga {
            &[Solver::Minres, Solver::Lu, Solver::Cholesky, Solver::Cg]
        } else {
            &[Solver::Lu, Solver::Bicgstab]
        };
        let mut first: Option<Vec<f64>> = None;
        for &solver in solvers {
            let opts = ImplicitOptions {
                solver: Some(solver),
                ..ImplicitOptions::default()
            };
            let mut t = t0.clone();
            let mut imp = Implicit::new(&mut sys, &t, 1e-3, opts).unwrap();
            let r = imp.step(&mut t).unwrap();
            println!(
                "{op} {solver}: residual {:.1e}, {} iterations",
                r.residual, r.iterations
            );
            match &first {
                None => first = Some(t),
                Some(f) => {
                    let d = common::max_abs_diff(f, &t);
                    // Krylov tolerance 1e-12 × cond(A) (≈ 1 + dt ρ, small here).
                    assert!(d < 1e-9, "{op}: {solver} differs by {d:e}");
                }
            }
        }
    }
}

#[test]
fn automatic_choice_falls_back_to_amg_when_the_factor_would_fill_in() {
    // The automatic SPD choice is Cholesky unless the symbolic analysis predicts a fill
    // (factor entries per entry of A's lower triangle) above `max_fill`. Measured here on a
    // small 3D lattice: the fill is between 1 and the default 200, so the default keeps
    // Cholesky and a limit of 1 (every factor has at least A's entries) switches to AMG-CG,
    // which then gives the same step to its tolerance.
    let p = prepared(Lattice::Cubic, 10, 0.1, 2, KernelName::M4, 1.2);
    let mut sys = system(&p, OperatorName::Brookshaw, iso(&p));
    let mut rng = SplitMix64::new(5);
    let t0: Vec<f64> = (0..p.set.len()).map(|_| rng.symmetric()).collect();
    let dt = 1e-2;
    let mut by_default = Implicit::new(&mut sys, &t0, dt, ImplicitOptions::default()).unwrap();
    assert_eq!(by_default.solver(), Solver::Cholesky);
    let mut t_chol = t0.clone();
    by_default.step(&mut t_chol).unwrap();
    let fill = by_default.factor_nnz().unwrap() as f64
        / ((by_default.system_matrix().nnz() + p.set.len()) / 2) as f64;
    assert!(fill > 1.0 && fill < 200.0, "fill {fill}");
    let tight = ImplicitOptions {
        max_fill: 1.0,
        ..ImplicitOptions::default()
    };
    let mut switched = Implicit::new(&mut sys, &t0, dt, tight).unwrap();
    assert_eq!(switched.solver(), Solver::Amg);
    let mut t_cg = t0.clone();
    let r = switched.step(&mut t_cg).unwrap();
    assert!(r.iterations > 0);
    let d = common::max_abs_diff(&t_chol, &t_cg);
    // CG to relative residual 1e-12, cond(A) ≈ 1 + dt ρ (small here): 1e-9 leaves margin.
    assert!(d < 1e-9, "Cholesky and CG steps differ by {d:e}");
    // An explicit choice is never overridden.
    let forced = ImplicitOptions {
        solver: Some(Solver::Cholesky),
        max_fill: 1.0,
        ..ImplicitOptions::default()
    };
    assert_eq!(
        Implicit::new(&mut sys, &t0, dt, forced).unwrap().solver(),
        Solver::Cholesky
    );
}

#[test]
fn espanol_revenga_growth_is_flagged_and_failures_name_the_solver() {
    // Strongly anisotropic ER has growing modes (docs/theory.md §3.2): on the square lattice with
    // K = x̂x̂ᵀ, λ₊ ≈ +20 against λ_min ≈ −370 (measured with 200 Lanczos steps).
    let p = prepared(Lattice::Square, 20, 0.0, 0, KernelName::M4, 1.2);
    let k = Conductivity::constant_tensor(p.set.len(), field_aligned(1.0, 0.0, [1.0, 0.0, 0.0], 2))
        .unwrap();
    let mut sys = system(&p, OperatorName::EspanolRevenga, k);
    let mut rng = SplitMix64::new(3);
    let t0: Vec<f64> = (0..p.set.len()).map(|_| rng.symmetric()).collect();
    let probe = Implicit::new(&mut sys, &t0, 1e-6, options(1.0)).unwrap();
    let lp = probe
        .lambda_plus()
        .expect("ER with b bᵀ has a growing mode");
    assert!(!probe.near_singular());
    // At dt = 1/λ₊ backward Euler's matrix is (nearly) singular: flagged.
    let mut at = Implicit::new(&mut sys, &t0, 1.0 / lp, options(1.0)).unwrap();
    assert!(at.near_singular());
    let outcome = at.step(&mut t0.clone());
    println!(
        "ER λ₊ = {lp:.4e}; backward Euler at dt = 1/λ₊ with MINRES: {:?}",
        outcome
            .as_ref()
            .map(|r| (r.iterations, r.residual, r.near_singular))
    );
    // Beyond it C − dt L is indefinite: every solver that needs it definite (Cholesky, CG,
    // AMG-CG) is refused before the first step, with the rule, the figure and a remedy.
    for solver in [Solver::Cholesky, Solver::Cg, Solver::Amg] {
        let opts = ImplicitOptions {
            solver: Some(solver),
            ..ImplicitOptions::default()
        };
        let err = match Implicit::new(&mut sys, &t0, 3.0 / lp, opts) {
            Ok(_) => panic!("{solver} accepted an indefinite system"),
            Err(e) => e.to_string(),
        };
        println!("{err}");
        assert!(
            err.contains(&format!("{solver} needs C − θ dt L positive definite"))
                && err.contains("use minres or lu"),
            "{err}"
        );
        // Below the bound each takes the step.
        let opts = ImplicitOptions {
            solver: Some(solver),
            ..ImplicitOptions::default()
        };
        let mut imp = Implicit::new(&mut sys, &t0, 0.5 / lp, opts).unwrap();
        imp.step(&mut t0.clone()).unwrap();
    }
    // An iteration limit too small: CG says it did not converge, with its residual.
    let mut sys = system(&p, OperatorName::TwoFirstDerivatives, iso(&p));
    let opts = ImplicitOptions {
        solver: Some(Solver::Cg),
        max_iterations: 3,
        ..ImplicitOptions::default()
    };
    let mut imp = Implicit::new(&mut sys, &t0, 1.0, opts).unwrap();
    let err = imp.step(&mut t0.clone()).unwrap_err().to_string();
    println!("{err}");
    assert!(
        err.contains("CG") && err.contains("not converged") && err.contains("residual"),
        "{err}"
    );
}

#[test]
fn porous_medium_steps_converge_by_picard() {
    let p = prepared(Lattice::Square, 20, 0.0, 0, KernelName::M4, 1.2);
    let mut sys = Diffusion::new(
        OperatorName::Brookshaw,
        CodePath::Fast,
        &p.set,
        &p.neighbours,
        KernelName::M4,
        ConductivitySource::Nonlinear(NonlinearK::PorousMedium { eta: 1.0 }),
        1.0,
        None,
    );
    let t0: Vec<f64> = (0..p.set.len())
        .map(|a| {
            let r2 = p.set.pos[0][a].powi(2) + p.set.pos[1][a].powi(2);
            0.1 + (-r2 / 0.05).exp()
        })
        .collect();
    let limit = 2.0 / estimate(&mut sys, &t0, 60).unwrap().radius;
    let mut t = t0.clone();
    let mut imp = Implicit::new(&mut sys, &t, 20.0 * limit, options(1.0)).unwrap();
    let e0 = energy(&p, &t);
    let mut picard = Vec::new();
    for _ in 0..5 {
        let r = imp.step(&mut t).unwrap();
        picard.push(r.picard_iterations);
    }
    let drift = (energy(&p, &t) - e0).abs() / e0;
    let hi = t.iter().copied().fold(0.0, f64::max);
    let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
    println!("porous medium, Brookshaw, backward Euler at 20 × explicit limit: Picard iterations {picard:?}, Σ m T drift {drift:.1e}, T ∈ [{lo:.3}, {hi:.3}]");
    // Each converged Picard iterate solves a conservative linear system exactly: Σ m T is kept
    // to round-off; the M-matrix keeps T inside its initial range.
    assert!(drift < 1e-12);
    assert!(hi <= 1.1 + 1e-12 && lo >= 0.1 - 1e-12);
    assert!(picard.iter().all(|&k| k > 1 && k < 50));
}

#[test]
fn a_step_of_another_length_solves_its_own_system() {
    // The stepper keeps C − θ dt L for its first dt only: a step of dt' (cut to land on a
    // snapshot) solves (1 − r) C + r (C − θ dt L) = C − θ dt' L, r = dt'/dt. It must give what a
    // stepper made for dt' gives, and a step back at dt the stepper's own bits.
    let p = prepared(Lattice::Square, 16, 0.1, 5, KernelName::M4, 1.2);
    let mut rng = SplitMix64::new(9);
    let t0: Vec<f64> = (0..p.set.len()).map(|_| rng.symmetric()).collect();
    for (op, solver) in [
        (OperatorName::TwoFirstDerivatives, Solver::Amg),
        (OperatorName::TwoFirstDerivatives, Solver::Cholesky),
        (OperatorName::Brookshaw, Solver::Cg),
        (OperatorName::DirectSecondDerivative, Solver::Lu),
        (OperatorName::DirectSecondDerivative, Solver::Bicgstab),
    ] {
        let mut sys = system(&p, op, iso(&p));
        let rho = estimate(&mut sys, &t0, 80).unwrap().radius;
        let dt = 100.0 * 2.0 / rho;
        for theta in [1.0, 0.5] {
            let opts = ImplicitOptions {
                theta,
                solver: Some(solver),
                ..ImplicitOptions::default()
            };
            let mut imp = Implicit::new(&mut sys, &t0, dt, opts).unwrap();
            let mut t = t0.clone();
            imp.step(&mut t).unwrap();
            let cut = 0.37 * dt;
            imp.set_dt(cut).unwrap();
            let mut t_cut = t.clone();
            let report = imp.step(&mut t_cut).unwrap();
            // A Krylov solver's preconditioner serves the new system; a factor does not.
            assert_eq!(report.factorised, !solver.iterative(), "{op} {solver}");
            let mut fresh = Implicit::new(&mut sys, &t, cut, opts).unwrap();
            let mut t_fresh = t.clone();
            let own = fresh.step(&mut t_fresh).unwrap();
            let two_norm = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let diff = two_norm(
                &t_cut
                    .iter()
                    .zip(&t_fresh)
                    .map(|(a, b)| a - b)
                    .collect::<Vec<_>>(),
            );
            // Each solve leaves a relative residual ρ_s = ‖b − A'x‖/‖b‖ (reported, recomputed
            // from x), so ‖x − x*‖ ≤ ‖A'⁻¹‖ ρ_s ‖b‖. For Brookshaw and 2FD, L is symmetric
            // negative semi-definite: A' = C − θ dt' L ≥ C gives ‖A'⁻¹‖ ≤ 1/min C, and
            // b = (C + (1 − θ) dt' L) Tⁿ gives ‖b‖ ≤ max C (1 + (1 − θ) dt' ρ) ‖Tⁿ‖ (ρ the
            // spectral radius of C⁻¹L, under-estimated by Lanczos: 10% added). The two
            // solutions differ by at most the sum. The direct operator's L is not symmetric, so
            // there the same bound is an estimate (its cond exceeds the eigenvalue ratio),
            // given a factor 10.
            // C = m c_v with c_v = 1 here.
            let c_ratio = p.set.mass.iter().fold(0.0f64, |m, &x| m.max(x))
                / p.set.mass.iter().fold(f64::INFINITY, |m, &x| m.min(x));
            let growth = 1.0 + (1.0 - theta) * cut * 1.1 * rho;
            let symmetric = op != OperatorName::DirectSecondDerivative;
            let margin = if symmetric { 1.0 } else { 10.0 };
            let bound = margin * (report.residual + own.residual) * c_ratio * growth * two_norm(&t);
            println!("{op} {solver} θ = {theta}: cut step differs from a fresh stepper's by {diff:.1e} in the 2-norm (bound {bound:.1e}; residuals {:.1e}, {:.1e})", report.residual, own.residual);
            assert!(
                diff <= bound,
                "{op} {solver} θ = {theta}: {diff:e} > {bound:e}"
            );
            // Back at dt: the stored matrix itself, so the step is a fresh stepper's bit for
            // bit where it keeps its preconditioner (a direct factor is rebuilt the same way).
            imp.set_dt(dt).unwrap();
            let mut t_back = t_cut.clone();
            imp.step(&mut t_back).unwrap();
            let mut again = Implicit::new(&mut sys, &t_cut, dt, opts).unwrap();
            let mut t_again = t_cut.clone();
            again.step(&mut t_again).unwrap();
            assert_eq!(t_back, t_again, "{op} {solver} θ = {theta}: back at dt");
        }
    }
}
