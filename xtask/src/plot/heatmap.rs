//! Correlation matrices as annotated heat maps with a colour bar.

use super::*;

/// Correlation matrices, one panel per entry of `maps`, each cell coloured and annotated.
pub fn correlation_heatmaps(
    path: &Path,
    title: &str,
    maps: &[Heatmap],
    size: (u32, u32),
) -> anyhow::Result<()> {
    // Drawn into memory, then written whole (fwpi::write_atomic).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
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
        root.present().map_err(draw_err(path))?;
    }
    Ok(fwpi::write_atomic(path, svg.as_bytes())?)
}

pub(super) fn draw_heatmap(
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

pub(super) fn draw_colour_bar(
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
