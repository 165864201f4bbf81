//! `cargo xtask report`: tables, figures and the paper's claims from the recorded runs.
//!
//! Reads the study directory through [`fwpi::study`] (every `OUT/<experiment>/runs*.jsonl`, the
//! failures and `OUT/study.json` with the shards' files, merged), and writes
//!
//! - `OUT/summary.json`: per experiment and target type the run count, median and quartiles of
//!   the metric, success rate and mean corr(G), plus timings and diagnostics; the sensitivity
//!   study nests one such object per source-A power level (labels from
//!   [`fwpi::study::level_label`]: `"5e-4"`, …, `"1e-3"`, `"1.1e-3"`, …, `"1.5e-3"`), the icm
//!   study one per benchmark;
//! - `OUT/figures/*.svg` ([`figures`], drawn by [`crate::plot`]);
//! - `OUT/report.md` ([`markdown`]): the tables beside the paper's numbers, the paper's
//!   qualitative claims evaluated from the data ([`fwpi::study::evaluate_claims`]), the
//!   deviations, timings.

use std::path::{Path, PathBuf};

use fwpi::study::{Claim, Verdict, evaluate_all_claims, load_records, load_study, summarise};
use serde_json::{Value, json};

pub mod figures;
pub mod markdown;

pub use figures::{Figure, write_figures};
use markdown::render;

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
pub fn report(out: &Path) -> anyhow::Result<ReportSummary> {
    report_with(out, &ReportOptions::default())
}

/// [`report`] with options (e.g. without recomputing the value-function runs).
pub fn report_with(out: &Path, options: &ReportOptions) -> anyhow::Result<ReportSummary> {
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
    let text = serde_json::to_string_pretty(&json).map_err(anyhow::Error::from)?;
    fwpi::write_atomic(&summary_path, (text + "\n").as_bytes())?;

    let md = render(
        &summary,
        &claims,
        &loaded,
        study.as_ref(),
        &figures,
        &warnings,
    );
    let report_path = out.join("report.md");
    fwpi::write_atomic(&report_path, md.as_bytes())?;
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
    use fwpi::study::{RunRecord, StudyWriter};
    use fwpi::{ModelKind, Planner, TargetType};

    use super::*;

    fn record(benchmark: &str, target: TargetType, seed: u64, metric: f64) -> RunRecord {
        RunRecord {
            experiment: "wind-farm-rows-stable".into(),
            case: 0,
            benchmark: benchmark.parse().unwrap(),
            planner: Planner::Stable,
            target,
            seed,
            level: None,
            metric,
            success: None,
            steps: 50,
            iterations: 2,
            converged: true,
            diverged: false,
            contraction_violated: false,
            negative_values: false,
            spectral_radius: Some(0.98),
            max_norm_bound: 1.0,
            min_support_value: 0.1,
            max_support_value: 0.2,
            seconds: 1.0 + seed as f64,
            fit_seconds: 0.5,
            policy_iteration_seconds: 0.3,
            correlation: None,
            value_mean_variance: 0.01,
            model_jitter: Vec::new(),
            absorbing_support_points: 0,
            start_state: Vec::new(),
            final_state: Vec::new(),
            config: String::new(),
            computation: String::new(),
            computed_by: None,
        }
    }

    /// The yaw rows' experiment gets its table of gain fractions per row length and target type
    /// and its two figures, from records alone.
    #[test]
    fn the_rows_experiment_gets_its_table_and_figures() {
        let out = std::env::temp_dir().join(format!("fwpi-rows-report-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let writer = StudyWriter::new(&out, None);
        writer.open_experiment("wind-farm-rows-stable").unwrap();
        for (n, benchmark) in ["yaw-row-2", "yaw-row-3", "yaw-row-4"].iter().enumerate() {
            for seed in 0..4 {
                let s = seed as f64;
                for (target, metric) in [
                    (
                        TargetType::Learned(ModelKind::Single),
                        0.5 + 0.1 * s - 0.1 * n as f64,
                    ),
                    (TargetType::Learned(ModelKind::Fleet), 0.9 + 0.04 * s),
                    (TargetType::Oracle, 0.99),
                ] {
                    writer
                        .append_record(&record(benchmark, target, seed, metric))
                        .unwrap();
                }
            }
        }
        let options = ReportOptions {
            figures: true,
            value_contours: false,
            value_grid: 10,
        };
        let written = report_with(&out, &options).unwrap();
        let md = std::fs::read_to_string(&written.report).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        assert!(written.warnings.is_empty(), "{:?}", written.warnings);
        let names: Vec<String> = written
            .figures
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "wind-farm-rows-stable_gain.svg",
                "wind-farm-rows-stable_seconds.svg"
            ]
        );
        assert!(md.contains("| turbines | P₀ (MW) | P* (MW) | gain | single | fleet | oracle |"));
        // Medians [q1, q3] of the synthetic runs at N = 3: single 0.4 + 0.1 · (0, 1, 2, 3), fleet
        // 0.9 + 0.04 · (0, 1, 2, 3).
        assert!(
            md.contains(
                "| 3 | 1.2716 | 1.4331 | +12.7% | 0.550 [0.475, 0.625] | 0.960 [0.930, \
                 0.990] | 0.990 [0.990, 0.990] |"
            ),
            "{md}"
        );
        assert!(md.contains("| 4 | 2.5 (0.5 / 0.3) | 2.5 (0.5 / 0.3) | 2.5 (0.5 / 0.3) |"));
        assert!(md.contains("runs; metric: fraction of the optimal gain"));
    }
}
