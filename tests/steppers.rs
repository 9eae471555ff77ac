//! Time integration: orders of the explicit integrators and RKL2 against the
//! semi-discrete exact solution of a lattice eigenmode (which separates time error from space
//! error), and the spectral-radius estimate against the exact spectrum of a perfect lattice.

mod common;

use common::prepared;
use sph_diffusion::conductivity::{isotropic_tensor, Conductivity};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::lattice_sum::sine_rate;
use sph_diffusion::operator::OperatorName;
use sph_diffusion::particles::Lattice;
use sph_diffusion::setup::Prepared;
use sph_diffusion::step::explicit::{self, Integrator};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::{rkl2, Diffusion};
use sph_diffusion::CodePath;
use std::f64::consts::PI;

fn system(p: &Prepared, op: OperatorName) -> Diffusion<'_> {
    let k = Conductivity::isotropic(p.set.len(), p.set.dim(), 1.0).unwrap();
    Diffusion::fixed(op, CodePath::Fast, &p.set, &p.neighbours, KernelName::M4, k)
}

/// Max error at t_end of each stepper with `steps` steps, against T₀ e^{λ t}.
fn error(op: OperatorName, stepper: &str, steps: usize) -> f64 {
    let p = prepared(Lattice::Line, 32, 0.0, 0, KernelName::M4, 1.2);
    let mut sys = system(&p, op);
    let kx = 2.0 * PI / p.set.domain.len[0];
    let lambda = sine_rate(
        op,
        KernelName::M4,
        Lattice::Line,
        p.lattice.spacing,
        &common::lattice_state(&p),
        &isotropic_tensor(1.0, 1),
        [kx, 0.0, 0.0],
    );
    let t0: Vec<f64> = (0..p.set.len())
        .map(|a| (kx * p.set.pos[0][a]).sin())
        .collect();
    let mut t = t0.clone();
    let t_end = 1.0 / lambda.abs(); // one e-folding
    let dt = t_end / steps as f64;
    let mut ws = explicit::Workspace::new(t.len());
    let mut wr = rkl2::Workspace::new(t.len());
    for _ in 0..steps {
        match stepper {
            "euler" => explicit::step(&mut sys, Integrator::Euler, &mut t, dt, &mut ws).unwrap(),
            "rk2" => explicit::step(&mut sys, Integrator::Rk2, &mut t, dt, &mut ws).unwrap(),
            "ssprk42" => {
                explicit::step(&mut sys, Integrator::SspRk42, &mut t, dt, &mut ws).unwrap()
            }
            // Eight stages for every step size: the same scheme at every resolution.
            _ => rkl2::super_step(&mut sys, &mut t, dt, 8, &mut wr).unwrap(),
        }
    }
    let decay = (lambda * t_end).exp();
    t.iter()
        .zip(&t0)
        .map(|(x, x0)| (x - decay * x0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn integrators_converge_at_their_order() {
    for op in [OperatorName::TwoFirstDerivatives, OperatorName::Brookshaw] {
        for (stepper, order) in [
            ("euler", 1.0),
            ("rk2", 2.0),
            ("ssprk42", 2.0),
            ("rkl2", 2.0),
        ] {
            // Step counts keep every run stable: the mode's λ is far below the spectral
            // radius (for RKL2 with 8 stages τ may be 17.5 forward-Euler limits).
            let errs: Vec<f64> = [200, 400, 800]
                .iter()
                .map(|&n| error(op, stepper, n))
                .collect();
            let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
            println!("{op} {stepper}: errors {errs:?} observed orders {orders:.3?}");
            for o in orders {
                // Asymptotic order ± 0.1: the next term of the error expansion is (λ dt)
                // smaller, λ dt ≤ 5e-3 here.
                assert!(
                    (o - order).abs() < 0.1,
                    "{op} {stepper}: order {o}, expected {order}"
                );
            }
        }
    }
}

/// Every eigenvalue of a perfect periodic lattice is λ(k) on the reciprocal grid.
fn exact_radius(op: OperatorName, p: &Prepared, l: Lattice, n: usize) -> f64 {
    let dim = l.dim();
    let st = common::lattice_state(p);
    let kt = isotropic_tensor(1.0, dim);
    let mut worst = 0.0f64;
    let len = p.set.domain.len;
    let ny = if dim > 1 {
        (len[1] / p.lattice.spacing).round() as i64
    } else {
        1
    };
    for i in 0..n as i64 {
        for j in 0..ny {
            let k = [
                2.0 * PI * i as f64 / len[0],
                if dim > 1 {
                    2.0 * PI * j as f64 / len[1]
                } else {
                    0.0
                },
                0.0,
            ];
            worst =
                worst.max(sine_rate(op, KernelName::M4, l, p.lattice.spacing, &st, &kt, k).abs());
        }
    }
    worst
}

#[test]
fn spectral_radius_estimate_is_close_below_the_exact_one() {
    for (l, n) in [(Lattice::Line, 64), (Lattice::Square, 24)] {
        let p = prepared(l, n, 0.0, 0, KernelName::M4, 1.2);
        for op in [
            OperatorName::TwoFirstDerivatives,
            OperatorName::Brookshaw,
            OperatorName::EspanolRevenga,
        ] {
            let mut sys = system(&p, op);
            let t0 = vec![0.0; p.set.len()];
            let est = estimate(&mut sys, &t0, sph_diffusion::run::SPECTRUM_ITERATIONS).unwrap();
            let exact = exact_radius(op, &p, l, n);
            let ratio = est.radius / exact;
            println!("{l} {op}: Lanczos radius {:.6e}, exact {exact:.6e}, ratio {ratio:.5}, {} evaluations", est.radius, est.evaluations);
            // Ritz values lie inside the spectrum (ratio ≤ 1 up to round-off); 40 Lanczos steps
            // resolve the extreme one to within the 10% that the default safety 0.9 leaves.
            assert!(
                ratio <= 1.0 + 1e-10,
                "{l} {op}: estimate above the spectrum ({ratio})"
            );
            assert!(ratio > 0.97, "{l} {op}: estimate too low ({ratio})");
            // A given step's check takes fewer iterations (plan::spectrum_iterations); its
            // floor must under-estimate the radius by less than the margin within which
            // the run warns that a given dt may be above the limit (measured ≤ 0.85% here).
            let check = sph_diffusion::plan::SPECTRUM_ITERATIONS_CHECK;
            let quick = estimate(&mut sys, &t0, check).unwrap().radius / exact;
            println!("{l} {op}: {check} Lanczos steps give ratio {quick:.5}");
            let margin = sph_diffusion::plan::SPECTRUM_CHECK_MARGIN;
            assert!(
                quick <= ratio + 1e-10 && quick > 1.0 - margin,
                "{l} {op}: {check} iterations give {quick}, {} give {ratio}",
                sph_diffusion::run::SPECTRUM_ITERATIONS
            );
            // Stopped early, the estimate is the shorter one to the bit; told to go on, the
            // full one (the stop is judged once, at its iteration count).
            let mut early = |enough: bool| {
                let judge = move |_: f64| enough;
                let stop = sph_diffusion::step::timestep::EarlyStop {
                    at: check,
                    enough: &judge,
                };
                sph_diffusion::step::timestep::estimate_with(
                    &mut sys,
                    &t0,
                    sph_diffusion::run::SPECTRUM_ITERATIONS,
                    Some(stop),
                )
                .unwrap()
            };
            let (stopped, went_on) = (early(true), early(false));
            assert_eq!(stopped, estimate(&mut sys, &t0, check).unwrap(), "{l} {op}");
            assert_eq!(went_on, est, "{l} {op}");
            // 2FD and Brookshaw have no positive eigenvalue (docs/theory.md §8).
            if op != OperatorName::EspanolRevenga {
                assert!(
                    est.lambda_max <= 1e-10 * exact,
                    "{l} {op}: λ_max = {:e}",
                    est.lambda_max
                );
            }
        }
    }
}

#[test]
fn explicit_step_is_stable_below_and_grows_above_the_limit() {
    let p = prepared(Lattice::Square, 24, 0.2, 3, KernelName::M4, 1.2);
    for op in [OperatorName::TwoFirstDerivatives, OperatorName::Brookshaw] {
        let mut sys = system(&p, op);
        let mut rng = sph_diffusion::particles::SplitMix64::new(9);
        let t0: Vec<f64> = (0..p.set.len()).map(|_| rng.symmetric()).collect();
        let est = estimate(&mut sys, &t0, 80).unwrap();
        for integrator in [Integrator::Euler, Integrator::SspRk42] {
            let limit = integrator.stability_interval() / est.radius;
            let mut peak = |factor: f64| {
                let mut t = t0.clone();
                let mut ws = explicit::Workspace::new(t.len());
                for _ in 0..400 {
                    explicit::step(&mut sys, integrator, &mut t, factor * limit, &mut ws).unwrap();
                }
                t.iter().map(|x| x.abs()).fold(0.0, f64::max)
            };
            let (below, above) = (peak(0.95), peak(1.05));
            let name = integrator.as_str();
            println!("{op} {name}: max |T| after 400 steps at 0.95 / 1.05 of the estimated limit: {below:.3e} / {above:.3e}");
            // Below the limit every mode's amplification is ≤ 1 (Euler: |1 + z| for
            // z ∈ [−1.9, 0]; SSPRK(4,2): 1/4 + 3/4 (1 + z/3)⁴ ∈ [1/4, 1] for z ∈ [−5.7, 0]), so
            // the mass-weighted norm cannot grow, and after 400 steps every mode but the
            // near-constant ones has decayed: max |T| ends far below the start's 1 (measured
            // ≤ 1.6e-2), where growth would give 1e15.
            assert!(below <= 1.0, "{op} {name}: grew at 0.95 of the limit");
            // Above it the top mode grows by |1 − 1.05·2|ⁿ = 1.1⁴⁰⁰ ≈ 4e16 (Euler) or
            // (1/4 + 3/4 · 1.1⁴)ⁿ = 1.35⁴⁰⁰ (SSPRK(4,2); less the estimate's shortfall):
            // anything above 1e3 is unmistakable growth.
            assert!(above > 1e3, "{op} {name}: no growth at 1.05 of the limit");
        }
    }
}

#[test]
fn rkl2_is_stable_far_beyond_the_explicit_limit() {
    let p = prepared(Lattice::Square, 24, 0.2, 3, KernelName::M4, 1.2);
    let mut sys = system(&p, OperatorName::TwoFirstDerivatives);
    let mut rng = sph_diffusion::particles::SplitMix64::new(4);
    let mut t: Vec<f64> = (0..p.set.len()).map(|_| rng.symmetric()).collect();
    let est = estimate(&mut sys, &t, 80).unwrap();
    let dt_fe = 2.0 / est.radius;
    let tau = 200.0 * dt_fe;
    let s = rkl2::stages_for(tau, 0.9 * dt_fe);
    let e0 = sys.energy(&t);
    let l2 = |t: &[f64]| {
        t.iter()
            .zip(&p.set.mass)
            .map(|(x, m)| m * x * x)
            .sum::<f64>()
    };
    let mut prev = l2(&t);
    let mut ws = rkl2::Workspace::new(t.len());
    for _ in 0..10 {
        rkl2::super_step(&mut sys, &mut t, tau, s, &mut ws).unwrap();
        let now = l2(&t);
        assert!(
            now <= prev * (1.0 + 1e-12),
            "Σ m T² grew: {prev:e} → {now:e}"
        );
        prev = now;
    }
    // Each stage conserves Σ m T to round-off; s stages of N terms.
    assert!(
        (sys.energy(&t) - e0).abs() < 1e-12 * t.len() as f64,
        "energy drift"
    );
    println!("RKL2: τ = 200 dt_FE with {s} stages, 10 super-steps, Σ m T² fell to {prev:.3e}");
}

/// A user who sets no RKL2 super-step loses at most 5% of l1 against explicit RK2 (issue 14):
/// the ring (n = 64, t = 200, κ_⊥ = 0, snapshots every 50) with the default super-step
/// min(t_end/16, every) against the explicit run of the same scene. The old default (τ =
/// every, 4 super-steps) lost 41% here; 16 super-steps measure +0.01%.
#[test]
fn the_default_rkl2_super_step_keeps_explicit_accuracy_on_the_ring() {
    let text = std::fs::read_to_string(common::cli::fixture("ring_rkl2")).unwrap();
    let no_dt: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("dt ="))
        .map(|l| format!("{l}\n"))
        .collect();
    let explicit = no_dt.replace("stepper = \"rkl2\"", "stepper = \"explicit\"");
    assert_ne!(explicit, no_dt, "the fixture names its stepper");
    let l1 = |text: &str, tag: &str| {
        let scene = sph_diffusion::scene::parse("ring.toml", text).unwrap();
        let (s, _, _) = sph_diffusion::run::run_in_scratch(&scene, tag, &mut |_| {}).unwrap();
        (s.l1.unwrap(), s.steps)
    };
    let (rkl2_l1, super_steps) = l1(&no_dt, "rkl2_default");
    let (explicit_l1, _) = l1(&explicit, "rkl2_explicit");
    println!("ring n=64: RKL2 default l1 {rkl2_l1:.6e} in {super_steps} super-steps, explicit {explicit_l1:.6e}");
    assert_eq!(super_steps, 16);
    assert!(
        rkl2_l1 <= 1.05 * explicit_l1,
        "RKL2 {rkl2_l1:e} against explicit {explicit_l1:e}"
    );
}

/// SSPRK(4,2) in a whole run: the 30° slab fixture (2D, 2FD, κ_⊥ = 0) to t_end with the
/// default step. Its stable step is three times RK2's (6/ρ against 2/ρ, the same spectrum
/// estimate), so it takes a third of RK2's steps for 4/2 of the evaluations each. Its
/// per-step time error is 9× RK2's at 3× the step (z³/18 against z³/6 at z = 3z_RK2), 3× over
/// the run, so the two agree where the spatial error dominates: on this slab RK2's l1 moves
/// by 2e-5 (relative) from safety 0.9 to 0.2, so 1% is far above the time error of either and
/// far below a broken stage (a wrong weight or stage length changes the answer at first
/// order). (Where the time error shows, as on the sine fixture's 8 steps, SSPRK(4,2)'s l1 is
/// 5% above RK2's.)
#[test]
fn ssprk42_runs_take_a_third_of_rk2_steps_at_the_same_error() {
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/slab_30deg.toml"
    ))
    .unwrap();
    assert!(base.contains("integrator = \"rk2\""));
    let run = |integrator: &str| {
        let src = base.replace(
            "integrator = \"rk2\"",
            &format!("integrator = \"{integrator}\""),
        );
        let sc = sph_diffusion::scene::parse("slab_30deg.toml", &src).unwrap();
        common::try_run(&sc, &format!("slab_30deg_{integrator}"))
            .unwrap()
            .0
    };
    let (rk2, ssp) = (run("rk2"), run("ssprk42"));
    assert_eq!(ssp.stepper, "explicit(ssprk42)");
    let ratio = ssp.dt_stable.unwrap() / rk2.dt_stable.unwrap();
    assert!((ratio - 3.0).abs() < 1e-12, "dt_stable ratio {ratio}");
    println!(
        "slab_30deg: rk2 {} steps, l1 {:e}; ssprk42 {} steps, l1 {:e}",
        rk2.steps,
        rk2.l1.unwrap(),
        ssp.steps,
        ssp.l1.unwrap()
    );
    // A third of the steps, give or take the last step cut to land on each of 4 snapshots.
    let cut = 3 * 4;
    assert!(
        3 * ssp.steps <= rk2.steps + cut && rk2.steps <= 3 * ssp.steps + cut,
        "steps: rk2 {} ssprk42 {}",
        rk2.steps,
        ssp.steps
    );
    let (a, b) = (rk2.l1.unwrap(), ssp.l1.unwrap());
    assert!((a - b).abs() <= 0.01 * a, "l1 rk2 {a:e} ssprk42 {b:e}");
}

/// A monotone SSPRK(4,2) run hands the limiter each stage's own length, dt/3: the 30° slab
/// with `operator.monotone = true` stays in [10, 12], and the limiter clips about what RK2's
/// does at the same stage length (limited fraction 0.089 against RK2's 0.110 at safety 0.9,
/// both with stages of 0.9 · 2/ρ, the second limiter pass offering half of the room left;
/// 0.0201 and 0.0206 when it offered all of it). Counting a stage as the whole step dt would
/// shrink every room three times over (Q^± = m (bound − u)/dt): measured with that mistake
/// (the stages advancing dt/3, the limiter told dt, before the half room), the limited
/// fraction was 0.996 and the l1 0.114, so the bounds 0.3 on the fraction and issue 12's 10%
/// above unlimited 2FD's 0.02541 on l1 (measured 0.00368) catch it.
#[test]
fn monotone_ssprk42_limits_each_stage_for_its_own_length() {
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/slab_30deg.toml"
    ))
    .unwrap()
    .replace("integrator = \"rk2\"", "integrator = \"ssprk42\"")
    .replace("[operator]", "[operator]\nmonotone = true");
    let sc = sph_diffusion::scene::parse("slab_30deg.toml", &base).unwrap();
    let s = common::try_run(&sc, "slab_30deg_ssprk42_monotone")
        .unwrap()
        .0;
    println!(
        "monotone ssprk42 slab: l1 {:e}, limited fraction {:?}, T in [{:?}, {:?}]",
        s.l1.unwrap(),
        s.limited_fraction,
        s.field_min,
        s.field_max
    );
    // The bounds to the round-off of T ≈ 12 over the run's stages.
    assert!(s.field_min.unwrap() >= 10.0 - 1e-12 && s.field_max.unwrap() <= 12.0 + 1e-12);
    let f = s.limited_fraction.unwrap();
    assert!(f > 0.0 && f <= 0.3, "limited fraction {f}");
    assert!(s.l1.unwrap() <= 1.1 * 0.02541, "l1 {:e}", s.l1.unwrap());
}

/// A run ends at its scene's t_end to the bit, however its snapshot times sum: seven of
/// every = 7e-5 sum to 4.899999999999999e-4, where a run stopped and reported that as its end.
#[test]
fn a_run_ends_at_its_t_end_when_its_snapshot_times_do_not_sum_to_it() {
    let scene = sph_diffusion::scene::parse(
        "sum.toml",
        "name = \"sum\"\ndim = 1\nproblem = \"sine\"\n[particles]\nn = 32\n\
         [time]\nt_end = 4.9e-4\n[output]\nevery = 7e-5\n",
    )
    .unwrap();
    let summed = (0..7).fold(0.0, |s, _| s + 7e-5);
    assert!(
        summed < 4.9e-4,
        "the sum must fall short for this test to test anything"
    );
    let (summary, _, _) = common::try_run(&scene, "snapshot_sum").unwrap();
    assert_eq!(summary.t_end, 4.9e-4);
    assert_eq!(summary.snapshots, 8);
}
