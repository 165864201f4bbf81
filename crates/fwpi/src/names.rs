//! The names of the built-in benchmarks and experiments, as types: a typo is a parse error, not
//! an empty report section.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::FwpiError;
use crate::planner::Planner;

/// A benchmark: which system a run controls (its fleet kind, metric and labels).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BenchmarkName {
    /// Mountain car (continuous actions, the goal at x = 0.45).
    MountainCar,
    /// Cart-pole (keep the pole up and the cart near the centre).
    CartPole,
    /// A row of two wind turbines (yaw the upstream turbine for more row power).
    WindFarm,
}

impl BenchmarkName {
    /// Every benchmark, in report order.
    pub const ALL: [BenchmarkName; 3] = [
        BenchmarkName::MountainCar,
        BenchmarkName::CartPole,
        BenchmarkName::WindFarm,
    ];

    /// The kebab-case name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            BenchmarkName::MountainCar => "mountain-car",
            BenchmarkName::CartPole => "cart-pole",
            BenchmarkName::WindFarm => "wind-farm",
        }
    }

    /// The axis label of the benchmark's metric: what it measures, in the benchmark's state
    /// dimensions, and which way is better.
    pub fn metric_label(self) -> &'static str {
        match self {
            BenchmarkName::WindFarm => "final power (MW), higher is better",
            BenchmarkName::MountainCar => "Σ_t ‖(x, v/0.07) − goal‖², lower is better",
            BenchmarkName::CartPole => "Σ_t (x² + θ²), failed steps padded, lower is better",
        }
    }
}

impl fmt::Display for BenchmarkName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BenchmarkName {
    type Err = FwpiError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| unknown("benchmark", s, Self::ALL.map(Self::name).as_slice()))
    }
}

/// One of the paper's experiments (and fwpi's diagnostics), whatever the planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ExperimentName {
    /// Mountain car, joint / single / fleet.
    MountainCar,
    /// Cart-pole with absorbing failure states in planning.
    CartPole,
    /// Cart-pole as GPRL is published (no termination in planning).
    CartPoleNoTermination,
    /// The wind farm.
    WindFarm,
    /// Mountain car against source A's power.
    Sensitivity,
    /// The sparse fleet kernel against the full-rank ICM.
    Icm,
    /// GP policy iteration with the true dynamics.
    Oracle,
    /// Success against the target's sample count.
    SampleEfficiency,
}

impl ExperimentName {
    /// Every experiment, in the study's order.
    pub const ALL: [ExperimentName; 8] = [
        ExperimentName::MountainCar,
        ExperimentName::CartPole,
        ExperimentName::CartPoleNoTermination,
        ExperimentName::WindFarm,
        ExperimentName::Sensitivity,
        ExperimentName::Icm,
        ExperimentName::Oracle,
        ExperimentName::SampleEfficiency,
    ];

    /// The kebab-case name under the paper's planner (`mountain-car`).
    pub fn name(self) -> &'static str {
        match self {
            ExperimentName::MountainCar => "mountain-car",
            ExperimentName::CartPole => "cart-pole",
            ExperimentName::CartPoleNoTermination => "cart-pole-no-termination",
            ExperimentName::WindFarm => "wind-farm",
            ExperimentName::Sensitivity => "sensitivity",
            ExperimentName::Icm => "icm",
            ExperimentName::Oracle => "oracle",
            ExperimentName::SampleEfficiency => "sample-efficiency",
        }
    }

    /// The name of the experiment under `planner`: the stable planner's variant carries the
    /// suffix `-stable` (`mountain-car-stable`).
    pub fn under(self, planner: Planner) -> String {
        format!("{}{}", self.name(), planner.suffix())
    }

    /// The experiment and planner an experiment's name stands for (`icm-stable` → Icm under the
    /// stable planner); None for a name that is not a built-in experiment's.
    pub fn of(name: &str) -> Option<(ExperimentName, Planner)> {
        let (base, planner) = match name.strip_suffix(Planner::Stable.suffix()) {
            Some(base) => (base, Planner::Stable),
            None => (name, Planner::Paper),
        };
        base.parse().ok().map(|e| (e, planner))
    }
}

impl fmt::Display for ExperimentName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ExperimentName {
    type Err = FwpiError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| unknown("experiment", s, Self::ALL.map(Self::name).as_slice()))
    }
}

fn unknown(what: &str, name: &str, names: &[&str]) -> FwpiError {
    FwpiError::Invalid(format!(
        "unknown {what} {name:?} (one of {})",
        names.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for b in BenchmarkName::ALL {
            assert_eq!(b.name().parse::<BenchmarkName>().unwrap(), b);
            assert_eq!(serde_json::to_string(&b).unwrap(), format!("\"{b}\""));
        }
        for e in ExperimentName::ALL {
            assert_eq!(e.name().parse::<ExperimentName>().unwrap(), e);
            for p in Planner::ALL {
                assert_eq!(ExperimentName::of(&e.under(p)), Some((e, p)));
            }
        }
        assert!("mountain_car".parse::<BenchmarkName>().is_err());
        assert_eq!(ExperimentName::of("my-study"), None);
    }
}
