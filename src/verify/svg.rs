//! Drawing a [`Figure`] as SVG with plotters: the chart on the left, the legend in a panel of
//! its own on the right (it never covers data), the caption across both.

use super::figures::{selected, Figure};
use super::measured::{Series, Style};
use super::CaseResult;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// One series as drawn: legend text and colour resolved.
struct Drawn<'a> {
    legend: String,
    colour: RGBColor,
    series: &'a Series,
    points: Vec<(f64, f64)>,
}

/// Tableau 10: distinguishable, and readable on white.
const PALETTE: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

fn collect<'a>(fig: &Figure, results: &'a [CaseResult]) -> Vec<Drawn<'a>> {
    let mut keys: Vec<(String, String)> = Vec::new();
    let mut out = Vec::new();
    for (case, r) in &fig.members {
        let Some(res) = results.iter().find(|x| &x.name == case) else {
            continue;
        };
        let prefix = r.label.clone().unwrap_or_else(|| case.clone());
        for s in &res.series {
            if !selected(r, s) {
                continue;
            }
            let key = (case.clone(), s.key.clone());
            let k = keys.iter().position(|x| *x == key).unwrap_or_else(|| {
                keys.push(key);
                keys.len() - 1
            });
            let (cr, cg, cb) = PALETTE[k % PALETTE.len()];
            let points: Vec<(f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .map(|(&x, &y)| (x, y))
                    .filter(|&(x, y)| {
                        x.is_finite()
                            && y.is_finite()
                            && (!fig.log_x || x > 0.0)
                            && (!fig.log_y || y > 0.0)
                    })
                    .collect();
            if points.is_empty() {
                continue;
            }
            let legend = [prefix.as_str(), s.label.as_str()]
                .iter()
                .filter(|t| !t.is_empty())
                .copied()
                .collect::<Vec<_>>()
                .join(" ");
            out.push(Drawn {
                legend,
                colour: RGBColor(cr, cg, cb),
                series: s,
                points,
            });
        }
    }
    // Two series of one case with one legend text (the same label in two groups): name the
    // group too, so that the legend stays unambiguous.
    let twins: Vec<bool> = (0..out.len())
        .map(|i| {
            (0..out.len()).any(|j| {
                out[j].legend == out[i].legend && out[j].series.group != out[i].series.group
            })
        })
        .collect();
    for (d, twin) in out.iter_mut().zip(twins) {
        if twin {
            d.legend = format!("{} ({})", d.legend, d.series.group);
        }
    }
    out
}

fn span(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        let pad = ((b - a) * 0.05).max(0.15);
        (10f64.powf(a - pad), 10f64.powf(b + pad))
    } else {
        let pad = ((hi - lo) * 0.05).max(1e-12 * hi.abs().max(1.0));
        (lo - pad, hi + pad)
    }
}

/// An axis label; `span` is the axis length, below whose 1e-9 a value is a rounded zero.
fn tick(v: f64, log: bool, span: f64) -> String {
    if log {
        // plotters puts a key point at every 1…9 × 10ⁿ of a short log range; labelling only
        // 1, 2 and 5 keeps the labels apart (the grid still shows every key point).
        let mantissa = v / 10f64.powf(v.log10().floor());
        let near = |m: f64| (mantissa - m).abs() < 1e-6 * m;
        return if near(1.0) || near(2.0) || near(5.0) || near(10.0) {
            format!("{v:.0e}")
        } else {
            String::new()
        };
    }
    if v.abs() < 1e-9 * span {
        return "0".into();
    }
    if v.abs() < 1e-3 || v.abs() >= 1e5 {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.into()
        }
    }
}

const CHART: (u32, u32) = (680, 480);
const LINE_H: u32 = 18;

/// Legend width for the longest entry: 13 px text is about 7.5 px a character (SVG has no
/// font metrics; the viewer's font decides, so this errs wide).
fn legend_width(drawn: &[Drawn]) -> u32 {
    let chars = drawn
        .iter()
        .map(|d| d.legend.chars().count())
        .max()
        .unwrap_or(0);
    (48 + (chars as f64 * 7.5) as u32).max(160)
}

/// Draws `fig` from the results to `path`; returns false (and writes nothing) when none of
/// its cases ran or yielded a drawable point.
pub fn write_svg(fig: &Figure, results: &[CaseResult], path: &Path) -> Result<bool, String> {
    let drawn = collect(fig, results);
    if drawn.is_empty() {
        return Ok(false);
    }
    let all = || drawn.iter().flat_map(|d| d.points.iter());
    let (x0, x1) = span(all().map(|p| p.0), fig.log_x);
    let (y0, y1) = span(all().map(|p| p.1), fig.log_y);
    let height = (CHART.1 + 30).max(60 + LINE_H * drawn.len() as u32);
    let err = |e: String| format!("figure `{}`: {e}", fig.id);
    {
        let width = CHART.0 + legend_width(&drawn);
        let root = SVGBackend::new(path, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        // The caption spans the legend too: long titles stay on the page.
        let body = root
            .titled(&fig.title, ("sans-serif", 17))
            .map_err(|e| err(e.to_string()))?;
        let (chart, legend) = body.split_horizontally(CHART.0);
        let chart = chart.shrink((0, 0), (CHART.0, CHART.1));
        let lin = |a: f64, b: f64| -> RangedCoordf64 { (a..b).into() };
        let lg = |a: f64, b: f64| -> LogCoord<f64> { (a..b).log_scale().into() };
        let spans = (x1 - x0, y1 - y0);
        match (fig.log_x, fig.log_y) {
            (false, false) => plot(&chart, fig, (lin(x0, x1), lin(y0, y1)), spans, &drawn),
            (true, false) => plot(&chart, fig, (lg(x0, x1), lin(y0, y1)), spans, &drawn),
            (false, true) => plot(&chart, fig, (lin(x0, x1), lg(y0, y1)), spans, &drawn),
            (true, true) => plot(&chart, fig, (lg(x0, x1), lg(y0, y1)), spans, &drawn),
        }
        .map_err(err)?;
        draw_legend(&legend, &drawn).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(true)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn plot<X, Y>(
    area: &Area,
    fig: &Figure,
    (x, y): (X, Y),
    span: (f64, f64),
    drawn: &[Drawn],
) -> Result<(), String>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x, y)
        .map_err(e)?;
    let (lx, ly) = (fig.log_x, fig.log_y);
    let (sx, sy) = (span.0, span.1);
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .x_label_formatter(&|v| tick(*v, lx, sx))
        .y_label_formatter(&|v| tick(*v, ly, sy))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    for d in drawn {
        let line = ShapeStyle::from(&d.colour).stroke_width(2);
        let pts = d.points.iter().copied();
        match d.series.style {
            Style::Line | Style::LinePoints => {
                chart
                    .draw_series(LineSeries::new(pts.clone(), line))
                    .map_err(e)?;
            }
            Style::Dashed => {
                chart
                    .draw_series(DashedLineSeries::new(pts.clone(), 7, 5, line))
                    .map_err(e)?;
            }
            Style::Points => {}
        }
        if matches!(d.series.style, Style::Points | Style::LinePoints) {
            let fill = d.colour.filled();
            chart
                .draw_series(pts.clone().map(|p| Circle::new(p, 4, fill)))
                .map_err(e)?;
        }
        if !d.series.point_labels.is_empty() {
            let labelled = d
                .series
                .x
                .iter()
                .zip(&d.series.y)
                .zip(&d.series.point_labels);
            let font = ("sans-serif", 12).into_font().color(&BLACK);
            for ((&x, &y), text) in labelled {
                if d.points.contains(&(x, y)) {
                    let el =
                        EmptyElement::at((x, y)) + Text::new(text.clone(), (6, -14), font.clone());
                    chart.draw_series(std::iter::once(el)).map_err(e)?;
                }
            }
        }
    }
    Ok(())
}

fn draw_legend(area: &Area, drawn: &[Drawn]) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    for (i, d) in drawn.iter().enumerate() {
        let y = 20 + (i as u32 * LINE_H) as i32;
        let style = ShapeStyle::from(&d.colour).stroke_width(2);
        match d.series.style {
            Style::Points => {}
            Style::Dashed => {
                for s in [0, 12] {
                    area.draw(&PathElement::new(vec![(4 + s, y), (12 + s, y)], style))
                        .map_err(e)?;
                }
            }
            _ => area
                .draw(&PathElement::new(vec![(4, y), (28, y)], style))
                .map_err(e)?,
        }
        if matches!(d.series.style, Style::Points | Style::LinePoints) {
            area.draw(&Circle::new((16, y), 4, d.colour.filled()))
                .map_err(e)?;
        }
        area.draw(&Text::new(d.legend.clone(), (36, y - 7), font.clone()))
            .map_err(e)?;
    }
    Ok(())
}
