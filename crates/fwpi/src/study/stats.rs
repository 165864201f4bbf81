//! Order statistics of run metrics, numpy's way.
//!
//! Quantiles are numpy's default ("linear", Hyndman & Fan type 7): for sorted x₀ ≤ … ≤ xₙ₋₁ and
//! p ∈ [0, 1], h = (n − 1)p and Q(p) = x⌊h⌋ + (h − ⌊h⌋)(x⌊h⌋₊₁ − x⌊h⌋). Boxes are Tukey's: whiskers
//! to the most extreme observations within 1.5 IQR of the box.

use serde::Serialize;

use super::record::RunRecord;

/// The quantile `p` ∈ [0, 1] of ascending `sorted` by linear interpolation between order
/// statistics (numpy's default); None for no data.
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 || !p.is_finite() {
        return None;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// First quartile, median and third quartile (numpy's linear quantiles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quartiles {
    /// 25 %.
    pub q1: f64,
    /// 50 %.
    pub median: f64,
    /// 75 %.
    pub q3: f64,
}

/// The quartiles of the finite `values` (any order); None if there are none.
pub fn quartiles(values: &[f64]) -> Option<Quartiles> {
    let sorted = sorted_finite(values);
    Some(Quartiles {
        q1: quantile(&sorted, 0.25)?,
        median: quantile(&sorted, 0.5)?,
        q3: quantile(&sorted, 0.75)?,
    })
}

/// The finite `values`, ascending.
pub fn sorted_finite(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// A Tukey box: quartiles, whiskers to the most extreme observations within 1.5 IQR of the
/// box, and the observations beyond them.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxStats {
    /// 25 %.
    pub q1: f64,
    /// 50 %.
    pub median: f64,
    /// 75 %.
    pub q3: f64,
    /// Smallest observation ≥ q1 − 1.5 IQR.
    pub whisker_low: f64,
    /// Largest observation ≤ q3 + 1.5 IQR.
    pub whisker_high: f64,
    /// Observations outside the whiskers, ascending.
    pub outliers: Vec<f64>,
}

/// The box of the finite `values`; None if there are none.
pub fn box_stats(values: &[f64]) -> Option<BoxStats> {
    let sorted = sorted_finite(values);
    let q = quartiles(&sorted)?;
    let iqr = q.q3 - q.q1;
    let (lo_fence, hi_fence) = (q.q1 - 1.5 * iqr, q.q3 + 1.5 * iqr);
    let inside = || {
        sorted
            .iter()
            .copied()
            .filter(|&v| v >= lo_fence && v <= hi_fence)
    };
    Some(BoxStats {
        q1: q.q1,
        median: q.median,
        q3: q.q3,
        whisker_low: inside().next().unwrap_or(q.q1).min(q.q1),
        whisker_high: inside().next_back().unwrap_or(q.q3).max(q.q3),
        outliers: sorted
            .iter()
            .copied()
            .filter(|&v| v < lo_fence || v > hi_fence)
            .collect(),
    })
}

/// The mean of the finite `values`; None if there are none.
pub fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values.filter(|v| v.is_finite()) {
        sum += v;
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

/// The fraction of `records` for which `f` holds (0 for none).
pub fn rate(records: &[&RunRecord], f: impl Fn(&RunRecord) -> bool) -> f64 {
    if records.is_empty() {
        0.0
    } else {
        records.iter().filter(|r| f(r)).count() as f64 / records.len() as f64
    }
}

/// The element-wise mean of the correlation matrices (per output dimension) of the records that
/// have them with the shape of the first; None if no record has any.
pub fn mean_correlation(records: &[&RunRecord]) -> Option<Vec<Vec<Vec<f64>>>> {
    let mats: Vec<&Vec<Vec<Vec<f64>>>> = records
        .iter()
        .filter_map(|r| r.correlation.as_ref())
        .collect();
    let first = mats.first()?;
    let same_shape = |m: &Vec<Vec<Vec<f64>>>| {
        m.len() == first.len()
            && m.iter().zip(first.iter()).all(|(a, b)| {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.len() == y.len())
            })
    };
    let used: Vec<&Vec<Vec<Vec<f64>>>> = mats.iter().copied().filter(|m| same_shape(m)).collect();
    let n = used.len() as f64;
    Some(
        first
            .iter()
            .enumerate()
            .map(|(d, mat)| {
                mat.iter()
                    .enumerate()
                    .map(|(i, row)| {
                        (0..row.len())
                            .map(|j| used.iter().map(|m| m[d][i][j]).sum::<f64>() / n)
                            .collect()
                    })
                    .collect()
            })
            .collect(),
    )
}
