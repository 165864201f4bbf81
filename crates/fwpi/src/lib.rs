//! # fwpi: fleet-wide policy iteration
//!
//! The method of "Fleet Control using Coregionalized Gaussian Process Policy Iteration"
//! (Verstraeten, Libin & Nowé) end to end. A fleet member, the *target*, fits a GP model of its
//! own dynamics that borrows from the other members as much as they are correlated with it (the
//! sparse fleet kernel of `fleet-coreg`), then finds a policy by GP policy iteration (`gprl`):
//!
//! 1. sample a batch of transitions per member ([`envs`]);
//! 2. fit one transition model per state dimension ([`fit_dimension`], for a [`TargetType`]:
//!    single, joint, fleet or icm);
//! 3. run policy iteration on a Latin-hypercube support set ([`learn`], Algorithm 1);
//! 4. act greedily with the value GP ([`Agent::act`]) and score a rollout ([`rollout()`],
//!    [`Metric`]).
//!
//! The paper's experiments are data ([`Experiment`], [`Benchmark`]): change a field to run a
//! variant. [`run`] performs one seeded run of a case. Every benchmark exists under two planners:
//! GP policy iteration as the paper has it, and fwpi's stable planner ([`Benchmark::stable`],
//! [`StablePlanner`]), which keeps GPRL's maths but holds the value GP's hyperparameters on a grid
//! of support states. With the true dynamics it solves mountain car and cart-pole in every run and
//! ends the wind farm at its optimum, where the paper's planner solves 80% and 26% and ends the wind
//! farm at a median of 1.0301 MW against an optimum of 1.0479 MW (docs/results.md).
//!
//! ## Example
//!
//! ```no_run
//! use fwpi::{Benchmark, Case, ModelKind, TargetType, run};
//!
//! let bench = Benchmark::mountain_car().stable().with_target_samples(5);
//! let case = Case { benchmark: bench, level: None };
//! let out = run("my-study", &case, TargetType::Learned(ModelKind::Fleet), 0)?;
//! println!("metric {:.1}, reached the goal: {:?}", out.record.metric, out.record.success);
//! println!("corr(target, A) in Δposition: {:.2}", out.record.correlation.unwrap()[0][0][1]);
//! # Ok::<(), fwpi::FwpiError>(())
//! ```

#![warn(missing_docs)]

mod act_lines;
mod agent;
mod bounded;
mod error;
mod experiment;
mod fleet_wide;
mod model;
mod names;
mod planner;
mod problem;
mod regression;
mod rollout;
mod row_length;
mod size;
pub mod study;
mod support;
mod write;

pub use act_lines::{MAX_REQUEST_BYTES, act_json_lines};
pub use agent::{
    AGENT_FORMAT_VERSION, Agent, Diagnostics, GoalInPlanning, LearnConfig, SavedAgent, Timings,
    learn, learn_from_data, learn_with_true_dynamics,
};
pub use bounded::{MAX_DATA_BYTES, MAX_LINE_BYTES};
pub use error::{FwpiError, Result, error_chain};
pub use experiment::{
    Benchmark, Case, Experiment, FleetSpec, LONG_LOG_SOURCES, ROW_TARGET_SAMPLES, RunOutput,
    StageSeconds, ValidExperiment, run, value_grid, yaw_row_optimum,
};
pub use fleet_wide::{Sources, learn_fleet, nearest_sources};
pub use model::{
    Approximation, DimModel, LONG_LOG_WARM_ROWS, ModelConfig, ModelKernel, ModelKind, SavedModel,
    SharedModel, SparseModel, StateLayout, TargetType, TrueDynamics, ValidModelConfig,
    fit_dimension, initial_noise_variance, transition_model,
};
pub use names::{BenchmarkName, ExperimentName};
pub use planner::{Planner, ROW_FIT_RESTARTS, StablePlanner, TransitionFits, WAKE_FIT_ITERATIONS};
pub use problem::{
    ActionDimSpec, ActionSearchSpec, ActionSpec, DerivationRule, DerivedSettings, DimBound,
    DimUnits, FleetTransitions, LimitSpec, MAX_DERIVED_GRID, MAX_DERIVED_GRID_SUPPORT,
    MAX_DERIVED_HOLD, MIN_GRID_POINTS, MemberData, ProblemSpec, Region, RewardTerm, StateDimSpec,
    TerminalRegion, TerminationSpec, Units, ValidProblem, member_name, needed_columns,
    simulate_fleet,
};
pub use regression::{
    FleetParams, IcmParams, PlainParams, RegressionParams, fit_regression, regression_at,
};
pub use rollout::{Metric, Rollout, Success, rollout};
pub use row_length::RowLength;
pub use size::MAX_RUN_BYTES;
pub use support::SupportSpec;
pub use write::{check_output, write_atomic};

pub use envs;
pub use fleet_coreg;
pub use gp_core;
pub use gprl;
