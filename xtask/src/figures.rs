//! The report's SVG figures (plotters, pure-Rust SVG backend).
//!
//! Every function here draws from plain data (no run records, no GP), so the report decides what
//! to plot and the tests can draw every figure from synthetic numbers:
//!
//! - [`box_plots`]: box plots of a metric, one box per target type per group, notes (success
//!   rate, fit seconds) above each box, optional dashed reference lines;
//! - [`sensitivity_plot`]: box plots per source-A power level above the success rate per level;
//! - [`correlation_heatmaps`]: corr(G) matrices, one panel per output dimension, cells annotated;
//! - [`value_contours`]: value functions on a grid as filled contours on one colour scale shared
//!   by the panels, with the support points, the rollout and the goal;
//! - [`line_charts`]: lines over a numeric x axis (log-scaled if asked), one per target type,
//!   solid or dashed (the sample-efficiency figure: success against target samples).
//!
//! Box plots follow Tukey: the box spans the quartiles (linear interpolation between order
//! statistics, [`crate::report::quantile`]), the line is the median, the whiskers reach the most
//! extreme observation within 1.5 IQR of the box, and points beyond are drawn as outliers
//! (hollow circles). Boxes of at most 60 runs (every box of the default study) show every
//! observation as a small dot too, spread sideways in a fixed pattern so that equal values stay
//! visible.

use std::path::Path;

use fwpi::TargetType;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::report::box_stats;

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

const FONT: &str = "sans-serif";

/// Up to this many observations a box also shows every observation as a dot.
const FEW_RUNS: usize = 60;

/// The colour of a target type, the same in every figure (Okabe–Ito palette).
pub fn target_colour(target: TargetType) -> RGBColor {
    match target {
        TargetType::Joint => RGBColor(213, 94, 0),
        TargetType::Single => RGBColor(0, 114, 178),
        TargetType::Fleet => RGBColor(0, 158, 115),
        TargetType::Icm => RGBColor(204, 121, 167),
        TargetType::Oracle => RGBColor(86, 86, 86),
    }
}

/// The values of one box.
#[derive(Debug, Clone)]
pub struct BoxSeries {
    /// Target type (colour and legend).
    pub target: TargetType,
    /// Observations (non-finite ones are ignored).
    pub values: Vec<f64>,
    /// Lines of text written above the box, top line first (e.g. the success rate).
    pub notes: Vec<String>,
}

/// A labelled position on the x axis with one box per series.
#[derive(Debug, Clone)]
pub struct BoxGroup {
    /// The x label.
    pub label: String,
    /// The boxes, left to right.
    pub series: Vec<BoxSeries>,
}

/// A dashed horizontal reference line.
#[derive(Debug, Clone)]
pub struct RefLine {
    /// Where it lies on the y axis.
    pub value: f64,
    /// Its legend entry.
    pub label: String,
}

/// Corner of the plotting area that holds the legend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// Upper right.
    UpperRight,
    /// Lower right.
    LowerRight,
}

impl Corner {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Corner::UpperRight => SeriesLabelPosition::UpperRight,
            Corner::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

/// One chart of box plots.
#[derive(Debug, Clone)]
pub struct BoxPanel {
    /// Chart title.
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// The groups along the x axis.
    pub groups: Vec<BoxGroup>,
    /// Dashed reference lines (with a legend entry each).
    pub ref_lines: Vec<RefLine>,
    /// Draw a legend of the target colours (useful when a group holds several boxes).
    pub target_legend: bool,
    /// Where the legend goes.
    pub legend: Corner,
}

/// Success rates (fractions) of one target type, one per box group (None where unknown).
#[derive(Debug, Clone)]
pub struct RateSeries {
    /// Target type.
    pub target: TargetType,
    /// Per group of the box panel: the rate in [0, 1].
    pub rates: Vec<Option<f64>>,
}

/// One panel of corr(G).
#[derive(Debug, Clone)]
pub struct Heatmap {
    /// Panel title (the output dimension).
    pub title: String,
    /// Member labels (T, SA, SB, …).
    pub labels: Vec<String>,
    /// The M × M matrix, row-major.
    pub values: Vec<Vec<f64>>,
}

/// A value function on a regular grid.
#[derive(Debug, Clone)]
pub struct ValuePanel {
    /// Panel title.
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// Grid coordinates along x (ascending, n_x of them).
    pub x: Vec<f64>,
    /// Grid coordinates along y (ascending, n_y of them).
    pub y: Vec<f64>,
    /// Values, `values[iy * n_x + ix]` at `(x[ix], y[iy])`.
    pub values: Vec<f64>,
    /// Support points (drawn as dots).
    pub support: Vec<(f64, f64)>,
    /// The rollout's states (drawn as a line).
    pub trajectory: Vec<(f64, f64)>,
    /// The goal (drawn as a cross).
    pub goal: Option<(f64, f64)>,
}

fn draw_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> String + '_ {
    move |e| format!("drawing {}: {e:?}", path.display())
}

/// A short number for labels: 3 significant digits, no exponent for ordinary magnitudes.
pub fn short_number(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// Tick labels for an axis over [lo, hi]: as many decimals as a tenth of the span needs, no
/// "-0".
pub fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let step = (hi - lo).abs() / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        2
    };
    let big = lo.abs().max(hi.abs()) >= 1e5;
    move |v: &f64| {
        if big {
            return format!("{v:.1e}");
        }
        let s = format!("{v:.decimals$}");
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            "0".into()
        } else {
            s
        }
    }
}

fn finite(values: &[f64]) -> impl Iterator<Item = f64> + '_ {
    values.iter().copied().filter(|v| v.is_finite())
}

fn padded_range(lo: f64, hi: f64) -> (f64, f64) {
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        0.05 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// The margins and label areas of the box, rate and line charts; captioned unless `title` is empty.
fn chart_builder<'a, 'b>(area: &'a Area<'b>, title: &str) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut builder = ChartBuilder::on(area);
    if !title.is_empty() {
        builder.caption(title, (FONT, 18));
    }
    builder
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(70);
    builder
}

/// Box plots, one chart per panel side by side, written to `path` (`size` in pixels).
pub fn box_plots(
    path: &Path,
    title: &str,
    panels: &[BoxPanel],
    size: (u32, u32),
) -> Result<(), String> {
    side_by_side(path, title, panels, size, draw_box_panel)
}

/// A titled SVG of `panels` side by side, each drawn by `draw` into its own area.
fn side_by_side<P>(
    path: &Path,
    title: &str,
    panels: &[P],
    size: (u32, u32),
    draw: impl Fn(&Area<'_>, &P) -> Result<(), DrawingAreaErrorKind<std::io::Error>>,
) -> Result<(), String> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let body = root.titled(title, (FONT, 24)).map_err(draw_err(path))?;
    let areas = body.split_evenly((1, panels.len().max(1)));
    for (panel, area) in panels.iter().zip(&areas) {
        draw(area, panel).map_err(draw_err(path))?;
    }
    root.present().map_err(draw_err(path))
}

/// A continuous axis over [0, n) whose ticks sit at the centres of the n unit-wide groups (the
/// labels come from a formatter).
#[derive(Debug, Clone)]
struct GroupAxis {
    n: usize,
}

impl GroupAxis {
    fn new(n: usize) -> Self {
        Self { n: n.max(1) }
    }
}

impl Ranged for GroupAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = value / self.n as f64;
        limit.0 + (t * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            (0..self.n).map(|g| g as f64 + 0.5).collect()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        0.0..self.n as f64
    }
}

/// Where box `k` of `count` in group `g` is centred, and its width, on the group axis.
fn box_slot(g: usize, k: usize, count: usize) -> (f64, f64) {
    let count = count.max(1) as f64;
    let centre = g as f64 + 0.1 + 0.8 * (k as f64 + 0.5) / count;
    (centre, 0.8 / count * 0.7)
}

fn group_labeller(labels: &[String]) -> impl Fn(&f64) -> String + '_ {
    move |x: &f64| {
        let g = (x - 0.5).round();
        if g >= 0.0 && (g as usize) < labels.len() && (x - 0.5 - g).abs() < 1e-6 {
            labels[g as usize].clone()
        } else {
            String::new()
        }
    }
}

fn draw_box_panel(
    area: &Area<'_>,
    panel: &BoxPanel,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let all: Vec<f64> = panel
        .groups
        .iter()
        .flat_map(|g| g.series.iter().flat_map(|s| finite(&s.values)))
        .chain(
            panel
                .ref_lines
                .iter()
                .map(|r| r.value)
                .filter(|v| v.is_finite()),
        )
        .collect();
    let n_groups = panel.groups.len().max(1);
    if all.is_empty() {
        area.draw(&Text::new(
            format!("{}: no runs", panel.title),
            (20, 40),
            (FONT, 18).into_font(),
        ))?;
        return Ok(());
    }
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (y_lo, mut y_hi) = padded_range(lo, hi);
    let note_lines = panel
        .groups
        .iter()
        .flat_map(|g| g.series.iter().map(|s| s.notes.len()))
        .max()
        .unwrap_or(0);
    let line_height = 0.065 * (y_hi - y_lo);
    y_hi += line_height * note_lines as f64;
    let labels: Vec<String> = panel.groups.iter().map(|g| g.label.clone()).collect();

    let mut chart = chart_builder(area, &panel.title)
        .build_cartesian_2d(GroupAxis::new(n_groups), y_lo..y_hi)?;
    let labeller = group_labeller(&labels);
    let y_ticks = tick_formatter(y_lo, y_hi);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(BLACK.mix(0.04))
        .x_labels(panel.groups.len() + 1)
        .x_label_formatter(&labeller)
        .y_label_formatter(&y_ticks)
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .draw()?;

    let note_top = hi + 0.05 * (hi - lo).max(f64::MIN_POSITIVE);
    for (g, group) in panel.groups.iter().enumerate() {
        for (k, series) in group.series.iter().enumerate() {
            let (c, w) = box_slot(g, k, group.series.len());
            let colour = target_colour(series.target);
            let values: Vec<f64> = finite(&series.values).collect();
            if let Some(b) = box_stats(&values) {
                let stroke = colour.stroke_width(2);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(c - w / 2.0, b.q1), (c + w / 2.0, b.q3)],
                    colour.mix(0.3).filled(),
                )))?;
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(c - w / 2.0, b.q1), (c + w / 2.0, b.q3)],
                    stroke,
                )))?;
                let lines = [
                    vec![(c, b.q3), (c, b.whisker_high)],
                    vec![(c, b.q1), (c, b.whisker_low)],
                    vec![(c - w / 4.0, b.whisker_high), (c + w / 4.0, b.whisker_high)],
                    vec![(c - w / 4.0, b.whisker_low), (c + w / 4.0, b.whisker_low)],
                ];
                chart.draw_series(lines.into_iter().map(|l| PathElement::new(l, stroke)))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(c - w / 2.0, b.median), (c + w / 2.0, b.median)],
                    BLACK.stroke_width(3),
                )))?;
                chart.draw_series(
                    b.outliers
                        .iter()
                        .map(|&v| Circle::new((c, v), 3, colour.stroke_width(1))),
                )?;
                // With few runs the box says little: show the observations too, spread over
                // the box's width (a fixed low-discrepancy pattern: the same figure every time).
                if values.len() <= FEW_RUNS {
                    chart.draw_series(values.iter().enumerate().map(|(i, &v)| {
                        let offset = ((i as f64 * 0.618_033_988_75).fract() - 0.5) * 0.8 * w;
                        Circle::new((c + offset, v), 2, BLACK.mix(0.55).filled())
                    }))?;
                }
            }
            let style = (FONT, 13)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Bottom));
            let n = series.notes.len();
            for (i, note) in series.notes.iter().enumerate() {
                let y = note_top + line_height * (n - 1 - i) as f64;
                chart.draw_series(std::iter::once(Text::new(
                    note.clone(),
                    (c, y),
                    style.clone(),
                )))?;
            }
        }
    }

    let mut legend = false;
    for (i, r) in panel.ref_lines.iter().enumerate() {
        let colour = if i % 2 == 0 {
            RGBColor(90, 90, 90)
        } else {
            RGBColor(200, 30, 30)
        };
        let style = colour.stroke_width(2);
        chart
            .draw_series(std::iter::once(DashedPathElement::new(
                vec![(0.0, r.value), (n_groups as f64, r.value)],
                8,
                5,
                style,
            )))?
            .label(r.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
        legend = true;
    }
    if panel.target_legend {
        let mut seen: Vec<TargetType> = Vec::new();
        for s in panel.groups.iter().flat_map(|g| &g.series) {
            if !seen.contains(&s.target) {
                seen.push(s.target);
            }
        }
        for t in seen {
            let colour = target_colour(t);
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                .label(t.name())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 16, y + 6)], colour.mix(0.6).filled())
                });
            legend = true;
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .position(panel.legend.position())
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 13))
            .draw()?;
    }
    Ok(())
}

/// The sensitivity figure: `boxes` on top, and below it one line of success rates per target
/// type over the same groups.
pub fn sensitivity_plot(
    path: &Path,
    title: &str,
    boxes: &BoxPanel,
    rates: &[RateSeries],
    size: (u32, u32),
) -> Result<(), String> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let body = root.titled(title, (FONT, 24)).map_err(draw_err(path))?;
    let (top, bottom) = body.split_vertically((size.1 as f64 * 0.6) as u32);
    draw_box_panel(&top, boxes).map_err(draw_err(path))?;
    draw_rates(&bottom, boxes, rates).map_err(draw_err(path))?;
    root.present().map_err(draw_err(path))
}

fn draw_rates(
    area: &Area<'_>,
    boxes: &BoxPanel,
    rates: &[RateSeries],
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let n_groups = boxes.groups.len().max(1);
    let labels: Vec<String> = boxes.groups.iter().map(|g| g.label.clone()).collect();
    let mut chart = chart_builder(area, "success rate")
        .build_cartesian_2d(GroupAxis::new(n_groups), 0.0..105.0f64)?;
    let labeller = group_labeller(&labels);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(BLACK.mix(0.04))
        .x_labels(boxes.groups.len() + 1)
        .x_label_formatter(&labeller)
        .y_label_formatter(&|v| format!("{v:.0}%"))
        .x_desc(boxes.x_label.as_str())
        .y_desc("success (%)")
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .draw()?;
    let mut any = false;
    for series in rates {
        let colour = target_colour(series.target);
        let points: Vec<(f64, f64)> = series
            .rates
            .iter()
            .enumerate()
            .filter_map(|(g, r)| r.map(|r| (g as f64 + 0.5, 100.0 * r)))
            .collect();
        if points.is_empty() {
            continue;
        }
        any = true;
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
            .label(series.target.name())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(2))
            });
        chart.draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 4, colour.filled())),
        )?;
    }
    if any {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 13))
            .draw()?;
    }
    Ok(())
}

/// One line of a [`LinePanel`].
#[derive(Debug, Clone)]
pub struct Line {
    /// Target type (colour).
    pub target: TargetType,
    /// Legend entry.
    pub label: String,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// Points (x, y); a None y breaks the line.
    pub points: Vec<(f64, Option<f64>)>,
}

/// One chart of lines over a numeric x axis.
#[derive(Debug, Clone)]
pub struct LinePanel {
    /// Chart title.
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// Log-scaled x axis, ticks at the points' x values.
    pub log_x: bool,
    /// The y range (None: the data's, padded).
    pub y_range: Option<(f64, f64)>,
    /// The lines.
    pub lines: Vec<Line>,
    /// Where the legend goes.
    pub legend: Corner,
}

/// Line charts, one per panel side by side, written to `path` (`size` in pixels).
pub fn line_charts(
    path: &Path,
    title: &str,
    panels: &[LinePanel],
    size: (u32, u32),
) -> Result<(), String> {
    side_by_side(path, title, panels, size, draw_line_panel)
}

fn draw_line_panel(
    area: &Area<'_>,
    panel: &LinePanel,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let xs: Vec<f64> = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.0))
        .filter(|x| x.is_finite() && (!panel.log_x || *x > 0.0))
        .collect();
    let ys: Vec<f64> = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter().filter_map(|p| p.1))
        .filter(|y| y.is_finite())
        .collect();
    if xs.is_empty() || ys.is_empty() {
        area.draw(&Text::new(
            format!("{}: no data", panel.title),
            (20, 40),
            (FONT, 18).into_font(),
        ))?;
        return Ok(());
    }
    let t = |x: f64| if panel.log_x { x.ln() } else { x };
    let (x_lo, x_hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(t(x)), b.max(t(x)))
        });
    let (x_lo, x_hi) = padded_range(x_lo, x_hi);
    let (y_lo, y_hi) = panel.y_range.unwrap_or_else(|| {
        let (a, b) = ys
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
                (a.min(y), b.max(y))
            });
        padded_range(a, b)
    });
    let mut ticks: Vec<f64> = xs.clone();
    ticks.sort_by(f64::total_cmp);
    ticks.dedup();
    let mut chart = chart_builder(area, &panel.title).build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
    let y_ticks = tick_formatter(y_lo, y_hi);
    // Tick labels at the data's x values only (the axis is in transformed units).
    let x_label = |v: &f64| {
        ticks
            .iter()
            .find(|&&x| (t(x) - v).abs() < 1e-9 * (1.0 + v.abs()))
            .map_or(String::new(), |&x| {
                if x.fract() == 0.0 && x.abs() < 1e9 {
                    format!("{x:.0}")
                } else {
                    short_number(x)
                }
            })
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(BLACK.mix(0.04))
        .x_labels(0)
        .y_label_formatter(&y_ticks)
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .draw()?;
    let style = (FONT, 13)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for &x in &ticks {
        let label = x_label(&t(x));
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(t(x), y_lo), (t(x), y_hi)],
            BLACK.mix(0.06),
        )))?;
        chart.draw_series(std::iter::once(
            EmptyElement::at((t(x), y_lo)) + Text::new(label, (0, 4), style.clone()),
        ))?;
    }
    for line in &panel.lines {
        let colour = target_colour(line.target);
        let stroke = colour.stroke_width(2);
        // Runs of consecutive known points are drawn as one path each.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for &(x, y) in &line.points {
            match y {
                Some(y) if y.is_finite() && (!panel.log_x || x > 0.0) => {
                    runs.last_mut().expect("never empty").push((t(x), y));
                }
                _ => runs.push(Vec::new()),
            }
        }
        let mut first = true;
        for run in runs.into_iter().filter(|r| !r.is_empty()) {
            if line.dashed {
                let series = chart.draw_series(std::iter::once(DashedPathElement::new(
                    run.clone(),
                    7,
                    5,
                    stroke,
                )))?;
                if first {
                    series.label(line.label.as_str()).legend(move |(x, y)| {
                        DashedPathElement::new(vec![(x, y), (x + 22, y)], 5, 3, stroke)
                    });
                }
                chart.draw_series(
                    run.iter()
                        .map(|&p| Circle::new(p, 4, colour.stroke_width(2))),
                )?;
            } else {
                let series =
                    chart.draw_series(std::iter::once(PathElement::new(run.clone(), stroke)))?;
                if first {
                    series
                        .label(line.label.as_str())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], stroke));
                }
                chart.draw_series(run.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
            }
            first = false;
        }
    }
    chart
        .configure_series_labels()
        .position(panel.legend.position())
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 13))
        .draw()?;
    Ok(())
}

/// Linear interpolation through evenly spaced colour stops, `t` in [0, 1].
fn interpolate(stops: &[(u8, u8, u8)], t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (stops[i], stops[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Matplotlib's viridis (eight stops), `t` in [0, 1].
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 8] = [
        (68, 1, 84),
        (70, 50, 127),
        (54, 92, 141),
        (39, 127, 143),
        (31, 162, 136),
        (74, 194, 110),
        (160, 219, 57),
        (254, 232, 37),
    ];
    interpolate(&STOPS, t)
}

/// A blue–white–red diverging scale for correlations, `v` in [−1, 1].
pub fn diverging(v: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 3] = [(59, 76, 192), (240, 240, 240), (180, 4, 38)];
    interpolate(&STOPS, 0.5 * (v + 1.0))
}

fn text_colour_on(c: RGBColor) -> RGBColor {
    let luminance = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
    if luminance < 128.0 { WHITE } else { BLACK }
}

/// Correlation matrices, one panel per entry of `maps`, each cell coloured and annotated.
pub fn correlation_heatmaps(
    path: &Path,
    title: &str,
    maps: &[Heatmap],
    size: (u32, u32),
) -> Result<(), String> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let body = root.titled(title, (FONT, 24)).map_err(draw_err(path))?;
    let (panels, bar) = body.split_horizontally(size.0.saturating_sub(110));
    let areas = panels.split_evenly((1, maps.len().max(1)));
    for (map, area) in maps.iter().zip(&areas) {
        draw_heatmap(area, map).map_err(draw_err(path))?;
    }
    draw_colour_bar(
        &bar,
        -1.0,
        1.0,
        "correlation",
        &|t| diverging(2.0 * t - 1.0),
        40,
    )
    .map_err(draw_err(path))?;
    root.present().map_err(draw_err(path))
}

fn draw_heatmap(
    area: &Area<'_>,
    map: &Heatmap,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let m = map.values.len();
    let mut chart = ChartBuilder::on(area)
        .caption(&map.title, (FONT, 18))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(GroupAxis::new(m), GroupAxis::new(m))?;
    let labels = map.labels.clone();
    let x_lab = |x: &f64| {
        let j = (x - 0.5).round() as usize;
        labels.get(j).cloned().unwrap_or_default()
    };
    // Row 0 at the top: row i is drawn at y = m − 1 − i.
    let y_lab = |y: &f64| {
        let k = (y - 0.5).round() as usize;
        m.checked_sub(1 + k)
            .and_then(|i| labels.get(i).cloned())
            .unwrap_or_default()
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(m + 1)
        .y_labels(m + 1)
        .x_label_formatter(&x_lab)
        .y_label_formatter(&y_lab)
        .label_style((FONT, 15))
        .draw()?;
    let font = (FONT, if m > 5 { 11 } else { 16 }).into_font();
    for (i, row) in map.values.iter().enumerate() {
        let y = (m - 1 - i) as f64;
        for (j, &v) in row.iter().enumerate() {
            let colour = diverging(v);
            chart.draw_series(std::iter::once(Rectangle::new(
                [(j as f64, y), (j as f64 + 1.0, y + 1.0)],
                colour.filled(),
            )))?;
            let style = font
                .color(&text_colour_on(colour))
                .pos(Pos::new(HPos::Center, VPos::Center));
            let mut label = format!("{v:.2}");
            if label == "-0.00" {
                label = "0.00".into();
            }
            chart.draw_series(std::iter::once(Text::new(
                label,
                (j as f64 + 0.5, y + 0.5),
                style,
            )))?;
        }
    }
    Ok(())
}

fn draw_colour_bar(
    area: &Area<'_>,
    lo: f64,
    hi: f64,
    label: &str,
    // Colour of a position t in [0, 1] along the bar.
    scale: &dyn Fn(f64) -> RGBColor,
    bands: usize,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(label, (FONT, 13))
        .margin_top(20)
        .margin_bottom(50)
        .margin_left(10)
        .margin_right(5)
        .right_y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0f64, lo..hi)?;
    let ticks = tick_formatter(lo, hi);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&ticks)
        .label_style((FONT, 12))
        .draw()?;
    let step = (hi - lo) / bands as f64;
    chart.draw_series((0..bands).map(|k| {
        let a = lo + step * k as f64;
        let t = (k as f64 + 0.5) / bands as f64;
        Rectangle::new([(0.0, a), (1.0, a + step)], scale(t).filled())
    }))?;
    Ok(())
}

/// Value functions as filled contours (20 bands on one colour scale, from the lowest to the
/// highest value of all panels, so that panels compare), with the support points, the rollout
/// and the goal.
pub fn value_contours(
    path: &Path,
    title: &str,
    panels: &[ValuePanel],
    size: (u32, u32),
) -> Result<(), String> {
    let all = panels.iter().flat_map(|p| finite(&p.values));
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let scale = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 0.5, lo + 0.5)
    } else {
        (0.0, 1.0)
    };
    side_by_side(path, title, panels, size, |area, panel| {
        draw_value_panel(area, panel, scale)
    })
}

const BANDS: usize = 20;

fn draw_value_panel(
    area: &Area<'_>,
    panel: &ValuePanel,
    (lo, hi): (f64, f64),
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let (nx, ny) = (panel.x.len(), panel.y.len());
    if nx < 2 || ny < 2 || panel.values.len() != nx * ny {
        area.draw(&Text::new(
            format!("{}: no grid", panel.title),
            (20, 40),
            (FONT, 16).into_font(),
        ))?;
        return Ok(());
    }
    let (w, _) = area.dim_in_pixel();
    let (plot, bar) = area.split_horizontally(w.saturating_sub(100));
    let band_of = |v: f64| -> usize {
        if !v.is_finite() {
            return 0;
        }
        (((v - lo) / (hi - lo) * BANDS as f64).floor() as isize).clamp(0, BANDS as isize - 1)
            as usize
    };
    let band_colour = |b: usize| viridis((b as f64 + 0.5) / BANDS as f64);

    // Cell edges halfway between grid points.
    let edges = |c: &[f64]| -> Vec<f64> {
        let n = c.len();
        let mut e = Vec::with_capacity(n + 1);
        e.push(c[0] - 0.5 * (c[1] - c[0]));
        for i in 0..n - 1 {
            e.push(0.5 * (c[i] + c[i + 1]));
        }
        e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
        e
    };
    let (ex, ey) = (edges(&panel.x), edges(&panel.y));
    let mut chart = ChartBuilder::on(&plot)
        .caption(&panel.title, (FONT, 16))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(ex[0]..ex[nx], ey[0]..ey[ny])?;
    let (x_ticks, y_ticks) = (tick_formatter(ex[0], ex[nx]), tick_formatter(ey[0], ey[ny]));
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&x_ticks)
        .y_label_formatter(&y_ticks)
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .draw()?;
    // Runs of equal band along each row become one rectangle.
    let mut cells = Vec::new();
    for iy in 0..ny {
        let mut start = 0;
        while start < nx {
            let b = band_of(panel.values[iy * nx + start]);
            let mut end = start + 1;
            while end < nx && band_of(panel.values[iy * nx + end]) == b {
                end += 1;
            }
            cells.push(Rectangle::new(
                [(ex[start], ey[iy]), (ex[end], ey[iy + 1])],
                band_colour(b).filled(),
            ));
            start = end;
        }
    }
    chart.draw_series(cells)?;
    // Contour lines at every other band boundary (marching squares, one segment per crossing).
    let mut segments = Vec::new();
    for level_index in (2..BANDS).step_by(2) {
        let level = lo + (hi - lo) * level_index as f64 / BANDS as f64;
        contour_segments(panel, level, &mut segments);
    }
    chart.draw_series(
        segments
            .into_iter()
            .map(|(a, b)| PathElement::new(vec![a, b], WHITE.mix(0.6).stroke_width(1))),
    )?;
    chart.draw_series(
        panel
            .support
            .iter()
            .map(|&p| Circle::new(p, 2, BLACK.mix(0.7).filled())),
    )?;
    if panel.trajectory.len() > 1 {
        chart.draw_series(std::iter::once(PathElement::new(
            panel.trajectory.clone(),
            RGBColor(255, 80, 80).stroke_width(2),
        )))?;
        chart.draw_series(std::iter::once(Circle::new(
            panel.trajectory[0],
            5,
            RGBColor(255, 80, 80).filled(),
        )))?;
    }
    if let Some(goal) = panel.goal {
        chart.draw_series(std::iter::once(Cross::new(goal, 9, RED.stroke_width(4))))?;
        chart.draw_series(std::iter::once(
            EmptyElement::at(goal)
                + Text::new(
                    "goal",
                    (-10, -10),
                    (FONT, 14)
                        .into_font()
                        .color(&RED)
                        .pos(Pos::new(HPos::Right, VPos::Bottom)),
                ),
        ))?;
    }
    draw_colour_bar(&bar, lo, hi, "value", &viridis, BANDS)?;
    Ok(())
}

/// Marching squares: the segments where the grid's bilinear surface crosses `level`.
type Segment = ((f64, f64), (f64, f64));

fn contour_segments(panel: &ValuePanel, level: f64, out: &mut Vec<Segment>) {
    let (nx, ny) = (panel.x.len(), panel.y.len());
    let v = |ix: usize, iy: usize| panel.values[iy * nx + ix];
    for iy in 0..ny - 1 {
        for ix in 0..nx - 1 {
            // Corners counter-clockwise from bottom left.
            let corners = [
                (panel.x[ix], panel.y[iy], v(ix, iy)),
                (panel.x[ix + 1], panel.y[iy], v(ix + 1, iy)),
                (panel.x[ix + 1], panel.y[iy + 1], v(ix + 1, iy + 1)),
                (panel.x[ix], panel.y[iy + 1], v(ix, iy + 1)),
            ];
            if corners.iter().any(|c| !c.2.is_finite()) {
                continue;
            }
            let mut crossings = Vec::with_capacity(4);
            for e in 0..4 {
                let (a, b) = (corners[e], corners[(e + 1) % 4]);
                if (a.2 < level) != (b.2 < level) {
                    let t = (level - a.2) / (b.2 - a.2);
                    crossings.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
                }
            }
            match crossings.len() {
                2 => out.push((crossings[0], crossings[1])),
                4 => {
                    out.push((crossings[0], crossings[1]));
                    out.push((crossings[2], crossings[3]));
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_scales_hit_their_ends() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(254, 232, 37));
        assert_eq!(diverging(0.0), RGBColor(240, 240, 240));
        assert_eq!(diverging(-2.0), RGBColor(59, 76, 192));
    }

    #[test]
    fn tick_labels() {
        let f = tick_formatter(1.02, 1.05);
        assert_eq!(f(&1.045), "1.045");
        let f = tick_formatter(0.0, 200.0);
        assert_eq!(f(&80.0), "80");
        let f = tick_formatter(-1.0, 1.0);
        assert_eq!(f(&-0.0), "0");
        assert_eq!(f(&0.5), "0.5");
    }

    #[test]
    fn short_numbers() {
        assert_eq!(short_number(1234.4), "1234");
        assert_eq!(short_number(12.34), "12.3");
        assert_eq!(short_number(1.0274), "1.03");
        assert_eq!(short_number(0.0), "0");
    }
}
