//! The [`Env`] trait and the types that describe an environment to a learner.

use crate::error::{EnvError, Result};
use gprl::OutputKind;
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// Per state dimension `(lo, hi)`.
pub type Bounds = Vec<(f64, f64)>;

/// What [`Env::is_terminal`] means for planning (value models), as opposed to rollouts.
///
/// Rollouts always stop at a terminal state. Planning differs by environment (docs/derivations.md §6.5,
/// "Terminal states").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Termination {
    /// There are no terminal states (the turbine row).
    Never,
    /// A terminal state is a goal that the reward already marks; planning ignores
    /// termination (mountain car).
    Goal,
    /// Terminal states are absorbing with this fixed value and give no further reward
    /// (cart-pole: value 0 once the pole has fallen or the cart has left the track).
    Absorbing {
        /// The value of every terminal state.
        value: f64,
    },
}

/// Description of one state dimension.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateDim {
    /// Short name, e.g. `"position"`, `"theta"`, `"power"`.
    pub name: String,
    /// Whether the dimension is an input of the transition model.
    pub model_input: bool,
    /// Whether the transition model predicts its change or its next value (docs/derivations.md
    /// §8.1).
    pub output: OutputKind,
}

impl StateDim {
    /// A dimension named `name`, given its role in the transition model.
    pub fn new(name: &str, model_input: bool, output: OutputKind) -> Self {
        Self {
            name: name.to_string(),
            model_input,
            output,
        }
    }
}

/// The reward: a normalised Gaussian `R(s) = Π_i N(s_{dims[i]}; goal[i], sigma[i]²)` on some
/// state dimensions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardSpec {
    /// The state dimensions that carry the reward.
    pub dims: Vec<usize>,
    /// The goal value of each of those dimensions.
    pub goal: Vec<f64>,
    /// The reward width σ_R of each of those dimensions.
    pub sigma: Vec<f64>,
}

impl RewardSpec {
    /// The reward of a state, `Π_i N(s_{dims[i]}; goal[i], sigma[i]²)` (normalised Gaussian
    /// densities).
    ///
    /// Errors: `dims`, `goal` and `sigma` of different lengths or a width that is not positive
    /// and finite ([`EnvError::InvalidParameter`]), a reward dimension beyond `state.len()`
    /// ([`EnvError::StateDimension`]), a non-finite entry of the state ([`EnvError::NonFinite`]).
    pub fn evaluate(&self, state: &[f64]) -> Result<f64> {
        for (name, len) in [
            ("reward goal count", self.goal.len()),
            ("reward width count", self.sigma.len()),
        ] {
            if len != self.dims.len() {
                return Err(EnvError::InvalidParameter {
                    name: name.into(),
                    value: len as f64,
                    requirement: "must equal the number of reward dimensions",
                });
            }
        }
        if let Some(&s) = self.sigma.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
            return Err(EnvError::InvalidParameter {
                name: "reward width sigma".into(),
                value: s,
                requirement: "must be positive and finite",
            });
        }
        if let Some(&d) = self.dims.iter().max()
            && d >= state.len()
        {
            return Err(EnvError::StateDimension {
                env: "reward".into(),
                expected: d + 1,
                got: state.len(),
            });
        }
        if let Some((index, &value)) = state.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::NonFinite {
                what: "state",
                index,
                value,
            });
        }
        Ok(self
            .dims
            .iter()
            .zip(self.goal.iter().zip(&self.sigma))
            .map(|(&d, (&g, &s))| {
                let z = (state[d] - g) / s;
                (-0.5 * z * z).exp() / (s * (2.0 * std::f64::consts::PI).sqrt())
            })
            .product())
    }
}

/// A benchmark system: a deterministic discrete-time dynamics with a discrete action grid.
///
/// Every method that takes a state or an action checks its dimension and that its entries are
/// finite, and returns an [`crate::EnvError`] otherwise. Implementations are cheap to share
/// between threads (`Send + Sync`) and hold no mutable state: `step` is a pure function.
pub trait Env: Send + Sync + std::fmt::Debug {
    /// The environment's name: `"mountain-car"`, `"cart-pole"` or `"wind-farm"`.
    fn name(&self) -> &str;

    /// One entry per state dimension, in state order.
    fn state_dims(&self) -> Vec<StateDim>;

    /// The state dimension.
    fn state_dim(&self) -> usize;

    /// The action dimension.
    fn action_dim(&self) -> usize;

    /// The discrete action grid, each entry of length [`Env::action_dim`].
    fn actions(&self) -> Vec<Vec<f64>>;

    /// Whether [`Env::step`] takes any action in the grid's box, not only the grid's (false
    /// unless the environment says so).
    fn continuous_actions(&self) -> bool {
        false
    }

    /// Where transition samples are drawn (uniformly).
    fn sampling_bounds(&self) -> Bounds;

    /// Where the planner's support points lie.
    fn support_bounds(&self) -> Bounds;

    /// The box that [`Env::step`] clips its result into, if it clips at all.
    fn state_bounds(&self) -> Option<Bounds>;

    /// One step of the true dynamics from `state` under `action`.
    fn step(&self, state: &[f64], action: &[f64]) -> Result<Vec<f64>>;

    /// A rollout start state.
    fn reset(&self, rng: &mut dyn rand::Rng) -> Vec<f64>;

    /// Whether a rollout stops at `state`. A state of the wrong dimension is not terminal.
    fn is_terminal(&self, state: &[f64]) -> bool;

    /// What [`Env::is_terminal`] means for planning.
    fn termination(&self) -> Termination;

    /// The reward specification.
    fn reward(&self) -> RewardSpec;

    /// The rollout length cap.
    fn max_steps(&self) -> usize;

    /// Actions that move a state dimension by a known amount ([`gprl::Increment`], in the
    /// environment's own units): the learner's models then see the commanded value instead of
    /// the state and the action apart. None by default.
    fn increments(&self) -> Vec<gprl::Increment> {
        Vec::new()
    }

    /// A state drawn for a transition sample.
    ///
    /// The default draws one uniform number per state dimension, in dimension order:
    /// `s_d = lo_d + (hi_d − lo_d)·u` with `u = rng.random::<f64>()` ∈ [0, 1) and
    /// `(lo_d, hi_d)` from [`Env::sampling_bounds`]. Environments with derived dimensions (the
    /// turbine row's power) override this and document their own draws.
    fn sample_state(&self, rng: &mut dyn rand::Rng) -> Vec<f64> {
        self.sampling_bounds()
            .iter()
            .map(|&(lo, hi)| uniform(rng, lo, hi))
            .collect()
    }
}

/// `lo + (hi − lo)·u` with `u = rng.random::<f64>()` uniform in [0, 1) (53 random bits).
pub fn uniform(rng: &mut dyn rand::Rng, lo: f64, hi: f64) -> f64 {
    let u: f64 = rng.random();
    lo + (hi - lo) * u
}

/// Clips `value` into `[lo, hi]` (like numpy's `clip`; NaN stays NaN).
pub(crate) fn clip(value: f64, lo: f64, hi: f64) -> f64 {
    if value < lo {
        lo
    } else if value > hi {
        hi
    } else {
        value
    }
}
