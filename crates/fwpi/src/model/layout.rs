//! The state layout: which state dimensions feed the models and what each output predicts.

use envs::{Env, Transition};
use faer::Mat;
use gprl::OutputKind;
use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};

/// Which state dimensions are model inputs, and what each output predicts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateLayout {
    /// State dimensions used as model inputs (before the action).
    pub input_dims: Vec<usize>,
    /// Per state dimension: the model predicts its change or its next value.
    pub kinds: Vec<OutputKind>,
    /// Action dimension.
    pub action_dim: usize,
}

impl StateLayout {
    /// The layout an environment declares.
    pub fn of(env: &dyn Env) -> Self {
        let dims = env.state_dims();
        Self {
            input_dims: dims
                .iter()
                .enumerate()
                .filter(|(_, d)| d.model_input)
                .map(|(i, _)| i)
                .collect(),
            kinds: dims.iter().map(|d| d.output).collect(),
            action_dim: env.action_dim(),
        }
    }

    /// Model inputs [s_inputs, a] and the output of dimension `e` for a batch of transitions.
    pub fn training_set(&self, batch: &[Transition], e: usize) -> Result<(Mat<f64>, Vec<f64>)> {
        let ni = self.input_dims.len();
        for (k, t) in batch.iter().enumerate() {
            if t.state.len() != self.kinds.len()
                || t.next_state.len() != self.kinds.len()
                || t.action.len() != self.action_dim
            {
                return Err(FwpiError::Invalid(format!(
                    "transition {k} has state/action/next-state lengths {}/{}/{}, expected {}/{}/{}",
                    t.state.len(),
                    t.action.len(),
                    t.next_state.len(),
                    self.kinds.len(),
                    self.action_dim,
                    self.kinds.len()
                )));
            }
        }
        let x = Mat::from_fn(batch.len(), ni + self.action_dim, |i, j| {
            if j < ni {
                batch[i].state[self.input_dims[j]]
            } else {
                batch[i].action[j - ni]
            }
        });
        let y = batch
            .iter()
            .map(|t| match self.kinds[e] {
                OutputKind::Delta => t.next_state[e] - t.state[e],
                OutputKind::Absolute => t.next_state[e],
            })
            .collect();
        Ok((x, y))
    }
}
