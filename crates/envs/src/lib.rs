//! # envs: the benchmark fleets of fwpi
//!
//! The three systems of "Fleet Control using Coregionalized Gaussian Process Policy
//! Iteration", and rows of N turbines generalising its wind farm, each as a fleet whose members
//! differ in one physical parameter:
//!
//! | fleet | environment | member parameter | members (target first) | samples |
//! |---|---|---|---|---|
//! | `mountain-car` | [`MountainCar`] (gym's continuous mountain car, observation `(x, v/0.07)`) | engine power | 1.5e−3, 1e−3, 1e−4 | 20, 100, 100 |
//! | `cart-pole` | [`CartPole`] (gym's cart-pole, explicit Euler) | pole mass | 0.1, 0.2, 0.5 | 5, 50, 50 |
//! | `wind-farm` | [`TurbineRow`] (two NREL 5-MW turbines, Gaussian wake, [`WakeRow`]) | downstream generator efficiency | 1.0, 0.9 ×3, 0.8 ×4 | 50 each |
//! | `yaw-row-N` | [`YawRow`] (N = 2…8 turbines, the first N − 1 yaws controlled) | efficiency of every turbine but the first | 1.0, 0.9 ×3, 0.8 ×4 | 50 each |
//!
//! Everything a learner needs to know about an environment is on the [`Env`] trait: the state
//! dimensions and, per dimension, whether it is a transition-model input and whether the model
//! predicts its change or its next value ([`StateDim`]); the sampling and support bounds; the
//! discrete action grid; the true `step`; rollout start and termination, and what termination
//! means for planning ([`Termination`]); the reward ([`RewardSpec`]). No GP code lives here.
//!
//! ## Tutorial
//!
//! Sample the paper's transition batches, fit something to them elsewhere, and roll out on the
//! target's true dynamics:
//!
//! ```
//! use envs::{Env, mountain_car_fleet};
//! use rand::SeedableRng;
//! use rand_chacha::ChaCha8Rng;
//!
//! let fleet = mountain_car_fleet();
//! let mut rng = ChaCha8Rng::seed_from_u64(7);
//!
//! // One batch per member, member 0 (the target) first: 20, 100 and 100 transitions.
//! let batches = fleet.sample(&mut rng)?;
//! assert_eq!(batches.iter().map(Vec::len).collect::<Vec<_>>(), [20, 100, 100]);
//! let t = &batches[0][0];
//! assert_eq!(fleet.target().step(&t.state, &t.action)?, t.next_state);
//!
//! // A rollout with a bang-bang policy that pushes in the direction of motion.
//! let car = fleet.target();
//! let mut state = car.reset(&mut rng);
//! let mut steps = 0;
//! while !car.is_terminal(&state) && steps < car.max_steps() {
//!     let push = if state[1] < 0.0 { -1.0 } else { 1.0 };
//!     state = car.step(&state, &[push])?;
//!     steps += 1;
//! }
//! assert!(car.is_terminal(&state), "this policy reaches the goal in {steps} steps");
//!
//! // The turbine row: state (yaw_up/45, yaw_down/45, power/10 kW), actions in degrees.
//! let row = envs::TurbineRow::new(1.0)?;
//! let start = row.reset(&mut rng);
//! assert!((start[2] - 102.73711775273052).abs() < 1e-9); // 1.027 MW, both yaws 0
//! let next = row.step(&start, &[1.0, 0.0])?;            // upstream yaw to 1°
//! assert_eq!(next[0], 1.0 / 45.0);
//!
//! // The reference powers (W): current practice (both yaws 0) and the best integer yaws.
//! assert_eq!(row.current_practice_power_w(), start[2] * 1e4);
//! let best = row.integer_yaw_optimum();
//! assert_eq!((best.yaw_up_deg.abs(), best.yaw_down_deg), (29.0, 0.0));
//! assert!((best.power_w - 1_047_887.978).abs() < 1e-3);
//!
//! // A row of four turbines, three yaws controlled, and its optimum by serial refine.
//! let four = envs::YawRow::new(envs::YawRowConfig::new(4))?;
//! let optimum = four.optimum();
//! assert_eq!(optimum.yaws_deg.len(), 3);
//! assert!(optimum.gain_w() > 0.2 * four.zero_yaw_power_w()); // +22% over zero yaw
//! # Ok::<(), envs::EnvError>(())
//! ```
//!
//! ## Conventions
//! - States and actions are `&[f64]`; every `step` checks dimensions and finiteness and
//!   returns an [`EnvError`] instead of panicking.
//! - Random draws come from the generator the caller passes (`&mut dyn rand::Rng`); the order
//!   of draws is documented on [`sample_batch`], [`Env::sample_state`] and each `reset`.
//! - The dynamics are deterministic: the same state and action give the same bits.
//! - [`step_json_lines`] exposes `step` as a JSON-lines filter, to hold the dynamics
//!   against other simulators.

#![warn(missing_docs)]

mod cart_pole;
mod env;
mod error;
mod fleet;
mod json_lines;
mod mountain_car;
mod turbine_row;
mod wake;
mod yaw_optimum;
mod yaw_row;

pub use cart_pole::CartPole;
pub use env::{Bounds, Env, RewardSpec, StateDim, Termination, uniform};
pub use error::{EnvError, Result};
pub use fleet::{
    Fleet, Transition, YAW_ROW_DOWNSTREAM_EFFICIENCIES, cart_pole_fleet, fleet_by_name,
    mountain_car_fleet, mountain_car_sensitivity_fleet, sample_batch, wind_farm_fleet,
    yaw_row_fleet,
};
pub use json_lines::{StepRequest, StepResponse, read_line_bounded, step_json_lines};
pub use mountain_car::MountainCar;
pub use turbine_row::{TurbineRow, TurbineRowConfig, YawSetting};
pub use wake::{
    NREL_5MW_CSV, PowerCurve, PowerCurveTable, Turbine, TurbineOutput, WakeGeometry, WakeParams,
    WakeRow, WakeRowSpec,
};
pub use yaw_optimum::{MAX_EXHAUSTIVE_POINTS, SerialRefine, YawOptimum};
pub use yaw_row::{YawRow, YawRowConfig};
