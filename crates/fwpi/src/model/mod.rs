//! Transition models per output dimension, for every target type (Algorithm 1, "Train
//! fleet-wide transition model").
//!
//! For each state dimension e one GP is fitted: its inputs are the state dimensions the
//! environment marks as model inputs followed by the action ([`StateLayout`]); its output is
//! s'_e − s_e (Delta) or s'_e (Absolute). The target types ([`TargetType`]) differ in the
//! training set and the kernel:
//! - **single**: the target's own samples, SE kernel with a fitted amplitude;
//! - **joint**: all members' samples pooled as one, same kernel;
//! - **fleet**: all samples with the sparse fleet kernel (fleet-coreg);
//! - **icm**: all samples with the full-rank ICM kernel (fleet-coreg, dense);
//! - **oracle**: no fit, the environment itself ([`TrueDynamics`]).
//!
//! A fitted model ([`DimModel`]) is saved as its training data and kernel ([`SavedModel`]) and
//! rebuilt by one factorisation.

mod fit;
mod layout;
mod oracle;
mod saved;
mod target;

pub(crate) use fit::fit_model;
pub use fit::{
    Approximation, DimModel, LONG_LOG_WARM_ROWS, ModelConfig, ModelKernel, SharedModel,
    SparseModel, ValidModelConfig, fit_dimension, initial_noise_variance, transition_model,
};
pub use layout::StateLayout;
pub use oracle::TrueDynamics;
pub use saved::SavedModel;
pub use target::{ModelKind, TargetType};
