//! Faults: a SIGKILL that lands inside a snapshot write, an output file system that
//! refuses to grow (disk full), and a field that overflows to Inf mid-run. Each must leave every
//! earlier snapshot readable, stop with a clear message and a non-zero status, and (for the
//! kill) resume to the same files as an uninterrupted run.

mod common;

use common::process::{run_scene, same_outputs, scene, spawn_run, temp};
use std::path::Path;
use std::time::{Duration, Instant};

/// An implicit run whose steps are one reused-factor solve (~5 ms at 16 384 particles) while
/// each snapshot is ~4 MB written, fsynced and renamed: most of the wall time is spent inside
/// a write, so a kill aimed at a visible temporary file usually lands mid-write.
const WRITE_BOUND: &str = "name = \"w\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 128\n\
[operator]\nname = \"brookshaw\"\n[time]\nstepper = \"implicit\"\nt_end = 0.01\ndt = 0.00025\n\
[output]\nevery = 0.00025\n";

/// Hidden temporaries (`.NAME.tmp`) the atomic writer leaves while a write is in flight.
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_kill_inside_a_snapshot_write_keeps_earlier_snapshots_and_resumes() {
    let dir = temp("kill_in_write");
    let sc = scene(&dir, WRITE_BOUND);
    let full = dir.join("full");
    let (code, err) = run_scene(&sc, "--out", &full, &[]);
    assert_eq!(code, 0, "{err}");
    // Aim at a write in flight: poll for the temporary of a snapshot (`.vtu`) or of the
    // checkpoint, then SIGKILL. The kill landed mid-write when the temporary is still there
    // after the process is gone (a finished write renames it away). Retry a bounded number of
    // times, each aiming at a later snapshot.
    for target in [".vtu.tmp", ".checkpoint.tmp"] {
        let mut caught = None;
        for attempt in 0..30 {
            let out = dir.join(format!("killed{target}_{attempt}"));
            let mut child = spawn_run(&sc, &out, false);
            let start = Instant::now();
            let skip = 1 + attempt % 5;
            loop {
                let listed = std::fs::read_to_string(out.join("w.pvd")).unwrap_or_default();
                let ready = listed.contains(&format!("w_{skip:05}.vtu"));
                let in_flight = temporaries(&out).iter().any(|t| t.ends_with(target));
                if (ready && in_flight) || start.elapsed() > Duration::from_secs(60) {
                    break;
                }
            }
            child.kill().unwrap(); // SIGKILL on Unix
            let status = child.wait().unwrap();
            let left = temporaries(&out);
            if !status.success() && left.iter().any(|t| t.ends_with(target)) {
                caught = Some((out, left, attempt));
                break;
            }
        }
        let (out, left, attempt) = caught
            .unwrap_or_else(|| panic!("no kill landed inside a {target} write in 30 attempts"));
        // Every snapshot the killed run lists is complete: byte-identical to the uninterrupted
        // run.
        let listed = std::fs::read_to_string(out.join("w.pvd")).unwrap();
        let names: Vec<String> = (0..=40)
            .map(|i| format!("w_{i:05}.vtu"))
            .filter(|n| listed.contains(n.as_str()))
            .collect();
        assert!(!names.is_empty(), "nothing listed");
        for n in &names {
            assert!(
                std::fs::read(out.join(n)).unwrap() == std::fs::read(full.join(n)).unwrap(),
                "{n} listed by the killed run differs from the uninterrupted run (killed during {left:?})"
            );
        }
        println!(
            "attempt {attempt}: killed during {left:?}; {} snapshots listed and intact",
            names.len()
        );
        let (code, err) = run_scene(&sc, "--resume", &out, &[]);
        assert_eq!(code, 0, "{err}");
        same_outputs(&full, &out);
        // The resumed run rewrites the file whose write was cut: no temporary survives it.
        assert!(
            temporaries(&out).is_empty(),
            "{:?} left after resume",
            temporaries(&out)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_system_that_refuses_to_grow_is_a_clear_error() {
    // RLIMIT_FSIZE makes any write past 1 MiB fail with EFBIG, as a full disk fails with
    // ENOSPC: both reach the writer as an I/O error mid-file. SIGXFSZ is ignored (an ignored
    // signal stays ignored across exec) so the write returns the error instead of killing.
    let dir = temp("fsize");
    let sc = scene(&dir, WRITE_BOUND);
    let out = dir.join("out");
    let script = format!(
        "trap '' XFSZ; ulimit -f 1024; exec '{}' run '{}' --out '{}'",
        env!("CARGO_BIN_EXE_sphdiff"),
        sc.display(),
        out.display()
    );
    let o = std::process::Command::new("bash")
        .args(["-c", &script])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // One line naming the file and the OS error.
    assert!(
        err.contains("w_00000.vtu") && err.contains("too large"),
        "{err}"
    );
    // The failed write left no temporary and no partial snapshot behind.
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    assert!(!out.join("w_00000.vtu").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_field_that_overflows_stops_the_run_and_keeps_earlier_snapshots() {
    // Forward Euler at 71× its stable step (dt = 1e-2 against 2/ρ = 1.4e-4): the top mode
    // grows by |1 − dt ρ| ≈ 141 per step and overflows to Inf within ~150 steps, t ≈ 1.5.
    let dir = temp("overflow");
    let sc = scene(
        &dir,
        "name = \"nan\"\ndim = 1\nproblem = \"sine\"\n[particles]\nn = 64\n[operator]\n\
         name = \"brookshaw\"\n[time]\nintegrator = \"euler\"\ndt = 0.01\nt_end = 10.0\n\
         [output]\nevery = 0.5\n",
    );
    let out = dir.join("out");
    let (code, err) = run_scene(&sc, "--out", &out, &[]);
    assert_eq!(code, 1, "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or_else(|| panic!("no error line in {err}"));
    // The field, the value, the particle and the time are named.
    for says in ["T became", "particle", "position", "at t ="] {
        assert!(line.contains(says), "`{says}` missing from `{line}`");
    }
    assert!(line.contains("inf") || line.contains("NaN"), "{line}");
    // The growth was reported before it overflowed.
    assert!(err.contains("above the stable explicit step"), "{err}");
    // The snapshots before the failure are listed and complete; none after it.
    let listed = std::fs::read_to_string(out.join("nan.pvd")).unwrap();
    let count = listed.matches("<DataSet").count();
    assert!(count >= 2, "{listed}");
    for i in 0..count {
        let vtu = std::fs::read(out.join(format!("nan_{i:05}.vtu"))).unwrap();
        let vtu = String::from_utf8_lossy(&vtu);
        assert!(
            vtu.trim_end().ends_with("</VTKFile>"),
            "nan_{i:05}.vtu incomplete"
        );
    }
    assert!(!out.join(format!("nan_{count:05}.vtu")).exists());
    assert!(
        !out.join("summary.json").exists(),
        "a failed run wrote a summary"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A field that grows without overflowing (2FD, Euler at 1.05× the stable step: the top mode
/// grows 1.1× per step, 202 steps, to about 1e5) is a failed run too: exit 1 after writing
/// the summary (blown_up true) and every snapshot. The same scene at 0.95× is not flagged:
/// its range stays inside [0, 2].
#[test]
fn a_field_that_blows_up_without_overflowing_fails_the_run() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    for (name, code_wanted, blown) in [
        ("sine_2d_euler_dt_1_05", 1, true),
        ("sine_2d_euler_dt_0_95", 0, false),
    ] {
        let dir = temp(&format!("blown_{name}"));
        let out = dir.join("out");
        let (code, err) = run_scene(&fixtures.join(format!("{name}.toml")), "--out", &out, &[]);
        assert_eq!(code, code_wanted, "{name}: {err}");
        assert_eq!(err.contains("error: the field blew up"), blown, "{err}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(
            summary["blown_up"],
            serde_json::Value::Bool(blown),
            "{name}"
        );
        let width = summary["field_max"].as_f64().unwrap() - summary["field_min"].as_f64().unwrap();
        assert_eq!(width > 20.0, blown, "{name}: range width {width}");
        let snapshots = std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .filter(|e| e.path().extension().is_some_and(|x| x == "vtu"))
            .count();
        assert_eq!(snapshots as u64, summary["snapshots"].as_u64().unwrap());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// An implicit run of a uniform field (and one of amplitude 1e-12) drifts by its solves'
/// errors, 5e-11 over 200 steps at dt = 100 here (8e-9 on a square lattice): neither blown
/// up nor a growing mode. The floors were 1e-12 of the field, so both runs exited 1 with
/// "two_first_derivatives is not stable here".
#[test]
fn an_implicit_run_of_a_uniform_field_is_not_blown_up() {
    for (jitter, amplitude) in [("0.2", "0.0"), ("0.0", "0.0"), ("0.2", "1e-12")] {
        let dir = temp(&format!("implicit_uniform_{jitter}_{amplitude}"));
        let body = format!(
            "name = \"im\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 64\njitter = {jitter}\n\
             [initial]\namplitude = {amplitude}\n[time]\nstepper = \"implicit\"\ndt = 100\n\
             t_end = 20000\n[output]\nevery = 20000\n"
        );
        let out = dir.join("out");
        let (code, err) = run_scene(&scene(&dir, &body), "--out", &out, &[]);
        assert_eq!(code, 0, "jitter {jitter}, amplitude {amplitude}: {err}");
        assert!(!err.contains("warning"), "{err}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["blown_up"], serde_json::Value::Bool(false));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A given dt just below the limit that the given-dt check's 12 Lanczos steps report
/// (2.3913e-3 for this scene, 1.2% above the 40-step 2.3623e-3) is warned about: the check
/// may over-estimate the limit by up to 4% (plan::SPECTRUM_CHECK_MARGIN); 0.9385 of it is not.
#[test]
fn a_given_dt_within_the_checks_margin_of_the_limit_is_warned_about() {
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes/sine_2d_euler_dt_0_95.toml");
    let text = std::fs::read_to_string(fixture).unwrap();
    for (dt, warned) in [("2.3793e-3", true), ("2.2442e-3", false)] {
        let dir = temp(&format!("near_limit_{warned}"));
        let body = text
            .replace("dt = 0.00224420", &format!("dt = {dt}"))
            .replace("t_end = 0.5", "t_end = 0.02")
            .replace("every = 0.5", "every = 0.02");
        assert_ne!(body, text);
        let (code, err) = run_scene(&scene(&dir, &body), "--out", &dir.join("out"), &[]);
        assert_eq!(code, 0, "{err}");
        let said = err.contains("which 12 Lanczos steps may over-estimate by that much");
        assert_eq!(said, warned, "dt = {dt}: {err}");
        assert!(!err.contains("above the stable explicit step"), "{err}");
    }
}

/// A kill inside the first snapshot's write leaves only `.w_00000.vtu.tmp`: the directory
/// is not empty, yet `ls` shows nothing and there is no checkpoint to resume. The refusal
/// names the file, and `--force` removes it with the run's other outputs (a file that is
/// not the run's is kept).
#[test]
fn a_leftover_temporary_is_named_and_removed_by_force() {
    let dir = temp("leftover");
    let sc = scene(&dir, WRITE_BOUND);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join(".w_00000.vtu.tmp"), "half a snapshot").unwrap();
    std::fs::write(out.join(".notes.tmp"), "not the run's").unwrap();
    let (code, err) = run_scene(&sc, "--out", &out, &["--max-steps", "1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(".w_00000.vtu.tmp") && err.contains("interrupted write"),
        "{err}"
    );
    let (code, err) = run_scene(&sc, "--out", &out, &["--force", "--max-steps", "1"]);
    assert_eq!(code, 1, "stopped by --max-steps: {err}");
    assert_eq!(temporaries(&out), vec![".notes.tmp".to_string()]);
    let _ = std::fs::remove_dir_all(&dir);
}
