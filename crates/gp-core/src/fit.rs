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
#[serde(deny_unknown_fields)]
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

/// A [`GpFitConfig`] checked against an input dimension, with everything derived from it: the
/// length-scale bounds of every dimension, the length scales of the first start, and the
/// optimiser's [`ParameterSpace`]. Made by [`GpFitConfig::check`]; [`fit_hyperparameters`]
/// takes it, so a configuration used for many fits is validated once.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidGpFit {
    config: GpFitConfig,
    lengthscale_bounds: Vec<(f64, f64)>,
    initial_lengthscales: Vec<f64>,
    space: ParameterSpace,
}

impl GpFitConfig {
    /// Checks the configuration for inputs of `dims` dimensions: at least one dimension, one
    /// initial length scale and one pair of per-dimension bounds (when given) per dimension,
    /// 0 < lo < hi for every pair of bounds, s² > 0, σ² ≥ 0, and a jitter policy that terminates.
    ///
    /// ```
    /// use gp_core::{GpError, GpFitConfig};
    /// let valid = GpFitConfig::default().check(2)?;
    /// assert_eq!(valid.lengthscale_bounds(), &[(1e-5, 1e5), (1e-5, 1e5)]);
    /// let bad = GpFitConfig { lengthscale_bounds: (2.0, 1.0), ..Default::default() };
    /// assert!(matches!(bad.check(2), Err(GpError::InvalidConfig(_))));
    /// # Ok::<(), GpError>(())
    /// ```
    pub fn check(&self, dims: usize) -> Result<ValidGpFit> {
        if dims == 0 {
            return Err(GpError::InvalidConfig(
                "inputs need at least one dimension".into(),
            ));
        }
        let initial_lengthscales = match &self.initial_lengthscales {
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
        ensure_positive("signal variance", self.signal_variance.value())?;
        if self.noise_variance.value() < 0.0 || !self.noise_variance.value().is_finite() {
            return Err(GpError::InvalidHyperparameter {
                name: "noise variance".into(),
                value: self.noise_variance.value(),
                reason: "must be finite and non-negative".into(),
            });
        }
        let lengthscale_bounds = match &self.lengthscale_bounds_per_dim {
            None => vec![self.lengthscale_bounds; dims],
            Some(b) if b.len() == dims => b.clone(),
            Some(b) => {
                return Err(GpError::DimensionMismatch {
                    what: "per-dimension length-scale bounds against input dimensions".into(),
                    expected: dims,
                    found: b.len(),
                });
            }
        };
        self.jitter.validate()?;
        self.optimiser.validate()?;
        // s², l_1..l_D, σ²; each length scale through a log-logistic map onto its own bounds.
        let mut p = vec![(
            "signal_variance".to_string(),
            transform_of(&self.signal_variance, Transform::Softplus),
        )];
        p.extend(lengthscale_transforms(&lengthscale_bounds));
        p.push((
            "noise_variance".to_string(),
            transform_of(&self.noise_variance, Transform::Softplus),
        ));
        let space = ParameterSpace::new(p)?;
        Ok(ValidGpFit {
            config: self.clone(),
            lengthscale_bounds,
            initial_lengthscales,
            space,
        })
    }
}

impl ValidGpFit {
    /// The configuration as given.
    pub fn config(&self) -> &GpFitConfig {
        &self.config
    }

    /// Number of input dimensions it was checked for.
    pub fn dims(&self) -> usize {
        self.lengthscale_bounds.len()
    }

    /// The bounds of every length scale: the per-dimension bounds when given, else the global
    /// ones for every dimension.
    pub fn lengthscale_bounds(&self) -> &[(f64, f64)] {
        &self.lengthscale_bounds
    }

    /// The optimiser's parameter space: s², l_1..l_D, σ² (natural order).
    pub fn parameter_space(&self) -> &ParameterSpace {
        &self.space
    }
}

/// The optimiser transforms of length scales with these bounds (`lengthscale[d]`, a log-logistic
/// map onto (lo, hi)): shared by every model of the workspace that fits SE length scales.
pub fn lengthscale_transforms(bounds: &[(f64, f64)]) -> Vec<(String, Transform)> {
    bounds
        .iter()
        .enumerate()
        .map(|(d, &(lo, hi))| {
            (
                format!("lengthscale[{d}]"),
                Transform::LogLogistic { lo, hi },
            )
        })
        .collect()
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

/// Fits s², the length scales and σ² by maximising the log marginal likelihood, under a
/// configuration checked for the inputs' dimension ([`GpFitConfig::check`]).
///
/// ```
/// use gp_core::{GpFitConfig, ParamSetting, fit_hyperparameters, matrix_from_rows};
/// use rand::SeedableRng;
/// let xs: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64 / 4.0]).collect();
/// let y: Vec<f64> = xs.iter().map(|x| x[0].sin()).collect();
/// let x = matrix_from_rows(&xs).unwrap();
/// let config = GpFitConfig { noise_variance: ParamSetting::Fixed(1e-6), ..Default::default() };
/// let config = config.check(x.ncols()).unwrap();
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
/// let fitted = fit_hyperparameters(x.as_ref(), &y, &config, &mut rng).unwrap();
/// assert!(fitted.gp.kernel().lengthscales()[0] > 0.3);
/// ```
pub fn fit_hyperparameters<R: Rng + ?Sized>(
    x: MatRef<'_, f64>,
    y: &[f64],
    valid: &ValidGpFit,
    rng: &mut R,
) -> Result<FittedGp> {
    let dims = valid.dims();
    if x.ncols() != dims {
        return Err(GpError::DimensionMismatch {
            what: "input dimensions against the checked fit configuration".into(),
            expected: dims,
            found: x.ncols(),
        });
    }
    let probe = SquaredExponential::new(1.0, vec![1.0; dims])?;
    validate_training_set(x, y, &probe)?;
    let config = &valid.config;
    let bounds = &valid.lengthscale_bounds;

    let mut first = vec![config.signal_variance.value()];
    first.extend(
        valid
            .initial_lengthscales
            .iter()
            .zip(bounds)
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
        for (sd, &(lo, hi)) in scales.iter().zip(bounds) {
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
    let optimisation = maximise(&objective, &valid.space, &starts, &config.optimiser)?;
    let p = &optimisation.params;
    let kernel = SquaredExponential::new(p[0], p[1..=dims].to_vec())?;
    let gp = ExactGp::fit(x, y, kernel, p[dims + 1], &config.jitter)?;
    Ok(FittedGp { gp, optimisation })
}
