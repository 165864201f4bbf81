//! The one error type of fwpi.

use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong while learning, acting or running an experiment.
#[derive(Debug, Error)]
pub enum FwpiError {
    /// GP regression (gp-core).
    #[error("GP: {0}")]
    Gp(#[from] gp_core::GpError),
    /// The fleet model (fleet-coreg).
    #[error("fleet model: {0}")]
    Fleet(#[from] fleet_coreg::FleetError),
    /// Policy iteration (gprl).
    #[error("policy iteration: {0}")]
    Gprl(#[from] gprl::GprlError),
    /// An environment (envs).
    #[error("environment: {0}")]
    Env(#[from] envs::EnvError),
    /// Inconsistent input (member counts, dimensions, indices, names): a check of fwpi's own,
    /// with no underlying error.
    #[error("invalid input: {0}")]
    Invalid(String),
    /// A name (of a benchmark, experiment, planner, target type or model) that is none of the
    /// known ones.
    #[error("unknown {what} {name:?} (one of {expected})")]
    UnknownName {
        /// What was named.
        what: &'static str,
        /// The name given.
        name: String,
        /// The names that exist, comma-separated.
        expected: String,
    },
    /// A setting refused: where it is (the field's path in a spec or configuration, such as
    /// `learn.policy_iteration.gamma` or `state[1].limit`, or an option's name) and why.
    #[error("{path}: {message}")]
    Setting {
        /// The field.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// Reading or writing a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// A file's JSON: writing it, or reading something that is not what was written.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: serde_json::Error,
    },
    /// A data file (or array) with a bad entry: where, and what is wrong.
    #[error("{}", data_message(source_name, *line, column.as_deref(), message))]
    Data {
        /// The file (or what the data came from).
        source_name: String,
        /// The line, counting the header as line 1.
        line: Option<u64>,
        /// The column.
        column: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// A size whose arrays would exceed [`crate::MAX_RUN_BYTES`], refused before any work.
    #[error(
        "{what} is refused: it would need {bytes:.3e} bytes, more than the {} a run may hold \
         (fwpi::MAX_RUN_BYTES)",
        crate::MAX_RUN_BYTES
    )]
    TooLarge {
        /// What, with its sizes.
        what: String,
        /// The bytes it would need.
        bytes: f64,
    },
    /// Another process is writing the same study (shard).
    #[error(
        "{}: another process is writing this study (or this shard of it); wait for it, or use \
         another output directory",
        path.display()
    )]
    Busy {
        /// The lock file.
        path: PathBuf,
    },
}

impl FwpiError {
    /// Reading or writing `path` failed.
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        FwpiError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// `name` is not one of `expected`, the names of a `what`.
    pub(crate) fn unknown_name(what: &'static str, name: &str, expected: &[&str]) -> Self {
        FwpiError::UnknownName {
            what,
            name: name.to_string(),
            expected: expected.join(", "),
        }
    }

    /// The setting at `path` is refused for `message`.
    pub(crate) fn setting(path: impl Into<String>, message: impl Into<String>) -> Self {
        FwpiError::Setting {
            path: path.into(),
            message: message.into(),
        }
    }

    /// `path` is not the JSON that was written, or cannot be written as JSON.
    pub(crate) fn json(path: &std::path::Path, source: serde_json::Error) -> Self {
        FwpiError::Json {
            path: path.to_path_buf(),
            source,
        }
    }
}

fn data_message(source: &str, line: Option<u64>, column: Option<&str>, message: &str) -> String {
    let line = line.map(|l| format!(", line {l}")).unwrap_or_default();
    let column = column
        .map(|c| format!(", column {c:?}"))
        .unwrap_or_default();
    format!("{source}{line}{column}: {message}")
}

/// `error` and its sources as one line, each cause once: a source whose text the message so far
/// already contains (an error that prints its source, as most of fwpi's do) is not repeated.
pub fn error_chain(error: &(dyn std::error::Error + 'static)) -> String {
    let mut message = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        source = cause.source();
    }
    message
}

/// Result alias of fwpi.
pub type Result<T, E = FwpiError> = std::result::Result<T, E>;
