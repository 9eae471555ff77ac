//! `sphdiff run --resume DIR`: a run killed (SIGKILL) mid-run and resumed gives the same files
//! as an uninterrupted run, byte for byte (summary.json but for its wall time); a different
//! scene or a missing checkpoint is refused.

mod common;

use common::process::{bin, run_scene, same_outputs, scene, temp};
use std::process::Stdio;
use std::time::{Duration, Instant};

const RING: &str =
    "name = \"ring\"\ndim = 2\nproblem = \"ring\"\n[particles]\nn = 64\n[output]\nevery = 20.0\n";

#[test]
fn a_killed_run_resumes_to_the_same_files() {
    let dir = temp("kill");
    let sc = scene(&dir, RING);
    let (full, killed) = (dir.join("full"), dir.join("killed"));
    assert_eq!(run_scene(&sc, "--out", &full, &[]).0, 0);
    // Kill once the third snapshot is listed (a few seconds into a ~3 s run on 2 cores).
    let mut child = bin()
        .args([
            "run".as_ref(),
            sc.as_os_str(),
            "--out".as_ref(),
            killed.as_os_str(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        let listed = std::fs::read_to_string(killed.join("ring.pvd")).unwrap_or_default();
        if listed.contains("ring_00003.vtu") || start.elapsed() > Duration::from_secs(60) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "the run finished before it could be killed"
    );
    // Every snapshot the killed run lists is complete and equal to the uninterrupted one.
    let listed = std::fs::read_to_string(killed.join("ring.pvd")).unwrap();
    for i in 0..=3 {
        let name = format!("ring_{i:05}.vtu");
        if listed.contains(&name) {
            assert_eq!(
                std::fs::read(killed.join(&name)).unwrap(),
                std::fs::read(full.join(&name)).unwrap(),
                "{name}"
            );
        }
    }
    let (code, err) = run_scene(&sc, "--resume", &killed, &[]);
    assert_eq!(code, 0, "{err}");
    same_outputs(&full, &killed);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_implicit_run_stopped_early_resumes_to_the_same_files() {
    let dir = temp("implicit");
    let body = format!("{RING}[time]\nstepper = \"implicit\"\ndt = 2.0\n");
    let sc = scene(&dir, &body);
    let (full, stopped) = (dir.join("full"), dir.join("stopped"));
    assert_eq!(run_scene(&sc, "--out", &full, &[]).0, 0);
    let (code, err) = run_scene(&sc, "--out", &stopped, &["--max-steps", "35"]);
    assert_eq!(code, 1, "{err}");
    let (code, err) = run_scene(&sc, "--resume", &stopped, &[]);
    assert_eq!(code, 0, "{err}");
    same_outputs(&full, &stopped);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_refuses_another_scene_and_a_missing_checkpoint() {
    let dir = temp("refuse");
    let sc = scene(&dir, RING);
    let out = dir.join("out");
    assert_eq!(run_scene(&sc, "--out", &out, &["--max-steps", "100"]).0, 1);
    let other = dir.join("other.toml");
    std::fs::write(&other, RING.replace("n = 64", "n = 48")).unwrap();
    // Both are bad input (exit 2, as the README says of scenes and flags), not a failed run.
    let (code, err) = run_scene(&other, "--resume", &out, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("different scene"), "{err}");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, err) = run_scene(&sc, "--resume", &empty, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no checkpoint"), "{err}");
    assert!(
        !err.contains("snapshots written before the failure"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A radiation run's largest |F|/(cE) is part of what a checkpoint keeps. On the front the
/// largest ratio comes early, where the front is sharpest, so a run stopped after its first
/// snapshots and resumed would report a smaller `flux_ratio_max` had the checkpoint lost it.
#[test]
fn a_radiation_run_resumes_with_its_largest_flux_ratio() {
    let dir = temp("radiation");
    let fixture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/scenes/models/radiation_front_1d.toml"
    );
    let sc = scene(&dir, &std::fs::read_to_string(fixture).unwrap());
    let (full, stopped) = (dir.join("full"), dir.join("stopped"));
    assert_eq!(run_scene(&sc, "--out", &full, &[]).0, 0);
    let (code, err) = run_scene(&sc, "--out", &stopped, &["--max-steps", "150"]);
    assert_eq!(code, 1, "{err}");
    let (code, err) = run_scene(&sc, "--resume", &stopped, &[]);
    assert_eq!(code, 0, "{err}");
    same_outputs(&full, &stopped);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stopped.join("summary.json")).unwrap())
            .unwrap();
    assert!(summary["flux_ratio_max"].as_f64().is_some(), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}
