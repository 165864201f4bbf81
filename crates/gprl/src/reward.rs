//! The normalised Gaussian reward and its expectation under a Gaussian next state.

use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result, check_finite};
use crate::period::{Period, check_periods, period_of};

/// A Gaussian reward centred on a goal, on some state dimensions.
///
/// R(s') = Π_{d ∈ dims} N(s'_d; g_d, σ_R,d²), so under s' ~ N(μ, diag σ²):
/// r(μ, σ²) = E[R(s')] = Π_{d ∈ dims} N(g_d; μ_d, σ_d² + σ_R,d²).
/// (The reference code uses this normalised density, not the paper's 1/√(2πσ_R) prefactor.)
/// On a periodic dimension ([`Reward::with_periods`]) the density is summed over the goal's
/// images one period either side of the wrapped distance (crate::period), so the reward of an
/// angle just past −π is that of one just short of π.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reward {
    /// State dimensions that carry the reward.
    pub dims: Vec<usize>,
    /// Goal per reward dimension.
    pub goal: Vec<f64>,
    /// Width σ_R per reward dimension.
    pub sigma: Vec<f64>,
    /// Period per reward dimension (empty: none is periodic).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub periods: Vec<Option<Period>>,
}

impl Reward {
    /// A validated reward.
    pub fn new(dims: Vec<usize>, goal: Vec<f64>, sigma: Vec<f64>) -> Result<Self> {
        let r = Self {
            dims,
            goal,
            sigma,
            periods: Vec::new(),
        };
        r.validate(None)?;
        Ok(r)
    }

    /// The same reward with each state dimension's period (one per state dimension, as the
    /// rest of the state space has them; empty: none is periodic).
    pub fn with_periods(mut self, state_periods: &[Option<Period>]) -> Result<Self> {
        self.periods = if state_periods.iter().all(Option::is_none) {
            Vec::new()
        } else {
            self.dims
                .iter()
                .map(|&d| state_periods.get(d).copied().flatten())
                .collect()
        };
        self.validate(None)?;
        Ok(self)
    }

    /// Checks lengths, finiteness, σ_R > 0 and (if given) that dims fit the state dimension.
    pub fn validate(&self, state_dim: Option<usize>) -> Result<()> {
        if self.dims.is_empty() {
            return Err(GprlError::InvalidConfig(
                "a reward needs at least one dimension".into(),
            ));
        }
        for (what, len) in [
            ("reward goal", self.goal.len()),
            ("reward sigma", self.sigma.len()),
        ] {
            if len != self.dims.len() {
                return Err(GprlError::DimensionMismatch {
                    what: format!("{what} against reward dimensions"),
                    expected: self.dims.len(),
                    found: len,
                });
            }
        }
        check_finite("reward goal", &self.goal)?;
        if !self.periods.is_empty() {
            check_periods(&self.periods, self.dims.len())?;
        }
        check_finite("reward sigma", &self.sigma)?;
        if let Some(&s) = self.sigma.iter().find(|&&s| s <= 0.0) {
            return Err(GprlError::InvalidConfig(format!(
                "reward width σ_R = {s} must be positive"
            )));
        }
        // Widths so small (or so large) that the reward's peak is not a finite positive number
        // would make every value infinite (or zero).
        let peak = self.peak();
        if !(peak.is_finite() && peak > 0.0) {
            return Err(GprlError::InvalidConfig(format!(
                "reward widths σ_R = {:?} give a peak reward of {peak}: it must be finite and \
                 positive",
                self.sigma
            )));
        }
        if let Some(n) = state_dim
            && let Some(&d) = self.dims.iter().find(|&&d| d >= n)
        {
            return Err(GprlError::DimensionMismatch {
                what: "reward dimension index against state dimension".into(),
                expected: n,
                found: d,
            });
        }
        Ok(())
    }

    /// E[R(s')] for s' ~ N(mean, diag variance) (slices of the full state dimension).
    #[inline]
    pub fn expected(&self, mean: &[f64], variance: &[f64]) -> f64 {
        let mut r = 1.0;
        for (k, ((&d, &g), &s)) in self
            .dims
            .iter()
            .zip(&self.goal)
            .zip(&self.sigma)
            .enumerate()
        {
            let v = variance[d] + s * s;
            let z = g - mean[d];
            let density = match period_of(&self.periods, k) {
                None => (-0.5 * z * z / v).exp(),
                Some(p) => p.factor(z, 1.0 / v),
            };
            r *= density / (2.0 * std::f64::consts::PI * v).sqrt();
        }
        r
    }

    /// The largest reward, at the goal: Π_d 1/(√(2π) σ_R,d).
    pub fn peak(&self) -> f64 {
        self.sigma
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let images =
                    period_of(&self.periods, k).map_or(1.0, |p| p.factor(0.0, 1.0 / (s * s)));
                images / (s * (2.0 * std::f64::consts::PI).sqrt())
            })
            .product()
    }

    /// R(s) at a state (the zero-variance case).
    pub fn at(&self, state: &[f64]) -> f64 {
        let zero = vec![0.0; state.len()];
        self.expected(state, &zero)
    }
}
