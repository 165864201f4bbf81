//! Regression on a fleet's samples with the four models the paper compares, at given
//! hyperparameters or fitted by evidence maximisation: what `cargo xtask gp eval|fit` and the
//! Python package's `FleetGP` compute (docs/gp-json.md), one implementation for both.
//!
//! - **fleet**: the sparse fleet kernel `k_SE(x, x′) G[m, m′]` on every member's samples;
//! - **icm**: the full-rank ICM kernel, G = W Wᵀ + diag(κ);
//! - **single**: a plain SE GP on the target's samples;
//! - **joint**: a plain SE GP on all samples pooled.

use std::sync::Arc;

use fleet_coreg::{FleetData, FleetKernel, IcmKernel, SolverKind};
use gp_core::{JitterPolicy, SquaredExponential};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};
use crate::model::{
    DimModel, ModelKernel, ModelKind, ValidModelConfig, fit_model, initial_noise_variance,
};

/// Hyperparameters of the fleet model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetParams {
    /// SE length scales, one per input dimension.
    pub lengthscales: Vec<f64>,
    /// The target's weights w_t on every member (M entries).
    pub w_target: Vec<f64>,
    /// Each source's own weight w_s (M − 1 entries).
    pub w_source: Vec<f64>,
    /// Per-member α (κ = α²).
    pub alpha: Vec<f64>,
}

/// Hyperparameters of the full-rank ICM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IcmParams {
    /// SE length scales, one per input dimension.
    pub lengthscales: Vec<f64>,
    /// W as M rows of M entries.
    pub w: Vec<Vec<f64>>,
    /// Per-member κ.
    pub kappa: Vec<f64>,
}

/// Hyperparameters of a plain SE GP (single, joint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlainParams {
    /// SE length scales, one per input dimension.
    pub lengthscales: Vec<f64>,
    /// The signal variance.
    pub variance: f64,
}

/// The hyperparameters of one of the four models.
#[derive(Debug, Clone, PartialEq)]
pub enum RegressionParams {
    /// fleet.
    Fleet(FleetParams),
    /// icm.
    Icm(IcmParams),
    /// single or joint.
    Plain(PlainParams),
}

impl RegressionParams {
    /// The kernel these hyperparameters give for a fleet of `members` with `target`.
    pub fn kernel(self, members: usize, target: usize) -> Result<ModelKernel> {
        Ok(match self {
            RegressionParams::Fleet(p) => ModelKernel::Fleet(FleetKernel::new(
                members,
                target,
                p.w_target,
                p.w_source,
                &p.alpha,
                p.lengthscales,
            )?),
            RegressionParams::Icm(p) => {
                // W is M rows of M: rows of another length would shift every entry after them.
                if p.w.len() != members || p.w.iter().any(|row| row.len() != members) {
                    return Err(FwpiError::Invalid(format!(
                        "icm params: \"w\" must be {members} rows of {members} entries (one per \
                         member), got rows of lengths {:?}",
                        p.w.iter().map(Vec::len).collect::<Vec<_>>()
                    )));
                }
                ModelKernel::Icm(IcmKernel::new(
                    members,
                    p.w.concat(),
                    p.kappa,
                    p.lengthscales,
                )?)
            }
            RegressionParams::Plain(p) => {
                ModelKernel::Plain(SquaredExponential::new(p.variance, p.lengthscales)?)
            }
        })
    }
}

/// The model at the given hyperparameters and noise variance, which goes onto the diagonal
/// exactly (no jitter: a matrix that is not positive definite is an error): [`DimModel::at`].
pub fn regression_at(
    data: FleetData,
    target: usize,
    model: ModelKind,
    params: RegressionParams,
    noise_variance: f64,
    solver: SolverKind,
) -> Result<DimModel> {
    let kernel = params.kernel(data.members(), target)?;
    DimModel::at(
        model,
        kernel,
        Arc::new(data),
        target,
        noise_variance,
        solver,
        &JitterPolicy::none(),
    )
}

/// Evidence maximisation of `model` on `data` with `config`, the settings of a spec's
/// `learn.model` checked for `data`'s inputs (from [`crate::ModelConfig::default`]: the reference initialisation, GPy's
/// 1,000 L-BFGS iterations, no restarts): the noise held at `config.noise_variance`, or learned
/// from [`initial_noise_variance`] of the outputs the model fits (every member's for fleet and
/// icm) under `config.learn_noise`; exact, or under `config.approximation`. The fit `fwpi learn`
/// makes of one output ([`crate::fit_dimension`]), on `data`; `gp fit` and Python's
/// `FleetGP.fit` call it.
pub fn fit_regression<R: Rng>(
    data: FleetData,
    target: usize,
    model: ModelKind,
    config: &ValidModelConfig,
    rng: &mut R,
) -> Result<DimModel> {
    if target >= data.members() {
        return Err(FwpiError::Invalid(format!(
            "target {target} out of range for {} members",
            data.members()
        )));
    }
    let noise = match (config.learn_noise, model) {
        (false, _) => config.noise_variance,
        (true, ModelKind::Single) => initial_noise_variance(data.y(target)),
        (true, _) => initial_noise_variance(&data.pooled().1),
    };
    fit_model(Arc::new(data), target, model, config, noise, rng)
}
