//! The one error type of gp-core.

use std::sync::Arc;

use thiserror::Error;

/// Everything that can go wrong in gp-core. Bad input is reported, never a panic.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GpError {
    /// A training set without samples.
    #[error("empty training set: {what} has no samples")]
    EmptyTrainingSet {
        /// Which data set is empty.
        what: String,
    },
    /// Two pieces of input whose sizes must agree do not.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being compared.
        what: String,
        /// The size that was required.
        expected: usize,
        /// The size that was given.
        found: usize,
    },
    /// A NaN or an infinity where a finite number is required.
    #[error("non-finite value in {what} at index {index}: {value}")]
    NonFinite {
        /// Which input holds the value.
        what: String,
        /// Flat index of the offending entry (row-major for matrices).
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// A hyperparameter outside its domain (e.g. a non-positive length scale).
    #[error("invalid hyperparameter {name} = {value}: {reason}")]
    InvalidHyperparameter {
        /// Parameter name.
        name: String,
        /// The rejected value.
        value: f64,
        /// Why it was rejected.
        reason: String,
    },
    /// A factorisation that went through but is numerically singular: yᵀC⁻¹y, which is ≥ 0 for
    /// every positive-definite C, came out negative or non-finite (e.g. duplicated inputs with no
    /// noise). The likelihood and predictions of such a factor are meaningless, so none is made.
    #[error(
        "yᵀC⁻¹y = {quadratic_form:e} is not a finite number ≥ 0: the {size}×{size} covariance \
         matrix is numerically singular (add noise, or remove duplicated inputs) or the outputs \
         are beyond the float range (rescale them)"
    )]
    NumericallySingular {
        /// Size of the matrix.
        size: usize,
        /// The computed yᵀC⁻¹y.
        quadratic_form: f64,
    },
    /// The Cholesky factorisation failed even with the largest jitter allowed.
    #[error(
        "Cholesky factorisation of a {size}×{size} matrix failed: not positive definite even with jitter {last_jitter:e} (relative bound {max_relative:e})"
    )]
    CholeskyFailed {
        /// Size of the matrix.
        size: usize,
        /// The absolute jitter of the last attempt.
        last_jitter: f64,
        /// The jitter policy's bound relative to mean(diag).
        max_relative: f64,
    },
    /// A matrix too large for the memory that can be had: refused before anything is written.
    #[error(
        "cannot allocate {what}: a {rows}×{cols} matrix of f64 needs {} ({bytes} bytes)",
        crate::bytes::format_bytes(*.bytes)
    )]
    Allocation {
        /// What the matrix was for.
        what: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// The bytes it needs (8 per entry).
        bytes: u128,
    },
    /// A configuration value that cannot work (zero starts, bad bounds, ...).
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// An error of a model built on gp-core (another crate's own error type), raised inside the
    /// objective it maximises: kept whole ([`ExternalError::get`], then downcast).
    #[error(transparent)]
    External(ExternalError),
    /// Every start of a multi-start optimisation failed.
    #[error("optimisation failed: all {starts} starts failed; first failure: {first_error}")]
    OptimisationFailed {
        /// Number of starts tried.
        starts: usize,
        /// The error of the first start.
        first_error: String,
    },
}

/// Another crate's error inside a [`GpError`], shared so that `GpError` stays `Clone`; two are
/// equal when they are the same error. Displays as the error it holds, whose source it reports.
#[derive(Debug, Clone)]
pub struct ExternalError(Arc<dyn std::error::Error + Send + Sync + 'static>);

impl ExternalError {
    /// Wraps `error`.
    pub fn new(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self(Arc::new(error))
    }

    /// The wrapped error (`downcast_ref` recovers its type).
    pub fn get(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        &*self.0
    }
}

impl PartialEq for ExternalError {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl std::fmt::Display for ExternalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for ExternalError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

/// Result alias of gp-core.
pub type Result<T, E = GpError> = std::result::Result<T, E>;

/// Checks that every value of a slice is finite.
pub fn ensure_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(GpError::NonFinite {
            what: what.to_string(),
            index,
            value: values[index],
        }),
    }
}

/// Checks that every entry of a matrix is finite (index reported row-major).
pub fn ensure_finite_matrix(what: &str, m: faer::MatRef<'_, f64>) -> Result<()> {
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(GpError::NonFinite {
                    what: what.to_string(),
                    index: i * m.ncols() + j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Checks that a value is finite and strictly positive.
pub fn ensure_positive(name: &str, value: f64) -> Result<()> {
    if !value.is_finite() || value <= 0.0 {
        return Err(GpError::InvalidHyperparameter {
            name: name.to_string(),
            value,
            reason: "must be finite and strictly positive".into(),
        });
    }
    Ok(())
}

/// Checks that a value is finite and non-negative.
pub fn ensure_non_negative(name: &str, value: f64) -> Result<()> {
    if !value.is_finite() || value < 0.0 {
        return Err(GpError::InvalidHyperparameter {
            name: name.to_string(),
            value,
            reason: "must be finite and non-negative".into(),
        });
    }
    Ok(())
}
