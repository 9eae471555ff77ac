//! Helpers of the command-line tests (`tests/cli*.rs`): temporary directories, running the
//! built binary under a timeout, fixtures and scene text edits, and the read-back of a run's
//! `.pvd` with VTK itself.
#![allow(dead_code)]

use serde_json::Value;
use std::collections::BTreeMap;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_sphdiff");

/// Generous for any command here (the slowest, a 3D `check`, takes about a second), short
/// enough that a hang is reported within the suite's budget.
pub const TIMEOUT: Duration = Duration::from_secs(60);

/// Every preset with the dimensions it supports.
pub const PRESETS: [(&str, &[usize]); 6] = [
    ("sine", &[1, 2, 3]),
    ("slab", &[1, 2, 3]),
    ("gaussian_pulse", &[1, 2, 3]),
    ("ring", &[2, 3]),
    ("loops", &[2]),
    ("barenblatt", &[1, 2, 3]),
];

// ---------------------------------------------------------------------------------------
// Helpers: temporary directories, running the binary, fixtures, scene text edits.
// ---------------------------------------------------------------------------------------

pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixture(name: &str) -> PathBuf {
    repo().join("fixtures/scenes").join(format!("{name}.toml"))
}

pub fn fixture_text(name: &str) -> String {
    let path = fixture(name);
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

pub fn parse_toml(text: &str) -> toml::Table {
    toml::from_str(text).unwrap_or_else(|e| panic!("fixture is not TOML: {e}"))
}

/// A fresh directory under the system temp dir, removed on drop unless the test is
/// failing (then it is kept for inspection; its path is in the failure message).
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> TempDir {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let k = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("sphdiff-cli-{}-{k}-{tag}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
        TempDir(dir)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Writes `text` to `name` in the directory and returns its path.
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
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
pub struct Outcome {
    /// Exit code; `None` when killed (timeout) or ended by a signal.
    pub code: Option<i32>,
    pub timed_out: bool,
    pub stdout: String,
    pub stderr: String,
}

impl Outcome {
    /// stderr without the trailing newline.
    pub fn err(&self) -> &str {
        self.stderr.trim_end()
    }
}

pub fn drain<R: Read + Send + 'static>(mut pipe: R) -> JoinHandle<String> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        let _ = pipe.read_to_end(&mut bytes);
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

/// Runs `sphdiff ARGS` in `cwd` (so a relative default output dir lands in a temp dir),
/// killing it after `timeout`. The pipes are drained by threads so a chatty child cannot
/// block on a full pipe while we wait.
pub fn sphdiff_timeout(cwd: &Path, args: &[&str], timeout: Duration) -> Outcome {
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

pub fn sphdiff(cwd: &Path, args: &[&str]) -> Outcome {
    sphdiff_timeout(cwd, args, TIMEOUT)
}

pub fn utf8(path: &Path) -> &str {
    path.to_str().expect("temporary paths are UTF-8")
}

/// Asserts a successful exit, showing everything the command said otherwise.
pub fn assert_ok(what: &str, o: &Outcome) {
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
pub fn assert_bad_input<'a>(what: &str, o: &'a Outcome) -> &'a str {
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
pub fn key_line(text: &str, section: &str, key: &str) -> Option<usize> {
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
pub fn header_line(text: &str, section: &str) -> Option<usize> {
    text.lines().position(|l| {
        let t = l.trim();
        t.strip_prefix('[')
            .and_then(|r| r.split(']').next())
            .is_some_and(|s| s.trim() == section)
    })
}

/// Replaces the line of `key` in `[section]` by `new_line`, or inserts `new_line` right
/// after the section header when the key is not there.
pub fn set_line(text: &str, section: &str, key: &str, new_line: &str) -> String {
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
pub fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("listing {}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Every file under `dir` (recursively) with its bytes.
pub fn contents(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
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
pub fn attr<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    let start = line.find(&format!(" {name}=\""))? + name.len() + 3;
    let len = line[start..].find('"')?;
    Some(&line[start..start + len])
}

/// The `(time, file)` entries of a `.pvd`.
pub fn pvd_entries(pvd: &Path) -> Vec<(f64, String)> {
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
/// the expected number of points that ends properly (a truncated write would not). An
/// uncompressed file's arrays are raw bytes after the XML, so it is read as bytes.
pub fn assert_vtu_complete(path: &Path, n: usize) {
    let bytes = fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let text = String::from_utf8_lossy(&bytes);
    let head = text
        .strip_prefix("<?xml version=\"1.0\"?>\n")
        .unwrap_or(&text);
    assert!(
        head.starts_with("<VTKFile type=\"UnstructuredGrid\"")
            && text.contains(&format!("NumberOfPoints=\"{n}\""))
            && text.trim_end().ends_with("</VTKFile>"),
        "{}: not a complete unstructured grid of {n} points",
        path.display()
    );
}

/// Particles a simple (line, square, cubic) lattice puts in the scene's box: `n` along x at
/// spacing L_x/n, the same spacing along the other axes. `None` for other lattices.
pub fn expected_particles(scene: &toml::Table) -> Option<usize> {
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

pub fn float(scene: &toml::Table, section: &str, key: &str) -> Option<f64> {
    let v = scene.get(section)?.as_table()?.get(key)?;
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// The `warnings` of a summary.json, as strings.
pub fn summary_warnings(summary: &Value) -> Vec<String> {
    summary["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

pub fn read_summary(dir: &Path) -> Value {
    let path = dir.join("summary.json");
    let text = fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

pub fn num(summary: &Value, key: &str) -> f64 {
    summary[key]
        .as_f64()
        .unwrap_or_else(|| panic!("summary.json: `{key}` is not a number: {}", summary[key]))
}

// ---------------------------------------------------------------------------------------
// Python VTK read-back (the lookup and CI rule of tests/vtk.rs).
// ---------------------------------------------------------------------------------------

/// Reads every member of a `.pvd` with VTK's `vtkXMLUnstructuredGridReader` (what ParaView
/// uses). argv: PVD N LINF, LINF `none` to skip the last check. Checks, per snapshot: VTK
/// reports no error, N points, the arrays the run writes, Float64, with their component
/// counts, `id` an Int64 permutation of 0..N, and the `TimeValue` field data equal to the
/// `.pvd`'s time (bit for bit: both are the shortest round-trip decimal); then that
/// max|error| of the last snapshot equals LINF to 1e-12 relative. An optional fourth argument,
/// `radiation` or `dust`, adds that model's arrays and what they must satisfy in every
/// snapshot: E = ρ ξ and the operator's T is E, 0 < λ ≤ 1/3, |F|/(cE) = λR ≤ 1; or
/// 0 ≤ ε ≤ 1 and a dust coefficient ε t_s ≥ 0 with one t_s (the fixtures' t_s is constant).
/// A fifth argument `no-exact` is for a preset without an exact solution (no `*_exact` and
/// `error` arrays; LINF must then be `none`).
/// The bounds allow round-off only (1e-12 absolute on quantities of order 1; λR is a product
/// of two rounded numbers, so 1e-14 relative).
pub const READ_BACK: &str = r#"
import os, sys
import xml.etree.ElementTree as ET
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkLogger, vtkOutputWindow, vtkStringOutputWindow
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

pvd, n, linf = sys.argv[1], int(sys.argv[2]), sys.argv[3]
model = sys.argv[4] if len(sys.argv) > 4 else "heat"
exact = len(sys.argv) <= 5 or sys.argv[5] == "exact"
vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
log = vtkStringOutputWindow()
vtkOutputWindow.SetInstance(log)
want = {"T": 1, "rho": 1, "h": 1, "m": 1, "omega": 1, "du_dt": 1,
        "K": 9, "grad_T": 3}
want.update({"heat": {}, "radiation": {"E": 1, "xi": 1, "lambda": 1, "R": 1, "flux_ratio": 1},
             "dust": {"epsilon": 1, "dust_coefficient": 1}}[model])
if exact:
    want.update({{"heat": "T_exact", "radiation": "E_exact", "dust": "epsilon_exact"}[model]: 1,
                 "error": 1})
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
    ids = pd.GetArray("id")
    if ids is None or ids.GetDataTypeSize() != 8 or ids.GetDataType() not in (8, 12, 16):
        sys.exit(f"{f}: no Int64 point array 'id'")
    if sorted(vtk_to_numpy(ids).tolist()) != list(range(n)):
        sys.exit(f"{f}: 'id' is not a permutation of 0..{n}")
    tv = grid.GetFieldData().GetArray("TimeValue")
    if tv is None or tv.GetValue(0) != float(t):
        sys.exit(f"{f}: TimeValue {None if tv is None else tv.GetValue(0)!r}, the .pvd says {t}")
    if exact:
        last_error = vtk_to_numpy(pd.GetArray("error"))
    elif pd.GetArray("error") is not None:
        sys.exit(f"{f}: an 'error' array, but the preset has no exact solution")
    a = {name: vtk_to_numpy(pd.GetArray(name)) for name in want}
    if model == "radiation":
        if abs(a["E"] - a["T"]).max() != 0.0:
            sys.exit(f"{f}: E is not the operator's field T")
        if abs(a["xi"] * a["rho"] - a["E"]).max() > 1e-14 * abs(a["E"]).max():
            sys.exit(f"{f}: E != rho xi")
        if a["lambda"].min() <= 0.0 or a["lambda"].max() > 1.0 / 3.0 + 1e-15:
            sys.exit(f"{f}: lambda in [{a['lambda'].min()}, {a['lambda'].max()}], not (0, 1/3]")
        if abs(a["flux_ratio"] - a["lambda"] * a["R"]).max() > 1e-14 * max(1.0, a["flux_ratio"].max()):
            sys.exit(f"{f}: flux_ratio != lambda R")
        if a["flux_ratio"].max() > 1.0 + 1e-12:
            sys.exit(f"{f}: |F|/(cE) = {a['flux_ratio'].max()} > 1")
    if model == "dust":
        eps, d = a["epsilon"], a["dust_coefficient"]
        if eps.min() < -1e-12 or eps.max() > 1.0 + 1e-12:
            sys.exit(f"{f}: epsilon in [{eps.min()}, {eps.max()}], not [0, 1]")
        if not (eps > 1e-3).any():
            sys.exit(f"{f}: no particle with epsilon > 1e-3 to check the coefficient on")
        ts = d[eps > 1e-3] / eps[eps > 1e-3]
        if d.min() < 0.0 or ts.max() - ts.min() > 1e-12 * ts.max():
            sys.exit(f"{f}: dust_coefficient is not eps t_s with one t_s ({ts.min()}..{ts.max()})")
if linf != "none":
    got = float(abs(last_error).max())
    want_linf = float(linf)
    if abs(got - want_linf) > 1e-12 * abs(want_linf):
        sys.exit(f"last snapshot max|error| = {got!r} but summary linf = {want_linf!r}")
print(f"read back {len(entries)} snapshots of {n} points with VTK")
"#;

/// Runs [`READ_BACK`] on `pvd`; skipped (loudly) without a Python, see `common::python::ci_python`.
pub fn read_back_with_vtk(pvd: &Path, n: usize, linf: Option<f64>) {
    read_back_model_with_vtk(pvd, n, linf, "heat", true)
}

/// [`read_back_with_vtk`] for a run of `model` (`heat`, `radiation` or `dust`), with that
/// model's arrays and invariants (see [`READ_BACK`]); `exact` says whether the preset has an
/// exact solution, whose arrays must then be there.
pub fn read_back_model_with_vtk(pvd: &Path, n: usize, linf: Option<f64>, model: &str, exact: bool) {
    let Some(python) = super::python::ci_python("VTK and numpy") else {
        return;
    };
    let linf = linf.map_or("none".to_string(), |v| format!("{v:?}"));
    let out = Command::new(&python)
        .arg("-c")
        .arg(READ_BACK)
        .arg(pvd)
        .arg(n.to_string())
        .arg(&linf)
        .arg(model)
        .arg(if exact { "exact" } else { "no-exact" })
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
