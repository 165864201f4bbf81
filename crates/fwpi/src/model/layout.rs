//! The state layout: which state dimensions feed the models, what each output predicts, and
//! which dimensions are periodic (angles).

use envs::{Env, Transition};
use faer::Mat;
use gprl::{Increment, Limit, ModelInputs, OutputKind, Period};
use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};

/// Which state dimensions are model inputs, what each output predicts, and each dimension's
/// period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateLayout {
    /// State dimensions used as model inputs (before the action).
    pub input_dims: Vec<usize>,
    /// Per state dimension: the model predicts its change or its next value.
    pub kinds: Vec<OutputKind>,
    /// Action dimension.
    pub action_dim: usize,
    /// Per state dimension its period in model units, or empty where no dimension is periodic
    /// (and in files written before periods). A periodic input is seen by the models as
    /// (cos θ, sin θ), a periodic change is taken the short way round ([`Period::difference`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub periods: Vec<Option<Period>>,
    /// Actions that move a state dimension by a known amount (model units; empty: none, and
    /// in files written before increments): the models see the commanded value
    /// ([`Increment`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub increments: Vec<Increment>,
    /// The system's declared limits (model units; empty: none, and in files written before
    /// limits): the models are fitted on the transitions that did not end at one, and their
    /// predictions are put through them ([`Limit`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub limits: Vec<Limit>,
}

impl StateLayout {
    /// The layout an environment declares (no periodic dimension).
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
            periods: Vec::new(),
            increments: env.increments(),
            limits: Vec::new(),
        }
    }

    /// The transitions of `batches` that did not end at a declared limit (all of them where
    /// none is declared): what the models are fitted on.
    pub fn free_transitions<'a>(
        &self,
        batches: &'a [Vec<Transition>],
    ) -> std::borrow::Cow<'a, [Vec<Transition>]> {
        if self.limits.is_empty() {
            return std::borrow::Cow::Borrowed(batches);
        }
        std::borrow::Cow::Owned(
            batches
                .iter()
                .map(|b| {
                    b.iter()
                        .filter(|t| !self.limits.iter().any(|l| l.reached(&t.next_state)))
                        .cloned()
                        .collect()
                })
                .collect(),
        )
    }

    /// The period of state dimension `d`, if it is periodic.
    pub fn period(&self, d: usize) -> Option<Period> {
        self.periods.get(d).copied().flatten()
    }

    /// Whether some state dimension is periodic.
    pub fn has_periods(&self) -> bool {
        self.periods.iter().any(Option::is_some)
    }

    /// How the models see a state and an action ([`ModelInputs`]).
    pub fn model_inputs(&self) -> Result<ModelInputs> {
        Ok(ModelInputs::new(
            self.input_dims.clone(),
            self.periods.clone(),
            self.action_dim,
        )?
        .with_increments(self.increments.clone())?)
    }

    /// The number of model inputs (a periodic input counts twice: cos and sin; an incrementing
    /// action not at all).
    pub fn input_width(&self) -> usize {
        self.input_dims
            .iter()
            .map(|&d| if self.period(d).is_some() { 2 } else { 1 })
            .sum::<usize>()
            + (0..self.action_dim)
                .filter(|&k| !self.increments.iter().any(|i| i.action == k))
                .count()
    }

    /// `state` with its periodic dimensions taken into their period (model units).
    pub fn wrap(&self, state: &mut [f64]) {
        for (v, p) in state.iter_mut().zip(&self.periods) {
            if let Some(p) = p {
                *v = p.wrap(*v);
            }
        }
    }

    /// Model inputs [s_inputs, a] and the output of dimension `e` for a batch of transitions:
    /// the change of `e` (the short way round if it is periodic; from the commanded value if an
    /// action increments it) or its next value (wrapped).
    pub fn training_set(&self, batch: &[Transition], e: usize) -> Result<(Mat<f64>, Vec<f64>)> {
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
        let inputs = self.model_inputs()?;
        let x = inputs.build(
            batch.len(),
            |i, d| batch[i].state[d],
            |i, k| batch[i].action[k],
        );
        let period = self.period(e);
        let y = batch
            .iter()
            .map(|t| match (self.kinds[e], period) {
                (OutputKind::Delta, None) => {
                    t.next_state[e] - inputs.delta_origin(e, t.state[e], |k| t.action[k])
                }
                (OutputKind::Delta, Some(p)) => p.difference(t.next_state[e] - t.state[e]),
                (OutputKind::Absolute, None) => t.next_state[e],
                (OutputKind::Absolute, Some(p)) => p.wrap(t.next_state[e]),
            })
            .collect();
        Ok((x, y))
    }
}
