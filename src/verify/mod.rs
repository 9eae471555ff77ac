//! The verification suite: cases and their gates are data (`verification/cases/*.toml`), run
//! by `sphdiff verify`. A gate states a threshold with its reason; a gate the method is known
//! to fail (a refuted claim) is kept and marked `expected_failure`, and only an *unexpected*
//! result — a normal gate failing or an expected failure passing — fails the suite.
//!
//! Besides metrics a kind may yield series and tables ([`output`]). A case file draws its
//! series with `[[figure]]` entries (`id`, and optionally `title`, `x_label`, `y_label`,
//! `log_x`, `log_y`, `series` = groups or `group:label`s to draw, `label` = legend prefix);
//! cases that name the same id share the figure ([`figures`]), written to
//! `OUT/figures/ID.svg` and embedded in report.md under the study of its first case.

mod checkerboard;
mod classes;
mod convergence;
pub mod figures;
mod hfact_sweep;
mod history;
mod junit;
mod kernels_study;
pub mod measured;
mod params;
mod report;
mod scene_sweep;
mod studies;
mod svg;
mod tradeoff;
mod variants;

pub use junit::{junit, junit_refusal};
pub use params::Params;
pub use report::{machine, report, write_figures, RunInfo};

use figures::FigureRef;
use measured::{Series, Table};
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
    /// scene | sine_accuracy | spectrum | kernel_shapes | kernel_errors | hfact_sweep |
    /// neighbour_classes (see [`studies`]).
    pub kind: String,
    /// Parameters of the kind (see [`studies`]); a key the kind does not read is an error
    /// of the case.
    #[serde(default)]
    pub params: params::Params,
    /// What must hold.
    #[serde(default)]
    pub gates: Vec<Gate>,
    /// The figures its series are drawn in (`[[figure]]` tables).
    #[serde(default, rename = "figure")]
    pub figures: Vec<FigureRef>,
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
    /// Tables for the report.
    pub tables: Vec<Table>,
    /// Curves for figures (drawn, not written to results.json).
    #[serde(skip)]
    pub series: Vec<Series>,
    /// The case's figure entries.
    #[serde(skip)]
    pub figures: Vec<FigureRef>,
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
            if let Some(why) = gate_problem(g) {
                return Err(format!("{}: gate on `{}` {why}", f.display(), g.metric));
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
    // Figures are checked over every case, run or not, so a conflict cannot hide in --quick.
    figures::plan(
        cases
            .iter()
            .map(|c| (c.name.as_str(), c.study.as_str(), &c.figures[..])),
    )
    .map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(cases)
}

/// Why a gate can never judge anything (None: it can): no threshold, a bound that is not a
/// number, bounds that no value meets. Such a gate would pass as an expected failure forever.
fn gate_problem(g: &Gate) -> Option<String> {
    if g.max.is_none() && g.min.is_none() && g.abs_max.is_none() {
        return Some("has no threshold".into());
    }
    for (key, v) in [("min", g.min), ("max", g.max), ("abs_max", g.abs_max)] {
        if v.is_some_and(|v| v.is_nan()) {
            return Some(format!("has {key} = nan, which no value meets"));
        }
    }
    if let (Some(lo), Some(hi)) = (g.min, g.max) {
        if lo > hi {
            return Some(format!(
                "has min = {lo:e} above max = {hi:e}: no value meets both"
            ));
        }
    }
    if g.abs_max.is_some_and(|m| m < 0.0) {
        return Some("has a negative abs_max, which no value meets".into());
    }
    None
}

/// A gate on a metric the case did not produce is an error of the case file, never a
/// failure (which an expected failure would count as met).
fn missing_metrics(case: &Case, metrics: &BTreeMap<String, f64>) -> Option<String> {
    let missing: Vec<&str> = case
        .gates
        .iter()
        .map(|g| g.metric.as_str())
        .filter(|m| !metrics.contains_key(*m))
        .collect();
    if missing.is_empty() {
        return None;
    }
    let produced: Vec<&str> = metrics.keys().map(String::as_str).take(40).collect();
    Some(format!(
        "gate metric{} {} not produced by this case; it produced {}{}",
        if missing.len() > 1 { "s" } else { "" },
        missing
            .iter()
            .map(|m| format!("`{m}`"))
            .collect::<Vec<_>>()
            .join(", "),
        if produced.is_empty() {
            "none".to_string()
        } else {
            produced.join(", ")
        },
        if metrics.len() > produced.len() {
            format!(" and {} more", metrics.len() - produced.len())
        } else {
            String::new()
        }
    ))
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
    // The peak memory in a case's summaries is the process's from the case's start, not
    // from the suite's (Linux: writing 5 to clear_refs resets VmHWM to the resident size,
    // which still holds what the allocator kept from earlier cases: scene_sine_2d after an
    // implicit case read 56 MB, against 186 MB before and 15 MB alone).
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let start = std::time::Instant::now();
    let result = studies::run(case, root);
    // Read after the run: the kind reads its keys as it goes.
    let unread = params::unread_error(case);
    let (out, error) = match (result, unread) {
        // Figures from parameters the file did not ask for are not its results: none are
        // kept, so its gates read as not measured.
        (Ok(_), Some(unread)) => (measured::Output::default(), Some(unread)),
        (Ok(out), None) => {
            let bad = figures::check_series(&case.name, &case.kind, &case.figures, &out)
                .err()
                .or_else(|| missing_metrics(case, &out.metrics));
            (out, bad)
        }
        // A case stopped by a missing parameter may have been given it misspelt.
        (Err(e), Some(unread)) => (measured::Output::default(), Some(format!("{e}; {unread}"))),
        (Err(e), None) => (measured::Output::default(), Some(e)),
    };
    let metrics = out.metrics;
    let gates = case.gates.iter().map(|g| judge(g, &metrics)).collect();
    CaseResult {
        name: case.name.clone(),
        study: case.study.clone(),
        metrics,
        gates,
        error,
        seconds: start.elapsed().as_secs_f64(),
        tables: out.tables,
        series: out.series,
        figures: case.figures.clone(),
    }
}

/// True when the case produced an unexpected result.
pub fn unexpected(r: &CaseResult) -> bool {
    r.error.is_some() || r.gates.iter().any(|g| g.unexpected)
}
