//! Box plots (Tukey) and the sensitivity figure (box plots above success rates).

use super::*;

/// Box plots, one chart per panel side by side, written to `path` (`size` in pixels).
pub fn box_plots(
    path: &Path,
    title: &str,
    panels: &[BoxPanel],
    size: (u32, u32),
) -> anyhow::Result<()> {
    side_by_side(path, title, panels, size, draw_box_panel)
}

pub(super) fn draw_box_panel(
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
) -> anyhow::Result<()> {
    // Drawn into memory, then written whole (fwpi::write_atomic).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(path))?;
        let body = root.titled(title, (FONT, 24)).map_err(draw_err(path))?;
        let (top, bottom) = body.split_vertically((size.1 as f64 * 0.6) as u32);
        draw_box_panel(&top, boxes).map_err(draw_err(path))?;
        draw_rates(&bottom, boxes, rates).map_err(draw_err(path))?;
        root.present().map_err(draw_err(path))?;
    }
    Ok(fwpi::write_atomic(path, svg.as_bytes())?)
}

pub(super) fn draw_rates(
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
