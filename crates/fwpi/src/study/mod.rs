//! A study as data: the records of many runs, read back, summarised and checked against the
//! paper.
//!
//! `cargo xtask reproduce` writes one [`RunRecord`] per run into `OUT/<experiment>/runs.jsonl`
//! (`store`); this module reads them back ([`load_records`]), groups them by experiment, case
//! and target type with numpy's quantiles ([`summarise`], [`stats`]), and evaluates the paper's
//! qualitative claims on them ([`evaluate_claims`], with the thresholds that make "similar" and
//! "clearly best" precise). The paper's published numbers and this reproduction's deviations
//! from it are in [`paper`]. A Rust user can summarise and check their own runs files:
//!
//! ```no_run
//! use fwpi::study::{evaluate_all_claims, load_records, load_study, summarise};
//!
//! let out = std::path::Path::new("results");
//! let loaded = load_records(out)?;
//! let summary = summarise(&loaded.records, load_study(out)?.as_ref());
//! for claim in evaluate_all_claims(&summary) {
//!     println!("({}) {:?}: {}", claim.id, claim.verdict, claim.statement);
//! }
//! # Ok::<(), fwpi::FwpiError>(())
//! ```

mod claims;
mod format;
mod labels;
pub mod paper;
mod record;
mod shard;
pub mod stats;
mod store;
mod summary;

pub use claims::{
    CLEAR_CORRELATION, CLEAR_MEDIAN, CLEAR_SUCCESS, Claim, SIMILAR_MEDIAN, SIMILAR_SUCCESS,
    Verdict, evaluate_all_claims, evaluate_claims,
};
pub use format::{fixed2, num, opt_num, pct, plain};
pub use labels::{
    base_name, dim_name, experiment_metric_label, level_label, member_labels, output_dim_names,
};
pub use record::{NUMERICS_VERSION, RunKey, RunRecord, RunSpec, computation_hash, config_hash};
pub use shard::Shard;
pub use store::{
    Failure, Invocation, Loaded, Study, StudyLock, StudyWriter, load_records, load_study,
    recorded_runs, run_files, shard_file_name,
};
pub use summary::{
    CaseSummary, ExperimentSummary, Nesting, Summary, TARGET_ORDER, TargetStats, summarise,
};
