//! Problem specs: what the learner needs to know about a system, as data.
//!
//! A [`ProblemSpec`] describes a system by its state and action dimensions (names, boxes,
//! scaling), its planning grid, reward, terminal states and support states, and the learner's
//! settings; nothing in it is a simulator, so a fleet's own logged transitions
//! ([`FleetTransitions`], the CSV format of the `fwpi` command line) are all [`crate::learn`]
//! needs. The built-in benchmarks produce specs too ([`ProblemSpec::builtin`],
//! [`ProblemSpec::of`]), in the units of their real systems (gymnasium's for mountain car and
//! cart-pole), and learning from them is learning as the benchmark's runs do.
//!
//! ```
//! use fwpi::{BenchmarkName, Planner, ProblemSpec};
//!
//! let spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable)?;
//! let problem = spec.check()?;
//! // Data in gymnasium's units: the model sees velocity / 0.07.
//! assert_eq!(problem.units().state_to_model(&[-0.5, 0.07])?, vec![-0.5, 1.0]);
//! # Ok::<(), fwpi::FwpiError>(())
//! ```

mod builtin;
mod check;
mod data;
mod derive;
mod simulate;
mod spec;
mod units;

pub use check::{MAX_DERIVED_GRID, TerminalRegion, ValidProblem};
pub use data::{FleetTransitions, MemberData, needed_columns};
pub use derive::{DerivedSettings, MAX_DERIVED_GRID_SUPPORT, MAX_DERIVED_HOLD, MIN_GRID_POINTS};
pub use simulate::{member_name, simulate_fleet};
pub use spec::{
    ActionDimSpec, ActionSearchSpec, ActionSpec, DerivationRule, DimBound, LimitSpec, ProblemSpec,
    Region, RewardTerm, StateDimSpec, TerminationSpec,
};
pub use units::{DimUnits, Units};
