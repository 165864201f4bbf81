//! The paper's experiments as data (docs/experiments.md), and one run of them.
//!
//! A run: seeded generator → support points (centred LHS over the support bounds) → one batch
//! per member (member order, target first) → transition models (model initialisations) →
//! policy iteration → one rollout of the target's true environment from a seeded start state.
//! The random draws come in exactly that order from one `ChaCha8Rng::seed_from_u64(seed)`, so
//! the same seed gives every target type the same support points and batches.

mod benchmark;
mod check;
mod run;

pub use benchmark::{Benchmark, FleetSpec, yaw_row_optimum};
pub use check::ValidExperiment;
pub use run::{RunOutput, StageSeconds, run, value_grid};

use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};
use crate::model::{ModelKind, TargetType};
use crate::names::ExperimentName;
use crate::planner::Planner;
use crate::row_length::RowLength;
use crate::study::{RunSpec, config_hash};

/// One cell of an experiment: a benchmark, and the level it was built for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// The benchmark.
    pub benchmark: Benchmark,
    /// The experiment's level: source A's power in the sensitivity study, the target's sample
    /// count in the sample-efficiency study.
    pub level: Option<f64>,
}

/// An experiment: cases × target types × seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Name (`mountain-car`, `cart-pole`, `wind-farm`, `sensitivity`, `icm`, or a variant's).
    pub name: String,
    /// What it is for, in one line (for the report).
    pub description: String,
    /// The cases.
    pub cases: Vec<Case>,
    /// Target types compared.
    pub targets: Vec<TargetType>,
    /// Runs per case and target type (seeds first_seed..first_seed + runs − 1).
    pub runs: usize,
    /// The first seed (0 for the reported study; planner constants are chosen on other seeds).
    #[serde(default)]
    pub first_seed: u64,
}

const BASELINES: [TargetType; 3] = [
    TargetType::Learned(ModelKind::Joint),
    TargetType::Learned(ModelKind::Single),
    TargetType::Learned(ModelKind::Fleet),
];

/// The target row's transitions in the `wind-farm-rows` experiment: the most the project's goals
/// allow (≤ 100). With 50, the fleet target reached 0.90 and 0.79 of the optimal gain at five and
/// six turbines (seeds 100–111), with 100 0.93 and 0.88 (docs/results.md, "Rows of N turbines").
pub const ROW_TARGET_SAMPLES: usize = 100;

/// Transitions per source in the `long-logs` experiment: the paper's mountain-car count, then
/// three decades of longer logs.
pub const LONG_LOG_SOURCES: [usize; 4] = [100, 1_000, 10_000, 100_000];

impl Experiment {
    fn single_case(name: ExperimentName, description: &str, benchmark: Benchmark) -> Self {
        Self {
            name: name.name().into(),
            description: description.into(),
            cases: vec![Case {
                benchmark,
                level: None,
            }],
            targets: BASELINES.to_vec(),
            runs: 50,
            first_seed: 0,
        }
    }

    /// Mountain car, joint / single / fleet, 50 runs.
    pub fn mountain_car() -> Self {
        Self::single_case(
            ExperimentName::MountainCar,
            "fleet of 3 mountain cars (paper, Fig. 1a)",
            Benchmark::mountain_car(),
        )
    }

    /// Cart-pole with absorbing failure states, joint / single / fleet, 50 runs.
    pub fn cart_pole() -> Self {
        Self::single_case(
            ExperimentName::CartPole,
            "fleet of 3 cart-poles, failure states absorbing in planning (paper, Fig. 1b)",
            Benchmark::cart_pole(),
        )
    }

    /// Cart-pole as GPRL is published (no termination in planning), 50 runs.
    pub fn cart_pole_without_termination() -> Self {
        Self::single_case(
            ExperimentName::CartPoleNoTermination,
            "cart-pole without absorbing failure states (GPRL as published)",
            Benchmark::cart_pole_without_termination(),
        )
    }

    /// The wind farm, joint / single / fleet, 50 runs.
    pub fn wind_farm() -> Self {
        Self::single_case(
            ExperimentName::WindFarm,
            "fleet of 8 two-turbine rows (paper, Fig. 4)",
            Benchmark::wind_farm(),
        )
    }

    /// The sensitivity study: source A power (5 + i)·1e−4, i = 0..10 (supplement, Appendix B).
    pub fn sensitivity() -> Self {
        Self {
            name: ExperimentName::Sensitivity.name().into(),
            description: "mountain car with source A power 5e-4 … 15e-4 (supplement, Appendix B)"
                .into(),
            cases: (0..=10)
                .map(|i| {
                    // Division is correctly rounded: the levels print as 0.0005 … 0.0015.
                    let level = (5 + i) as f64 / 1e4;
                    Case {
                        benchmark: Benchmark::mountain_car_sensitivity(level),
                        level: Some(level),
                    }
                })
                .collect(),
            targets: BASELINES.to_vec(),
            runs: 50,
            first_seed: 0,
        }
    }

    /// Sparse fleet kernel against the full-rank ICM on mountain car and cart-pole (supplement,
    /// Appendix D).
    pub fn icm() -> Self {
        Self {
            name: ExperimentName::Icm.name().into(),
            description: "fleet (sparse) against full-rank ICM (supplement, Appendix D)".into(),
            cases: vec![
                Case {
                    benchmark: Benchmark::mountain_car(),
                    level: None,
                },
                Case {
                    benchmark: Benchmark::cart_pole(),
                    level: None,
                },
            ],
            targets: vec![
                TargetType::Learned(ModelKind::Fleet),
                TargetType::Learned(ModelKind::Icm),
            ],
            runs: 50,
            first_seed: 0,
        }
    }

    /// GPRL with the true dynamics (the oracle target type) on mountain car and cart-pole: a
    /// diagnostic that separates the value stage from the transition model.
    pub fn oracle() -> Self {
        Self {
            name: ExperimentName::Oracle.name().into(),
            description:
                "GPRL with the target's true dynamics as a zero-variance model (diagnostic)".into(),
            cases: vec![
                Case {
                    benchmark: Benchmark::mountain_car(),
                    level: None,
                },
                Case {
                    benchmark: Benchmark::cart_pole(),
                    level: None,
                },
                Case {
                    benchmark: Benchmark::wind_farm(),
                    level: None,
                },
            ],
            targets: vec![TargetType::Oracle],
            runs: 50,
            first_seed: 0,
        }
    }

    /// Mountain car and cart-pole with the target's sample count as the level (mountain car 3,
    /// 5, 10, 20, 40; cart-pole 2, 5, 10, 20, 50; the sources' counts as in the paper), every
    /// learning target type: how many target samples each needs.
    pub fn sample_efficiency() -> Self {
        let cases = |benchmark: fn() -> Benchmark, counts: [usize; 5]| {
            counts.into_iter().map(move |n| Case {
                benchmark: benchmark().with_target_samples(n),
                level: Some(n as f64),
            })
        };
        Self {
            name: ExperimentName::SampleEfficiency.name().into(),
            description: "success against the target's sample count (mountain car, cart-pole)"
                .into(),
            cases: cases(Benchmark::mountain_car, [3, 5, 10, 20, 40])
                .chain(cases(Benchmark::cart_pole, [2, 5, 10, 20, 50]))
                .collect(),
            targets: vec![
                TargetType::Learned(ModelKind::Joint),
                TargetType::Learned(ModelKind::Single),
                TargetType::Learned(ModelKind::Fleet),
                TargetType::Learned(ModelKind::Icm),
            ],
            runs: 50,
            first_seed: 0,
        }
    }

    /// Rows of 2 to 6 turbines with N − 1 controlled yaws (docs/experiments.md §17), one case
    /// per row length, the target with [`ROW_TARGET_SAMPLES`] transitions (the sources with 50
    /// each), joint / single / fleet / icm / oracle, 20 runs; its metric is the fraction of the
    /// target row's optimal gain. Run under the stable planner only
    /// (`wind-farm-rows-stable`) and outside the default study ([`Experiment::optional`]): its
    /// runs of 4–6 turbines take seconds to tens of seconds each.
    pub fn wind_farm_rows() -> Self {
        Self {
            name: ExperimentName::WindFarmRows.name().into(),
            description: "rows of 2 to 6 turbines, N − 1 controlled yaws, fraction of the \
                          optimal gain"
                .into(),
            cases: RowLength::ALL[..5]
                .iter()
                .map(|&n| Case {
                    benchmark: Benchmark::yaw_row(n).with_target_samples(ROW_TARGET_SAMPLES),
                    level: None,
                })
                .collect(),
            targets: vec![
                TargetType::Learned(ModelKind::Joint),
                TargetType::Learned(ModelKind::Single),
                TargetType::Learned(ModelKind::Fleet),
                TargetType::Learned(ModelKind::Icm),
                TargetType::Oracle,
            ],
            runs: 20,
            first_seed: 0,
        }
    }

    /// Sources with long logs (docs/experiments.md §18): mountain car and cart-pole with the
    /// target at 5 and 20 transitions and each source at 10², 10³, 10⁴ and 10⁵ (the level),
    /// single and fleet, 10 runs. Fits above [`crate::ModelConfig::SPARSE_ABOVE`] rows are
    /// sparse. Run under the stable planner only (`long-logs-stable`) and outside the default
    /// study: a fleet run at 10⁵ transitions per source fits for tens of minutes.
    pub fn long_logs() -> Self {
        let cases = |benchmark: fn() -> Benchmark| {
            [5, 20].into_iter().flat_map(move |target| {
                LONG_LOG_SOURCES.into_iter().map(move |source| Case {
                    benchmark: benchmark()
                        .with_target_samples(target)
                        .with_source_samples(source),
                    level: Some(source as f64),
                })
            })
        };
        Self {
            name: ExperimentName::LongLogs.name().into(),
            description: "sources with long logs: success against the sources' sample count \
                          (mountain car, cart-pole; target 5 and 20)"
                .into(),
            cases: cases(Benchmark::mountain_car)
                .chain(cases(Benchmark::cart_pole))
                .collect(),
            targets: vec![
                TargetType::Learned(ModelKind::Single),
                TargetType::Learned(ModelKind::Fleet),
            ],
            runs: 10,
            first_seed: 0,
        }
    }

    /// The same experiment under `planner`: under the stable planner its name gets the suffix
    /// `-stable` and every benchmark the stable planner's settings ([`Benchmark::stable`]).
    pub fn under(mut self, planner: Planner) -> Self {
        if planner == Planner::Stable && self.planner() != Planner::Stable {
            self.name.push_str(planner.suffix());
            self.description.push_str(", stable planner");
            for c in &mut self.cases {
                c.benchmark = c.benchmark.clone().stable();
            }
        }
        self
    }

    /// The planner of the experiment's benchmarks (of its first case).
    pub fn planner(&self) -> Planner {
        self.cases
            .first()
            .map_or(Planner::Paper, |c| c.benchmark.planner)
    }

    /// The experiments under the paper's planner, in order.
    pub fn paper_study() -> Vec<Self> {
        vec![
            Self::mountain_car(),
            Self::cart_pole(),
            Self::cart_pole_without_termination(),
            Self::wind_farm(),
            Self::sensitivity(),
            Self::icm(),
            Self::oracle(),
            Self::sample_efficiency(),
        ]
    }

    /// The experiments under the stable planner (`mountain-car-stable`, …), in order: every
    /// paper experiment but cart-pole without termination (GPRL as published, a paper-planner
    /// ablation).
    pub fn stable_study() -> Vec<Self> {
        Self::paper_study()
            .into_iter()
            .filter(|e| e.name != ExperimentName::CartPoleNoTermination.name())
            .map(|e| e.under(Planner::Stable))
            .collect()
    }

    /// Every experiment of the default study: the paper planner's, then the stable planner's.
    pub fn all() -> Vec<Self> {
        let mut all = Self::paper_study();
        all.extend(Self::stable_study());
        all
    }

    /// The built-in experiments outside the default study, run only when named
    /// (`cargo xtask reproduce --experiment wind-farm-rows`): `wind-farm-rows-stable` and
    /// `long-logs-stable`.
    pub fn optional() -> Vec<Self> {
        vec![
            Self::wind_farm_rows().under(Planner::Stable),
            Self::long_logs().under(Planner::Stable),
        ]
    }

    /// Every built-in experiment: the default study ([`Experiment::all`]), then the optional
    /// ones ([`Experiment::optional`]).
    pub fn catalogue() -> Vec<Self> {
        let mut all = Self::all();
        all.extend(Self::optional());
        all
    }

    /// A built-in experiment ([`Experiment::catalogue`]) by name.
    pub fn by_name(name: &str) -> Result<Self> {
        Self::catalogue()
            .into_iter()
            .find(|e| e.name == name)
            .ok_or_else(|| {
                let names: Vec<String> = Self::catalogue().into_iter().map(|e| e.name).collect();
                let names: Vec<&str> = names.iter().map(String::as_str).collect();
                FwpiError::unknown_name("experiment", name, &names)
            })
    }

    /// Every run of the experiment, in a fixed order (case, target, seed).
    pub fn run_specs(&self) -> Vec<RunSpec> {
        let mut specs = Vec::new();
        for (case_index, case) in self.cases.iter().enumerate() {
            let config = config_hash(case);
            for &target in &self.targets {
                for seed in self.first_seed..self.first_seed + self.runs as u64 {
                    specs.push(RunSpec {
                        experiment: self.name.clone(),
                        case: case_index,
                        benchmark: case.benchmark.name,
                        level: case.level,
                        target,
                        seed,
                        config: config.clone(),
                    });
                }
            }
        }
        specs
    }
}
