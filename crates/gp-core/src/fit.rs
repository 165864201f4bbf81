//! Hyperparameter fitting of a plain SE-ARD GP by evidence maximisation.
//!
//! Natural parameters, in order: s², l_1..l_D, σ². Length scales move through a log-logistic map
//! onto their bounds, variances through softplus; any of them may be fixed. The first start is
//! the configured initial point (l = 1, s² = 1 by default, as in GPy); each further start draws
//! length scales log-uniformly between 0.1 and 10 times each input dimension's standard
//! deviation and the signal variance between 0.1 and 10 times the targets' variance.

use faer::MatRef;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::cholesky::JitterPolicy;
use crate::error::{GpError, Result, ensure_positive};
use crate::kernel::SquaredExponential;
use crate::optimise::{OptimisationResult, OptimiserConfig, log_uniform, maximise};
use crate::regression::{ExactGp, validate_training_set};
use crate::transform::{ParameterSpace, Transform};

/// Whether a hyperparameter is optimised, and from where.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ParamSetting {
    /// Held at this value.
    Fixed(f64),
    /// Optimised, the first start at this value.
    Free {
        /// Value of the first start.
        initial: f64,
    },
}

impl ParamSetting {
    fn value(&self) -> f64 {
        match *self {
            ParamSetting::Fixed(v) | ParamSetting::Free { initial: v } => v,
        }
    }
}

/// How to fit an SE-ARD GP's hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpFitConfig {
    /// Signal variance s².
    pub signal_variance: ParamSetting,
    /// Noise variance σ² (fixed at 1e-8 for the deterministic dynamics of the paper).
    pub noise_variance: ParamSetting,
    /// Bounds of every length scale (the reference uses [1e-5, 1e5]).
    pub lengthscale_bounds: (f64, f64),
    /// Bounds per input dimension, overriding `lengthscale_bounds` when given.
    #[serde(default)]
    pub lengthscale_bounds_per_dim: Option<Vec<(f64, f64)>>,
    /// Length scales of the first start (None: all ones).
    pub initial_lengthscales: Option<Vec<f64>>,
    /// Random starts in addition to the first.
    pub restarts: usize,
    /// L-BFGS settings.
    pub optimiser: OptimiserConfig,
    /// Cholesky jitter policy.
    pub jitter: JitterPolicy,
}

impl Default for GpFitConfig {
    fn default() -> Self {
        Self {
            signal_variance: ParamSetting::Free { initial: 1.0 },
            noise_variance: ParamSetting::Free { initial: 0.1 },
            lengthscale_bounds: (1e-5, 1e5),
            lengthscale_bounds_per_dim: None,
            initial_lengthscales: None,
            restarts: 2,
            optimiser: OptimiserConfig::default(),
            jitter: JitterPolicy::default(),
        }
    }
}

/// A fitted GP with the record of its optimisation.
#[derive(Debug, Clone)]
pub struct FittedGp {
    /// The GP at the best hyperparameters.
    pub gp: ExactGp,
    /// What every start did.
    pub optimisation: OptimisationResult,
}

fn transform_of(setting: &ParamSetting, free: Transform) -> Transform {
    match *setting {
        ParamSetting::Fixed(v) => Transform::Fixed(v),
        ParamSetting::Free { .. } => free,
    }
}

/// The parameter space of an SE-ARD GP with `dims` inputs under `config`.
///
/// Each length scale moves through a log-logistic map onto its own bounds
/// ([`lengthscale_bounds`]: the per-dimension bounds when given, else the global ones).
pub fn se_parameter_space(dims: usize, config: &GpFitConfig) -> Result<ParameterSpace> {
    let mut p = vec![(
        "signal_variance".to_string(),
        transform_of(&config.signal_variance, Transform::Softplus),
    )];
    for (d, (lo, hi)) in lengthscale_bounds(dims, config)?.into_iter().enumerate() {
        p.push((
            format!("lengthscale[{d}]"),
            Transform::LogLogistic { lo, hi },
        ));
    }
    p.push((
        "noise_variance".to_string(),
        transform_of(&config.noise_variance, Transform::Softplus),
    ));
    ParameterSpace::new(p)
}

/// The length-scale bounds of every input dimension under `config`.
pub fn lengthscale_bounds(dims: usize, config: &GpFitConfig) -> Result<Vec<(f64, f64)>> {
    match &config.lengthscale_bounds_per_dim {
        None => Ok(vec![config.lengthscale_bounds; dims]),
        Some(b) if b.len() == dims => Ok(b.clone()),
        Some(b) => Err(GpError::DimensionMismatch {
            what: "per-dimension length-scale bounds against input dimensions".into(),
            expected: dims,
            found: b.len(),
        }),
    }
}

/// Per-column standard deviation of the inputs (1 where a column is constant).
pub fn column_scales(x: MatRef<'_, f64>) -> Vec<f64> {
    let n = x.nrows() as f64;
    (0..x.ncols())
        .map(|d| {
            let mean = (0..x.nrows()).map(|i| x[(i, d)]).sum::<f64>() / n;
            let var = (0..x.nrows())
                .map(|i| (x[(i, d)] - mean).powi(2))
                .sum::<f64>()
                / n;
            let sd = var.sqrt();
            if sd > 0.0 && sd.is_finite() { sd } else { 1.0 }
        })
        .collect()
}

/// Clamps into the open interval (lo, hi), a hair inside so a logistic map can be inverted.
pub fn clamp_inside(v: f64, lo: f64, hi: f64) -> f64 {
    let margin = 1e-9;
    v.clamp(lo * (1.0 + margin), hi * (1.0 - margin))
}

/// Fits s², the length scales and σ² by maximising the log marginal likelihood.
///
/// ```
/// use gp_core::{GpFitConfig, ParamSetting, fit_hyperparameters, matrix_from_rows};
/// use rand::SeedableRng;
/// let xs: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 / 4.0]).collect();
/// let y: Vec<f64> = xs.iter().map(|x| x[0].sin()).collect();
/// let x = matrix_from_rows(&xs).unwrap();
/// let config = GpFitConfig { noise_variance: ParamSetting::Fixed(1e-6), ..Default::default() };
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
/// let fitted = fit_hyperparameters(x.as_ref(), &y, &config, &mut rng).unwrap();
/// assert!(fitted.gp.kernel().lengthscales()[0] > 0.3);
/// ```
pub fn fit_hyperparameters<R: Rng + ?Sized>(
    x: MatRef<'_, f64>,
    y: &[f64],
    config: &GpFitConfig,
    rng: &mut R,
) -> Result<FittedGp> {
    let dims = x.ncols();
    if dims == 0 {
        return Err(GpError::InvalidConfig(
            "inputs need at least one dimension".into(),
        ));
    }
    let initial_ls = match &config.initial_lengthscales {
        Some(l) if l.len() != dims => {
            return Err(GpError::DimensionMismatch {
                what: "initial length scales against input dimensions".into(),
                expected: dims,
                found: l.len(),
            });
        }
        Some(l) => l.clone(),
        None => vec![1.0; dims],
    };
    let probe = SquaredExponential::new(1.0, vec![1.0; dims])?;
    validate_training_set(x, y, &probe)?;
    ensure_positive("signal variance", config.signal_variance.value())?;
    if config.noise_variance.value() < 0.0 || !config.noise_variance.value().is_finite() {
        return Err(GpError::InvalidHyperparameter {
            name: "noise variance".into(),
            value: config.noise_variance.value(),
            reason: "must be finite and non-negative".into(),
        });
    }
    let bounds = lengthscale_bounds(dims, config)?;
    let space = se_parameter_space(dims, config)?;

    let mut first = vec![config.signal_variance.value()];
    first.extend(
        initial_ls
            .iter()
            .zip(&bounds)
            .map(|(&l, &(lo, hi))| clamp_inside(l, lo, hi)),
    );
    first.push(config.noise_variance.value());
    let mut starts = vec![first];
    let scales = column_scales(x);
    let y_mean = y.iter().sum::<f64>() / y.len() as f64;
    let y_var = y.iter().map(|v| (v - y_mean).powi(2)).sum::<f64>() / y.len() as f64;
    let y_var = if y_var > 0.0 { y_var } else { 1.0 };
    for _ in 0..config.restarts {
        let mut s = vec![y_var * log_uniform(rng, 0.1, 10.0)];
        for (sd, &(lo, hi)) in scales.iter().zip(&bounds) {
            s.push(clamp_inside(sd * log_uniform(rng, 0.1, 10.0), lo, hi));
        }
        s.push(match config.noise_variance {
            ParamSetting::Fixed(v) => v,
            ParamSetting::Free { initial } => initial * log_uniform(rng, 0.1, 10.0),
        });
        starts.push(s);
    }

    let x_owned = x.to_owned();
    let objective = |p: &[f64]| -> Result<(f64, Vec<f64>)> {
        let kernel = SquaredExponential::new(p[0], p[1..=dims].to_vec())?;
        let gp = ExactGp::fit(x_owned.as_ref(), y, kernel, p[dims + 1], &config.jitter)?;
        let g = gp.gradient()?;
        let mut grad = Vec::with_capacity(dims + 2);
        grad.push(g.variance);
        grad.extend(g.lengthscales);
        grad.push(g.noise_variance);
        Ok((gp.log_marginal_likelihood(), grad))
    };
    let optimisation = maximise(&objective, &space, &starts, &config.optimiser)?;
    let p = &optimisation.params;
    let kernel = SquaredExponential::new(p[0], p[1..=dims].to_vec())?;
    let gp = ExactGp::fit(x, y, kernel, p[dims + 1], &config.jitter)?;
    Ok(FittedGp { gp, optimisation })
}
