//! What a run is and what it leaves behind: [`RunSpec`] (which run), [`RunRecord`] (one line of
//! a runs file) and [`RunKey`], the identity under which a study stores, resumes and merges runs.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::Planner;
use crate::{Benchmark, BenchmarkName, Case, FleetSpec, TargetType};

/// Identifies one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Experiment name.
    pub experiment: String,
    /// Index of the case in the experiment.
    pub case: usize,
    /// Benchmark.
    pub benchmark: BenchmarkName,
    /// Sensitivity level.
    pub level: Option<f64>,
    /// Target type.
    pub target: TargetType,
    /// Seed.
    pub seed: u64,
    /// The case's configuration hash ([`config_hash`]).
    #[serde(default)]
    pub config: String,
}

impl RunSpec {
    /// The key that identifies the run across files.
    pub fn key(&self) -> RunKey {
        RunKey {
            experiment: self.experiment.clone(),
            case: self.case,
            benchmark: self.benchmark,
            level: self.level,
            target: self.target,
            seed: self.seed,
            config: self.config.clone(),
        }
    }
}

/// The identity of a run in a study: experiment, case (its index in the experiment), benchmark,
/// level, target type, seed and the hash of the case's whole configuration. A study stores each
/// key once; resuming skips the keys already recorded, and merging shards keeps the first record
/// of a key. With the configuration in the key a changed benchmark is never answered by a stale
/// record, and with the case in it two cases of one benchmark and level (other settings) are two
/// runs, not one run under a changed configuration.
///
/// It prints as `experiment#case|benchmark|level|target|seed|config`, the level in Rust's `{:e}`
/// form or `-` (`mountain-car#0|mountain-car|-|fleet|3|9f3c…`), which is how failures are listed
/// in `summary.json`.
#[derive(Debug, Clone)]
pub struct RunKey {
    /// Experiment name.
    pub experiment: String,
    /// Index of the case in the experiment.
    pub case: usize,
    /// Benchmark.
    pub benchmark: BenchmarkName,
    /// The case's level, if it has one.
    pub level: Option<f64>,
    /// Target type.
    pub target: TargetType,
    /// Seed.
    pub seed: u64,
    /// The case's configuration hash ([`config_hash`]).
    pub config: String,
}

impl RunKey {
    /// The run's identity without its configuration: two keys with the same identity and
    /// different configurations are one run computed under two settings.
    pub fn identity(&self) -> (String, usize, BenchmarkName, Option<u64>, TargetType, u64) {
        (
            self.experiment.clone(),
            self.case,
            self.benchmark,
            self.level.map(f64::to_bits),
            self.target,
            self.seed,
        )
    }

    // Levels compare by their bits: a key is an identity, not a quantity (and f64 is not Eq).
    fn parts(
        &self,
    ) -> (
        &str,
        usize,
        BenchmarkName,
        Option<u64>,
        TargetType,
        u64,
        &str,
    ) {
        (
            &self.experiment,
            self.case,
            self.benchmark,
            self.level.map(f64::to_bits),
            self.target,
            self.seed,
            &self.config,
        )
    }
}

impl PartialEq for RunKey {
    fn eq(&self, other: &Self) -> bool {
        self.parts() == other.parts()
    }
}

impl Eq for RunKey {}

impl std::hash::Hash for RunKey {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.parts().hash(state);
    }
}

impl PartialOrd for RunKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for RunKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.parts().cmp(&other.parts())
    }
}

/// As its printed form (a key of `summary.json`'s `failures`).
impl Serialize for RunKey {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl fmt::Display for RunKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}#{}|{}|", self.experiment, self.case, self.benchmark)?;
        match self.level {
            Some(l) => write!(f, "{l:e}")?,
            None => f.write_str("-")?,
        }
        write!(f, "|{}|{}|{}", self.target, self.seed, self.config)
    }
}

/// The record of one finished run (one line of `runs.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Experiment name.
    pub experiment: String,
    /// Index of the case in the experiment (0 in records written before it was recorded).
    #[serde(default)]
    pub case: usize,
    /// Benchmark.
    pub benchmark: BenchmarkName,
    /// The planner configuration.
    #[serde(default)]
    pub planner: Planner,
    /// Target type.
    pub target: TargetType,
    /// Seed.
    pub seed: u64,
    /// Sensitivity level (source A power).
    pub level: Option<f64>,
    /// The metric of the rollout.
    pub metric: f64,
    /// Whether the rollout succeeded (None where there is no criterion).
    pub success: Option<bool>,
    /// Steps of the rollout.
    pub steps: usize,
    /// Policy-iteration iterations.
    pub iterations: usize,
    /// Whether policy iteration converged.
    pub converged: bool,
    /// Whether an evaluation produced non-finite values.
    pub diverged: bool,
    /// Whether ρ(γP) ≥ 1 was seen.
    pub contraction_violated: bool,
    /// Whether a final support value is negative although every reward is ≥ 0.
    #[serde(default)]
    pub negative_values: bool,
    /// ρ(γP) at the last iteration.
    pub spectral_radius: Option<f64>,
    /// Largest ‖γP‖_∞ over the iterations.
    pub max_norm_bound: f64,
    /// Smallest final support value.
    pub min_support_value: f64,
    /// Largest final support value.
    #[serde(default)]
    pub max_support_value: f64,
    /// Wall time of the run.
    pub seconds: f64,
    /// Wall time of the transition-model fits.
    pub fit_seconds: f64,
    /// Wall time of policy iteration.
    pub policy_iteration_seconds: f64,
    /// Fleet and icm: corr(G) per output dimension.
    pub correlation: Option<Vec<Vec<Vec<f64>>>>,
    /// Mean predictive variance of the value GP over a 100 × 100 grid of the first two support
    /// dimensions (others at the centre of their bounds).
    pub value_mean_variance: f64,
    /// Jitter each transition model needed.
    pub model_jitter: Vec<f64>,
    /// Absorbing support points.
    pub absorbing_support_points: usize,
    /// Rollout start and final state.
    pub start_state: Vec<f64>,
    /// Final state of the rollout.
    pub final_state: Vec<f64>,
    /// The case's configuration hash ([`config_hash`]; empty in records written before it).
    #[serde(default)]
    pub config: String,
    /// What the run computed ([`computation_hash`]; empty in records written before it): runs
    /// of several experiments with the same computation, target type and seed are one run.
    #[serde(default)]
    pub computation: String,
    /// Where this record is a copy of the same run of another experiment, that experiment (the
    /// run was computed once; its timings are that run's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub computed_by: Option<String>,
}

impl RunRecord {
    /// The record of the same computation for another run of the study (`spec`, whose
    /// [`computation_hash`] equals this record's): its experiment, case, level and
    /// configuration, and the experiment that computed it.
    pub fn shared_with(&self, spec: &RunSpec) -> RunRecord {
        RunRecord {
            experiment: spec.experiment.clone(),
            case: spec.case,
            level: spec.level,
            config: spec.config.clone(),
            computed_by: Some(
                self.computed_by
                    .clone()
                    .unwrap_or_else(|| self.experiment.clone()),
            ),
            ..self.clone()
        }
    }

    /// The run's key, as [`RunSpec::key`] makes it.
    pub fn key(&self) -> RunKey {
        RunKey {
            experiment: self.experiment.clone(),
            case: self.case,
            benchmark: self.benchmark,
            level: self.level,
            target: self.target,
            seed: self.seed,
            config: self.config.clone(),
        }
    }
}

/// The version of the numbers fwpi computes: raised by every change that moves a run record
/// (timings aside), in the same commit that updates the golden records
/// (`crates/fwpi/tests/data/golden-records.jsonl`) and says in docs/results.md what moved.
///
/// It is part of every run's configuration hash ([`config_hash`]), so a results directory
/// written by older code is not resumed by newer code that computes other numbers: the newer
/// code sees records under another configuration and refuses to mix them.
pub const NUMERICS_VERSION: u32 = 5;

/// What a run of `benchmark` computes, as a hash under this code's [`NUMERICS_VERSION`]: the
/// benchmark with its sample counts written out (None means the fleet's defaults) and a
/// sensitivity fleet with the base fleet's members written as the base fleet, hashed as [`config_hash`] hashes a case but without the case's level, which
/// labels a run and does not enter it. Two runs with the same computation, target type and seed
/// give the same record (timings aside), so a study computes them once
/// (`sample-efficiency` at the paper's sample count is `mountain-car`, `icm`'s fleet runs are
/// `mountain-car`'s and `cart-pole`'s, …).
pub fn computation_hash(benchmark: &Benchmark) -> String {
    let mut canonical = benchmark.clone();
    // A fleet that does not build is hashed as written: its runs fail before computing.
    if canonical.samples.is_none()
        && let Ok(fleet) = canonical.fleet.build()
    {
        canonical.samples = Some(fleet.samples);
    }
    if let FleetSpec::MountainCarSensitivity { .. } = canonical.fleet {
        // The same members: the same parameters, as their exact (shortest round-trip) print.
        let members = |fleet: &FleetSpec| -> Option<Vec<String>> {
            let built = fleet.build().ok()?;
            Some(built.members.iter().map(|m| format!("{m:?}")).collect())
        };
        let (sensitivity, base) = (members(&canonical.fleet), members(&FleetSpec::MountainCar));
        if sensitivity.is_some() && sensitivity == base {
            canonical.fleet = FleetSpec::MountainCar;
        }
    }
    let json = serde_json::to_string(&canonical).expect("a benchmark serialises: plain data");
    fnv_hex(&format!("computation {NUMERICS_VERSION}\n{json}"))
}

/// 64-bit FNV-1a of `text`, as 16 hex digits.
fn fnv_hex(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The hash of a case's whole configuration (benchmark with its planner settings, and level)
/// under this code's [`NUMERICS_VERSION`]: 64-bit FNV-1a of `numerics N` and the case's JSON,
/// as 16 hex digits. The JSON of a case is the same on every machine (fields in declaration
/// order, floats printed shortest round-trip), so the hash is too.
pub fn config_hash(case: &Case) -> String {
    let json = serde_json::to_string(case).expect("a case serialises: plain data");
    fnv_hex(&format!("numerics {NUMERICS_VERSION}\n{json}"))
}
