//! The one error type of fleet-coreg.

use thiserror::Error;

/// What can go wrong when building or fitting a fleet model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FleetError {
    /// An error of the underlying GP machinery (non-finite values, failed Cholesky, ...).
    #[error(transparent)]
    Gp(#[from] gp_core::GpError),
    /// A fleet without members.
    #[error("a fleet needs at least one member")]
    NoMembers,
    /// The target index does not name a member.
    #[error("target index {target} out of range for a fleet of {members} members")]
    TargetOutOfRange {
        /// The requested target.
        target: usize,
        /// The number of members.
        members: usize,
    },
    /// The target member has no training samples.
    #[error("the target member {target} has no samples (sources may be empty, the target may not)")]
    EmptyTarget {
        /// The target index.
        target: usize,
    },
    /// Members disagree on the input dimension, or a parameter vector has the wrong length.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was compared.
        what: String,
        /// The required size.
        expected: usize,
        /// The given size.
        found: usize,
    },
    /// A NaN or infinity in the data or the parameters.
    #[error("non-finite value in {what} at index {index}: {value}")]
    NonFinite {
        /// Where the value was found.
        what: String,
        /// Flat index of the offending entry (row-major for matrices).
        index: usize,
        /// The value.
        value: f64,
    },
    /// A parameter outside its domain.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: String,
        /// The rejected value.
        value: f64,
        /// Why.
        reason: String,
    },
    /// A name (of a solver) that is none of the known ones.
    #[error("unknown {what} {name:?} (one of {expected})")]
    UnknownName {
        /// What was named.
        what: &'static str,
        /// The name given.
        name: String,
        /// The names that exist, comma-separated.
        expected: String,
    },
    /// The block solver was asked to handle a coregionalization matrix that couples sources.
    #[error("the arrowhead block solver needs G[s, s'] = 0 between sources; G[{a}, {b}] = {value}")]
    NotArrowhead {
        /// Row.
        a: usize,
        /// Column.
        b: usize,
        /// The non-zero entry.
        value: f64,
    },
}

/// Result alias of fleet-coreg.
pub type Result<T, E = FleetError> = std::result::Result<T, E>;

/// Checks that every value is finite (gp-core's check, reported as fleet-coreg's own error).
pub(crate) fn ensure_finite(what: &str, values: &[f64]) -> Result<()> {
    gp_core::internal::ensure_finite(what, values).map_err(|e| match e {
        gp_core::GpError::NonFinite { what, index, value } => {
            FleetError::NonFinite { what, index, value }
        }
        other => FleetError::Gp(other),
    })
}
