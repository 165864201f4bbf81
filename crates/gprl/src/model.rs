//! What policy iteration needs from a dynamics model: a Gaussian next state.

use faer::{Mat, MatRef};
use gp_core::{ExactGp, Prediction};
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result};

/// Gaussian next states for a batch of state–action pairs: s' ~ N(mean, diag(variance)).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianStates {
    /// Means, one row per pair.
    pub mean: Mat<f64>,
    /// Per-dimension variances, one row per pair.
    pub variance: Mat<f64>,
}

/// A dynamics model: for each (state, action) pair (rows of `states` and `actions`), the
/// Gaussian distribution of the next state.
pub trait TransitionModel: Send + Sync {
    /// State dimension.
    fn state_dim(&self) -> usize;
    /// Action dimension.
    fn action_dim(&self) -> usize;
    /// The next-state distribution for every row pair.
    fn predict(&self, states: MatRef<'_, f64>, actions: MatRef<'_, f64>) -> Result<GaussianStates>;

    /// The next-state distribution from uncertain states s ~ N(`mean`, diag `variance`), one row
    /// per pair: the steps after the first of a held action. The default predicts at the mean
    /// and ignores the input variance (right for a deterministic model, such as the true
    /// dynamics); [`IndependentDims`] adds it to the dimensions whose change it predicts.
    fn predict_uncertain(
        &self,
        mean: MatRef<'_, f64>,
        variance: MatRef<'_, f64>,
        actions: MatRef<'_, f64>,
    ) -> Result<GaussianStates> {
        let _ = variance;
        self.predict(mean, actions)
    }
}

/// One output dimension of a transition model: predictive mean and variance at model inputs.
pub trait ScalarModel: Send + Sync {
    /// Latent predictive mean and variance at the rows of `inputs`.
    fn predict_scalar(&self, inputs: MatRef<'_, f64>) -> Result<Prediction>;
}

impl ScalarModel for ExactGp {
    fn predict_scalar(&self, inputs: MatRef<'_, f64>) -> Result<Prediction> {
        Ok(self.predict(inputs)?)
    }
}

/// Whether a model output is the change of a state dimension or its next value.
///
/// Written `"delta"` and `"absolute"` (agent files of fwpi 0.1 wrote `"Delta"` and `"Absolute"`,
/// which still read).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputKind {
    /// The model predicts s'_d − s_d; the next state's mean is s_d + Δ.
    #[serde(alias = "Delta")]
    Delta,
    /// The model predicts s'_d itself.
    #[serde(alias = "Absolute")]
    Absolute,
}

/// Independent per-dimension models wrapped as one [`TransitionModel`].
///
/// The model inputs are the state dimensions listed in `input_dims` followed by the action. One
/// scalar model per state dimension predicts its change ([`OutputKind::Delta`]) or its next value
/// ([`OutputKind::Absolute`]); the predictive variances are the models' latent variances.
///
/// From an uncertain state ([`TransitionModel::predict_uncertain`]) the models are evaluated at
/// the mean, and a Δ dimension's variance is the state's variance plus the model's: the change
/// is taken as independent of the state's error (a first-order propagation whose Jacobian is
/// the identity), which is what a held action of a few steps needs.
pub struct IndependentDims {
    models: Vec<Box<dyn ScalarModel>>,
    kinds: Vec<OutputKind>,
    input_dims: Vec<usize>,
    action_dim: usize,
}

impl std::fmt::Debug for IndependentDims {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IndependentDims")
            .field("kinds", &self.kinds)
            .field("input_dims", &self.input_dims)
            .field("action_dim", &self.action_dim)
            .finish_non_exhaustive()
    }
}

impl IndependentDims {
    /// One model per state dimension, in order.
    pub fn new(
        models: Vec<Box<dyn ScalarModel>>,
        kinds: Vec<OutputKind>,
        input_dims: Vec<usize>,
        action_dim: usize,
    ) -> Result<Self> {
        if models.len() != kinds.len() {
            return Err(GprlError::DimensionMismatch {
                what: "output kinds against models".into(),
                expected: models.len(),
                found: kinds.len(),
            });
        }
        if let Some(&d) = input_dims.iter().find(|&&d| d >= models.len()) {
            return Err(GprlError::DimensionMismatch {
                what: "input dimension index against state dimension".into(),
                expected: models.len(),
                found: d,
            });
        }
        Ok(Self {
            models,
            kinds,
            input_dims,
            action_dim,
        })
    }

    /// The model inputs [s_inputs, a] for every row pair.
    pub fn model_inputs(&self, states: MatRef<'_, f64>, actions: MatRef<'_, f64>) -> Mat<f64> {
        let ni = self.input_dims.len();
        Mat::from_fn(states.nrows(), ni + self.action_dim, |i, j| {
            if j < ni {
                states[(i, self.input_dims[j])]
            } else {
                actions[(i, j - ni)]
            }
        })
    }
}

impl TransitionModel for IndependentDims {
    fn state_dim(&self) -> usize {
        self.models.len()
    }

    fn action_dim(&self) -> usize {
        self.action_dim
    }

    fn predict(&self, states: MatRef<'_, f64>, actions: MatRef<'_, f64>) -> Result<GaussianStates> {
        let n = states.nrows();
        if states.ncols() != self.state_dim()
            || actions.ncols() != self.action_dim
            || actions.nrows() != n
        {
            return Err(GprlError::DimensionMismatch {
                what: "state/action batch against the model".into(),
                expected: self.state_dim() + self.action_dim,
                found: states.ncols() + actions.ncols(),
            });
        }
        let inputs = self.model_inputs(states, actions);
        let mut mean = Mat::<f64>::zeros(n, self.state_dim());
        let mut variance = Mat::<f64>::zeros(n, self.state_dim());
        for (d, (model, kind)) in self.models.iter().zip(&self.kinds).enumerate() {
            let p = model.predict_scalar(inputs.as_ref())?;
            if p.mean.len() != n || p.variance.len() != n {
                return Err(GprlError::DimensionMismatch {
                    what: format!("predictions of output model {d} against its inputs"),
                    expected: n,
                    found: if p.mean.len() != n {
                        p.mean.len()
                    } else {
                        p.variance.len()
                    },
                });
            }
            for i in 0..n {
                mean[(i, d)] = match kind {
                    OutputKind::Delta => states[(i, d)] + p.mean[i],
                    OutputKind::Absolute => p.mean[i],
                };
                variance[(i, d)] = p.variance[i];
            }
        }
        Ok(GaussianStates { mean, variance })
    }

    fn predict_uncertain(
        &self,
        mean: MatRef<'_, f64>,
        variance: MatRef<'_, f64>,
        actions: MatRef<'_, f64>,
    ) -> Result<GaussianStates> {
        if variance.nrows() != mean.nrows() || variance.ncols() != mean.ncols() {
            return Err(GprlError::DimensionMismatch {
                what: "state variances against state means".into(),
                expected: mean.ncols(),
                found: variance.ncols(),
            });
        }
        let mut p = self.predict(mean, actions)?;
        for (d, kind) in self.kinds.iter().enumerate() {
            if *kind == OutputKind::Delta {
                for i in 0..mean.nrows() {
                    p.variance[(i, d)] += variance[(i, d)];
                }
            }
        }
        Ok(p)
    }
}
