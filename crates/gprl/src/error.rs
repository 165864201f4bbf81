//! The one error type of gprl.

use thiserror::Error;

/// What can go wrong in policy iteration.
#[derive(Debug, Error)]
pub enum GprlError {
    /// An error of the GP machinery (value GP fit, Cholesky, ...).
    #[error(transparent)]
    Gp(#[from] gp_core::GpError),
    /// Sizes that must agree do not.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was compared.
        what: String,
        /// Required size.
        expected: usize,
        /// Given size.
        found: usize,
    },
    /// The action grid is empty.
    #[error("the action grid is empty")]
    EmptyActionGrid,
    /// The discount factor is outside [0, 1).
    #[error("discount factor γ = {0} outside [0, 1)")]
    InvalidDiscount(f64),
    /// Another configuration value that cannot work.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// The transition model returned a NaN or infinity.
    #[error("non-finite transition prediction at support point {point}, action {action}: {what}")]
    NonFinitePrediction {
        /// Index of the state (support point or rollout state).
        point: usize,
        /// Index of the action in the grid.
        action: usize,
        /// What was non-finite (mean or variance, and its value).
        what: String,
    },
    /// A non-finite value somewhere else (a state, the support values, a reward parameter).
    #[error("non-finite value in {what}: {value}")]
    NonFinite {
        /// Where.
        what: String,
        /// The value.
        value: f64,
    },
    /// The transition model itself failed; the source is the model's own error (a
    /// [`TransitionModel`](crate::TransitionModel) or [`ScalarModel`](crate::ScalarModel)
    /// implemented elsewhere wraps its error here).
    #[error("transition model failed: {0}")]
    Model(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// The eigenvalue solver behind [`spectral_radius`](crate::spectral_radius) failed.
    #[error("eigenvalue computation failed: {0:?}")]
    Eigenvalues(faer::linalg::evd::EvdError),
    /// The policy evaluation system (I − γP) v = r is singular.
    #[error("policy evaluation: (I − γP) is numerically singular at iteration {iteration}")]
    SingularEvaluation {
        /// The iteration.
        iteration: usize,
    },
}

/// Result alias of gprl.
pub type Result<T, E = GprlError> = std::result::Result<T, E>;

pub(crate) fn check_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().find(|v| !v.is_finite()) {
        None => Ok(()),
        Some(&value) => Err(GprlError::NonFinite {
            what: what.to_string(),
            value,
        }),
    }
}
