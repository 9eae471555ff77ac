//! `scripts/paraview_open.py` (the pvpython script the README points to) against a stub
//! `paraview.simple` on a real run's output: it must open the run's `.pvd`, show Point
//! Gaussian splats scaled by `h`, colour by `T` and save the screenshot it is asked for
//! (`scripts/test_paraview_open.py` holds the checks). ParaView itself is not needed.

use std::path::Path;
use std::process::Command;

mod common;

#[test]
fn paraview_script_opens_a_real_run_as_the_readme_says() {
    let Some(python) = common::python::ci_python("the standard library") else {
        return;
    };
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("paraview-run");
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::new(env!("CARGO_BIN_EXE_sphdiff"))
        .arg("run")
        .arg(repo.join("fixtures/scenes/sine_2d.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    common::process::assert_success("sphdiff run", &run);
    let check = Command::new(&python)
        .arg(repo.join("scripts/test_paraview_open.py"))
        .arg(&out)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );
    assert!(check.status.success(), "{text}");
    println!("{text}");
}
