//! A scene run several ways with the field's range recorded at every step (the monotonicity
//! study: T_min over time with and without the limiter).
//!
//! Params: `scene` (base scene file), `curves` (array of `{ label, set, unset }` as in the
//! `tradeoff` kind). Metrics: every summary number of each curve as `METRIC.LABEL` (so
//! `field_min.LABEL` is the smallest T of any particle at any step). Series: `field_min` and
//! `field_max` against time, one curve per label (at most [`POINTS`] points each).

use super::measured::{Output, Series, Style};
use super::variants::{base_scene, scene_variant};
use super::Case;
use std::path::Path;

/// Points kept per curve: every k-th step, k chosen from the step count, plus the last.
pub const POINTS: usize = 200;

/// Runs every curve, watching each step.
pub fn run(case: &Case, root: &Path) -> Result<Output, String> {
    let (path, base) = base_scene(case, root)?;
    let curves = case
        .params
        .get("curves")
        .and_then(|v| v.as_array())
        .filter(|a| !a.is_empty())
        .ok_or_else(|| {
            format!(
                "case `{}`: params.curves must be a non-empty array of {{ label, set }} tables",
                case.name
            )
        })?;
    let mut out = Output::default();
    for c in curves {
        let (label, _, sc) = scene_variant(&base, &path, c, &[])
            .map_err(|e| format!("case `{}`: {e}", case.name))?;
        // (time, min, max) after every step; thinned after the run, when the count is known.
        let mut history: Vec<[f64; 3]> = Vec::new();
        let tag = format!("verify_{}_{label}", case.name);
        let (summary, _, _) =
            crate::run::run_in_scratch_watched(&sc, &tag, &mut |_| {}, &mut |p| {
                history.push([p.time, p.field_min, p.field_max])
            })
            .map_err(|e| format!("case `{}` ({label}): {e}", case.name))?;
        let every = history.len().div_ceil(POINTS).max(1);
        let kept: Vec<[f64; 3]> = history
            .iter()
            .enumerate()
            .filter(|(i, _)| i % every == 0 || *i + 1 == history.len())
            .map(|(_, h)| *h)
            .collect();
        let time: Vec<f64> = kept.iter().map(|h| h[0]).collect();
        for (group, k) in [("field_min", 1), ("field_max", 2)] {
            out.series.push(Series::new(
                group,
                &label,
                &label,
                Style::Line,
                time.clone(),
                kept.iter().map(|h| h[k]).collect(),
            ));
        }
        for (m, v) in super::studies::summary_numbers(&summary)? {
            out.put(format!("{m}.{label}"), v);
        }
    }
    Ok(out)
}
