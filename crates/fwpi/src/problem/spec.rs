//! The problem spec as written: plain serde types, in the units of the user's data.

use gprl::OutputKind;
use serde::{Deserialize, Serialize};

use crate::agent::LearnConfig;
use crate::error::{FwpiError, Result};
use crate::planner::Planner;
use crate::support::SupportSpec;

/// What the learner needs to know about a system, and nothing about a simulator: its state and
/// action dimensions, the reward, the terminal states, the support states and the settings of
/// the learner (docs/own-fleet.md).
///
/// Every number that describes the system (bounds, the action grid, the reward's goal and width,
/// the terminal region, the support box) is in the units of the data. The learner works in
/// *model units* `u = (value − offset) / scale`, one `scale` and `offset` per dimension, so that
/// its default settings suit every dimension; the settings of the learner itself (the
/// transition fits' and the value GP's length scales and noise, in [`ProblemSpec::learn`]) are
/// in model units. [`ProblemSpec::check`] validates a spec once into a
/// [`ValidProblem`](super::ValidProblem).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemSpec {
    /// A name for the system (`mountain-car`, or the user's own).
    pub name: String,
    /// The state dimensions, in state order.
    pub state: Vec<StateDimSpec>,
    /// The action dimensions and the planning grid.
    pub action: ActionSpec,
    /// The reward: a product of normalised Gaussians on some state dimensions.
    pub reward: Vec<RewardTerm>,
    /// Terminal states.
    pub termination: TerminationSpec,
    /// The planner's support states: a design in a box (in data units; an absent box: the
    /// state box). Absent: the stable planner's settings are derived from the problem and the
    /// data when the agent learns ([`ProblemSpec::derive`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub support: Option<SupportSpec>,
    /// How the planner's settings are derived when `support` is absent (absent: the default
    /// [`DerivationRule`]): the support design and box, the value GP's held length scales and
    /// noise, the action hold and goal states come from the state box, the model's inputs, the
    /// terminal region and how far one step of the data moves the state
    /// ([`ValidProblem::with_derived_settings`](super::ValidProblem::with_derived_settings)).
    /// Needs `planner` "stable"; refused beside a `support`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub derive: Option<DerivationRule>,
    /// Which planner [`ProblemSpec::learn`] configures (a label: the settings are the planner).
    pub planner: Planner,
    /// Model fitting and policy iteration (γ is `learn.policy_iteration.gamma`), in model units
    /// (absent: the defaults).
    #[serde(default)]
    pub learn: LearnConfig,
}

/// One state dimension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateDimSpec {
    /// The column name in the data (the next state's column is `next_<name>`).
    pub name: String,
    /// The low end of the state box (data units): the box to collect transitions in (the start
    /// states; next states may leave it), and the support box when `support.bounds` is absent.
    /// Data with a state outside it draw a warning.
    pub low: f64,
    /// The high end of the state box.
    pub high: f64,
    /// Model units are `(value − offset) / scale`.
    #[serde(default = "one")]
    pub scale: f64,
    /// See `scale`.
    #[serde(default)]
    pub offset: f64,
    /// Whether the transition model takes this dimension as an input (a dimension computed from
    /// the others, such as a turbine row's power, need not be).
    #[serde(default = "yes")]
    pub model_input: bool,
    /// Whether the model predicts the dimension's change (`delta`) or its next value
    /// (`absolute`).
    #[serde(default = "delta")]
    pub output: OutputKind,
    /// Whether the dimension is periodic (an angle) with the period `high − low`: its values
    /// are taken modulo the period into [low, high), the models see it as (cos θ, sin θ) and
    /// predict its change the short way round, and the reward and the value GP wrap around.
    /// Data may record it wrapped or unwrapped: the agent is the same. Needs the stable
    /// planner (held value-GP hyperparameters).
    #[serde(default, skip_serializing_if = "is_false")]
    pub periodic: bool,
    /// A limit the system keeps this dimension within (an end stop, a saturation; data units),
    /// declared so that the models need not learn its kink: they are fitted on the transitions
    /// that did not end at it, and their predictions are put through it ([`gprl::Limit`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<LimitSpec>,
}

/// A declared limit of a state dimension ([`StateDimSpec::limit`], data units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitSpec {
    /// The lowest value the system lets the dimension take (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub low: Option<f64>,
    /// The highest value (absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub high: Option<f64>,
    /// State dimensions, by name, that the stop sets to zero when they still move into it (at
    /// `low` a negative value, at `high` a positive one): mountain car's velocity at its wall.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stops: Vec<String>,
}

/// The action dimensions and the discrete grid the planner chooses from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpec {
    /// One entry per action dimension.
    pub dims: Vec<ActionDimSpec>,
    /// The planning grid: each entry one action (data units) with one value per dimension. Actions
    /// in the data may be anywhere in the box: the grid is only what the agent chooses from.
    /// Absent or empty: the actions are continuous in their box, the grid is derived from it
    /// (each dimension's low, middle and high value, all combinations up to
    /// [`MAX_DERIVED_GRID`](super::MAX_DERIVED_GRID) actions, else the middle and each
    /// dimension's low and high with the others at their middle) and `search` is on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grid: Vec<Vec<f64>>,
    /// Acting searches the action box from the greedy grid action (a compass search of
    /// `rounds` rounds on the one-decision action value, [`gprl::ActionSearch`]); absent: the
    /// grid's best, or a search of 12 rounds when the grid is absent. Needs a look-ahead of one
    /// decision.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<ActionSearchSpec>,
}

/// A search of the action box when acting ([`ActionSpec::search`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSearchSpec {
    /// Rounds of the compass search (1 to [`gprl::MAX_SEARCH_ROUNDS`]); each predicts two held
    /// transitions per action dimension.
    pub rounds: usize,
    /// Plan with it too: policy iteration refines each support state's greedy grid action by
    /// the same search and evaluates the policy at the searched actions
    /// ([`gprl::PolicyIterationConfig::search`]; needs held value-GP hyperparameters, as the
    /// stable planner's). Absent: false (the search is used when acting only).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub planning: bool,
}

/// One action dimension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionDimSpec {
    /// The column name in the data.
    pub name: String,
    /// The lowest action (the box to draw actions in; the grid must lie in it).
    pub low: f64,
    /// The highest action.
    pub high: f64,
    /// Model units are `(value − offset) / scale`.
    #[serde(default = "one")]
    pub scale: f64,
    /// See `scale`.
    #[serde(default)]
    pub offset: f64,
    /// The state dimension this action moves, by name, if the action is that dimension's change
    /// in its own data units (a yaw step of a yaw, a set-point increment): s' = s + a before
    /// any limit of the system. The models then take the commanded value s + a as one input
    /// instead of s and a apart, and predict what the system adds to it (nothing until a limit
    /// clips it): a quantity that depends on where the actuators end up (a turbine row's power,
    /// a function of the next yaws) is learned in half as many inputs. The dimension must be a
    /// model input and not periodic, and no two actions may move the same dimension.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub increments: Option<String>,
}

/// One factor `N(s_dim; goal, width²)` of the reward (a normalised Gaussian density in model
/// units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardTerm {
    /// The state dimension, by name.
    pub dim: String,
    /// Where the reward peaks (data units).
    pub goal: f64,
    /// The reward's width σ_R (data units).
    pub width: f64,
}

/// Terminal states, and what they mean for planning (rollouts of a real system simply end
/// there).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TerminationSpec {
    /// No terminal states.
    Never,
    /// Terminal states are goals the reward already marks (mountain car's x ≥ 0.45, v ≥ 0):
    /// the paper's planner ignores them, `learn.goal = "absorbing"` makes them absorbing at the
    /// reward's peak value.
    Goal {
        /// Where the goal is.
        region: Region,
    },
    /// Terminal states are failures, absorbing at a fixed value with no further reward
    /// (cart-pole: 0 once the pole has fallen), when `learn.termination` is on.
    Absorbing {
        /// The value of every terminal state.
        value: f64,
        /// Where the terminal states are.
        region: Region,
    },
}

/// A region of states: inside a box, or outside one (data units, bounds inclusive).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Region {
    /// States with every listed dimension within its bounds.
    Inside(Vec<DimBound>),
    /// States with some listed dimension beyond its bounds.
    Outside(Vec<DimBound>),
}

/// Bounds on one state dimension (an absent bound is unbounded).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DimBound {
    /// The state dimension, by name.
    pub dim: String,
    /// The lowest value inside.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub low: Option<f64>,
    /// The highest value inside.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub high: Option<f64>,
}

fn one() -> f64 {
    1.0
}

fn yes() -> bool {
    true
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn delta() -> OutputKind {
    OutputKind::Delta
}

/// The column of a state dimension's next value: `next_<name>`.
pub(crate) fn next_column(name: &str) -> String {
    format!("next_{name}")
}

/// The value GP's noise variance (its signal variance is 1).
const VALUE_NOISE: f64 = 0.1;

/// How the stable planner's settings are derived from a problem and its data (module docs of
/// `fwpi::problem::derive`; docs/own-fleet.md). [`DerivationRule::default`] is the rule chosen
/// on seeds 100–149 of the built-in benchmarks (docs/results.md, "Settings derived from the
/// problem").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DerivationRule {
    /// The budget of support states.
    pub support_points: usize,
    /// The value GP's length scale along a value dimension, in spacings of the design.
    pub lengthscale_spacings: f64,
    /// How many spacings one decision should move the state along its fastest dimension.
    pub hold_spacings: f64,
    /// The value GP's noise variance against its signal variance of 1.
    #[serde(default = "value_noise")]
    pub value_noise: f64,
}

fn value_noise() -> f64 {
    VALUE_NOISE
}

impl Default for DerivationRule {
    fn default() -> Self {
        Self {
            support_points: 400,
            lengthscale_spacings: 1.0,
            hold_spacings: 1.0,
            value_noise: VALUE_NOISE,
        }
    }
}

impl DerivationRule {
    /// Refuses a budget below one state per value dimension's grid minimum or a non-positive
    /// factor.
    pub fn check(&self) -> Result<()> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if self.support_points < 2
            || !positive(self.lengthscale_spacings)
            || !positive(self.hold_spacings)
            || !positive(self.value_noise)
        {
            return Err(FwpiError::Invalid(format!(
                "derivation rule: support_points ≥ 2 and positive finite lengthscale_spacings \
                 and hold_spacings needed, got {self:?}"
            )));
        }
        Ok(())
    }
}
