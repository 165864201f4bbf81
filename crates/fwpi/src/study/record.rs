//! What a run is and what it leaves behind: [`RunSpec`] (which run), [`RunRecord`] (one line of
//! a runs file) and [`RunKey`], the identity under which a study stores, resumes and merges runs.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::Planner;
use crate::{BenchmarkName, Case, TargetType};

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
            benchmark: self.benchmark,
            level: self.level,
            target: self.target,
            seed: self.seed,
            config: self.config.clone(),
        }
    }
}

/// The identity of a run in a study: experiment, benchmark, level, target type, seed and the hash
/// of the case's whole configuration. A study stores each key once; resuming skips the keys
/// already recorded, and merging shards keeps the first record of a key. With the configuration
/// in the key a changed benchmark is never answered by a stale record, and two cases of one
/// benchmark with different settings are two runs, not duplicates.
///
/// It prints as `experiment|benchmark|level|target|seed|config`, the level in Rust's `{:e}` form
/// or `-` (`mountain-car|mountain-car|-|fleet|3|9f3c…`), which is how failures are listed in
/// `summary.json`.
#[derive(Debug, Clone)]
pub struct RunKey {
    /// Experiment name.
    pub experiment: String,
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
    pub fn identity(&self) -> (String, BenchmarkName, Option<u64>, TargetType, u64) {
        (
            self.experiment.clone(),
            self.benchmark,
            self.level.map(f64::to_bits),
            self.target,
            self.seed,
        )
    }

    // Levels compare by their bits: a key is an identity, not a quantity (and f64 is not Eq).
    fn parts(&self) -> (&str, BenchmarkName, Option<u64>, TargetType, u64, &str) {
        (
            &self.experiment,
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
        write!(f, "{}|{}|", self.experiment, self.benchmark)?;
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
}

impl RunRecord {
    /// The run's key, as [`RunSpec::key`] makes it.
    pub fn key(&self) -> RunKey {
        RunKey {
            experiment: self.experiment.clone(),
            benchmark: self.benchmark,
            level: self.level,
            target: self.target,
            seed: self.seed,
            config: self.config.clone(),
        }
    }
}

/// The hash of a case's whole configuration (benchmark with its planner settings, and level):
/// 64-bit FNV-1a of its JSON, as 16 hex digits. The JSON of a case is the same on every machine
/// (fields in declaration order, floats printed shortest round-trip), so the hash is too.
pub fn config_hash(case: &Case) -> String {
    let json = serde_json::to_string(case).expect("a case serialises: plain data");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in json.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}
