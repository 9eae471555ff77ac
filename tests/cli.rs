//! End-to-end tests of the `sphdiff` command line: `new`, `check` and `run` as a user calls
//! them, through the built binary (`CARGO_BIN_EXE_sphdiff`), against the contracts the CLI
//! documents: exit status 0 ok, 1 run failure, 2 bad input; scene errors as one line
//! `error: FILE:LINE: section.key: message`; `summary.json` with the fields of
//! `run::Summary`; a `.pvd` series listing every `.vtu` written.
//!
//! Snapshots are read back with VTK itself through an inline Python snippet. The Python is
//! `$SPHDIFF_PYTHON`, else `<repo>/.venv/bin/python` (as in tests/vtk.rs). Without either
//! that part is skipped with a loud message, except under CI (`CI` set), where a missing
//! reader is a failure.
//!
//! Every child process runs under a 60 s timeout, so a hang fails the test instead of
//! blocking the suite.

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, FileFailurePersistence};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fs;
use std::io::{Read, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_sphdiff");

/// Generous for any command here (the slowest, a 3D `check`, takes about a second), short
/// enough that a hang is reported within the suite's budget.
const TIMEOUT: Duration = Duration::from_secs(60);

/// Every preset with the dimensions it supports.
const PRESETS: [(&str, &[usize]); 6] = [
    ("sine", &[1, 2, 3]),
    ("slab", &[1, 2, 3]),
    ("gaussian_pulse", &[1, 2, 3]),
    ("ring", &[2]),
    ("loops", &[2]),
    ("barenblatt", &[1, 2, 3]),
];

// ---------------------------------------------------------------------------------------
// Helpers: temporary directories, running the binary, fixtures, scene text edits.
// ---------------------------------------------------------------------------------------

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(name: &str) -> PathBuf {
    repo().join("fixtures/scenes").join(format!("{name}.toml"))
}

fn fixture_text(name: &str) -> String {
    let path = fixture(name);
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

fn parse_toml(text: &str) -> toml::Table {
    toml::from_str(text).unwrap_or_else(|e| panic!("fixture is not TOML: {e}"))
}

/// A fresh directory under the system temp dir, removed on drop unless the test is
/// failing (then it is kept for inspection; its path is in the failure message).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let k = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("sphdiff-cli-{}-{k}-{tag}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
        TempDir(dir)
    }

    fn path(&self) -> &Path {
        &self.0
    }

    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Writes `text` to `name` in the directory and returns its path.
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.join(name);
        fs::write(&path, text).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
        path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = fs::remove_dir_all(&self.0);
        }
    }
}

/// What one `sphdiff` invocation did.
#[derive(Debug)]
struct Outcome {
    /// Exit code; `None` when killed (timeout) or ended by a signal.
    code: Option<i32>,
    timed_out: bool,
    stdout: String,
    stderr: String,
}

impl Outcome {
    /// stderr without the trailing newline.
    fn err(&self) -> &str {
        self.stderr.trim_end()
    }
}

fn drain<R: Read + Send + 'static>(mut pipe: R) -> JoinHandle<String> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        let _ = pipe.read_to_end(&mut bytes);
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

/// Runs `sphdiff ARGS` in `cwd` (so a relative default output dir lands in a temp dir),
/// killing it after `timeout`. The pipes are drained by threads so a chatty child cannot
/// block on a full pipe while we wait.
fn sphdiff_timeout(cwd: &Path, args: &[&str], timeout: Duration) -> Outcome {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {BIN}: {e}"));
    let out = drain(child.stdout.take().expect("stdout pipe"));
    let err = drain(child.stderr.take().expect("stderr pipe"));
    let deadline = Instant::now() + timeout;
    let status = loop {
        if let Some(s) = child.try_wait().expect("waiting for sphdiff") {
            break Some(s);
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Outcome {
        code: status.and_then(|s| s.code()),
        timed_out: status.is_none(),
        stdout: out.join().expect("stdout reader"),
        stderr: err.join().expect("stderr reader"),
    }
}

fn sphdiff(cwd: &Path, args: &[&str]) -> Outcome {
    sphdiff_timeout(cwd, args, TIMEOUT)
}

fn utf8(path: &Path) -> &str {
    path.to_str().expect("temporary paths are UTF-8")
}

/// Asserts a successful exit, showing everything the command said otherwise.
fn assert_ok(what: &str, o: &Outcome) {
    assert_eq!(
        o.code,
        Some(0),
        "{what}: expected exit 0 (timed out: {})\nstdout:\n{}\nstderr:\n{}",
        o.timed_out,
        o.stdout,
        o.stderr
    );
}

/// Asserts exit 2 with exactly one line on stderr, `error: …`; returns that line.
fn assert_bad_input<'a>(what: &str, o: &'a Outcome) -> &'a str {
    assert_eq!(
        o.code,
        Some(2),
        "{what}: expected exit 2 (timed out: {})\nstdout:\n{}\nstderr:\n{}",
        o.timed_out,
        o.stdout,
        o.stderr
    );
    let line = o.err();
    assert!(
        !line.contains('\n') && line.starts_with("error: "),
        "{what}: expected one `error: …` line on stderr, got:\n{}",
        o.stderr
    );
    assert!(!line.contains("panicked"), "{what}: {line}");
    line
}

/// The 0-based line of `key = …` inside `[section]` (`""`: the top level). Written
/// independently of `scene::line_of`, which is under test.
fn key_line(text: &str, section: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix('[') {
            current = rest.split(']').next().unwrap_or("").trim().to_string();
            continue;
        }
        if current != section || t.starts_with('#') {
            continue;
        }
        if let Some((k, _)) = t.split_once('=') {
            if k.trim() == key {
                return Some(i);
            }
        }
    }
    None
}

/// The 0-based line of the `[section]` header.
fn header_line(text: &str, section: &str) -> Option<usize> {
    text.lines().position(|l| {
        let t = l.trim();
        t.strip_prefix('[')
            .and_then(|r| r.split(']').next())
            .is_some_and(|s| s.trim() == section)
    })
}

/// Replaces the line of `key` in `[section]` by `new_line`, or inserts `new_line` right
/// after the section header when the key is not there.
fn set_line(text: &str, section: &str, key: &str, new_line: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    match key_line(text, section, key) {
        Some(i) => lines[i] = new_line.to_string(),
        None => {
            let h = header_line(text, section)
                .unwrap_or_else(|| panic!("no [{section}] section to put `{new_line}` in"));
            lines.insert(h + 1, new_line.to_string());
        }
    }
    lines.join("\n") + "\n"
}

/// Sorted names of the entries of `dir`.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("listing {}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Every file under `dir` (recursively) with its bytes.
fn contents(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut all = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                all.insert(p.clone(), Vec::new());
                stack.push(p);
            } else {
                let bytes = fs::read(&p).unwrap();
                all.insert(p, bytes);
            }
        }
    }
    all
}

/// The value of attribute `name` in one XML line.
fn attr<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    let start = line.find(&format!(" {name}=\""))? + name.len() + 3;
    let len = line[start..].find('"')?;
    Some(&line[start..start + len])
}

/// The `(time, file)` entries of a `.pvd`.
fn pvd_entries(pvd: &Path) -> Vec<(f64, String)> {
    let text = fs::read_to_string(pvd).unwrap_or_else(|e| panic!("{}: {e}", pvd.display()));
    assert!(
        text.contains("<VTKFile type=\"Collection\"") && text.trim_end().ends_with("</VTKFile>"),
        "{}: not a complete VTK collection:\n{text}",
        pvd.display()
    );
    text.lines()
        .filter(|l| l.contains("<DataSet"))
        .map(|l| {
            let t = attr(l, "timestep").unwrap_or_else(|| panic!("no timestep in {l}"));
            let f = attr(l, "file").unwrap_or_else(|| panic!("no file in {l}"));
            let t: f64 = t.parse().unwrap_or_else(|e| panic!("timestep {t:?}: {e}"));
            (t, f.to_string())
        })
        .collect()
}

/// A cheap completeness check of a `.vtu` that needs no VTK: an XML unstructured grid with
/// the expected number of points that ends properly (a truncated write would not).
fn assert_vtu_complete(path: &Path, n: usize) {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.starts_with("<VTKFile type=\"UnstructuredGrid\"")
            && text.contains(&format!("NumberOfPoints=\"{n}\""))
            && text.trim_end().ends_with("</VTKFile>"),
        "{}: not a complete unstructured grid of {n} points",
        path.display()
    );
}

/// Particles a simple (line, square, cubic) lattice puts in the scene's box: `n` along x at
/// spacing L_x/n, the same spacing along the other axes. `None` for other lattices.
fn expected_particles(scene: &toml::Table) -> Option<usize> {
    let dim = scene.get("dim")?.as_integer()? as usize;
    let p = scene.get("particles")?.as_table()?;
    let lattice = p.get("lattice")?.as_str()?;
    if !["line", "square", "cubic"].contains(&lattice) {
        return None;
    }
    let n = p.get("n")?.as_integer()? as f64;
    let sides = p.get("box")?.as_array()?;
    let side = |k: usize| -> Option<f64> {
        let s = sides.get(k)?.as_array()?;
        Some(s.get(1)?.as_float()? - s.first()?.as_float()?)
    };
    let lx = side(0)?;
    let mut count = 1;
    for k in 0..dim {
        count *= (n * side(k)? / lx).round() as usize;
    }
    Some(count)
}

fn float(scene: &toml::Table, section: &str, key: &str) -> Option<f64> {
    let v = scene.get(section)?.as_table()?.get(key)?;
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

fn read_summary(dir: &Path) -> Value {
    let path = dir.join("summary.json");
    let text = fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn num(summary: &Value, key: &str) -> f64 {
    summary[key]
        .as_f64()
        .unwrap_or_else(|| panic!("summary.json: `{key}` is not a number: {}", summary[key]))
}

// ---------------------------------------------------------------------------------------
// Python VTK read-back (the lookup and CI rule of tests/vtk.rs).
// ---------------------------------------------------------------------------------------

/// The Python with VTK, or `None` (after printing why) when the check is skipped.
fn reader_python() -> Option<PathBuf> {
    let from_env = std::env::var_os("SPHDIFF_PYTHON").map(PathBuf::from);
    let candidates: Vec<PathBuf> = from_env
        .into_iter()
        .chain([repo().join(".venv/bin/python")])
        .collect();
    if let Some(found) = candidates.iter().find(|p| p.exists()) {
        return Some(found.clone());
    }
    let tried: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    if std::env::var_os("CI").is_some() {
        panic!(
            "no Python VTK reader (tried {}); CI must install it: \
             python3 -m venv .venv && .venv/bin/pip install vtk numpy",
            tried.join(", ")
        );
    }
    // Straight to stderr: the harness captures `eprintln!` of passing tests, and a skip
    // must be seen.
    let _ = writeln!(
        std::io::stderr(),
        "\n######## skipped: no Python VTK reader; run .ci/run (tried {}) ########\n",
        tried.join(", ")
    );
    None
}

/// Reads every member of a `.pvd` with VTK's `vtkXMLUnstructuredGridReader` (what ParaView
/// uses). argv: PVD N LINF, LINF `none` to skip the last check. Checks, per snapshot: VTK
/// reports no error, N points, and the arrays the run writes, Float64, with their component
/// counts; then that max|error| of the last snapshot equals LINF to 1e-12 relative.
const READ_BACK: &str = r#"
import os, sys
import xml.etree.ElementTree as ET
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow, vtkStringOutputWindow
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

pvd, n, linf = sys.argv[1], int(sys.argv[2]), sys.argv[3]
vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
log = vtkStringOutputWindow()
vtkOutputWindow.SetInstance(log)
want = {"T": 1, "rho": 1, "h": 1, "m": 1, "omega": 1, "du_dt": 1,
        "K": 9, "grad_T": 3, "T_exact": 1, "error": 1}
entries = [(d.get("timestep"), d.get("file")) for d in ET.parse(pvd).getroot().iter("DataSet")]
if not entries:
    sys.exit(f"{pvd}: no DataSet")
base = os.path.dirname(os.path.abspath(pvd))
last_error = None
for t, f in entries:
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(os.path.join(base, f))
    reader.Update()
    messages = log.GetOutput() or ""
    if reader.GetErrorCode() != 0 or "rror" in messages:
        sys.exit(f"{f}: VTK reported an error: {messages.strip()}")
    grid = reader.GetOutput()
    if grid.GetNumberOfPoints() != n:
        sys.exit(f"{f}: {grid.GetNumberOfPoints()} points, expected {n}")
    pd = grid.GetPointData()
    for name, comps in want.items():
        a = pd.GetArray(name)
        if a is None:
            sys.exit(f"{f}: no array {name!r}")
        if a.GetNumberOfComponents() != comps or a.GetNumberOfTuples() != n:
            sys.exit(f"{f}: {name!r} is {a.GetNumberOfTuples()} x {a.GetNumberOfComponents()}, "
                     f"expected {n} x {comps}")
        if a.GetDataType() != 11:
            sys.exit(f"{f}: {name!r} is {a.GetDataTypeAsString()}, not Float64")
    last_error = vtk_to_numpy(pd.GetArray("error"))
if linf != "none":
    got = float(abs(last_error).max())
    want_linf = float(linf)
    if abs(got - want_linf) > 1e-12 * abs(want_linf):
        sys.exit(f"last snapshot max|error| = {got!r} but summary linf = {want_linf!r}")
print(f"read back {len(entries)} snapshots of {n} points with VTK")
"#;

/// Runs [`READ_BACK`] on `pvd`; skipped (loudly) without a Python, see [`reader_python`].
fn read_back_with_vtk(pvd: &Path, n: usize, linf: Option<f64>) {
    let Some(python) = reader_python() else {
        return;
    };
    let linf = linf.map_or("none".to_string(), |v| format!("{v:?}"));
    let out = Command::new(&python)
        .arg("-c")
        .arg(READ_BACK)
        .arg(pvd)
        .arg(n.to_string())
        .arg(&linf)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", python.display()));
    assert!(
        out.status.success(),
        "VTK read-back of {} failed ({}):\n{}{}",
        pvd.display(),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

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

#[test]
fn new_refuses_ring_and_loops_outside_2d_and_unknown_problems() {
    let dir = TempDir::new("new-bad");
    for problem in ["ring", "loops"] {
        for dim in ["1", "3"] {
            let o = sphdiff(dir.path(), &["new", problem, "--dim", dim]);
            let what = format!("sphdiff new {problem} --dim {dim}");
            let line = assert_bad_input(&what, &o);
            assert!(o.stdout.is_empty(), "{what} printed a scene:\n{}", o.stdout);
            assert!(
                line.contains(&format!("`{problem}`")) && line.contains("dim = 2"),
                "{what}: the message should name the problem and the dimension it needs: {line}"
            );
        }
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

        let t_end = float(&scene, "time", "t_end").expect("fixtures give t_end");
        let safety = float(&scene, "time", "safety").unwrap_or(0.9);
        let steps = parse_f64(after(out, "stepper ", "about "), "step count", out);
        let stepper = scene["time"].get("stepper").and_then(|v| v.as_str());
        if stepper == Some("rkl2") {
            // s stages of RKL2 are stable for τ ≤ (s² + s − 2)/4 · safety · dt_fe; check
            // reports the smallest such s.
            let tau = float(&scene, "time", "dt")
                .or_else(|| float(&scene, "output", "every"))
                .unwrap();
            let s = parse_f64(after(out, "stepper ", "super-steps of "), "stages", out);
            let ratio = tau / (safety * dt_fe);
            let reach = |s: f64| (s * s + s - 2.0) / 4.0;
            assert!(
                s >= 2.0 && reach(s) >= ratio * (1.0 - tol) && reach(s - 1.0) < ratio * (1.0 + tol),
                "{name}: {s} stages for τ/dt = {ratio}"
            );
            assert_eq!(steps, (t_end / tau).ceil(), "{name}: super-steps");
        } else {
            let dt = parse_f64(after(out, "stepper ", "steps of dt = "), "step", out);
            // Explicit steps at safety × the stable step; a fixed dt (implicit) is the scene's.
            let want = float(&scene, "time", "dt").unwrap_or(safety * dt_fe);
            assert!(
                (dt / want - 1.0).abs() <= tol,
                "{name}: step {dt} is not {want} (safety {safety} × {dt_fe}, or the scene's dt)"
            );
            assert!(
                steps * dt >= t_end * (1.0 - tol) && (steps - 1.0) * dt < t_end * (1.0 + tol),
                "{name}: {steps} steps of {dt} do not just reach t_end = {t_end}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// 3. Bad scenes
// ---------------------------------------------------------------------------------------

/// One invalid scene: a fixture with some lines replaced (or inserted after the section
/// header), the key whose line the error must point at, the `section.key` it must name
/// (`None` where a dedicated test below checks the key) and a fragment of the
/// message that shows it is the right error.
struct BadCase {
    what: &'static str,
    fixture: &'static str,
    edits: &'static [(&'static str, &'static str, &'static str)],
    at: (&'static str, &'static str),
    key: Option<&'static str>,
    says: &'static str,
}

const BAD_CASES: &[BadCase] = &[
    BadCase {
        what: "syntax error",
        fixture: "sine_1d",
        edits: &[("kernel", "hfact", "hfact = = 1.2")],
        at: ("kernel", "hfact"),
        // A syntax error on a key's line names that key.
        key: Some("kernel.hfact"),
        says: "expected",
    },
    BadCase {
        what: "unknown key",
        fixture: "sine_1d",
        edits: &[("kernel", "name", "nmae = \"m4\"")],
        at: ("kernel", "nmae"),
        key: None, // names `nmae`, not `kernel.nmae`: see unknown_key_error_names_section_and_key
        says: "unknown field `nmae`",
    },
    BadCase {
        what: "wrong type",
        fixture: "sine_1d",
        edits: &[("particles", "n", "n = \"many\"")],
        at: ("particles", "n"),
        key: None, // names `(syntax)`: see wrong_type_error_names_the_key
        says: "invalid type",
    },
    BadCase {
        what: "n = 0",
        fixture: "sine_2d",
        edits: &[("particles", "n", "n = 0")],
        at: ("particles", "n"),
        key: Some("particles.n"),
        says: "got 0",
    },
    BadCase {
        what: "hfact = 0",
        fixture: "sine_1d",
        edits: &[("kernel", "hfact", "hfact = 0.0")],
        at: ("kernel", "hfact"),
        key: Some("kernel.hfact"),
        says: "positive",
    },
    BadCase {
        what: "negative hfact",
        fixture: "sine_1d",
        edits: &[("kernel", "hfact", "hfact = -1.2")],
        at: ("kernel", "hfact"),
        key: Some("kernel.hfact"),
        says: "positive",
    },
    BadCase {
        what: "negative kappa_parallel",
        fixture: "slab_30deg",
        edits: &[("conductivity", "kappa_parallel", "kappa_parallel = -0.01")],
        at: ("conductivity", "kappa_parallel"),
        key: Some("conductivity.kappa_parallel"),
        says: "≥ 0",
    },
    BadCase {
        what: "t_end = 0",
        fixture: "sine_1d",
        edits: &[("time", "t_end", "t_end = 0.0")],
        at: ("time", "t_end"),
        key: Some("time.t_end"),
        says: "positive",
    },
    BadCase {
        what: "non-symmetric tensor",
        fixture: "sine_2d",
        edits: &[(
            "conductivity",
            "tensor",
            "tensor = [[1.0, 0.2], [0.3, 0.5]]",
        )],
        at: ("conductivity", "tensor"),
        key: Some("conductivity.tensor"),
        says: "symmetric",
    },
    BadCase {
        what: "indefinite tensor",
        fixture: "sine_2d",
        edits: &[(
            "conductivity",
            "tensor",
            "tensor = [[1.0, 2.0], [2.0, 1.0]]",
        )],
        at: ("conductivity", "tensor"),
        key: Some("conductivity.tensor"),
        says: "semi-definite",
    },
    BadCase {
        what: "unknown kernel",
        fixture: "sine_2d",
        edits: &[("kernel", "name", "name = \"m7\"")],
        at: ("kernel", "name"),
        key: Some("kernel.name"),
        says: "unknown kernel `m7`",
    },
    BadCase {
        what: "unknown operator",
        fixture: "sine_2d",
        edits: &[("operator", "name", "name = \"magic\"")],
        at: ("operator", "name"),
        key: Some("operator.name"),
        says: "unknown operator `magic`",
    },
    BadCase {
        what: "unknown problem",
        fixture: "sine_2d",
        edits: &[("", "problem", "problem = \"wave\"")],
        at: ("", "problem"),
        key: Some("problem"),
        says: "unknown problem `wave`",
    },
    BadCase {
        what: "unknown lattice",
        fixture: "sine_2d",
        edits: &[("particles", "lattice", "lattice = \"hexagon\"")],
        at: ("particles", "lattice"),
        key: Some("particles.lattice"),
        says: "unknown lattice `hexagon`",
    },
    BadCase {
        what: "angle_deg in 1D",
        fixture: "sine_1d",
        edits: &[("conductivity", "angle_deg", "angle_deg = 10.0")],
        at: ("conductivity", "angle_deg"),
        key: Some("conductivity.angle_deg"),
        says: "1D",
    },
    BadCase {
        what: "product form with a non-diagonal tensor",
        fixture: "sine_2d",
        edits: &[
            (
                "conductivity",
                "tensor",
                "tensor = [[1.0, 0.2], [0.2, 0.5]]",
            ),
            ("initial", "form", "form = \"product\""),
        ],
        at: ("initial", "form"),
        key: Some("initial.form"),
        says: "diagonal",
    },
    BadCase {
        what: "rkl2 with direct_second_derivative",
        fixture: "slab_30deg_rkl2",
        edits: &[("operator", "name", "name = \"direct_second_derivative\"")],
        at: ("time", "stepper"),
        key: Some("time.stepper"),
        says: "rkl2",
    },
    BadCase {
        what: "brookshaw with anisotropic K",
        fixture: "slab_30deg",
        edits: &[("operator", "name", "name = \"brookshaw\"")],
        at: ("operator", "name"),
        key: Some("operator.name"),
        says: "anisotropic",
    },
    BadCase {
        what: "3D lattice in 2D",
        fixture: "sine_2d",
        edits: &[("particles", "lattice", "lattice = \"cubic\"")],
        at: ("particles", "lattice"),
        key: Some("particles.lattice"),
        says: "dim = 2",
    },
    BadCase {
        what: "2D lattice in 3D",
        fixture: "sine_3d",
        edits: &[("particles", "lattice", "lattice = \"square\"")],
        at: ("particles", "lattice"),
        key: Some("particles.lattice"),
        says: "dim = 3",
    },
];

fn bad_scene_text(case: &BadCase) -> (String, usize) {
    let mut text = fixture_text(case.fixture);
    for (section, key, line) in case.edits {
        text = set_line(&text, section, key, line);
    }
    let (section, key) = case.at;
    let line = key_line(&text, section, key)
        .unwrap_or_else(|| panic!("{}: no `{key}` in [{section}]", case.what))
        + 1;
    (text, line)
}

/// Checks `check` and `run` (with and without --out) on one bad scene; returns what is
/// wrong, if anything.
fn bad_scene_problems(case: &BadCase) -> Vec<String> {
    let dir = TempDir::new("bad");
    let (text, line) = bad_scene_text(case);
    let scene = dir.write("scene.toml", &text);
    let file = utf8(&scene);
    let out = dir.join("out");
    let before = listing(dir.path());
    let prefix = match case.key {
        Some(key) => format!("error: {file}:{line}: {key}: "),
        None => format!("error: {file}:{line}: "),
    };
    let runs = [
        ("check", vec!["check", file]),
        ("run", vec!["run", file]),
        ("run --out", vec!["run", file, "--out", utf8(&out)]),
    ];
    let mut problems = Vec::new();
    for (label, args) in runs {
        let o = sphdiff(dir.path(), &args);
        let err = o.err();
        if o.code != Some(2) || err.contains('\n') || !o.stdout.is_empty() {
            problems.push(format!(
                "{label}: exit {:?}, stdout {:?}, stderr {:?}",
                o.code, o.stdout, o.stderr
            ));
        } else if !err.starts_with(&prefix) || !err[prefix.len()..].contains(case.says) {
            problems.push(format!(
                "{label}: expected `{prefix}…{}…`, got `{err}`",
                case.says
            ));
        }
        if listing(dir.path()) != before {
            problems.push(format!("{label}: wrote files: {:?}", listing(dir.path())));
        }
    }
    problems
}

/// Each bad scene: exit 2, exactly one `error: FILE:LINE: section.key: message` line on
/// stderr whose LINE is the line of the offending key, nothing on stdout, and nothing
/// written (neither `--out` nor the scene's own output dir, relative to the working dir).
#[test]
fn bad_scenes_exit_2_with_one_line_naming_file_line_and_key() {
    let mut failures = Vec::new();
    for case in BAD_CASES {
        for p in bad_scene_problems(case) {
            failures.push(format!("{} ({}): {p}", case.what, case.fixture));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

fn single_case(case: &BadCase) {
    let problems = bad_scene_problems(case);
    assert!(
        problems.is_empty(),
        "{}:\n{}",
        case.what,
        problems.join("\n")
    );
}

#[test]
fn unknown_key_error_names_section_and_key() {
    single_case(&BadCase {
        key: Some("kernel.nmae"),
        ..BAD_CASES[1]
    });
}

#[test]
fn wrong_type_error_names_the_key() {
    single_case(&BadCase {
        key: Some("particles.n"),
        ..BAD_CASES[2]
    });
}

#[test]
fn error_line_survives_a_comment_after_the_section_header() {
    let dir = TempDir::new("header-comment");
    let text = fixture_text("sine_1d").replace("[kernel]", "[kernel]   # smoothing kernel");
    let text = set_line(&text, "kernel", "hfact", "hfact = 0.0");
    let line = key_line(&text, "kernel", "hfact").unwrap() + 1;
    let scene = dir.write("scene.toml", &text);
    let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
    let err = assert_bad_input("hfact = 0 under a commented header", &o);
    let want = format!("error: {}:{line}: kernel.hfact: ", utf8(&scene));
    assert!(err.starts_with(&want), "expected `{want}…`, got `{err}`");
}

#[test]
fn tensor_errors_name_the_key_once() {
    let dir = TempDir::new("tensor-once");
    for case in &BAD_CASES[8..10] {
        let (text, _) = bad_scene_text(case);
        let scene = dir.write("scene.toml", &text);
        let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
        let err = assert_bad_input(case.what, &o);
        assert_eq!(
            err.matches("conductivity").count(),
            1,
            "{}: the key should appear once: {err}",
            case.what
        );
    }
}

#[test]
fn check_of_a_huge_rkl2_super_step_finishes() {
    let dir = TempDir::new("rkl2-huge");
    let text = set_line(&fixture_text("ring_rkl2"), "time", "dt", "dt = 1e20");
    let scene = dir.write("scene.toml", &text);
    let o = sphdiff_timeout(
        dir.path(),
        &["check", utf8(&scene)],
        Duration::from_secs(30),
    );
    assert!(!o.timed_out, "check did not finish in 30 s");
    assert!(o.code == Some(0) || o.code == Some(2), "{o:?}");
}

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

/// summary.json without its wall-clock and memory fields (wall_seconds, seconds_per_step,
/// peak_memory_bytes). Numbers are written in shortest round-trip form, so equal text means
/// bit-identical numbers.
fn summary_without_wall(dir: &Path) -> String {
    let text = fs::read_to_string(dir.join("summary.json")).unwrap();
    text.lines()
        .filter(|l| {
            let l = l.trim_start();
            !l.starts_with("\"wall_seconds\"")
                && !l.starts_with("\"seconds_per_step\"")
                && !l.starts_with("\"peak_memory_bytes\"")
        })
        .collect::<Vec<_>>()
        .join("\n")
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
}

// ---------------------------------------------------------------------------------------
// 8. Mutated scenes never crash or hang `check`
// ---------------------------------------------------------------------------------------

/// Fixtures that `check` handles in well under a second (1D and small 2D).
const MUTATED_FIXTURES: [&str; 6] = [
    "sine_1d",
    "slab_1d",
    "barenblatt_1d",
    "slab_30deg",
    "slab_30deg_rkl2",
    "ring_rkl2",
];

/// Damaged values, the numeric extremes among them: every one must give exit 0 or
/// a clear exit 2 from `check`, never a panic, an abort or a hang.
const TOKENS: [&str; 15] = [
    "-1",
    "0",
    "1",
    "1e400",
    "\"x\"",
    "[1, 2]",
    "nan",
    "true",
    "-0.0",
    "1e300",
    "1e-300",
    "-1e300",
    "9223372036854775807",
    "4294967296",
    "1e308",
];

#[derive(Clone, Debug)]
enum Mutation {
    Delete(Index),
    Duplicate(Index),
    /// Replace the value of a `key = value` line by a token.
    Replace(Index, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<Index>().prop_map(Mutation::Delete),
        any::<Index>().prop_map(Mutation::Duplicate),
        (any::<Index>(), 0..TOKENS.len()).prop_map(|(i, t)| Mutation::Replace(i, t)),
    ]
}

fn apply(lines: &mut Vec<String>, m: &Mutation) {
    match m {
        Mutation::Delete(i) if !lines.is_empty() => {
            lines.remove(i.index(lines.len()));
        }
        Mutation::Duplicate(i) if !lines.is_empty() => {
            let k = i.index(lines.len());
            let line = lines[k].clone();
            lines.insert(k, line);
        }
        Mutation::Replace(i, t) => {
            let values: Vec<usize> = (0..lines.len())
                .filter(|&k| !lines[k].trim_start().starts_with('#') && lines[k].contains('='))
                .collect();
            if values.is_empty() {
                return;
            }
            let k = values[i.index(values.len())];
            let (key, rest) = lines[k].split_once('=').unwrap();
            let comment = rest.find('#').map_or("", |c| &rest[c..]);
            lines[k] = format!("{key}= {} {comment}", TOKENS[*t]);
        }
        _ => {}
    }
}

proptest! {
    #![proptest_config(Config {
        cases: 32,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..Config::default()
    })]

    /// `check` on a damaged scene either accepts it (exit 0) or refuses it with exit 2 and
    /// one `error:` line; it never panics (exit 101) and never hangs (60 s).
    #[test]
    fn mutated_scenes_never_crash_check(
        which in 0..MUTATED_FIXTURES.len(),
        mutations in prop::collection::vec(mutation(), 1..=3),
    ) {
        let mut lines: Vec<String> =
            fixture_text(MUTATED_FIXTURES[which]).lines().map(str::to_string).collect();
        for m in &mutations {
            apply(&mut lines, m);
        }
        let text = lines.join("\n") + "\n";
        let dir = TempDir::new("mutated");
        let scene = dir.write("scene.toml", &text);
        let o = sphdiff(dir.path(), &["check", utf8(&scene)]);
        prop_assert!(!o.timed_out, "check hung on:\n{}", text);
        prop_assert!(!o.stderr.contains("panicked"), "panic on:\n{}\n{}", text, o.stderr);
        prop_assert!(
            o.code == Some(0) || o.code == Some(2),
            "exit {:?} on:\n{}\n{}", o.code, text, o.stderr
        );
        if o.code == Some(2) {
            let err = o.err();
            prop_assert!(
                err.starts_with("error: ") && !err.contains('\n'),
                "exit 2 without one `error:` line on:\n{}\nstderr:\n{}", text, o.stderr
            );
        } else {
            prop_assert!(o.stdout.contains("particles "), "{}", o.stdout);
        }
    }
}
