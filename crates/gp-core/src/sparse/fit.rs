//! Fitting a sparse GP: s², the length scales, σ² and optionally the inducing inputs, by
//! maximising the sparse bound with the optimiser of the exact fit (argmin's L-BFGS on a
//! `Vec<f64>`, seeded restarts drawn as the exact fit draws them).
//!
//! Natural parameter vector: (s², l_1..l_D, σ², then Z row by row when the inducing inputs are
//! optimised). The inducing inputs are chosen first, by k-means++ seeding from the generator
//! ([`crate::select_inducing`]); the restarts' draws follow from the same generator.

use faer::{Mat, MatRef};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{SparseGp, SparseMethod, select_inducing, sparse_bound_and_gradient};
use crate::error::{GpError, Result};
use crate::fit::{GpFitConfig, ParamSetting, ValidGpFit, clamp_inside, column_scales};
use crate::kernel::SquaredExponential;
use crate::optimise::{OptimisationResult, log_uniform, maximise};
use crate::regression::validate_training_set;
use crate::transform::{ParameterSpace, Transform};

/// How to fit a sparse SE-ARD GP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SparseFitConfig {
    /// Everything the exact fit has (starts, bounds, optimiser, jitter for K_ZZ); the noise
    /// variance must be strictly positive.
    pub gp: GpFitConfig,
    /// Number of inducing inputs m.
    pub inducing: usize,
    /// VFE or FITC.
    pub method: SparseMethod,
    /// Whether the inducing inputs are optimised along with the hyperparameters.
    pub optimise_inducing: bool,
}

impl Default for SparseFitConfig {
    fn default() -> Self {
        Self {
            gp: GpFitConfig::default(),
            inducing: 500,
            method: SparseMethod::Vfe,
            optimise_inducing: false,
        }
    }
}

/// A [`SparseFitConfig`] checked for an input dimension ([`SparseFitConfig::check`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ValidSparseFit {
    config: SparseFitConfig,
    gp: ValidGpFit,
}

impl SparseFitConfig {
    /// Checks the configuration for inputs of `dims` dimensions: what
    /// [`GpFitConfig::check`] checks, at least one inducing input, and σ² > 0.
    pub fn check(&self, dims: usize) -> Result<ValidSparseFit> {
        let gp = self.gp.check(dims)?;
        if self.inducing == 0 {
            return Err(GpError::InvalidConfig(
                "a sparse GP needs at least one inducing input".into(),
            ));
        }
        let noise = match self.gp.noise_variance {
            ParamSetting::Fixed(v) | ParamSetting::Free { initial: v } => v,
        };
        if noise <= 0.0 {
            return Err(GpError::InvalidHyperparameter {
                name: "noise variance".into(),
                value: noise,
                reason: "a sparse approximation needs a strictly positive noise variance".into(),
            });
        }
        Ok(ValidSparseFit {
            config: self.clone(),
            gp,
        })
    }
}

impl ValidSparseFit {
    /// The configuration as given.
    pub fn config(&self) -> &SparseFitConfig {
        &self.config
    }
}

/// A fitted sparse GP with the record of its optimisation.
#[derive(Debug, Clone)]
pub struct FittedSparseGp {
    /// The sparse GP at the best parameters (inducing inputs included).
    pub gp: SparseGp,
    /// What every start did.
    pub optimisation: OptimisationResult,
}

/// Fits a sparse GP to (x, y) under a checked configuration, the inducing inputs chosen by
/// k-means++ seeding from `rng` (then optimised if the configuration says so).
///
/// ```
/// use gp_core::{SparseFitConfig, fit_sparse, matrix_from_rows};
/// use rand::SeedableRng;
/// let xs: Vec<Vec<f64>> = (0..300).map(|i| vec![i as f64 / 30.0]).collect();
/// let y: Vec<f64> = xs.iter().map(|x| x[0].sin()).collect();
/// let x = matrix_from_rows(&xs)?;
/// let config = SparseFitConfig { inducing: 20, ..Default::default() }.check(1)?;
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// let fitted = fit_sparse(x.as_ref(), &y, &config, &mut rng)?;
/// let p = fitted.gp.predict(matrix_from_rows(&[vec![4.2]])?.as_ref())?;
/// assert!((p.mean[0] - 4.2f64.sin()).abs() < 1e-2);
/// # Ok::<(), gp_core::GpError>(())
/// ```
pub fn fit_sparse<R: Rng + ?Sized>(
    x: MatRef<'_, f64>,
    y: &[f64],
    valid: &ValidSparseFit,
    rng: &mut R,
) -> Result<FittedSparseGp> {
    let dims = valid.gp.dims();
    if x.ncols() != dims {
        return Err(GpError::DimensionMismatch {
            what: "input dimensions against the checked fit configuration".into(),
            expected: dims,
            found: x.ncols(),
        });
    }
    validate_training_set(x, y, &SquaredExponential::new(1.0, vec![1.0; dims])?)?;
    let config = &valid.config;
    let gp_config = &config.gp;
    let z0 = select_inducing(x, config.inducing, rng)?;
    let m = z0.nrows();
    let bounds = valid.gp.lengthscale_bounds();

    // The starts of the exact fit: the configured point, then log-uniform draws.
    let initial_l = gp_config
        .initial_lengthscales
        .clone()
        .unwrap_or_else(|| vec![1.0; dims]);
    let value = |s: &ParamSetting| match *s {
        ParamSetting::Fixed(v) | ParamSetting::Free { initial: v } => v,
    };
    let mut first = vec![value(&gp_config.signal_variance)];
    first.extend(
        initial_l
            .iter()
            .zip(bounds)
            .map(|(&l, &(lo, hi))| clamp_inside(l, lo, hi)),
    );
    first.push(value(&gp_config.noise_variance));
    let mut starts = vec![first];
    let scales = column_scales(x);
    let y_mean = y.iter().sum::<f64>() / y.len() as f64;
    let y_var = y.iter().map(|v| (v - y_mean).powi(2)).sum::<f64>() / y.len() as f64;
    let y_var = if y_var > 0.0 { y_var } else { 1.0 };
    for _ in 0..gp_config.restarts {
        let mut s = vec![y_var * log_uniform(rng, 0.1, 10.0)];
        for (sd, &(lo, hi)) in scales.iter().zip(bounds) {
            s.push(clamp_inside(sd * log_uniform(rng, 0.1, 10.0), lo, hi));
        }
        s.push(match gp_config.noise_variance {
            ParamSetting::Fixed(v) => v,
            ParamSetting::Free { initial } => initial * log_uniform(rng, 0.1, 10.0),
        });
        starts.push(s);
    }
    let mut names: Vec<(String, Transform)> = valid
        .gp
        .parameter_space()
        .names()
        .iter()
        .cloned()
        .zip(valid.gp.parameter_space().transforms().iter().copied())
        .collect();
    if config.optimise_inducing {
        for k in 0..m {
            for d in 0..dims {
                names.push((format!("inducing[{k}][{d}]"), Transform::Identity));
                for s in &mut starts {
                    s.push(z0[(k, d)]);
                }
            }
        }
    }
    let space = ParameterSpace::new(names)?;
    let unpack = |p: &[f64]| -> Result<(SquaredExponential, f64, Mat<f64>)> {
        let kernel = SquaredExponential::new(p[0], p[1..=dims].to_vec())?;
        let z = if config.optimise_inducing {
            let zp = &p[dims + 2..];
            Mat::from_fn(m, dims, |k, d| zp[k * dims + d])
        } else {
            z0.clone()
        };
        Ok((kernel, p[dims + 1], z))
    };
    let objective = |p: &[f64]| -> Result<(f64, Vec<f64>)> {
        let (kernel, noise, z) = unpack(p)?;
        let (f, g) = sparse_bound_and_gradient(
            x,
            y,
            &kernel,
            noise,
            z.as_ref(),
            config.method,
            &gp_config.jitter,
        )?;
        let mut grad = Vec::with_capacity(p.len());
        grad.push(g.variance);
        grad.extend(g.lengthscales);
        grad.push(g.noise_variance);
        if config.optimise_inducing {
            for k in 0..m {
                for d in 0..dims {
                    grad.push(g.inducing[(k, d)]);
                }
            }
        }
        Ok((f, grad))
    };
    let optimisation = maximise(&objective, &space, &starts, &gp_config.optimiser)?;
    let (kernel, noise, z) = unpack(&optimisation.params)?;
    let gp = SparseGp::new(
        x,
        y,
        kernel,
        noise,
        z.as_ref(),
        config.method,
        &gp_config.jitter,
    )?;
    Ok(FittedSparseGp { gp, optimisation })
}
