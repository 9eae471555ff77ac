//! A scene swept over one key for several curves (study 4: the angled slab for each operator):
//! every (curve, value) pair is a scene run, and each requested summary number becomes a curve
//! against the swept value.
//!
//! Params: `scene` (base scene file), `key` (`section.key` swept), `values` (numbers), `curves`
//! (array of `{ label, set, unset }` as in the `tradeoff` kind), `metrics` (summary fields to
//! draw; default `["l1"]`). Metrics: `METRIC.LABEL.at_VALUE` (the value's `.` written `_`).
//! Series: group METRIC, one curve per label.

use super::output::{Output, Series, Style};
use super::params::{numbers, text};
use super::variants::{base_scene, scene_variant};
use super::Case;
use std::path::Path;

/// Runs every curve at every value.
pub fn run(case: &Case, root: &Path) -> Result<Output, String> {
    let bad = |what: &str| format!("case `{}`: params.{what}", case.name);
    let (path, base) = base_scene(case, root)?;
    let key = text(case, "key")?;
    if !key.contains('.') {
        return Err(bad("key must be `section.key`"));
    }
    let values = numbers(case, "values")?;
    let metrics: Vec<String> = match case.params.get("metrics") {
        None => vec!["l1".into()],
        Some(v) => v
            .as_array()
            .and_then(|a| a.iter().map(|x| x.as_str().map(str::to_string)).collect())
            .filter(|m: &Vec<String>| !m.is_empty())
            .ok_or_else(|| bad("metrics must be a non-empty array of summary field names"))?,
    };
    let curves = case
        .params
        .get("curves")
        .and_then(|v| v.as_array())
        .filter(|a| !a.is_empty())
        .ok_or_else(|| bad("curves must be a non-empty array of { label, set } tables"))?;
    let mut out = Output::default();
    for c in curves {
        let mut ys = vec![Vec::new(); metrics.len()];
        let mut label = String::new();
        for &x in &values {
            let value = if x.fract() == 0.0 && x.abs() < 1e15 {
                toml::Value::Integer(x as i64)
            } else {
                toml::Value::Float(x)
            };
            let (l, _, sc) = scene_variant(&base, &path, c, &[(&key, value)])
                .map_err(|e| bad(&format!("curves: {e}")))?;
            label = l;
            let summary = super::studies::run_scene(case, &label, &sc)?;
            let numbers = super::studies::summary_numbers(&summary)?;
            for (m, y) in metrics.iter().zip(&mut ys) {
                let v = *numbers.get(m.as_str()).ok_or_else(|| {
                    format!("case `{}`: the summary has no number `{m}`", case.name)
                })?;
                y.push(v);
                let at = format!("{x}").replace(['.', '-'], "_");
                out.put(format!("{m}.{label}.at_{at}"), v);
            }
        }
        for (m, y) in metrics.iter().zip(ys) {
            out.series.push(Series::new(
                m,
                &label,
                &label,
                Style::LinePoints,
                values.clone(),
                y,
            ));
        }
    }
    Ok(out)
}
