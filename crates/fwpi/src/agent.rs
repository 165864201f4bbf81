//! Algorithm 1 of the paper: fit the target's transition model, run GP policy iteration, and
//! return an [`Agent`] that acts greedily with the final value GP.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use envs::{Env, Termination, Transition};
use gp_core::JitterPolicy;
use gprl::{
    Absorbing, Continuation, IterationRecord, Policy, PolicyIterationConfig, Problem, SupportSet,
    TransitionModel, policy_iteration,
};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};
use crate::model::{
    DimModel, ModelConfig, ModelKind, SavedModel, StateLayout, TargetType, TrueDynamics,
    fit_dimension, transition_model,
};
use crate::problem::{DerivedSettings, FleetTransitions, Units, ValidProblem};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Everything Algorithm 1 needs besides the data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnConfig {
    /// Transition-model fitting.
    pub model: ModelConfig,
    /// Policy iteration (γ, tolerance, iteration cap, value GP).
    pub policy_iteration: PolicyIterationConfig,
    /// Treat the environment's absorbing terminal states as absorbing with their fixed value
    /// during planning (cart-pole's failure states; docs/derivations.md §6.5).
    pub termination: bool,
    /// Look-ahead depth of the learned policy when it acts: 1 (GPRL and the paper) up to 3
    /// (`gprl::Policy::with_lookahead`; a documented variant, not the paper's method).
    #[serde(default = "one_step")]
    pub lookahead: usize,
    /// Which actions a look-ahead deeper than one step tries after the first: every action (the
    /// default) or the first again or a rest action (`gprl::Continuation`; the yaw rows').
    #[serde(default, skip_serializing_if = "is_every")]
    pub continuation: Continuation,
    /// How an environment's goal states (mountain car's x ≥ 0.45, v ≥ 0) enter planning.
    #[serde(default)]
    pub goal: GoalInPlanning,
}

/// How goal states (an environment whose termination is [`Termination::Goal`]) enter planning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GoalInPlanning {
    /// Planning ignores them (the paper): the reward, centred on the goal, is all that marks it.
    #[default]
    Ignore,
    /// Goal states are absorbing with the value of staying at the reward's peak forever,
    /// R_max/(1 − γ): reaching the goal is worth at least as much as hovering beside it.
    Absorbing,
}

fn one_step() -> usize {
    1
}

fn is_every(c: &Continuation) -> bool {
    *c == Continuation::Every
}

impl Default for LearnConfig {
    fn default() -> Self {
        Self {
            model: ModelConfig::default(),
            policy_iteration: PolicyIterationConfig::default(),
            termination: true,
            lookahead: 1,
            continuation: Continuation::Every,
            goal: GoalInPlanning::Ignore,
        }
    }
}

/// Wall times of the stages of [`learn`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Fitting the transition models.
    pub fit_seconds: f64,
    /// Policy iteration (including the transition predictions at the support states).
    pub policy_iteration_seconds: f64,
    /// Of policy iteration: the transition table (every support state and action through the
    /// model, once per run).
    #[serde(default)]
    pub table_seconds: f64,
    /// Of policy iteration: the value-GP fits (the first one included).
    #[serde(default)]
    pub value_fit_seconds: f64,
    /// Of policy iteration: the improvement steps.
    #[serde(default)]
    pub improvement_seconds: f64,
    /// Of policy iteration: the evaluations (building P, the solve, the diagnostics).
    #[serde(default)]
    pub evaluation_seconds: f64,
}

/// What policy iteration reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Iterations run.
    pub iterations: usize,
    /// Whether policy iteration's convergence rule fired before the cap.
    pub converged: bool,
    /// Whether an evaluation gave non-finite values.
    pub diverged: bool,
    /// Whether ρ(γP) ≥ 1 was seen where it was computed.
    pub contraction_violated: bool,
    /// Whether a final support value is negative although every reward is ≥ 0.
    #[serde(default)]
    pub negative_values: bool,
    /// Per-iteration records.
    pub records: Vec<IterationRecord>,
    /// Support states that were absorbing.
    pub absorbing_support_points: usize,
    /// Final support values.
    pub support_values: Vec<f64>,
    /// Log marginal likelihood of each transition model.
    pub model_log_likelihoods: Vec<f64>,
    /// Jitter each transition model needed.
    pub model_jitter: Vec<f64>,
    /// The planner settings derived from the data, where the spec left them to be derived
    /// ([`ValidProblem::ready_for`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub derived: Option<DerivedSettings>,
    /// Support states whose last improvement took a searched action over the greedy grid
    /// action (planning with `action.search.planning`; 0 otherwise).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub searched_support_points: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// A learned agent: the transition model of the target, its value GP and greedy policy.
pub struct Agent {
    target_type: TargetType,
    target: usize,
    layout: StateLayout,
    units: Units,
    models: Vec<Arc<DimModel>>,
    policy: Policy,
    timings: Timings,
    diagnostics: Diagnostics,
    /// The models as one transition model: built from `models` when the agent is made, so the
    /// fields are private and read through accessors (they cannot drift apart).
    dynamics: Box<dyn TransitionModel>,
}

impl Agent {
    /// How the target learned.
    pub fn target_type(&self) -> TargetType {
        self.target_type
    }

    /// The target's member index.
    pub fn target(&self) -> usize {
        self.target
    }

    /// Which state dimensions feed the models.
    pub fn layout(&self) -> &StateLayout {
        &self.layout
    }

    /// The units of the data it learned from ([`Agent::act`]).
    pub fn units(&self) -> &Units {
        &self.units
    }

    /// One fitted model per state dimension.
    pub fn models(&self) -> &[Arc<DimModel>] {
        &self.models
    }

    /// The greedy policy (value function, actions, reward, γ).
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Stage timings of the run that learned it (zero for an agent read from a file).
    pub fn timings(&self) -> Timings {
        self.timings
    }

    /// Policy-iteration diagnostics.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diagnostics
    }
}

impl std::fmt::Debug for Agent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agent")
            .field("target_type", &self.target_type)
            .field("target", &self.target)
            .field("timings", &self.timings)
            .finish_non_exhaustive()
    }
}

/// Algorithm 1: fits one transition model per state dimension from the fleet's batches (model
/// units, member order; `target` indexes them) for `target_type`, then runs GP policy iteration
/// on `support` with the problem's reward, action grid and terminal states. Nothing of a
/// simulator is used: a [`ValidProblem`] is all the learner knows of the system.
///
/// Random draws, in order: the model initialisations (dimension by dimension), then the value
/// GP's restarts, if any.
pub fn learn<R: Rng>(
    problem: &ValidProblem,
    batches: &[Vec<Transition>],
    target: usize,
    kind: ModelKind,
    support: &SupportSet,
    rng: &mut R,
) -> Result<Agent> {
    if batches.is_empty() {
        return Err(FwpiError::Invalid("no member batches".into()));
    }
    if problem.pending_derivation().is_some() {
        return Err(FwpiError::Invalid(
            "the spec leaves the planner's settings to be derived from the data: derive them \
             first (ValidProblem::ready_for), or learn through learn_from_data"
                .into(),
        ));
    }
    if target >= batches.len() || batches[target].is_empty() {
        return Err(FwpiError::Invalid(format!(
            "the target {target} needs at least one transition"
        )));
    }
    // The models learn the free dynamics: transitions that ended at a declared limit are left
    // out (the limit is applied to every prediction instead).
    let free = problem.layout().free_transitions(batches);
    let batches: &[Vec<Transition>] = &free;
    if batches[target].is_empty() {
        return Err(FwpiError::Invalid(format!(
            "every transition of the target {target} ends at a declared limit: the models need \
             at least one that does not"
        )));
    }
    // The sizes before the fits: a transition table the planner could not hold is refused
    // now, with its bytes (single models hold the target's rows, the others every member's,
    // a sparse model its inducing inputs).
    let data_rows = match kind {
        ModelKind::Single => batches[target].len(),
        _ => batches.iter().map(Vec::len).sum(),
    };
    let rows: Vec<usize> = batches.iter().map(Vec::len).collect();
    let kernel_rows = match problem.learn().model.approximation_for(kind, &rows, target) {
        Some(a) => a.inducing.min(data_rows),
        None => data_rows,
    };
    crate::size::check_planning(
        support.len(),
        problem.actions().len(),
        kernel_rows,
        problem.state_dim(),
    )?;
    let layout = problem.layout().clone();
    let start = Instant::now();
    let models = (0..problem.state_dim())
        .map(|e| {
            fit_dimension(
                batches,
                &layout,
                e,
                target,
                kind,
                problem.model_config(),
                rng,
            )
            .map(Arc::new)
        })
        .collect::<Result<Vec<_>>>()?;
    let fit_seconds = start.elapsed().as_secs_f64();
    let dynamics = Box::new(transition_model(&models, &layout)?);
    let model = PlanningModel {
        target_type: kind.into(),
        target,
        layout,
        models,
        dynamics,
        fit_seconds,
    };
    plan(problem, model, support, rng)
}

/// Algorithm 1 on a fleet's own data for the member named `target`, seeded: the `fwpi learn`
/// command and the Python package's `fwpi.learn`. Random draws from one `ChaCha8Rng` seeded with
/// `seed`, in order: the support design (Latin hypercubes), the model initialisations, the value
/// GP's restarts.
pub fn learn_from_data(
    problem: &ValidProblem,
    data: &FleetTransitions,
    target: &str,
    kind: ModelKind,
    seed: u64,
) -> Result<Agent> {
    let target = data.target(target)?;
    learn_seeded(problem, &data.batches, target, kind, seed)
}

/// [`learn`] on `batches` for member `target`, its random draws from one `ChaCha8Rng` seeded
/// with `seed` (the support design first): what [`learn_from_data`] runs once the target is
/// found, and what `learn_fleet` runs on a target's chosen sources.
pub(crate) fn learn_seeded(
    problem: &ValidProblem,
    batches: &[Vec<Transition>],
    target: usize,
    kind: ModelKind,
    seed: u64,
) -> Result<Agent> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (problem, derived) = problem.ready_for(batches)?;
    let support = problem.support_set(&mut rng)?;
    let mut agent = learn(&problem, batches, target, kind, &support, &mut rng)?;
    agent.diagnostics.derived = derived;
    Ok(agent)
}

/// Policy iteration with the target's *true* dynamics as a zero-variance model (the oracle
/// target type): what GPRL achieves with a perfect transition model. A diagnostic, not a learner.
pub fn learn_with_true_dynamics<R: Rng>(
    env: Arc<dyn Env>,
    problem: &ValidProblem,
    support: &SupportSet,
    rng: &mut R,
) -> Result<Agent> {
    let model = PlanningModel {
        target_type: TargetType::Oracle,
        target: 0,
        layout: problem.layout().clone(),
        models: Vec::new(),
        dynamics: Box::new(TrueDynamics(env)),
        fit_seconds: 0.0,
    };
    plan(problem, model, support, rng)
}

/// The transition model an agent plans with, and what the agent keeps of how it was made.
struct PlanningModel {
    target_type: TargetType,
    target: usize,
    layout: StateLayout,
    /// The fitted models behind `dynamics` (none for the oracle).
    models: Vec<Arc<DimModel>>,
    dynamics: Box<dyn TransitionModel>,
    fit_seconds: f64,
}

/// Runs policy iteration with `model` on `support` and wraps the result as an [`Agent`].
fn plan<R: Rng>(
    problem: &ValidProblem,
    model: PlanningModel,
    support: &SupportSet,
    rng: &mut R,
) -> Result<Agent> {
    let config = problem.learn();
    let PlanningModel {
        target_type,
        target,
        layout,
        models,
        dynamics,
        fit_seconds,
    } = model;
    let reward = problem.reward().clone();
    let actions = problem.actions().to_vec();
    let start = Instant::now();
    let absorbing_fn = |s: &[f64]| problem.is_terminal(s);
    let absorbing_value = match problem.termination() {
        Termination::Absorbing { value } if config.termination => Some(value),
        Termination::Goal if config.goal == GoalInPlanning::Absorbing => {
            Some(reward.peak() / (1.0 - config.policy_iteration.gamma))
        }
        _ => None,
    };
    let absorbing = absorbing_value.map(|value| Absorbing {
        is_absorbing: &absorbing_fn,
        value,
    });
    let planning = Problem {
        model: dynamics.as_ref(),
        support,
        actions: &actions,
        reward: &reward,
        absorbing,
    };
    let result = policy_iteration(&planning, &problem.policy_iteration(), rng)?;
    let policy_iteration_seconds = start.elapsed().as_secs_f64();
    let policy = Policy::new(
        &result.value_gp,
        actions,
        reward,
        config.policy_iteration.gamma,
    )?
    .with_continuation(config.continuation)?
    .with_lookahead(config.lookahead)?
    .with_action_repeat(config.policy_iteration.action_repeat)?;
    let policy = match problem.action_search() {
        Some(search) => policy.with_search(search.clone())?,
        None => policy,
    };
    let timings = Timings {
        fit_seconds,
        policy_iteration_seconds,
        table_seconds: result.setup_seconds[0],
        value_fit_seconds: result.setup_seconds[1]
            + result.records.iter().map(|r| r.seconds[2]).sum::<f64>(),
        improvement_seconds: result.records.iter().map(|r| r.seconds[0]).sum(),
        evaluation_seconds: result.records.iter().map(|r| r.seconds[1]).sum(),
    };
    let diagnostics = Diagnostics {
        iterations: result.iterations,
        converged: result.converged,
        diverged: result.diverged,
        contraction_violated: result.contraction_violated,
        negative_values: result.negative_values,
        records: result.records,
        absorbing_support_points: result.absorbing.iter().filter(|&&a| a).count(),
        support_values: result.values,
        model_log_likelihoods: models.iter().map(|m| m.log_marginal_likelihood()).collect(),
        model_jitter: models.iter().map(|m| m.jitter()).collect(),
        derived: None,
        searched_support_points: result.support_search.iter().flatten().count(),
    };
    Ok(Agent {
        target_type,
        target,
        layout,
        units: problem.units().clone(),
        models,
        policy,
        timings,
        diagnostics,
        dynamics,
    })
}

/// The saved form of an agent (JSON through serde).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedAgent {
    /// Format version.
    pub version: u32,
    /// How the target learned.
    pub target_type: TargetType,
    /// The target's member index.
    pub target: usize,
    /// State layout of the models.
    pub layout: StateLayout,
    /// The units of the data the agent learned from (absent in older files: model units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<Units>,
    /// The transition models.
    pub models: Vec<SavedModel>,
    /// The policy.
    pub policy: Policy,
    /// Diagnostics of the original run (its timings are not kept: the same data, spec and
    /// seed give the same file, byte for byte; version 1 files kept them, and still read).
    pub diagnostics: Diagnostics,
}

/// The version [`Agent::to_saved`] writes: 2 since the timings left the file (version 1 files,
/// which have them, still read).
pub const AGENT_FORMAT_VERSION: u32 = 2;

impl Agent {
    /// The greedy action's index in the grid at `state`.
    pub fn act_index_in_model_units(&self, state: &[f64]) -> Result<usize> {
        let state = self.wrapped(state);
        Ok(self.policy.act_index(self.dynamics.as_ref(), &state)?)
    }

    /// The greedy action at `state`, both in model units (the units the agent plans in, and
    /// the built-in simulators step in); [`Agent::act`] is the same in the data's units.
    pub fn act_in_model_units(&self, state: &[f64]) -> Result<Vec<f64>> {
        let state = self.wrapped(state);
        Ok(self.policy.act(self.dynamics.as_ref(), &state)?)
    }

    /// `state` with its periodic dimensions taken into their period.
    fn wrapped(&self, state: &[f64]) -> Vec<f64> {
        let mut state = state.to_vec();
        self.layout.wrap(&mut state);
        state
    }

    /// The greedy action at an observation in the data's units (gymnasium's, for the built-in
    /// problems), in the data's units: what the `fwpi act` command answers.
    ///
    /// A Q value that is not finite at this state is an error of this request (it would compare
    /// false with every other and silently give the first grid action).
    pub fn act(&self, observation: &[f64]) -> Result<Vec<f64>> {
        let state = self.units.state_to_model(observation)?;
        let q = (self.policy).action_values(self.dynamics.as_ref(), &state)?;
        if let Some((a, v)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(FwpiError::Invalid(format!(
                "the value of action {a} at this state is {v}: the agent cannot rank its actions \
                 here"
            )));
        }
        let best = Policy::greedy_index(&q);
        let action = (self.policy).search_from(self.dynamics.as_ref(), &state, best, q[best])?;
        self.units.action_to_data(&action)
    }

    /// The transition model (Gaussian next state) the agent plans with.
    pub fn dynamics(&self) -> &dyn TransitionModel {
        self.dynamics.as_ref()
    }

    /// corr(G) per output dimension (fleet and icm).
    pub fn correlations(&self) -> Option<Vec<Vec<Vec<f64>>>> {
        self.models
            .iter()
            .map(|m| {
                m.correlation().map(|c| {
                    (0..c.nrows())
                        .map(|i| (0..c.ncols()).map(|j| c[(i, j)]).collect())
                        .collect()
                })
            })
            .collect()
    }

    /// The saved form (an error for an oracle agent: it holds the environment itself).
    pub fn to_saved(&self) -> Result<SavedAgent> {
        if self.target_type == TargetType::Oracle {
            return Err(FwpiError::Invalid(
                "an oracle agent plans with the environment itself and cannot be saved".into(),
            ));
        }
        Ok(SavedAgent {
            version: AGENT_FORMAT_VERSION,
            target_type: self.target_type,
            target: self.target,
            layout: self.layout.clone(),
            units: Some(self.units.clone()),
            models: self.models.iter().map(|m| SavedModel::of(m)).collect(),
            policy: self.policy.clone(),
            diagnostics: self.diagnostics.clone(),
        })
    }

    /// Rebuilds an agent from its saved form (no refitting: one factorisation per model).
    pub fn from_saved(saved: SavedAgent) -> Result<Self> {
        if !(1..=AGENT_FORMAT_VERSION).contains(&saved.version) {
            return Err(FwpiError::Invalid(format!(
                "unknown agent format version {}",
                saved.version
            )));
        }
        let layout = &saved.layout;
        let state_dim = layout.kinds.len();
        if saved.models.len() != state_dim {
            return Err(FwpiError::Invalid(format!(
                "a saved agent needs one transition model per state dimension ({state_dim}), \
                 has {}",
                saved.models.len()
            )));
        }
        if let Some(&d) = layout.input_dims.iter().find(|&&d| d >= state_dim) {
            return Err(FwpiError::Invalid(format!(
                "model input dimension {d} of a {state_dim}-dimensional state"
            )));
        }
        saved.policy.check(state_dim, layout.action_dim)?;
        let units = match saved.units {
            Some(units) => {
                units.check()?;
                if units.state.len() != state_dim || units.action.len() != layout.action_dim {
                    return Err(FwpiError::Invalid(format!(
                        "a saved agent's units have {}/{} state/action dimensions, its models \
                         {state_dim}/{}",
                        units.state.len(),
                        units.action.len(),
                        layout.action_dim
                    )));
                }
                units
            }
            None => Units::identity(state_dim, layout.action_dim),
        };
        let jitter = JitterPolicy::default();
        let models = saved
            .models
            .iter()
            .map(|m| m.rebuild(&jitter).map(Arc::new))
            .collect::<Result<Vec<_>>>()?;
        if saved.target_type == TargetType::Oracle || models.is_empty() {
            return Err(FwpiError::Invalid(
                "a saved agent needs its transition models".into(),
            ));
        }
        let dynamics = Box::new(transition_model(&models, &saved.layout)?);
        Ok(Self {
            target_type: saved.target_type,
            target: saved.target,
            layout: saved.layout,
            units,
            models,
            policy: saved.policy,
            // A file keeps the agent, not how long it took to learn.
            timings: Timings::default(),
            diagnostics: saved.diagnostics,
            dynamics,
        })
    }

    /// Writes the agent as JSON, whole or not at all ([`crate::write_atomic`]).
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(&self.to_saved()?)
            .map_err(|source| FwpiError::json(path, source))?;
        crate::write_atomic(path, text.as_bytes())
    }

    /// Reads an agent written by [`Agent::save`].
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| FwpiError::io(path, source))?;
        let saved = serde_json::from_str(&text).map_err(|source| FwpiError::json(path, source))?;
        Self::from_saved(saved)
    }
}

#[cfg(test)]
mod tests {
    use std::error::Error as _;

    use super::*;

    #[test]
    fn load_errors_keep_their_source() {
        let missing = std::env::temp_dir().join("fwpi-no-such-dir/agent.json");
        match Agent::load(&missing) {
            Err(e @ FwpiError::Io { .. }) => {
                let source = e.source().and_then(|s| s.downcast_ref::<std::io::Error>());
                assert_eq!(source.map(|s| s.kind()), Some(std::io::ErrorKind::NotFound));
            }
            other => panic!("expected an Io error, got {other:?}"),
        }
        let garbled =
            std::env::temp_dir().join(format!("fwpi-garbled-{}.json", std::process::id()));
        std::fs::write(&garbled, "{\"version\": 1").unwrap();
        let result = Agent::load(&garbled);
        std::fs::remove_file(&garbled).unwrap();
        match result {
            Err(e @ FwpiError::Json { .. }) => {
                assert!(e.source().is_some_and(|s| s.is::<serde_json::Error>()));
                assert!(e.to_string().starts_with(&garbled.display().to_string()));
            }
            other => panic!("expected a Json error, got {other:?}"),
        }
    }
}
