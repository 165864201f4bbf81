//! The names of the built-in benchmarks and experiments, as types: a typo is a parse error, not
//! an empty report section.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::FwpiError;
use crate::planner::Planner;
use crate::row_length::RowLength;

/// A benchmark: which system a run controls (its fleet kind, metric and labels).
///
/// Serialised (and parsed) as its kebab-case name: `mountain-car`, `cart-pole`, `wind-farm`,
/// `yaw-row-2` … `yaw-row-8`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BenchmarkName {
    /// Mountain car (continuous actions, the goal at x = 0.45).
    MountainCar,
    /// Cart-pole (keep the pole up and the cart near the centre).
    CartPole,
    /// A row of two wind turbines (yaw the upstream turbine for more row power).
    WindFarm,
    /// A row of N wind turbines along the wind with the first N − 1 yaws controlled
    /// (`envs::YawRow`; docs/experiments.md §17).
    YawRow(RowLength),
}

const YAW_ROW_NAMES: [&str; 7] = [
    "yaw-row-2",
    "yaw-row-3",
    "yaw-row-4",
    "yaw-row-5",
    "yaw-row-6",
    "yaw-row-7",
    "yaw-row-8",
];

impl BenchmarkName {
    /// Every benchmark, in report order: the paper's three, then the yaw rows by length.
    pub const ALL: [BenchmarkName; 10] = [
        BenchmarkName::MountainCar,
        BenchmarkName::CartPole,
        BenchmarkName::WindFarm,
        BenchmarkName::YawRow(RowLength::ALL[0]),
        BenchmarkName::YawRow(RowLength::ALL[1]),
        BenchmarkName::YawRow(RowLength::ALL[2]),
        BenchmarkName::YawRow(RowLength::ALL[3]),
        BenchmarkName::YawRow(RowLength::ALL[4]),
        BenchmarkName::YawRow(RowLength::ALL[5]),
        BenchmarkName::YawRow(RowLength::ALL[6]),
    ];

    /// The kebab-case name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            BenchmarkName::MountainCar => "mountain-car",
            BenchmarkName::CartPole => "cart-pole",
            BenchmarkName::WindFarm => "wind-farm",
            BenchmarkName::YawRow(n) => YAW_ROW_NAMES[n.turbines() - 2],
        }
    }

    /// The axis label of the benchmark's metric: what it measures, in the benchmark's state
    /// dimensions, and which way is better.
    pub fn metric_label(self) -> &'static str {
        match self {
            BenchmarkName::WindFarm => "final power (MW), higher is better",
            BenchmarkName::MountainCar => "Σ_t ‖(x, v/0.07) − goal‖², lower is better",
            BenchmarkName::CartPole => "Σ_t (x² + θ²), failed steps padded, lower is better",
            BenchmarkName::YawRow(_) => {
                "fraction of the optimal gain (P − P₀)/(P* − P₀), higher is better"
            }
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
            .ok_or_else(|| {
                FwpiError::unknown_name(
                    "benchmark",
                    s,
                    &[
                        "mountain-car",
                        "cart-pole",
                        "wind-farm",
                        "yaw-row-N (N = 2…8)",
                    ],
                )
            })
    }
}

impl Serialize for BenchmarkName {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for BenchmarkName {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// One of the paper's experiments (and fwpi's diagnostics), whatever the planner. Its
/// kebab-case name (`cart-pole-no-termination`) is what [`Display`](fmt::Display) writes and
/// `FromStr` reads.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantArray,
    strum::VariantNames,
)]
#[strum(
    serialize_all = "kebab-case",
    parse_err_ty = FwpiError,
    parse_err_fn = unknown_experiment
)]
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
    /// Rows of 2…6 turbines with N − 1 controlled yaws (not in the default study).
    WindFarmRows,
    /// Sources with long logs: success against the sources' sample count (not in the default
    /// study).
    LongLogs,
}

impl ExperimentName {
    /// Every experiment, in the study's order (the optional ones, outside the default study,
    /// last).
    pub const ALL: &'static [ExperimentName] = <ExperimentName as strum::VariantArray>::VARIANTS;

    /// The kebab-case name under the paper's planner (`mountain-car`).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The name of the experiment under `planner`: the stable planner's variant carries the
    /// suffix `-stable` (`mountain-car-stable`).
    pub fn under(self, planner: Planner) -> String {
        format!("{}{}", self.name(), planner.suffix())
    }

    /// The experiment and planner an experiment's name stands for (`icm-stable` → Icm under the
    /// stable planner); None for a name that is not a built-in experiment's.
    pub fn of(name: &str) -> Option<(ExperimentName, Planner)> {
        let (base, planner) = Planner::split_name(name);
        base.parse().ok().map(|e| (e, planner))
    }
}

fn unknown_experiment(name: &str) -> FwpiError {
    FwpiError::unknown_name(
        "experiment",
        name,
        <ExperimentName as strum::VariantNames>::VARIANTS,
    )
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
        for &e in ExperimentName::ALL {
            assert_eq!(e.name().parse::<ExperimentName>().unwrap(), e);
            for &p in Planner::ALL {
                assert_eq!(ExperimentName::of(&e.under(p)), Some((e, p)));
            }
        }
        assert!("mountain_car".parse::<BenchmarkName>().is_err());
        for bad in ["yaw-row-1", "yaw-row-9", "yaw-row-", "yaw-row-03"] {
            assert!(bad.parse::<BenchmarkName>().is_err(), "{bad}");
            assert!(serde_json::from_str::<BenchmarkName>(&format!("\"{bad}\"")).is_err());
        }
        for (k, r) in RowLength::ALL.into_iter().enumerate() {
            assert_eq!(RowLength::new(k + 2).unwrap(), r);
            assert_eq!(
                BenchmarkName::YawRow(r).name(),
                format!("yaw-row-{}", k + 2)
            );
        }
        assert!(RowLength::new(1).is_err() && RowLength::new(9).is_err());
        assert_eq!(ExperimentName::of("my-study"), None);
    }
}
