//! `cargo xtask report`: tables, figures and the paper's claims from the recorded runs.
//!
//! Reads every `OUT/<experiment>/runs*.jsonl` (the main file and the shard files
//! `runs.shard-I-of-N.jsonl`, merged; a run key (experiment, benchmark, level, target, seed) seen
//! twice keeps its first record, `runs.jsonl` first, then the shards in name order), the
//! failures (`failures*.jsonl`) and `OUT/study.json` with the shards' `OUT/study.shard-*.json`
//! if present, and writes
//!
//! - `OUT/summary.json`: per experiment and target type the run count, median and quartiles of
//!   the metric, success rate and mean corr(G), plus timings and diagnostics; the sensitivity
//!   study nests one such object per source-A power level (labels from [`level_label`]:
//!   `"5e-4"`, …, `"1e-3"`, `"1.1e-3"`, …, `"1.5e-3"`), the icm study one per benchmark;
//! - `OUT/figures/*.svg` (see [`crate::figures`]);
//! - `OUT/report.md`: the tables beside the paper's numbers, the paper's qualitative claims
//!   evaluated from the data ([`evaluate_claims`]), the deviations ([`DEVIATIONS`]), timings.
//!
//! Quantiles are numpy's default ("linear", Hyndman & Fan type 7): for sorted x₀ ≤ … ≤ xₙ₋₁ and
//! p ∈ [0, 1], h = (n − 1)p and Q(p) = x⌊h⌋ + (h − ⌊h⌋)(x⌊h⌋₊₁ − x⌊h⌋).

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use fwpi::gprl::OutputKind;
use fwpi::{Experiment, Metric, Planner, RunRecord, RunSpec, StablePlanner, TargetType};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use crate::figures::{
    self, BoxGroup, BoxPanel, BoxSeries, Corner, Heatmap, RateSeries, RefLine, ValuePanel,
};

/// Wind farm, target row, both yaws 0 (experiments.md): the power of current practice in MW.
pub const CURRENT_PRACTICE_MW: f64 = 1.027371;
/// Wind farm, target row, best integer yaws (±29°, 0°): the optimum power in MW.
pub const OPTIMUM_MW: f64 = 1.047888;

/// Target types in the order of every table and figure.
pub const TARGET_ORDER: [TargetType; 5] = [
    TargetType::Joint,
    TargetType::Single,
    TargetType::Fleet,
    TargetType::Icm,
    TargetType::Oracle,
];

/// The paper's success rates, joint / single / fleet (experiments.md).
const PAPER_SUCCESS: [(&str, [(TargetType, f64); 3]); 2] = [
    (
        "mountain-car",
        [
            (TargetType::Joint, 0.64),
            (TargetType::Single, 0.80),
            (TargetType::Fleet, 0.86),
        ],
    ),
    (
        "cart-pole",
        [
            (TargetType::Joint, 0.38),
            (TargetType::Single, 0.74),
            (TargetType::Fleet, 0.86),
        ],
    ),
];

/// The paper's mean predictive variance over the value surface of the best mountain-car runs
/// (labelled "std" in the paper).
const PAPER_VALUE_VARIANCE: [(TargetType, f64); 3] = [
    (TargetType::Joint, 590.0),
    (TargetType::Single, 3906.0),
    (TargetType::Fleet, 115.0),
];

/// The mountain-car target's power (the sensitivity levels are source A's).
const TARGET_POWER: f64 = 1.5e-3;

/// The fleet success rate the paper reports on mountain car and cart-pole.
const PAPER_FLEET_SUCCESS: f64 = 0.86;

/// Claim thresholds: "similar" success rates differ by at most this (fraction of runs) …
const SIMILAR_SUCCESS: f64 = 0.10;
/// … and "similar" medians by at most this fraction of the larger one.
const SIMILAR_MEDIAN: f64 = 0.20;
/// "Clearly above" for correlations: by at least this much.
const CLEAR_CORRELATION: f64 = 0.10;
/// "Clearly best": success at least this much above every other target type, or the median
/// better than the runner-up's by at least [`CLEAR_MEDIAN`] of the larger one.
const CLEAR_SUCCESS: f64 = 0.10;
/// See [`CLEAR_SUCCESS`].
const CLEAR_MEDIAN: f64 = 0.20;

/// What the reference implementation gives on this machine type (experiments.md).
const REFERENCE_TABLE: &str = "\
| benchmark | target | median metric | success | median seconds (fit / policy iteration) |
|---|---|---|---|---|
| mountain car | single | 78.1 | 5/8 | 5.3 (0.10 / 4.1) |
| mountain car | joint | 210.4 | 0/8 | 6.5 (0.34 / 5.0) |
| mountain car | fleet | 89.7 | 4/8 | 7.8 (1.73 / 4.9) |
| cart-pole | single | 1105.8 | 0/8 | 8.4 (0.24 / 6.6) |
| cart-pole | joint | 1062.4 | 0/8 | 7.7 (0.33 / 5.8) |
| cart-pole | fleet | 1100.1 | 1/8 | 9.5 (1.38 / 6.5) |

Policy iteration converged in 1 of its 48 runs (the change in support values oscillates between
1e−6 and 1e6). Its fleet target rows of corr(G) on mountain car averaged [1, 0.90, −0.35]
(Δposition) and [1, 0.90, −0.27] (Δvelocity).
";

/// Every way this reproduction departs from the paper's text or its reference code.
pub const DEVIATIONS: &[&str] = &[
    "Mountain car rollouts start at x ~ U(−0.6, −0.4), v = 0 (gym's reset), seeded per run; the \
     paper states a fixed start (−0.5, 0).",
    "Cart-pole: the reference code set the pole mass after gym had computed the total mass and \
     the pole's mass-length, so only one term of the dynamics saw it; fwpi uses the physics as \
     written (the member's pole mass in every term).",
    "Cart-pole support points lie over the paper's wider ranges x ∈ ±4.8, ẋ ∈ ±2, θ ∈ ±0.42, \
     θ̇ ∈ ±2 (transition samples stay in the reference code's small box), so the planner sees the \
     failure region; the reference code used the small box for both.",
    "Wind farm: the two turbines are 500 m apart; the paper's text says 100 m, but its published \
     numbers come from 500 m (at 100 m the downstream rotor sits in the near wake and yaw \
     steering gains nothing).",
    "Cart-pole failure states (|x| > 2.4 or |θ| > 0.20944) are absorbing with value 0 in \
     planning; neither the paper nor its code does this. The study is reported with it \
     (`cart-pole`) and without it (`cart-pole-no-termination`).",
    "Policy improvement uses the raw support values, not standardised ones (maths.md §3); the \
     reference code's scale slip (standardised values in the improvement step) is not copied.",
    "The reward is the normalised Gaussian exp(−‖s − goal‖²/(2σ_R²)) as in the reference code, \
     not the paper's form with a 1/√(2πσ_R) prefactor.",
    "Transition GPs: one start from the reference initialisation (κ = 0.5, w = 0.5·N(0,1)/√(M−1), \
     l = 1, on the raw outputs), argmin's L-BFGS with a More–Thuente line search up to 1000 \
     iterations, where the reference makes one GPy optimize() call (scipy's L-BFGS-B). Fitting \
     on standardised outputs is an option (off): on 25 mountain-car seeds it left fleet at 19/25 \
     successes (18/25 without) but dropped single from 19/25 to 13/25.",
    "The L-BFGS first step is scaled by 1/‖g₀‖ as scipy's L-BFGS-B does (without it the value \
     GP fit jumped to the length-scale bound).",
    "Value-GP refits: every refit starts from c² = 1, λ = 1 as in the reference; fwpi's warm \
     start from the previous iteration's hyperparameters is an option, off by default (it kept \
     ARD length scales stuck at the bound the first fit ran to). Experiments that turn it on are \
     listed below.",
    "Seeds are our own, 0..N−1, with one ChaCha8 stream per run drawn in the order support \
     points, batches (member by member), model initialisations, rollout start; the paper's \
     seeds and numpy streams are not reproduced.",
];

// ---------------------------------------------------------------------------------------------
// Statistics

/// The quantile `p` ∈ [0, 1] of ascending `sorted` by linear interpolation between order
/// statistics (numpy's default); None for no data.
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 || !p.is_finite() {
        return None;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// First quartile, median and third quartile (numpy's linear quantiles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quartiles {
    /// 25 %.
    pub q1: f64,
    /// 50 %.
    pub median: f64,
    /// 75 %.
    pub q3: f64,
}

/// The quartiles of the finite `values` (any order); None if there are none.
pub fn quartiles(values: &[f64]) -> Option<Quartiles> {
    let sorted = sorted_finite(values);
    Some(Quartiles {
        q1: quantile(&sorted, 0.25)?,
        median: quantile(&sorted, 0.5)?,
        q3: quantile(&sorted, 0.75)?,
    })
}

fn sorted_finite(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// A Tukey box: quartiles, whiskers to the most extreme observations within 1.5 IQR of the
/// box, and the observations beyond them.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxStats {
    /// 25 %.
    pub q1: f64,
    /// 50 %.
    pub median: f64,
    /// 75 %.
    pub q3: f64,
    /// Smallest observation ≥ q1 − 1.5 IQR.
    pub whisker_low: f64,
    /// Largest observation ≤ q3 + 1.5 IQR.
    pub whisker_high: f64,
    /// Observations outside the whiskers, ascending.
    pub outliers: Vec<f64>,
}

/// The box of the finite `values`; None if there are none.
pub fn box_stats(values: &[f64]) -> Option<BoxStats> {
    let sorted = sorted_finite(values);
    let q = quartiles(&sorted)?;
    let iqr = q.q3 - q.q1;
    let (lo_fence, hi_fence) = (q.q1 - 1.5 * iqr, q.q3 + 1.5 * iqr);
    let inside = || {
        sorted
            .iter()
            .copied()
            .filter(|&v| v >= lo_fence && v <= hi_fence)
    };
    Some(BoxStats {
        q1: q.q1,
        median: q.median,
        q3: q.q3,
        whisker_low: inside().next().unwrap_or(q.q1).min(q.q1),
        whisker_high: inside().next_back().unwrap_or(q.q3).max(q.q3),
        outliers: sorted
            .iter()
            .copied()
            .filter(|&v| v < lo_fence || v > hi_fence)
            .collect(),
    })
}

/// The label of a level: a whole number ≥ 1 (a sample count) as itself (`5`, `40`); a
/// sensitivity level (source A power) with three significant digits as `<mantissa>e<exponent>`
/// with a trimmed mantissa, e.g. `5e-4`, `1e-3`, `1.1e-3`, `1.5e-3`.
pub fn level_label(level: f64) -> String {
    if level == 0.0 || !level.is_finite() {
        return format!("{level}");
    }
    if level >= 1.0 && level.fract() == 0.0 && level < 1e15 {
        return format!("{}", level as u64);
    }
    let mut exponent = level.abs().log10().floor() as i32;
    let mut mantissa = (level / 10f64.powi(exponent) * 100.0).round() / 100.0;
    if mantissa.abs() >= 10.0 {
        mantissa /= 10.0;
        exponent += 1;
    }
    let m = format!("{mantissa:.2}");
    let m = m.trim_end_matches('0').trim_end_matches('.');
    format!("{m}e{exponent}")
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values.filter(|v| v.is_finite()) {
        sum += v;
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

fn rate(records: &[&RunRecord], f: impl Fn(&RunRecord) -> bool) -> f64 {
    if records.is_empty() {
        0.0
    } else {
        records.iter().filter(|r| f(r)).count() as f64 / records.len() as f64
    }
}

/// The element-wise mean of the correlation matrices (per output dimension) of the records that
/// have them with the shape of the first; None if no record has any.
pub fn mean_correlation(records: &[&RunRecord]) -> Option<Vec<Vec<Vec<f64>>>> {
    let mats: Vec<&Vec<Vec<Vec<f64>>>> = records
        .iter()
        .filter_map(|r| r.correlation.as_ref())
        .collect();
    let first = mats.first()?;
    let same_shape = |m: &Vec<Vec<Vec<f64>>>| {
        m.len() == first.len()
            && m.iter().zip(first.iter()).all(|(a, b)| {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.len() == y.len())
            })
    };
    let used: Vec<&Vec<Vec<Vec<f64>>>> = mats.iter().copied().filter(|m| same_shape(m)).collect();
    let n = used.len() as f64;
    Some(
        first
            .iter()
            .enumerate()
            .map(|(d, mat)| {
                mat.iter()
                    .enumerate()
                    .map(|(i, row)| {
                        (0..row.len())
                            .map(|j| used.iter().map(|m| m[d][i][j]).sum::<f64>() / n)
                            .collect()
                    })
                    .collect()
            })
            .collect(),
    )
}

// ---------------------------------------------------------------------------------------------
// Input

/// One invocation of `reproduce` as recorded in `OUT/study.json` (unknown fields ignored,
/// missing ones defaulted).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Invocation {
    /// Wall time.
    pub wall_seconds: f64,
    /// Worker threads.
    pub threads: usize,
    /// Experiments covered.
    pub experiments: Vec<String>,
    /// Runs performed.
    pub runs_done: usize,
    /// Runs that failed.
    pub runs_failed: usize,
    /// Whether it was the quick study.
    pub quick: bool,
    /// The shard, "I/N".
    pub shard: Option<String>,
}

/// `OUT/study.json`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Study {
    /// Invocations in order.
    pub invocations: Vec<Invocation>,
}

impl Study {
    /// Total wall time of the invocations (shards on different machines add up too).
    pub fn wall_seconds(&self) -> Option<f64> {
        (!self.invocations.is_empty())
            .then(|| self.invocations.iter().map(|i| i.wall_seconds).sum())
    }

    /// The most threads any invocation used.
    pub fn threads(&self) -> Option<usize> {
        self.invocations.iter().map(|i| i.threads).max()
    }

    /// Whether any invocation was the quick study.
    pub fn quick(&self) -> bool {
        self.invocations.iter().any(|i| i.quick)
    }
}

/// Reads `OUT/study.json` and the shards' `OUT/study.shard-I-of-N.json` (in that order, the
/// shards by name), their invocations in one list; Ok(None) if there is none of them.
pub fn load_study(out: &Path) -> Result<Option<Study>, String> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(out)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("study.shard-") && n.ends_with(".json"))
                })
                .collect()
        })
        .unwrap_or_default();
    paths.sort();
    paths.insert(0, out.join("study.json"));
    let mut study: Option<Study> = None;
    for path in paths {
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                let part: Study =
                    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
                study
                    .get_or_insert_with(Study::default)
                    .invocations
                    .extend(part.invocations);
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("reading {}: {e}", path.display())),
        }
    }
    Ok(study)
}

/// The records of a study directory.
#[derive(Debug, Clone, Default)]
pub struct Loaded {
    /// Unique records, in reading order.
    pub records: Vec<RunRecord>,
    /// Files read.
    pub files: Vec<PathBuf>,
    /// Records dropped because their run key was already seen.
    pub duplicates: usize,
    /// Lines that did not parse ("file:line: error"), e.g. a line cut short by an interruption.
    pub skipped_lines: Vec<String>,
    /// Runs of `failures*.jsonl` that never produced a record (run key → last error).
    pub failures: BTreeMap<String, String>,
}

/// The run key of a record, as `fwpi::RunSpec::key` (and `cargo xtask reproduce`) makes it.
pub fn run_key(r: &RunRecord) -> String {
    r.key()
}

/// The `runs*.jsonl` files of an experiment directory: `runs.jsonl` first, then the others
/// (shards) in name order.
pub fn run_files(dir: &Path) -> Vec<PathBuf> {
    jsonl_files(dir, "runs")
}

/// `STEM*.jsonl` in `dir`: `STEM.jsonl` first, then the others (shards) in name order.
fn jsonl_files(dir: &Path, stem: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let main = format!("{stem}.jsonl");
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(stem) && n.ends_with(".jsonl"))
        })
        .collect();
    files.sort_by_key(|p| (p.file_name().is_none_or(|n| n != main.as_str()), p.clone()));
    files
}

#[derive(Deserialize)]
struct FailureLine {
    run: RunSpec,
    error: String,
}

/// Reads every `OUT/*/runs*.jsonl` (known experiments first, in [`Experiment::all`] order, then
/// other directories by name), deduplicating by run key (first occurrence wins).
pub fn load_records(out: &Path) -> Result<Loaded, String> {
    let entries = std::fs::read_dir(out).map_err(|e| format!("reading {}: {e}", out.display()))?;
    let known: Vec<String> = Experiment::all().into_iter().map(|e| e.name).collect();
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort_by_key(|d| {
        let name = d
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string();
        (
            known.iter().position(|k| *k == name).unwrap_or(known.len()),
            name,
        )
    });
    let mut loaded = Loaded::default();
    let mut seen = HashSet::new();
    let mut failure_lines: Vec<(String, String)> = Vec::new();
    for dir in dirs {
        for path in run_files(&dir) {
            let file = std::fs::File::open(&path)
                .map_err(|e| format!("reading {}: {e}", path.display()))?;
            for (i, line) in BufReader::new(file).lines().enumerate() {
                let line = line.map_err(|e| format!("reading {}: {e}", path.display()))?;
                if line.trim().is_empty() {
                    continue;
                }
                match serde_json::from_str::<RunRecord>(&line) {
                    Ok(r) => {
                        if seen.insert(run_key(&r)) {
                            loaded.records.push(r);
                        } else {
                            loaded.duplicates += 1;
                        }
                    }
                    Err(e) => {
                        loaded
                            .skipped_lines
                            .push(format!("{}:{}: {e}", path.display(), i + 1))
                    }
                }
            }
            loaded.files.push(path);
        }
        for path in jsonl_files(&dir, "failures") {
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            for line in text.lines().filter(|l| !l.trim().is_empty()) {
                if let Ok(f) = serde_json::from_str::<FailureLine>(line) {
                    failure_lines.push((f.run.key(), f.error));
                }
            }
        }
    }
    for (key, error) in failure_lines {
        if !seen.contains(&key) {
            loaded.failures.insert(key, error);
        }
    }
    Ok(loaded)
}

// ---------------------------------------------------------------------------------------------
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
    /// Benchmark name (of the first record).
    pub benchmark: String,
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
    /// One-line description ([`Experiment::all`]), if the experiment is a known one.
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
    /// Experiments with records, known ones in [`Experiment::all`] order, then others by name.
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

fn benchmark_lower_is_better(benchmark: &str) -> bool {
    Experiment::all()
        .iter()
        .flat_map(|e| e.cases.iter())
        .find(|c| c.benchmark.name == benchmark)
        .map_or(benchmark != "wind-farm", |c| {
            c.benchmark.metric.lower_is_better()
        })
}

/// Groups `records` by experiment, case and target type and computes the statistics.
pub fn summarise(records: &[RunRecord], study: Option<&Study>) -> Summary {
    let all = Experiment::all();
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
            let nesting = match (levels, benchmarks, def) {
                (true, true, _) => Nesting::BenchmarkLevel,
                (true, false, _) => Nesting::Level,
                (false, true, _) => Nesting::Benchmark,
                (false, false, Some(d)) if d.cases.len() > 1 => Nesting::Benchmark,
                (false, false, _) => Nesting::Flat,
            };
            let level_key = |l: Option<f64>| l.map_or("none".into(), level_label);
            let key_of = |r: &RunRecord| -> Option<String> {
                match nesting {
                    Nesting::Flat => None,
                    Nesting::Level => Some(level_key(r.level)),
                    Nesting::Benchmark => Some(r.benchmark.clone()),
                    Nesting::BenchmarkLevel => {
                        Some(format!("{} {}", r.benchmark, level_key(r.level)))
                    }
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
                let defined = def.and_then(|d| {
                    d.cases.iter().position(|c| match nesting {
                        Nesting::Flat => true,
                        Nesting::Level => c.level.map(level_label) == *k,
                        Nesting::Benchmark => Some(&c.benchmark.name) == k.as_ref(),
                        Nesting::BenchmarkLevel => {
                            Some(format!("{} {}", c.benchmark.name, level_key(c.level))) == *k
                        }
                    })
                });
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
                || benchmark_lower_is_better(&recs[0].benchmark),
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
                        benchmark: first.benchmark.clone(),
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

// ---------------------------------------------------------------------------------------------
// Claims

/// The outcome of checking a claim against our data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Our data support it.
    Yes,
    /// Our data contradict it.
    No,
    /// Not enough data to say.
    NotEvaluated,
}

impl Verdict {
    fn word(self) -> &'static str {
        match self {
            Verdict::Yes => "YES",
            Verdict::No => "NO",
            Verdict::NotEvaluated => "NOT EVALUATED",
        }
    }
}

/// One of the paper's qualitative claims, checked.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    /// "i" … "vi".
    pub id: String,
    /// The planner whose experiments it was checked on.
    pub planner: Planner,
    /// The claim and how it is tested.
    pub statement: String,
    /// YES iff every part holds, NO if any part fails, otherwise not evaluated.
    pub verdict: Verdict,
    /// The numbers, one line per part (lines starting with "(not counted)" are context).
    pub evidence: Vec<String>,
    /// Where we disagree with the paper, one sentence.
    pub disagreement: Option<String>,
}

struct Part {
    verdict: Verdict,
    text: String,
    failures: Vec<String>,
}

impl Part {
    fn missing(text: String) -> Self {
        Self {
            verdict: Verdict::NotEvaluated,
            text,
            failures: Vec::new(),
        }
    }

    fn checked(text: String, failures: Vec<String>) -> Self {
        Self {
            verdict: if failures.is_empty() {
                Verdict::Yes
            } else {
                Verdict::No
            },
            text,
            failures,
        }
    }
}

fn claim(
    id: &str,
    planner: Planner,
    statement: &str,
    parts: Vec<Part>,
    context: Vec<String>,
) -> Claim {
    let verdict = if parts.iter().any(|p| p.verdict == Verdict::No) {
        Verdict::No
    } else if !parts.is_empty() && parts.iter().all(|p| p.verdict == Verdict::Yes) {
        Verdict::Yes
    } else {
        Verdict::NotEvaluated
    };
    let failures: Vec<String> = parts.iter().flat_map(|p| p.failures.clone()).collect();
    let mut evidence: Vec<String> = parts.into_iter().map(|p| p.text).collect();
    evidence.extend(context.into_iter().map(|c| format!("(not counted) {c}")));
    Claim {
        id: id.into(),
        planner,
        statement: statement.into(),
        verdict,
        evidence,
        disagreement: (verdict == Verdict::No).then(|| {
            format!(
                "Our result disagrees with the paper: {}.",
                failures.join("; ")
            )
        }),
    }
}

fn better(a: f64, b: f64, lower_is_better: bool) -> bool {
    if lower_is_better { a < b } else { a > b }
}

fn relative_difference(a: f64, b: f64) -> f64 {
    let scale = a.abs().max(b.abs());
    if scale == 0.0 {
        0.0
    } else {
        (a - b).abs() / scale
    }
}

fn pct(r: Option<f64>) -> String {
    r.map_or("—".into(), |r| format!("{:.0}%", 100.0 * r))
}

fn num(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        format!("{v}")
    } else if a >= 100.0 {
        format!("{v:.1}")
    } else if a >= 10.0 {
        format!("{v:.2}")
    } else if a != 0.0 && a < 1e-3 {
        format!("{v:.2e}")
    } else {
        format!("{v:.4}")
    }
}

/// Two decimals, without "-0.00".
fn fixed2(v: f64) -> String {
    let s = format!("{v:.2}");
    if s == "-0.00" { "0.00".into() } else { s }
}

fn opt_num(v: Option<f64>) -> String {
    v.map_or("—".into(), num)
}

/// Median and success of the three baselines of a case, or what is missing.
fn baselines(case: &CaseSummary) -> Result<[(TargetType, f64, Option<f64>); 3], String> {
    let mut out = [(TargetType::Joint, 0.0, None); 3];
    let mut missing = Vec::new();
    for (k, t) in [TargetType::Joint, TargetType::Single, TargetType::Fleet]
        .into_iter()
        .enumerate()
    {
        match case
            .target(t)
            .and_then(|s| s.median.map(|m| (m, s.success_rate)))
        {
            Some((m, s)) => out[k] = (t, m, s),
            None => missing.push(t.name()),
        }
    }
    if missing.is_empty() {
        Ok(out)
    } else {
        Err(format!("no runs of {}", missing.join(", ")))
    }
}

fn ranking_part(summary: &Summary, experiment: &str) -> Part {
    let Some(e) = summary.experiment(experiment) else {
        return Part::missing(format!("{experiment}: no runs"));
    };
    let Some(case) = e.flat() else {
        return Part::missing(format!("{experiment}: no runs"));
    };
    let [(_, mj, sj), (_, ms, ss), (_, mf, sf)] = match baselines(case) {
        Ok(b) => b,
        Err(m) => return Part::missing(format!("{experiment}: {m}")),
    };
    let lower = e.lower_is_better;
    let text_head = format!(
        "{experiment}: median joint {}, single {}, fleet {}; success joint {}, single {}, fleet {}",
        num(mj),
        num(ms),
        num(mf),
        pct(sj),
        pct(ss),
        pct(sf)
    );
    let (Some(sj), Some(ss), Some(sf)) = (sj, ss, sf) else {
        return Part::missing(format!("{text_head}: no success criterion"));
    };
    // A tie for the highest (lowest) success rate counts only if some type is below (above) it.
    let fleet_median = better(mf, ms, lower) && better(mf, mj, lower);
    let fleet_success = sf >= ss && sf >= sj && sf > ss.min(sj);
    let joint_worst =
        better(ms, mj, lower) && better(mf, mj, lower) && sj <= ss.min(sf) && sj < ss.max(sf);
    let yn = |b: bool| if b { "yes" } else { "no" };
    let mut failures = Vec::new();
    if !fleet_median {
        failures.push(format!(
            "on {experiment} fleet's median metric ({}) is not the best (single {}, joint {})",
            num(mf),
            num(ms),
            num(mj)
        ));
    }
    if !fleet_success {
        failures.push(format!(
            "on {experiment} fleet's success rate ({}) is not the highest (single {}, joint {})",
            pct(Some(sf)),
            pct(Some(ss)),
            pct(Some(sj))
        ));
    }
    if !joint_worst {
        failures.push(format!(
            "on {experiment} joint is not the worst (median {}, success {})",
            num(mj),
            pct(Some(sj))
        ));
    }
    Part::checked(
        format!(
            "{text_head} — fleet best median: {}; fleet highest success: {}; joint worst: {}",
            yn(fleet_median),
            yn(fleet_success),
            yn(joint_worst)
        ),
        failures,
    )
}

fn fleet_success_part(summary: &Summary, experiment: &str) -> Part {
    let stats = summary.flat_target(experiment, TargetType::Fleet);
    match stats.and_then(|s| s.success_rate.map(|r| (r, s))) {
        None => Part::missing(format!(
            "{experiment}: no fleet runs with a success criterion"
        )),
        Some((r, s)) => {
            let ok = r >= PAPER_FLEET_SUCCESS;
            Part::checked(
                format!(
                    "{experiment}: fleet success {} ({} of {} runs) against the paper's 86%",
                    pct(Some(r)),
                    s.successes.unwrap_or(0),
                    s.runs
                ),
                if ok {
                    Vec::new()
                } else {
                    vec![format!(
                        "fleet succeeds in {} of the {experiment} runs, below the paper's 86%",
                        pct(Some(r))
                    )]
                },
            )
        }
    }
}

fn wind_part(summary: &Summary, experiment: &str) -> Part {
    let Some(case) = summary.experiment(experiment).and_then(|e| e.flat()) else {
        return Part::missing(format!("{experiment}: no runs"));
    };
    let [(_, mj, _), (_, ms, _), (_, mf, _)] = match baselines(case) {
        Ok(b) => b,
        Err(m) => return Part::missing(format!("{experiment}: {m}")),
    };
    let d = |m: f64| (m - OPTIMUM_MW).abs();
    let fleet_closest = d(mf) < d(ms) && d(mf) < d(mj);
    let joint_near_practice = (mj - CURRENT_PRACTICE_MW).abs() <= d(mj);
    let mut failures = Vec::new();
    if !fleet_closest {
        failures.push(format!(
            "on the wind farm fleet's median final power ({} MW) is not the closest to the \
             optimum {OPTIMUM_MW} MW (single {}, joint {})",
            num(mf),
            num(ms),
            num(mj)
        ));
    }
    if !joint_near_practice {
        failures.push(format!(
            "joint's median ({} MW) is closer to the optimum than to current practice \
             ({CURRENT_PRACTICE_MW} MW)",
            num(mj)
        ));
    }
    Part::checked(
        format!(
            "{experiment} median final power: joint {} MW, single {} MW, fleet {} MW (current \
             practice {CURRENT_PRACTICE_MW}, optimum {OPTIMUM_MW}) — fleet closest to the \
             optimum: {}; joint closer to current practice than to the optimum: {}",
            num(mj),
            num(ms),
            num(mf),
            if fleet_closest { "yes" } else { "no" },
            if joint_near_practice { "yes" } else { "no" },
        ),
        failures,
    )
}

fn correlation_parts(stats: Option<&TargetStats>, what: &str, dims: &[String]) -> Vec<Part> {
    let Some(rows) = stats.and_then(TargetStats::target_row) else {
        return vec![Part::missing(format!("{what}: no correlations recorded"))];
    };
    rows.iter()
        .enumerate()
        .map(|(d, row)| {
            let dim = dims.get(d).cloned().unwrap_or(format!("dimension {d}"));
            if row.len() < 3 {
                return Part::missing(format!("{what} {dim}: fewer than three members"));
            }
            let (a, b) = (row[1], row[2]);
            let ok = a - b >= CLEAR_CORRELATION;
            Part::checked(
                format!(
                    "{what} {dim}: mean corr(T, SA) = {a:.2}, corr(T, SB) = {b:.2} (difference \
                     {:.2}, threshold {CLEAR_CORRELATION})",
                    a - b
                ),
                if ok {
                    Vec::new()
                } else {
                    vec![format!(
                        "the learned {dim} correlation with source A ({a:.2}) is not clearly \
                         above that with source B ({b:.2})"
                    )]
                },
            )
        })
        .collect()
}

fn similar(a: (f64, Option<f64>), b: (f64, Option<f64>)) -> bool {
    let success = match (a.1, b.1) {
        (Some(x), Some(y)) => (x - y).abs() <= SIMILAR_SUCCESS,
        _ => true,
    };
    success && relative_difference(a.0, b.0) <= SIMILAR_MEDIAN
}

fn sensitivity_parts(summary: &Summary, experiment: &str) -> Vec<Part> {
    let Some(e) = summary.experiment(experiment) else {
        return vec![Part::missing(format!("{experiment}: no runs"))];
    };
    let (Some(low), Some(high)) = (e.cases.first(), e.cases.last()) else {
        return vec![Part::missing(format!("{experiment}: no runs"))];
    };
    if e.cases.len() < 2 {
        return vec![Part::missing(format!(
            "{experiment}: a single level recorded"
        ))];
    }
    let lower = e.lower_is_better;
    let label = |c: &CaseSummary| c.key.clone().unwrap_or_default();
    let mut parts = Vec::new();
    match baselines(low) {
        Err(m) => parts.push(Part::missing(format!(
            "{experiment} lowest level {}: {m}",
            label(low)
        ))),
        Ok([_, (_, ms, ss), (_, mf, sf)]) => {
            let ok = similar((mf, sf), (ms, ss));
            parts.push(Part::checked(
                format!(
                    "{experiment} lowest level {}: fleet median {} success {}, single median {} \
                     success {} — similar (success within {:.0} points, medians within {:.0}%): {}",
                    label(low),
                    num(mf),
                    pct(sf),
                    num(ms),
                    pct(ss),
                    100.0 * SIMILAR_SUCCESS,
                    100.0 * SIMILAR_MEDIAN,
                    if ok { "yes" } else { "no" }
                ),
                if ok {
                    Vec::new()
                } else {
                    vec![format!(
                        "at the lowest source-A power ({}) fleet (median {}, success {}) and \
                         single (median {}, success {}) differ",
                        label(low),
                        num(mf),
                        pct(sf),
                        num(ms),
                        pct(ss)
                    )]
                },
            ));
        }
    }
    match baselines(high) {
        Err(m) => parts.push(Part::missing(format!(
            "{experiment} highest level {}: {m}",
            label(high)
        ))),
        Ok([(_, mj, sj), (_, ms, ss), (_, mf, sf)]) => {
            let best_median = better(mf, ms, lower) && better(mf, mj, lower);
            let runner_up = if better(ms, mj, lower) { ms } else { mj };
            let success_margin = match (sf, ss, sj) {
                (Some(f), Some(s), Some(j)) => Some(f - s.max(j)),
                _ => None,
            };
            let clear = best_median
                && success_margin.is_none_or(|m| m >= 0.0)
                && (success_margin.is_some_and(|m| m >= CLEAR_SUCCESS)
                    || relative_difference(mf, runner_up) >= CLEAR_MEDIAN);
            parts.push(Part::checked(
                format!(
                    "{experiment} highest level {}: median joint {}, single {}, fleet {}; success \
                     joint {}, single {}, fleet {} — fleet clearly best (best median and success, \
                     ahead by ≥ {:.0} success points or ≥ {:.0}% in median): {}",
                    label(high),
                    num(mj),
                    num(ms),
                    num(mf),
                    pct(sj),
                    pct(ss),
                    pct(sf),
                    100.0 * CLEAR_SUCCESS,
                    100.0 * CLEAR_MEDIAN,
                    if clear { "yes" } else { "no" }
                ),
                if clear {
                    Vec::new()
                } else {
                    vec![format!(
                        "at the highest source-A power ({}) fleet is not clearly best (median {} \
                         against single {} and joint {}, success {} against {} and {})",
                        label(high),
                        num(mf),
                        num(ms),
                        num(mj),
                        pct(sf),
                        pct(ss),
                        pct(sj)
                    )]
                },
            ));
        }
    }
    parts
}

fn icm_parts(summary: &Summary, experiment: &str) -> Vec<Part> {
    let Some(e) = summary.experiment(experiment) else {
        return vec![Part::missing(format!("{experiment}: no runs"))];
    };
    let mut parts = Vec::new();
    for bench in ["mountain-car", "cart-pole"] {
        let case = e.case(bench);
        let (Some(f), Some(i)) = (
            case.and_then(|c| c.target(TargetType::Fleet)),
            case.and_then(|c| c.target(TargetType::Icm)),
        ) else {
            parts.push(Part::missing(format!(
                "{experiment} {bench}: fleet or icm has no runs"
            )));
            continue;
        };
        let (Some(mf), Some(mi)) = (f.median, i.median) else {
            parts.push(Part::missing(format!(
                "{experiment} {bench}: no finite metrics"
            )));
            continue;
        };
        let alike = similar((mf, f.success_rate), (mi, i.success_rate));
        let cheaper = f.mean_fit_seconds < i.mean_fit_seconds;
        let mut failures = Vec::new();
        if !alike {
            failures.push(format!(
                "on {bench} fleet (median {}, success {}) and icm (median {}, success {}) do not \
                 perform alike",
                num(mf),
                pct(f.success_rate),
                num(mi),
                pct(i.success_rate)
            ));
        }
        if !cheaper {
            failures.push(format!(
                "on {bench} fleet's fits ({:.2} s) are not cheaper than icm's ({:.2} s)",
                f.mean_fit_seconds, i.mean_fit_seconds
            ));
        }
        parts.push(Part::checked(
            format!(
                "{experiment} {bench}: median fleet {} / icm {}, success {} / {}, mean fit seconds {:.2} / \
                 {:.2} (icm/fleet ×{:.1}) — similar: {}; fleet cheaper: {}",
                num(mf),
                num(mi),
                pct(f.success_rate),
                pct(i.success_rate),
                f.mean_fit_seconds,
                i.mean_fit_seconds,
                if f.mean_fit_seconds > 0.0 {
                    i.mean_fit_seconds / f.mean_fit_seconds
                } else {
                    f64::NAN
                },
                if alike { "yes" } else { "no" },
                if cheaper { "yes" } else { "no" }
            ),
            failures,
        ));
    }
    parts
}

/// The name of experiment `base` under `planner` (`mountain-car-stable`).
pub fn named(base: &str, planner: Planner) -> String {
    format!("{base}{}", planner.suffix())
}

/// Checks the paper's qualitative claims (i)–(vi) against `summary`, on the experiments of
/// `planner` (`mountain-car` or `mountain-car-stable`, …):
///
/// - (i) on `mountain-car` and `cart-pole` fleet has strictly the best median metric and a
///   success rate ≥ every other target type's, and joint strictly the worst median and a
///   success rate ≤ the others' (a tie counts only if the third type is strictly below/above:
///   all three at 0 % is no ranking);
/// - (ii) fleet success ≥ 86 % on both;
/// - (iii) wind farm: fleet's median final power is strictly the closest to the optimum, and
///   joint's is at least as close to current practice as to the optimum;
/// - (iv) mountain car, fleet, mean corr(G) over the runs: corr(T, SA) − corr(T, SB) ≥ 0.1 in
///   every output dimension;
/// - (v) sensitivity: at the lowest level fleet and single are similar (success within 10
///   points, medians within 20 % of the larger); at the highest level fleet has the best median
///   and a success rate ≥ the others', and leads by ≥ 10 success points or ≥ 20 % in median;
/// - (vi) icm, per benchmark: fleet and icm similar (as in (v)) and fleet's mean fit seconds
///   below icm's.
pub fn evaluate_claims(summary: &Summary, planner: Planner) -> Vec<Claim> {
    let name = |base: &str| named(base, planner);
    let mc_dims = output_dim_names("mountain-car");
    let icm_mc = summary
        .experiment(&name("icm"))
        .and_then(|e| e.case("mountain-car"))
        .and_then(|c| c.target(TargetType::Icm));
    let icm_context: Vec<String> = correlation_parts(
        icm_mc,
        &format!("icm target ({} experiment)", name("icm")),
        &mc_dims,
    )
    .into_iter()
    .filter(|p| p.verdict != Verdict::NotEvaluated)
    .map(|p| p.text)
    .collect();
    let no_termination = ranking_part(summary, &name("cart-pole-no-termination"));
    let no_termination_context = if no_termination.verdict == Verdict::NotEvaluated {
        Vec::new()
    } else {
        vec![no_termination.text]
    };
    vec![
        claim(
            "i",
            planner,
            "On mountain car and cart-pole the fleet target has the lowest median metric and \
             the highest success rate, and joint is the worst.",
            vec![
                ranking_part(summary, &name("mountain-car")),
                ranking_part(summary, &name("cart-pole")),
            ],
            no_termination_context,
        ),
        claim(
            "ii",
            planner,
            "The fleet target succeeds in at least 86% of the runs on mountain car and on \
             cart-pole.",
            vec![
                fleet_success_part(summary, &name("mountain-car")),
                fleet_success_part(summary, &name("cart-pole")),
            ],
            Vec::new(),
        ),
        claim(
            "iii",
            planner,
            "On the wind farm the fleet target ends closest to the optimum and joint near \
             current practice.",
            vec![wind_part(summary, &name("wind-farm"))],
            Vec::new(),
        ),
        claim(
            "iv",
            planner,
            "On mountain car the target's learned correlation with source A is clearly above \
             that with source B (fleet, mean over runs, every output dimension).",
            correlation_parts(
                summary.flat_target(&name("mountain-car"), TargetType::Fleet),
                &format!("{} fleet", name("mountain-car")),
                &mc_dims,
            ),
            icm_context,
        ),
        claim(
            "v",
            planner,
            "Sensitivity: fleet ≈ single at low source-A power, and fleet clearly best as \
             source A approaches the target.",
            sensitivity_parts(summary, &name("sensitivity")),
            Vec::new(),
        ),
        claim(
            "vi",
            planner,
            "ICM: performance similar to fleet, and fleet cheaper to fit.",
            icm_parts(summary, &name("icm")),
            Vec::new(),
        ),
    ]
}

/// The claims under every planner whose experiments have runs in `summary` (the paper
/// planner's always).
pub fn evaluate_all_claims(summary: &Summary) -> Vec<Claim> {
    Planner::ALL
        .into_iter()
        .filter(|&p| {
            p == Planner::Paper
                || summary
                    .experiments
                    .iter()
                    .any(|e| e.name.ends_with(p.suffix()))
        })
        .flat_map(|p| evaluate_claims(summary, p))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Names

/// Names of the transition models' outputs of a known benchmark ("Δposition", …), else
/// "dimension k".
pub fn output_dim_names(benchmark: &str) -> Vec<String> {
    let all = Experiment::all();
    let Some(case) = all
        .iter()
        .flat_map(|e| e.cases.iter())
        .find(|c| c.benchmark.name == benchmark)
    else {
        return Vec::new();
    };
    let Ok(fleet) = case.benchmark.fleet() else {
        return Vec::new();
    };
    fleet
        .target()
        .state_dims()
        .iter()
        .map(|d| match d.output {
            OutputKind::Delta => format!("Δ{}", d.name),
            OutputKind::Absolute => format!("next {}", d.name),
        })
        .collect()
}

fn dim_name(names: &[String], d: usize) -> String {
    names.get(d).cloned().unwrap_or(format!("dimension {d}"))
}

/// Labels of the fleet members: T, SA, SB for three, else T, S1, S2, ….
pub fn member_labels(m: usize) -> Vec<String> {
    if m == 3 {
        return vec!["T".into(), "SA".into(), "SB".into()];
    }
    (0..m)
        .map(|k| if k == 0 { "T".into() } else { format!("S{k}") })
        .collect()
}

/// The metric's axis label for an experiment or benchmark name.
fn metric_label(name: &str) -> String {
    let all = Experiment::all();
    let benchmark = all
        .iter()
        .find(|e| e.name == name)
        .and_then(|e| e.cases.first())
        .map(|c| &c.benchmark)
        .or_else(|| {
            all.iter()
                .flat_map(|e| e.cases.iter())
                .map(|c| &c.benchmark)
                .find(|b| b.name == name)
        });
    match benchmark {
        Some(b) if b.name == "wind-farm" => "final power (MW), higher is better".into(),
        Some(b) if b.name == "mountain-car" => "Σ_t ‖(x, v/0.07) − goal‖², lower is better".into(),
        Some(b) if b.name == "cart-pole" => {
            "Σ_t (x² + θ²), failed steps padded, lower is better".into()
        }
        Some(b) => match &b.metric {
            Metric::SumSquaredDistance { .. } => {
                "Σ squared distance to the goal, lower is better".into()
            }
            Metric::FinalValue { .. } => "final value, higher is better".into(),
        },
        None => "metric".into(),
    }
}

// ---------------------------------------------------------------------------------------------
// Figures

/// A figure written by the report.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Path relative to OUT (`figures/….svg`).
    pub file: String,
    /// One-line caption.
    pub caption: String,
    /// The experiment it belongs to (the paper planner's name for a figure of both planners).
    pub experiment: String,
    /// Whether it sets both planners side by side (shown with the experiment under both).
    pub both_planners: bool,
}

impl Figure {
    /// Whether the figure belongs in the section of experiment `name`.
    pub fn belongs_to(&self, name: &str) -> bool {
        self.experiment == name || (self.both_planners && self.experiment == base_name(name))
    }
}

/// An experiment's name without the planner suffix (`mountain-car-stable` → `mountain-car`).
pub fn base_name(name: &str) -> &str {
    name.strip_suffix(Planner::Stable.suffix()).unwrap_or(name)
}

/// What [`report_with`] does besides the tables.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// Write `OUT/figures/*.svg`.
    pub figures: bool,
    /// Recompute the best mountain-car run of each target type for the value-function figures
    /// (three runs of `fwpi::run` per planner, in parallel).
    pub value_contours: bool,
    /// Grid points per axis of the value-function figure.
    pub value_grid: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            figures: true,
            value_contours: true,
            value_grid: 100,
        }
    }
}

fn box_series(t: TargetType, s: &TargetStats, notes: Vec<String>) -> BoxSeries {
    BoxSeries {
        target: t,
        values: s.metrics.clone(),
        notes,
    }
}

fn success_note(s: &TargetStats) -> String {
    match s.success_rate {
        Some(r) => format!("{:.0}% success", 100.0 * r),
        None => format!("median {}", opt_num(s.median)),
    }
}

fn planner_title(planner: Planner) -> &'static str {
    match planner {
        Planner::Paper => "paper's planner",
        Planner::Stable => "stable planner",
    }
}

/// Writes every figure the data allow; returns them and the problems met.
pub fn write_figures(
    out: &Path,
    summary: &Summary,
    options: &ReportOptions,
) -> (Vec<Figure>, Vec<String>) {
    let mut figures_out = Vec::new();
    let mut warnings = Vec::new();
    let mut figure_errors = Vec::new();
    let dir = out.join("figures");
    if let Err(e) = std::fs::create_dir_all(&dir) {
        warnings.push(format!("creating {}: {e}", dir.display()));
        return (figures_out, warnings);
    }
    let mut emit = |result: Result<(), String>,
                    file: String,
                    caption: String,
                    exp: &str,
                    both_planners: bool| match result {
        Ok(()) => figures_out.push(Figure {
            file,
            caption,
            experiment: exp.to_string(),
            both_planners,
        }),
        Err(e) => figure_errors.push(e),
    };
    // The planners with runs of experiment `base`, and their experiments.
    let under_planners = |base: &str| -> Vec<(Planner, &ExperimentSummary)> {
        Planner::ALL
            .into_iter()
            .filter_map(|p| summary.experiment(&named(base, p)).map(|e| (p, e)))
            .collect()
    };

    // (a) Box plots of the flat benchmarks, one panel per planner.
    for name in [
        "mountain-car",
        "cart-pole",
        "cart-pole-no-termination",
        "wind-farm",
    ] {
        let wind = name == "wind-farm";
        let panels: Vec<BoxPanel> = under_planners(name)
            .into_iter()
            .filter_map(|(planner, e)| {
                let case = e.flat()?;
                let groups = case
                    .targets
                    .iter()
                    .map(|(t, s)| BoxGroup {
                        label: t.name().to_string(),
                        series: vec![box_series(
                            *t,
                            s,
                            vec![success_note(s), format!("n = {}", s.runs)],
                        )],
                    })
                    .collect();
                Some(BoxPanel {
                    title: planner_title(planner).into(),
                    x_label: "target type".into(),
                    y_label: metric_label(name),
                    groups,
                    ref_lines: if wind {
                        vec![
                            RefLine {
                                value: CURRENT_PRACTICE_MW,
                                label: format!("current practice {CURRENT_PRACTICE_MW} MW"),
                            },
                            RefLine {
                                value: OPTIMUM_MW,
                                label: format!("optimum {OPTIMUM_MW} MW"),
                            },
                        ]
                    } else {
                        Vec::new()
                    },
                    target_legend: false,
                    legend: Corner::LowerRight,
                })
            })
            .collect();
        if panels.is_empty() {
            continue;
        }
        let file = format!("figures/{name}_boxplot.svg");
        let title = format!("{name}: metric per target type");
        let width = 800 * panels.len() as u32;
        emit(
            figures::box_plots(&out.join(&file), &title, &panels, (width, 560)),
            file,
            format!(
                "{name}: box plots of the metric per target type under each planner, success \
                 rate above each box, every run a dot"
            ),
            name,
            true,
        );
    }

    // (b) Mean corr(G) of the fleet target, per planner.
    for base in ["mountain-car", "cart-pole", "wind-farm"] {
        for (planner, e) in under_planners(base) {
            let name = named(base, planner);
            let Some(c) = e
                .flat()
                .and_then(|c| c.target(TargetType::Fleet))
                .and_then(|s| s.mean_correlation.clone())
            else {
                continue;
            };
            let dims = output_dim_names(base);
            let maps: Vec<Heatmap> = c
                .iter()
                .enumerate()
                .map(|(d, m)| Heatmap {
                    title: dim_name(&dims, d),
                    labels: member_labels(m.len()),
                    values: m.clone(),
                })
                .collect();
            let runs = e
                .flat()
                .and_then(|c| c.target(TargetType::Fleet))
                .map_or(0, |s| s.runs);
            let file = format!("figures/{name}_correlation.svg");
            let width = 60 + 400 * maps.len() as u32 + 110;
            emit(
                figures::correlation_heatmaps(
                    &out.join(&file),
                    &format!("{name}: mean corr(G) of the fleet target over {runs} runs"),
                    &maps,
                    (width, 470),
                ),
                file,
                format!(
                    "{name}: mean learned correlation matrices of the fleet target, one per \
                     output dimension"
                ),
                &name,
                false,
            );
        }
    }

    // (c) Value functions of the best mountain-car runs, per planner.
    if options.value_contours {
        for (planner, e) in under_planners("mountain-car") {
            let Some(case) = e.flat() else { continue };
            let name = named("mountain-car", planner);
            let (panels, mut notes) = value_panels(&name, case, options.value_grid.max(2));
            warnings.append(&mut notes);
            if panels.is_empty() {
                continue;
            }
            let file = format!("figures/{name}_value.svg");
            let width = 520 * panels.len() as u32;
            emit(
                figures::value_contours(
                    &out.join(&file),
                    &format!(
                        "{name}: value function of the best run per target type ({})",
                        planner_title(planner)
                    ),
                    &panels,
                    (width.max(600), 500),
                ),
                file,
                format!(
                    "{name}: value-function mean of the best run of each target type, one \
                     colour scale (support points black, rollout red, goal ×)"
                ),
                &name,
                false,
            );
        }
    }

    // (d) Sensitivity, per planner.
    for (planner, e) in under_planners("sensitivity") {
        let name = named("sensitivity", planner);
        let targets: Vec<TargetType> = TARGET_ORDER
            .iter()
            .copied()
            .filter(|t| e.cases.iter().any(|c| c.target(*t).is_some()))
            .collect();
        let groups: Vec<BoxGroup> = e
            .cases
            .iter()
            .map(|c| BoxGroup {
                label: c.key.clone().unwrap_or_default(),
                series: targets
                    .iter()
                    .map(|t| match c.target(*t) {
                        Some(s) => box_series(*t, s, Vec::new()),
                        None => BoxSeries {
                            target: *t,
                            values: Vec::new(),
                            notes: Vec::new(),
                        },
                    })
                    .collect(),
            })
            .collect();
        let rates: Vec<RateSeries> = targets
            .iter()
            .map(|t| RateSeries {
                target: *t,
                rates: e
                    .cases
                    .iter()
                    .map(|c| c.target(*t).and_then(|s| s.success_rate))
                    .collect(),
            })
            .collect();
        let panel = BoxPanel {
            title: "metric".into(),
            x_label: "source A power".into(),
            y_label: metric_label("sensitivity"),
            groups,
            ref_lines: Vec::new(),
            target_legend: true,
            legend: Corner::UpperRight,
        };
        let file = format!("figures/{name}_boxplot.svg");
        let width = (300 + 90 * e.cases.len() as u32).max(700);
        emit(
            figures::sensitivity_plot(
                &out.join(&file),
                &format!(
                    "{name}: mountain car, target power 1.5e-3, source B 1e-4 ({})",
                    planner_title(planner)
                ),
                &panel,
                &rates,
                (width, 820),
            ),
            file,
            format!("{name}: metric per source-A power level and target type, success rate below"),
            &name,
            false,
        );
    }

    // (e) ICM against fleet, per planner.
    for (planner, e) in under_planners("icm") {
        let name = named("icm", planner);
        let panels: Vec<BoxPanel> = e
            .cases
            .iter()
            .map(|c| BoxPanel {
                title: c.key.clone().unwrap_or(c.benchmark.clone()),
                x_label: "target type".into(),
                y_label: metric_label(&c.benchmark),
                groups: c
                    .targets
                    .iter()
                    .map(|(t, s)| BoxGroup {
                        label: t.name().to_string(),
                        series: vec![box_series(
                            *t,
                            s,
                            vec![
                                success_note(s),
                                format!("fit {:.2} s", s.mean_fit_seconds),
                                format!("n = {}", s.runs),
                            ],
                        )],
                    })
                    .collect(),
                ref_lines: Vec::new(),
                target_legend: false,
                legend: Corner::UpperRight,
            })
            .collect();
        let file = format!("figures/{name}_boxplot.svg");
        let width = (560 * panels.len() as u32).max(600);
        emit(
            figures::box_plots(
                &out.join(&file),
                &format!(
                    "{name}: sparse fleet kernel against full-rank ICM ({})",
                    planner_title(planner)
                ),
                &panels,
                (width, 560),
            ),
            file,
            format!(
                "{name}: metric of fleet against icm per benchmark, success rate and mean fit \
                 seconds above each box"
            ),
            &name,
            false,
        );
    }

    // (f) Sample efficiency: success and median metric against the target's sample count.
    let efficiency = under_planners("sample-efficiency");
    for bench in ["mountain-car", "cart-pole"] {
        let mut success_lines = Vec::new();
        let mut median_lines = Vec::new();
        for (planner, e) in &efficiency {
            let cases: Vec<&CaseSummary> =
                e.cases.iter().filter(|c| c.benchmark == bench).collect();
            for t in TARGET_ORDER {
                if !cases.iter().any(|c| c.target(t).is_some()) {
                    continue;
                }
                let points = |f: &dyn Fn(&TargetStats) -> Option<f64>| -> Vec<(f64, Option<f64>)> {
                    cases
                        .iter()
                        .filter_map(|c| Some((c.level?, c.target(t).and_then(f))))
                        .collect()
                };
                let label = format!("{t}, {}", planner.name());
                let dashed = *planner == Planner::Paper;
                success_lines.push(figures::Line {
                    target: t,
                    label: label.clone(),
                    dashed,
                    points: points(&|s| s.success_rate.map(|r| 100.0 * r)),
                });
                median_lines.push(figures::Line {
                    target: t,
                    label,
                    dashed,
                    points: points(&|s| s.median),
                });
            }
        }
        if success_lines.is_empty() {
            continue;
        }
        let panels = [
            figures::LinePanel {
                title: "success".into(),
                x_label: "target samples".into(),
                y_label: "success (%)".into(),
                log_x: true,
                y_range: Some((-3.0, 103.0)),
                lines: success_lines,
                legend: Corner::LowerRight,
            },
            figures::LinePanel {
                title: "median metric".into(),
                x_label: "target samples".into(),
                y_label: metric_label(bench),
                log_x: true,
                y_range: None,
                lines: median_lines,
                legend: Corner::UpperRight,
            },
        ];
        let file = format!("figures/sample-efficiency_{bench}.svg");
        emit(
            figures::line_charts(
                &out.join(&file),
                &format!(
                    "{bench}: success and median metric against the target's samples (solid: \
                     stable planner, dashed: paper's planner)"
                ),
                &panels,
                (1500, 560),
            ),
            file,
            format!(
                "{bench}: success rate and median metric against the target's sample count, per \
                 target type and planner"
            ),
            "sample-efficiency",
            true,
        );
    }
    warnings.append(&mut figure_errors);
    (figures_out, warnings)
}

/// Recomputes the best run of each target type of a mountain-car case of experiment `name` and
/// predicts its value mean on an n × n grid over the support box.
fn value_panels(name: &str, case: &CaseSummary, n: usize) -> (Vec<ValuePanel>, Vec<String>) {
    let Ok(exp) = Experiment::by_name(name) else {
        return (
            Vec::new(),
            vec![format!("{name} is not a known experiment")],
        );
    };
    let jobs: Vec<(TargetType, u64, f64)> = case
        .targets
        .iter()
        .filter_map(|(t, s)| Some((*t, s.best_seed?, s.best_metric?)))
        .collect();
    let results: Vec<Result<(ValuePanel, Option<String>), String>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .map(|&(t, seed, metric)| {
                let exp = &exp;
                scope.spawn(move || value_panel(exp, t, seed, metric, n))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("value-function run panicked".into()))
            })
            .collect()
    });
    let mut panels = Vec::new();
    let mut notes = Vec::new();
    for ((t, seed, _), r) in jobs.iter().zip(results) {
        match r {
            Ok((p, note)) => {
                panels.push(p);
                notes.extend(note);
            }
            Err(e) => notes.push(format!("value function of {name} {t} seed {seed}: {e}")),
        }
    }
    (panels, notes)
}

fn value_panel(
    exp: &Experiment,
    target: TargetType,
    seed: u64,
    recorded_metric: f64,
    n: usize,
) -> Result<(ValuePanel, Option<String>), String> {
    let case = exp.cases.first().ok_or("the experiment has no case")?;
    let run = fwpi::run(&exp.name, case, target, seed).map_err(|e| e.to_string())?;
    let fleet = case.benchmark.fleet().map_err(|e| e.to_string())?;
    let env = fleet.target();
    let bounds = case.benchmark.support.bounds_for(env);
    if bounds.len() < 2 {
        return Err("fewer than two state dimensions".into());
    }
    let grid = fwpi::value_grid(&bounds, n);
    let gp = run.agent.policy.value_gp().map_err(|e| e.to_string())?;
    let prediction = gp.predict(grid.as_ref()).map_err(|e| e.to_string())?;
    let support = gp.support();
    let episode = fwpi::rollout(
        &run.agent,
        env,
        run.record.start_state.clone(),
        case.benchmark.max_steps,
    )
    .map_err(|e| e.to_string())?;
    let goal = match &case.benchmark.metric {
        Metric::SumSquaredDistance { dims, goal, .. } if dims[..] == [0, 1] => {
            Some((goal[0], goal[1]))
        }
        _ => None,
    };
    let same = (run.record.metric - recorded_metric).abs() <= 1e-9 * recorded_metric.abs().max(1.0);
    let note = (!same).then(|| {
        format!(
            "the recomputed {} {target} seed {seed} has metric {} against {} recorded: \
             fwpi changed since the run was recorded, or the study used another configuration \
             (the value-function figure shows the recomputed run)",
            exp.name,
            num(run.record.metric),
            num(recorded_metric)
        )
    });
    Ok((
        ValuePanel {
            title: format!(
                "{target}, seed {seed}: metric {}, mean var {}",
                num(run.record.metric),
                figures::short_number(run.record.value_mean_variance)
            ),
            x_label: "position".into(),
            y_label: "velocity / 0.07".into(),
            x: (0..n).map(|k| grid[(k, 0)]).collect(),
            y: (0..n).map(|k| grid[(k * n, 1)]).collect(),
            values: prediction.mean,
            support: (0..support.nrows())
                .map(|i| (support[(i, 0)], support[(i, 1)]))
                .collect(),
            trajectory: episode.states.iter().map(|s| (s[0], s[1])).collect(),
            goal,
        },
        note,
    ))
}

// ---------------------------------------------------------------------------------------------
// Markdown

fn paper_success(benchmark: &str, t: TargetType) -> Option<f64> {
    let b = if benchmark == "cart-pole-no-termination" {
        "cart-pole"
    } else {
        benchmark
    };
    PAPER_SUCCESS
        .iter()
        .find(|(name, _)| *name == b)
        .and_then(|(_, rates)| rates.iter().find(|(k, _)| *k == t).map(|(_, r)| *r))
}

fn duration(seconds: f64) -> String {
    if seconds >= 3600.0 {
        format!(
            "{:.0} h {:02.0} min",
            (seconds / 3600.0).floor(),
            (seconds % 3600.0) / 60.0
        )
    } else if seconds >= 60.0 {
        format!("{:.1} min", seconds / 60.0)
    } else {
        format!("{seconds:.1} s")
    }
}

fn correlation_cell(s: &TargetStats, dims: &[String]) -> String {
    match s.target_row() {
        None => "—".into(),
        Some(rows) => rows
            .iter()
            .enumerate()
            .map(|(d, row)| {
                let values: Vec<String> = row.iter().map(|v| fixed2(*v)).collect();
                format!("{} [{}]", dim_name(dims, d), values.join(", "))
            })
            .collect::<Vec<_>>()
            .join("<br>"),
    }
}

fn runs_cell(s: &TargetStats) -> String {
    match s.expected_runs {
        Some(e) if e != s.runs => format!("{} of {e}", s.runs),
        _ => s.runs.to_string(),
    }
}

fn metric_cell(s: &TargetStats) -> String {
    match (s.median, s.q1, s.q3) {
        (Some(m), Some(a), Some(b)) => format!("{} [{}, {}]", num(m), num(a), num(b)),
        _ => "—".into(),
    }
}

fn success_cell(s: &TargetStats) -> String {
    match (s.success_rate, s.successes) {
        (Some(r), Some(k)) => format!("{:.0}% ({k}/{})", 100.0 * r, s.runs),
        _ => "—".into(),
    }
}

/// The table of one experiment: a row per case and target type.
fn targets_table(md: &mut String, e: &ExperimentSummary) {
    let key_header = match e.nesting {
        Nesting::Flat => None,
        Nesting::Level => Some("source A power"),
        Nesting::Benchmark => Some("benchmark"),
        Nesting::BenchmarkLevel => Some("benchmark, target samples"),
    };
    let show_paper = e.cases.iter().any(|c| {
        c.targets
            .iter()
            .any(|(t, _)| paper_success(&c.benchmark, *t).is_some())
    }) && e.nesting == Nesting::Flat;
    let mut header = Vec::new();
    if let Some(k) = key_header {
        header.push(k.to_string());
    }
    header.extend(["target", "runs", "median metric [q1, q3]", "success"].map(String::from));
    if show_paper {
        header.push("paper success".into());
    }
    header.extend(
        [
            "mean corr(G) row of T",
            "mean seconds (fit / PI)",
            "PI converged",
            "ρ(γP) ≥ 1",
            "negative values",
            "diverged",
        ]
        .map(String::from),
    );
    let _ = writeln!(md, "| {} |", header.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for c in &e.cases {
        let dims = output_dim_names(&c.benchmark);
        for (t, s) in &c.targets {
            let mut row = Vec::new();
            if key_header.is_some() {
                row.push(match (e.nesting, c.level) {
                    // Source A's power as a fraction of the target's (1.5e-3).
                    (Nesting::Level, Some(l)) => format!(
                        "{} (A/T {:.2})",
                        c.key.clone().unwrap_or_default(),
                        l / TARGET_POWER
                    ),
                    _ => c.key.clone().unwrap_or_default(),
                });
            }
            row.push(t.name().to_string());
            row.push(runs_cell(s));
            row.push(metric_cell(s));
            row.push(success_cell(s));
            if show_paper {
                row.push(pct(paper_success(&c.benchmark, *t)));
            }
            row.push(correlation_cell(s, &dims));
            row.push(format!(
                "{:.1} ({:.2} / {:.1})",
                s.mean_seconds, s.mean_fit_seconds, s.mean_policy_iteration_seconds
            ));
            row.push(format!("{:.0}%", 100.0 * s.converged_rate));
            row.push(format!("{:.0}%", 100.0 * s.contraction_violated_rate));
            row.push(format!("{:.0}%", 100.0 * s.negative_values_rate));
            row.push(format!("{:.0}%", 100.0 * s.diverged_rate));
            let _ = writeln!(md, "| {} |", row.join(" | "));
        }
    }
    md.push('\n');
}

/// Success per target type (columns) against the target's sample count (rows), per benchmark.
fn efficiency_table(md: &mut String, e: &ExperimentSummary) {
    let targets: Vec<TargetType> = TARGET_ORDER
        .into_iter()
        .filter(|t| e.cases.iter().any(|c| c.target(*t).is_some()))
        .collect();
    let _ = writeln!(
        md,
        "Success (median metric) against the target's samples:\n\n| benchmark | target samples | {} |\n|---|---|{}",
        targets
            .iter()
            .map(|t| t.name())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(targets.len())
    );
    for c in &e.cases {
        let cells: Vec<String> = targets
            .iter()
            .map(|t| {
                c.target(*t).map_or("—".into(), |s| {
                    format!("{} ({})", pct(s.success_rate), opt_num(s.median))
                })
            })
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            c.benchmark,
            c.level.map_or("—".into(), level_label),
            cells.join(" | ")
        );
    }
    md.push('\n');
}

/// At most four decimals, trailing zeros dropped (0.6, 0.0929, 1000).
fn plain(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// What the stable planner sets per benchmark, and how the planners' iterations ended.
fn stable_planner_section(md: &mut String, summary: &Summary) {
    let _ = writeln!(md, "## The stable planner\n");
    let _ = writeln!(
        md,
        "fwpi's own planner, beside the paper's: the same GP value function, closed-form \
         evaluation and greedy improvement, set up so that γP stays a contraction. Its constants \
         were chosen on seeds 100–149; the study reports seeds 0–49. A grid draws nothing where \
         the Latin hypercube draws its permutations, so under the two planners a seed gives \
         different transition batches (drawn the same way): the planners are compared on \
         independent draws.\n"
    );
    let _ = writeln!(
        md,
        "| benchmark | support | value GP (held) | noise | action held | goal states | iterations |\n|---|---|---|---|---|---|---|"
    );
    for (bench, plan) in [
        ("mountain-car", StablePlanner::mountain_car()),
        ("cart-pole", StablePlanner::cart_pole()),
        ("wind-farm", StablePlanner::wind_farm()),
    ] {
        let pi = &plan.policy_iteration;
        let gp = match &pi.value_gp.hyperparameters {
            fwpi::gprl::ValueHyperparameters::Fixed {
                signal_variance,
                lengthscales,
            } => {
                let ls = match lengthscales {
                    fwpi::gprl::LengthScales::Absolute(l) => l.clone(),
                    fwpi::gprl::LengthScales::BoxFraction(l) => l.clone(),
                };
                format!(
                    "c² = {signal_variance}, λ = ({})",
                    ls.iter().map(|&l| plain(l)).collect::<Vec<_>>().join(", ")
                )
            }
            other => format!("{other:?}"),
        };
        let bounds = plan
            .support
            .bounds
            .as_ref()
            .map_or(" in the env's box".into(), |b| {
                format!(
                    " in ({})",
                    b.iter()
                        .map(|(lo, hi)| format!("{lo}…{hi}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            });
        let _ = writeln!(
            md,
            "| {bench} | {}{bounds} | {gp} | {} | {} | {} | ≤ {}, until the policy is unchanged |",
            plan.support.design.label(),
            pi.value_gp.noise_variance,
            match pi.action_repeat {
                1 => "1 step".to_string(),
                k => format!("{k} steps"),
            },
            match plan.goal {
                fwpi::GoalInPlanning::Absorbing => "absorbing at R_max/(1 − γ)",
                fwpi::GoalInPlanning::Ignore => "as the paper planner",
            },
            pi.max_iterations
        );
    }
    let _ = writeln!(
        md,
        "\nHow policy iteration ended, per experiment (all target types): converged before the \
         cap, ρ(γP) < 1 at the last iteration, no negative support value (every reward is ≥ 0), \
         and all three; for the runs with a negative value, how deep it goes: the median over \
         those runs of −(smallest support value)/(largest).\n"
    );
    let _ = writeln!(
        md,
        "| experiment | runs | converged | ρ(γP) < 1 | no negative values | all three | depth of the negative values |\n|---|---|---|---|---|---|---|"
    );
    for e in &summary.experiments {
        let stats: Vec<&TargetStats> = e
            .cases
            .iter()
            .flat_map(|c| c.targets.iter().map(|(_, s)| s))
            .collect();
        let runs: usize = stats.iter().map(|s| s.runs).sum();
        if runs == 0 {
            continue;
        }
        let share = |f: fn(&TargetStats) -> f64| {
            stats.iter().map(|s| f(s) * s.runs as f64).sum::<f64>() / runs as f64
        };
        let depths: Vec<f64> = stats
            .iter()
            .flat_map(|s| s.negative_depths.iter().copied())
            .collect();
        let _ = writeln!(
            md,
            "| {} | {runs} | {:.0}% | {:.0}% | {:.0}% | {:.0}% | {} |",
            e.name,
            100.0 * share(|s| s.converged_rate),
            100.0 * (1.0 - share(|s| s.contraction_violated_rate)),
            100.0 * (1.0 - share(|s| s.negative_values_rate)),
            100.0 * share(|s| s.healthy_rate),
            quartiles(&depths).map_or("—".into(), |q| format!("{:.1}%", 100.0 * q.median))
        );
    }
    md.push('\n');
}

fn render(
    summary: &Summary,
    claims: &[Claim],
    loaded: &Loaded,
    study: Option<&Study>,
    figures: &[Figure],
    warnings: &[String],
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# fwpi: reproduction report\n");
    let _ = writeln!(
        md,
        "Fleet Control using Coregionalized Gaussian Process Policy Iteration, reimplemented in \
         Rust. Generated by `cargo xtask report` from {} run records in {} files ({} duplicate \
         records dropped, {} unreadable lines skipped).\n",
        summary.records,
        loaded.files.len(),
        loaded.duplicates,
        loaded.skipped_lines.len()
    );
    match study {
        Some(s) if !s.invocations.is_empty() => {
            let _ = writeln!(
                md,
                "Wall time {} over {} invocation(s) of `cargo xtask reproduce` (summed; shards \
                 run elsewhere add up too), threads: {}.{}\n",
                duration(s.wall_seconds().unwrap_or(0.0)),
                s.invocations.len(),
                s.threads().map_or("unknown".into(), |t| t.to_string()),
                if s.quick() {
                    " **Quick study** (two seeds per case): the numbers are a first look, not the \
                     study."
                } else {
                    ""
                }
            );
        }
        _ => {
            let _ = writeln!(md, "Wall time and threads: unknown (no `study.json`).\n");
        }
    }
    if !loaded.failures.is_empty() {
        let _ = writeln!(
            md,
            "{} run(s) failed and never produced a record:\n",
            loaded.failures.len()
        );
        for (k, e) in &loaded.failures {
            let _ = writeln!(md, "- `{k}`: {e}");
        }
        md.push('\n');
    }

    // Against the paper.
    let _ = writeln!(md, "## Against the paper\n");
    let _ = writeln!(
        md,
        "fwpi runs every experiment under two planners: the **paper's planner** (GP policy \
         iteration as the paper has it: Latin-hypercube support, the value GP refitted by evidence \
         maximisation after every evaluation) and fwpi's **stable planner** (grid support, held \
         value-GP hyperparameters, convergence by an unchanged policy, held actions; its \
         constants were chosen on seeds 100–149, the study reports seeds 0–49; see \"The stable \
         planner\" below). The transition models are fitted the same way under both.\n"
    );
    let _ = writeln!(
        md,
        "### Success rates: the paper, and fwpi under each planner\n"
    );
    let _ = writeln!(
        md,
        "| experiment | target | the paper | paper's planner | stable planner |\n|---|---|---|---|---|"
    );
    let success_of = |name: &str, t: TargetType| {
        summary.flat_target(name, t).map_or("—".into(), |s| {
            format!("{} (median {})", pct(s.success_rate), opt_num(s.median))
        })
    };
    for name in ["mountain-car", "cart-pole", "cart-pole-no-termination"] {
        for t in [TargetType::Joint, TargetType::Single, TargetType::Fleet] {
            let stable = if name == "cart-pole-no-termination" {
                "— (no such variant)".to_string()
            } else {
                success_of(&named(name, Planner::Stable), t)
            };
            let _ = writeln!(
                md,
                "| {name} | {t} | {} | {} | {stable} |",
                pct(paper_success(name, t)),
                success_of(name, t),
            );
        }
    }
    let _ = writeln!(
        md,
        "\nThe paper's cart-pole is GPRL without absorbing failure states; both of our variants \
         are set beside it.\n"
    );
    let _ = writeln!(md, "### Wind farm: median final power (MW)\n");
    let _ = writeln!(
        md,
        "Current practice {CURRENT_PRACTICE_MW} MW, optimum {OPTIMUM_MW} MW; the paper: fleet \
         close to the optimum, joint close to current practice.\n"
    );
    let _ = writeln!(
        md,
        "| target | paper's planner | stable planner |\n|---|---|---|"
    );
    let power_of = |name: &str, t: TargetType| {
        summary
            .flat_target(name, t)
            .and_then(|s| s.median)
            .map_or("—".into(), |m| format!("{m:.5}"))
    };
    for t in [
        TargetType::Joint,
        TargetType::Single,
        TargetType::Fleet,
        TargetType::Oracle,
    ] {
        let (paper, stable) = if t == TargetType::Oracle {
            let oracle = |p: Planner| {
                summary
                    .experiment(&named("oracle", p))
                    .and_then(|e| e.case("wind-farm"))
                    .and_then(|c| c.target(t))
                    .and_then(|s| s.median)
                    .map_or("—".into(), |m| format!("{m:.5}"))
            };
            (oracle(Planner::Paper), oracle(Planner::Stable))
        } else {
            (
                power_of("wind-farm", t),
                power_of(&named("wind-farm", Planner::Stable), t),
            )
        };
        let _ = writeln!(md, "| {t} | {paper} | {stable} |");
    }
    md.push('\n');
    let _ = writeln!(
        md,
        "### Mean predictive variance of the value GP (mountain car)\n"
    );
    let _ = writeln!(
        md,
        "Over a 100 × 100 grid of the support box. The paper reports it for its best runs \
         (labelled \"std\"); ours: the best run (lowest metric) of each target type, and the \
         mean over all runs.\n"
    );
    let _ = writeln!(
        md,
        "| target | paper \"std\" | paper's planner: best run (seed, metric) | mean over runs | stable planner: best run (seed, metric) | mean over runs |\n|---|---|---|---|---|---|"
    );
    for (t, paper) in PAPER_VALUE_VARIANCE {
        let cells: Vec<String> = Planner::ALL
            .into_iter()
            .flat_map(|p| {
                let s = summary.flat_target(&named("mountain-car", p), t);
                [
                    s.and_then(|s| {
                        Some(format!(
                            "{} (seed {}, {})",
                            figures::short_number(s.best_value_mean_variance?),
                            s.best_seed?,
                            num(s.best_metric?)
                        ))
                    })
                    .unwrap_or("—".into()),
                    s.and_then(|s| s.mean_value_mean_variance)
                        .map_or("—".into(), figures::short_number),
                ]
            })
            .collect();
        let _ = writeln!(md, "| {t} | {paper:.0} | {} |", cells.join(" | "));
    }
    md.push('\n');
    let _ = writeln!(
        md,
        "### The reference implementation (Python, GPy 1.15, numpy 2) on this machine type, seeds 1–8\n"
    );
    let _ = writeln!(md, "For context (from the design notes, experiments.md):\n");
    md.push_str(REFERENCE_TABLE);
    md.push('\n');

    // Claims.
    let _ = writeln!(md, "## Qualitative claims\n");
    let _ = writeln!(
        md,
        "Each claim is checked from our data; thresholds: \"similar\" = success rates within {:.0} \
         points and medians within {:.0}% of the larger; \"clearly above\" (correlations) = by at \
         least {CLEAR_CORRELATION}; \"clearly best\" = best median, success ≥ the others', and \
         ahead by ≥ {:.0} success points or ≥ {:.0}% in median.\n",
        100.0 * SIMILAR_SUCCESS,
        100.0 * SIMILAR_MEDIAN,
        100.0 * CLEAR_SUCCESS,
        100.0 * CLEAR_MEDIAN
    );
    for planner in Planner::ALL {
        let of: Vec<&Claim> = claims.iter().filter(|c| c.planner == planner).collect();
        if of.is_empty() {
            continue;
        }
        let _ = writeln!(
            md,
            "### Under the {} (experiments {})\n",
            planner_title(planner),
            [
                "mountain-car",
                "cart-pole",
                "wind-farm",
                "sensitivity",
                "icm"
            ]
            .map(|b| format!("`{}`", named(b, planner)))
            .join(", ")
        );
        for c in of {
            let _ = writeln!(
                md,
                "- **({}) {}** — {}",
                c.id,
                c.verdict.word(),
                c.statement
            );
            for line in &c.evidence {
                let _ = writeln!(md, "  - {line}");
            }
            if let Some(d) = &c.disagreement {
                let _ = writeln!(md, "  - {d}");
            }
        }
        md.push('\n');
    }

    // The stable planner.
    stable_planner_section(&mut md, summary);

    // Experiments.
    let _ = writeln!(md, "## Experiments\n");
    for def in Experiment::all() {
        if summary.experiment(&def.name).is_none() {
            let _ = writeln!(
                md,
                "### {}\n\n{}. No runs recorded: skipped.\n",
                def.name, def.description
            );
        }
    }
    for e in &summary.experiments {
        let _ = writeln!(md, "### {}\n", e.name);
        if let Some(d) = &e.description {
            let _ = writeln!(md, "{d}. ");
        }
        let metric = if e.nesting == Nesting::Benchmark {
            e.cases
                .iter()
                .map(|c| format!("{} {}", c.benchmark, metric_label(&c.benchmark)))
                .collect::<Vec<_>>()
                .join("; ")
        } else {
            metric_label(&e.name)
        };
        let _ = writeln!(md, "{} runs; metric: {metric}.\n", e.runs);
        targets_table(&mut md, e);
        if base_name(&e.name) == "sample-efficiency" {
            efficiency_table(&mut md, e);
        }
        if base_name(&e.name) == "wind-farm"
            && let Some(c) = e.flat()
        {
            let _ = writeln!(
                md,
                "Median final power against current practice ({CURRENT_PRACTICE_MW} MW, both yaws \
                 0) and the optimum ({OPTIMUM_MW} MW at (±29°, 0°)):\n"
            );
            let _ = writeln!(
                md,
                "| target | median (MW) | gain over current practice | share of the attainable gain | gap to optimum |\n|---|---|---|---|---|"
            );
            for (t, s) in &c.targets {
                if let Some(m) = s.median {
                    let _ = writeln!(
                        md,
                        "| {t} | {m:.4} | {:+.4} MW ({:+.2}%) | {:.0}% | {:.4} MW |",
                        m - CURRENT_PRACTICE_MW,
                        100.0 * (m - CURRENT_PRACTICE_MW) / CURRENT_PRACTICE_MW,
                        100.0 * (m - CURRENT_PRACTICE_MW) / (OPTIMUM_MW - CURRENT_PRACTICE_MW),
                        OPTIMUM_MW - m
                    );
                }
            }
            md.push('\n');
        }
        for f in figures.iter().filter(|f| f.belongs_to(&e.name)) {
            let _ = writeln!(md, "![{}]({})\n", f.caption, f.file);
        }
    }

    // Deviations.
    let _ = writeln!(md, "## Deviations\n");
    for d in DEVIATIONS {
        let _ = writeln!(md, "- {d}");
    }
    let warm: Vec<String> = Experiment::all()
        .into_iter()
        .filter(|e| {
            e.cases
                .iter()
                .any(|c| c.benchmark.learn.policy_iteration.value_gp.warm_start)
        })
        .map(|e| e.name)
        .collect();
    if !warm.is_empty() {
        let _ = writeln!(
            md,
            "- Value-GP refits start from the previous iteration's hyperparameters (the first \
             from c² = 1, λ = 1 as the reference) in: {}.",
            warm.join(", ")
        );
    }
    md.push('\n');

    // Timing.
    let _ = writeln!(md, "## Timing\n");
    let _ = writeln!(
        md,
        "| experiment | target | runs | mean seconds | total seconds | mean fit seconds | mean PI seconds |\n|---|---|---|---|---|---|---|"
    );
    for e in &summary.experiments {
        for t in TARGET_ORDER {
            let stats: Vec<&TargetStats> = e.cases.iter().filter_map(|c| c.target(t)).collect();
            let runs: usize = stats.iter().map(|s| s.runs).sum();
            if runs == 0 {
                continue;
            }
            let weighted = |f: fn(&TargetStats) -> f64| {
                stats.iter().map(|s| f(s) * s.runs as f64).sum::<f64>() / runs as f64
            };
            let total: f64 = stats.iter().map(|s| s.total_seconds).sum();
            let _ = writeln!(
                md,
                "| {} | {t} | {runs} | {:.1} | {:.0} | {:.2} | {:.1} |",
                e.name,
                total / runs as f64,
                total,
                weighted(|s| s.mean_fit_seconds),
                weighted(|s| s.mean_policy_iteration_seconds)
            );
        }
    }
    let total: f64 = summary
        .experiments
        .iter()
        .flat_map(|e| e.cases.iter().flat_map(|c| c.targets.iter()))
        .map(|(_, s)| s.total_seconds)
        .sum();
    let _ = writeln!(
        md,
        "\nSum of the runs' wall seconds: {total:.0} s ({}).\n",
        duration(total)
    );
    if let Some(s) = study
        && !s.invocations.is_empty()
    {
        let _ = writeln!(
            md,
            "| invocation | wall time | threads | runs done | failed | quick | shard | experiments |\n|---|---|---|---|---|---|---|---|"
        );
        for (k, i) in s.invocations.iter().enumerate() {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                k + 1,
                duration(i.wall_seconds),
                i.threads,
                i.runs_done,
                i.runs_failed,
                if i.quick { "yes" } else { "no" },
                i.shard.clone().unwrap_or("—".into()),
                i.experiments.join(", ")
            );
        }
        md.push('\n');
    }

    // Figures.
    let _ = writeln!(md, "## Figures\n");
    if figures.is_empty() {
        let _ = writeln!(md, "None written.\n");
    }
    for f in figures {
        let _ = writeln!(md, "- [{}]({}): {}", f.file, f.file, f.caption);
    }
    if !warnings.is_empty() || !loaded.skipped_lines.is_empty() {
        let _ = writeln!(md, "\n## Notes\n");
        for w in warnings {
            let _ = writeln!(md, "- {w}");
        }
        for l in &loaded.skipped_lines {
            let _ = writeln!(md, "- unreadable line skipped: {l}");
        }
    }
    md
}

// ---------------------------------------------------------------------------------------------
// Entry points

/// What [`report`] wrote.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// `OUT/report.md`.
    pub report: PathBuf,
    /// `OUT/summary.json`.
    pub summary: PathBuf,
    /// The figures written.
    pub figures: Vec<PathBuf>,
    /// Unique records read.
    pub records: usize,
    /// Records dropped as duplicates.
    pub duplicates: usize,
    /// Problems met (unreadable lines, figures that failed, recomputed runs that differ).
    pub warnings: Vec<String>,
    /// The claims as evaluated.
    pub claims: Vec<Claim>,
}

impl std::fmt::Display for ReportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} and {} ({} records, {} duplicates dropped, {} figures",
            self.report.display(),
            self.summary.display(),
            self.records,
            self.duplicates,
            self.figures.len()
        )?;
        if !self.warnings.is_empty() {
            write!(f, ", {} warnings", self.warnings.len())?;
        }
        let count = |v: Verdict| self.claims.iter().filter(|c| c.verdict == v).count();
        write!(
            f,
            "); the paper's claims: {} yes, {} no, {} not evaluated",
            count(Verdict::Yes),
            count(Verdict::No),
            count(Verdict::NotEvaluated)
        )
    }
}

/// Writes `OUT/summary.json`, `OUT/figures/*.svg` and `OUT/report.md` from the runs in `out`.
pub fn report(out: &Path) -> Result<ReportSummary, String> {
    report_with(out, &ReportOptions::default())
}

/// [`report`] with options (e.g. without recomputing the value-function runs).
pub fn report_with(out: &Path, options: &ReportOptions) -> Result<ReportSummary, String> {
    let loaded = load_records(out)?;
    let mut warnings: Vec<String> = Vec::new();
    let study = match load_study(out) {
        Ok(s) => s,
        Err(e) => {
            warnings.push(format!("study files ignored: {e}"));
            None
        }
    };
    let summary = summarise(&loaded.records, study.as_ref());
    let claims = evaluate_all_claims(&summary);

    let (figures, mut figure_warnings) = if options.figures {
        write_figures(out, &summary, options)
    } else {
        (Vec::new(), Vec::new())
    };
    warnings.append(&mut figure_warnings);

    let mut json = summary.to_json();
    if let Value::Object(m) = &mut json {
        m.insert("records".into(), json!(loaded.records.len()));
        m.insert("duplicates".into(), json!(loaded.duplicates));
        m.insert("failures".into(), json!(loaded.failures));
        m.insert(
            "claims".into(),
            serde_json::to_value(&claims).unwrap_or(Value::Null),
        );
    }
    let summary_path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
    std::fs::write(&summary_path, text + "\n")
        .map_err(|e| format!("writing {}: {e}", summary_path.display()))?;

    let md = render(
        &summary,
        &claims,
        &loaded,
        study.as_ref(),
        &figures,
        &warnings,
    );
    let report_path = out.join("report.md");
    std::fs::write(&report_path, md)
        .map_err(|e| format!("writing {}: {e}", report_path.display()))?;
    warnings.extend(
        loaded
            .skipped_lines
            .iter()
            .map(|l| format!("unreadable line skipped: {l}")),
    );
    Ok(ReportSummary {
        report: report_path,
        summary: summary_path,
        figures: figures.iter().map(|f| out.join(&f.file)).collect(),
        records: loaded.records.len(),
        duplicates: loaded.duplicates,
        warnings,
        claims,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numpy_linear_quantiles() {
        // numpy.quantile([1, 2, 3, 4], [0.25, 0.5, 0.75]) = [1.75, 2.5, 3.25]
        let q = quartiles(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!((q.q1, q.median, q.q3), (1.75, 2.5, 3.25));
        assert_eq!(quartiles(&[]), None);
    }

    #[test]
    fn level_labels() {
        let labels: Vec<String> = (0..=10)
            .map(|i| level_label((5 + i) as f64 * 1e-4))
            .collect();
        assert_eq!(labels[0], "5e-4");
        assert_eq!(labels[5], "1e-3");
        assert_eq!(labels[6], "1.1e-3");
        assert_eq!(labels[10], "1.5e-3");
    }
}
