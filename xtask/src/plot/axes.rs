//! Axes, ranges, tick labels and the side-by-side layout shared by the figures.

use super::*;

pub(super) fn draw_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("drawing {}: {e:?}", path.display())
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

pub(super) fn finite(values: &[f64]) -> impl Iterator<Item = f64> + '_ {
    values.iter().copied().filter(|v| v.is_finite())
}

pub(super) fn padded_range(lo: f64, hi: f64) -> (f64, f64) {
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
pub(super) fn chart_builder<'a, 'b>(
    area: &'a Area<'b>,
    title: &str,
) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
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

/// A titled SVG of `panels` side by side, each drawn by `draw` into its own area.
pub(super) fn side_by_side<P>(
    path: &Path,
    title: &str,
    panels: &[P],
    size: (u32, u32),
    draw: impl Fn(&Area<'_>, &P) -> Result<(), DrawingAreaErrorKind<std::io::Error>>,
) -> anyhow::Result<()> {
    // Drawn into memory, then written whole (fwpi::write_atomic).
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(path))?;
        let body = root.titled(title, (FONT, 24)).map_err(draw_err(path))?;
        let areas = body.split_evenly((1, panels.len().max(1)));
        for (panel, area) in panels.iter().zip(&areas) {
            draw(area, panel).map_err(draw_err(path))?;
        }
        root.present().map_err(draw_err(path))?;
    }
    Ok(fwpi::write_atomic(path, svg.as_bytes())?)
}

/// A continuous axis over [0, n) whose ticks sit at the centres of the n unit-wide groups (the
/// labels come from a formatter).
#[derive(Debug, Clone)]
pub(super) struct GroupAxis {
    n: usize,
}

impl GroupAxis {
    pub(super) fn new(n: usize) -> Self {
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
pub(super) fn box_slot(g: usize, k: usize, count: usize) -> (f64, f64) {
    let count = count.max(1) as f64;
    let centre = g as f64 + 0.1 + 0.8 * (k as f64 + 0.5) / count;
    (centre, 0.8 / count * 0.7)
}

pub(super) fn group_labeller(labels: &[String]) -> impl Fn(&f64) -> String + '_ {
    move |x: &f64| {
        let g = (x - 0.5).round();
        if g >= 0.0 && (g as usize) < labels.len() && (x - 0.5 - g).abs() < 1e-6 {
            labels[g as usize].clone()
        } else {
            String::new()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
