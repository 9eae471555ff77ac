//! The iterative solvers for large implicit steps (src/step/implicit/ over
//! crates/sparse): the AMG V-cycle is a symmetric positive definite operator on systems from
//! the assembly, AMG-CG and ILU(0)-BiCGStab reach the direct solvers' steps, the hierarchy is
//! reused while dt stays, results do not depend on the thread count, and failures say what
//! failed.

mod common;

use common::prepared;
use proptest::prelude::*;
use sph_diffusion::conductivity::{field_aligned, Conductivity};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::OperatorName;
use sph_diffusion::particles::{Lattice, SplitMix64};
use sph_diffusion::setup::Prepared;
use sph_diffusion::step::implicit::{
    amg_options, amg_options_for, Implicit, ImplicitOptions, Solver,
};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::Diffusion;
use sph_diffusion::CodePath;
use sph_sparse::AmgOptions;

fn system(p: &Prepared, op: OperatorName, k: Conductivity) -> Diffusion<'_> {
    Diffusion::fixed(op, CodePath::Fast, &p.set, &p.neighbours, KernelName::M4, k)
}

fn iso(p: &Prepared) -> Conductivity {
    Conductivity::isotropic(p.set.len(), p.set.dim(), 1.0).unwrap()
}

fn random(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    (0..n).map(|_| rng.symmetric()).collect()
}

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

fn norm(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// The solver, with AMG coarsened down to 40 unknowns: the small systems of these tests
/// (≤ 2304 unknowns) would otherwise be solved directly on one level, which would test
/// Cholesky rather than the cycle.
fn with(solver: Solver) -> ImplicitOptions {
    ImplicitOptions {
        solver: Some(solver),
        amg: Some({
            // The 3D options in every dimension: their weak couplings dropped (`weak.rs`),
            // so the tests hold the dropped hierarchy to the same bounds in 1D and 2D too.
            let mut o = amg_options(OperatorName::TwoFirstDerivatives, 3);
            o.max_coarse = 40;
            o
        }),
        ..ImplicitOptions::default()
    }
}

/// dt as a multiple of the forward-Euler limit 2/ρ of `sys` at `t`.
fn dt_at(sys: &mut Diffusion<'_>, t: &[f64], factor: f64) -> f64 {
    factor * 2.0 / estimate(sys, t, 60).unwrap().radius
}

fn lattice(dim: usize) -> (Lattice, usize) {
    match dim {
        1 => (Lattice::Line, 64),
        2 => (Lattice::Square, 20),
        // Even, so that the lattice's parity patterns are periodic (2FD's null modes).
        _ => (Lattice::Cubic, 10),
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(24),
        ..ProptestConfig::default()
    })]

    /// On C − θ dt L from the assembly (Brookshaw, 2FD; 1D–3D; jitter; isotropic or
    /// field-aligned K with κ_⊥ = 0; dt from the limit to 1e4× it) the V-cycle M⁻¹ is
    /// symmetric, xᵀM⁻¹y = yᵀM⁻¹x, and positive, xᵀM⁻¹x > 0.
    ///
    /// Tolerance: the cycle is a fixed sequence of sparse products and one Cholesky solve,
    /// each exact to a few ε relative to |M⁻¹| |x| (products over ≤ 500 entries per row:
    /// ≤ 500 ε ≈ 1e-13; the coarse solve: ε cond(A_c) ≤ 1e-16 × 1e5). 1e-10 of
    /// ‖x‖ ‖M⁻¹y‖ + ‖y‖ ‖M⁻¹x‖ covers both; an unsymmetric cycle (pre-smoothing only, or
    /// a different pre- and post-smoother) misses it by orders of magnitude.
    #[test]
    fn the_v_cycle_is_symmetric_positive_definite(
        dim in 1usize..=3,
        two_fd in any::<bool>(),
        // Exactly 0 in a third of the cases: there 2FD's parity patterns are null vectors
        // and the hierarchy carries them (multi-vector aggregation).
        jitter in prop_oneof![Just(0.0), 0.0f64..0.3, 0.0f64..0.3],
        aligned in any::<bool>(),
        angle in 0.0f64..std::f64::consts::PI,
        log_factor in 0.0f64..4.0,
        seed in 0u64..1000,
    ) {
        let (l, n) = lattice(dim);
        let p = prepared(l, n, jitter, seed, KernelName::M4, 1.2);
        let op = if two_fd { OperatorName::TwoFirstDerivatives } else { OperatorName::Brookshaw };
        // Brookshaw takes a scalar K only.
        let k = if aligned && dim >= 2 && two_fd {
            let b = [angle.cos(), angle.sin(), 0.0];
            let t = field_aligned(1.0, 0.0, b, dim);
            Conductivity::constant_tensor(p.set.len(), t).unwrap()
        } else {
            iso(&p)
        };
        let mut sys = system(&p, op, k);
        let t0 = random(p.set.len(), seed + 1);
        let dt = dt_at(&mut sys, &t0, 10f64.powf(log_factor));
        let mut imp = Implicit::new(&mut sys, &t0, dt, with(Solver::Amg)).unwrap();
        let mut t = t0.clone();
        imp.step(&mut t).unwrap();
        let h = imp.hierarchy().expect("built by the step");
        let a = imp.system_matrix();
        let x = random(p.set.len(), seed + 2);
        let y = random(p.set.len(), seed + 3);
        let (mut mx, mut my) = (vec![0.0; x.len()], vec![0.0; y.len()]);
        h.apply(a, &x, &mut mx).unwrap();
        h.apply(a, &y, &mut my).unwrap();
        // The cycle keeps its vectors between applications, each written before it is read:
        // x applied again, after y and the step's own cycles, gives the same bits.
        let mut again = vec![0.0; x.len()];
        h.apply(a, &x, &mut again).unwrap();
        prop_assert!(again == mx, "{op} {dim}D: a second application of x differs");
        let asymmetry = (dot(&y, &mx) - dot(&x, &my)).abs();
        let scale = norm(&y) * norm(&mx) + norm(&x) * norm(&my);
        // Near the explicit limit C dominates, no coupling is strong and the cycle is the
        // Chebyshev smoother alone (symmetric too). A coupling is strong when
        // θ dt |L_ab| ≥ ε √(a_aa a_bb), a_aa = C_a + θ dt Σ_b |L_ab|, so it needs dt well past
        // the limit where a row has many neighbours: on the unjittered cubic lattice (56
        // neighbours) Brookshaw's largest coupling reaches ε = 0.08 between 11× and 30×
        // (measured; CI found 11.4× with one level). From 100× on every case here coarsens.
        prop_assert!(h.levels() >= 2 || log_factor < 2.0, "one level only: {:?}", h.level_sizes());
        // Unjittered 2FD far past the limit: the parity patterns are exact null vectors, so
        // the cycle under test is the multi-vector one (2, 8 and 14 vectors measured at
        // 10⁴× in 1D–3D; their quotient is the constant's, ~1e-4 of λ_max at 10⁴×, against
        // the threshold of 1e-3 of λ_max).
        if two_fd && jitter == 0.0 && log_factor >= 3.8 {
            prop_assert!(h.near_null_vectors() > 1, "{dim}D: the parity patterns were dropped");
        }
        prop_assert!(asymmetry <= 1e-10 * scale, "{op} {dim}D: |yᵀM⁻¹x − xᵀM⁻¹y| = {asymmetry:e} of {scale:e}, levels {:?}", h.level_sizes());
        prop_assert!(dot(&x, &mx) > 0.0 && dot(&y, &my) > 0.0, "{op} {dim}D: xᵀM⁻¹x ≤ 0");
    }
}

#[test]
fn amg_cg_reaches_the_cholesky_step_on_every_operator_and_dimension() {
    // Jitter 0 too: there 2FD's hierarchy carries the parity patterns from 1e4× on.
    for (dim, jitter) in [(1, 0.1), (2, 0.1), (3, 0.1), (1, 0.0), (2, 0.0), (3, 0.0)] {
        let (l, n) = lattice(dim);
        let p = prepared(l, n, jitter, 5, KernelName::M4, 1.2);
        for op in [OperatorName::Brookshaw, OperatorName::TwoFirstDerivatives] {
            let mut sys = system(&p, op, iso(&p));
            let t0 = random(p.set.len(), 9);
            for factor in [1.0, 100.0, 1e4] {
                let dt = dt_at(&mut sys, &t0, factor);
                let mut t_chol = t0.clone();
                Implicit::new(&mut sys, &t0, dt, with(Solver::Cholesky))
                    .unwrap()
                    .step(&mut t_chol)
                    .unwrap();
                let mut t_amg = t0.clone();
                let mut imp = Implicit::new(&mut sys, &t0, dt, with(Solver::Amg)).unwrap();
                let r = imp.step(&mut t_amg).unwrap();
                let levels = imp.hierarchy().unwrap().level_sizes();
                let vectors = imp.hierarchy().unwrap().near_null_vectors();
                let diff = t_amg
                    .iter()
                    .zip(&t_chol)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / norm(&t_chol);
                println!(
                    "{dim}D jitter {jitter} {op} dt = {factor:e} × limit: {} iterations, ‖x_amg − x_chol‖/‖x‖ = {diff:.1e}, levels {levels:?}, {vectors} near-null vectors",
                    r.iterations
                );
                // ‖e‖/‖x‖ ≤ cond(A) ‖r‖/‖b‖ with cond(A) ≤ (C_max + θ dt ρ C_max)/C_min ≈
                // 1 + 2 × factor (dt = factor × 2/ρ, C = m nearly uniform; 1.5 for the
                // jittered masses), at the default relative residual 1e-12.
                let bound = 1.5 * (1.0 + 2.0 * factor) * 1e-12;
                assert!(
                    diff <= bound,
                    "{dim}D {op}: AMG-CG differs from Cholesky by {diff:e} (bound {bound:e})"
                );
                // CG stops on its recurrence residual; the recomputed one differs by the
                // round-off of A x, ≤ a few ε cond(A).
                let residual_bound = 1e-12 + 10.0 * f64::EPSILON * (1.0 + 2.0 * factor);
                assert!(
                    r.residual <= residual_bound,
                    "{dim}D {op}: residual {:e}",
                    r.residual
                );
            }
        }
    }
}

/// 2FD's parity patterns are null vectors on an unjittered lattice. At 10⁴× the explicit
/// limit the hierarchy carries them (with the envelopes of the all-axes one) and CG needs
/// far fewer iterations than with constants alone (measured 43 against 264 at 128², 97
/// against 292 at 22³; here see the printout: 47 against 204 at 48², 121 against 298 at
/// 16³). Brookshaw's parity pattern is its highest-energy mode, and on a jittered
/// lattice 2FD's sit where the smoother reaches: both are left out (with the 3D options
/// that `with` uses; a stiff 2D system keeps the jittered ones, the next test).
#[test]
fn the_parity_patterns_join_the_hierarchy_where_they_are_null() {
    let iterations = |dim: usize, side: usize, jitter: f64, op: OperatorName, quotient: f64| {
        let l = if dim == 2 {
            Lattice::Square
        } else {
            Lattice::Cubic
        };
        let p = prepared(l, side, jitter, 3, KernelName::M4, 1.2);
        let mut sys = system(&p, op, iso(&p));
        let t0 = random(p.set.len(), 4);
        let dt = dt_at(&mut sys, &t0, 1e4);
        let mut options = with(Solver::Amg);
        if let Some(amg) = options.amg.as_mut() {
            amg.near_null_quotient = quotient;
        }
        let mut imp = Implicit::new(&mut sys, &t0, dt, options).unwrap();
        let mut t = t0.clone();
        let r = imp.step(&mut t).unwrap();
        (r.iterations, imp.hierarchy().unwrap().near_null_vectors())
    };
    let default = AmgOptions::default().near_null_quotient;
    for (dim, side) in [(2, 48), (3, 16)] {
        let two_fd = OperatorName::TwoFirstDerivatives;
        let (with_parity, kept) = iterations(dim, side, 0.0, two_fd, default);
        let (constants, one) = iterations(dim, side, 0.0, two_fd, 0.0);
        println!("{dim}D 2FD, {side}^{dim}, 1e4× the limit: {with_parity} iterations with the parity patterns ({kept} vectors), {constants} with constants only ({one})");
        // 2^ν − 1 patterns, 2ν envelopes of the all-axes one, and the constant.
        assert_eq!((kept, one), ((1 << dim) + 2 * dim, 1));
        assert!(
            2 * with_parity <= constants,
            "{dim}D: {with_parity} iterations with the parity patterns, {constants} without"
        );
        for (jitter, op) in [(0.0, OperatorName::Brookshaw), (0.1, two_fd)] {
            let (_, kept) = iterations(dim, side, jitter, op, default);
            assert_eq!(kept, 1, "{dim}D {op} jitter {jitter}");
        }
    }
}

/// In 2D a stiff system (about 900× the explicit limit and beyond) keeps 2FD's parity
/// patterns on a jittered lattice too, where they sit at the smoother's lower end
/// (`AmgOptions::stiff_near_null_quotient`): at 10⁴× the hierarchy carries them and CG
/// needs far fewer iterations than with constants alone (1e6 particles: 36 against 67,
/// BENCHMARKS.md §10); at 100× the system is not stiff and the hierarchy is the one of
/// constants. 1D, 3D, Brookshaw and an anisotropic K do not have the rule.
#[test]
fn a_stiff_2d_system_keeps_the_parity_patterns_of_a_jittered_lattice() {
    let p = prepared(Lattice::Square, 48, 0.1, 3, KernelName::M4, 1.2);
    let two_fd = OperatorName::TwoFirstDerivatives;
    let mut sys = system(&p, two_fd, iso(&p));
    let t0 = random(p.set.len(), 4);
    let mut run = |factor: f64, dim: usize, constants_only: bool| {
        let dt = dt_at(&mut sys, &t0, factor);
        let mut amg = amg_options(two_fd, dim);
        amg.max_coarse = 40;
        if constants_only {
            amg.stiff_near_null_quotient = None;
        }
        let options = ImplicitOptions {
            solver: Some(Solver::Amg),
            amg: Some(amg),
            ..ImplicitOptions::default()
        };
        let mut imp = Implicit::new(&mut sys, &t0, dt, options).unwrap();
        let mut t = t0.clone();
        let r = imp.step(&mut t).unwrap();
        (r.iterations, imp.hierarchy().unwrap().near_null_vectors())
    };
    let (patterns, kept) = run(1e4, 2, false);
    let (constants, one) = run(1e4, 2, true);
    println!("2D 2FD, 48², jitter 0.1, 1e4× the limit: {patterns} iterations with the parity patterns ({kept} vectors), {constants} with constants only ({one})");
    // 2^ν − 1 patterns, 2ν envelopes of the all-axes one, and the constant.
    assert_eq!((kept, one), (8, 1));
    assert!(
        3 * patterns <= 2 * constants,
        "{patterns} iterations with the parity patterns, {constants} without"
    );
    assert_eq!(run(100.0, 2, false).1, 1, "100× is not stiff");
    // Only 2FD in 2D with an isotropic K has the rule.
    for (op, dim) in [(two_fd, 1), (two_fd, 3), (OperatorName::Brookshaw, 2)] {
        assert_eq!(
            amg_options(op, dim).stiff_near_null_quotient,
            None,
            "{op} {dim}D"
        );
    }
    let along_x = Conductivity::field_aligned(&p.set, 1.0, 0.0, |_| Some([1.0, 0.0, 0.0])).unwrap();
    assert_eq!(
        amg_options_for(two_fd, 2, &along_x).stiff_near_null_quotient,
        None
    );
    assert_eq!(
        amg_options_for(two_fd, 2, &iso(&p)).stiff_near_null_quotient,
        Some(2.0)
    );
}

#[test]
fn ilu_bicgstab_reaches_the_lu_step_of_the_direct_operator() {
    for dim in 2..=3 {
        let (l, n) = lattice(dim);
        let p = prepared(l, n, 0.1, 6, KernelName::M4, 1.2);
        let op = OperatorName::DirectSecondDerivative;
        let mut sys = system(&p, op, iso(&p));
        let t0 = random(p.set.len(), 11);
        // In 3D the jittered lattice gives the direct operator a growing mode (λ₊ ≈ 5 against
        // ρ ≈ 37 here): past θ dt λ₊ = 1 the system is indefinite and non-symmetric, where
        // BiCGStab (with ILU(0), Jacobi or AMG of the symmetric part alike) diverges and only
        // LU applies; the automatic choice keeps LU there.
        let factors: &[f64] = if dim == 2 { &[1.0, 100.0] } else { &[1.0] };
        for &factor in factors {
            let dt = dt_at(&mut sys, &t0, factor);
            let mut t_lu = t0.clone();
            Implicit::new(&mut sys, &t0, dt, with(Solver::Lu))
                .unwrap()
                .step(&mut t_lu)
                .unwrap();
            let mut t_b = t0.clone();
            let r = Implicit::new(&mut sys, &t0, dt, with(Solver::Bicgstab))
                .unwrap()
                .step(&mut t_b)
                .unwrap();
            let diff = t_b
                .iter()
                .zip(&t_lu)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
                / norm(&t_lu);
            println!("{dim}D direct dt = {factor:e} × limit: BiCGStab {} iterations, differs from LU by {diff:.1e}", r.iterations);
            // As for CG: cond(A) ≈ 1 + 2 × factor times the relative residual 1e-12, with
            // a factor 10 for the non-normal matrix (its cond exceeds the eigenvalue ratio).
            let bound = 10.0 * (1.0 + 2.0 * factor) * 1e-12;
            assert!(
                diff <= bound,
                "{dim}D: BiCGStab differs from LU by {diff:e} (bound {bound:e})"
            );
        }
    }
}

#[test]
fn the_hierarchy_is_built_once_and_serves_every_step_length() {
    let p = prepared(Lattice::Square, 24, 0.1, 2, KernelName::M4, 1.2);
    let mut sys = system(&p, OperatorName::TwoFirstDerivatives, iso(&p));
    let mut t = random(p.set.len(), 3);
    let dt = dt_at(&mut sys, &t, 100.0);
    let mut imp = Implicit::new(&mut sys, &t, dt, with(Solver::Amg)).unwrap();
    assert!(imp.step(&mut t).unwrap().factorised);
    let setup = imp.setup_seconds();
    let at_dt = imp.step(&mut t).unwrap();
    assert!(!at_dt.factorised);
    assert_eq!(imp.setup_seconds(), setup, "no setup while dt stays");
    // Another step length (a step cut to land on a snapshot, or longer): the hierarchy M of
    // A = C − θ dt L preconditions C − θ dt' L = (1 − r) C + r A, r = dt'/dt. Both C and A are
    // SPD with A ≥ C, so (1 − r) C + r A lies between min(r, 1) A and max(r, 1) A, and
    // κ(M⁻¹ A') ≤ max(r, 1/r) κ(M⁻¹ A). No setup, and, as CG's count scales as √κ, an
    // empirical bound of √max(r, 1/r) times the larger of the count at dt and the count with
    // a hierarchy built for dt' (CG's worst-case bound is not a count), plus one.
    for r in [2.0, 0.5] {
        imp.set_dt(r * dt).unwrap();
        let mut t_cut = t.clone();
        let cut = imp.step(&mut t_cut).unwrap();
        assert!(!cut.factorised, "r = {r}: rebuilt");
        assert_eq!(imp.setup_seconds(), setup, "r = {r}: no setup");
        let mut own = Implicit::new(&mut sys, &t, r * dt, with(Solver::Amg)).unwrap();
        let fresh = own.step(&mut t.clone()).unwrap();
        let base = at_dt.iterations.max(fresh.iterations) as f64;
        let bound = (r.max(1.0 / r).sqrt() * base).ceil() as usize + 1;
        println!(
            "r = {r}: {} iterations with the hierarchy of dt, {} with its own, {} at dt (bound {bound})",
            cut.iterations, fresh.iterations, at_dt.iterations
        );
        assert!(
            cut.iterations <= bound,
            "r = {r}: {} > {bound}",
            cut.iterations
        );
    }
    // A sliver (r = 0.01, about the explicit limit): A's hierarchy preconditions a system this
    // close to C poorly (measured 69 iterations on 64², against 16 for Jacobi-CG), so the
    // stepper solves it by Jacobi-CG, with no setup: the same count as a Jacobi-CG stepper
    // made for it, up to the rounding of their products (one iteration, or 10%).
    let r = 0.01;
    imp.set_dt(r * dt).unwrap();
    let sliver = imp.step(&mut t.clone()).unwrap();
    assert!(!sliver.factorised);
    assert_eq!(imp.setup_seconds(), setup, "sliver: no setup");
    let mut jacobi = Implicit::new(&mut sys, &t, r * dt, with(Solver::Cg)).unwrap();
    let own = jacobi.step(&mut t.clone()).unwrap();
    println!(
        "r = {r}: {} iterations (Jacobi-CG on the combined system), {} by a Jacobi-CG stepper",
        sliver.iterations, own.iterations
    );
    let slack = 1.max(own.iterations / 10);
    assert!(
        sliver.iterations.abs_diff(own.iterations) <= slack,
        "sliver: {} against {}",
        sliver.iterations,
        own.iterations
    );
}

#[test]
fn amg_and_bicgstab_steps_are_identical_for_any_thread_count() {
    let jittered = prepared(Lattice::Square, 40, 0.1, 4, KernelName::M4, 1.2);
    // Unjittered at 10⁴×: 2FD's hierarchy carries the parity patterns there.
    let lattice = prepared(Lattice::Square, 40, 0.0, 4, KernelName::M4, 1.2);
    let t0 = random(jittered.set.len(), 8);
    for (p, factor, op, solver) in [
        (
            &jittered,
            100.0,
            OperatorName::TwoFirstDerivatives,
            Solver::Amg,
        ),
        (
            &lattice,
            1e4,
            OperatorName::TwoFirstDerivatives,
            Solver::Amg,
        ),
        (&jittered, 100.0, OperatorName::Brookshaw, Solver::Amg),
        (
            &jittered,
            100.0,
            OperatorName::DirectSecondDerivative,
            Solver::Bicgstab,
        ),
    ] {
        let run = |threads: usize| -> Vec<f64> {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut sys = system(p, op, iso(p));
                let dt = dt_at(&mut sys, &t0, factor);
                let mut imp = Implicit::new(&mut sys, &t0, dt, with(solver)).unwrap();
                let mut t = t0.clone();
                for _ in 0..3 {
                    imp.step(&mut t).unwrap();
                }
                if factor > 100.0 {
                    let vectors = imp.hierarchy().map_or(0, |h| h.near_null_vectors());
                    assert!(vectors > 1, "the parity patterns were dropped");
                }
                t
            })
        };
        let one = run(1);
        for threads in [2, 3] {
            let other = run(threads);
            assert!(
                one.iter()
                    .zip(&other)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{op} {solver} at {factor}×: {threads} threads differ from 1"
            );
        }
    }
}

#[test]
fn failures_name_the_step_solver_iterations_and_residual() {
    // 48² = 2304 particles: more than the 1000 that AMG solves directly on one level.
    let p = prepared(Lattice::Square, 48, 0.1, 2, KernelName::M4, 1.2);
    // AMG on an operator whose system is not SPD is refused before anything is built (the
    // direct operator's is not symmetric; Español–Revenga's only where a growing mode makes
    // it indefinite at the step's dt, tests/implicit.rs, and not with this isotropic K).
    {
        let op = OperatorName::DirectSecondDerivative;
        let mut sys = system(&p, op, iso(&p));
        let t = random(p.set.len(), 1);
        let e = Implicit::new(&mut sys, &t, 1.0, with(Solver::Amg))
            .err()
            .expect("refused");
        assert!(
            e.to_string().contains("symmetric positive definite"),
            "{op}: {e}"
        );
    }
    // A solve stopped by its iteration limit names the step, the solver, the iterations
    // and the residual.
    for (op, solver, name) in [
        (OperatorName::TwoFirstDerivatives, Solver::Amg, "AMG-CG"),
        (
            OperatorName::DirectSecondDerivative,
            Solver::Bicgstab,
            "BiCGStab",
        ),
    ] {
        let mut sys = system(&p, op, iso(&p));
        let mut t = random(p.set.len(), 1);
        let dt = dt_at(&mut sys, &t, 1e3);
        let opts = ImplicitOptions {
            max_iterations: 2,
            ..with(solver)
        };
        let mut imp = Implicit::new(&mut sys, &t, dt, opts).unwrap();
        let e = imp
            .step(&mut t)
            .expect_err("2 iterations cannot reach 1e-12")
            .to_string();
        for part in [
            "step 1",
            name,
            "not converged after 2 iterations",
            "relative residual",
            // and what to change
            "a smaller time.dt",
        ] {
            assert!(e.contains(part), "{op}: `{part}` missing from: {e}");
        }
    }
}

/// CG multiplies by the system matrix through the hierarchy (`Amg::product`): with the 2D
/// options the f32 copy is of A and its 32-bit indices are read with A's values; with the 3D
/// options the copy is of the filtered Ã and A's own product is used (asserted, so a test of
/// the plain product against itself cannot pass for the first). Either way the numbers are
/// A's product bit for bit (the same terms in the same order), so AMG-CG's iterates are those
/// of the plain product; a misplaced index or value would not be. Another matrix of the same
/// size is not read through the copy's indices.
#[test]
fn the_hierarchy_multiplies_by_the_system_matrix_bit_for_bit() {
    for dim in [2, 3] {
        let (lattice, n) = lattice(dim);
        let p = prepared(lattice, n, 0.1, 2, KernelName::M4, 1.2);
        let mut sys = system(&p, OperatorName::TwoFirstDerivatives, iso(&p));
        let mut t = random(p.set.len(), 5);
        let dt = dt_at(&mut sys, &t, 100.0);
        for options_dim in [2, 3] {
            let mut amg = amg_options(OperatorName::TwoFirstDerivatives, options_dim);
            amg.max_coarse = 40;
            let options = ImplicitOptions {
                solver: Some(Solver::Amg),
                amg: Some(amg),
                ..ImplicitOptions::default()
            };
            let mut imp = Implicit::new(&mut sys, &t, dt, options).unwrap();
            imp.step(&mut t).unwrap();
            let (a, h) = (imp.system_matrix(), imp.hierarchy().unwrap());
            // The 2D options keep an f32 copy of A itself; the 3D options' copy is of the
            // filtered Ã (weak couplings dropped), whose indices are not A's.
            assert_eq!(
                h.reads_copy_indices(a),
                options_dim == 2,
                "{dim}D system, {options_dim}D options"
            );
            let x = random(a.nrows(), 7);
            let (mut through, mut plain) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            h.product(a, &x, &mut through);
            a.matvec_transpose(&x, &mut plain);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&through),
                bits(&plain),
                "{dim}D system, {options_dim}D options"
            );
            // The same size, another pattern: a's columns, each with its entries moved to
            // the next row (cyclically), so the column pointers match but not the indices.
            let n = a.nrows();
            let shifted: Vec<(usize, usize, f64)> = (0..n)
                .flat_map(|j| {
                    let (rows, vals) = a.column(j);
                    rows.iter()
                        .zip(vals)
                        .map(move |(&i, &v)| ((i + 1) % n, j, v))
                        .collect::<Vec<_>>()
                })
                .collect();
            let other = sph_sparse::Csc::from_triplets(n, n, &shifted).unwrap();
            assert_eq!(other.col_ptr(), a.col_ptr(), "the column counts stay");
            assert!(!h.reads_copy_indices(&other), "{dim}D, another pattern");
            h.product(&other, &x, &mut through);
            other.matvec_transpose(&x, &mut plain);
            assert_eq!(bits(&through), bits(&plain), "{dim}D, another pattern");
        }
    }
}
