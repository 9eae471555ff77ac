//! End-to-end tests of `sphdiff new` and `sphdiff check` through the built binary: every
//! template is a scene `check` accepts, and `check` accepts every fixture and reports its
//! particles and a stable step.

mod common;

use common::cli::*;
#[allow(unused_imports)]
use std::{
    fs,
    path::{Path, PathBuf},
    process::Command,
};

// ---------------------------------------------------------------------------------------
// 1. `sphdiff new`
// ---------------------------------------------------------------------------------------

/// Every template `new` prints for a supported (preset, dim) is a scene `check` accepts,
/// and it is the scene asked for: `check` reports that preset in that dimension.
#[test]
fn new_prints_a_scene_check_accepts_for_every_preset_and_dimension() {
    let dir = TempDir::new("new");
    for (problem, dims) in PRESETS {
        for &dim in dims {
            let d = dim.to_string();
            let new = sphdiff(dir.path(), &["new", problem, "--dim", &d]);
            assert_ok(&format!("sphdiff new {problem} --dim {dim}"), &new);
            assert!(new.stderr.is_empty(), "new {problem}: {}", new.stderr);
            let scene = dir.write(&format!("{problem}_{dim}.toml"), &new.stdout);
            let check = sphdiff(dir.path(), &["check", utf8(&scene)]);
            assert_ok(&format!("check of `new {problem} --dim {dim}`"), &check);
            let want = format!("scene        {problem}_{dim}d ({problem}, {dim}D)");
            assert!(
                check.stdout.lines().any(|l| l == want),
                "check of `new {problem} --dim {dim}` does not report `{want}`:\n{}",
                check.stdout
            );
        }
    }
    // The documented default dimension is 2.
    let default = sphdiff(dir.path(), &["new", "sine"]);
    let two = sphdiff(dir.path(), &["new", "sine", "--dim", "2"]);
    assert_ok("sphdiff new sine", &default);
    assert_eq!(
        default.stdout, two.stdout,
        "`new sine` is not `new sine --dim 2`"
    );
}

/// The template's comment invites switching the stepper: with rkl2 or implicit its live
/// `integrator` line is refused with a message that says to delete it, and once deleted the
/// scene is accepted; the implicit stepper's `solver` and `theta` are in the template as
/// comments that `check` accepts once uncommented.
#[test]
fn a_new_scene_switched_to_another_stepper_says_what_to_delete() {
    let dir = TempDir::new("new-stepper");
    let new = sphdiff(dir.path(), &["new", "ring", "--dim", "2"]);
    assert_ok("sphdiff new ring", &new);
    for stepper in ["rkl2", "implicit"] {
        let switched = new
            .stdout
            .replace(
                "stepper = \"explicit\"",
                &format!("stepper = \"{stepper}\""),
            )
            .replace("# dt = 1e-3 ", "dt = 1.0 ");
        assert_ne!(
            switched, new.stdout,
            "the template's stepper and dt lines moved"
        );
        let scene = dir.write(&format!("{stepper}.toml"), &switched);
        let err =
            assert_bad_input(stepper, &sphdiff(dir.path(), &["check", utf8(&scene)])).to_string();
        assert!(
            err.contains("time.integrator: applies to the explicit stepper only: delete the line"),
            "{stepper}: {err}"
        );
        let mut fixed: String = switched
            .lines()
            .filter(|l| !l.starts_with("integrator"))
            .map(|l| format!("{l}\n"))
            .collect();
        if stepper == "implicit" {
            fixed = fixed
                .replace("# solver = ", "solver = ")
                .replace("# theta = ", "theta = ");
            assert!(
                fixed.contains("\nsolver = ") && fixed.contains("\ntheta = "),
                "{fixed}"
            );
        }
        let scene = dir.write(&format!("{stepper}_fixed.toml"), &fixed);
        assert_ok(
            &format!("check of the {stepper} scene"),
            &sphdiff(dir.path(), &["check", utf8(&scene)]),
        );
    }
}

#[test]
fn new_refuses_ring_and_loops_outside_their_dimensions_and_unknown_problems() {
    let dir = TempDir::new("new-bad");
    // The ring extrudes along z (3D is accepted, above); the loops are 2D only.
    for (problem, dim, needs) in [
        ("ring", "1", "dim = 2 or 3"),
        ("loops", "1", "dim = 2"),
        ("loops", "3", "dim = 2"),
    ] {
        let o = sphdiff(dir.path(), &["new", problem, "--dim", dim]);
        let what = format!("sphdiff new {problem} --dim {dim}");
        let line = assert_bad_input(&what, &o);
        assert!(o.stdout.is_empty(), "{what} printed a scene:\n{}", o.stdout);
        assert!(
            line.contains(&format!("`{problem}`")) && line.contains(needs),
            "{what}: the message should name the problem and the dimension it needs: {line}"
        );
    }
    let o = sphdiff(dir.path(), &["new", "heat_wave"]);
    let line = assert_bad_input("sphdiff new heat_wave", &o);
    assert!(o.stdout.is_empty());
    assert!(
        line.contains("unknown problem `heat_wave`")
            && PRESETS.iter().all(|(p, _)| line.contains(p)),
        "the message should name the problem and list the presets: {line}"
    );
}

#[test]
fn new_refuses_unsupported_dimensions() {
    let dir = TempDir::new("new-dim");
    for dim in ["0", "4"] {
        let o = sphdiff(dir.path(), &["new", "sine", "--dim", dim]);
        let line = assert_bad_input(&format!("sphdiff new sine --dim {dim}"), &o);
        assert!(line.contains("dim"), "{line}");
    }
}

// ---------------------------------------------------------------------------------------
// 2. `sphdiff check` on the fixtures
// ---------------------------------------------------------------------------------------

/// The value after `label` on the line starting with `prefix`.
fn after<'a>(stdout: &'a str, prefix: &str, label: &str) -> Option<&'a str> {
    let line = stdout.lines().find(|l| l.starts_with(prefix))?;
    let rest = &line[line.find(label)? + label.len()..];
    Some(rest.split([' ', ',', ']', ':']).next().unwrap_or(rest))
}

fn parse_f64(s: Option<&str>, what: &str, stdout: &str) -> f64 {
    s.and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {what} in check output:\n{stdout}"))
}

/// Every fixture passes `check`, which reports the particle count the lattice puts in the
/// box and a stable explicit step consistent with the spectrum it prints, and a step count
/// consistent with them. Printed numbers have 5 significant digits (`{:.4e}`), a relative
/// rounding of at most 5e-5 each, hence the 2e-4 tolerances on products and ratios of two
/// or three of them.
#[test]
fn check_accepts_every_fixture_and_reports_particles_and_a_stable_dt() {
    let dir = TempDir::new("check");
    let mut fixtures: Vec<PathBuf> = fs::read_dir(repo().join("fixtures/scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    fixtures.sort();
    assert!(fixtures.len() >= 6, "expected a fixture per preset");
    let tol = 2e-4;
    let mut checks_given_dt = 0;
    let mut settled = 0;
    for path in &fixtures {
        let name = path.display().to_string();
        let scene = parse_toml(&fs::read_to_string(path).unwrap());
        let o = sphdiff(dir.path(), &["check", &name]);
        assert_ok(&format!("check {name}"), &o);
        assert!(o.stderr.is_empty(), "check {name}: {}", o.stderr);
        let out = &o.stdout;

        let n: usize = out
            .lines()
            .find(|l| l.starts_with("particles "))
            .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            .unwrap_or_else(|| panic!("{name}: no particle count:\n{out}"));
        match expected_particles(&scene) {
            Some(want) => assert_eq!(n, want, "{name}: particle count"),
            None => assert!(n > 0, "{name}: no particles"),
        }

        let dt_fe = parse_f64(after(out, "spectrum ", "dt = 2/ρ = "), "stable dt", out);
        let lambda_min = parse_f64(after(out, "spectrum ", "["), "λ_min", out);
        assert!(dt_fe.is_finite() && dt_fe > 0.0, "{name}: dt {dt_fe}");
        assert!(
            (dt_fe * lambda_min.abs() - 2.0).abs() <= 2.0 * tol,
            "{name}: dt = {dt_fe} is not 2/|λ_min| = 2/{}",
            lambda_min.abs()
        );
        assert!(
            !out.contains("growing modes"),
            "{name}: a fixture must be stable:\n{out}"
        );
        // The estimate takes what plan::spectrum_iterations says: its 40 iterations where it
        // sets the step, fewer (12–39) where a Brookshaw or 2FD run is given its dt
        // (explicit, implicit, or RKL2's super-step); check says why.
        let estimate_line = out
            .lines()
            .find(|l| l.trim_start().starts_with("from ") && l.contains(" rate evaluations"))
            .unwrap_or_else(|| panic!("{name}: no estimate line:\n{out}"));
        let evaluations: usize = estimate_line
            .split_whitespace()
            .nth(1)
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{name}: {estimate_line}"));
        let sc = sph_diffusion::scene::load(path).unwrap();
        let full = sph_diffusion::plan::SPECTRUM_ITERATIONS;
        let mut want = sph_diffusion::plan::spectrum_iterations(&sc, sc.operator);
        // An explicit run whose snapshots come well inside the stable step stops at 12: each
        // step is cut to land on one whatever the rest would say (sine_3d, the 3D pulse).
        let settles = sph_diffusion::plan::spectrum_settles_steps(&sc, lambda_min.abs());
        assert_eq!(
            estimate_line.contains("every step is cut to land on a snapshot"),
            settles,
            "{name}: {estimate_line}"
        );
        if settles {
            want = sph_diffusion::plan::SPECTRUM_ITERATIONS_CHECK;
            settled += 1;
        }
        assert_eq!(evaluations, want, "{name}: {estimate_line}");
        assert_eq!(
            estimate_line.contains("time.dt is given"),
            want < full && !settles,
            "{name}: {estimate_line}"
        );
        checks_given_dt += (want < full && !settles) as usize;
        // No fixture is monotone (the model fixtures in fixtures/scenes/models are tested in tests/models.rs), on the reference path or with artificial conductivity, so
        // the cache is on for every explicit and RKL2 fixture and off for the implicit ones.
        let cache = out
            .lines()
            .find(|l| l.starts_with("cache "))
            .unwrap_or_else(|| panic!("{name}: no cache line:\n{out}"));
        let implicit = scene["time"].get("stepper").and_then(|v| v.as_str()) == Some("implicit");
        if implicit {
            assert!(
                cache.contains(" off: the implicit stepper assembles its own matrix"),
                "{name}: {cache}"
            );
        } else {
            assert!(
                cache.contains(" on (automatic") && cache.contains("× faster"),
                "{name}: {cache}"
            );
        }

        let t_end = float(&scene, "time", "t_end").expect("fixtures give t_end");
        let safety = float(&scene, "time", "safety").unwrap_or(0.9);
        let steps = parse_f64(after(out, "stepper ", "about "), "step count", out);
        let stepper = scene["time"].get("stepper").and_then(|v| v.as_str());
        if stepper == Some("rkl2") {
            // s stages of RKL2 are stable for τ ≤ (s² + s − 2)/4 · safety · dt_fe; check
            // reports the smallest such s.
            // The scene's dt, or the default min(t_end/16, every) (src/step/rkl2.rs).
            let every = float(&scene, "output", "every").unwrap();
            let tau = float(&scene, "time", "dt").unwrap_or((t_end / 16.0).min(every));
            let printed = parse_f64(after(out, "stepper ", "super-steps of τ = "), "τ", out);
            assert!(
                (printed / tau - 1.0).abs() <= tol,
                "{name}: τ {printed} is not {tau}"
            );
            let s = parse_f64(after(out, "stepper ", " with "), "stages", out);
            let ratio = tau / (safety * dt_fe);
            let reach = |s: f64| (s * s + s - 2.0) / 4.0;
            assert!(
                s >= 2.0 && reach(s) >= ratio * (1.0 - tol) && reach(s - 1.0) < ratio * (1.0 + tol),
                "{name}: {s} stages for τ/dt = {ratio}"
            );
            assert_eq!(
                steps,
                landed_steps(t_end, every, tau),
                "{name}: super-steps"
            );
        } else {
            let dt = parse_f64(after(out, "stepper ", "steps of dt = "), "step", out);
            // Explicit steps at safety × the stable step; a fixed dt (implicit) is the scene's;
            // snapshots closer than that cut every step to their interval, which is printed.
            let want = float(&scene, "time", "dt").unwrap_or(safety * dt_fe);
            let every = float(&scene, "output", "every").unwrap_or(t_end / 4.0);
            let taken = want.min(every).min(t_end);
            assert!(
                (dt / taken - 1.0).abs() <= tol,
                "{name}: step {dt} is not {taken} (safety {safety} × {dt_fe}, or the scene's dt, within every = {every})"
            );
            // The printed dt is rounded to 5 digits: count with the step the run takes.
            assert_eq!(
                steps,
                landed_steps(t_end, every, want),
                "{name}: {steps} steps of {dt} with snapshots every {every} to t_end = {t_end}"
            );
        }
    }
    // sine_2d_euler_dt_0_95 and _1_05, ring_n128_cn and ring_n128_implicit.
    assert!(
        checks_given_dt >= 4,
        "only {checks_given_dt} fixtures check a given dt"
    );
    // sine_3d and gaussian_pulse_3d (snapshots 0.68 and 0.16 of the stable step apart).
    assert!(
        settled >= 2,
        "only {settled} fixtures stop the estimate at 12"
    );
}

/// `check` measures on the run's own initial field: a particle file's T column (it once used
/// the problem's expression, NaN for a file-only custom scene). The range it prints is the
/// file's, read here independently of the library; a preset prints its own field's range.
#[test]
fn check_uses_the_particle_files_temperature_column() {
    let dir = TempDir::new("check_t0");
    let text = fs::read_to_string(repo().join("fixtures/particles/bump_2d.txt")).unwrap();
    let t: Vec<f64> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.split_whitespace().nth(3)?.parse().ok())
        .collect();
    assert_eq!(t.len(), 1024, "the fixture's 32 × 32 particles");
    let (lo, hi) = t
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    let o = sphdiff(dir.path(), &["check", utf8(&fixture("custom_file"))]);
    assert_ok("check custom_file", &o);
    let line = o
        .stdout
        .lines()
        .find(|l| l.starts_with("initial T"))
        .unwrap_or_else(|| panic!("no initial T line:\n{}", o.stdout));
    assert!(line.contains("particle file's T column"), "{line}");
    // Printed with 7 significant digits: a relative rounding of 5e-7.
    let got_lo = parse_f64(after(&o.stdout, "initial T", "in ["), "T min", &o.stdout);
    let got_hi = parse_f64(after(&o.stdout, "initial T", ", "), "T max", &o.stdout);
    assert!((got_lo - lo).abs() <= 1e-6 * lo.abs(), "{got_lo} vs {lo}");
    assert!((got_hi - hi).abs() <= 1e-6 * hi.abs(), "{got_hi} vs {hi}");
    let o = sphdiff(dir.path(), &["check", utf8(&fixture("sine_2d"))]);
    assert_ok("check sine_2d", &o);
    assert!(
        o.stdout.contains("(the problem's initial field)"),
        "{}",
        o.stdout
    );
}

/// `check` and `run` take their steps from one plan (`plan::StepPlan`), so what `check`
/// announces is what the run takes: the explicit step (printed to 5 digits) is the run's
/// largest step, and RKL2's stage count is the run's (its super-step is not cut on these
/// fixtures, whose snapshot interval is a multiple of it).
#[test]
fn check_announces_the_steps_the_run_takes() {
    for name in ["sine_2d", "ring_rkl2"] {
        let dir = TempDir::new("check_run");
        let scene = fixture(name);
        let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
        assert_ok(name, &o);
        let out = dir.join("out");
        let r = sphdiff(dir.path(), &["run", utf8(&scene), "--out", utf8(&out)]);
        assert_ok(name, &r);
        let summary = read_summary(&out);
        if name.contains("rkl2") {
            let stages = parse_f64(after(&o.stdout, "stepper ", " with "), "stages", &o.stdout);
            assert_eq!(stages, num(&summary, "rkl2_stages"), "{name}: {}", o.stdout);
        } else {
            let dt = parse_f64(
                after(&o.stdout, "stepper ", "steps of dt = "),
                "dt",
                &o.stdout,
            );
            let run_dt = num(&summary, "dt_max");
            assert!(
                (dt / run_dt - 1.0).abs() < 1e-4,
                "{name}: check {dt}, run {run_dt}"
            );
        }
    }
}

/// The scene of the PySPH comparison (BENCHMARKS.md §12) is the run the PySPH script makes:
/// 128² particles, Brookshaw, forward Euler, 656 steps of 0.01/656.
#[test]
fn the_pysph_comparison_scene_takes_pysphs_steps() {
    let dir = TempDir::new("pysph");
    let scene = repo().join("scripts/pysph_sine_2d.toml");
    let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
    assert_ok("check scripts/pysph_sine_2d.toml", &o);
    for want in [
        "particles    16384 on a square lattice",
        "operator     brookshaw (fast path)",
        "stepper      explicit to t = 0.01: about 656 steps of dt = 1.5244e-5",
    ] {
        assert!(
            o.stdout.lines().any(|l| l.starts_with(want)),
            "no `{want}` in:\n{}",
            o.stdout
        );
    }
    let script = fs::read_to_string(repo().join("scripts/pysph_brookshaw.py")).unwrap();
    for want in ["N = 128", "HFACT = 1.2", "T_END = 0.01", "STEPS = 656"] {
        assert!(script.contains(want), "pysph_brookshaw.py lacks `{want}`");
    }
}

/// The steps of length `step` a run takes to `t_end` with a snapshot every `every`, each
/// step that would pass a snapshot cut to land on it: the run loop's own rule, walked step by
/// step (independently of `plan::steps_with_snapshots`, which `check` prints).
fn landed_steps(t_end: f64, every: f64, step: f64) -> f64 {
    let (mut t, mut next, mut n) = (0.0, every.min(t_end), 0.0);
    while t < t_end * (1.0 - 1e-14) {
        let dt = step.min(next - t);
        t = if t + dt >= next * (1.0 - 1e-14) {
            next
        } else {
            t + dt
        };
        if t >= next * (1.0 - 1e-14) {
            next = (next + every).min(t_end);
        }
        n += 1.0;
    }
    n
}

/// `check` gives the run's own warning about a given explicit step: the fixture whose dt is
/// 1.05× the stable step is flagged ("expect growth"), the one at 0.95× is not. It used to be
/// printed by `run` only, the most important warning `check` could give.
#[test]
fn check_warns_of_a_given_step_above_the_stable_one() {
    let dir = TempDir::new("check-dt");
    for (name, warned) in [
        ("sine_2d_euler_dt_1_05", true),
        ("sine_2d_euler_dt_0_95", false),
    ] {
        let path = fixture(name);
        let o = sphdiff(dir.path(), &["check", path.to_str().unwrap()]);
        assert_ok(name, &o);
        assert_eq!(
            o.stdout.contains("is above the stable explicit step")
                && o.stdout.contains("expect growth"),
            warned,
            "{name}:\n{}",
            o.stdout
        );
    }
}

/// A given dt far above the stable step whose every step is cut to closer snapshots
/// (dt = 1 with snapshots every 5e-4, the stable step 4.3e-3) takes only stable steps: no
/// "expect growth" (it was printed beside the warning that every step is cut), while the same
/// dt cut to snapshots every 1e-2, above the limit, is still flagged, with the cut named.
#[test]
fn a_given_step_cut_below_the_stable_one_by_snapshots_is_not_flagged() {
    let dir = TempDir::new("check-cut-dt");
    let base = "name = \"c\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 24\n[time]\nt_end = 0.02\ndt = 1.0\n";
    for (every, warned) in [("5e-4", false), ("0.01", true)] {
        let scene = dir.write("c.toml", &format!("{base}[output]\nevery = {every}\n"));
        let o = sphdiff(dir.path(), &["check", scene.to_str().unwrap()]);
        assert_ok(every, &o);
        assert_eq!(
            o.stdout.contains("expect growth"),
            warned,
            "every = {every}:\n{}",
            o.stdout
        );
        if warned {
            assert!(
                o.stdout.contains("cut to 1e-2 by output.every"),
                "{}",
                o.stdout
            );
        }
    }
}

/// `check` gives the early stop's reason only where the rule stopped the estimate: a 16-particle
/// line's Lanczos iteration ends at 8 on an invariant subspace, with snapshots far apart (review
/// 2026-12-24: it said "every step is cut to land on a snapshot" there), and an Español–Revenga
/// ring with close snapshots keeps all 40 iterations, which find its growing mode.
#[test]
fn check_explains_a_short_estimate_only_where_the_snapshots_settle_it() {
    let dir = TempDir::new("check_settles");
    let scene = |name: &str, body: &str| {
        let path = dir.path().join(format!("{name}.toml"));
        fs::write(&path, format!("name = \"{name}\"\n{body}")).unwrap();
        path
    };
    let line = |stdout: &str| {
        stdout
            .lines()
            .find(|l| l.trim_start().starts_with("from ") && l.contains(" rate evaluations"))
            .unwrap_or_else(|| panic!("no estimate line:\n{stdout}"))
            .to_string()
    };
    let small = scene(
        "small",
        "dim = 1\nproblem = \"sine\"\n[particles]\nn = 16\n[time]\nt_end = 100.0\n[output]\nevery = 1e9\n",
    );
    let o = sphdiff(dir.path(), &["check", utf8(&small)]);
    assert_ok("check small", &o);
    let l = line(&o.stdout);
    assert!(
        l.contains("from 8 rate evaluations") && !l.contains("every step is cut"),
        "{l}"
    );
    let er = scene(
        "er",
        "dim = 2\nproblem = \"ring\"\n[particles]\nn = 16\n[operator]\nname = \"espanol_revenga\"\n[time]\nt_end = 1e-2\n[output]\nevery = 1e-3\n",
    );
    let o = sphdiff(dir.path(), &["check", utf8(&er)]);
    assert_ok("check er", &o);
    assert!(
        line(&o.stdout).contains("from 40 rate evaluations"),
        "{}",
        o.stdout
    );
    assert!(o.stdout.contains("growing modes"), "{}", o.stdout);
}
