//! The greedy policy of a value GP: one-step look-ahead at arbitrary states.

use faer::Mat;
use gp_core::JitterPolicy;
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result, check_finite};
use crate::iteration::{dot, predict_all};
use crate::model::TransitionModel;
use crate::reward::Reward;
use crate::value::{ValueFunction, ValueGp, expected_kernel_row};

/// A greedy policy: argmax_a r(μ_a, σ²_a) + γ W(μ_a, σ²_a)ᵀ β with the final value GP; ties go to
/// the first action of the grid. Serialisable; acting needs the transition model it was
/// learned with (pass it to [`Policy::act`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Policy {
    /// The value function (support, values, hyperparameters, β).
    pub value: ValueFunction,
    /// The action grid.
    pub actions: Vec<Vec<f64>>,
    /// The reward.
    pub reward: Reward,
    /// The discount factor.
    pub gamma: f64,
}

impl Policy {
    /// The policy of a value GP.
    pub fn new(
        value_gp: &ValueGp,
        actions: Vec<Vec<f64>>,
        reward: Reward,
        gamma: f64,
    ) -> Result<Self> {
        if actions.is_empty() {
            return Err(GprlError::EmptyActionGrid);
        }
        if !(0.0..1.0).contains(&gamma) {
            return Err(GprlError::InvalidDiscount(gamma));
        }
        Ok(Self {
            value: value_gp.function().clone(),
            actions,
            reward,
            gamma,
        })
    }

    /// The full value GP again (with its predictive variance), from the serialised part.
    pub fn value_gp(&self) -> Result<ValueGp> {
        ValueGp::from_function(&self.value, &JitterPolicy::default())
    }

    /// Q(s, a) for every action of the grid.
    pub fn action_values(&self, model: &dyn TransitionModel, state: &[f64]) -> Result<Vec<f64>> {
        let dims = self.value.lengthscales.len();
        if state.len() != dims || model.state_dim() != dims {
            return Err(GprlError::DimensionMismatch {
                what: "state against the policy's state dimension".into(),
                expected: dims,
                found: state.len(),
            });
        }
        check_finite("state", state)?;
        let s = Mat::from_fn(1, dims, |_, j| state[j]);
        let pred = predict_all(model, s.as_ref(), &self.actions)?;
        let support = Mat::from_fn(self.value.support.len(), dims, |i, j| {
            self.value.support[i][j]
        });
        let mut row = vec![0.0; support.nrows()];
        (0..self.actions.len())
            .map(|a| {
                let mean: Vec<f64> = (0..dims).map(|d| pred.mean[(a, d)]).collect();
                let var: Vec<f64> = (0..dims).map(|d| pred.variance[(a, d)]).collect();
                expected_kernel_row(
                    support.as_ref(),
                    self.value.signal_variance,
                    &self.value.lengthscales,
                    &mean,
                    &var,
                    &mut row,
                );
                Ok(self.reward.expected(&mean, &var) + self.gamma * dot(&row, &self.value.beta))
            })
            .collect()
    }

    /// The greedy action's index in the grid (the first of equal values).
    pub fn act_index(&self, model: &dyn TransitionModel, state: &[f64]) -> Result<usize> {
        let q = self.action_values(model, state)?;
        let mut best = 0;
        for (a, &v) in q.iter().enumerate() {
            if v > q[best] {
                best = a;
            }
        }
        Ok(best)
    }

    /// The greedy action.
    pub fn act(&self, model: &dyn TransitionModel, state: &[f64]) -> Result<&[f64]> {
        Ok(&self.actions[self.act_index(model, state)?])
    }
}
