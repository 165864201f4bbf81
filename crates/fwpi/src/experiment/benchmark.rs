//! A benchmark: the fleet, the sample counts, the planner's settings, the episode and its metric.

use std::sync::OnceLock;

use envs::{Fleet, YawOptimum, YawRow, YawRowConfig};
use gprl::{Convergence, PolicyIterationConfig, SpectralRadius, SupportDesign};
use serde::{Deserialize, Serialize};

use crate::agent::LearnConfig;
use crate::error::{FwpiError, Result};
use crate::names::BenchmarkName;
use crate::planner::{Planner, StablePlanner};
use crate::problem::{ActionSearchSpec, DerivationRule};
use crate::rollout::{Metric, Success};
use crate::row_length::RowLength;
use crate::support::SupportSpec;

/// Which fleet a benchmark uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FleetSpec {
    /// Mountain cars of power 1.5e−3 (target), 1e−3, 1e−4.
    MountainCar,
    /// Mountain cars with source A of the given power (sensitivity study).
    MountainCarSensitivity {
        /// Source A's power.
        source_a_power: f64,
    },
    /// Cart-poles of pole mass 0.1 (target), 0.2, 0.5.
    CartPole,
    /// Rows of two turbines, downstream efficiency 1.0 (target), 0.9 ×3, 0.8 ×4.
    WindFarm,
    /// Eight rows of `turbines` turbines with the first N − 1 yaws controlled, every turbine
    /// but the first at efficiency 1.0 (target), 0.9 ×3, 0.8 ×4 ([`envs::yaw_row_fleet`]).
    YawRow {
        /// Turbines per row, 2…8.
        turbines: usize,
    },
}

impl FleetSpec {
    /// The fleet, with its default sample counts (an error for a yaw row of a length outside
    /// 2…8).
    pub fn build(&self) -> Result<Fleet> {
        Ok(match self {
            FleetSpec::MountainCar => envs::mountain_car_fleet(),
            FleetSpec::MountainCarSensitivity { source_a_power } => {
                envs::mountain_car_sensitivity_fleet(*source_a_power)
            }
            FleetSpec::CartPole => envs::cart_pole_fleet(),
            FleetSpec::WindFarm => envs::wind_farm_fleet(),
            FleetSpec::YawRow { turbines } => {
                envs::yaw_row_fleet(RowLength::new(*turbines)?.turbines())?
            }
        })
    }
}

/// The target row of the yaw-row family with `length` turbines (every efficiency 1) and its
/// optimum by serial refine ([`YawRow::optimum`]), computed once per length and process.
pub fn yaw_row_optimum(length: RowLength) -> &'static YawOptimum {
    static OPTIMA: [OnceLock<YawOptimum>; 7] = [const { OnceLock::new() }; 7];
    OPTIMA[length.turbines() - 2].get_or_init(|| {
        YawRow::new(YawRowConfig::new(length.turbines()))
            .expect("the target rows of 2 to 8 turbines are valid")
            .optimum()
    })
}

/// One benchmark with every constant of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Benchmark {
    /// Which benchmark it is (`mountain-car`, `cart-pole`, `wind-farm`).
    pub name: BenchmarkName,
    /// The fleet.
    pub fleet: FleetSpec,
    /// Samples per member (target first); None keeps the fleet's default.
    pub samples: Option<Vec<usize>>,
    /// Which planner the support and learning settings are.
    #[serde(default)]
    pub planner: Planner,
    /// The support states.
    pub support: SupportSpec,
    /// Model fitting and policy iteration.
    pub learn: LearnConfig,
    /// Episode length cap.
    pub max_steps: usize,
    /// The metric.
    pub metric: Metric,
    /// The success criterion.
    pub success: Success,
    /// Derive the stable planner's settings in every run from the run's own transitions by
    /// this rule ([`crate::DerivationRule`]), replacing `support` and the planner settings of
    /// `learn` (None: the settings as given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub derived: Option<DerivationRule>,
    /// A search of the action box from the greedy grid action, when acting and, if it says so,
    /// in planning (the problem spec's `action.search`, [`crate::ActionSearchSpec`]; None: the
    /// grid's actions only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_search: Option<ActionSearchSpec>,
}

fn pi_config(max_iterations: usize, tolerance: f64) -> PolicyIterationConfig {
    PolicyIterationConfig {
        gamma: 0.99,
        convergence: Convergence::MeanSquaredChange { tolerance },
        max_iterations,
        spectral_radius: SpectralRadius::Final,
        ..Default::default()
    }
}

impl Benchmark {
    /// The benchmark `name` as the paper runs it.
    pub fn paper(name: BenchmarkName) -> Self {
        match name {
            BenchmarkName::MountainCar => Self::mountain_car(),
            BenchmarkName::CartPole => Self::cart_pole(),
            BenchmarkName::WindFarm => Self::wind_farm(),
            BenchmarkName::YawRow(n) => Self::yaw_row(n),
        }
    }

    /// Mountain car (docs/experiments.md §3): 20/100/100 samples, 200 support points, 21 actions, at
    /// most 20 iterations with tolerance 1e−5, 200 steps, sum of squared distances to (0.45, 0).
    pub fn mountain_car() -> Self {
        Self {
            name: BenchmarkName::MountainCar,
            fleet: FleetSpec::MountainCar,
            samples: None,
            planner: Planner::Paper,
            support: SupportSpec::latin_hypercube(200),
            learn: LearnConfig {
                policy_iteration: pi_config(20, 1e-5),
                ..LearnConfig::default()
            },
            max_steps: 200,
            metric: Metric::SumSquaredDistance {
                dims: vec![0, 1],
                goal: vec![0.45, 0.0],
                horizon: 200,
                padding: 0.0,
            },
            success: Success::ReachedGoal,
            derived: None,
            action_search: None,
        }
    }

    /// The sensitivity study's mountain car with source A of power `source_a_power`.
    pub fn mountain_car_sensitivity(source_a_power: f64) -> Self {
        Self {
            fleet: FleetSpec::MountainCarSensitivity { source_a_power },
            ..Self::mountain_car()
        }
    }

    /// Cart-pole (docs/experiments.md §4.1): 5/50/50 samples, 300 support points over the paper's ranges,
    /// failure states absorbing at value 0 for planning, at most 10 iterations with tolerance
    /// 1e−10, 200 steps, Σ(x² + θ²) padded with 2.4² + 0.20944² per missing step.
    pub fn cart_pole() -> Self {
        let theta = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
        Self {
            name: BenchmarkName::CartPole,
            fleet: FleetSpec::CartPole,
            samples: None,
            planner: Planner::Paper,
            support: SupportSpec::latin_hypercube(300),
            learn: LearnConfig {
                policy_iteration: pi_config(10, 1e-10),
                ..LearnConfig::default()
            },
            max_steps: 200,
            metric: Metric::SumSquaredDistance {
                dims: vec![0, 2],
                goal: vec![0.0, 0.0],
                horizon: 200,
                padding: 2.4 * 2.4 + theta * theta,
            },
            success: Success::Survived,
            derived: None,
            action_search: None,
        }
    }

    /// Cart-pole as GPRL is published: no absorbing states in planning.
    pub fn cart_pole_without_termination() -> Self {
        let mut b = Self::cart_pole();
        b.learn.termination = false;
        b
    }

    /// Wind farm (docs/experiments.md §5): 8 rows × 50 samples, 300 support points, 9 yaw actions,
    /// 10 iterations, 50 steps from (0°, 0°), power in MW after the last step.
    pub fn wind_farm() -> Self {
        Self {
            name: BenchmarkName::WindFarm,
            fleet: FleetSpec::WindFarm,
            samples: None,
            planner: Planner::Paper,
            support: SupportSpec::latin_hypercube(300),
            learn: LearnConfig {
                policy_iteration: pi_config(10, 0.0),
                ..LearnConfig::default()
            },
            max_steps: 50,
            metric: Metric::FinalValue {
                dim: 2,
                scale: 0.01,
            },
            success: Success::None,
            derived: None,
            action_search: None,
        }
    }

    /// A row of `length` turbines with N − 1 controlled yaws (docs/experiments.md §17), set up as
    /// the wind farm (§5) is: 8 rows × 50 samples, 300 Latin-hypercube support points, the
    /// 3^(N−1) yaw-step actions, 10 iterations, 50 steps from zero yaw; the metric is the
    /// fraction of the target row's optimal gain the last state reaches,
    /// (P_T − P_zero)/(P_opt − P_zero), P_opt by serial refine ([`yaw_row_optimum`]).
    pub fn yaw_row(length: RowLength) -> Self {
        let optimum = yaw_row_optimum(length);
        let target = YawRow::new(YawRowConfig::new(length.turbines()))
            .expect("the target rows of 2 to 8 turbines are valid");
        Self {
            name: BenchmarkName::YawRow(length),
            fleet: FleetSpec::YawRow {
                turbines: length.turbines(),
            },
            samples: None,
            planner: Planner::Paper,
            support: SupportSpec::latin_hypercube(300),
            learn: LearnConfig {
                policy_iteration: pi_config(10, 0.0),
                ..LearnConfig::default()
            },
            max_steps: 50,
            metric: Metric::GainFraction {
                dim: length.controlled(),
                zero: target.zero_yaw_state()[length.controlled()],
                optimum: target.power_entry(optimum.power_w),
            },
            success: Success::None,
            derived: None,
            action_search: None,
        }
    }

    /// The same benchmark cut down so that a run takes a fraction of a second (4 target and 8
    /// source samples, 20 support points, 2 iterations, 30 L-BFGS iterations per fit, 12 steps):
    /// for smoke tests of the machinery, not for results.
    pub fn smoke_test(mut self) -> Self {
        let members = self.fleet.build().map_or(1, |f| f.len());
        self.samples = Some((0..members).map(|m| if m == 0 { 4 } else { 8 }).collect());
        self.support.design = match self.support.design {
            SupportDesign::Grid { points_per_dim } => SupportDesign::Grid {
                points_per_dim: points_per_dim.iter().map(|&n| n.min(4)).collect(),
            },
            _ => SupportDesign::LatinHypercube { points: 20 },
        };
        self.learn.policy_iteration.max_iterations = 2;
        self.learn.model.optimiser.max_iters = 30;
        self.max_steps = 12;
        if let Metric::SumSquaredDistance { horizon, .. } = &mut self.metric {
            *horizon = 12;
        }
        self
    }

    /// The same benchmark under fwpi's stable planner ([`StablePlanner`]: support design, held
    /// value-GP hyperparameters, convergence by an unchanged policy, held actions, goal states,
    /// the transition fits' iteration cap, restarts and output scaling, [`crate::TransitionFits`]);
    /// the fleet, the sample counts, the other model settings, the episode and the metric stay
    /// as they are.
    pub fn stable(mut self) -> Self {
        let plan = match self.fleet {
            FleetSpec::MountainCar | FleetSpec::MountainCarSensitivity { .. } => {
                StablePlanner::mountain_car()
            }
            FleetSpec::CartPole => StablePlanner::cart_pole(),
            FleetSpec::WindFarm => StablePlanner::wind_farm(),
            // A length outside 2…8 is refused when the benchmark is checked; its planner here
            // is the shortest row's.
            FleetSpec::YawRow { turbines } => {
                StablePlanner::yaw_row(RowLength::new(turbines).unwrap_or(RowLength::ALL[0]))
            }
        };
        self.planner = Planner::Stable;
        self.support = plan.support;
        self.learn.policy_iteration = plan.policy_iteration;
        self.learn.goal = plan.goal;
        (self.learn.lookahead, self.learn.continuation) = plan.lookahead;
        self.learn.model.optimiser.max_iters = plan.fits.max_iterations;
        self.learn.model.restarts = plan.fits.restarts;
        self.learn.model.standardise_outputs = plan.fits.standardise_outputs;
        self
    }

    /// The same benchmark under the stable planner with its planner settings derived in every
    /// run from the run's transitions by `rule` ([`crate::ValidProblem::with_derived_settings`]):
    /// the support design and box, the value GP's held length scales and noise, the action hold
    /// and goal states. The transition fits and the look-ahead stay the stable planner's.
    pub fn derived(self, rule: DerivationRule) -> Self {
        let mut b = self.stable();
        b.derived = Some(rule);
        b
    }

    /// The same benchmark with `target` samples for the target (member 0), the sources' counts
    /// unchanged.
    pub fn with_target_samples(mut self, target: usize) -> Self {
        let mut samples = self.sample_counts();
        if let Some(first) = samples.first_mut() {
            *first = target;
        }
        self.samples = Some(samples);
        self
    }

    /// The same benchmark with `source` samples for every source (members 1…), the target's
    /// count unchanged.
    pub fn with_source_samples(mut self, source: usize) -> Self {
        let mut samples = self.sample_counts();
        for s in samples.iter_mut().skip(1) {
            *s = source;
        }
        self.samples = Some(samples);
        self
    }

    /// The sample counts per member: the benchmark's, or its fleet's defaults.
    fn sample_counts(&self) -> Vec<usize> {
        self.samples
            .clone()
            .or_else(|| self.fleet.build().ok().map(|f| f.samples))
            .unwrap_or_default()
    }

    /// The fleet with this benchmark's sample counts.
    pub fn fleet(&self) -> Result<Fleet> {
        let mut fleet = self.fleet.build()?;
        if let Some(s) = &self.samples {
            if s.len() != fleet.len() {
                return Err(FwpiError::Invalid(format!(
                    "{} sample counts for a fleet of {} members",
                    s.len(),
                    fleet.len()
                )));
            }
            fleet.samples = s.clone();
        }
        Ok(fleet)
    }
}
