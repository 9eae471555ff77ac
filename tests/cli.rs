//! End-to-end tests of `sphdiff run` through the built binary (`CARGO_BIN_EXE_sphdiff`):
//! `summary.json` with the fields of `run::Summary`, a `.pvd` series listing every `.vtu`
//! written (read back with VTK itself when the CI venv is there), an existing output
//! directory, `--max-steps`/`--max-wall`, and results that do not depend on the thread
//! count. Exit status 0 ok, 1 run failure, 2 bad input. Every child process runs under a
//! 60 s timeout, so a hang fails the test instead of blocking the suite.
//!
//! `cli_new_check.rs` tests `new` and `check`; `cli_bad_input.rs` bad scenes and damaged
//! values; `common/cli.rs` holds the helpers they share.

mod common;

use common::cli::*;
#[allow(unused_imports)]
use std::{
    fs,
    path::{Path, PathBuf},
    process::Command,
};

// ---------------------------------------------------------------------------------------
// 4. `sphdiff run`: summary.json, the .pvd series, VTK read-back
// ---------------------------------------------------------------------------------------

/// The fields of the summary.json contract that every run writes.
const SUMMARY_FIELDS: [&str; 23] = [
    "schema_version",
    "name",
    "dim",
    "n_particles",
    "neighbours_mean",
    "operator",
    "kernel",
    "hfact",
    "stepper",
    "steps",
    "rate_evaluations",
    "dt_min",
    "dt_max",
    "t_end",
    "wall_seconds",
    "energy_initial",
    "energy_final",
    "energy_rel_drift",
    "field_min",
    "field_max",
    "l1",
    "l2",
    "linf",
];

fn run_and_check(fixture_name: &str) {
    let dir = TempDir::new(fixture_name);
    let out = dir.join("out");
    let path = fixture(fixture_name);
    let scene = parse_toml(&fixture_text(fixture_name));
    let o = sphdiff(dir.path(), &["run", utf8(&path), "--out", utf8(&out)]);
    assert_ok(&format!("run {fixture_name}"), &o);
    let s = read_summary(&out);

    for key in SUMMARY_FIELDS {
        assert!(
            s.get(key).is_some_and(|v| !v.is_null()),
            "{fixture_name}: summary.json lacks `{key}` (or it is null):\n{s:#}"
        );
    }
    assert_eq!(s["schema_version"], 1);
    // The time before the first step is part of the run, and the spectrum estimate part of it.
    let (wall, before) = (
        num(&s, "wall_seconds"),
        num(&s, "seconds_before_first_step"),
    );
    let spectrum = num(&s, "spectrum_seconds");
    assert!(
        before > 0.0 && before <= wall && spectrum > 0.0 && spectrum <= before,
        "{fixture_name}: before the first step {before} s, spectrum {spectrum} s, wall {wall} s"
    );
    assert_eq!(s["name"].as_str(), scene["name"].as_str());
    assert_eq!(s["dim"].as_i64(), scene["dim"].as_integer());
    assert_eq!(s["operator"], scene["operator"]["name"].as_str().unwrap());
    assert_eq!(s["kernel"], scene["kernel"]["name"].as_str().unwrap());
    assert_eq!(num(&s, "hfact"), float(&scene, "kernel", "hfact").unwrap());
    assert_eq!(s["stepper"], "explicit(rk2)");
    let n = s["n_particles"].as_u64().unwrap() as usize;
    assert_eq!(
        Some(n),
        expected_particles(&scene),
        "{fixture_name}: n_particles"
    );

    // The run ends exactly at t_end: the last step is clamped to the last output time,
    // which is min(…, t_end).
    let t_end = float(&scene, "time", "t_end").unwrap();
    assert_eq!(num(&s, "t_end"), t_end, "{fixture_name}: t_end reached");
    let steps = s["steps"].as_u64().unwrap() as f64;
    let (dt_min, dt_max) = (num(&s, "dt_min"), num(&s, "dt_max"));
    assert!(steps >= 1.0 && 0.0 < dt_min && dt_min <= dt_max, "{s:#}");
    // Every step, clamped or not, is at most dt_max, and the steps add up to t_end.
    assert!(steps * dt_max >= t_end * (1.0 - 1e-12), "{s:#}");

    // Two first derivatives conserve Σ m c_v T exactly in exact arithmetic (pairwise
    // antisymmetric fluxes). In floating point each RK2 step updates every T twice, each
    // update rounding by ≤ ε|T| (ε = 2.2e-16), so the energy moves by ≤ 2ε Σ m|T| per step
    // (≤ 4ε with the rounding of the flux sums), and each of the two energy sums is off by
    // ≤ nε of Σ m|T|: |drift| ≤ (4 steps + 2n) ε, about 1e-13 for sine_1d (68 steps,
    // 128 particles) and 5e-13 for slab_30deg (48 steps, 1024 particles), below 1e-12 —
    // any real leak (a non-conservative operator) is orders of magnitude larger.
    let budget = (4.0 * steps + 2.0 * n as f64) * f64::EPSILON;
    assert!(budget < 1e-12, "{fixture_name}: 1e-12 is below round-off");
    let drift = num(&s, "energy_rel_drift");
    assert!(
        drift.abs() < 1e-12,
        "{fixture_name}: energy drift {drift:e}"
    );

    // Volume-weighted norms of one error: l1 ≤ l2 (Jensen) ≤ linf. The sums of n terms
    // round by ≤ nε ≈ 2.3e-13 relative for 1024 particles, hence the 1e-12 slack.
    let (l1, l2, linf) = (num(&s, "l1"), num(&s, "l2"), num(&s, "linf"));
    let slack = 1.0 + 1e-12;
    assert!(
        0.0 < l1 && l1 <= l2 * slack && l2 <= linf * slack,
        "{fixture_name}: l1 {l1}, l2 {l2}, linf {linf}"
    );
    assert!(num(&s, "field_min") <= num(&s, "field_max"));

    // The series: the .pvd lists exactly the .vtu files of the directory, at 0, every,
    // 2·every, …, t_end. Output times are accumulated (t += every), each addition rounding
    // by ≤ ε t_end, so the k-th time is within k ε t_end of k·every (4× that allowed); the
    // first is exactly 0 and the last exactly t_end (clamped with min).
    let name = scene["name"].as_str().unwrap();
    let pvd = out.join(format!("{name}.pvd"));
    let entries = pvd_entries(&pvd);
    let every = float(&scene, "output", "every").unwrap();
    let count = (t_end / every).round() as usize + 1;
    assert_eq!(
        entries.len(),
        count,
        "{fixture_name}: snapshots in the .pvd"
    );
    assert_eq!(s["snapshots"].as_u64(), Some(count as u64));
    for (k, (t, _)) in entries.iter().enumerate() {
        let want = (k as f64 * every).min(t_end);
        let tol = 4.0 * k as f64 * f64::EPSILON * t_end;
        assert!(
            (t - want).abs() <= tol,
            "{fixture_name}: snapshot {k} at {t}, expected {want}"
        );
    }
    assert_eq!(entries[0].0, 0.0);
    assert_eq!(entries[count - 1].0, t_end);
    let mut listed: Vec<String> = entries.iter().map(|(_, f)| f.clone()).collect();
    listed.sort();
    let files = listing(&out);
    let vtus: Vec<String> = files
        .iter()
        .filter(|f| f.ends_with(".vtu"))
        .cloned()
        .collect();
    assert_eq!(listed, vtus, "{fixture_name}: .pvd members vs .vtu files");
    // The .vtu files, the .pvd, summary.json and the resume checkpoint.
    assert!(
        files.iter().any(|f| f.ends_with(".checkpoint")),
        "{fixture_name}: no checkpoint"
    );
    assert_eq!(
        files.len(),
        vtus.len() + 3,
        "{fixture_name}: only the .vtu files, the .pvd and summary.json: {files:?}"
    );
    for f in &vtus {
        assert_vtu_complete(&out.join(f), n);
    }

    read_back_with_vtk(&pvd, n, Some(linf));
}

#[test]
fn run_sine_1d_writes_the_summary_and_series_contract() {
    run_and_check("sine_1d");
}

#[test]
fn run_slab_30deg_writes_the_summary_and_series_contract() {
    run_and_check("slab_30deg");
}

// ---------------------------------------------------------------------------------------
// 5. An existing output directory
// ---------------------------------------------------------------------------------------

#[test]
fn existing_non_empty_output_needs_force() {
    let dir = TempDir::new("force");
    let scene = fixture("sine_1d");
    let out = dir.join("out");
    fs::create_dir_all(out.join("sub")).unwrap();
    fs::write(out.join("notes.txt"), "precious").unwrap();
    fs::write(out.join("sub/data.bin"), [0u8, 1, 2]).unwrap();
    let before = contents(dir.path());

    let o = sphdiff(dir.path(), &["run", utf8(&scene), "--out", utf8(&out)]);
    let line = assert_bad_input("run into a non-empty --out", &o);
    assert!(
        line.contains(utf8(&out)) && line.contains("--force"),
        "the message should name the directory and --force: {line}"
    );
    assert_eq!(
        contents(dir.path()),
        before,
        "the refused run changed files"
    );

    let o = sphdiff(
        dir.path(),
        &["run", utf8(&scene), "--out", utf8(&out), "--force"],
    );
    assert_ok("run --force", &o);
    assert!(out.join("summary.json").is_file());
    assert!(out.join("sine_1d.pvd").is_file());
    // --force removes this scene's outputs only, and says what else is there.
    assert_eq!(fs::read(out.join("notes.txt")).unwrap(), b"precious");
    assert!(
        o.stderr.contains("also holds notes.txt, sub"),
        "the run should name what --force left: {}",
        o.stderr
    );

    // An existing but empty directory is not "non-empty": no --force needed.
    let empty = dir.join("empty");
    fs::create_dir_all(&empty).unwrap();
    let o = sphdiff(dir.path(), &["run", utf8(&scene), "--out", utf8(&empty)]);
    assert_ok("run into an empty --out", &o);
    assert!(empty.join("summary.json").is_file());
}

// ---------------------------------------------------------------------------------------
// 6. Limits: --max-steps (and --max-wall)
// ---------------------------------------------------------------------------------------

fn assert_stopped_run_keeps_first_snapshot(limit: &[&str], says: &str) {
    let dir = TempDir::new("limit");
    let out = dir.join("out");
    let scene = fixture("ring");
    let mut args = vec!["run", utf8(&scene), "--out", utf8(&out)];
    args.extend_from_slice(limit);
    let o = sphdiff(dir.path(), &args);
    assert_eq!(o.code, Some(1), "{limit:?}: expected exit 1: {o:?}");
    let first = o.err().lines().next().unwrap_or("");
    assert!(
        first.starts_with("error: ") && first.contains(says),
        "{limit:?}: the message should name the limit (`{says}`): {}",
        o.stderr
    );
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    // The run is incomplete: no summary that could be mistaken for a finished run.
    assert!(
        !out.join("summary.json").exists(),
        "{limit:?}: summary.json written"
    );
    let pvd = out.join("ring.pvd");
    let entries = pvd_entries(&pvd);
    assert!(!entries.is_empty(), "{limit:?}: no snapshot in the .pvd");
    assert_eq!(entries[0].0, 0.0, "{limit:?}: first snapshot time");
    let n = expected_particles(&parse_toml(&fixture_text("ring"))).unwrap();
    assert_vtu_complete(&out.join(&entries[0].1), n);
    read_back_with_vtk(&pvd, n, None);
}

#[test]
fn max_steps_fails_with_exit_1_and_keeps_the_first_snapshot() {
    // 3 steps of ≈0.22 reach t ≈ 0.67, far from the first output at t = 50: only the
    // snapshot at t = 0 exists.
    assert_stopped_run_keeps_first_snapshot(&["--max-steps", "3"], "--max-steps 3");
}

#[test]
fn max_wall_fails_with_exit_1_and_keeps_the_first_snapshot() {
    // Any step takes more than 0 s, so the limit is hit after the first one.
    assert_stopped_run_keeps_first_snapshot(&["--max-wall", "0"], "--max-wall 0");
}

// ---------------------------------------------------------------------------------------
// 7. Thread count does not change results
// ---------------------------------------------------------------------------------------

/// summary.json without its wall-clock and memory fields ([`common::MACHINE_FIELDS`]).
fn summary_without_wall(dir: &Path) -> String {
    common::summary_numbers(&fs::read_to_string(dir.join("summary.json")).unwrap(), &[])
}

#[test]
fn one_and_two_threads_give_bit_identical_results() {
    let dir = TempDir::new("threads");
    // 4096 particles: enough work for rayon to split it between threads.
    let scene = fixture("sine_2d");
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.join(&["out", threads].concat());
        let o = sphdiff(
            dir.path(),
            &[
                "run",
                utf8(&scene),
                "--out",
                utf8(&out),
                "--threads",
                threads,
            ],
        );
        assert_ok(&format!("run --threads {threads}"), &o);
        outs.push(out);
    }
    let (a, b) = (read_summary(&outs[0]), read_summary(&outs[1]));
    for key in ["l1", "l2", "linf", "field_min", "field_max", "energy_final"] {
        let (x, y) = (num(&a, key), num(&b, key));
        assert_eq!(x.to_bits(), y.to_bits(), "{key}: {x:e} vs {y:e}");
    }
    assert_eq!(
        summary_without_wall(&outs[0]),
        summary_without_wall(&outs[1]),
        "summary.json differs beyond wall_seconds"
    );
    let files = listing(&outs[0]);
    assert_eq!(files, listing(&outs[1]));
    assert!(files.iter().filter(|f| f.ends_with(".vtu")).count() >= 2);
    for f in files.iter().filter(|f| !f.ends_with(".json")) {
        let (x, y) = (
            fs::read(outs[0].join(f)).unwrap(),
            fs::read(outs[1].join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between --threads 1 and 2");
    }

    let o = sphdiff(dir.path(), &["run", utf8(&scene), "--threads", "0"]);
    let line = assert_bad_input("--threads 0", &o);
    assert!(line.contains("--threads"), "{line}");
    // Past 16 workers a core, only scheduling grows (10⁵ ran for minutes): refused.
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let many = (16 * cores + 1).to_string();
    let o = sphdiff(dir.path(), &["run", utf8(&scene), "--threads", &many]);
    let line = assert_bad_input("--threads beyond 16 a core", &o);
    assert!(line.contains("16×"), "{line}");
    // The same count through rayon's own variable, which --threads overrides.
    let o = std::process::Command::new(BIN)
        .args(["run", utf8(&scene), "--out", utf8(&dir.path().join("env"))])
        .env("RAYON_NUM_THREADS", &many)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "error: RAYON_NUM_THREADS = {many} is more than 16×"
        )),
        "{err}"
    );
    assert!(!dir.path().join("env").exists());
    // Limits that mean nothing are bad flags, before anything runs (NaN used to mean no
    // limit, −1 to stop after one step, --max-steps 0 to take one step anyway).
    for (flag, value) in [
        ("--max-wall", "nan"),
        ("--max-wall", "-1"),
        ("--max-steps", "0"),
    ] {
        let arg = format!("{flag}={value}");
        let o = sphdiff(dir.path(), &["run", utf8(&scene), &arg]);
        assert_eq!(o.code, Some(2), "{arg}: {}", o.stderr);
        assert!(o.stderr.contains(flag), "{arg}: {}", o.stderr);
    }
}

/// `dt_min` and `dt_max` are the steps actually taken: with snapshots closer than the stable
/// step every step is cut to land on one, and the summary reports those steps (it once
/// reported null for both, and never counted the shortened last step).
#[test]
fn dt_min_and_dt_max_are_the_steps_taken_even_when_every_step_is_cut() {
    let dir = TempDir::new("dt_range");
    // The step of this scene is ≈ 5.4e-4 (0.9 of the stable one; check prints it), the
    // snapshots every 1e-4.
    let scene = set_line(&fixture_text("sine_2d"), "time", "t_end", "t_end = 4e-4");
    let scene = set_line(&scene, "output", "every", "every = 1e-4");
    let path = dir.path().join("cut.toml");
    fs::write(&path, &scene).unwrap();
    let out = dir.path().join("out");
    let o = sphdiff(dir.path(), &["run", utf8(&path), "--out", utf8(&out)]);
    assert_ok("run", &o);
    let s = read_summary(&out);
    let (steps, lo, hi) = (num(&s, "steps"), num(&s, "dt_min"), num(&s, "dt_max"));
    assert_eq!(steps, 4.0, "{s:#}");
    // Each step is next_output − time, 1e-4 to the round-off of the additions (a few ulp).
    for dt in [lo, hi] {
        assert!((dt - 1e-4).abs() < 1e-15, "{dt:e}: {s:#}");
    }
}

/// An implicit run names its solver's preconditioner and setup time in summary.json:
/// `amg` with the hierarchy's levels for AMG-CG, `none` for Cholesky, and both reach the
/// same field (AMG-CG to its tolerance).
#[test]
fn implicit_runs_report_preconditioner_and_setup_seconds() {
    let dir = TempDir::new("amg");
    let mut fields = Vec::new();
    for (solver, preconditioner) in [("amg", "amg"), ("cholesky", "none")] {
        let text = set_line(
            &set_line(
                &fixture_text("ring_n128_implicit"),
                "time",
                "solver",
                &format!("solver = \"{solver}\""),
            ),
            "time",
            "t_end",
            "t_end = 10.0",
        );
        let text = set_line(&text, "particles", "n", "n = 48");
        let text = set_line(&text, "output", "every", "every = 10.0");
        let scene = dir.write(&format!("{solver}.toml"), &text);
        let out = dir.join(solver);
        let o = sphdiff(dir.path(), &["run", utf8(&scene), "--out", utf8(&out)]);
        assert_ok(&format!("run {solver}"), &o);
        let s = read_summary(&out);
        assert_eq!(s["solver"], solver);
        assert_eq!(s["preconditioner"], preconditioner);
        let setup = num(&s, "setup_seconds");
        assert!(
            setup > 0.0 && setup < num(&s, "wall_seconds"),
            "setup {setup}"
        );
        assert!(num(&s, "linear_iterations") >= 5.0, "5 steps");
        if solver == "amg" {
            let levels = s["amg_levels"].as_array().expect("amg_levels");
            assert_eq!(levels[0], 48 * 48);
            // The ring's κ_⊥ = 0 leaves the parity patterns high-energy at dt = 2.
            assert_eq!(s["amg_near_null_vectors"], 1);
        }
        fields.push((num(&s, "l1"), num(&s, "field_min")));
    }
    // 5 backward-Euler steps, each solved to relative residual 1e-12 × cond(A) (≈ 1e2 at
    // dt = 2 on this ring): the error norms agree far below their own size.
    let (a, c) = (fields[0], fields[1]);
    assert!((a.0 - c.0).abs() <= 1e-8 * c.0, "l1 {a:?} vs {c:?}");
    assert!(
        (a.1 - c.1).abs() <= 1e-8 * c.1.abs(),
        "T_min {a:?} vs {c:?}"
    );
}
