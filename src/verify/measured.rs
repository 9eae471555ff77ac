//! What a case kind yields: scalar metrics (which gates judge), and besides them series (drawn
//! in figures) and tables (printed in the report). Series and tables are data, never judged:
//! a gate only ever reads a metric.

use serde::Serialize;
use std::collections::BTreeMap;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Style {
    /// A solid line through the points.
    Line,
    /// A dashed line: a model or fit drawn beside measured points.
    Dashed,
    /// Markers only (a scatter; with point labels, a labelled scatter).
    Points,
    /// A line with markers.
    LinePoints,
}

/// One curve: y against x, in a named group of the case's output.
#[derive(Clone, Debug, Serialize)]
pub struct Series {
    /// The quantity it shows (e.g. `error`, `fit`, `f`): a case's `[[figure]]` entry selects
    /// groups by this name.
    pub group: String,
    /// Legend text, after the case's label (may be empty).
    pub label: String,
    /// Series of one case with the same key share a colour (a fit and its data).
    pub key: String,
    /// How it is drawn.
    pub style: Style,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, one per abscissa.
    pub y: Vec<f64>,
    /// Empty, or one text per point drawn beside it.
    pub point_labels: Vec<String>,
}

impl Series {
    /// A series without point labels.
    pub fn new(
        group: &str,
        label: &str,
        key: &str,
        style: Style,
        x: Vec<f64>,
        y: Vec<f64>,
    ) -> Self {
        Series {
            group: group.into(),
            label: label.into(),
            key: key.into(),
            style,
            x,
            y,
            point_labels: Vec::new(),
        }
    }
}

/// A small table printed in the report under the case's study.
#[derive(Clone, Debug, Serialize)]
pub struct Table {
    /// Its caption.
    pub title: String,
    /// Column headings.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<String>>,
}

/// Everything one case yields.
#[derive(Clone, Debug, Default)]
pub struct Output {
    /// Scalars, judged by the gates.
    pub metrics: BTreeMap<String, f64>,
    /// Curves for figures.
    pub series: Vec<Series>,
    /// Tables for the report.
    pub tables: Vec<Table>,
}

impl Output {
    /// Output with metrics only (the kinds that draw nothing).
    pub fn from_metrics(metrics: BTreeMap<String, f64>) -> Self {
        Output {
            metrics,
            ..Default::default()
        }
    }

    /// Records a metric.
    pub fn put(&mut self, name: impl Into<String>, value: f64) {
        self.metrics.insert(name.into(), value);
    }

    /// The distinct series groups, in first-seen order.
    pub fn groups(&self) -> Vec<&str> {
        let mut g: Vec<&str> = Vec::new();
        for s in &self.series {
            if !g.contains(&s.group.as_str()) {
                g.push(&s.group);
            }
        }
        g
    }
}
