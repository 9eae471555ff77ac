//! The physics models of `[physics] model`: radiation with λ = 1/3 is the heat
//! model bit for bit, the limiter keeps |F| < cE, the fast and reference paths agree on the
//! models' coefficients, the monotone stages keep E ≥ 0 and 0 ≤ ε ≤ 1 on rough data while
//! conserving Σ m ξ and Σ m ε, every stepper runs the models, and their summary figures.

mod common;

use common::cli::{
    assert_bad_input, assert_ok, fixture_text, read_back_model_with_vtk, set_line, sphdiff, utf8,
    TempDir,
};
use common::prepared;
use proptest::prelude::*;
use sph_diffusion::conductivity::{Conductivity, Mean};
use sph_diffusion::kernel::KernelName;
use sph_diffusion::operator::{CachedOperator, Context, LimiterBounds, OperatorName, Rates};
use sph_diffusion::particles::{Lattice, SplitMix64};
use sph_diffusion::physics::{Dust, Limiter, Model, Opacity, Radiation, StoppingTime};
use sph_diffusion::setup::Prepared;
use sph_diffusion::step::explicit::{self, Integrator};
use sph_diffusion::step::{timestep, ConductivitySource, Diffusion};
use sph_diffusion::CodePath;

const EPS: f64 = f64::EPSILON;

fn radiation(limiter: Limiter) -> Radiation {
    Radiation {
        c: 3.0,
        opacity: Opacity::constant(2.0),
        limiter,
    }
}

fn dust() -> Dust {
    Dust {
        c_s: 0.7,
        stopping: StoppingTime::Constant(0.4),
    }
}

/// The system of `model` on `p`, as `run::system` builds it: the model's c_v per particle and
/// its coefficient from the field.
fn model_system(p: &Prepared, op: OperatorName, path: CodePath, model: Model) -> Diffusion<'_> {
    let source = match model {
        Model::Radiation(r) => ConductivitySource::Radiation(r),
        Model::Dust(d) => ConductivitySource::Dust(d),
        Model::Heat => unreachable!("heat systems are built with Diffusion::fixed"),
    };
    let mut sys = Diffusion::new(
        op,
        path,
        &p.set,
        &p.neighbours,
        KernelName::M4,
        source,
        1.0,
        None,
    );
    sys.c_v = model.specific_heat(&p.set, 1.0);
    sys.model = model;
    sys
}

fn smooth_field(p: &Prepared, lo: f64, hi: f64) -> Vec<f64> {
    (0..p.set.len())
        .map(|a| {
            let x = p.set.position(a);
            let r2 = x[0] * x[0] + x[1] * x[1];
            lo + (hi - lo) * (-r2 / 0.1).exp()
        })
        .collect()
}

/// D = c/(3κρ) is what the radiation model computes with λ = 1/3, spelled the same, so the
/// two rates must be the same floating-point numbers: every operator, both paths.
#[test]
fn radiation_with_lambda_one_third_is_the_heat_model_with_k_c_over_3_kappa_rho_bit_for_bit() {
    let p = prepared(Lattice::Square, 20, 0.1, 3, KernelName::M4, 1.2);
    let e = smooth_field(&p, 0.1, 1.0);
    let rad = radiation(Limiter::None);
    let k: Vec<f64> = p
        .set
        .rho
        .iter()
        .map(|rho| rad.c / (3.0 * 2.0 * rho))
        .collect();
    let heat_k = Conductivity::isotropic_field(k, 2, Mean::Arithmetic).unwrap();
    for op in [
        OperatorName::Brookshaw,
        OperatorName::EspanolRevenga,
        OperatorName::DirectSecondDerivative,
        OperatorName::TwoFirstDerivatives,
    ] {
        for path in [CodePath::Reference, CodePath::Fast] {
            let mut r = model_system(&p, op, path, Model::Radiation(rad));
            let mut h = Diffusion::fixed(
                op,
                path,
                &p.set,
                &p.neighbours,
                KernelName::M4,
                heat_k.clone(),
            );
            let (mut dr, mut dh) = (vec![0.0; e.len()], vec![0.0; e.len()]);
            r.dtdt(&e, &mut dr).unwrap();
            h.dtdt(&e, &mut dh).unwrap();
            assert_eq!(
                r.rates.du_dt, h.rates.du_dt,
                "{op} {path:?}: dξ/dt differs from the heat rate"
            );
            // dE/dt = ρ dξ/dt: the stepper's field is E.
            for a in 0..e.len() {
                assert_eq!(
                    dr[a],
                    dh[a] / (1.0 / p.set.rho[a]),
                    "{op} {path:?} particle {a}"
                );
            }
        }
    }
}

proptest! {
    /// λ(0) = 1/3 and |F|/(cE) = λR < 1 for every R (λR = (2R + R²)/(6 + 3R + R²)), with
    /// λR → 1 in free streaming; the rounding of λR is a few ε, far inside 1 − λR ≥ 6/R².
    #[test]
    fn the_limited_flux_never_exceeds_c_e(log_r in -12.0f64..7.0, e in 1e-6f64..1e3) {
        let rad = radiation(Limiter::LevermorePomraning);
        prop_assert_eq!(rad.local(1.0, e, 0.0).lambda, 1.0 / 3.0);
        let r = 10f64.powf(log_r);
        let grad = r * 2.0 * e; // κρE = 2E
        let l = rad.local(1.0, e, grad);
        prop_assert!(l.flux_ratio < 1.0, "R = {}: λR = {}", l.r, l.flux_ratio);
        // λ = 1/3 − O(R²) rounds to 1/3 or one ulp around it for R → 0.
        prop_assert!(l.lambda > 0.0 && l.lambda <= (1.0 / 3.0) * (1.0 + 2.0 * EPS));
        if r > 1e5 {
            prop_assert!(1.0 - l.flux_ratio < 4.0 / r, "λR = {} at R = {r}", l.flux_ratio);
        }
    }
}

/// The models' own numbers on the two paths, and with ∇E streamed from 2FD's cache: ∇E
/// (radiation) is the only pass that differs, by reordering; K then differs by δK/K ≤ |dlnλ/dR| δR ≤ 0.2 δR (dlnλ/dR ∈ [−0.2, 0]), and a
/// rate linear in K moves by at most max δK/K of its Σ|terms|, on top of its own reordering
/// bound (2 N_ngb + 64) ε Σ|terms| (the bound of tests/operators.rs).
#[test]
fn fast_and_reference_paths_agree_on_the_models() {
    let p = prepared(Lattice::Square, 24, 0.1, 5, KernelName::M4, 1.2);
    let cases = [
        (
            Model::Radiation(radiation(Limiter::LevermorePomraning)),
            smooth_field(&p, 1e-3, 1.0),
        ),
        (Model::Dust(dust()), {
            let d = dust();
            smooth_field(&p, 0.0, 0.6)
                .iter()
                .zip(&p.set.rho)
                .map(|(&eps, &rho)| d.field(rho, eps))
                .collect()
        }),
    ];
    let n_ngb = p.neighbours.mean_count().ceil();
    for (model, t) in cases {
        let none = Conductivity::isotropic(0, 2, 0.0).unwrap();
        let ctx = Context::new(&p.set, &p.neighbours, KernelName::M4, &none);
        let source =
            model_system(&p, OperatorName::TwoFirstDerivatives, CodePath::Fast, model).conductivity;
        let (k_ref, _) = source
            .evaluate(&ctx, CodePath::Reference, None, &t, &mut Rates::new(0))
            .unwrap();
        let (k_fast, _) = source
            .evaluate(&ctx, CodePath::Fast, None, &t, &mut Rates::new(0))
            .unwrap();
        // ∇E streamed from 2FD's cache (what a cached radiation run uses).
        let unit = Conductivity::isotropic(t.len(), 2, 1.0).unwrap();
        let geometry = Context::new(&p.set, &p.neighbours, KernelName::M4, &unit);
        let cache = CachedOperator::new(OperatorName::TwoFirstDerivatives, &geometry).unwrap();
        let (k_cached, _) = source
            .evaluate(&ctx, CodePath::Fast, Some(&cache), &t, &mut Rates::new(0))
            .unwrap();
        let kr = k_ref.scalar().unwrap().0;
        let mut dk = 0.0f64;
        for k in [&k_fast, &k_cached] {
            let kf = k.scalar().unwrap().0;
            for a in 0..t.len() {
                dk = dk.max(if kr[a] > 0.0 {
                    (kr[a] - kf[a]).abs() / kr[a]
                } else {
                    kf[a].abs()
                });
            }
        }
        assert!(dk < 1e-12, "{}: K differs by {dk:e} relative", model.name());
        for op in [OperatorName::Brookshaw, OperatorName::TwoFirstDerivatives] {
            let mut r = model_system(&p, op, CodePath::Reference, model);
            let mut f = model_system(&p, op, CodePath::Fast, model);
            let mut out = vec![0.0; t.len()];
            r.dtdt(&t, &mut out).unwrap();
            f.dtdt(&t, &mut out).unwrap();
            for a in 0..t.len() {
                let tol = ((2.0 * n_ngb + 64.0) * EPS + dk) * r.rates.magnitude[a];
                let diff = (r.rates.du_dt[a] - f.rates.du_dt[a]).abs();
                assert!(
                    diff <= tol,
                    "{} {op} particle {a}: {diff:e} > {tol:e}",
                    model.name()
                );
            }
        }
    }
}

/// Rough (per-particle random) or smooth initial data, 20 SSP-RK2 steps of the monotone 2FD
/// at 0.9 of the stable step re-estimated as K changes: every step keeps the limiter's
/// variable inside its initial range (its discrete maximum principle), so E ≥ 0 and ε in
/// [0, 1], to round-off, and the conserved Σ m ξ (Σ m ε) moves by round-off only.
///
/// The variable is the model's (`Model::limiter_bounds`). For dust it is ε itself, not the
/// operator's field: T = (ε − 1) ρ c_s² orders like ε only where ρ is uniform, and bounding T
/// let ε reach −4.5e-7 on this jittered set (a denser neighbour pulls dust out of an empty
/// particle). For radiation it is E, the field, whose maximum principle the PDE has: bounding
/// ξ = E/ρ instead let E leave its range where ρ varies (a denser particle reaching its
/// neighbour's ξ: seed 394, rough, took E from 0.9975 to 1.0117).
fn bounded_run(model: Model, rough: bool, seed: u64) -> Result<(), TestCaseError> {
    let p = prepared(Lattice::Square, 16, 0.15, seed, KernelName::M4, 1.2);
    let mut rng = SplitMix64::new(seed);
    let (lo, hi) = match model {
        Model::Radiation(_) => (1e-6, 1.0),
        _ => (0.0, 1.0),
    };
    let primary: Vec<f64> = if rough {
        (0..p.set.len())
            .map(|_| lo + (hi - lo) * 0.5 * (1.0 + rng.symmetric()))
            .collect()
    } else {
        smooth_field(&p, lo, hi)
    };
    let mut t: Vec<f64> = primary
        .iter()
        .zip(&p.set.rho)
        .map(|(&v, &rho)| model.field(rho, v))
        .collect();
    let mut sys = model_system(&p, OperatorName::TwoFirstDerivatives, CodePath::Fast, model);
    sys.monotone = true;
    let bounded = model.limiter_bounds();
    let u_range = |sys: &Diffusion, t: &[f64]| {
        (0..t.len())
            .map(|a| match bounded {
                LimiterBounds::Field => t[a],
                LimiterBounds::Evolved => sys.c_v.at(a) * t[a],
            })
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), u| {
                (l.min(u), h.max(u))
            })
    };
    let (lo0, hi0) = u_range(&sys, &t);
    let energy0 = sys.energy(&t);
    let scale = sys.energy_scale(&t);
    let mut ws = explicit::Workspace::new(t.len());
    let mut dt = 0.0;
    for step in 0..20 {
        if step % 5 == 0 {
            dt = 0.9 * 2.0 / timestep::estimate(&mut sys, &t, 30).unwrap().radius;
        }
        explicit::step(&mut sys, Integrator::Rk2, &mut t, dt, &mut ws).unwrap();
        let (l, h) = u_range(&sys, &t);
        let slack = 64.0 * EPS * (hi0.abs().max(lo0.abs()) + 1.0);
        prop_assert!(
            l >= lo0 - slack && h <= hi0 + slack,
            "{} step {step}: {bounded:?} in [{l:e}, {h:e}] left [{lo0:e}, {hi0:e}]",
            model.name()
        );
        // What the model needs of it: E ≥ 0, 0 ≤ ε ≤ 1.
        let (pl, ph) = sys.primary_range(&t);
        prop_assert!(
            pl >= -slack && (model.name() != "dust" || ph <= 1.0 + slack),
            "{} step {step}: reported field in [{pl:e}, {ph:e}]",
            model.name()
        );
        // Each step adds n terms of size ≤ scale: the sum's round-off is ≤ n ε scale.
        let drift = (sys.energy(&t) - energy0).abs() / scale;
        prop_assert!(
            drift <= (step + 1) as f64 * t.len() as f64 * EPS,
            "drift {drift:e}"
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(std::env::var("PROPTEST_CASES").ok()
        .and_then(|s| s.parse::<u32>().ok()).unwrap_or(32).min(8)))]
    #[test]
    fn monotone_stages_keep_e_positive_and_epsilon_in_bounds(seed in 1u64..1000, rough: bool, radiate: bool) {
        let model = if radiate {
            Model::Radiation(radiation(Limiter::LevermorePomraning))
        } else {
            Model::Dust(dust())
        };
        bounded_run(model, rough, seed)?;
    }
}

fn summary(dir: &TempDir, name: &str) -> serde_json::Value {
    let path = dir.join("out").join("summary.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    serde_json::from_str(&text).unwrap()
}

/// `text` with `extra` sections appended (the fixtures have no [particles], [time] or
/// [output] of their own).
fn with(text: &str, extra: &str) -> String {
    format!("{text}\n{extra}\n")
}

fn run_text(name: &str, text: &str) -> serde_json::Value {
    let dir = TempDir::new("models");
    let scene = dir.write("scene.toml", text);
    let o = sphdiff(
        dir.path(),
        &["run", utf8(&scene), "--out", utf8(&dir.join("out"))],
    );
    assert_ok(name, &o);
    summary(&dir, name)
}

fn number(s: &serde_json::Value, key: &str) -> f64 {
    s[key]
        .as_f64()
        .unwrap_or_else(|| panic!("summary has no number `{key}`: {s}"))
}

/// The radiation front: the limited flux stays below cE (flux_ratio_max < 1) while
/// λ = 1/3 lets it exceed cE at the sharp edge; the limited front's radius (E above
/// cold + 10⁻³ of the jump) moves by at most c t plus 4h on the n = 256 line (the profile is
/// smoothed over the kernel's support 2h, so each of the two front positions is known to 2h;
/// measured excess over c t at t = 0.5: 0.078, 0.039, 0.0078 at n = 128, 256, 512, shrinking
/// faster than h), while plain diffusion sends it further (D = c/(3κρ) = 1/3: √(4Dt ln 10³) ≫ c t).
#[test]
fn the_radiation_front_is_flux_limited_and_moves_no_faster_than_c() {
    let base = with(
        &fixture_text("models/radiation_front_1d"),
        "[particles]\nn = 256\n[time]\nt_end = 0.25\n[output]\nevery = 0.25",
    );
    let start = set_line(&base, "time", "t_end", "t_end = 1e-9");
    let r0 = number(&run_text("front at t = 0", &start), "front_radius");
    let limited = run_text("limited front", &base);
    let plain = run_text(
        "λ = 1/3",
        &set_line(&base, "physics", "c", "c = 1.0\nlimiter = \"none\""),
    );
    let h = 1.2 * 2.0 / 256.0;
    let moved = number(&limited, "front_radius") - r0;
    assert!(number(&limited, "flux_ratio_max") < 1.0, "{limited}");
    assert!(
        moved <= 0.25 + 4.0 * h,
        "the limited front moved {moved} in t = 0.25 (c t = 0.25, h = {h})"
    );
    assert!(
        moved > 0.2,
        "the limited front should stream at nearly c: moved {moved}"
    );
    assert!(number(&plain, "flux_ratio_max") > 1.0, "{plain}");
    assert!(number(&plain, "front_radius") - r0 > 0.25 + h, "{plain}");
    assert_eq!(limited["model"], "radiation");
}

/// Every stepper runs the dust and radiation presets: the errors stay those of explicit RK2
/// up to the steppers' own time error, the field stays in bounds and Σ m ε is conserved.
#[test]
fn rkl2_and_implicit_run_the_models() {
    for fixture in ["models/dust_diffusion_1d", "models/radiation_diffusion_1d"] {
        let text = fixture_text(fixture);
        let explicit = run_text(fixture, &text);
        let l1 = number(&explicit, "l1");
        let rkl2 = run_text(fixture, &with(&text, "[time]\nstepper = \"rkl2\""));
        let dt = if fixture.contains("dust") {
            0.005
        } else {
            0.05
        };
        let implicit_at = |dt: f64| {
            run_text(
                fixture,
                &with(&text, &format!("[time]\nstepper = \"implicit\"\ndt = {dt}")),
            )
        };
        let implicit = implicit_at(dt);
        let halved = implicit_at(dt / 2.0);
        for (label, s) in [
            ("explicit", &explicit),
            ("rkl2", &rkl2),
            ("implicit", &implicit),
        ] {
            assert!(
                number(s, "energy_rel_drift").abs() < 1e-12,
                "{fixture} {label}: {s}"
            );
            // Backward Euler of 2FD has no maximum principle; what it leaves below 0 here is
            // the direct solve's round-off (measured −2.4e-14 for dust).
            assert!(number(s, "field_min") >= -1e-12, "{fixture} {label}: {s}");
            if fixture.contains("dust") {
                assert!(
                    number(s, "field_max") <= 0.5 + 1e-12,
                    "{fixture} {label}: ε above ε₀: {s}"
                );
            }
        }
        // RKL2's default super-step is chosen to lose ≤ 5% of l1 (src/step/rkl2.rs).
        assert!(
            number(&rkl2, "l1") <= 1.05 * l1,
            "{fixture}: rkl2 {rkl2} vs explicit l1 {l1}"
        );
        // Backward Euler is first order: halving dt must about halve what it adds to the
        // explicit run's error (0.6 leaves room for the second-order remainder).
        let (gap, gap_half) = (number(&implicit, "l1") - l1, number(&halved, "l1") - l1);
        assert!(
            gap_half.abs() <= 0.6 * gap.abs(),
            "{fixture}: implicit l1 gap {gap:e} at dt, {gap_half:e} at dt/2"
        );
    }
}

/// A custom dust scene whose expression leaves [0, 1]: `run` stops with exit 2 at
/// `initial.expression`, naming the particle, before writing anything.
#[test]
fn a_dust_fraction_outside_0_1_is_bad_input() {
    let text = "name = \"d\"\ndim = 2\nproblem = \"custom\"\n[physics]\nmodel = \"dust\"\n\
                [initial]\nexpression = \"0.5 - 0.7 * exp(-r^2 / 0.02)\"\n[time]\nt_end = 0.1\n";
    let dir = TempDir::new("dust_bad");
    let scene = dir.write("scene.toml", text);
    let o = sphdiff(
        dir.path(),
        &["run", utf8(&scene), "--out", utf8(&dir.join("out"))],
    );
    let err = assert_bad_input("ε < 0", &o);
    assert!(
        err.contains(":7: initial.expression: ") && err.contains("[0, 1]"),
        "{err}"
    );
    assert!(!dir.join("out").join("summary.json").exists());
}

/// An implicit step of the radiation front whose Picard iteration for K(E) stalls (16× the
/// explicit step: max |ΔE| stops near 2e-8 relative, above the 1e-10 asked) is split in
/// halves instead of failing the run, and the run says so once; it conserves E as a run at
/// a quarter of that step does.
#[test]
fn a_stalled_picard_step_is_split_not_failed() {
    let base = format!(
        "{}[time]\nstepper = \"implicit\"\n[output]\nevery = 0.5\n",
        fixture_text("models/radiation_front_1d")
    );
    let dir = TempDir::new("picard_split");
    let mut summaries = Vec::new();
    for (name, dt) in [("long", "0.03125"), ("short", "0.0078125")] {
        let scene = dir.write(
            &format!("{name}.toml"),
            &set_line(&base, "time", "dt", &format!("dt = {dt}")),
        );
        let out = dir.join(name);
        let o = sphdiff(dir.path(), &["run", utf8(&scene), "--out", utf8(&out)]);
        assert_ok(name, &o);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        summaries.push(summary);
    }
    let warned = |s: &serde_json::Value| {
        s["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|w| w.as_str().unwrap().contains("split it into"))
            .count()
    };
    assert_eq!(warned(&summaries[0]), 1, "{}", summaries[0]);
    assert_eq!(warned(&summaries[1]), 0, "{}", summaries[1]);
    // The substeps are the steps taken: 16 steps of dt reach t = 0.5, and the split ones
    // count each of their substeps, the shortest of which is dt_min.
    let (long, short) = (&summaries[0], &summaries[1]);
    assert!(long["steps"].as_u64().unwrap() > 16, "{long}");
    assert!(long["dt_min"].as_f64().unwrap() <= 0.03125 / 2.0, "{long}");
    assert_eq!(long["dt_max"].as_f64().unwrap(), 0.03125, "{long}");
    assert_eq!(short["steps"].as_u64().unwrap(), 64, "{short}");
    assert_eq!(short["dt_min"].as_f64().unwrap(), 0.0078125, "{short}");
    for s in &summaries {
        // Σ m ξ = Σ V E is conserved by every solve to its round-off.
        assert!(s["energy_rel_drift"].as_f64().unwrap().abs() < 1e-12, "{s}");
    }
}

/// A radiation scene without c: exit 2, naming `physics.c` at the [physics] header.
#[test]
fn radiation_without_c_is_bad_input() {
    let text = fixture_text("models/radiation_front_1d");
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with("c = "))
        .map(|l| format!("{l}\n"))
        .collect();
    let dir = TempDir::new("no_c");
    let scene = dir.write("scene.toml", &text);
    let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
    let err = assert_bad_input("no c", &o);
    let header = text.lines().position(|l| l.trim() == "[physics]").unwrap() + 1;
    assert!(
        err.contains(&format!(":{header}: physics.c: ")) && err.contains("speed of light"),
        "{err}"
    );
}

/// The models' snapshots open in VTK (the reader ParaView uses) with their own arrays, and
/// what the arrays say holds in every snapshot (tests/common/cli.rs `READ_BACK`): on the
/// radiation front, where the limiter works hardest, E = ρξ, 0 < λ ≤ 1/3 and
/// |F|/(cE) = λR ≤ 1; on the dust preset 0 ≤ ε ≤ 1 and the coefficient ε t_s, with the last
/// snapshot's max|error| equal to the summary's linf.
#[test]
fn model_snapshots_read_back_in_vtk_with_their_fields() {
    for (fixture, model, exact) in [
        ("models/radiation_front_1d", "radiation", false),
        ("models/dust_diffusion_2d", "dust", true),
    ] {
        let dir = TempDir::new("models_vtk");
        let scene = dir.write("scene.toml", &fixture_text(fixture));
        let out = dir.join("out");
        let o = sphdiff(dir.path(), &["run", utf8(&scene), "--out", utf8(&out)]);
        assert_ok(fixture, &o);
        let s = summary(&dir, fixture);
        let n = number(&s, "n_particles") as usize;
        let linf = exact.then(|| number(&s, "linf"));
        let name = s["name"].as_str().unwrap().to_string();
        read_back_model_with_vtk(&out.join(format!("{name}.pvd")), n, linf, model, exact);
    }
}

/// A run whose field leaves the model's range says so: unlimited 2FD takes ε below 0 at the
/// coarse 3D dust front (16³ particles: measured −0.026), and the summary's warnings name the field, the
/// range and the cure; the default (monotone) run of the same fixture warns of nothing.
#[test]
fn leaving_the_models_range_is_warned_about() {
    let text = with(
        &fixture_text("models/dust_diffusion_3d"),
        "[particles]\nn = 16",
    );
    let unlimited = run_text("unlimited", &with(&text, "[operator]\nmonotone = false"));
    let warnings = unlimited["warnings"].to_string();
    assert!(number(&unlimited, "field_min") < 0.0, "{unlimited}");
    assert!(
        warnings.contains("epsilon left [0, 1]") && warnings.contains("monotone = true"),
        "{warnings}"
    );
    let limited = run_text("limited", &text);
    // The limiter bounds each stage to round-off (the warning's slack is 1e-12 of ε).
    assert!(number(&limited, "field_min") >= -1e-12, "{limited}");
    assert!(
        !limited["warnings"].to_string().contains("left"),
        "{limited}"
    );
}
