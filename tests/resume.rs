//! `sphdiff run --resume DIR`: a run killed (SIGKILL) mid-run and resumed gives the same files
//! as an uninterrupted run, byte for byte (summary.json but for its wall time); a different
//! scene or a missing checkpoint is refused.

mod common;

use common::process::{bin, run_scene, same_outputs, scene, spawn_run, temp, wait_until_listed};

const RING: &str =
    "name = \"ring\"\ndim = 2\nproblem = \"ring\"\n[particles]\nn = 64\n[output]\nevery = 20.0\n";

#[test]
fn a_killed_run_resumes_to_the_same_files() {
    let dir = temp("kill");
    let sc = scene(&dir, RING);
    let (full, killed) = (dir.join("full"), dir.join("killed"));
    assert_eq!(run_scene(&sc, "--out", &full, &[]).0, 0);
    // Kill once the third snapshot is listed (a few seconds into a ~3 s run on 2 cores).
    let mut child = spawn_run(&sc, &killed, false);
    wait_until_listed(&killed.join("ring.pvd"), "ring_00003.vtu");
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

/// SIGINT (Ctrl-C) stops the run after its step with a checkpoint of that step, exit 130,
/// and names the command that resumes it; resumed, it gives the uninterrupted run's files.
/// The checkpoint is newer than the last snapshot, so the steps after it are not lost.
#[test]
fn an_interrupted_run_keeps_its_last_step_and_resumes_to_the_same_files() {
    let dir = temp("interrupt");
    let sc = scene(&dir, RING);
    let (full, stopped) = (dir.join("full"), dir.join("stopped"));
    assert_eq!(run_scene(&sc, "--out", &full, &[]).0, 0);
    let child = spawn_run(&sc, &stopped, true);
    wait_until_listed(&stopped.join("ring.pvd"), "ring_00002.vtu");
    let sent = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("stopped after an interrupt"), "{err}");
    assert!(err.contains("--resume"), "{err}");
    // The checkpoint is of the step the run stopped at, at or past the last snapshot's time
    // (at it only where the interrupt came in that snapshot's step).
    let stopped_at: f64 = err
        .split("at t = ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no stop time in {err}"));
    let last_snapshot = std::fs::read_to_string(stopped.join("ring.pvd"))
        .unwrap()
        .matches("timestep=\"")
        .count();
    assert!(
        stopped_at >= 20.0 * (last_snapshot as f64 - 1.0),
        "stopped at {stopped_at} with {last_snapshot} snapshots every 20"
    );
    let (code, err) = run_scene(&sc, "--resume", &stopped, &[]);
    assert_eq!(code, 0, "{err}");
    same_outputs(&full, &stopped);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A finished run resumed again is left as it is (its summary keeps the timings of the run
/// that did the work), and a series that lost a snapshot the checkpoint continues is refused
/// as bad input instead of being written on.
#[test]
fn a_finished_run_is_left_alone_and_a_broken_series_is_not_resumed() {
    let dir = temp("finished");
    let sc = scene(&dir, RING);
    let full = dir.join("full");
    assert_eq!(run_scene(&sc, "--out", &full, &[]).0, 0);
    let before = std::fs::read(full.join("summary.json")).unwrap();
    let o = bin()
        .args([
            "run".as_ref(),
            sc.as_os_str(),
            "--resume".as_ref(),
            full.as_os_str(),
        ])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{said}");
    assert!(said.contains("already complete"), "{said}");
    assert_eq!(std::fs::read(full.join("summary.json")).unwrap(), before);

    let stopped = dir.join("stopped");
    let (code, err) = run_scene(&sc, "--out", &stopped, &["--max-steps", "300"]);
    assert_eq!(code, 1, "{err}");
    // A listed snapshot cut short (a disk that filled, a copy that stopped) is not resumed
    // over either: the series would open in ParaView with a broken step.
    let whole = std::fs::read(stopped.join("ring_00001.vtu")).unwrap();
    std::fs::write(stopped.join("ring_00001.vtu"), &whole[..whole.len() / 2]).unwrap();
    let (code, err) = run_scene(&sc, "--resume", &stopped, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ring_00001.vtu, which is cut short"), "{err}");
    std::fs::remove_file(stopped.join("ring_00001.vtu")).unwrap();
    let (code, err) = run_scene(&sc, "--resume", &stopped, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("lists ring_00001.vtu"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// One run writes a directory at a time: a --force or a --resume while another run is alive
/// there is refused (they deleted or overwrote its files mid-write); the lock goes with the
/// process, so a killed run's directory resumes at once.
#[test]
fn a_directory_in_use_by_a_live_run_is_refused() {
    let dir = temp("in_use");
    let sc = scene(&dir, RING);
    let out = dir.join("out");
    let mut child = spawn_run(&sc, &out, false);
    wait_until_listed(&out.join("ring.pvd"), "ring_00000.vtu");
    let forced = run_scene(&sc, "--out", &out, &["--force"]);
    let resumed = run_scene(&sc, "--resume", &out, &[]);
    let finished = child.try_wait().unwrap().is_some();
    child.kill().unwrap();
    child.wait().unwrap();
    // (A run that finished before the two were tried would hold no lock: nothing to test.)
    if !finished {
        for (what, (code, err)) in [("--force", forced), ("--resume", resumed)] {
            assert_eq!(code, 2, "{what}: {err}");
            assert!(
                err.contains("in use by another sphdiff run"),
                "{what}: {err}"
            );
        }
        let (code, err) = run_scene(&sc, "--resume", &out, &[]);
        assert_eq!(code, 0, "after the kill: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A particle-file scene resumes from another working directory: the fingerprint holds the
/// file's particles, not the path it was reached by (it was refused as "a different scene").
#[test]
fn a_particle_file_scene_resumes_from_another_directory() {
    let dir = temp("file_cwd");
    std::fs::create_dir_all(dir.join("scenes")).unwrap();
    std::fs::create_dir_all(dir.join("particles")).unwrap();
    let fixtures = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    std::fs::copy(
        fixtures.join("particles/bump_2d.txt"),
        dir.join("particles/bump_2d.txt"),
    )
    .unwrap();
    std::fs::copy(
        fixtures.join("scenes/custom_file.toml"),
        dir.join("scenes/cf.toml"),
    )
    .unwrap();
    let run = |cwd: &std::path::Path, args: &[&str]| {
        let o = bin().current_dir(cwd).args(args).output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (code, err) = run(
        &dir,
        &["run", "scenes/cf.toml", "--out", "out", "--max-steps", "3"],
    );
    assert_eq!(code, Some(1), "{err}");
    let (code, err) = run(
        &dir.join("scenes"),
        &["run", "cf.toml", "--resume", "../out"],
    );
    assert_eq!(code, Some(0), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `sc` whole into DIR/full and stopped by `--max-steps steps` into DIR/stopped, resumes
/// the stopped one and holds the two to the same files; returns both directories.
fn stop_and_resume(
    dir: &std::path::Path,
    sc: &std::path::Path,
    steps: &str,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let (full, stopped) = (dir.join("full"), dir.join("stopped"));
    assert_eq!(run_scene(sc, "--out", &full, &[]).0, 0);
    let (code, err) = run_scene(sc, "--out", &stopped, &["--max-steps", steps]);
    assert_eq!(code, 1, "{err}");
    let (code, err) = run_scene(sc, "--resume", &stopped, &[]);
    assert_eq!(code, 0, "{err}");
    same_outputs(&full, &stopped);
    (full, stopped)
}

#[test]
fn an_implicit_run_stopped_early_resumes_to_the_same_files() {
    let dir = temp("implicit");
    let body = format!("{RING}[time]\nstepper = \"implicit\"\ndt = 2.0\n");
    let sc = scene(&dir, &body);
    stop_and_resume(&dir, &sc, "35");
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
    // It says what differs: the particle count here, the first changed field below.
    assert!(
        err.contains("(particles.n: 64 in the checkpoint, 48 in the scene; 4096 particles in the checkpoint, 2304 in the scene)"),
        "{err}"
    );
    std::fs::write(&other, format!("{RING}[kernel]\nhfact = 1.3\n")).unwrap();
    let (code, err) = run_scene(&other, "--resume", &out, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("(kernel.hfact: 1.2 in the checkpoint, 1.3 in the scene)"),
        "{err}"
    );
    // An end before the checkpoint's time (100 steps of the n = 64 ring: t ≈ 21) is refused
    // as such, not as another scene.
    std::fs::write(&other, format!("{RING}[time]\nt_end = 5.0\n")).unwrap();
    let (code, err) = run_scene(&other, "--resume", &out, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("after this scene's time.t_end = 5e0"), "{err}");
    // Named by the scene's key and value, not the code's field and Debug spelling.
    std::fs::write(&other, format!("{RING}[operator]\ncache = \"off\"\n")).unwrap();
    let (code, err) = run_scene(&other, "--resume", &out, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("(operator.cache: \"auto\" in the checkpoint, \"off\" in the scene)"),
        "{err}"
    );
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

/// A finished run resumed with a later `time.t_end` (and snapshots at another interval from
/// there) goes on from its checkpoint; extended from one of its snapshot times, it gives the
/// files of one run to the new end, byte for byte.
#[test]
fn a_finished_run_extended_to_a_later_end_gives_the_longer_run() {
    let dir = temp("extend");
    let long = format!("{RING}[time]\nt_end = 100.0\n");
    let short = format!("{RING}[time]\nt_end = 60.0\n");
    let (full, extended) = (dir.join("full"), dir.join("extended"));
    assert_eq!(run_scene(&scene(&dir, &long), "--out", &full, &[]).0, 0);
    let first = dir.join("first.toml");
    std::fs::write(&first, &short).unwrap();
    assert_eq!(run_scene(&first, "--out", &extended, &[]).0, 0);
    assert!(!extended.join("ring_00004.vtu").exists());
    let later = dir.join("later.toml");
    std::fs::write(&later, &long).unwrap();
    let (code, err) = run_scene(&later, "--resume", &extended, &[]);
    assert_eq!(code, 0, "{err}");
    same_outputs(&full, &extended);
    // Once at its new end, it is complete.
    let o = bin()
        .args([
            "run".as_ref(),
            later.as_os_str(),
            "--resume".as_ref(),
            extended.as_os_str(),
        ])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{said}");
    assert!(said.contains("already complete at t = 1e2"), "{said}");

    // A continuation stopped before its new end keeps no summary of the shorter run (a
    // later resume read that summary as the run's and called it complete), and resumed
    // again it still gives the one run's files.
    let stopped = dir.join("stopped");
    assert_eq!(run_scene(&first, "--out", &stopped, &[]).0, 0);
    let (code, err) = run_scene(&later, "--resume", &stopped, &["--max-wall", "0"]);
    assert_eq!(code, 1, "{err}");
    assert!(!stopped.join("summary.json").exists());
    let (code, err) = run_scene(&later, "--resume", &stopped, &[]);
    assert_eq!(code, 0, "{err}");
    same_outputs(&full, &stopped);

    // A run stopped mid-way and resumed with another `every` snapshots at the new interval
    // from there: every 10 to t = 100 after a stop before its first snapshot at 20.
    let (first_part, finer) = (dir.join("part"), dir.join("finer.toml"));
    assert_eq!(
        run_scene(&later, "--out", &first_part, &["--max-steps", "10"]).0,
        1
    );
    std::fs::write(&finer, long.replace("every = 20.0", "every = 10.0")).unwrap();
    let (code, err) = run_scene(&finer, "--resume", &first_part, &[]);
    assert_eq!(code, 0, "{err}");
    let series = std::fs::read_to_string(first_part.join("ring.pvd")).unwrap();
    let times: Vec<&str> = series
        .split("timestep=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap())
        .collect();
    assert_eq!(times.len(), 11, "{series}");
    assert!(first_part.join("ring_00010.vtu").exists());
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
    let (_, stopped) = stop_and_resume(&dir, &sc, "150");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(stopped.join("summary.json")).unwrap())
            .unwrap();
    assert!(summary["flux_ratio_max"].as_f64().is_some(), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sine whose snapshots (every 5e-4) are closer than its stable step: the run warns that
/// every step is cut, before its first step, which a resumed run does not repeat.
const CUT_SINE: &str =
    "name = \"sine\"\ndim = 2\nproblem = \"sine\"\n[particles]\nn = 24\n[time]\nt_end = 0.002\n";

fn warnings(dir: &std::path::Path) -> Vec<String> {
    common::cli::summary_warnings(&common::cli::read_summary(dir))
}

/// The checkpoint carries the warnings so far: the resumed summary lists the uninterrupted
/// run's (they were lost, so a CI gate on `warnings` passed where a run had been stopped).
#[test]
fn a_resumed_run_keeps_the_warnings_of_its_first_part() {
    let dir = temp("warnings");
    let sc = scene(&dir, CUT_SINE);
    // The final checkpoints hold the same list, byte for byte (`same_outputs`).
    let (full, stopped) = stop_and_resume(&dir, &sc, "2");
    let want = warnings(&full);
    assert!(
        want.iter().any(|w| w.contains("every step is cut")),
        "{want:?}"
    );
    assert_eq!(warnings(&stopped), want);
    let _ = std::fs::remove_dir_all(&dir);
}

/// One flipped bit in the field resumed silently into another run (exit 0, T outside its
/// range); the checksum refuses it as bad input, and a resumed run's `--max-steps` counts
/// the checkpoint's steps before taking any.
#[test]
fn a_damaged_checkpoint_is_refused_and_max_steps_counts_its_steps() {
    let dir = temp("damaged");
    let sc = scene(&dir, CUT_SINE);
    let out = dir.join("out");
    let (code, err) = run_scene(&sc, "--out", &out, &["--max-steps", "2"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("at t = 1e-3"), "{err}");
    // The checkpoint has 2 steps: --max-steps 1 stops before a third.
    let (code, err) = run_scene(&sc, "--resume", &out, &["--max-steps", "1"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("--max-steps 1 at t = 1e-3"), "{err}");
    let path = out.join("sine.checkpoint");
    let mut bytes = std::fs::read(&path).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let (code, err) = run_scene(&sc, "--resume", &out, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("checksum does not match"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
