//! Regression on a fleet's samples with the four models the paper compares, at given
//! hyperparameters or fitted by evidence maximisation: what `cargo xtask gp eval|fit` and the
//! Python package's `FleetGP` compute (docs/gp-json.md), one implementation for both.
//!
//! - **fleet**: the sparse fleet kernel `k_SE(x, x′) G[m, m′]` on every member's samples;
//! - **icm**: the full-rank ICM kernel, G = W Wᵀ + diag(κ);
//! - **single**: a plain SE GP on the target's samples;
//! - **joint**: a plain SE GP on all samples pooled.

use fleet_coreg::{CoregFitConfig, FleetData, FleetGp, FleetKernel, IcmGp, IcmKernel, SolverKind};
use gp_core::faer::Mat;
use gp_core::{ExactGp, GpFitConfig, JitterPolicy, ParamSetting, SquaredExponential};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};
use crate::model::{Approximation, DimModel, ModelConfig, TargetType, fit_sparse_dimension};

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

/// Where a learned noise variance starts: 10% of the output variance, which says "most of the
/// spread is signal" without starting near σ² = 0, where a plain GP's first start can stay in the
/// optimum that interpolates the noise (measured on 40 samples of sin x + 0.1·N(0, 1) without
/// restarts: from 1e-6 or 1e-3 of the output variance, 4 and 3 of 4 data sets ended there, log
/// likelihoods −11 to −45 against +18 to +32; from 0.1 or 1, none). Outputs without spread (one
/// sample, or all equal) start at 0.1, as if their variance were 1 (gp-core's restarts make the
/// same substitution).
pub fn initial_noise_variance(y: &[f64]) -> f64 {
    let var = output_variance(y);
    0.1 * if var.is_finite() && var > 0.0 {
        var
    } else {
        1.0
    }
}

/// The population variance of `y` (NaN when it is empty).
pub(crate) fn output_variance(y: &[f64]) -> f64 {
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n
}

fn check_model(model: TargetType) -> Result<()> {
    if model == TargetType::Oracle {
        return Err(FwpiError::Invalid(
            "the oracle is not a regression model (fleet, icm, single or joint)".into(),
        ));
    }
    Ok(())
}

/// The training set of `single` (the target's samples) or `joint` (all pooled).
pub(crate) fn plain_training_set(
    data: &FleetData,
    target: usize,
    model: TargetType,
) -> Result<(Mat<f64>, Vec<f64>)> {
    if target >= data.members() {
        return Err(FwpiError::Invalid(format!(
            "target {target} out of range for {} members",
            data.members()
        )));
    }
    Ok(if model == TargetType::Single {
        (data.x(target).to_owned(), data.y(target).to_vec())
    } else {
        data.pooled()
    })
}

/// The model at the given hyperparameters and noise variance, which goes onto the diagonal
/// exactly (no jitter: a matrix that is not positive definite is an error).
pub fn regression_at(
    data: FleetData,
    target: usize,
    model: TargetType,
    params: RegressionParams,
    noise_variance: f64,
    solver: SolverKind,
) -> Result<DimModel> {
    check_model(model)?;
    let exact = JitterPolicy::none();
    let m = data.members();
    Ok(match (model, params) {
        (TargetType::Fleet, RegressionParams::Fleet(p)) => {
            let kernel =
                FleetKernel::new(m, target, p.w_target, p.w_source, &p.alpha, p.lengthscales)?;
            DimModel::Fleet(FleetGp::new(
                data,
                target,
                kernel,
                noise_variance,
                solver,
                &exact,
            )?)
        }
        (TargetType::Icm, RegressionParams::Icm(p)) => {
            // W is M rows of M: rows of another length would shift every entry after them.
            if p.w.len() != m || p.w.iter().any(|row| row.len() != m) {
                return Err(FwpiError::Invalid(format!(
                    "icm params: \"w\" must be {m} rows of {m} entries (one per member), got \
                     rows of lengths {:?}",
                    p.w.iter().map(Vec::len).collect::<Vec<_>>()
                )));
            }
            let kernel = IcmKernel::new(m, p.w.concat(), p.kappa, p.lengthscales)?;
            DimModel::Icm(IcmGp::new(
                data,
                target,
                kernel,
                noise_variance,
                SolverKind::Dense,
                &exact,
            )?)
        }
        (TargetType::Single | TargetType::Joint, RegressionParams::Plain(p)) => {
            let (x, y) = plain_training_set(&data, target, model)?;
            let kernel = SquaredExponential::new(p.variance, p.lengthscales)?;
            DimModel::Plain(ExactGp::fit(
                x.as_ref(),
                &y,
                kernel,
                noise_variance,
                &exact,
            )?)
        }
        (model, _) => {
            return Err(FwpiError::Invalid(format!(
                "the parameters given are not those of the {model} model"
            )));
        }
    })
}

/// Evidence maximisation from the reference initialisation plus `restarts` random starts: at
/// `noise_variance` held fixed, or learning it from [`initial_noise_variance`] of the outputs
/// the model fits (every member's for fleet and icm) when it is `None`.
pub fn fit_regression<R: Rng>(
    data: FleetData,
    target: usize,
    model: TargetType,
    noise_variance: Option<f64>,
    restarts: usize,
    solver: SolverKind,
    rng: &mut R,
) -> Result<DimModel> {
    check_model(model)?;
    let noise = |y: &[f64]| match noise_variance {
        Some(v) => ParamSetting::Fixed(v),
        None => ParamSetting::Free {
            initial: initial_noise_variance(y),
        },
    };
    Ok(match model {
        TargetType::Fleet | TargetType::Icm => {
            let config = CoregFitConfig {
                noise_variance: noise(&data.pooled().1),
                restarts,
                solver,
                ..Default::default()
            }
            .check(data.dims())?;
            if model == TargetType::Fleet {
                DimModel::Fleet(FleetGp::fit(data, target, &config, rng)?)
            } else {
                DimModel::Icm(IcmGp::fit(data, target, &config, rng)?)
            }
        }
        _ => {
            let (x, y) = plain_training_set(&data, target, model)?;
            let config = GpFitConfig {
                noise_variance: noise(&y),
                signal_variance: ParamSetting::Free { initial: 0.5 },
                restarts,
                ..Default::default()
            }
            .check(x.ncols())?;
            DimModel::Plain(gp_core::fit_hyperparameters(x.as_ref(), &y, &config, rng)?.gp)
        }
    })
}

/// [`fit_regression`] under a sparse approximation (fleet, icm, single, joint): `approximation`'s
/// inducing inputs shared by the members, the hyperparameters and the noise (held at
/// `noise_variance`, or learned from [`initial_noise_variance`] when it is `None`) fitted to the
/// bound, with the fit settings of a problem spec's `learn.model` ([`ModelConfig`]'s defaults).
/// The model is what `fwpi learn` fits under `learn.model.approximation` (the icm model of full
/// rank).
pub fn fit_regression_sparse<R: Rng>(
    data: FleetData,
    target: usize,
    model: TargetType,
    noise_variance: Option<f64>,
    restarts: usize,
    approximation: Approximation,
    rng: &mut R,
) -> Result<DimModel> {
    check_model(model)?;
    if target >= data.members() {
        return Err(FwpiError::Invalid(format!(
            "target {target} out of range for {} members",
            data.members()
        )));
    }
    let fitted_outputs: Vec<f64> = match model {
        TargetType::Single => data.y(target).to_vec(),
        _ => (0..data.members())
            .flat_map(|m| data.y(m).to_vec())
            .collect(),
    };
    let config = ModelConfig {
        noise_variance: noise_variance.unwrap_or(0.0),
        learn_noise: noise_variance.is_none(),
        restarts,
        approximation: Some(approximation),
        ..ModelConfig::default()
    };
    let noise = noise_variance.unwrap_or_else(|| initial_noise_variance(&fitted_outputs));
    fit_sparse_dimension(
        std::sync::Arc::new(data),
        target,
        model,
        &config,
        &approximation,
        noise,
        rng,
    )
}
