//! The settings of policy iteration, the problem it solves, and their one check.

use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result, check_finite};
use crate::model::TransitionModel;
use crate::reward::Reward;
use crate::search::ActionSearch;
use crate::support::SupportSet;
use crate::value::{ValidValueGp, ValueGpConfig, ValueHyperparameters};

/// When policy iteration stops before its iteration cap.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Convergence {
    /// mean((v_new − v_old)²) < `tolerance` (the paper; an absolute test, so it rarely fires
    /// on values of size 10–10³).
    MeanSquaredChange {
        /// The tolerance.
        tolerance: f64,
    },
    /// The greedy action of every support state is the one of the previous iteration, and
    /// max_i |v_new − v_old| ≤ `relative_tolerance` · max_i |v_old|. With held value-GP
    /// hyperparameters an unchanged policy gives the same values exactly.
    PolicyUnchanged {
        /// The relative value tolerance.
        relative_tolerance: f64,
    },
}

impl Convergence {
    fn validate(&self) -> Result<()> {
        let t = match *self {
            Convergence::MeanSquaredChange { tolerance } => tolerance,
            Convergence::PolicyUnchanged { relative_tolerance } => relative_tolerance,
        };
        if t.is_nan() || t < 0.0 {
            return Err(GprlError::InvalidConfig(format!(
                "a convergence tolerance must be ≥ 0, got {t}"
            )));
        }
        Ok(())
    }
}

/// When the spectral radius of γP is computed exactly (an O(N³) eigenvalue problem).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum SpectralRadius {
    /// Never: only the ∞-norm bound.
    Bound,
    /// At every iteration.
    EveryIteration,
    /// At the last iteration only.
    Final,
}

/// The evaluation operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Operator {
    /// The paper's closed form v = (I − γP)⁻¹ r with P = W K_inv (the default).
    ClosedForm,
    /// P with negative weights clipped to 0 and rows normalised to sum 1 (a contraction by
    /// construction; measured on the reference code to over-smooth the values).
    RowNormalised,
}

/// Settings of policy iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyIterationConfig {
    /// Discount factor γ ∈ [0, 1) per step.
    pub gamma: f64,
    /// When to stop before the cap.
    pub convergence: Convergence,
    /// Iteration cap.
    pub max_iterations: usize,
    /// The value GP's fit.
    pub value_gp: ValueGpConfig,
    /// When the exact spectral radius of γP is computed.
    pub spectral_radius: SpectralRadius,
    /// The evaluation operator.
    pub operator: Operator,
    /// Steps each decision holds its action for (1: the paper; see [`policy_iteration`](crate::policy_iteration)).
    #[serde(default = "one")]
    pub action_repeat: usize,
    /// Planning beyond the grid: in every iteration of the held form, each support state's
    /// greedy grid action is refined by this compass search of the action box on
    /// Q_i(a) = r(s_i, a) + γ^k W(μ_ia, σ²_ia)ᵀ β, and the evaluation follows the searched
    /// action ([`policy_iteration`](crate::policy_iteration), "Actions beyond the grid"). Needs
    /// the closed-form operator and value-GP hyperparameters that are held (not refitted by
    /// evidence every iteration). None: the grid's actions only.
    /// Not serialised: a problem spec asks for it as `action.search.planning`, in its own units.
    #[serde(skip)]
    pub search: Option<ActionSearch>,
}

pub(crate) fn one() -> usize {
    1
}

impl Default for PolicyIterationConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            convergence: Convergence::MeanSquaredChange { tolerance: 1e-5 },
            max_iterations: 20,
            value_gp: ValueGpConfig::default(),
            spectral_radius: SpectralRadius::Final,
            operator: Operator::ClosedForm,
            action_repeat: 1,
            search: None,
        }
    }
}

impl PolicyIterationConfig {
    /// The discount of the continuation after one decision, γ^k for `action_repeat` k.
    pub fn decision_discount(&self) -> f64 {
        discount(self.gamma, self.action_repeat)
    }
}

/// γ^k (exactly γ for k = 1).
pub(crate) fn discount(gamma: f64, repeat: usize) -> f64 {
    gamma.powi(repeat as i32)
}

/// Support states that are absorbing with a fixed value (cart-pole's failure states: value 0).
#[derive(Clone, Copy)]
pub struct Absorbing<'a> {
    /// Whether a state is absorbing.
    pub is_absorbing: &'a (dyn Fn(&[f64]) -> bool + Sync),
    /// Its fixed value.
    pub value: f64,
}

/// A policy-iteration problem.
pub struct Problem<'a> {
    /// The dynamics model.
    pub model: &'a dyn TransitionModel,
    /// Support states.
    pub support: &'a SupportSet,
    /// The discrete action grid (each action of the model's action dimension).
    pub actions: &'a [Vec<f64>],
    /// The reward.
    pub reward: &'a Reward,
    /// Absorbing states with a fixed value (None: GPRL as published, no termination).
    pub absorbing: Option<Absorbing<'a>>,
}

/// Settings of policy iteration checked against one [`Problem`] by
/// [`PolicyIterationConfig::check`]: every later step of the run takes them as valid, and the
/// value GP's settings inside are checked ([`ValidValueGp`]) for the problem's support.
#[derive(Clone)]
pub struct ValidPolicyIteration<'p> {
    problem: &'p Problem<'p>,
    config: PolicyIterationConfig,
    value_gp: ValidValueGp<'p>,
}

impl std::fmt::Debug for ValidPolicyIteration<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ValidPolicyIteration")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl<'p> ValidPolicyIteration<'p> {
    /// The problem the settings were checked for.
    pub fn problem(&self) -> &'p Problem<'p> {
        self.problem
    }

    /// The settings.
    pub fn config(&self) -> &PolicyIterationConfig {
        &self.config
    }

    /// The value GP's settings, checked for the problem's support.
    pub fn value_gp(&self) -> &ValidValueGp<'p> {
        &self.value_gp
    }
}

impl PolicyIterationConfig {
    /// Checks the settings against `problem` once, before any work: γ ∈ [0, 1), a tolerance
    /// ≥ 0, an iteration cap ≥ 1, an action held for 1 to 1000 steps, the value GP's settings
    /// for the problem's support ([`ValueGpConfig::check`]), and the problem itself (a
    /// non-empty action grid of finite actions of the model's action dimension, support states
    /// of the model's state dimension, a valid reward on those dimensions).
    pub fn check<'p>(&self, problem: &'p Problem<'p>) -> Result<ValidPolicyIteration<'p>> {
        let value_gp = self.check_against(
            problem.model.state_dim(),
            problem.model.action_dim(),
            problem.support,
            problem.actions,
            problem.reward,
        )?;
        Ok(ValidPolicyIteration {
            problem,
            config: self.clone(),
            value_gp,
        })
    }

    /// The checks of [`check`](Self::check) against a problem's dimensions instead of its
    /// model: what a problem spec can check before any model is fitted. Returns the value GP's
    /// settings checked for `support`.
    pub fn check_against<'s>(
        &self,
        state_dim: usize,
        action_dim: usize,
        support: &'s SupportSet,
        actions: &[Vec<f64>],
        reward: &Reward,
    ) -> Result<ValidValueGp<'s>> {
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(GprlError::InvalidDiscount(self.gamma));
        }
        self.convergence.validate()?;
        if self.max_iterations == 0 {
            return Err(GprlError::InvalidConfig(
                "the iteration cap must be ≥ 1".into(),
            ));
        }
        check_repeat(self.action_repeat)?;
        if let Some(search) = &self.search {
            search.check(action_dim)?;
            if self.operator != Operator::ClosedForm
                || self.value_gp.hyperparameters == ValueHyperparameters::Evidence
            {
                return Err(GprlError::InvalidConfig(
                    "a search of the action box in planning needs the closed-form operator and \
                     held value-GP hyperparameters (fixed, or frozen after some fits)"
                        .into(),
                ));
            }
        }
        let value_gp = self.value_gp.check(support)?;
        check_shape(state_dim, action_dim, support, actions, reward)?;
        Ok(value_gp)
    }
}

fn check_shape(
    state_dim: usize,
    action_dim: usize,
    support: &SupportSet,
    actions: &[Vec<f64>],
    reward: &Reward,
) -> Result<()> {
    if actions.is_empty() {
        return Err(GprlError::EmptyActionGrid);
    }
    if support.dims() != state_dim {
        return Err(GprlError::DimensionMismatch {
            what: "support state dimension against the model".into(),
            expected: state_dim,
            found: support.dims(),
        });
    }
    for a in actions {
        if a.len() != action_dim {
            return Err(GprlError::DimensionMismatch {
                what: "action dimension against the model".into(),
                expected: action_dim,
                found: a.len(),
            });
        }
        check_finite("action grid", a)?;
    }
    reward.validate(Some(state_dim))
}

/// Held actions of more than this many steps are refused (a typo, not a plan).
const MAX_ACTION_REPEAT: usize = 1000;

pub(crate) fn check_repeat(repeat: usize) -> Result<()> {
    if (1..=MAX_ACTION_REPEAT).contains(&repeat) {
        Ok(())
    } else {
        Err(GprlError::InvalidConfig(format!(
            "an action is held for 1 to {MAX_ACTION_REPEAT} steps, got {repeat}"
        )))
    }
}
