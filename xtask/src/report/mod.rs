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
    std::fs::write(&summary_path, text + "\n")
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", summary_path.display()))?;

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
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", report_path.display()))?;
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
