//! Figures as data: a case names the figure(s) its series belong to (`[[figure]]` in its file);
//! cases sharing a figure id are drawn together, one SVG per figure in `OUT/figures/ID.svg`,
//! which the report embeds under the study of the figure's first case.
//!
//! A figure's title, axis labels and log axes may be given by any of its cases; two cases that
//! give different values for one field are an error, as is a figure without axis labels.

use super::measured::{Output, Series};
use serde::{Deserialize, Serialize};

pub use super::svg::write_svg;

/// A case's entry in a figure, as written in its file.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FigureRef {
    /// The figure (file name `ID.svg`: letters, digits, `_` and `-`).
    pub id: String,
    /// Caption (default: the id).
    pub title: Option<String>,
    /// Label of the horizontal axis (required in one of the figure's cases).
    pub x_label: Option<String>,
    /// Label of the vertical axis (required in one of the figure's cases).
    pub y_label: Option<String>,
    /// Logarithmic x axis (points with x ≤ 0 are left out).
    pub log_x: Option<bool>,
    /// Logarithmic y axis (points with y ≤ 0 are left out).
    pub log_y: Option<bool>,
    /// Which of the case's series to draw (default: all of them): a group name (`error`)
    /// takes the whole group, `group:label` (`error:brookshaw`) one series of it.
    pub series: Option<Vec<String>>,
    /// Legend text before each series' own label (default: the case name).
    pub label: Option<String>,
}

/// A figure with its fields merged over its cases.
#[derive(Clone, Debug)]
pub struct Figure {
    /// File name without `.svg`.
    pub id: String,
    /// Caption.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Log x axis.
    pub log_x: bool,
    /// Log y axis.
    pub log_y: bool,
    /// The study (report section) of its first case.
    pub study: String,
    /// (case name, its entry), in case order.
    pub members: Vec<(String, FigureRef)>,
}

fn merge<T: Clone + PartialEq + std::fmt::Debug>(
    id: &str,
    field: &str,
    slot: &mut Option<(T, String)>,
    value: &Option<T>,
    case: &str,
) -> Result<(), String> {
    let Some(v) = value else { return Ok(()) };
    match slot {
        Some((old, first)) if old != v => Err(format!(
            "figure `{id}`: case `{case}` gives {field} = {v:?} but case `{first}` gives {old:?}"
        )),
        Some(_) => Ok(()),
        None => {
            *slot = Some((v.clone(), case.to_string()));
            Ok(())
        }
    }
}

/// Groups the cases' figure entries into figures; `cases` is (name, study, entries).
pub fn plan<'a>(
    cases: impl IntoIterator<Item = (&'a str, &'a str, &'a [FigureRef])>,
) -> Result<Vec<Figure>, String> {
    struct Acc {
        study: String,
        title: Option<(String, String)>,
        x: Option<(String, String)>,
        y: Option<(String, String)>,
        lx: Option<(bool, String)>,
        ly: Option<(bool, String)>,
        members: Vec<(String, FigureRef)>,
    }
    let mut acc: Vec<(String, Acc)> = Vec::new();
    for (name, study, refs) in cases {
        for r in refs {
            let ok = !r.id.is_empty()
                && r.id
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !ok {
                return Err(format!(
                    "case `{name}`: figure id `{}` must be letters, digits, `_` or `-`",
                    r.id
                ));
            }
            if r.series.as_ref().is_some_and(|s| s.is_empty()) {
                return Err(format!(
                    "case `{name}`: figure `{}`: series = [] selects nothing",
                    r.id
                ));
            }
            let i = match acc.iter().position(|(id, _)| *id == r.id) {
                Some(i) => i,
                None => {
                    acc.push((
                        r.id.clone(),
                        Acc {
                            study: study.to_string(),
                            title: None,
                            x: None,
                            y: None,
                            lx: None,
                            ly: None,
                            members: Vec::new(),
                        },
                    ));
                    acc.len() - 1
                }
            };
            let a = &mut acc[i].1;
            if a.members.iter().any(|(c, _)| c == name) {
                return Err(format!(
                    "case `{name}` names figure `{}` twice (list the series of both entries in one)",
                    r.id
                ));
            }
            merge(&r.id, "title", &mut a.title, &r.title, name)?;
            merge(&r.id, "x_label", &mut a.x, &r.x_label, name)?;
            merge(&r.id, "y_label", &mut a.y, &r.y_label, name)?;
            merge(&r.id, "log_x", &mut a.lx, &r.log_x, name)?;
            merge(&r.id, "log_y", &mut a.ly, &r.log_y, name)?;
            a.members.push((name.to_string(), r.clone()));
        }
    }
    acc.into_iter()
        .map(|(id, a)| {
            let names: Vec<&str> = a.members.iter().map(|(c, _)| c.as_str()).collect();
            let need = |v: Option<(String, String)>, field: &str| {
                v.map(|(s, _)| s).ok_or_else(|| {
                    format!(
                        "figure `{id}` has no {field}: give it in one of its cases ({})",
                        names.join(", ")
                    )
                })
            };
            Ok(Figure {
                title: a.title.map_or_else(|| id.clone(), |(t, _)| t),
                x_label: need(a.x, "x_label")?,
                y_label: need(a.y, "y_label")?,
                log_x: a.lx.is_some_and(|(b, _)| b),
                log_y: a.ly.is_some_and(|(b, _)| b),
                study: a.study,
                members: a.members,
                id,
            })
        })
        .collect()
}

fn selects(token: &str, s: &Series) -> bool {
    token == s.group
        || token
            .split_once(':')
            .is_some_and(|(g, l)| g == s.group && l == s.label)
}

/// Whether entry `r` draws series `s`.
pub(super) fn selected(r: &FigureRef, s: &Series) -> bool {
    r.series
        .as_ref()
        .is_none_or(|tokens| tokens.iter().any(|t| selects(t, s)))
}

/// Checks that every series a case's figure entries ask for is one its kind yielded.
pub fn check_series(
    case: &str,
    kind: &str,
    refs: &[FigureRef],
    out: &Output,
) -> Result<(), String> {
    for r in refs {
        if out.series.is_empty() {
            return Err(format!(
                "case `{case}`: figure `{}`: kind `{kind}` yields no series to draw",
                r.id
            ));
        }
        for t in r.series.iter().flatten() {
            if !out.series.iter().any(|s| selects(t, s)) {
                return Err(format!(
                    "case `{case}`: figure `{}` asks for series `{t}`, but kind `{kind}` yields only the groups {} (a group, or group:label)",
                    r.id,
                    out.groups().join(", ")
                ));
            }
        }
    }
    Ok(())
}
