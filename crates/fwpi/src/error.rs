//! The one error type of fwpi.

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
    /// Inconsistent input (member counts, dimensions, indices).
    #[error("invalid input: {0}")]
    Invalid(String),
    /// Reading or writing a file.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// A study file (runs, failures, study.json) that does not parse or cannot be written as JSON.
    #[error("{}{}: {source}", path.display(), line.map_or(String::new(), |l| format!(":{l}")))]
    StudyFile {
        /// The file.
        path: std::path::PathBuf,
        /// The line (1-based), for files of one JSON document per line.
        line: Option<usize>,
        /// What serde_json said.
        #[source]
        source: serde_json::Error,
    },
}

impl FwpiError {
    /// Reading or writing `path` failed.
    pub(crate) fn io(path: &std::path::Path, error: std::io::Error) -> Self {
        FwpiError::Io {
            path: path.display().to_string(),
            message: error.to_string(),
        }
    }

    /// `path` (at `line`) is not the JSON a study writes.
    pub(crate) fn study_file(
        path: &std::path::Path,
        line: Option<usize>,
        source: serde_json::Error,
    ) -> Self {
        FwpiError::StudyFile {
            path: path.to_path_buf(),
            line,
            source,
        }
    }
}

/// Result alias of fwpi.
pub type Result<T, E = FwpiError> = std::result::Result<T, E>;
