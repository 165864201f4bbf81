//! The fleet kernel made sparse: inducing inputs Z shared by every member, inducing variables
//! u_a = f_a(Z) with covariance G ⊗ K_ZZ, and the collapsed VFE bound or FITC of gp-core's
//! coregionalized sparse engine (docs/derivations.md §11).
//!
//! Shared inputs make the approximation the exact fleet model with k_SE replaced by its
//! Nyström approximation k(x, Z) K_ZZ⁻¹ k(Z, x') (Q_ab = G_ab K_aZ K_ZZ⁻¹ K_Zb): the
//! target borrows from a source through the same G as in the exact model, and with Z holding
//! every member's inputs the bound is the exact log likelihood. Cost: O(N m²) over all members'
//! N samples (each member's data touches only its own m × m block) plus a factorisation of the
//! Mm × Mm posterior precision of the inducing variables, O(M³m³); memory O(M²m²), no N × N
//! or N × m matrix. Any G works, so the ICM kernel comes along ([`SparseIcmGp`]).

use std::sync::Arc;

use faer::{Mat, MatRef};
use gp_core::internal::{
    SparseMember, SparseProblem, clamp_inside, column_scales, coreg_sparse_bound,
    lengthscale_transforms,
};
use gp_core::{
    JitterPolicy, OptimisationResult, ParamSetting, ParameterSpace, Prediction, SparseMethod,
    SparsePosterior, Transform, log_uniform, maximise, select_inducing,
};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::data::FleetData;
use crate::error::{FleetError, Result};
use crate::factor::BlockSums;
use crate::kernel::{FleetKernel, IcmKernel};
use crate::model::{CoregFitConfig, CoregKernel};

/// How to fit a sparse coregionalized GP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SparseCoregFitConfig {
    /// What the exact fleet fit takes (bounds, restarts, optimiser, jitter for K_ZZ). The noise
    /// setting applies to every member's own noise variance and must be strictly positive;
    /// `solver` is not used.
    pub coreg: CoregFitConfig,
    /// Number of inducing inputs m (shared by the members).
    pub inducing: usize,
    /// VFE or FITC.
    pub method: SparseMethod,
    /// Whether the inducing inputs are optimised.
    pub optimise_inducing: bool,
}

impl Default for SparseCoregFitConfig {
    fn default() -> Self {
        Self {
            coreg: CoregFitConfig {
                noise_variance: ParamSetting::Free { initial: 1e-2 },
                ..CoregFitConfig::default()
            },
            inducing: 500,
            method: SparseMethod::Vfe,
            optimise_inducing: false,
        }
    }
}

/// A [`SparseCoregFitConfig`] checked for an input dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidSparseCoregFit {
    config: SparseCoregFitConfig,
    lengthscales: Vec<(String, Transform)>,
    noise: Transform,
    dims: usize,
}

impl SparseCoregFitConfig {
    /// Checks the configuration for inputs of `dims` dimensions: what
    /// [`CoregFitConfig::check`] checks, m ≥ 1 and σ² > 0.
    pub fn check(&self, dims: usize) -> Result<ValidSparseCoregFit> {
        self.coreg.check(dims)?;
        if self.inducing == 0 {
            return Err(FleetError::InvalidParameter {
                name: "inducing".into(),
                value: 0.0,
                reason: "a sparse GP needs at least one inducing input".into(),
            });
        }
        let noise0 = noise_value(&self.coreg.noise_variance);
        if noise0 <= 0.0 {
            return Err(FleetError::InvalidParameter {
                name: "noise variance".into(),
                value: noise0,
                reason: "a sparse approximation needs a strictly positive noise variance".into(),
            });
        }
        Ok(ValidSparseCoregFit {
            config: self.clone(),
            lengthscales: lengthscale_transforms(&vec![self.coreg.lengthscale_bounds; dims]),
            noise: match self.coreg.noise_variance {
                ParamSetting::Fixed(v) => Transform::Fixed(v),
                ParamSetting::Free { .. } => Transform::Softplus,
            },
            dims,
        })
    }
}

impl ValidSparseCoregFit {
    /// The configuration as given.
    pub fn config(&self) -> &SparseCoregFitConfig {
        &self.config
    }
}

fn noise_value(s: &ParamSetting) -> f64 {
    match *s {
        ParamSetting::Fixed(v) | ParamSetting::Free { initial: v } => v,
    }
}

/// Gradient of a sparse coregionalized bound.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseCoregGradient {
    /// ∂F/∂l_d.
    pub lengthscales: Vec<f64>,
    /// ∂F/∂θ for the coregionalization parameters, in the kernel's order.
    pub g_params: Vec<f64>,
    /// ∂F/∂σ_a² per member.
    pub noise: Vec<f64>,
    /// ∂F/∂Z (m × D).
    pub inducing: Mat<f64>,
}

/// A sparse coregionalized GP: the bound's value and the target's predictive (the inducing
/// inputs and O(m²) numbers; the training data are not kept).
#[derive(Debug, Clone)]
pub struct SparseCoregGp<K: CoregKernel> {
    kernel: K,
    target: usize,
    noise: Vec<f64>,
    method: SparseMethod,
    bound: f64,
    jitter: f64,
    posterior: SparsePosterior,
    optimisation: Option<OptimisationResult>,
}

/// The sparse fleet GP.
pub type SparseFleetGp = SparseCoregGp<FleetKernel>;
/// The sparse ICM GP.
pub type SparseIcmGp = SparseCoregGp<IcmKernel>;

fn check_inputs<K: CoregKernel>(
    data: &FleetData,
    target: usize,
    kernel: &K,
    noise: &[f64],
    z: MatRef<'_, f64>,
) -> Result<()> {
    let m = data.members();
    if kernel.members() != m {
        return Err(FleetError::DimensionMismatch {
            what: "kernel members against data members".into(),
            expected: m,
            found: kernel.members(),
        });
    }
    if target >= m {
        return Err(FleetError::TargetOutOfRange { target, members: m });
    }
    if data.n_samples(target) == 0 {
        return Err(FleetError::EmptyTarget { target });
    }
    if noise.len() != m {
        return Err(FleetError::DimensionMismatch {
            what: "noise variances (one per member)".into(),
            expected: m,
            found: noise.len(),
        });
    }
    if z.ncols() != data.dims() {
        return Err(FleetError::DimensionMismatch {
            what: "inducing input dimensions against data dimensions".into(),
            expected: data.dims(),
            found: z.ncols(),
        });
    }
    Ok(())
}

fn evaluate<K: CoregKernel>(
    data: &FleetData,
    kernel: &K,
    noise: &[f64],
    z: MatRef<'_, f64>,
    method: SparseMethod,
    jitter: &JitterPolicy,
    gradient: bool,
) -> Result<gp_core::internal::CoregSparseBound> {
    let g = kernel.g();
    let members: Vec<SparseMember<'_>> = (0..data.members())
        .map(|a| SparseMember {
            x: data.x(a),
            y: data.y(a),
            noise: noise[a],
        })
        .collect();
    let problem = SparseProblem {
        lengthscales: kernel.lengthscales(),
        z,
        g: g.as_ref(),
        members: &members,
        method,
        jitter,
    };
    Ok(coreg_sparse_bound(&problem, gradient)?)
}

impl<K: CoregKernel> SparseCoregGp<K> {
    /// Evaluates the sparse model with fixed parameters (per-member noise variances > 0,
    /// inducing inputs `z`) on `data`, predicting member `target`.
    pub fn new(
        data: &FleetData,
        target: usize,
        kernel: K,
        noise: Vec<f64>,
        z: MatRef<'_, f64>,
        method: SparseMethod,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        check_inputs(data, target, &kernel, &noise, z)?;
        let b = evaluate(data, &kernel, &noise, z, method, jitter, false)?;
        let posterior =
            SparsePosterior::from_bound(&b, target, kernel.lengthscales(), z, noise[target])?;
        Ok(Self {
            kernel,
            target,
            noise,
            method,
            bound: b.value,
            jitter: b.jitter,
            posterior,
            optimisation: None,
        })
    }

    /// The bound and its gradient (length scales, G's parameters, noises, inducing inputs)
    /// without building a model.
    pub fn bound_and_gradient(
        data: &FleetData,
        kernel: &K,
        noise: &[f64],
        z: MatRef<'_, f64>,
        method: SparseMethod,
        jitter: &JitterPolicy,
    ) -> Result<(f64, SparseCoregGradient)> {
        check_inputs(data, kernel_target_free(data), kernel, noise, z)?;
        let b = evaluate(data, kernel, noise, z, method, jitter, true)?;
        let g = b.gradient.expect("the gradient was asked for");
        // gp-core gives ∂F/∂G_ab; the kernels take T with ∂F/∂θ = ½ Σ_ab T_ab ∂G_ab/∂θ.
        let t = Mat::from_fn(g.g.nrows(), g.g.ncols(), |a, c| 2.0 * g.g[(a, c)]);
        Ok((
            b.value,
            SparseCoregGradient {
                lengthscales: g.lengthscales,
                g_params: kernel.g_gradient(&BlockSums::Dense(t)),
                noise: g.noise,
                inducing: g.inducing,
            },
        ))
    }

    /// The kernel.
    pub fn kernel(&self) -> &K {
        &self.kernel
    }

    /// The predicted member.
    pub fn target(&self) -> usize {
        self.target
    }

    /// Noise variances per member.
    pub fn noise_variances(&self) -> &[f64] {
        &self.noise
    }

    /// The approximation.
    pub fn method(&self) -> SparseMethod {
        self.method
    }

    /// The bound (VFE) or FITC log likelihood.
    pub fn bound(&self) -> f64 {
        self.bound
    }

    /// The absolute jitter K_ZZ needed.
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// The inducing inputs.
    pub fn inducing(&self) -> MatRef<'_, f64> {
        self.posterior.inducing()
    }

    /// The target's predictive (what an agent needs to keep).
    pub fn posterior(&self) -> &SparsePosterior {
        &self.posterior
    }

    /// The record of the optimisation (None for a model with given parameters).
    pub fn optimisation(&self) -> Option<&OptimisationResult> {
        self.optimisation.as_ref()
    }

    /// The target's row of corr(G).
    pub fn target_correlation(&self) -> Vec<f64> {
        let c = crate::kernel::correlation(self.kernel.g().as_ref());
        (0..self.kernel.members())
            .map(|j| c[(self.target, j)])
            .collect()
    }

    /// Latent predictive mean and variance of the target at the rows of `x_star`.
    pub fn predict(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        Ok(self.posterior.predict(x_star)?)
    }

    /// Fits the parameters (length scales, G's, one noise variance per member, and the
    /// inducing inputs if configured) by maximising the bound from `initial` plus the
    /// configured restarts. The inducing inputs are chosen first by k-means++ seeding over all
    /// members' inputs, from `rng`.
    pub fn fit_from<R: Rng>(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        initial: K,
        valid: &ValidSparseCoregFit,
        rng: &mut R,
    ) -> Result<Self> {
        let data = data.into();
        let config = &valid.config;
        let coreg = &config.coreg;
        let dims = data.dims();
        if dims != valid.dims {
            return Err(FleetError::DimensionMismatch {
                what: "input dimensions against the checked fit configuration".into(),
                expected: valid.dims,
                found: dims,
            });
        }
        let mm = data.members();
        let noise0 = noise_value(&coreg.noise_variance);
        check_inputs(
            &data,
            target,
            &initial,
            &vec![noise0; mm],
            Mat::<f64>::zeros(0, dims).as_ref(),
        )?;
        let pooled = data.pooled().0;
        let z0 = select_inducing(pooled.as_ref(), config.inducing, rng)?;
        let m = z0.nrows();
        let (lo, hi) = coreg.lengthscale_bounds;

        let mut names = valid.lengthscales.clone();
        let g_transforms = initial.g_param_transforms();
        let n_g = g_transforms.len();
        names.extend(g_transforms);
        for a in 0..mm {
            names.push((format!("noise_variance[{a}]"), valid.noise));
        }
        if config.optimise_inducing {
            for k in 0..m {
                for d in 0..dims {
                    names.push((format!("inducing[{k}][{d}]"), Transform::Identity));
                }
            }
        }
        let space = ParameterSpace::new(names)?;
        let pack = |ls: &[f64], g: &[f64], noise: &[f64]| {
            let mut p: Vec<f64> = ls.iter().map(|&l| clamp_inside(l, lo, hi)).collect();
            p.extend_from_slice(g);
            p.extend_from_slice(noise);
            if config.optimise_inducing {
                for k in 0..m {
                    for d in 0..dims {
                        p.push(z0[(k, d)]);
                    }
                }
            }
            p
        };
        let mut starts = vec![pack(
            initial.lengthscales(),
            &initial.g_params(),
            &vec![noise0; mm],
        )];
        let scales = column_scales(pooled.as_ref());
        let variances = output_variances(&data);
        for _ in 0..coreg.restarts {
            let ls: Vec<f64> = scales
                .iter()
                .map(|s| s * log_uniform(rng, 0.1, 10.0))
                .collect();
            let g = initial.random_g_params(&variances, rng);
            let noise: Vec<f64> = (0..mm)
                .map(|_| match coreg.noise_variance {
                    ParamSetting::Fixed(v) => v,
                    ParamSetting::Free { initial } => initial * log_uniform(rng, 0.1, 10.0),
                })
                .collect();
            starts.push(pack(&ls, &g, &noise));
        }
        let unpack = |p: &[f64]| -> Result<(K, Vec<f64>, Mat<f64>)> {
            let kernel = initial.with_params(&p[dims..dims + n_g], p[..dims].to_vec())?;
            let noise = p[dims + n_g..dims + n_g + mm].to_vec();
            let z = if config.optimise_inducing {
                let zp = &p[dims + n_g + mm..];
                Mat::from_fn(m, dims, |k, d| zp[k * dims + d])
            } else {
                z0.clone()
            };
            Ok((kernel, noise, z))
        };
        let objective = |p: &[f64]| -> gp_core::Result<(f64, Vec<f64>)> {
            let run = || -> Result<(f64, Vec<f64>)> {
                let (kernel, noise, z) = unpack(p)?;
                let (f, g) = Self::bound_and_gradient(
                    &data,
                    &kernel,
                    &noise,
                    z.as_ref(),
                    config.method,
                    &coreg.jitter,
                )?;
                let mut grad = g.lengthscales;
                grad.extend(g.g_params);
                grad.extend(g.noise);
                if config.optimise_inducing {
                    for k in 0..m {
                        for d in 0..dims {
                            grad.push(g.inducing[(k, d)]);
                        }
                    }
                }
                Ok((f, grad))
            };
            run().map_err(|e| match e {
                FleetError::Gp(g) => g,
                other => gp_core::GpError::External(gp_core::ExternalError::new(other)),
            })
        };
        let optimisation = maximise(&objective, &space, &starts, &coreg.optimiser)?;
        let (kernel, noise, z) = unpack(&optimisation.params)?;
        let mut gp = Self::new(
            &data,
            target,
            kernel,
            noise,
            z.as_ref(),
            config.method,
            &coreg.jitter,
        )?;
        gp.optimisation = Some(optimisation);
        Ok(gp)
    }
}

/// Any member with samples: the bound itself does not depend on which member is predicted.
fn kernel_target_free(data: &FleetData) -> usize {
    (0..data.members())
        .find(|&a| data.n_samples(a) > 0)
        .unwrap_or(0)
}

fn output_variances(data: &FleetData) -> Vec<f64> {
    let var = |y: &[f64]| {
        let n = y.len() as f64;
        let m = y.iter().sum::<f64>() / n;
        y.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n
    };
    (0..data.members())
        .map(|m| {
            let y = data.y(m);
            let v = if y.len() > 1 { var(y) } else { 0.0 };
            if v > 0.0 { v } else { 1.0 }
        })
        .collect()
}

impl SparseIcmGp {
    /// Fits the sparse ICM of rank `rank` (1 ≤ rank ≤ M) for `target` from GPy's start
    /// ([`IcmKernel::gpy_start`], drawn from `rng`) plus the configured restarts: the exact
    /// ICM's model with the inducing inputs shared by the members.
    pub fn fit_rank<R: Rng>(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        rank: usize,
        config: &ValidSparseCoregFit,
        rng: &mut R,
    ) -> Result<Self> {
        let data = data.into();
        // fit_from checks the target against the members (after the start's draws).
        let initial = IcmKernel::gpy_start(data.members(), rank, data.dims(), rng)?;
        Self::fit_from(data, target, initial, config, rng)
    }
}

impl SparseFleetGp {
    /// Fits the sparse fleet GP for `target` from the exact fit's reference initialisation
    /// (l = 1, κ = 0.5, w = 0.5·N(0,1)/√(M−1) from `rng`) plus the configured restarts.
    ///
    /// ```
    /// use fleet_coreg::{FleetData, SparseCoregFitConfig, SparseFleetGp};
    /// use rand::SeedableRng;
    /// let xt: Vec<Vec<f64>> = (0..6).map(|i| vec![i as f64]).collect();
    /// let xs: Vec<Vec<f64>> = (0..300).map(|i| vec![i as f64 / 50.0]).collect();
    /// let data = FleetData::from_rows(&[
    ///     (xt.clone(), xt.iter().map(|x| x[0].sin()).collect()),
    ///     (xs.clone(), xs.iter().map(|x| 2.0 * x[0].sin()).collect()),
    /// ])?;
    /// // Noise-free data: a small fixed noise variance keeps the bound tight.
    /// let mut config = SparseCoregFitConfig { inducing: 25, ..Default::default() };
    /// config.coreg.noise_variance = gp_core::ParamSetting::Fixed(1e-4);
    /// let config = config.check(1)?;
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// let gp = SparseFleetGp::fit(data, 0, &config, &mut rng)?;
    /// assert!(gp.target_correlation()[1].abs() > 0.9);
    /// let p = gp.predict(gp_core::faer::Mat::from_fn(1, 1, |_, _| 2.5).as_ref())?;
    /// assert!((p.mean[0] - 2.5f64.sin()).abs() < 0.05);
    /// # Ok::<(), fleet_coreg::FleetError>(())
    /// ```
    pub fn fit<R: Rng>(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        config: &ValidSparseCoregFit,
        rng: &mut R,
    ) -> Result<Self> {
        let data = data.into();
        let m = data.members();
        if target >= m {
            return Err(FleetError::TargetOutOfRange { target, members: m });
        }
        let initial = FleetKernel::reference_start(m, target, data.dims(), rng)?;
        Self::fit_from(data, target, initial, config, rng)
    }
}
