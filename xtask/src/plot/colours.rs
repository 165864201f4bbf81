//! The colours of the figures: one per target type, and the viridis and diverging scales.

use super::*;
use fwpi::ModelKind;

/// The colour of a target type, the same in every figure (Okabe–Ito palette).
pub fn target_colour(target: TargetType) -> RGBColor {
    match target {
        TargetType::Learned(ModelKind::Joint) => RGBColor(213, 94, 0),
        TargetType::Learned(ModelKind::Single) => RGBColor(0, 114, 178),
        TargetType::Learned(ModelKind::Fleet) => RGBColor(0, 158, 115),
        TargetType::Learned(ModelKind::Icm) => RGBColor(204, 121, 167),
        TargetType::Oracle => RGBColor(86, 86, 86),
    }
}

/// Linear interpolation through evenly spaced colour stops, `t` in [0, 1].
pub(super) fn interpolate(stops: &[(u8, u8, u8)], t: f64) -> RGBColor {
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

pub(super) fn text_colour_on(c: RGBColor) -> RGBColor {
    let luminance = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
    if luminance < 128.0 { WHITE } else { BLACK }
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
}
