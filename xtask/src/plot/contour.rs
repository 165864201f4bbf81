//! Value functions as filled contours (marching squares) with support points, rollout and goal.

use super::*;

/// Value functions as filled contours (20 bands on one colour scale, from the lowest to the
/// highest value of all panels, so that panels compare), with the support points, the rollout
/// and the goal.
pub fn value_contours(
    path: &Path,
    title: &str,
    panels: &[ValuePanel],
    size: (u32, u32),
) -> anyhow::Result<()> {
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

pub(super) const BANDS: usize = 20;

pub(super) fn draw_value_panel(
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
pub(super) type Segment = ((f64, f64), (f64, f64));

pub(super) fn contour_segments(panel: &ValuePanel, level: f64, out: &mut Vec<Segment>) {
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
