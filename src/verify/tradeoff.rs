//! Study 8, the speed–accuracy trade: one problem run in many ways (kernel, h_fact, operator,
//! path, stepper, resolution), each variant giving its time to solution and its error, with
//! the Pareto front marked (the variants no other variant beats on both).
//!
//! Params: `scene` (the base scene file, relative to the repository), `metric` (the summary
//! field that measures the error; default `l2`), `repeats` (runs per variant, the median
//! wall time is kept; default 3), and `variants`, an array of tables
//! `{ label = "…", set = { "section.key" = value, … }, unset = ["section.key", …] }` whose
//! settings override (or remove) the base scene's keys before it is validated, so a variant
//! is exactly a scene a user could write.
//! Metrics, per variant label: `error.LABEL`, `wall.LABEL` (seconds of the whole run: setup,
//! steps and output) and `front.LABEL` (1 on the Pareto front, else 0); and `front_size`.

use super::measured::{Output, Series, Style, Table};
use super::params::text;
use super::variants::{base_scene, scene_variant};
use super::Case;
use std::path::Path;
use std::time::Instant;

/// Two errors closer than this (relative) are equal: the fast and reference paths agree to
/// round-off, and the front must not hinge on the last bits.
const SAME_ERROR: f64 = 1e-9;

struct Point {
    label: String,
    settings: String,
    wall: f64,
    error: f64,
}

/// Runs every variant and marks the front.
pub fn run(case: &Case, root: &Path) -> Result<Output, String> {
    let bad = |what: &str| format!("case `{}`: params.{what}", case.name);
    let (scene_path, base) = base_scene(case, root)?;
    let repeats = super::params::number_or(case, "repeats", 3.0)?;
    if !(1.0..=20.0).contains(&repeats) || repeats.fract() != 0.0 {
        return Err(bad("repeats must be a whole number from 1 to 20"));
    }
    let metric = match case.params.get("metric") {
        Some(_) => text(case, "metric")?,
        None => "l2".to_string(),
    };
    let variants = super::params::tables(case, "variants")?;
    let mut points = Vec::new();
    for v in variants {
        let (label, settings, sc) = scene_variant(&base, &scene_path, v, &[])
            .map_err(|e| bad(&format!("variants: {e}")))?;
        if points.iter().any(|p: &Point| p.label == label) {
            return Err(bad(&format!("variants: label `{label}` is used twice")));
        }
        let mut walls = Vec::new();
        let mut error = 0.0;
        for _ in 0..repeats as usize {
            let (w, e) = time_to_solution(case, &label, &sc, &metric)?;
            walls.push(w);
            error = e; // deterministic: the same every repeat
        }
        walls.sort_by(f64::total_cmp);
        let wall = walls[walls.len() / 2];
        points.push(Point {
            label,
            settings,
            wall,
            error,
        });
    }
    Ok(output(&points, &metric))
}

fn time_to_solution(
    case: &Case,
    label: &str,
    sc: &crate::scene::Scene,
    metric: &str,
) -> Result<(f64, f64), String> {
    let clock = Instant::now();
    let summary = super::studies::run_scene(case, label, sc)?;
    let wall = clock.elapsed().as_secs_f64();
    let error = super::studies::summary_numbers(&summary)?
        .get(metric)
        .copied()
        .ok_or_else(|| {
            format!(
                "case `{}`, variant {label}: the summary has no number `{metric}`",
                case.name
            )
        })?;
    Ok((wall, error))
}

/// True when `q` is at least as fast and as accurate as `p` and better in one.
fn dominates(q: &Point, p: &Point) -> bool {
    let tol = SAME_ERROR * p.error.abs().max(q.error.abs());
    let no_worse = q.wall <= p.wall && q.error <= p.error + tol;
    let better = q.wall < p.wall || q.error < p.error - tol;
    no_worse && better
}

fn output(points: &[Point], metric: &str) -> Output {
    let front: Vec<bool> = points
        .iter()
        .map(|p| !points.iter().any(|q| dominates(q, p)))
        .collect();
    let mut out = Output::default();
    for (p, &f) in points.iter().zip(&front) {
        out.put(format!("error.{}", p.label), p.error);
        out.put(format!("wall.{}", p.label), p.wall);
        out.put(format!("front.{}", p.label), if f { 1.0 } else { 0.0 });
    }
    out.put("front_size", front.iter().filter(|&&f| f).count() as f64);
    let mut all = Series::new(
        "tradeoff",
        "variants",
        "variants",
        Style::Points,
        points.iter().map(|p| p.wall).collect(),
        points.iter().map(|p| p.error).collect(),
    );
    all.point_labels = points.iter().map(|p| p.label.clone()).collect();
    out.series.push(all);
    let mut on: Vec<&Point> = points
        .iter()
        .zip(&front)
        .filter(|(_, &f)| f)
        .map(|(p, _)| p)
        .collect();
    on.sort_by(|a, b| a.wall.total_cmp(&b.wall));
    out.series.push(Series::new(
        "tradeoff",
        "Pareto front",
        "front",
        Style::Line,
        on.iter().map(|p| p.wall).collect(),
        on.iter().map(|p| p.error).collect(),
    ));
    out.tables.push(Table {
        title: format!("time to solution against {metric}; front = no other variant is both faster and more accurate"),
        header: vec![
            "variant".into(),
            "settings".into(),
            "wall s".into(),
            metric.into(),
            "on the front".into(),
        ],
        rows: points
            .iter()
            .zip(&front)
            .map(|(p, &f)| {
                vec![
                    p.label.clone(),
                    p.settings.clone(),
                    format!("{:.3}", p.wall),
                    format!("{:.4e}", p.error),
                    if f { "yes".into() } else { String::new() },
                ]
            })
            .collect(),
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(label: &str, wall: f64, error: f64) -> Point {
        Point {
            label: label.into(),
            settings: String::new(),
            wall,
            error,
        }
    }

    #[test]
    fn the_front_is_the_set_of_undominated_points() {
        // a: fastest; b: most accurate; c: beaten by a on both; d: same error as b (to
        // round-off) but slower, so b dominates it.
        let pts = vec![
            pt("a", 1.0, 1e-2),
            pt("b", 3.0, 1e-4),
            pt("c", 2.0, 2e-2),
            pt("d", 4.0, 1e-4 * (1.0 + 1e-12)),
        ];
        let out = output(&pts, "l2");
        let on = |l: &str| out.metrics[&format!("front.{l}")];
        assert_eq!((on("a"), on("b"), on("c"), on("d")), (1.0, 1.0, 0.0, 0.0));
        assert_eq!(out.metrics["front_size"], 2.0);
        // The front curve runs through a then b, in order of time.
        let front = &out.series[1];
        assert_eq!(front.x, vec![1.0, 3.0]);
    }
}
