//! Names for people: levels, output dimensions, fleet members, metrics.

use crate::Experiment;
use crate::{Benchmark, BenchmarkName, Planner};
use gprl::OutputKind;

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

/// Names of the transition models' outputs of a benchmark ("Δposition", "next yaw", …).
pub fn output_dim_names(benchmark: BenchmarkName) -> Vec<String> {
    let Ok(fleet) = Benchmark::paper(benchmark).fleet() else {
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

/// The name of output dimension `d` among `names`, else "dimension d".
pub fn dim_name(names: &[String], d: usize) -> String {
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

/// The metric's axis label of an experiment: its first benchmark's, or "metric" for an
/// experiment that is not a built-in one.
pub fn experiment_metric_label(name: &str) -> String {
    Experiment::catalogue()
        .iter()
        .find(|e| e.name == name)
        .and_then(|e| e.cases.first())
        .map_or_else(
            || "metric".into(),
            |c| c.benchmark.name.metric_label().into(),
        )
}

/// An experiment's name without the planner suffix (`mountain-car-stable` → `mountain-car`).
pub fn base_name(name: &str) -> &str {
    Planner::split_name(name).0
}
