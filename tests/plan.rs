//! Scenes that cannot fit: refused with exit 2 before anything is allocated or
//! written, naming the key and the figures; warnings for what will run but not as meant; the
//! estimates against what the runs measure.

mod common;

use common::process::{bin, temp};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/scenes/{name}.toml"))
}

/// The fixture with `key = value` lines replaced (the key must be in the file) or appended
/// to their section.
fn edited(name: &str, edits: &[(&str, &str, &str)]) -> String {
    let mut text = std::fs::read_to_string(fixture(name)).unwrap();
    for (section, key, value) in edits {
        let mut out = Vec::new();
        let mut current = String::new();
        let mut done = false;
        for line in text.lines() {
            let t = line.trim_start();
            if t.starts_with('[') {
                if current == *section && !done {
                    out.push(format!("{key} = {value}"));
                    done = true;
                }
                current = t
                    .trim_start_matches('[')
                    .split(']')
                    .next()
                    .unwrap()
                    .to_string();
            }
            let is_key = t
                .strip_prefix(key)
                .is_some_and(|r| r.trim_start().starts_with('='));
            if current == *section && is_key && !done {
                out.push(format!("{key} = {value}"));
                done = true;
            } else {
                out.push(line.to_string());
            }
        }
        if !done {
            out.push(format!("[{section}]\n{key} = {value}"));
        }
        text = out.join("\n") + "\n";
    }
    text
}

/// Runs the binary under a 3 GB address-space limit: an attempt to allocate what a refused
/// scene asks for would fail the run (abort), not pass quietly.
fn limited(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 3000000 && exec \"$0\" \"$@\"")
        .arg(bin().get_program())
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    common::process::outcome(o)
}

/// `(section, key, value)` lines to set in a fixture.
type Edits = &'static [(&'static str, &'static str, &'static str)];

struct Refusal {
    what: &'static str,
    fixture: &'static str,
    edits: Edits,
    key: &'static str,
    figures: &'static [&'static str],
}

const REFUSED: &[Refusal] = &[
    Refusal {
        what: "3D n = 100000 (1e15 particles)",
        fixture: "sine_3d",
        edits: &[("particles", "n", "100000")],
        key: "particles.n",
        figures: &["1.0000e15 particles", "of memory", "available"],
    },
    Refusal {
        what: "3D n = 3000 (2.7e10 particles)",
        fixture: "sine_3d",
        edits: &[("particles", "n", "3000")],
        key: "particles.n",
        figures: &["2.7000e10 particles", "TB of memory"],
    },
    Refusal {
        what: "2D n = 10000000 (1e14 particles)",
        fixture: "sine_2d",
        edits: &[("particles", "n", "10000000")],
        key: "particles.n",
        figures: &["1.0000e14 particles"],
    },
    Refusal {
        what: "1D n = 1e8 (the largest n a scene accepts)",
        fixture: "sine_1d",
        edits: &[("particles", "n", "100000000")],
        key: "particles.n",
        figures: &["100000000 particles", "GB of memory"],
    },
    Refusal {
        what: "1D n = the largest integer",
        fixture: "sine_1d",
        edits: &[("particles", "n", "9223372036854775807")],
        key: "particles.n",
        figures: &["from 1 to 1e8"],
    },
    Refusal {
        what: "every = 1e-9 (1e7 snapshots)",
        fixture: "sine_2d",
        edits: &[("output", "every", "1e-9")],
        key: "output.every",
        figures: &["10000001 snapshots", "free under"],
    },
    Refusal {
        what: "t_end = 1e5 with every = 0.0025 (4e7 snapshots)",
        fixture: "sine_2d",
        edits: &[("time", "t_end", "1e5")],
        key: "output.every",
        figures: &["40000001 snapshots", "t_end = 1e5"],
    },
    Refusal {
        what: "hfact = 100 (support wider than the box)",
        fixture: "sine_2d",
        edits: &[("kernel", "hfact", "100")],
        key: "kernel.hfact",
        figures: &["more than half the box side"],
    },
    Refusal {
        what: "hfact = 0.3 (no neighbours)",
        fixture: "sine_2d",
        edits: &[("kernel", "hfact", "0.3")],
        key: "kernel.hfact",
        figures: &["no neighbour"],
    },
    Refusal {
        what: "wave = [1000000, 1] (below Nyquist)",
        fixture: "sine_2d",
        edits: &[("initial", "wave", "[1000000, 1]")],
        key: "initial.wave",
        figures: &["Nyquist", "particle spacings"],
    },
];

/// Each refused scene: `check` and `run` exit 2 with one `error:` line naming FILE:LINE and
/// the key with its figures, never panic or abort (under the address-space limit), and the
/// run writes no output directory.
#[test]
fn scenes_that_cannot_fit_are_refused_before_allocating_or_writing() {
    for r in REFUSED {
        let dir = temp(&format!("refuse_{}", r.fixture));
        std::fs::write(dir.join("scene.toml"), edited(r.fixture, r.edits)).unwrap();
        for cmd in ["check", "run"] {
            let args: Vec<&str> = if cmd == "run" {
                vec!["run", "scene.toml", "--out", "out"]
            } else {
                vec!["check", "scene.toml"]
            };
            let (code, _, err) = limited(&dir, &args);
            let tag = format!("{} ({cmd})", r.what);
            assert_eq!(code, 2, "{tag}: exit {code}, stderr:\n{err}");
            let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning")).collect();
            assert_eq!(lines.len(), 1, "{tag}: one error line expected:\n{err}");
            let line = lines[0];
            assert!(line.starts_with("error: scene.toml:"), "{tag}: {line}");
            assert!(
                line.contains(&format!(": {}: ", r.key)),
                "{tag}: key {}: {line}",
                r.key
            );
            for f in r.figures {
                assert!(line.contains(f), "{tag}: `{f}` missing: {line}");
            }
            assert!(
                !err.contains("panicked") && !err.contains("memory allocation"),
                "{tag}: {err}"
            );
        }
        assert!(
            !dir.join("out").exists(),
            "{}: the refused run wrote its output directory",
            r.what
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// `--memory` lowers the limit below what a small scene needs: refused; raised, it runs.
#[test]
fn the_memory_limit_can_be_given() {
    let dir = temp("memory_flag");
    std::fs::write(
        dir.join("scene.toml"),
        std::fs::read_to_string(fixture("sine_2d")).unwrap(),
    )
    .unwrap();
    let (code, _, err) = limited(
        &dir,
        &["run", "scene.toml", "--out", "out", "--memory", "1M"],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("the --memory limit") && err.contains("particles.n"),
        "{err}"
    );
    assert!(!dir.join("out").exists());
    let (code, _, err) = limited(&dir, &["check", "scene.toml", "--memory", "lots"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a size"), "{err}");
    let (code, _, err) = limited(
        &dir,
        &["run", "scene.toml", "--out", "out", "--memory", "2G"],
    );
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Where a Cholesky factor would not fit, the automatic solver takes AMG-CG: `check` says so
/// and sizes the run for it, and the run uses it (a 3D 2FD scene under `--memory`: the fill
/// law picks Cholesky at 20³ particles, whose factor is about 30× AMG-CG's memory).
#[test]
fn the_automatic_solver_takes_amg_where_a_factor_would_not_fit() {
    let dir = temp("auto_amg");
    let scene = edited(
        "sine_3d",
        &[
            ("particles", "n", "20"),
            ("particles", "jitter", "0.1"),
            ("time", "stepper", "\"implicit\""),
            ("time", "dt", "0.001"),
            ("time", "t_end", "0.002"),
            ("output", "every", "0.002"),
        ],
    )
    .replace("integrator = \"rk2\"", "");
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    // Without a limit: Cholesky.
    let (code, out, err) = limited(&dir, &["check", "scene.toml"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("solver       cholesky (automatic"), "{out}");
    let total = |out: &str| -> f64 {
        let s = out.split("memory ≈ ").nth(1).unwrap();
        let (v, unit) = s.split_once(' ').unwrap();
        let scale = match &unit[..2] {
            "kB" => 1e3,
            "MB" => 1e6,
            "GB" => 1e9,
            _ => panic!("{unit}"),
        };
        v.parse::<f64>().unwrap() * scale
    };
    let cholesky = total(&out);
    // A limit below that: AMG-CG, within it.
    let limit = 0.5 * cholesky;
    let arg = format!("{}k", (limit / 1024.0) as u64);
    let (code, out, err) = limited(&dir, &["check", "scene.toml", "--memory", &arg]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("solver       amg (automatic: a Cholesky factor would not fit")
            && out.contains("the automatic solver takes amg"),
        "{out}"
    );
    assert!(total(&out) <= limit, "{out}");
    let (code, _, err) = limited(
        &dir,
        &["run", "scene.toml", "--out", "out", "--memory", &arg],
    );
    assert_eq!(code, 0, "{err}");
    let summary = std::fs::read_to_string(dir.join("out/summary.json")).unwrap();
    assert!(summary.contains("\"solver\": \"amg\""), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Where the memory limit turns `cache = "auto"` off, `check`'s estimate leaves the cache out
/// and does not suggest `cache = "on"` when that would not fit either; a refused
/// `cache = "on"` names the setting that would fit.
#[test]
fn the_cache_fallback_is_reported_as_the_run_will_be() {
    let dir = temp("cache_fallback");
    std::fs::write(dir.join("auto.toml"), edited("ring", &[])).unwrap();
    let (code, out, err) = limited(&dir, &["check", "auto.toml", "--memory", "12M"]);
    assert_eq!(code, 0, "{err}");
    let estimate = out.lines().find(|l| l.starts_with("estimate")).unwrap();
    assert!(!estimate.contains("cached operator"), "{estimate}");
    let cache = out.lines().find(|l| l.starts_with("cache ")).unwrap();
    assert!(
        cache.contains("more than the limit itself") && !cache.contains("forces it"),
        "{cache}"
    );
    std::fs::write(
        dir.join("on.toml"),
        edited("ring", &[("operator", "cache", "\"on\"")]),
    )
    .unwrap();
    let (code, _, err) = limited(&dir, &["check", "on.toml", "--memory", "12M"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("without the cached operator it would fit"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// RKL2's default super-step is never shorter than the explicit step (2 stages there cost an
/// RK2 step; shorter ones would cost more), and `check` says when that floor sets it; a given
/// dt above the stable step of a monotone run is warned about as clipping, not growth.
#[test]
fn rkl2_defaults_no_shorter_than_the_explicit_step_and_monotone_steps_clip() {
    let dir = temp("rkl2_floor");
    let scene = edited("gaussian_pulse_2d", &[("time", "stepper", "\"rkl2\"")])
        .replace("integrator = \"rk2\"", "");
    std::fs::write(dir.join("pulse.toml"), scene).unwrap();
    let (code, out, err) = limited(&dir, &["check", "pulse.toml"]);
    assert_eq!(code, 0, "{err}");
    let stepper = out.lines().find(|l| l.starts_with("stepper")).unwrap();
    assert!(
        stepper.contains("with 2 stages") && stepper.contains("the super-step is that step"),
        "{stepper}"
    );
    let scene = edited(
        "ring",
        &[
            ("operator", "monotone", "true"),
            ("time", "integrator", "\"euler\""),
            ("time", "dt", "10.0"),
        ],
    );
    std::fs::write(dir.join("ring.toml"), scene).unwrap();
    let (code, out, err) = limited(&dir, &["check", "ring.toml"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("the monotone limiter keeps the bounds") && !out.contains("expect growth"),
        "{out}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// An output directory that cannot be made (a file where a parent directory should be) is
/// bad input before anything runs, naming --out or output.dir.
#[test]
fn an_output_directory_that_cannot_be_made_is_bad_input() {
    let dir = temp("out_under_file");
    std::fs::write(dir.join("afile"), "not a directory").unwrap();
    std::fs::write(
        dir.join("scene.toml"),
        edited("sine_1d", &[("output", "dir", "\"afile/sub\"")]),
    )
    .unwrap();
    let (code, _, err) = limited(&dir, &["run", "scene.toml"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("output.dir") && err.contains("afile is not a directory"),
        "{err}"
    );
    let (code, _, err) = limited(&dir, &["run", "scene.toml", "--out", "afile/other"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--out") && err.contains("is not a directory"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sphdiff matrix` is admitted like a run: a 3D n = 200 scene (8e6 particles, about 110 GB
/// to assemble L) and a small one under `--memory 1M` are refused at particles.n before
/// anything is written; it started assembling and had to be killed.
#[test]
fn matrix_exports_that_cannot_fit_are_refused_before_assembling() {
    let dir = temp("matrix_refused");
    let scene = |name: &str, dim: usize, n: usize| {
        let path = dir.join(name);
        std::fs::write(
            &path,
            format!("name = \"x\"\ndim = {dim}\nproblem = \"sine\"\n[particles]\nn = {n}\n"),
        )
        .unwrap();
        path
    };
    let big = scene("big.toml", 3, 200);
    let small = scene("small.toml", 2, 32);
    for (path, extra, says) in [
        (&big, vec![], "to assemble L"),
        (&small, vec!["--memory", "1M"], "the --memory limit"),
    ] {
        let mut args = vec!["matrix", path.to_str().unwrap(), "--out", "out"];
        args.extend(extra);
        let (code, _, err) = limited(&dir, &args);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.starts_with("error: ") && err.contains("particles.n") && err.contains(says),
            "{err}"
        );
        assert!(!dir.join("out").exists(), "wrote its directory: {err}");
    }
    let (code, _, err) = limited(&dir, &["matrix", small.to_str().unwrap(), "--out", "out"]);
    assert_eq!(code, 0, "{err}");
    assert!(dir.join("out/L.mtx").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// An output directory under a file system with nothing free (procfs: read-only) is refused
/// at output.dir with the directory that was measured, so a user reads "read-only", not a
/// bare "0 B free" blamed on the snapshot interval.
#[cfg(target_os = "linux")]
#[test]
fn an_output_dir_on_a_read_only_file_system_names_where_it_was_measured() {
    let dir = temp("read_only_out");
    std::fs::write(
        dir.join("scene.toml"),
        edited("sine_2d", &[("output", "dir", "\"/proc/sphdiff_out\"")]),
    )
    .unwrap();
    let (code, _, err) = limited(&dir, &["check", "scene.toml"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(": output.dir: ")
            && err
                .contains("/proc/sphdiff_out (measured at /proc: a full or read-only file system)"),
        "{err}"
    );
    // Given on the command line, the directory is --out's, not the scene's line.
    let (code, _, err) = limited(&dir, &["run", "scene.toml", "--out", "/proc/sphdiff_flag"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("scene.toml: --out: nothing can be written under /proc/sphdiff_flag")
            && !err.contains("output.dir")
            && !err.contains("fewer snapshots"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Fields the particles barely resolve, and step or snapshot counts that look like typos,
/// are warnings: in `check`, in the run's stderr and in summary.json.
#[test]
fn poorly_resolved_fields_and_many_steps_are_warned_about() {
    // (what, fixture, edits, the warning's words, also run it)
    type Case = (&'static str, &'static str, Edits, &'static str, bool);
    let cases: &[Case] = &[
        (
            "a wave of 5.3 spacings",
            "sine_2d",
            &[("initial", "wave", "[12, 0]")],
            "initial.wave",
            true,
        ),
        (
            "a pulse narrower than a spacing",
            "gaussian_pulse_2d",
            &[("initial", "sigma", "0.01")],
            "initial.sigma",
            true,
        ),
        (
            "a loop past the box face (r0 + 4σ = 1.4 > 1)",
            "loops",
            &[("initial", "r0", "1.0")],
            "reaches past the nearest box face",
            false,
        ),
        (
            "a loop about the origin in a box with the origin at its corner",
            "loops",
            &[("particles", "box", "[[0.0, 2.0], [0.0, 2.0]]")],
            "centred on or outside the box's faces",
            false,
        ),
        (
            "a Barenblatt front past the box face by t_end",
            "barenblatt_2d",
            &[("time", "t_end", "1.0")],
            "time.t_end: the front",
            false,
        ),
        (
            "4e6 steps",
            "sine_2d",
            &[("time", "t_end", "1000.0"), ("output", "every", "250.0")],
            "steps to t_end",
            false,
        ),
        (
            "snapshots closer than the step",
            "sine_2d",
            &[("output", "every", "1e-5")],
            "shorter than the step",
            false,
        ),
    ];
    for (what, fx, edits, needle, run) in cases {
        let dir = temp("warned");
        std::fs::write(dir.join("scene.toml"), edited(fx, edits)).unwrap();
        let (code, out, err) = limited(&dir, &["check", "scene.toml"]);
        assert_eq!(code, 0, "{what}: {err}");
        assert!(
            out.lines()
                .any(|l| l.starts_with("warning") && l.contains(needle)),
            "{what}: check says\n{out}"
        );
        assert!(
            out.contains("snapshots"),
            "{what}: check reports the snapshot count:\n{out}"
        );
        if *run {
            let (code, _, err) = limited(&dir, &["run", "scene.toml", "--out", "out"]);
            assert_eq!(code, 0, "{what}: {err}");
            assert!(err.contains(needle), "{what}: run's stderr:\n{err}");
            let summary = std::fs::read_to_string(dir.join("out/summary.json")).unwrap();
            assert!(
                summary.contains(needle),
                "{what}: summary.json warnings:\n{summary}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The estimates against the runs: peak resident memory (the summary's VmHWM) and the bytes
/// written, each within 1.5× on every fixture (ring_n128's explicit runs share ring_n128_rkl2's
/// particles and are left out for time).
#[test]
fn estimates_are_within_one_and_a_half_of_the_measured_memory_and_output() {
    let mut names: Vec<String> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes"))
            .unwrap()
            .flatten()
            // Files only: the model scenes in fixtures/scenes/models are tests/models.rs's.
            .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
            .map(|e| e.path().file_stem().unwrap().to_string_lossy().to_string())
            .filter(|n| n != "ring_n128")
            .collect();
    names.sort();
    let mut table = Vec::new();
    for name in &names {
        let path = fixture(name);
        let scene = sph_diffusion::scene::load(&path).unwrap();
        let est = sph_diffusion::plan::estimate(&scene);
        let dir = temp(&format!("estimate_{name}"));
        let o = bin()
            .args(["run", path.to_str().unwrap(), "--out"])
            .arg(dir.join("out"))
            .output()
            .unwrap();
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
                .unwrap();
        // The fixture above the stable step blows up on purpose: its run writes everything
        // and exits 1.
        if summary["blown_up"] == serde_json::Value::Bool(true) {
            assert_eq!(o.status.code(), Some(1), "{name}");
        } else {
            common::process::assert_success(name, &o);
        }
        let peak = summary["peak_memory_bytes"]
            .as_f64()
            .expect("Linux reports VmHWM");
        let written: u64 = std::fs::read_dir(dir.join("out"))
            .unwrap()
            .flatten()
            .map(|e| e.metadata().unwrap().len())
            .sum();
        let (m, w) = (est.memory_bytes() / peak, est.output_bytes / written as f64);
        table.push(format!("{name}: memory {m:.2}, output {w:.2}"));
        assert!(
            (1.0 / 1.5..=1.5).contains(&m),
            "{name}: memory estimate {:.3e} against peak {peak:.3e}",
            est.memory_bytes()
        );
        assert!(
            (1.0 / 1.5..=1.5).contains(&w),
            "{name}: output estimate {:.3e} against {written}",
            est.output_bytes
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
    println!("{}", table.join("\n"));
}

/// A 2D 2FD AMG run's memory estimate counts the hierarchy that carries the lattice's parity
/// patterns (and its setup's peak) where a stiff system may keep them, with an isotropic K on
/// a lattice with jitter up to 0.15 at θ dt far past the explicit limit, and the constants'
/// one otherwise: an anisotropic K, a jitter of 0.2, a small dt.
#[test]
fn the_amg_estimate_counts_the_parity_patterns_only_where_they_may_be_kept() {
    let solver_part = |dt: f64, jitter: &str, kappa_perp: &str| {
        let text = edited(
            "sine_2d",
            &[
                ("particles", "n", "128"),
                ("particles", "jitter", jitter),
                ("conductivity", "kappa_perp", kappa_perp),
                ("time", "stepper", "\"implicit\""),
                ("time", "solver", "\"amg\""),
                ("time", "dt", &dt.to_string()),
                ("time", "t_end", &(4.0 * dt).to_string()),
                ("output", "every", &dt.to_string()),
            ],
        );
        let text: String = text
            .lines()
            .filter(|l| !l.starts_with("integrator") && !l.starts_with("safety"))
            .map(|l| format!("{l}\n"))
            .collect();
        let scene = sph_diffusion::scene::parse("sine.toml", &text).unwrap();
        let est = sph_diffusion::plan::estimate(&scene);
        est.memory
            .iter()
            .find(|(name, _)| name.starts_with("implicit solver"))
            .unwrap()
            .1
    };
    // The explicit limit here is about 1e-4 (h = 1.2/128, K = 1): 1e-5 is not stiff, 1 is.
    let (small, stiff) = (
        solver_part(1e-5, "0.1", "1.0"),
        solver_part(1.0, "0.1", "1.0"),
    );
    assert!(stiff > 2.0 * small, "{stiff:e} against {small:e}");
    for (jitter, kappa_perp) in [("0.1", "0.0"), ("0.2", "1.0")] {
        assert_eq!(
            solver_part(1.0, jitter, kappa_perp),
            solver_part(1e-5, jitter, kappa_perp),
            "jitter {jitter}, kappa_perp {kappa_perp}"
        );
    }
}

/// The direct solvers' and AMG's estimates off the lattices their laws were fitted on: 3D,
/// a kernel twice as wide, and an unjittered lattice at a dt where the hierarchy keeps the
/// constant alone. Within 1.5× of the measured peak, as for the fixtures above. The fixed
/// 4× of LU's estimate was 2.0× over on the 3D direct operator (365 against 183 MB) and
/// 1.4× under on the wide 2D one; the patterns counted on every unjittered lattice put the
/// 3D AMG run 1.8× over (149 against 83 MB). (16 bytes per Cholesky entry put the 3D sine
/// 1.5–1.7× over at 8000–13 824 particles; at this test's size, 1.37×.)
#[test]
fn implicit_estimates_hold_in_3d_for_wide_kernels_and_unjittered_lattices() {
    let scene = |dim: usize, problem: &str, n: usize, hfact: f64, operator: &str, solver: &str| {
        format!(
            "name = \"est\"\ndim = {dim}\nproblem = \"{problem}\"\n[particles]\nn = {n}\n\
             [kernel]\nname = \"m4\"\nhfact = {hfact}\n[operator]\nname = \"{operator}\"\n\
             [time]\nstepper = \"implicit\"\nsolver = \"{solver}\"\ndt = 2.0\nt_end = 4.0\n\
             [output]\nevery = 1000.0\n"
        )
    };
    let cases = [
        (
            "3D direct, LU",
            scene(3, "sine", 16, 1.2, "direct_second_derivative", "lu"),
        ),
        (
            "3D 2FD, LU",
            scene(3, "sine", 12, 1.2, "two_first_derivatives", "lu"),
        ),
        (
            "3D Brookshaw, Cholesky",
            scene(3, "sine", 16, 1.2, "brookshaw", "cholesky"),
        ),
        (
            "2D direct, wide, LU",
            scene(2, "sine", 128, 1.8, "direct_second_derivative", "lu"),
        ),
        (
            "3D 2FD, unjittered, AMG",
            scene(3, "gaussian_pulse", 16, 1.2, "two_first_derivatives", "amg"),
        ),
    ];
    let mut table = Vec::new();
    for (what, text) in cases {
        let dir = temp(&format!(
            "implicit_estimate_{}",
            what.replace([' ', ','], "_")
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("scene.toml");
        std::fs::write(&path, &text).unwrap();
        let est = sph_diffusion::plan::estimate(&sph_diffusion::scene::load(&path).unwrap());
        let o = bin()
            .args(["run", path.to_str().unwrap(), "--out"])
            .arg(dir.join("out"))
            .output()
            .unwrap();
        common::process::assert_success(what, &o);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
                .unwrap();
        let peak = summary["peak_memory_bytes"]
            .as_f64()
            .expect("Linux reports VmHWM");
        if let Some(nnz) = summary["factor_nnz"].as_f64() {
            // The factor's values (8 bytes an entry) and the indices of its structure, which
            // a supernodal factor keeps per supernode: inside the process's peak (16 bytes an
            // entry was 103 MB against a 75 MB peak here).
            let bytes = summary["preconditioner_bytes"].as_f64().unwrap();
            assert!(
                8.0 * nnz <= bytes && bytes < peak,
                "{what}: {bytes} bytes of factor for {nnz} entries, peak {peak}"
            );
        }
        let m = est.memory_bytes() / peak;
        table.push(format!(
            "{what}: {:.1} MB against {:.1} MB ({m:.2})",
            est.memory_bytes() / 1e6,
            peak / 1e6
        ));
        assert!(
            (1.0 / 1.5..=1.5).contains(&m),
            "{what}: {}",
            table.last().unwrap()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
    println!("{}", table.join("\n"));
}
