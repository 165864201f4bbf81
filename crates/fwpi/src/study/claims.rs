//! The paper's qualitative claims (i)–(vi), checked against a [`Summary`].
//!
//! Each claim is made of parts; a claim holds (YES) iff every part holds, fails (NO) if any part
//! fails, and is not evaluated otherwise. The thresholds that make "similar", "clearly above" and
//! "clearly best" precise are the constants below.

use serde::Serialize;

use super::format::{num, pct};
use super::labels::output_dim_names;
use super::paper::{PAPER_FLEET_SUCCESS, wind_reference};
use super::summary::{CaseSummary, Summary, TargetStats};
use crate::TargetType;
use crate::model::ModelKind;
use crate::{BenchmarkName, ExperimentName, Planner};

/// Claim thresholds: "similar" success rates differ by at most this (fraction of runs) …
pub const SIMILAR_SUCCESS: f64 = 0.10;
/// … and "similar" medians by at most this fraction of the larger one.
pub const SIMILAR_MEDIAN: f64 = 0.20;
/// "Clearly above" for correlations: by at least this much.
pub const CLEAR_CORRELATION: f64 = 0.10;
/// "Clearly best": success at least this much above every other target type, or the median
/// better than the runner-up's by at least [`CLEAR_MEDIAN`] of the larger one.
pub const CLEAR_SUCCESS: f64 = 0.10;
/// See [`CLEAR_SUCCESS`].
pub const CLEAR_MEDIAN: f64 = 0.20;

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
    /// As the report prints it: YES, NO, NOT EVALUATED.
    pub fn word(self) -> &'static str {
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

/// Median and success of the three baselines of a case, or what is missing.
fn baselines(case: &CaseSummary) -> Result<[(TargetType, f64, Option<f64>); 3], String> {
    let mut out = [(TargetType::Learned(ModelKind::Joint), 0.0, None); 3];
    let mut missing = Vec::new();
    for (k, t) in [
        TargetType::Learned(ModelKind::Joint),
        TargetType::Learned(ModelKind::Single),
        TargetType::Learned(ModelKind::Fleet),
    ]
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
    let stats = summary.flat_target(experiment, TargetType::Learned(ModelKind::Fleet));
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
    let reference = wind_reference();
    let (current_practice_mw, optimum_mw) = (reference.current_practice_mw, reference.optimum_mw);
    let Some(case) = summary.experiment(experiment).and_then(|e| e.flat()) else {
        return Part::missing(format!("{experiment}: no runs"));
    };
    let [(_, mj, _), (_, ms, _), (_, mf, _)] = match baselines(case) {
        Ok(b) => b,
        Err(m) => return Part::missing(format!("{experiment}: {m}")),
    };
    let d = |m: f64| (m - optimum_mw).abs();
    let fleet_closest = d(mf) < d(ms) && d(mf) < d(mj);
    let joint_near_practice = (mj - current_practice_mw).abs() <= d(mj);
    let mut failures = Vec::new();
    if !fleet_closest {
        failures.push(format!(
            "on the wind farm fleet's median final power ({} MW) is not the closest to the \
             optimum {optimum_mw} MW (single {}, joint {})",
            num(mf),
            num(ms),
            num(mj)
        ));
    }
    if !joint_near_practice {
        failures.push(format!(
            "joint's median ({} MW) is closer to the optimum than to current practice \
             ({current_practice_mw} MW)",
            num(mj)
        ));
    }
    Part::checked(
        format!(
            "{experiment} median final power: joint {} MW, single {} MW, fleet {} MW (current \
             practice {current_practice_mw}, optimum {optimum_mw}) — fleet closest to the \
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
    for bench in [BenchmarkName::MountainCar, BenchmarkName::CartPole] {
        let case = e.case(bench.name());
        let (Some(f), Some(i)) = (
            case.and_then(|c| c.target(TargetType::Learned(ModelKind::Fleet))),
            case.and_then(|c| c.target(TargetType::Learned(ModelKind::Icm))),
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
    let name = |e: ExperimentName| e.under(planner);
    let mc_dims = output_dim_names(BenchmarkName::MountainCar);
    let icm_mc = summary
        .experiment(&name(ExperimentName::Icm))
        .and_then(|e| e.case(BenchmarkName::MountainCar.name()))
        .and_then(|c| c.target(TargetType::Learned(ModelKind::Icm)));
    let icm_context: Vec<String> = correlation_parts(
        icm_mc,
        &format!("icm target ({} experiment)", name(ExperimentName::Icm)),
        &mc_dims,
    )
    .into_iter()
    .filter(|p| p.verdict != Verdict::NotEvaluated)
    .map(|p| p.text)
    .collect();
    let no_termination = ranking_part(summary, &name(ExperimentName::CartPoleNoTermination));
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
                ranking_part(summary, &name(ExperimentName::MountainCar)),
                ranking_part(summary, &name(ExperimentName::CartPole)),
            ],
            no_termination_context,
        ),
        claim(
            "ii",
            planner,
            "The fleet target succeeds in at least 86% of the runs on mountain car and on \
             cart-pole.",
            vec![
                fleet_success_part(summary, &name(ExperimentName::MountainCar)),
                fleet_success_part(summary, &name(ExperimentName::CartPole)),
            ],
            Vec::new(),
        ),
        claim(
            "iii",
            planner,
            "On the wind farm the fleet target ends closest to the optimum and joint near \
             current practice.",
            vec![wind_part(summary, &name(ExperimentName::WindFarm))],
            Vec::new(),
        ),
        claim(
            "iv",
            planner,
            "On mountain car the target's learned correlation with source A is clearly above \
             that with source B (fleet, mean over runs, every output dimension).",
            correlation_parts(
                summary.flat_target(
                    &name(ExperimentName::MountainCar),
                    TargetType::Learned(ModelKind::Fleet),
                ),
                &format!("{} fleet", name(ExperimentName::MountainCar)),
                &mc_dims,
            ),
            icm_context,
        ),
        claim(
            "v",
            planner,
            "Sensitivity: fleet ≈ single at low source-A power, and fleet clearly best as \
             source A approaches the target.",
            sensitivity_parts(summary, &name(ExperimentName::Sensitivity)),
            Vec::new(),
        ),
        claim(
            "vi",
            planner,
            "ICM: performance similar to fleet, and fleet cheaper to fit.",
            icm_parts(summary, &name(ExperimentName::Icm)),
            Vec::new(),
        ),
    ]
}

/// The claims under every planner whose experiments have runs in `summary` (the paper
/// planner's always).
pub fn evaluate_all_claims(summary: &Summary) -> Vec<Claim> {
    Planner::ALL
        .iter()
        .copied()
        .filter(|&p| {
            p == Planner::Paper
                || summary
                    .experiments
                    .iter()
                    .any(|e| Planner::split_name(&e.name).1 == p)
        })
        .flat_map(|p| evaluate_claims(summary, p))
        .collect()
}
