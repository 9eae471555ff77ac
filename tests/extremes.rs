//! The extremes: anisotropy ratios, conductivity contrast, disorder and neighbour
//! number, tiny particle counts, field scaling, and the tool's detection of growing modes.
#![allow(clippy::needless_range_loop)]

mod common;

use common::prepared;
use sph_diffusion::conductivity::{field_aligned, Conductivity, Mean};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::{pair_diagonal, rate, Context, OperatorName, Rates};
use sph_diffusion::particles::Lattice;
use sph_diffusion::run::{run_in_scratch, run_with_field, Progress, RunOptions};
use sph_diffusion::scene::parse;
use sph_diffusion::setup::Prepared;
use sph_diffusion::step::explicit::{self, Integrator};
use sph_diffusion::step::timestep::estimate;
use sph_diffusion::step::Diffusion;
use sph_diffusion::{CodePath, Error};

fn l2(p: &Prepared, t: &[f64]) -> f64 {
    (0..t.len()).map(|a| p.set.mass[a] * t[a] * t[a]).sum()
}

/// Runs `steps` RK2 steps at 0.9 of the estimated limit; returns (energy drift / Σ m|T|,
/// whether Σ m T² ever grew beyond round-off, final T).
fn evolve(
    p: &Prepared,
    op: OperatorName,
    k: Conductivity,
    t0: Vec<f64>,
    steps: usize,
) -> (f64, bool, Vec<f64>) {
    let mut sys = Diffusion::fixed(op, CodePath::Fast, &p.set, &p.neighbours, KernelName::M4, k);
    let dt = 0.9 * 2.0 / estimate(&mut sys, &t0, 40).unwrap().radius;
    let e0 = sys.energy(&t0);
    let scale: f64 = (0..t0.len()).map(|a| p.set.mass[a] * t0[a].abs()).sum();
    let mut t = t0;
    let mut grew = false;
    let mut prev = l2(p, &t);
    let mut ws = explicit::Workspace::new(t.len());
    for _ in 0..steps {
        explicit::step(&mut sys, Integrator::Rk2, &mut t, dt, &mut ws).unwrap();
        let now = l2(p, &t);
        // SSP-RK2 within its stable step contracts Σ m T² for an NSD operator; round-off
        // of the N-term sum is ~N ε relative.
        grew |= now > prev * (1.0 + 1e-12 * t.len() as f64);
        prev = now;
    }
    ((sys.energy(&t) - e0) / scale, grew, t)
}

#[test]
fn anisotropy_ratios_from_zero_to_one_are_stable_and_conservative() {
    let p = prepared(Lattice::Square, 48, 0.1, 2, KernelName::M4, 1.2);
    let t0: Vec<f64> = (0..p.set.len())
        .map(|a| sph_diffusion::problem::ring::initial(p.set.position(a)))
        .collect();
    for ratio in [0.0, 1e-12, 1.0] {
        let k = Conductivity::azimuthal(&p.set, 1.0, ratio, [0.0, 0.0]).unwrap();
        let (drift, grew, t) = evolve(&p, OperatorName::TwoFirstDerivatives, k, t0.clone(), 200);
        println!(
            "κ⊥/κ∥ = {ratio:e}: energy drift {drift:.2e}, min T {:.4}",
            t.iter().copied().fold(f64::INFINITY, f64::min)
        );
        // Each step conserves Σ m T to ~N ε; 200 steps.
        assert!(drift.abs() < 1e-12, "drift {drift:e}");
        assert!(!grew, "Σ m T² grew with κ⊥/κ∥ = {ratio:e}");
        assert!(t.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn conductivity_contrast_of_1e8_across_an_interface() {
    // Two materials (k = 1 and 1e-8) in a slab; the harmonic mean gives the right interface
    // flux. Brookshaw at its monotone step keeps the extremes; 2FD stays bounded and
    // conservative. The stable step is set by the stiff side, which the estimate must find.
    let p = prepared(Lattice::Square, 32, 0.0, 0, KernelName::M4, 1.2);
    let kv: Vec<f64> = (0..p.set.len())
        .map(|a| if p.set.pos[0][a] < 0.0 { 1.0 } else { 1e-8 })
        .collect();
    let k = Conductivity::isotropic_field(kv, 2, Mean::Harmonic).unwrap();
    let t0: Vec<f64> = (0..p.set.len())
        .map(|a| if p.set.pos[1][a] < 0.0 { 1.0 } else { 0.0 })
        .collect();
    let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &k);
    let diag = pair_diagonal(OperatorName::Brookshaw, &ctx)
        .unwrap()
        .unwrap();
    let dt = 1.0 / diag.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let mut sys = Diffusion::fixed(
        OperatorName::Brookshaw,
        CodePath::Fast,
        &p.set,
        &p.neighbours,
        KernelName::M4,
        k.clone(),
    );
    let mut t = t0.clone();
    let mut ws = explicit::Workspace::new(t.len());
    for _ in 0..300 {
        explicit::step(&mut sys, Integrator::Euler, &mut t, dt, &mut ws).unwrap();
        assert!(
            t.iter().all(|&x| (-1e-14..=1.0 + 1e-14).contains(&x)),
            "Brookshaw left [0, 1]"
        );
    }
    let (drift, grew, _) = evolve(&p, OperatorName::TwoFirstDerivatives, k, t0, 300);
    assert!(
        drift.abs() < 1e-12 && !grew,
        "2FD drift {drift:e}, grew {grew}"
    );
}

#[test]
fn few_and_many_neighbours_and_strong_disorder() {
    for (hfact, jitter) in [(0.9, 0.0), (0.9, 0.4), (2.5, 0.0), (2.5, 0.4), (1.2, 0.4)] {
        let n = if hfact > 2.0 { 40 } else { 32 };
        let p = prepared(Lattice::Square, n, jitter, 11, KernelName::M4, hfact);
        let k =
            Conductivity::constant_tensor(p.set.len(), field_aligned(1.0, 0.1, [0.6, 0.8, 0.0], 2))
                .unwrap();
        let t0: Vec<f64> = (0..p.set.len())
            .map(|a| (3.0 * p.set.pos[0][a]).sin() + 0.3 * (5.0 * p.set.pos[1][a]).cos())
            .collect();
        let (drift, grew, _) = evolve(&p, OperatorName::TwoFirstDerivatives, k, t0, 100);
        println!(
            "hfact {hfact} jitter {jitter}: {:.1} neighbours, drift {drift:.1e}",
            p.neighbours.mean_count()
        );
        assert!(
            drift.abs() < 1e-12 && !grew,
            "hfact {hfact} jitter {jitter}"
        );
    }
}

#[test]
fn one_two_and_three_particles_give_clear_errors() {
    for n in 1..=3 {
        let text = format!("name = \"tiny\"\ndim = 1\nproblem = \"sine\"\n[particles]\nn = {n}\n");
        let scene = parse("tiny.toml", &text).unwrap();
        match common::try_run(&scene, &format!("tiny_{n}")) {
            Ok(_) => panic!("{n} particles in a periodic box were accepted"),
            Err(e) => {
                let msg = e.to_string();
                println!("{n} particle(s): {msg}");
                assert!(
                    matches!(
                        e,
                        Error::IsolatedParticle { .. }
                            | Error::SupportExceedsBox { .. }
                            | Error::BoxTooNarrow { .. }
                    ) || matches!(&e, Error::Scene(s) if s.key == "kernel.hfact"),
                    "{msg}"
                );
            }
        }
    }
}

#[test]
fn scaling_t_by_powers_of_two_scales_every_rate_exactly() {
    // Multiplying by 2^±500 commutes with rounding (no overflow or underflow at these sizes),
    // so each linear operator's rate must scale bit for bit.
    let p = prepared(Lattice::Hexagonal, 24, 0.3, 4, KernelName::WendlandC4, 1.3);
    let k = Conductivity::constant_tensor(p.set.len(), field_aligned(1.0, 0.2, [0.8, 0.6, 0.0], 2))
        .unwrap();
    let iso = Conductivity::isotropic(p.set.len(), 2, 0.7).unwrap();
    let t: Vec<f64> = (0..p.set.len())
        .map(|a| (4.0 * p.set.pos[0][a]).sin() + p.set.pos[1][a])
        .collect();
    for op in sph_diffusion::operator::OperatorName::ALL {
        let kk = if op == OperatorName::Brookshaw {
            &iso
        } else {
            &k
        };
        let ctx = Context::new(&p.set, &p.neighbours, KernelName::WendlandC4, kk);
        let mut base = Rates::new(t.len());
        rate(op, CodePath::Fast, &ctx, &t, &mut base).unwrap();
        for e in [500, -500] {
            let s = 2f64.powi(e);
            let ts: Vec<f64> = t.iter().map(|x| x * s).collect();
            let mut out = Rates::new(t.len());
            rate(op, CodePath::Fast, &ctx, &ts, &mut out).unwrap();
            for a in 0..t.len() {
                assert_eq!(out.du_dt[a], base.du_dt[a] * s, "{op} 2^{e} particle {a}");
            }
        }
    }
}

#[test]
fn a_step_of_1e8_in_t_stays_bounded() {
    let p = prepared(Lattice::Square, 32, 0.2, 8, KernelName::M4, 1.2);
    let t0: Vec<f64> = (0..p.set.len())
        .map(|a| if p.set.pos[0][a] > 0.0 { 1e8 } else { 0.0 })
        .collect();
    let k = Conductivity::isotropic(p.set.len(), 2, 1.0).unwrap();
    let (drift, grew, t) = evolve(&p, OperatorName::TwoFirstDerivatives, k, t0, 100);
    assert!(drift.abs() < 1e-12 && !grew, "drift {drift:e}");
    // 2FD is not monotone: the undershoot is measured, and it must stay a small fraction of the step.
    let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
    println!("step of 1e8: min T after 100 steps {lo:.3e}");
    assert!(lo > -0.1e8, "undershoot {lo:e}");
}

#[test]
fn growing_modes_are_detected_and_reported() {
    // Español–Revenga with K = x̂x̂ on a square lattice (docs/theory.md §3.2, §8) and the direct operator
    // even with K = I on a perfect cubic lattice at h_fact 1.2 (λ_max ≈ +0.22 k/h², docs/theory.md §3.3)
    // have growing modes: a run must say so with the growth figure. 2FD must not warn.
    let cases = [
        ("espanol_revenga", 2, "[[1.0, 0.0], [0.0, 0.0]]", true),
        (
            "direct_second_derivative",
            3,
            "[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
            true,
        ),
        (
            "two_first_derivatives",
            2,
            "[[1.0, 0.0], [0.0, 0.0]]",
            false,
        ),
    ];
    for (op, dim, tensor, warns) in cases {
        let n = if dim == 3 { 12 } else { 24 };
        let text = format!(
            "name = \"g\"\ndim = {dim}\nproblem = \"sine\"\n[particles]\nn = {n}\n[operator]\nname = \"{op}\"\n\
             [conductivity]\ntensor = {tensor}\n[time]\nt_end = 1e-3\n"
        );
        let scene = parse("g.toml", &text).unwrap();
        let mut seen = Vec::new();
        let (summary, _, _) = run_in_scratch(&scene, &format!("grow_{op}"), &mut |w| {
            seen.push(w.to_string())
        })
        .unwrap();
        let warned = seen.iter().any(|w| w.contains("growing modes"));
        println!("{op}: λ_max = {:?}, warned {warned}", summary.lambda_max);
        assert_eq!(warned, warns, "{op}: warnings {seen:?}");
        assert_eq!(
            summary.warnings.iter().any(|w| w.contains("growing modes")),
            warns
        );
        if warns {
            assert!(summary.lambda_max.unwrap() > 0.0);
        }
    }
}

#[test]
fn an_unwritable_output_directory_is_a_clear_error() {
    let file = std::env::temp_dir().join(format!("sphdiff_not_a_dir_{}", std::process::id()));
    std::fs::write(&file, "x").unwrap();
    let scene = parse("w.toml", "name = \"w\"\ndim = 1\nproblem = \"sine\"\n").unwrap();
    let mut progress = |_: &Progress| {};
    let mut warn = |_: &str| {};
    let mut opts = RunOptions {
        out_dir: file.join("out"),
        max_steps: None,
        max_wall: None,
        progress: &mut progress,
        warn: &mut warn,
        resume: false,
        memory_limit: None,
        interrupt: None,
        replace_earlier: false,
    };
    let err = match run_with_field(&scene, &mut opts) {
        Ok(_) => panic!("wrote under a regular file"),
        Err(e) => e,
    };
    let _ = std::fs::remove_file(&file);
    // Bad input, found before anything runs (the admission's probe), naming --out.
    assert!(matches!(err, Error::Scene(_)), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("--out")
            && text.contains("cannot be created")
            && text.contains("is not a directory"),
        "{err}"
    );
}

/// Brookshaw's sine decays to round-off (l1 ~1e-15 by t = 0.6), where Σ m (T − T̄)² wobbles
/// up by a few percent from step to step: that was reported as "brookshaw is not stable
/// here". Below 1e-16 of the initial variance its growth is not reported; a forward-Euler
/// step 11× above its limit (dt = 0.01 against 8.8e-4) still is: its top mode starts at
/// round-off and grows 22× a step, passing the decaying sine within 15 steps.
#[test]
fn round_off_wobble_of_a_decayed_field_is_not_reported_as_growth() {
    let base = "name = \"w\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 24\n[operator]\nname = \"brookshaw\"\n";
    let cases = [
        (format!("{base}[time]\nt_end = 0.6\n"), false),
        (
            format!("{base}[time]\nintegrator = \"euler\"\nt_end = 0.15\ndt = 0.01\n"),
            true,
        ),
    ];
    for (text, grows) in cases {
        let scene = parse("w.toml", &text).unwrap();
        let (summary, _, _) = run_in_scratch(&scene, "wobble", &mut |_| {}).unwrap();
        let reported = summary.warnings.iter().any(|w| w.contains("variance grew"));
        assert_eq!(reported, grows, "{text}: {:?}", summary.warnings);
        if !grows {
            // The field did decay to round-off: the case the floor is for.
            assert!(summary.l1.unwrap() < 1e-12, "l1 {:?}", summary.l1);
        }
    }
}
