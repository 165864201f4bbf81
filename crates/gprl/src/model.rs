//! What policy iteration needs from a dynamics model: a Gaussian next state.

use faer::{Mat, MatRef};
use gp_core::{ExactGp, Prediction};
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result};
use crate::limit::Limit;
use crate::period::{Period, check_periods, period_of};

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

/// An action dimension that moves a state dimension by a known amount: the *commanded* value
/// c = s_d + factor · a_k + offset is where the action sends s_d (a yaw step, a set-point
/// increment), before any limit of the system.
///
/// Declared, it changes what the models see ([`ModelInputs::with_increments`]): the input
/// of s_d is c instead of s_d, action k is no input of its own, and a Δ output of s_d is
/// s'_d − c, the part of the next value the command does not explain (zero until a limit clips
/// it). A quantity that depends on where the actuators end up, such as a turbine row's power
/// (a function of its next yaws), is then a function of half as many inputs: it is g(s + a),
/// which a squared-exponential kernel over (s, a) separately can only learn point by point
/// along every diagonal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Increment {
    /// The state dimension the action moves.
    pub state: usize,
    /// The action dimension that moves it.
    pub action: usize,
    /// Change of the state per unit of action (model units).
    pub factor: f64,
    /// Change of the state at action 0 (model units; 0 where the action's zero means no change).
    #[serde(default)]
    pub offset: f64,
}

impl Increment {
    /// The commanded value of the state dimension: s + factor · a + offset.
    pub fn commanded(&self, state: f64, action: f64) -> f64 {
        state + self.factor * action + self.offset
    }
}

/// How a transition model sees a state–action pair: the state dimensions listed as inputs,
/// a periodic one as (cos θ, sin θ) with θ its angle ([`Period::angle`]), then the action;
/// with [`Increment`]s, an incremented state dimension as its commanded value and its action
/// left out.
///
/// The one place that builds model inputs: fwpi's training sets and [`IndependentDims`]'s
/// predictions both go through it, so a model is always asked what it was trained on.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInputs {
    input_dims: Vec<usize>,
    periods: Vec<Option<Period>>,
    action_dim: usize,
    increments: Vec<Increment>,
}

impl ModelInputs {
    /// Inputs from the state dimensions `input_dims` (in that order) and an action of
    /// `action_dim` dimensions; `periods` gives each state dimension's period (empty: none is
    /// periodic).
    pub fn new(
        input_dims: Vec<usize>,
        periods: Vec<Option<Period>>,
        action_dim: usize,
    ) -> Result<Self> {
        for p in periods.iter().flatten() {
            p.validate()?;
        }
        if !periods.is_empty()
            && let Some(&d) = input_dims.iter().find(|&&d| d >= periods.len())
        {
            return Err(GprlError::DimensionMismatch {
                what: "input dimension index against the periods' state dimension".into(),
                expected: periods.len(),
                found: d,
            });
        }
        Ok(Self {
            input_dims,
            periods,
            action_dim,
            increments: Vec::new(),
        })
    }

    /// The same inputs with these actions taken as increments of state dimensions (see
    /// [`Increment`]). Each action increments at most one state dimension and each state
    /// dimension is incremented by at most one action; an incremented dimension must be a model
    /// input and not periodic, and the factor and offset finite (the factor non-zero).
    pub fn with_increments(mut self, increments: Vec<Increment>) -> Result<Self> {
        for (i, inc) in increments.iter().enumerate() {
            if inc.action >= self.action_dim {
                return Err(GprlError::DimensionMismatch {
                    what: "incrementing action against the action dimension".into(),
                    expected: self.action_dim,
                    found: inc.action,
                });
            }
            if !self.input_dims.contains(&inc.state) {
                return Err(GprlError::InvalidConfig(format!(
                    "action {} increments state dimension {}, which is not a model input",
                    inc.action, inc.state
                )));
            }
            if period_of(&self.periods, inc.state).is_some() {
                return Err(GprlError::InvalidConfig(format!(
                    "action {} increments state dimension {}, which is periodic (not supported)",
                    inc.action, inc.state
                )));
            }
            if !(inc.factor.is_finite() && inc.factor != 0.0 && inc.offset.is_finite()) {
                return Err(GprlError::InvalidConfig(format!(
                    "the increment of state dimension {} by action {} needs a finite non-zero \
                     factor and a finite offset, got {} and {}",
                    inc.state, inc.action, inc.factor, inc.offset
                )));
            }
            if increments[..i]
                .iter()
                .any(|o| o.state == inc.state || o.action == inc.action)
            {
                return Err(GprlError::InvalidConfig(format!(
                    "state dimension {} or action {} appears in two increments",
                    inc.state, inc.action
                )));
            }
        }
        self.increments = increments;
        Ok(self)
    }

    /// The declared increments (empty: none).
    pub fn increments(&self) -> &[Increment] {
        &self.increments
    }

    /// The increment of state dimension `d`, if an action moves it.
    pub fn increment_of(&self, d: usize) -> Option<&Increment> {
        self.increments.iter().find(|i| i.state == d)
    }

    /// Whether action k is an input of its own (not an increment of a state dimension).
    fn action_is_input(&self, k: usize) -> bool {
        !self.increments.iter().any(|i| i.action == k)
    }

    /// The number of model inputs (a periodic state dimension counts twice, an incrementing
    /// action not at all).
    pub fn width(&self) -> usize {
        self.input_dims
            .iter()
            .map(|&d| {
                if period_of(&self.periods, d).is_some() {
                    2
                } else {
                    1
                }
            })
            .sum::<usize>()
            + (0..self.action_dim)
                .filter(|&k| self.action_is_input(k))
                .count()
    }

    /// The state dimensions used as inputs.
    pub fn input_dims(&self) -> &[usize] {
        &self.input_dims
    }

    /// Each state dimension's period (empty: none is periodic).
    pub fn periods(&self) -> &[Option<Period>] {
        &self.periods
    }

    /// The inputs of row pair i of `states` and `actions`, one row per pair.
    pub fn matrix(&self, states: MatRef<'_, f64>, actions: MatRef<'_, f64>) -> Mat<f64> {
        self.build(
            states.nrows(),
            |i, d| states[(i, d)],
            |i, k| actions[(i, k)],
        )
    }

    /// The inputs of `n` pairs whose state entry (i, d) and action entry (i, k) the closures
    /// give.
    pub fn build(
        &self,
        n: usize,
        state: impl Fn(usize, usize) -> f64,
        action: impl Fn(usize, usize) -> f64,
    ) -> Mat<f64> {
        let mut x = Mat::<f64>::zeros(n, self.width());
        let mut col = 0;
        for &d in &self.input_dims {
            match period_of(&self.periods, d) {
                Some(p) => {
                    for i in 0..n {
                        let angle = p.angle(state(i, d));
                        x[(i, col)] = angle.cos();
                        x[(i, col + 1)] = angle.sin();
                    }
                    col += 2;
                }
                None => {
                    match self.increment_of(d) {
                        Some(inc) => {
                            for i in 0..n {
                                x[(i, col)] = inc.commanded(state(i, d), action(i, inc.action));
                            }
                        }
                        None => {
                            for i in 0..n {
                                x[(i, col)] = state(i, d);
                            }
                        }
                    }
                    col += 1;
                }
            }
        }
        for k in (0..self.action_dim).filter(|&k| self.action_is_input(k)) {
            for i in 0..n {
                x[(i, col)] = action(i, k);
            }
            col += 1;
        }
        x
    }

    /// What a Δ output of state dimension `d` is measured from: the commanded value where an
    /// action increments `d`, the state itself otherwise.
    pub fn delta_origin(&self, d: usize, state: f64, action: impl Fn(usize) -> f64) -> f64 {
        match self.increment_of(d) {
            Some(inc) => inc.commanded(state, action(inc.action)),
            None => state,
        }
    }
}

/// Independent per-dimension models wrapped as one [`TransitionModel`].
///
/// The model inputs are the state dimensions listed in `input_dims` followed by the action
/// ([`ModelInputs`]). One scalar model per state dimension predicts its change
/// ([`OutputKind::Delta`]) or its next value ([`OutputKind::Absolute`]); the predictive variances
/// are the models' latent variances. A periodic dimension's predicted next mean is wrapped into
/// its period ([`IndependentDims::with_periods`]).
///
/// From an uncertain state ([`TransitionModel::predict_uncertain`]) the models are evaluated at
/// the mean, and a Δ dimension's variance is the state's variance plus the model's: the change
/// is taken as independent of the state's error (a first-order propagation whose Jacobian is
/// the identity), which is what a held action of a few steps needs.
pub struct IndependentDims {
    models: Vec<Box<dyn ScalarModel>>,
    kinds: Vec<OutputKind>,
    inputs: ModelInputs,
    limits: Vec<Limit>,
}

impl std::fmt::Debug for IndependentDims {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IndependentDims")
            .field("kinds", &self.kinds)
            .field("inputs", &self.inputs)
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
            inputs: ModelInputs::new(input_dims, Vec::new(), action_dim)?,
            limits: Vec::new(),
        })
    }

    /// The same models with every prediction put through these [`Limit`]s, in order (the
    /// models themselves should be fitted on transitions that did not end at one).
    pub fn with_limits(mut self, limits: Vec<Limit>) -> Result<Self> {
        for l in &limits {
            l.check(self.models.len())?;
        }
        self.limits = limits;
        Ok(self)
    }

    /// The same models on a state whose dimensions have these periods (one per state dimension;
    /// empty: none is periodic): periodic inputs are seen as (cos θ, sin θ) and periodic
    /// predictions wrapped into their period.
    pub fn with_periods(mut self, periods: Vec<Option<Period>>) -> Result<Self> {
        check_periods(&periods, self.models.len())?;
        self.inputs = ModelInputs::new(
            self.inputs.input_dims.clone(),
            periods,
            self.inputs.action_dim,
        )?
        .with_increments(self.inputs.increments.clone())?;
        Ok(self)
    }

    /// The same models trained on inputs with these [`Increment`]s: an incremented dimension's
    /// input is its commanded value, and its Δ output is measured from that value.
    pub fn with_increments(mut self, increments: Vec<Increment>) -> Result<Self> {
        self.inputs = self.inputs.clone().with_increments(increments)?;
        Ok(self)
    }

    /// The model inputs of every row pair.
    pub fn model_inputs(&self, states: MatRef<'_, f64>, actions: MatRef<'_, f64>) -> Mat<f64> {
        self.inputs.matrix(states, actions)
    }
}

impl TransitionModel for IndependentDims {
    fn state_dim(&self) -> usize {
        self.models.len()
    }

    fn action_dim(&self) -> usize {
        self.inputs.action_dim
    }

    fn predict(&self, states: MatRef<'_, f64>, actions: MatRef<'_, f64>) -> Result<GaussianStates> {
        let n = states.nrows();
        if states.ncols() != self.state_dim()
            || actions.ncols() != self.inputs.action_dim
            || actions.nrows() != n
        {
            return Err(GprlError::DimensionMismatch {
                what: "state/action batch against the model".into(),
                expected: self.state_dim() + self.inputs.action_dim,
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
            let period = period_of(&self.inputs.periods, d);
            for i in 0..n {
                let m = match kind {
                    OutputKind::Delta => {
                        self.inputs
                            .delta_origin(d, states[(i, d)], |k| actions[(i, k)])
                            + p.mean[i]
                    }
                    OutputKind::Absolute => p.mean[i],
                };
                mean[(i, d)] = period.map_or(m, |p| p.wrap(m));
                variance[(i, d)] = p.variance[i];
            }
        }
        if !self.limits.is_empty() {
            let mut row = vec![0.0; self.state_dim()];
            for i in 0..n {
                for (d, x) in row.iter_mut().enumerate() {
                    *x = mean[(i, d)];
                }
                for l in &self.limits {
                    l.apply(&mut row);
                }
                for (d, x) in row.iter().enumerate() {
                    mean[(i, d)] = *x;
                }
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
