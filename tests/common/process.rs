//! Running the `sphdiff` binary from a test: a scratch directory, a scene file, the exit
//! status with stderr, and byte-for-byte comparison of two output directories.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sphdiff"))
}

/// A fresh, empty scratch directory for `tag`, unique to this test process.
pub fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sphdiff_process_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes `body` as `DIR/scene.toml`.
pub fn scene(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("scene.toml");
    std::fs::write(&p, body).unwrap();
    p
}

/// (exit status, stdout, stderr) of a finished child; -1 when it was killed by a signal.
pub fn outcome(o: std::process::Output) -> (i32, String, String) {
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

/// Panics with `what` and the child's stderr unless it exited 0.
pub fn assert_success(what: &str, o: &std::process::Output) {
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs the binary: (exit status, stderr); -1 when killed by a signal.
pub fn run(args: &[&std::ffi::OsStr]) -> (i32, String) {
    let o = bin().args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

/// `sphdiff run SCENE FLAG DIR EXTRA…` (FLAG `--out` or `--resume`): (exit status, stderr).
pub fn run_scene(scene: &Path, flag: &str, dir: &Path, extra: &[&str]) -> (i32, String) {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "run".as_ref(),
        scene.as_os_str(),
        flag.as_ref(),
        dir.as_os_str(),
    ];
    args.extend(extra.iter().map(|e| std::ffi::OsStr::new(*e)));
    run(&args)
}

/// Every file of `a` equals the same file of `b`; summary.json compared without wall_seconds.
pub fn same_outputs(a: &Path, b: &Path) {
    let mut names: Vec<_> = std::fs::read_dir(a)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    names.sort();
    assert!(names.len() > 3, "too few outputs in {}", a.display());
    for n in names {
        let (x, y) = (
            std::fs::read(a.join(&n)).unwrap(),
            std::fs::read(b.join(&n)).unwrap_or_default(),
        );
        if n == "summary.json" {
            let strip = |v: &[u8]| super::summary_numbers(&String::from_utf8_lossy(v), &[]);
            assert_eq!(strip(&x), strip(&y), "summary.json differs");
        } else {
            assert!(
                x == y,
                "{} differs between the uninterrupted and the resumed run",
                n.to_string_lossy()
            );
        }
    }
}

/// `sphdiff run SCENE --out DIR` started in the background for a test that signals or kills
/// it mid-run: stdout dropped, stderr kept (`keep_stderr`, for `wait_with_output`) or dropped.
pub fn spawn_run(scene: &Path, out: &Path, keep_stderr: bool) -> std::process::Child {
    bin()
        .args([
            "run".as_ref(),
            scene.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(if keep_stderr {
            std::process::Stdio::piped()
        } else {
            std::process::Stdio::null()
        })
        .spawn()
        .unwrap()
}

/// Waits until the series `pvd` lists `file`, or a minute has passed.
pub fn wait_until_listed(pvd: &Path, file: &str) {
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(pvd)
        .unwrap_or_default()
        .contains(file)
        && start.elapsed() < std::time::Duration::from_secs(60)
    {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}
