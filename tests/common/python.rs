//! The CI venv's Python, for the tests that read our files back with other people's readers
//! (VTK for the snapshots, junitparser for the JUnit XML).

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// `$SPHDIFF_PYTHON`, else `<repo>/.venv/bin/python` (made by `.ci/run`), or `None` after
/// saying loudly that the check is skipped. Under CI (`CI` set) a missing interpreter is a
/// failure: `needs` names what it must have, for the message.
pub fn ci_python(needs: &str) -> Option<PathBuf> {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let from_env = std::env::var_os("SPHDIFF_PYTHON").map(PathBuf::from);
    let candidates: Vec<PathBuf> = from_env
        .into_iter()
        .chain([repo.join(".venv/bin/python")])
        .collect();
    if let Some(found) = candidates.iter().find(|p| p.exists()) {
        return Some(found.clone());
    }
    let tried: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    if std::env::var_os("CI").is_some() {
        panic!(
            "no Python with {needs} (tried {}); CI must install it: run .ci/run",
            tried.join(", ")
        );
    }
    // Straight to stderr, not `eprintln!`: the test harness captures the latter for
    // passing tests, and a skip must be seen.
    let _ = writeln!(
        std::io::stderr(),
        "\n######## skipped: no Python with {needs}; run .ci/run (tried {}) ########\n",
        tried.join(", ")
    );
    None
}
