//! Periodic state dimensions (angles).
//!
//! A periodic dimension's values are taken modulo its period P into [low, low + P). What
//! depends on a distance along it is summed over the distance's images one period either side:
//! the value GP's SE kernel becomes the periodic summation
//!
//! ```text
//! k_d(x, x') = Σ_{n ∈ {−1, 0, 1}} exp(−(δ + nP)² / (2λ²)),   δ = x − x' wrapped into [−P/2, P/2)
//! ```
//!
//! (positive definite, being a sum of one stationary kernel's translates; the images two or more
//! periods away are left out, which for λ ≤ P/4 changes k by less than e⁻¹⁸ relative), and the
//! Gaussian reward and the expected kernel rows under a Gaussian next state sum their Gaussian
//! factors over the same images. Transition models see a periodic input as (cos θ, sin θ),
//! θ = 2π(x − low)/P ([`crate::ModelInputs`]), and predict its change wrapped into
//! [−P/2, P/2) ([`Period::difference`]), so data recorded wrapped or unwrapped give the same
//! model.

use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result};

/// A periodic state dimension in model units: values are taken modulo `period` into
/// [`low`, `low` + `period`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Period {
    /// The low end of the canonical interval.
    pub low: f64,
    /// The period P (> 0).
    pub period: f64,
}

/// The image offsets a periodic factor sums over, in periods.
const IMAGES: [f64; 3] = [-1.0, 0.0, 1.0];

impl Period {
    /// A period, checked: `low` finite, `period` finite and > 0.
    pub fn new(low: f64, period: f64) -> Result<Self> {
        let p = Self { low, period };
        p.validate()?;
        Ok(p)
    }

    /// Checks `low` finite and `period` finite and > 0.
    pub fn validate(&self) -> Result<()> {
        if !(self.low.is_finite() && self.period.is_finite() && self.period > 0.0) {
            return Err(GprlError::InvalidConfig(format!(
                "a period needs a finite low end and a positive finite length, got [{}, {} + {})",
                self.low, self.low, self.period
            )));
        }
        Ok(())
    }

    /// `x` modulo the period, in [low, low + period).
    pub fn wrap(&self, x: f64) -> f64 {
        let w = self.low + (x - self.low).rem_euclid(self.period);
        // rem_euclid can round up to the period itself.
        if w >= self.low + self.period {
            self.low
        } else {
            w
        }
    }

    /// A difference of two values wrapped into [−period/2, period/2): the shortest way round.
    pub fn difference(&self, d: f64) -> f64 {
        let half = 0.5 * self.period;
        (d + half).rem_euclid(self.period) - half
    }

    /// The angle 2π(x − low)/period of `x`.
    pub fn angle(&self, x: f64) -> f64 {
        std::f64::consts::TAU * (x - self.low) / self.period
    }

    /// Σ_n exp(−½ (δ + nP)² · precision) over the images n ∈ {−1, 0, 1} of the wrapped
    /// difference δ of `d`: a periodic dimension's factor of an SE kernel (precision 1/λ²) or of
    /// a Gaussian expectation (precision 1/(λ² + σ²)).
    pub fn factor(&self, d: f64, precision: f64) -> f64 {
        let delta = self.difference(d);
        IMAGES
            .iter()
            .map(|n| {
                let r = delta + n * self.period;
                (-0.5 * r * r * precision).exp()
            })
            .sum()
    }
}

/// Checks a list of per-dimension periods for a state of `dims` dimensions (empty: none is
/// periodic).
pub(crate) fn check_periods(periods: &[Option<Period>], dims: usize) -> Result<()> {
    if !periods.is_empty() && periods.len() != dims {
        return Err(GprlError::DimensionMismatch {
            what: "periods against state dimensions".into(),
            expected: dims,
            found: periods.len(),
        });
    }
    for p in periods.iter().flatten() {
        p.validate()?;
    }
    Ok(())
}

/// The period of dimension `d`, if it has one (an empty list: none has).
pub(crate) fn period_of(periods: &[Option<Period>], d: usize) -> Option<&Period> {
    periods.get(d).and_then(Option::as_ref)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping_and_differences_go_the_shortest_way_round() {
        let p = Period::new(-std::f64::consts::PI, std::f64::consts::TAU).unwrap();
        for x in [-10.0, -3.2, -1.0, 0.0, 3.1, 3.2, 7.0, 100.0] {
            let w = p.wrap(x);
            assert!(
                (-std::f64::consts::PI..std::f64::consts::PI).contains(&w),
                "{x} → {w}"
            );
            let k = ((x - w) / std::f64::consts::TAU).round();
            assert!((x - w - k * std::f64::consts::TAU).abs() < 1e-12);
        }
        assert!((p.difference(6.0) - (6.0 - std::f64::consts::TAU)).abs() < 1e-15);
        assert!((p.difference(-0.5) + 0.5).abs() < 1e-15);
        let q = Period::new(0.0, 1.0).unwrap();
        assert_eq!(q.wrap(1.0), 0.0);
        assert!(Period::new(0.0, 0.0).is_err() && Period::new(f64::NAN, 1.0).is_err());
    }

    #[test]
    fn the_periodic_factor_is_periodic_and_the_plain_one_near_zero() {
        let p = Period::new(0.0, 2.0).unwrap();
        let precision = 1.0 / (0.3 * 0.3);
        for d in [-0.9, -0.2, 0.0, 0.4, 0.99] {
            let f = p.factor(d, precision);
            assert!((f - p.factor(d + 2.0, precision)).abs() < 1e-15);
            assert!((f - p.factor(d - 4.0, precision)).abs() < 1e-14);
            assert!(f >= (-0.5 * d * d * precision).exp());
        }
        // Far from the boundary one image is all there is.
        let plain = (-0.5f64 * 0.01 * precision).exp();
        assert!((p.factor(0.1, precision) - plain).abs() < 1e-8);
    }
}
