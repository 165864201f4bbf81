//! Declared limits of a system: end stops, saturations, clipped set points.
//!
//! Real logs hold kinks that a smooth kernel fits poorly: gymnasium's mountain car stops at the
//! left wall (the position clipped to −1.2, a negative velocity set to 0), an actuator
//! saturates, a yaw is clipped. A [`Limit`] says so instead of leaving it to be learned: the
//! models are fitted on the transitions that did not end at a limit (the free dynamics), and
//! every prediction is put through the limit afterwards: a next mean below `low` is set to `low`
//! and above `high` to `high`, and each dimension in `stops` that still moves into the limit
//! (negative at `low`, positive at `high`) is set to zero (an inelastic end stop). The
//! variances are the free dynamics' (a conservative choice: the limit only removes spread).

use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result};

/// An end stop of state dimension `dim` (model units; see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limit {
    /// The limited state dimension.
    pub dim: usize,
    /// The lowest value the system lets it take (None: no lower limit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub low: Option<f64>,
    /// The highest value (None: no upper limit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub high: Option<f64>,
    /// State dimensions set to zero at the stop when they move into it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stops: Vec<usize>,
}

impl Limit {
    /// Refuses a limit on or stopping a dimension beyond `state_dim`, a stop of its own
    /// dimension, no bound, a bound that is not finite, or low ≥ high.
    pub fn check(&self, state_dim: usize) -> Result<()> {
        let bad = |what: String| Err(GprlError::InvalidConfig(format!("limit: {what}")));
        if self.dim >= state_dim || self.stops.iter().any(|&k| k >= state_dim) {
            return bad(format!(
                "dimension {} or a stopped dimension {:?} beyond the state's {state_dim}",
                self.dim, self.stops
            ));
        }
        if self.stops.contains(&self.dim) {
            return bad(format!("dimension {} stops itself", self.dim));
        }
        let finite = |b: Option<f64>| b.is_none_or(f64::is_finite);
        let ordered = match (self.low, self.high) {
            (Some(lo), Some(hi)) => lo < hi,
            (None, None) => false,
            _ => true,
        };
        if !(finite(self.low) && finite(self.high) && ordered) {
            return bad(format!(
                "dimension {}: bounds {:?}, {:?} need a finite low, high or both, low < high",
                self.dim, self.low, self.high
            ));
        }
        Ok(())
    }

    /// Puts one predicted next state through the limit, in place.
    pub fn apply(&self, state: &mut [f64]) {
        let d = self.dim;
        if let Some(low) = self.low.filter(|&low| state[d] <= low) {
            state[d] = low;
            for &k in &self.stops {
                state[k] = state[k].max(0.0);
            }
        } else if let Some(high) = self.high.filter(|&high| state[d] >= high) {
            state[d] = high;
            for &k in &self.stops {
                state[k] = state[k].min(0.0);
            }
        }
    }

    /// Whether a transition's next state ended at the limit (within a millionth of the range, or
    /// of the bound's size for a one-sided limit): its next state was set by the stop, not by
    /// the free dynamics.
    pub fn reached(&self, next: &[f64]) -> bool {
        let tolerance = match (self.low, self.high) {
            (Some(lo), Some(hi)) => 1e-6 * (hi - lo),
            (Some(b), None) | (None, Some(b)) => 1e-6 * b.abs().max(1.0),
            (None, None) => 0.0,
        };
        let x = next[self.dim];
        self.low.is_some_and(|lo| x <= lo + tolerance)
            || self.high.is_some_and(|hi| x >= hi - tolerance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_clips_its_dimension_and_stops_what_moves_into_it() {
        let wall = Limit {
            dim: 0,
            low: Some(-1.0),
            high: Some(1.0),
            stops: vec![1],
        };
        wall.check(2).unwrap();
        let mut s = [-1.5, -0.3];
        wall.apply(&mut s);
        assert_eq!(s, [-1.0, 0.0]);
        // Moving away from the low end is left alone.
        let mut s = [-1.5, 0.3];
        wall.apply(&mut s);
        assert_eq!(s, [-1.0, 0.3]);
        let mut s = [1.2, 0.4];
        wall.apply(&mut s);
        assert_eq!(s, [1.0, 0.0]);
        let mut inside = [0.2, -0.4];
        wall.apply(&mut inside);
        assert_eq!(inside, [0.2, -0.4]);
        assert!(wall.reached(&[-1.0 + 1e-7, 0.0]) && wall.reached(&[1.0, 0.0]));
        assert!(!wall.reached(&[-0.999, 0.0]));
        let one_sided = Limit {
            dim: 1,
            low: None,
            high: Some(2.0),
            stops: vec![],
        };
        one_sided.check(2).unwrap();
        let mut s = [5.0, 7.0];
        one_sided.apply(&mut s);
        assert_eq!(s, [5.0, 2.0]);
        assert!(!one_sided.reached(&[0.0, -1e9]));
        for bad in [
            Limit {
                dim: 2,
                ..one_sided.clone()
            },
            Limit {
                stops: vec![1],
                ..one_sided.clone()
            },
            Limit {
                low: None,
                high: None,
                ..one_sided.clone()
            },
            Limit {
                low: Some(3.0),
                ..one_sided.clone()
            },
            Limit {
                high: Some(f64::INFINITY),
                ..one_sided.clone()
            },
        ] {
            assert!(bad.check(2).is_err(), "{bad:?}");
        }
    }
}
