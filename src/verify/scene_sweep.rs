//! A scene swept over one key for several curves (study 4: the angled slab for each operator):
//! every (curve, value) pair is a scene run, and each requested summary number becomes a curve
//! against the swept value.
//!
//! Params: `scene` (base scene file), `key` (`section.key` swept), `values` (numbers), `curves`
//! (array of `{ label, set, unset }` as in the `tradeoff` kind), `metrics` (summary fields to
//! draw; default `["l1"]`), optionally `references` (array of `{ label, metric, values }`:
//! published figures at the swept values, drawn dashed beside the curves, never run) and
//! `fit_order` (metric names; for a resolution sweep: the least-squares slope p of log METRIC
//! against log VALUE, reported as `order.METRIC.LABEL` = −p). Metrics:
//! `METRIC.LABEL.at_VALUE` (the value's `.` written `_`). Series: group METRIC, one curve per
//! label.

use super::measured::{Output, Series, Style};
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
    let curves = super::params::tables(case, "curves")?;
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
            let fields = serde_json::to_value(&summary).map_err(|e| e.to_string())?;
            for (m, y) in metrics.iter().zip(&mut ys) {
                // A field that is null for this curve (limited_fraction with the option off)
                // is left out; a name the summary does not have at all is a typo.
                let Some(&v) = numbers.get(m.as_str()) else {
                    if fields.get(m.as_str()).is_none() {
                        return Err(format!(
                            "case `{}`: the summary has no number `{m}`",
                            case.name
                        ));
                    }
                    y.push(f64::NAN);
                    continue;
                };
                y.push(v);
                let at = format!("{x}").replace(['.', '-'], "_");
                out.put(format!("{m}.{label}.at_{at}"), v);
            }
        }
        for (m, y) in metrics.iter().zip(ys) {
            let fitted = case.params.get("fit_order").and_then(|v| v.as_array());
            if fitted.is_some_and(|f| f.iter().any(|v| v.as_str() == Some(m))) {
                out.put(format!("order.{m}.{label}"), -log_slope(&values, &y));
            }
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
    for r in case
        .params
        .get("references")
        .and_then(|v| v.as_array())
        .into_iter()
        .flatten()
    {
        let field = |k: &str| {
            r.get(k)
                .ok_or_else(|| bad(&format!("references: each needs `{k}`")))
        };
        let label = field("label")?
            .as_str()
            .ok_or_else(|| bad("references: label is text"))?;
        let metric = field("metric")?
            .as_str()
            .ok_or_else(|| bad("references: metric is text"))?;
        let ys: Vec<f64> = field("values")?
            .as_array()
            .and_then(|a| {
                a.iter()
                    .map(|x| x.as_float().or(x.as_integer().map(|i| i as f64)))
                    .collect()
            })
            .filter(|v: &Vec<f64>| v.len() == values.len())
            .ok_or_else(|| bad("references: values must be numbers, one per swept value"))?;
        if !metrics.iter().any(|m| m == metric) {
            return Err(bad(&format!(
                "references: `{metric}` is not one of the metrics"
            )));
        }
        out.series.push(Series::new(
            metric,
            label,
            label,
            Style::Dashed,
            values.clone(),
            ys,
        ));
    }
    Ok(out)
}

/// Least-squares slope of ln y against ln x (NaN with fewer than two positive points).
fn log_slope(x: &[f64], y: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(a, b)| **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (a.ln(), b.ln()))
        .collect();
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return f64::NAN;
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}
