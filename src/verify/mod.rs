//! The verification suite: cases and their gates are data (`verification/cases/*.toml`), run
//! by `sphdiff verify`. A gate states a threshold with its reason; a gate the method is known
//! to fail (a refuted claim) is kept and marked `expected_failure`, and only an *unexpected*
//! result — a normal gate failing or an expected failure passing — fails the suite.

mod studies;

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One case as written in its file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Unique name (`--case NAME`).
    pub name: String,
    /// The study it belongs to (a report section), e.g. "2. isotropic operators".
    pub study: String,
    /// Run in `--quick` (CI) as well as `--full`.
    #[serde(default)]
    pub quick: bool,
    /// scene | sine_accuracy | spectrum.
    pub kind: String,
    /// Parameters of the kind (see [`studies`]).
    #[serde(default)]
    pub params: BTreeMap<String, toml::Value>,
    /// What must hold.
    #[serde(default)]
    pub gates: Vec<Gate>,
}

/// A threshold on one metric.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    /// The metric's name.
    pub metric: String,
    /// metric ≤ max.
    pub max: Option<f64>,
    /// metric ≥ min.
    pub min: Option<f64>,
    /// |metric| ≤ abs_max.
    pub abs_max: Option<f64>,
    /// Why this threshold.
    pub reason: String,
    /// The method is known not to meet it (a claim the numbers refute).
    #[serde(default)]
    pub expected_failure: bool,
}

/// A gate's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct GateResult {
    /// The gate.
    pub gate: Gate,
    /// The measured value (None: the metric was not produced).
    pub value: Option<f64>,
    /// Whether the threshold holds.
    pub passed: bool,
    /// passed XOR expected_failure: what fails the suite.
    pub unexpected: bool,
}

/// A case's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Its study.
    pub study: String,
    /// All metrics it produced.
    pub metrics: BTreeMap<String, f64>,
    /// Gate outcomes.
    pub gates: Vec<GateResult>,
    /// An error that stopped the case (counts as unexpected).
    pub error: Option<String>,
    /// Wall seconds.
    pub seconds: f64,
}

/// Reads every `*.toml` in `dir`, sorted by file name.
pub fn load_cases(dir: &Path) -> Result<Vec<Case>, String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("cannot read {}: {e}", dir.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut cases = Vec::new();
    for f in files {
        let text =
            std::fs::read_to_string(&f).map_err(|e| format!("cannot read {}: {e}", f.display()))?;
        let case: Case = toml::from_str(&text).map_err(|e| format!("{}: {e}", f.display()))?;
        for g in &case.gates {
            if g.max.is_none() && g.min.is_none() && g.abs_max.is_none() {
                return Err(format!(
                    "{}: gate on `{}` has no threshold",
                    f.display(),
                    g.metric
                ));
            }
        }
        if cases.iter().any(|c: &Case| c.name == case.name) {
            return Err(format!(
                "{}: case name `{}` is used twice",
                f.display(),
                case.name
            ));
        }
        cases.push(case);
    }
    Ok(cases)
}

fn judge(gate: &Gate, metrics: &BTreeMap<String, f64>) -> GateResult {
    let value = metrics.get(&gate.metric).copied();
    let passed = value.is_some_and(|v| {
        v.is_finite()
            && gate.max.is_none_or(|m| v <= m)
            && gate.min.is_none_or(|m| v >= m)
            && gate.abs_max.is_none_or(|m| v.abs() <= m)
    });
    GateResult {
        gate: gate.clone(),
        value,
        passed,
        unexpected: passed == gate.expected_failure,
    }
}

/// Runs one case; `root` is the repository (scene paths are relative to it).
pub fn run_case(case: &Case, root: &Path) -> CaseResult {
    let start = std::time::Instant::now();
    let outcome = studies::metrics(case, root);
    let (metrics, error) = match outcome {
        Ok(m) => (m, None),
        Err(e) => (BTreeMap::new(), Some(e)),
    };
    let gates = case.gates.iter().map(|g| judge(g, &metrics)).collect();
    CaseResult {
        name: case.name.clone(),
        study: case.study.clone(),
        metrics,
        gates,
        error,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// True when the case produced an unexpected result.
pub fn unexpected(r: &CaseResult) -> bool {
    r.error.is_some() || r.gates.iter().any(|g| g.unexpected)
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{x:.4e}"))
}

/// The markdown report: per study, a table of gates; then the expected failures apart.
pub fn report(results: &[CaseResult], mode: &str) -> String {
    let mut s = format!("# Verification report ({mode})\n\nGenerated by `sphdiff verify --{mode}`. Each row is a gate: the metric, its measured value, the threshold and its reason. Cases and gates are data in `verification/cases/`.\n\n");
    let total: usize = results.iter().map(|r| r.gates.len()).sum();
    let bad: Vec<&CaseResult> = results.iter().filter(|r| unexpected(r)).collect();
    s += &format!(
        "{} cases, {total} gates, {} cases with an unexpected result.\n\n",
        results.len(),
        bad.len()
    );
    let mut studies: Vec<&str> = results.iter().map(|r| r.study.as_str()).collect();
    studies.sort();
    studies.dedup();
    for study in studies {
        s += &format!("## {study}\n\n| case | metric | value | threshold | result | reason |\n|---|---|---|---|---|---|\n");
        for r in results.iter().filter(|r| r.study == study) {
            if let Some(e) = &r.error {
                s += &format!("| {} | — | — | — | **error** | {e} |\n", r.name);
            }
            for g in r.gates.iter().filter(|g| !g.gate.expected_failure) {
                s += &format!(
                    "| {} | {} | {} | {} | {} | {} |\n",
                    r.name,
                    g.gate.metric,
                    fmt(g.value),
                    threshold(&g.gate),
                    if g.passed { "pass" } else { "**FAIL**" },
                    g.gate.reason
                );
            }
        }
        s += "\n";
    }
    s += "## Expected failures (claims the numbers refute)\n\n| case | metric | value | threshold | result | reason |\n|---|---|---|---|---|---|\n";
    for r in results {
        for g in r.gates.iter().filter(|g| g.gate.expected_failure) {
            s += &format!(
                "| {} | {} | {} | {} | {} | {} |\n",
                r.name,
                g.gate.metric,
                fmt(g.value),
                threshold(&g.gate),
                if g.passed {
                    "**passed (unexpected)**"
                } else {
                    "fails as expected"
                },
                g.gate.reason
            );
        }
    }
    s += "\n## All metrics\n\n";
    for r in results {
        let m: Vec<String> = r
            .metrics
            .iter()
            .map(|(k, v)| format!("{k} = {v:.5e}"))
            .collect();
        s += &format!("- **{}** ({:.2} s): {}\n", r.name, r.seconds, m.join(", "));
    }
    s
}

fn threshold(g: &Gate) -> String {
    let mut t = Vec::new();
    if let Some(m) = g.min {
        t.push(format!("≥ {m:e}"));
    }
    if let Some(m) = g.max {
        t.push(format!("≤ {m:e}"));
    }
    if let Some(m) = g.abs_max {
        t.push(format!("abs ≤ {m:e}"));
    }
    t.join(", ")
}
