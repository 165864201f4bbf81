//! Line charts over a numeric x axis (the sample-efficiency figure, the yaw rows' figures), with
//! an optional spread (a vertical bar from a low to a high value) at each point.

use super::*;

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
    /// Spreads (x, low, high), each drawn as a vertical bar with caps in the line's colour
    /// (e.g. the quartiles around a median); empty for none.
    pub spread: Vec<(f64, f64, f64)>,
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
) -> anyhow::Result<()> {
    side_by_side(path, title, panels, size, draw_line_panel)
}

pub(super) fn draw_line_panel(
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
        .flat_map(|l| {
            l.points
                .iter()
                .filter_map(|p| p.1)
                .chain(l.spread.iter().flat_map(|&(_, lo, hi)| [lo, hi]))
        })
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
    // A bar's caps span a fixed share of the x range.
    let cap = 0.008 * (x_hi - x_lo);
    for line in &panel.lines {
        let colour = target_colour(line.target);
        let stroke = colour.stroke_width(2);
        for &(x, lo, hi) in &line.spread {
            if !(x.is_finite() && lo.is_finite() && hi.is_finite()) || (panel.log_x && x <= 0.0) {
                continue;
            }
            let thin = colour.mix(0.7).stroke_width(1);
            let tx = t(x);
            chart.draw_series([
                PathElement::new(vec![(tx, lo), (tx, hi)], thin),
                PathElement::new(vec![(tx - cap, lo), (tx + cap, lo)], thin),
                PathElement::new(vec![(tx - cap, hi), (tx + cap, hi)], thin),
            ])?;
        }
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
