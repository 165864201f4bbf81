//! The paper's experiments as data (docs/experiments.md), and one run of them.
//!
//! A run: seeded generator → support points (centred LHS over the support bounds) → one batch
//! per member (member order, target first) → transition models (model initialisations) →
//! policy iteration → one rollout of the target's true environment from a seeded start state.
//! The random draws come in exactly that order from one `ChaCha8Rng::seed_from_u64(seed)`, so
//! the same seed gives every target type the same support points and batches.

use std::time::Instant;

use envs::{Bounds, Env, Fleet};
use faer::Mat;
use gprl::{
    Convergence, PolicyIterationConfig, Problem, SpectralRadius, SupportDesign, SupportSet,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, LearnConfig, learn, learn_with_true_dynamics, reward_of};
use crate::error::{FwpiError, Result};
use crate::model::TargetType;
use crate::model::{StateLayout, TrueDynamics};
use crate::names::{BenchmarkName, ExperimentName};
use crate::planner::{Planner, StablePlanner};
use crate::rollout::{Metric, Success, rollout};
use crate::study::{RunRecord, RunSpec};

/// Which fleet a benchmark uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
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
}

impl FleetSpec {
    /// The fleet, with its default sample counts.
    pub fn build(&self) -> Fleet {
        match self {
            FleetSpec::MountainCar => envs::mountain_car_fleet(),
            FleetSpec::MountainCarSensitivity { source_a_power } => {
                envs::mountain_car_sensitivity_fleet(*source_a_power)
            }
            FleetSpec::CartPole => envs::cart_pole_fleet(),
            FleetSpec::WindFarm => envs::wind_farm_fleet(),
        }
    }
}

/// Where a benchmark's support states lie: a design in a box (None: the environment's support
/// bounds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SupportSpec {
    /// How the states are placed.
    pub design: SupportDesign,
    /// The box (None: [`Env::support_bounds`]).
    #[serde(default)]
    pub bounds: Option<Bounds>,
}

impl SupportSpec {
    /// The paper's design: a centred Latin hypercube of `points` states in the env's box.
    pub fn latin_hypercube(points: usize) -> Self {
        Self {
            design: SupportDesign::LatinHypercube { points },
            bounds: None,
        }
    }

    /// The box for `env`.
    pub fn bounds_for(&self, env: &dyn Env) -> Bounds {
        self.bounds.clone().unwrap_or_else(|| env.support_bounds())
    }

    /// The support states for `env` (drawing from `rng` for the Latin hypercubes).
    pub fn build<R: rand::Rng + ?Sized>(&self, env: &dyn Env, rng: &mut R) -> Result<SupportSet> {
        Ok(SupportSet::from_design(
            &self.design,
            &self.bounds_for(env),
            rng,
        )?)
    }
}

/// One benchmark with every constant of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// The axis label of the benchmark's metric: what it measures, in the benchmark's state
    /// dimensions, and which way is better.
    pub fn metric_label(&self) -> &'static str {
        match self.name {
            BenchmarkName::WindFarm => "final power (MW), higher is better",
            BenchmarkName::MountainCar => "Σ_t ‖(x, v/0.07) − goal‖², lower is better",
            BenchmarkName::CartPole => "Σ_t (x² + θ²), failed steps padded, lower is better",
        }
    }

    /// The benchmark `name` as the paper runs it.
    pub fn paper(name: BenchmarkName) -> Self {
        match name {
            BenchmarkName::MountainCar => Self::mountain_car(),
            BenchmarkName::CartPole => Self::cart_pole(),
            BenchmarkName::WindFarm => Self::wind_farm(),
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
        }
    }

    /// The same benchmark cut down so that a run takes a fraction of a second (4 target and 8
    /// source samples, 20 support points, 2 iterations, 30 L-BFGS iterations per fit, 12 steps):
    /// for smoke tests of the machinery, not for results.
    pub fn smoke_test(mut self) -> Self {
        let members = self.fleet.build().len();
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
    /// value-GP hyperparameters, convergence by an unchanged policy, held actions, goal states);
    /// the fleet, the sample counts, the model fits, the episode and the metric stay as they are.
    pub fn stable(mut self) -> Self {
        let plan = match self.fleet {
            FleetSpec::MountainCar | FleetSpec::MountainCarSensitivity { .. } => {
                StablePlanner::mountain_car()
            }
            FleetSpec::CartPole => StablePlanner::cart_pole(),
            FleetSpec::WindFarm => StablePlanner::wind_farm(),
        };
        self.planner = Planner::Stable;
        self.support = plan.support;
        self.learn.policy_iteration = plan.policy_iteration;
        self.learn.goal = plan.goal;
        self
    }

    /// The same benchmark with `target` samples for the target (member 0), the sources' counts
    /// unchanged.
    pub fn with_target_samples(mut self, target: usize) -> Self {
        let mut samples = self
            .samples
            .clone()
            .unwrap_or_else(|| self.fleet.build().samples);
        if let Some(first) = samples.first_mut() {
            *first = target;
        }
        self.samples = Some(samples);
        self
    }

    /// The fleet with this benchmark's sample counts.
    pub fn fleet(&self) -> Result<Fleet> {
        let mut fleet = self.fleet.build();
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

/// One cell of an experiment: a benchmark, and the level it was built for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// The benchmark.
    pub benchmark: Benchmark,
    /// The experiment's level: source A's power in the sensitivity study, the target's sample
    /// count in the sample-efficiency study.
    pub level: Option<f64>,
}

/// An experiment: cases × target types × seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

const BASELINES: [TargetType; 3] = [TargetType::Joint, TargetType::Single, TargetType::Fleet];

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
            targets: vec![TargetType::Fleet, TargetType::Icm],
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
                TargetType::Joint,
                TargetType::Single,
                TargetType::Fleet,
                TargetType::Icm,
            ],
            runs: 50,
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

    /// An experiment of [`Experiment::all`] by name.
    pub fn by_name(name: &str) -> Result<Self> {
        Self::all()
            .into_iter()
            .find(|e| e.name == name)
            .ok_or_else(|| {
                let names: Vec<String> = Self::all().into_iter().map(|e| e.name).collect();
                FwpiError::Invalid(format!(
                    "unknown experiment {name:?} (one of {})",
                    names.join(", ")
                ))
            })
    }

    /// Every run of the experiment, in a fixed order (case, target, seed).
    pub fn run_specs(&self) -> Vec<RunSpec> {
        let mut specs = Vec::new();
        for (case_index, case) in self.cases.iter().enumerate() {
            for &target in &self.targets {
                for seed in self.first_seed..self.first_seed + self.runs as u64 {
                    specs.push(RunSpec {
                        experiment: self.name.clone(),
                        case: case_index,
                        benchmark: case.benchmark.name,
                        level: case.level,
                        target,
                        seed,
                    });
                }
            }
        }
        specs
    }
}

/// A 100 × 100 grid over the first two dimensions of `bounds` (others at their centre).
pub fn value_grid(bounds: &[(f64, f64)], n: usize) -> Mat<f64> {
    let dims = bounds.len();
    Mat::from_fn(n * n, dims, |r, d| {
        let (lo, hi) = bounds[d];
        let t = |k: usize| lo + (hi - lo) * k as f64 / (n - 1) as f64;
        match d {
            0 => t(r % n),
            1 => t(r / n),
            _ => 0.5 * (lo + hi),
        }
    })
}

/// The result of one run: the record and the agent (for figures of the value function).
pub struct RunOutput {
    /// The record.
    pub record: RunRecord,
    /// The learned agent.
    pub agent: Agent,
    /// Where the run's time went.
    pub stages: StageSeconds,
}

/// Wall time of each stage of a run, in seconds ([`run`] fills it; the learner's share comes
/// from [`crate::Timings`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    /// Drawing the support set and the fleet's transition batches.
    pub sample: f64,
    /// Fitting the transition GPs.
    pub transition_fit: f64,
    /// The transition table: every support state and action through the model.
    pub transition_table: f64,
    /// Policy improvement (all iterations).
    pub improvement: f64,
    /// Policy evaluation (all iterations).
    pub evaluation: f64,
    /// Value-GP fits (all iterations, the first included).
    pub value_fit: f64,
    /// The rollout of the learned policy.
    pub rollout: f64,
    /// The value GP's mean variance on a 100 × 100 grid (a reported diagnostic).
    pub value_grid: f64,
    /// The whole run.
    pub total: f64,
}

/// An [`Experiment`] whose every setting was checked ([`Experiment::check`]) before any run.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidExperiment(Experiment);

impl ValidExperiment {
    /// The experiment.
    pub fn experiment(&self) -> &Experiment {
        &self.0
    }

    /// The experiment, to change it (and check it again).
    pub fn into_inner(self) -> Experiment {
        self.0
    }
}

impl std::ops::Deref for ValidExperiment {
    type Target = Experiment;

    fn deref(&self) -> &Experiment {
        &self.0
    }
}

impl Experiment {
    /// Checks every setting once, before any run, so that a study with a bad configuration stops
    /// before it starts instead of failing run by run: a name that is a plain directory name
    /// (letters, digits, `-`, `_`, `.`, not starting with `.`), at least one case, target type
    /// and run, no target type twice; per case, the sample counts against the fleet, the support
    /// design, the metric against the state, an episode cap ≥ 1, a look-ahead of 1 to 3, the
    /// transition fits, and policy iteration with its value GP against the target's actions,
    /// reward and a support set drawn as a run would draw it.
    pub fn check(&self) -> Result<ValidExperiment> {
        let invalid =
            |what: String| FwpiError::Invalid(format!("experiment {:?}: {what}", self.name));
        let plain = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
        if self.name.is_empty() || self.name.starts_with('.') || !self.name.chars().all(plain) {
            return Err(invalid(
                "the name must be a plain directory name (letters, digits, '-', '_', '.', not starting with '.')".into(),
            ));
        }
        if self.cases.is_empty() || self.targets.is_empty() || self.runs == 0 {
            return Err(invalid(
                "it needs at least one case, one target type and one run".into(),
            ));
        }
        for (k, t) in self.targets.iter().enumerate() {
            if self.targets[..k].contains(t) {
                return Err(invalid(format!("target type {t} listed twice")));
            }
        }
        for (k, case) in self.cases.iter().enumerate() {
            case.check()
                .map_err(|e| invalid(format!("case {k} ({}): {e}", case.benchmark.name)))?;
        }
        Ok(ValidExperiment(self.clone()))
    }
}

impl Case {
    fn check(&self) -> Result<()> {
        let b = &self.benchmark;
        let fleet = b.fleet()?;
        let env = fleet.target();
        b.metric.check(env.state_dim())?;
        if b.max_steps == 0 {
            return Err(FwpiError::Invalid("the episode cap must be ≥ 1".into()));
        }
        if !(1..=3).contains(&b.learn.lookahead) {
            return Err(FwpiError::Invalid(format!(
                "look-ahead {} (1 to 3)",
                b.learn.lookahead
            )));
        }
        b.learn.model.check(&StateLayout::of(env))?;
        // The support set as a run draws it (its first draws), so that the value GP's settings
        // are checked against the states they will see.
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let support = b.support.build(env, &mut rng)?;
        let model = TrueDynamics(fleet.members[0].clone());
        let actions = env.actions();
        let reward = reward_of(env)?;
        let problem = Problem {
            model: &model,
            support: &support,
            actions: &actions,
            reward: &reward,
            absorbing: None,
        };
        b.learn.policy_iteration.check(&problem)?;
        Ok(())
    }
}

/// Runs one case for `target` with `seed`.
pub fn run(experiment: &str, case: &Case, target: TargetType, seed: u64) -> Result<RunOutput> {
    let start = Instant::now();
    let b = &case.benchmark;
    let fleet = b.fleet()?;
    let env = fleet.target();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let support = b.support.build(env, &mut rng)?;
    let batches = fleet.sample(&mut rng)?;
    let sample_seconds = start.elapsed().as_secs_f64();
    let agent = if target == TargetType::Oracle {
        learn_with_true_dynamics(fleet.members[0].clone(), &support, &b.learn, &mut rng)?
    } else {
        learn(env, &batches, 0, target, &support, &b.learn, &mut rng)?
    };
    let start_state = env.reset(&mut rng);
    let rollout_clock = Instant::now();
    let episode = rollout(&agent, env, start_state.clone(), b.max_steps)?;
    let rollout_seconds = rollout_clock.elapsed().as_secs_f64();
    let grid_clock = Instant::now();
    let grid = value_grid(&b.support.bounds_for(env), 100);
    let value_gp = agent.policy.value_gp()?;
    let pred = value_gp.predict(grid.as_ref())?;
    let value_mean_variance = pred.variance.iter().sum::<f64>() / pred.variance.len() as f64;
    let value_grid_seconds = grid_clock.elapsed().as_secs_f64();
    let d = &agent.diagnostics;
    let record = RunRecord {
        experiment: experiment.to_string(),
        benchmark: b.name,
        planner: b.planner,
        target,
        seed,
        level: case.level,
        metric: b.metric.score(&episode),
        success: b.success.of(&episode, b.max_steps),
        steps: episode.steps(),
        iterations: d.iterations,
        converged: d.converged,
        diverged: d.diverged,
        contraction_violated: d.contraction_violated,
        negative_values: d.negative_values,
        spectral_radius: d.records.last().and_then(|r| r.spectral_radius),
        max_norm_bound: d.records.iter().map(|r| r.norm_bound).fold(0.0, f64::max),
        min_support_value: d
            .support_values
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min),
        max_support_value: d
            .support_values
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max),
        seconds: start.elapsed().as_secs_f64(),
        fit_seconds: agent.timings.fit_seconds,
        policy_iteration_seconds: agent.timings.policy_iteration_seconds,
        correlation: agent.correlations(),
        value_mean_variance,
        model_jitter: d.model_jitter.clone(),
        absorbing_support_points: d.absorbing_support_points,
        start_state,
        final_state: episode.states.last().expect("non-empty").clone(),
    };
    let t = agent.timings;
    let stages = StageSeconds {
        sample: sample_seconds,
        transition_fit: t.fit_seconds,
        transition_table: t.table_seconds,
        improvement: t.improvement_seconds,
        evaluation: t.evaluation_seconds,
        value_fit: t.value_fit_seconds,
        rollout: rollout_seconds,
        value_grid: value_grid_seconds,
        total: record.seconds,
    };
    Ok(RunOutput {
        record,
        agent,
        stages,
    })
}
