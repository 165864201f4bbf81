//! Runs grouped by experiment, case and target type, with their statistics (`summary.json`).

use std::collections::{BTreeSet, HashMap};

use serde::Serialize;
use serde_json::{Map, Value, json};

use super::labels::level_label;
use super::record::RunRecord;
use super::stats::{mean, mean_correlation, quartiles, rate};
use super::store::Study;
use crate::TargetType;
use crate::model::ModelKind;
use crate::{Benchmark, BenchmarkName, Experiment};

/// Target types in the order of every table and figure.
pub const TARGET_ORDER: [TargetType; 5] = [
    TargetType::Learned(ModelKind::Joint),
    TargetType::Learned(ModelKind::Single),
    TargetType::Learned(ModelKind::Fleet),
    TargetType::Learned(ModelKind::Icm),
    TargetType::Oracle,
];

// Summary

/// Statistics of the runs of one target type in one case (one object of `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct TargetStats {
    /// Runs recorded.
    pub runs: usize,
    /// Median metric.
    pub median: Option<f64>,
    /// First quartile of the metric.
    pub q1: Option<f64>,
    /// Third quartile of the metric.
    pub q3: Option<f64>,
    /// Fraction of successful runs (None where the benchmark has no criterion).
    pub success_rate: Option<f64>,
    /// Element-wise mean of corr(G) per output dimension (fleet and icm).
    pub mean_correlation: Option<Vec<Vec<Vec<f64>>>>,
    /// Runs per case and target type of the default study.
    pub expected_runs: Option<usize>,
    /// Successful runs.
    pub successes: Option<usize>,
    /// Smallest metric.
    pub min: Option<f64>,
    /// Largest metric.
    pub max: Option<f64>,
    /// Mean metric.
    pub mean: Option<f64>,
    /// Mean wall seconds of a run.
    pub mean_seconds: f64,
    /// Mean seconds of the transition fits.
    pub mean_fit_seconds: f64,
    /// Mean seconds of policy iteration.
    pub mean_policy_iteration_seconds: f64,
    /// Total wall seconds of the runs.
    pub total_seconds: f64,
    /// Records copied from another experiment's run of the same computation (`computed_by`):
    /// computed once, for that experiment.
    pub shared_runs: usize,
    /// Wall seconds of the runs computed for this experiment (the copies' time is their
    /// computing experiment's).
    pub computed_seconds: f64,
    /// Mean policy-iteration iterations.
    pub mean_iterations: f64,
    /// Fraction of runs whose policy iteration converged.
    pub converged_rate: f64,
    /// Fraction of runs where ρ(γP) ≥ 1 was seen.
    pub contraction_violated_rate: f64,
    /// Fraction of runs whose evaluation produced non-finite values.
    pub diverged_rate: f64,
    /// Fraction of runs with a negative final support value although every reward is ≥ 0.
    pub negative_values_rate: f64,
    /// Fraction of runs whose policy iteration converged, with ρ(γP) < 1 at the end and no
    /// negative support value: a planner in good health.
    pub healthy_rate: f64,
    /// Over the runs with a negative support value: the median of −(smallest value)/(largest
    /// value), how deep the values go below zero against their size.
    pub median_negative_depth: Option<f64>,
    /// −min/max of each run with a negative support value (for the experiment-wide median).
    #[serde(skip)]
    pub negative_depths: Vec<f64>,
    /// Mean of the value GP's mean predictive variance over the grid.
    pub mean_value_mean_variance: Option<f64>,
    /// The seed of the best run (lowest metric, or highest where higher is better; the lowest
    /// such seed on a tie).
    pub best_seed: Option<u64>,
    /// The best run's metric.
    pub best_metric: Option<f64>,
    /// The best run's mean predictive variance of the value GP.
    pub best_value_mean_variance: Option<f64>,
    /// Runs whose metric is not finite (left out of the quantiles).
    pub non_finite_metrics: usize,
    /// The finite metrics, in seed order (for the figures).
    #[serde(skip)]
    pub metrics: Vec<f64>,
    /// The runs' wall seconds, in seed order (for the figures).
    #[serde(skip)]
    pub seconds: Vec<f64>,
}

impl TargetStats {
    /// The statistics of `records` (one case, one target type), taken in seed order whatever the
    /// order they were read in: runs finish in a different order on every parallel, resumed or
    /// sharded invocation, and sums of floats (the means) and ties for the best run would
    /// otherwise depend on it.
    pub fn of(records: &[&RunRecord], lower_is_better: bool, expected_runs: Option<usize>) -> Self {
        let mut records = records.to_vec();
        records.sort_by(|a, b| a.seed.cmp(&b.seed).then_with(|| a.key().cmp(&b.key())));
        let records = records.as_slice();
        let metrics: Vec<f64> = records
            .iter()
            .map(|r| r.metric)
            .filter(|m| m.is_finite())
            .collect();
        let q = quartiles(&metrics);
        let judged: Vec<bool> = records.iter().filter_map(|r| r.success).collect();
        let successes = (!judged.is_empty()).then(|| judged.iter().filter(|s| **s).count());
        let best = records
            .iter()
            .filter(|r| r.metric.is_finite())
            .min_by(|a, b| {
                let o = a.metric.total_cmp(&b.metric);
                if lower_is_better { o } else { o.reverse() }
            });
        let n = records.len().max(1) as f64;
        let total_seconds: f64 = records.iter().map(|r| r.seconds).sum();
        let negative_depths: Vec<f64> = records
            .iter()
            .filter(|r| r.negative_values && r.max_support_value > 0.0)
            .map(|r| -r.min_support_value / r.max_support_value)
            .collect();
        Self {
            runs: records.len(),
            median: q.map(|q| q.median),
            q1: q.map(|q| q.q1),
            q3: q.map(|q| q.q3),
            success_rate: successes.map(|s| s as f64 / judged.len() as f64),
            mean_correlation: mean_correlation(records),
            expected_runs,
            successes,
            min: metrics.iter().copied().reduce(f64::min),
            max: metrics.iter().copied().reduce(f64::max),
            mean: mean(metrics.iter().copied()),
            mean_seconds: total_seconds / n,
            mean_fit_seconds: records.iter().map(|r| r.fit_seconds).sum::<f64>() / n,
            mean_policy_iteration_seconds: records
                .iter()
                .map(|r| r.policy_iteration_seconds)
                .sum::<f64>()
                / n,
            total_seconds,
            shared_runs: records.iter().filter(|r| r.computed_by.is_some()).count(),
            computed_seconds: records
                .iter()
                .filter(|r| r.computed_by.is_none())
                .map(|r| r.seconds)
                .sum(),
            mean_iterations: records.iter().map(|r| r.iterations as f64).sum::<f64>() / n,
            converged_rate: rate(records, |r| r.converged),
            contraction_violated_rate: rate(records, |r| r.contraction_violated),
            diverged_rate: rate(records, |r| r.diverged),
            negative_values_rate: rate(records, |r| r.negative_values),
            healthy_rate: rate(records, |r| {
                r.converged && !r.contraction_violated && !r.negative_values && !r.diverged
            }),
            median_negative_depth: quartiles(&negative_depths).map(|q| q.median),
            negative_depths,
            mean_value_mean_variance: mean(records.iter().map(|r| r.value_mean_variance)),
            best_seed: best.map(|r| r.seed),
            best_metric: best.map(|r| r.metric),
            best_value_mean_variance: best.map(|r| r.value_mean_variance),
            non_finite_metrics: records.len() - metrics.len(),
            metrics,
            seconds: records.iter().map(|r| r.seconds).collect(),
        }
    }

    /// The mean corr(G) row of the target (member 0) per output dimension.
    pub fn target_row(&self) -> Option<Vec<Vec<f64>>> {
        self.mean_correlation
            .as_ref()
            .map(|c| c.iter().filter_map(|m| m.first().cloned()).collect())
    }
}

/// How an experiment's cases are keyed in `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Nesting {
    /// One case: `{"<target>": {...}}`.
    Flat,
    /// Per sensitivity level: `{"<level>": {"<target>": {...}}}`.
    Level,
    /// Per benchmark: `{"<benchmark>": {"<target>": {...}}}`.
    Benchmark,
    /// Per benchmark and level (the sample-efficiency study):
    /// `{"<benchmark> <level>": {"<target>": {...}}}`, e.g. `"cart-pole 5"`.
    BenchmarkLevel,
}

/// The runs of one case of an experiment.
#[derive(Debug, Clone)]
pub struct CaseSummary {
    /// The key in `summary.json` (None for a flat experiment).
    pub key: Option<String>,
    /// Benchmark (of the first record).
    pub benchmark: BenchmarkName,
    /// Sensitivity level.
    pub level: Option<f64>,
    /// Per target type, in [`TARGET_ORDER`].
    pub targets: Vec<(TargetType, TargetStats)>,
}

impl CaseSummary {
    /// The statistics of a target type, if it has runs.
    pub fn target(&self, t: TargetType) -> Option<&TargetStats> {
        self.targets.iter().find(|(k, _)| *k == t).map(|(_, s)| s)
    }
}

/// The runs of one experiment.
#[derive(Debug, Clone)]
pub struct ExperimentSummary {
    /// Name.
    pub name: String,
    /// One-line description ([`Experiment::catalogue`]), if the experiment is a known one.
    pub description: Option<String>,
    /// Keying of the cases.
    pub nesting: Nesting,
    /// Whether a lower metric is better.
    pub lower_is_better: bool,
    /// Cases in the experiment's order (levels ascending).
    pub cases: Vec<CaseSummary>,
    /// Records of the experiment.
    pub runs: usize,
}

impl ExperimentSummary {
    /// The only case of a flat experiment.
    pub fn flat(&self) -> Option<&CaseSummary> {
        match self.nesting {
            Nesting::Flat => self.cases.first(),
            _ => None,
        }
    }

    /// The case with `key`.
    pub fn case(&self, key: &str) -> Option<&CaseSummary> {
        self.cases.iter().find(|c| c.key.as_deref() == Some(key))
    }
}

/// Everything the report is made of.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Experiments with records, known ones in [`Experiment::catalogue`] order, then others by name.
    pub experiments: Vec<ExperimentSummary>,
    /// Total wall seconds of the study (study.json).
    pub wall_seconds: Option<f64>,
    /// Threads (study.json).
    pub threads: Option<usize>,
    /// Records summarised.
    pub records: usize,
}

impl Summary {
    /// The experiment called `name`, if it has records.
    pub fn experiment(&self, name: &str) -> Option<&ExperimentSummary> {
        self.experiments.iter().find(|e| e.name == name)
    }

    /// The statistics of target type `t` in the single case of flat experiment `name`.
    pub fn flat_target(&self, name: &str, t: TargetType) -> Option<&TargetStats> {
        self.experiment(name)
            .and_then(|e| e.flat())
            .and_then(|c| c.target(t))
    }

    /// `summary.json` without extras: `{"experiments": …, "wall_seconds", "threads"}`.
    pub fn to_json(&self) -> Value {
        let mut experiments = Map::new();
        for e in &self.experiments {
            let targets_json = |c: &CaseSummary| -> Value {
                let mut m = Map::new();
                for (t, s) in &c.targets {
                    m.insert(
                        t.name().to_string(),
                        serde_json::to_value(s).unwrap_or(Value::Null),
                    );
                }
                Value::Object(m)
            };
            let value = match e.nesting {
                Nesting::Flat => e.cases.first().map(targets_json).unwrap_or(json!({})),
                Nesting::Level | Nesting::Benchmark | Nesting::BenchmarkLevel => {
                    let mut m = Map::new();
                    for c in &e.cases {
                        m.insert(c.key.clone().unwrap_or_default(), targets_json(c));
                    }
                    Value::Object(m)
                }
            };
            experiments.insert(e.name.clone(), value);
        }
        json!({
            "experiments": experiments,
            "wall_seconds": self.wall_seconds,
            "threads": self.threads,
        })
    }
}

/// Groups `records` by experiment, case and target type and computes the statistics.
pub fn summarise(records: &[RunRecord], study: Option<&Study>) -> Summary {
    let all = Experiment::catalogue();
    let mut names: Vec<String> = Vec::new();
    for r in records {
        if !names.contains(&r.experiment) {
            names.push(r.experiment.clone());
        }
    }
    names.sort_by_key(|n| {
        (
            all.iter().position(|e| e.name == *n).unwrap_or(all.len()),
            n.clone(),
        )
    });
    let experiments = names
        .iter()
        .map(|name| {
            let def = all.iter().find(|e| e.name == *name);
            let recs: Vec<&RunRecord> = records.iter().filter(|r| r.experiment == *name).collect();
            let (levels, benchmarks) = match def {
                Some(d) => (
                    d.cases.iter().any(|c| c.level.is_some()),
                    d.cases
                        .iter()
                        .any(|c| c.benchmark.name != d.cases[0].benchmark.name),
                ),
                None => (
                    recs.iter().any(|r| r.level.is_some()),
                    recs.iter().any(|r| r.benchmark != recs[0].benchmark),
                ),
            };
            // Cases that share a benchmark and level (other settings) are told apart by their
            // index in the experiment.
            let mut cases_at: HashMap<(BenchmarkName, Option<u64>), BTreeSet<usize>> =
                HashMap::new();
            for r in &recs {
                cases_at
                    .entry((r.benchmark, r.level.map(f64::to_bits)))
                    .or_default()
                    .insert(r.case);
            }
            let split = cases_at.values().any(|c| c.len() > 1);
            let nesting = match (levels, benchmarks, def) {
                (true, true, _) => Nesting::BenchmarkLevel,
                (true, false, _) => Nesting::Level,
                (false, true, _) => Nesting::Benchmark,
                (false, false, Some(d)) if d.cases.len() > 1 => Nesting::Benchmark,
                (false, false, _) if split => Nesting::Benchmark,
                (false, false, _) => Nesting::Flat,
            };
            let level_key = |l: Option<f64>| l.map_or("none".into(), level_label);
            let shared = |r: &RunRecord| {
                cases_at
                    .get(&(r.benchmark, r.level.map(f64::to_bits)))
                    .is_some_and(|c| c.len() > 1)
            };
            let key_of = |r: &RunRecord| -> Option<String> {
                let key = match nesting {
                    Nesting::Flat => None,
                    Nesting::Level => Some(level_key(r.level)),
                    Nesting::Benchmark => Some(r.benchmark.to_string()),
                    Nesting::BenchmarkLevel => {
                        Some(format!("{} {}", r.benchmark, level_key(r.level)))
                    }
                };
                if shared(r) {
                    key.map(|k| format!("{k} #{}", r.case))
                } else {
                    key
                }
            };
            // Cases in order of appearance, then sorted as the experiment defines them.
            let mut keys: Vec<(Option<String>, &RunRecord)> = Vec::new();
            for r in &recs {
                let k = key_of(r);
                if !keys.iter().any(|(x, _)| *x == k) {
                    keys.push((k, r));
                }
            }
            let case_order = |k: &Option<String>, r: &RunRecord| -> (usize, f64, String) {
                let defined = if shared(r) {
                    Some(r.case)
                } else {
                    def.and_then(|d| {
                        d.cases.iter().position(|c| match nesting {
                            Nesting::Flat => true,
                            Nesting::Level => c.level.map(level_label) == *k,
                            Nesting::Benchmark => Some(c.benchmark.name.to_string()) == *k,
                            Nesting::BenchmarkLevel => {
                                Some(format!("{} {}", c.benchmark.name, level_key(c.level))) == *k
                            }
                        })
                    })
                };
                (
                    defined.unwrap_or(usize::MAX),
                    r.level.unwrap_or(0.0),
                    k.clone().unwrap_or_default(),
                )
            };
            keys.sort_by(|(ka, ra), (kb, rb)| {
                let (a, b) = (case_order(ka, ra), case_order(kb, rb));
                a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2))
            });
            let lower_is_better = def.and_then(|d| d.cases.first()).map_or_else(
                || Benchmark::paper(recs[0].benchmark).metric.lower_is_better(),
                |c| c.benchmark.metric.lower_is_better(),
            );
            let cases = keys
                .into_iter()
                .map(|(key, first)| {
                    let in_case: Vec<&RunRecord> =
                        recs.iter().copied().filter(|r| key_of(r) == key).collect();
                    let mut targets: Vec<TargetType> = Vec::new();
                    for r in &in_case {
                        if !targets.contains(&r.target) {
                            targets.push(r.target);
                        }
                    }
                    targets.sort_by_key(|t| TARGET_ORDER.iter().position(|x| x == t));
                    CaseSummary {
                        key: key.clone(),
                        benchmark: first.benchmark,
                        level: first.level,
                        targets: targets
                            .into_iter()
                            .map(|t| {
                                let of_t: Vec<&RunRecord> =
                                    in_case.iter().copied().filter(|r| r.target == t).collect();
                                (
                                    t,
                                    TargetStats::of(&of_t, lower_is_better, def.map(|d| d.runs)),
                                )
                            })
                            .collect(),
                    }
                })
                .collect();
            ExperimentSummary {
                name: name.clone(),
                description: def.map(|d| d.description.clone()),
                nesting,
                lower_is_better,
                cases,
                runs: recs.len(),
            }
        })
        .collect();
    Summary {
        experiments,
        wall_seconds: study.and_then(Study::wall_seconds),
        threads: study.and_then(Study::threads),
        records: records.len(),
    }
}
