//! The greedy policy of a value GP: one-step look-ahead at arbitrary states (GPRL), or
//! optionally a deeper one.

use faer::{Mat, MatRef};
use gp_core::JitterPolicy;
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result, check_finite};
use crate::iteration::{check_repeat, discount, one, predict_held, predict_held_pairs};
use crate::model::{GaussianStates, TransitionModel};
use crate::reward::Reward;
use crate::search::ActionSearch;
use crate::value::{ValueFunction, ValueGp, expected_kernel_row};
use gp_core::internal::dot;

/// A greedy policy: argmax_a r(μ_a, σ²_a) + γ W(μ_a, σ²_a)ᵀ β with the final value GP; ties go to
/// the first action of the grid. Serialisable; acting needs the transition model it was
/// learned with (pass it to [`Policy::act`]).
///
///
/// Depth k: Q_k(s, a) = r(μ_a, σ²_a) + γ max_a' Q_{k−1}(μ_a, a'), with each intermediate state
/// taken at its predicted mean μ_a (certainty equivalence) and Q₁ the one-step value. It exists for systems
/// where one step of the dynamics moves only state dimensions that the value GP ignores (cart-pole
/// at τ = 0.02 s: the action changes velocities, the value depends on position and angle), so
/// that one-step action values tie to round-off. It is not in the paper; off by default.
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
    /// Look-ahead depth: 1 (GPRL, the default) up to 3 (see [`Policy`]).
    #[serde(default = "one")]
    pub lookahead: usize,
    /// Steps each look-ahead holds its action for, as in planning
    /// ([`crate::PolicyIterationConfig::action_repeat`]; 1: the paper). The policy still
    /// chooses at every step.
    #[serde(default = "one")]
    pub action_repeat: usize,
    /// Which actions a look-ahead deeper than one step tries after the first (every action:
    /// the default, and files written before continuations).
    #[serde(default, skip_serializing_if = "Continuation::is_every")]
    pub continuation: Continuation,
    /// A search of the action box from the greedy grid action when acting ([`ActionSearch`];
    /// None: the grid's best, as the paper).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<ActionSearch>,
}

/// Which actions a look-ahead of depth k > 1 ([`Policy::with_lookahead`]) tries after the first.
///
/// [`Continuation::Every`] searches the whole tree, (number of actions)^k held predictions per
/// choice. [`Continuation::KeepOrRest`] follows each first action a with plans that go on with a
/// or stop at the *rest* action (for actions that increment a state, the zero step): k plans
/// per first action (keep it for j = 1 … k decisions, then rest), k(k + 1)/2 held predictions,
/// all of the same length k × the hold, so their values compare. It is a
/// line search along every action of the grid: from a state where the predicted reward is flat
/// for one held step (a turbine row at zero yaw, where the power's slope is zero by symmetry),
/// it sees where k steps in one direction lead, and it stops short of a peak as the one-step
/// choice does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Continuation {
    /// Every action of the grid at every depth.
    #[default]
    Every,
    /// The first action again, or the grid's action `rest`, at every depth after the first.
    KeepOrRest {
        /// The rest action's index in the grid.
        rest: usize,
    },
}

impl Continuation {
    fn is_every(&self) -> bool {
        *self == Continuation::Every
    }

    /// The deepest look-ahead this continuation allows: 3 through every action (beyond it,
    /// (number of actions)^depth predictions per choice), [`MAX_PLAN_DEPTH`] through
    /// keep-or-rest plans.
    pub fn max_depth(&self) -> usize {
        match self {
            Continuation::Every => 3,
            Continuation::KeepOrRest { .. } => MAX_PLAN_DEPTH,
        }
    }
}

/// Larger values are refused by [`Policy::check`]: a discounted sum of rewards of this size is a
/// broken file, and products of it in the look-ahead overflow.
const MAX_VALUE: f64 = 1e100;

/// The deepest keep-or-rest look-ahead: its plans cost depth(depth + 1)/2 held predictions per
/// action, and a plan longer than a few dozen steps of a learned model predicts little.
pub const MAX_PLAN_DEPTH: usize = 8;

fn check_depth(depth: usize, continuation: Continuation) -> Result<()> {
    let max = continuation.max_depth();
    if (1..=max).contains(&depth) {
        Ok(())
    } else {
        Err(GprlError::InvalidConfig(format!(
            "look-ahead depth must be 1 to {max} (3 through every action, {MAX_PLAN_DEPTH} \
             through keep-or-rest plans), got {depth}"
        )))
    }
}

impl Policy {
    /// Checks a policy that did not come from [`Policy::new`] (e.g. read from a file) for a
    /// system of `state_dim` state and `action_dim` action dimensions, so that acting with it
    /// cannot fail on its own data: a non-empty grid of finite actions of `action_dim`, γ ∈ [0, 1),
    /// a look-ahead of 1 to 3, a valid hold, a valid reward on the state's dimensions, and a
    /// value function with one finite support state of `state_dim` per value and per β entry,
    /// positive finite length scales (one per state dimension), signal variance and value scale,
    /// a finite non-negative noise and a finite mean, and an action search of the action
    /// dimension after a one-decision look-ahead.
    pub fn check(&self, state_dim: usize, action_dim: usize) -> Result<()> {
        if self.actions.is_empty() {
            return Err(GprlError::EmptyActionGrid);
        }
        for a in &self.actions {
            if a.len() != action_dim {
                return Err(GprlError::DimensionMismatch {
                    what: "policy action against the action dimension".into(),
                    expected: action_dim,
                    found: a.len(),
                });
            }
            check_finite("policy action", a)?;
        }
        self.check_search(self.search.as_ref(), self.lookahead)?;
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(GprlError::InvalidDiscount(self.gamma));
        }
        check_depth(self.lookahead, self.continuation)?;
        check_repeat(self.action_repeat)?;
        self.reward.validate(Some(state_dim))?;
        let v = &self.value;
        let n = v.support.len();
        if n == 0 {
            return Err(GprlError::InvalidConfig(
                "the value function has no support states".into(),
            ));
        }
        for (what, len) in [("values", v.values.len()), ("β", v.beta.len())] {
            if len != n {
                return Err(GprlError::DimensionMismatch {
                    what: format!("value function {what} against its support states"),
                    expected: n,
                    found: len,
                });
            }
        }
        for s in &v.support {
            if s.len() != state_dim {
                return Err(GprlError::DimensionMismatch {
                    what: "value-function support state against the state dimension".into(),
                    expected: state_dim,
                    found: s.len(),
                });
            }
            check_finite("value-function support state", s)?;
        }
        if v.lengthscales.len() != state_dim {
            return Err(GprlError::DimensionMismatch {
                what: "value-function length scales against the state dimension".into(),
                expected: state_dim,
                found: v.lengthscales.len(),
            });
        }
        check_finite("value-function values", &v.values)?;
        check_finite("value-function β", &v.beta)?;
        let positive = [
            ("length scale", v.lengthscales.as_slice()),
            ("signal variance", std::slice::from_ref(&v.signal_variance)),
            ("value scale", std::slice::from_ref(&v.value_scale)),
        ];
        for (what, xs) in positive {
            if let Some(&x) = xs.iter().find(|&&x| !(x.is_finite() && x > 0.0)) {
                return Err(GprlError::InvalidConfig(format!(
                    "value-function {what} {x} must be positive and finite"
                )));
            }
        }
        if !(v.noise_variance.is_finite() && v.noise_variance >= 0.0 && v.value_mean.is_finite()) {
            return Err(GprlError::InvalidConfig(format!(
                "value-function noise {} and mean {} must be finite (the noise ≥ 0)",
                v.noise_variance, v.value_mean
            )));
        }
        // A value is the mean plus value_scale × Σ β_i k(x, s_i) with 0 ≤ k ≤ the signal
        // variance: bounded by this, and refused when it could overflow in a sum or a product
        // of the look-ahead (finite entries can still make an infinite Q).
        let bound = v.value_mean.abs()
            + v.value_scale * v.signal_variance * v.beta.iter().map(|b| b.abs()).sum::<f64>();
        let largest = v.values.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if !(bound.is_finite() && bound <= MAX_VALUE && largest <= MAX_VALUE) {
            return Err(GprlError::InvalidConfig(format!(
                "the value function's values (largest {largest:e}) or their bound ({bound:e}, from \
                 its mean, value scale, signal variance and β) exceed {MAX_VALUE:e}: acting on \
                 them would overflow"
            )));
        }
        Ok(())
    }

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
            lookahead: 1,
            action_repeat: 1,
            continuation: Continuation::Every,
            search: None,
        })
    }

    /// The same policy searching the action box from the greedy grid action when it acts
    /// ([`ActionSearch`]); needs a look-ahead of one decision (the search ranks actions by
    /// their one-decision value).
    pub fn with_search(mut self, search: ActionSearch) -> Result<Self> {
        self.check_search(Some(&search), self.lookahead)?;
        self.search = Some(search);
        Ok(self)
    }

    fn check_search(&self, search: Option<&ActionSearch>, depth: usize) -> Result<()> {
        let Some(search) = search else {
            return Ok(());
        };
        search.check(self.actions[0].len())?;
        ActionSearch::check_lookahead(depth)
    }

    /// The same policy trying `continuation` after the first action of a deeper look-ahead (an
    /// error if its rest action is not in the grid).
    pub fn with_continuation(mut self, continuation: Continuation) -> Result<Self> {
        self.check_continuation(continuation)?;
        check_depth(self.lookahead, continuation)?;
        self.continuation = continuation;
        Ok(self)
    }

    fn check_continuation(&self, continuation: Continuation) -> Result<()> {
        match continuation {
            Continuation::KeepOrRest { rest } if rest >= self.actions.len() => {
                Err(GprlError::InvalidConfig(format!(
                    "the look-ahead's rest action {rest} is not in the grid of {} actions",
                    self.actions.len()
                )))
            }
            _ => Ok(()),
        }
    }

    /// The same policy looking ahead through actions held for `repeat` steps (the
    /// `action_repeat` the value function was planned with).
    pub fn with_action_repeat(mut self, repeat: usize) -> Result<Self> {
        check_repeat(repeat)?;
        self.action_repeat = repeat;
        Ok(self)
    }

    /// The same policy with look-ahead depth `depth` (1 to 3 through every action, whose cost
    /// grows as (number of actions)^depth; up to [`MAX_PLAN_DEPTH`] through keep-or-rest plans,
    /// set with [`Policy::with_continuation`] first).
    pub fn with_lookahead(mut self, depth: usize) -> Result<Self> {
        self.check_search(self.search.as_ref(), depth)?;
        check_depth(depth, self.continuation)?;
        self.lookahead = depth;
        Ok(self)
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
        // A deserialised policy has not been through `with_lookahead` or `with_action_repeat`.
        check_depth(self.lookahead, self.continuation)?;
        check_repeat(self.action_repeat)?;
        self.check_continuation(self.continuation)?;
        let s = Mat::from_fn(1, dims, |_, j| state[j]);
        let support = Mat::from_fn(self.value.support.len(), dims, |i, j| {
            self.value.support[i][j]
        });
        match self.continuation {
            Continuation::KeepOrRest { rest } if self.lookahead > 1 => {
                self.keep_or_rest(model, s.as_ref(), rest, support.as_ref(), self.lookahead)
            }
            _ => self.look_ahead(model, s.as_ref(), support.as_ref(), self.lookahead),
        }
    }

    /// W(μ, σ²)ᵀ β at the predicted state of row r (the value there, before discounting).
    fn future_value(&self, pred: &GaussianStates, r: usize, support: MatRef<'_, f64>) -> f64 {
        let dims = pred.mean.ncols();
        let mean: Vec<f64> = (0..dims).map(|d| pred.mean[(r, d)]).collect();
        let var: Vec<f64> = (0..dims).map(|d| pred.variance[(r, d)]).collect();
        let mut row = vec![0.0; support.nrows()];
        expected_kernel_row(
            support,
            self.value.signal_variance,
            &self.value.lengthscales,
            &self.value.periods,
            &mean,
            &var,
            &mut row,
        );
        dot(&row, &self.value.beta)
    }

    /// Q_depth of each first action at `state` when every later decision keeps it or rests:
    /// Q_k = r + γ max(Q_{k−1}(μ, a), Q_{k−1}(μ, rest)) with Q₁ as in [`Policy::look_ahead`].
    /// Once rested a plan rests to the end, so the maximum is over the k plans "keep a for j
    /// decisions, then rest" (j = 1 … k), which are predicted as such: k(k + 1)/2 held
    /// predictions per action, not 2^k − 1.
    fn keep_or_rest(
        &self,
        model: &dyn TransitionModel,
        state: MatRef<'_, f64>,
        rest: usize,
        support: MatRef<'_, f64>,
        depth: usize,
    ) -> Result<Vec<f64>> {
        let na = self.actions.len();
        let hold = |states: MatRef<'_, f64>, action: &dyn Fn(usize) -> usize| {
            let a = Mat::from_fn(na, model.action_dim(), |r, d| self.actions[action(r)][d]);
            predict_held_pairs(
                model,
                states,
                a.as_ref(),
                &self.reward,
                self.action_repeat,
                self.gamma,
            )
        };
        let gamma = discount(self.gamma, self.action_repeat);
        let start = Mat::from_fn(na, state.ncols(), |_, d| state[(0, d)]);
        // The kept chain: the state after j holds of each first action, and the discounted
        // rewards collected on the way.
        let mut kept = start;
        let mut collected = vec![0.0; na];
        let mut weight = 1.0;
        let mut best = vec![f64::NEG_INFINITY; na];
        for j in 1..=depth {
            let (pred, rewards) = hold(kept.as_ref(), &|r| r)?;
            for r in 0..na {
                collected[r] += weight * rewards[r];
            }
            weight *= gamma;
            // From here, rest for the remaining depth − j decisions, then the value.
            let next_kept = pred.mean.clone();
            let mut tail = vec![0.0; na];
            let mut tail_weight = 1.0;
            let mut resting = pred.mean.clone();
            let mut last = pred;
            for _ in j..depth {
                let (p, rewards) = hold(resting.as_ref(), &|_| rest)?;
                for r in 0..na {
                    tail[r] += tail_weight * rewards[r];
                }
                tail_weight *= gamma;
                resting = p.mean.clone();
                last = p;
            }
            for r in 0..na {
                let plan = collected[r]
                    + weight * (tail[r] + tail_weight * self.future_value(&last, r, support));
                best[r] = best[r].max(plan);
            }
            kept = next_kept;
        }
        Ok(best)
    }

    /// Q_depth for every (state, action) pair of `states` × the grid, row-major by state:
    /// Q₁ = r(μ, σ²) + γ W(μ, σ²)ᵀ β, Q_k = r(μ, σ²) + γ max_a' Q_{k−1}(μ, a'); with a held
    /// action r is the discounted sum over its steps and γ becomes γ^repeat.
    fn look_ahead(
        &self,
        model: &dyn TransitionModel,
        states: MatRef<'_, f64>,
        support: MatRef<'_, f64>,
        depth: usize,
    ) -> Result<Vec<f64>> {
        let na = self.actions.len();
        let (pred, rewards) = predict_held(
            model,
            states,
            &self.actions,
            &self.reward,
            self.action_repeat,
            self.gamma,
        )?;
        let gamma = discount(self.gamma, self.action_repeat);
        let rows = pred.mean.nrows();
        let next = if depth > 1 {
            Some(self.look_ahead(model, pred.mean.as_ref(), support, depth - 1)?)
        } else {
            None
        };
        Ok((0..rows)
            .map(|r| {
                let future = match &next {
                    Some(q) => q[r * na..(r + 1) * na]
                        .iter()
                        .copied()
                        .fold(f64::NEG_INFINITY, f64::max),
                    None => self.future_value(&pred, r, support),
                };
                rewards[r] + gamma * future
            })
            .collect())
    }

    /// The greedy action's index in the grid (the first of equal values).
    pub fn act_index(&self, model: &dyn TransitionModel, state: &[f64]) -> Result<usize> {
        Ok(Self::greedy_index(&self.action_values(model, state)?))
    }

    /// The index of the first largest of the action values `q` (0 for none): how the policy
    /// ranks its grid.
    pub fn greedy_index(q: &[f64]) -> usize {
        (1..q.len()).fold(0, |best, a| if q[a] > q[best] { a } else { best })
    }

    /// The greedy action: the grid's best, refined by the policy's [`ActionSearch`] if it has
    /// one.
    pub fn act(&self, model: &dyn TransitionModel, state: &[f64]) -> Result<Vec<f64>> {
        let q = self.action_values(model, state)?;
        let best = Self::greedy_index(&q);
        self.search_from(model, state, best, q[best])
    }

    /// Grid action `best` (of value `value` at `state`, [`Policy::action_values`]) refined by
    /// the policy's [`ActionSearch`], or as it is without one.
    pub fn search_from(
        &self,
        model: &dyn TransitionModel,
        state: &[f64],
        best: usize,
        value: f64,
    ) -> Result<Vec<f64>> {
        let start = self.actions.get(best).ok_or_else(|| {
            GprlError::InvalidConfig(format!(
                "grid action {best} of a grid of {}",
                self.actions.len()
            ))
        })?;
        let Some(search) = &self.search else {
            return Ok(start.clone());
        };
        // A deserialised policy has not been through `with_search`.
        self.check_search(Some(search), self.lookahead)?;
        let dims = state.len();
        let support = Mat::from_fn(self.value.support.len(), dims, |i, j| {
            self.value.support[i][j]
        });
        let gamma = discount(self.gamma, self.action_repeat);
        let (action, _) = search.run(start, value, |actions| {
            let states = Mat::from_fn(actions.nrows(), dims, |_, j| state[j]);
            let (pred, rewards) = predict_held_pairs(
                model,
                states.as_ref(),
                actions.as_ref(),
                &self.reward,
                self.action_repeat,
                self.gamma,
            )?;
            Ok((0..actions.nrows())
                .map(|r| rewards[r] + gamma * self.future_value(&pred, r, support.as_ref()))
                .collect())
        })?;
        Ok(action)
    }
}
