//! Coregionalized GP models fitted by evidence maximisation: [`FleetGp`] and [`IcmGp`].
//!
//! Natural parameter vector of the optimiser: (l_1..l_D, coregionalization parameters, σ²). The
//! length scales move through a log-logistic map onto their bounds, κ = α² through softplus,
//! the weights are unconstrained (either sign), σ² is fixed (the default, 1e-8 for the
//! deterministic dynamics of the paper) or softplus.
//!
//! Initialisation (docs/derivations.md §3.1, as the reference code): l = 1, κ = 0.5 and weights
//! 0.5·N(0,1)/√(M−1) on the fleet's non-zero pattern (ICM: 0.5·N(0,1)/√M on every entry of W).
//! Never zero or symmetric weights: that is a stationary point of the likelihood. Further starts
//! draw length scales log-uniformly in 0.1–10× each input dimension's standard deviation and
//! scale weights and κ to the variance of each member's outputs.

use std::cell::RefCell;
use std::sync::Arc;

use faer::{Mat, MatRef};
use gp_core::internal::{clamp_inside, column_scales, lengthscale_transforms};
use gp_core::{
    JitterPolicy, OptimisationResult, OptimiserConfig, ParamSetting, ParameterSpace, Prediction,
    Transform, log_uniform, maximise, standard_normal,
};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::data::FleetData;
use crate::error::{FleetError, Result};
use crate::factor::{BlockSums, CoregFactor, CoregMatrix, SolverKind};
use crate::kernel::{FleetKernel, IcmKernel, correlation};

/// What a coregionalization matrix must provide to be fitted.
pub trait CoregKernel: Clone + std::fmt::Debug {
    /// Number of members M.
    fn members(&self) -> usize;
    /// Shared SE length scales.
    fn lengthscales(&self) -> &[f64];
    /// The coregionalization matrix G.
    fn g(&self) -> Mat<f64>;
    /// G in the form the solvers take: dense unless the kernel knows a sparser one.
    fn coreg_matrix(&self) -> CoregMatrix {
        CoregMatrix::Dense(self.g())
    }
    /// Coregionalization parameters in the kernel's own order.
    fn g_params(&self) -> Vec<f64>;
    /// Name and optimiser transform of each coregionalization parameter.
    fn g_param_transforms(&self) -> Vec<(String, Transform)>;
    /// The same kernel shape with other parameters.
    fn with_params(&self, g_params: &[f64], lengthscales: Vec<f64>) -> Result<Self>;
    /// ½ Σ_ab T\[a,b\] ∂G\[a,b\]/∂θ per coregionalization parameter.
    fn g_gradient(&self, block_sums: &BlockSums) -> Vec<f64>;
    /// Coregionalization parameters of a random start, scaled to per-member output variances.
    fn random_g_params(&self, output_variance: &[f64], rng: &mut dyn rand::Rng) -> Vec<f64>;
    /// The solvers this kernel allows.
    fn supports(&self, solver: SolverKind) -> bool;
}

impl CoregKernel for FleetKernel {
    fn members(&self) -> usize {
        FleetKernel::members(self)
    }
    fn lengthscales(&self) -> &[f64] {
        FleetKernel::lengthscales(self)
    }
    fn g(&self) -> Mat<f64> {
        FleetKernel::g(self)
    }
    fn coreg_matrix(&self) -> CoregMatrix {
        CoregMatrix::Arrowhead(self.arrowhead())
    }
    fn g_params(&self) -> Vec<f64> {
        FleetKernel::g_params(self)
    }
    fn g_param_transforms(&self) -> Vec<(String, Transform)> {
        let m = FleetKernel::members(self);
        self.g_param_names()
            .into_iter()
            .enumerate()
            .map(|(i, n)| {
                let t = if i < 2 * (m - 1) {
                    Transform::Identity
                } else {
                    Transform::Softplus
                };
                (n, t)
            })
            .collect()
    }
    fn with_params(&self, g_params: &[f64], lengthscales: Vec<f64>) -> Result<Self> {
        FleetKernel::with_params(self, g_params, lengthscales)
    }
    fn g_gradient(&self, block_sums: &BlockSums) -> Vec<f64> {
        FleetKernel::g_gradient(self, block_sums)
    }
    fn random_g_params(&self, v: &[f64], rng: &mut dyn rand::Rng) -> Vec<f64> {
        let m = FleetKernel::members(self);
        let t = self.target();
        let n = (m - 1).max(1) as f64;
        let mut p = Vec::with_capacity(3 * m - 2);
        for _ in 0..m - 1 {
            p.push(standard_normal(rng) * (v[t] / n).sqrt());
        }
        for k in 0..m - 1 {
            p.push(standard_normal(rng) * v[self.source_member(k)].sqrt());
        }
        for vm in v {
            p.push(vm * log_uniform(rng, 0.05, 1.0));
        }
        p
    }
    fn supports(&self, _solver: SolverKind) -> bool {
        true
    }
}

impl CoregKernel for IcmKernel {
    fn members(&self) -> usize {
        IcmKernel::members(self)
    }
    fn lengthscales(&self) -> &[f64] {
        IcmKernel::lengthscales(self)
    }
    fn g(&self) -> Mat<f64> {
        IcmKernel::g(self)
    }
    fn g_params(&self) -> Vec<f64> {
        IcmKernel::g_params(self)
    }
    fn g_param_transforms(&self) -> Vec<(String, Transform)> {
        let m = IcmKernel::members(self);
        let r = self.rank();
        let mut v: Vec<(String, Transform)> = (0..m * r)
            .map(|i| (format!("W[{}][{}]", i / r, i % r), Transform::Identity))
            .collect();
        v.extend((0..m).map(|i| (format!("kappa[{i}]"), Transform::Softplus)));
        v
    }
    fn with_params(&self, g_params: &[f64], lengthscales: Vec<f64>) -> Result<Self> {
        IcmKernel::with_params(self, g_params, lengthscales)
    }
    fn g_gradient(&self, block_sums: &BlockSums) -> Vec<f64> {
        IcmKernel::g_gradient(self, block_sums)
    }
    fn random_g_params(&self, v: &[f64], rng: &mut dyn rand::Rng) -> Vec<f64> {
        let m = IcmKernel::members(self);
        let r = self.rank();
        let mut p = Vec::with_capacity(m * r + m);
        for a in 0..m {
            for _ in 0..r {
                p.push(standard_normal(rng) * (v[a] / r as f64).sqrt());
            }
        }
        for vm in v {
            p.push(vm * log_uniform(rng, 0.05, 1.0));
        }
        p
    }
    fn supports(&self, solver: SolverKind) -> bool {
        solver == SolverKind::Dense
    }
}

/// How to fit a coregionalized GP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoregFitConfig {
    /// Noise variance σ² (fixed at 1e-8 by default: deterministic dynamics).
    pub noise_variance: ParamSetting,
    /// Bounds of the length scales (the reference: [1e-5, 1e5]).
    pub lengthscale_bounds: (f64, f64),
    /// Random starts after the first.
    pub restarts: usize,
    /// L-BFGS settings.
    pub optimiser: OptimiserConfig,
    /// Cholesky jitter policy.
    pub jitter: JitterPolicy,
    /// The factorisation (ICM always uses the dense one).
    pub solver: SolverKind,
}

impl Default for CoregFitConfig {
    fn default() -> Self {
        Self {
            noise_variance: ParamSetting::Fixed(1e-8),
            lengthscale_bounds: (1e-5, 1e5),
            restarts: 2,
            optimiser: OptimiserConfig::default(),
            jitter: JitterPolicy::default(),
            solver: SolverKind::Block,
        }
    }
}

/// A [`CoregFitConfig`] checked against an input dimension, with the optimiser transforms of the
/// length scales and of the noise variance (the coregionalization parameters' come from the
/// kernel). Made by [`CoregFitConfig::check`]; the fits take it, so a configuration used for many
/// fits is validated once.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidCoregFit {
    config: CoregFitConfig,
    lengthscales: Vec<(String, Transform)>,
    noise: Transform,
}

impl CoregFitConfig {
    /// Checks the configuration for inputs of `dims` dimensions: at least one dimension,
    /// 0 < lo < hi for the length-scale bounds, σ² finite and ≥ 0, and a jitter policy that
    /// terminates.
    ///
    /// ```
    /// use fleet_coreg::{CoregFitConfig, FleetError};
    /// assert!(CoregFitConfig::default().check(2).is_ok());
    /// let bad = CoregFitConfig { lengthscale_bounds: (0.0, 1.0), ..Default::default() };
    /// assert!(matches!(bad.check(2), Err(FleetError::Gp(_))));
    /// ```
    pub fn check(&self, dims: usize) -> Result<ValidCoregFit> {
        if dims == 0 {
            return Err(FleetError::DimensionMismatch {
                what: "input dimension (at least one)".into(),
                expected: 1,
                found: 0,
            });
        }
        let noise0 = match self.noise_variance {
            ParamSetting::Fixed(v) | ParamSetting::Free { initial: v } => v,
        };
        if !(noise0.is_finite() && noise0 >= 0.0) {
            return Err(FleetError::InvalidParameter {
                name: "noise variance".into(),
                value: noise0,
                reason: "must be finite and non-negative".into(),
            });
        }
        self.jitter.validate()?;
        let lengthscales = lengthscale_transforms(&vec![self.lengthscale_bounds; dims]);
        for (_, t) in &lengthscales {
            t.validate()?;
        }
        let noise = match self.noise_variance {
            ParamSetting::Fixed(v) => Transform::Fixed(v),
            ParamSetting::Free { .. } => Transform::Softplus,
        };
        Ok(ValidCoregFit {
            config: self.clone(),
            lengthscales,
            noise,
        })
    }
}

impl ValidCoregFit {
    /// The configuration as given.
    pub fn config(&self) -> &CoregFitConfig {
        &self.config
    }

    /// Number of input dimensions it was checked for.
    pub fn dims(&self) -> usize {
        self.lengthscales.len()
    }
}

/// Gradient of the log marginal likelihood of a coregionalized GP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoregGradient {
    /// ∂/∂l_d.
    pub lengthscales: Vec<f64>,
    /// ∂/∂θ for the coregionalization parameters, in the kernel's order.
    pub g_params: Vec<f64>,
    /// ∂/∂σ².
    pub noise_variance: f64,
}

/// A coregionalized GP over a fleet's data for one output dimension, predicting one member.
#[derive(Debug, Clone)]
pub struct CoregGp<K: CoregKernel> {
    kernel: K,
    target: usize,
    noise: f64,
    solver: SolverKind,
    jitter_policy: JitterPolicy,
    factor: CoregFactor,
    optimisation: Option<OptimisationResult>,
}

/// The paper's sparse fleet GP.
pub type FleetGp = CoregGp<FleetKernel>;
/// The full-rank ICM baseline.
pub type IcmGp = CoregGp<IcmKernel>;

fn output_variances(data: &FleetData) -> Vec<f64> {
    let var = |y: &[f64]| {
        let n = y.len() as f64;
        let m = y.iter().sum::<f64>() / n;
        y.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n
    };
    let (_, pooled) = data.pooled();
    let pooled_var = var(&pooled);
    let fallback = if pooled_var > 0.0 { pooled_var } else { 1.0 };
    (0..data.members())
        .map(|m| {
            let y = data.y(m);
            let v = if y.len() > 1 { var(y) } else { 0.0 };
            if v > 0.0 { v } else { fallback }
        })
        .collect()
}

impl<K: CoregKernel> CoregGp<K> {
    /// Conditions the model with fixed parameters on `data` and predicts member `target`.
    pub fn new(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        kernel: K,
        noise_variance: f64,
        solver: SolverKind,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        let data = data.into();
        Self::check_shape(&data, target, &kernel, solver)?;
        let factor = CoregFactor::new(
            data,
            target,
            kernel.coreg_matrix(),
            kernel.lengthscales(),
            noise_variance,
            solver,
            jitter,
        )?;
        Ok(Self {
            kernel,
            target,
            noise: noise_variance,
            solver,
            jitter_policy: *jitter,
            factor,
            optimisation: None,
        })
    }

    fn check_shape(data: &FleetData, target: usize, kernel: &K, solver: SolverKind) -> Result<()> {
        if kernel.members() != data.members() {
            return Err(FleetError::DimensionMismatch {
                what: "kernel members against data members".into(),
                expected: data.members(),
                found: kernel.members(),
            });
        }
        if target >= data.members() {
            return Err(FleetError::TargetOutOfRange {
                target,
                members: data.members(),
            });
        }
        if data.n_samples(target) == 0 {
            return Err(FleetError::EmptyTarget { target });
        }
        if !kernel.supports(solver) {
            return Err(FleetError::InvalidParameter {
                name: "solver".into(),
                value: f64::NAN,
                reason: format!("{solver:?} is not available for this kernel"),
            });
        }
        Ok(())
    }

    /// Fits the parameters by evidence maximisation from `initial` (its parameters are the first
    /// start) plus `config.restarts` random starts drawn from `rng`.
    pub fn fit_from<R: Rng>(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        initial: K,
        valid: &ValidCoregFit,
        rng: &mut R,
    ) -> Result<Self> {
        let data = data.into();
        let config = &valid.config;
        Self::check_shape(&data, target, &initial, config.solver)?;
        let dims = data.dims();
        if dims != valid.dims() {
            return Err(FleetError::DimensionMismatch {
                what: "input dimensions against the checked fit configuration".into(),
                expected: valid.dims(),
                found: dims,
            });
        }
        let (lo, hi) = config.lengthscale_bounds;
        let mut names = valid.lengthscales.clone();
        let g_transforms = initial.g_param_transforms();
        let n_g = g_transforms.len();
        names.extend(g_transforms);
        names.push(("noise_variance".into(), valid.noise));
        let space = ParameterSpace::new(names)?;
        let noise0 = match config.noise_variance {
            ParamSetting::Fixed(v) | ParamSetting::Free { initial: v } => v,
        };
        let pack = |ls: &[f64], g: &[f64], noise: f64| {
            let mut p: Vec<f64> = ls.iter().map(|&l| clamp_inside(l, lo, hi)).collect();
            p.extend_from_slice(g);
            p.push(noise);
            p
        };
        let mut starts = vec![pack(initial.lengthscales(), &initial.g_params(), noise0)];
        let scales = column_scales(data.pooled().0.as_ref());
        let variances = output_variances(&data);
        for _ in 0..config.restarts {
            let ls: Vec<f64> = scales
                .iter()
                .map(|s| s * log_uniform(rng, 0.1, 10.0))
                .collect();
            let g = initial.random_g_params(&variances, rng);
            let noise = match config.noise_variance {
                ParamSetting::Fixed(v) => v,
                ParamSetting::Free { initial } => initial * log_uniform(rng, 0.1, 10.0),
            };
            starts.push(pack(&ls, &g, noise));
        }

        // The optimiser evaluates the likelihood hundreds of times on the same data: each
        // evaluation refactorises in the storage of the previous one (same numbers, no
        // allocation of the block matrices). A failed evaluation drops the storage.
        let previous: RefCell<Option<CoregFactor>> = RefCell::new(None);
        let objective = |p: &[f64]| -> gp_core::Result<(f64, Vec<f64>)> {
            let kernel = initial
                .with_params(&p[dims..dims + n_g], p[..dims].to_vec())
                .map_err(to_gp_error)?;
            let (g, noise) = (kernel.coreg_matrix(), p[dims + n_g]);
            let (factor, parts) = match previous.borrow_mut().take() {
                Some(f) => {
                    f.refactor_with_gradient(g, kernel.lengthscales(), noise, &config.jitter)
                }
                None => CoregFactor::new_with_gradient(
                    data.clone(),
                    target,
                    g,
                    kernel.lengthscales(),
                    noise,
                    config.solver,
                    &config.jitter,
                ),
            }
            .map_err(to_gp_error)?;
            let mut grad = parts.lengthscales;
            grad.extend(kernel.g_gradient(&parts.block_sums));
            grad.push(parts.noise_variance);
            let value = factor.log_marginal_likelihood();
            *previous.borrow_mut() = Some(factor);
            Ok((value, grad))
        };
        let optimisation = maximise(&objective, &space, &starts, &config.optimiser)?;
        let p = &optimisation.params;
        let kernel = initial.with_params(&p[dims..dims + n_g], p[..dims].to_vec())?;
        let mut gp = Self::new(
            data,
            target,
            kernel,
            p[dims + n_g],
            config.solver,
            &config.jitter,
        )?;
        gp.optimisation = Some(optimisation);
        Ok(gp)
    }

    /// Attaches the record of an optimisation (e.g. of a fit on rescaled outputs).
    pub fn set_optimisation(&mut self, optimisation: Option<OptimisationResult>) {
        self.optimisation = optimisation;
    }

    /// The kernel (fitted or given).
    pub fn kernel(&self) -> &K {
        &self.kernel
    }

    /// The predicted member.
    pub fn target(&self) -> usize {
        self.target
    }

    /// The noise variance σ².
    pub fn noise_variance(&self) -> f64 {
        self.noise
    }

    /// The factorisation in use.
    pub fn solver(&self) -> SolverKind {
        self.solver
    }

    /// The jitter policy in use.
    pub fn jitter_policy(&self) -> &JitterPolicy {
        &self.jitter_policy
    }

    /// The absolute jitter the factorisation needed (0 when none).
    pub fn jitter(&self) -> f64 {
        self.factor.jitter()
    }

    /// The training data.
    pub fn data(&self) -> &FleetData {
        self.factor.data()
    }

    /// The record of the optimisation (None for a model built with fixed parameters).
    pub fn optimisation(&self) -> Option<&OptimisationResult> {
        self.optimisation.as_ref()
    }

    /// The coregionalization matrix G.
    pub fn g(&self) -> Mat<f64> {
        self.kernel.g()
    }

    /// corr(G).
    pub fn correlation(&self) -> Mat<f64> {
        correlation(self.kernel.g().as_ref())
    }

    /// The target's row of corr(G).
    pub fn target_correlation(&self) -> Vec<f64> {
        let c = self.correlation();
        (0..self.kernel.members())
            .map(|j| c[(self.target, j)])
            .collect()
    }

    /// The shared SE length scales.
    pub fn lengthscales(&self) -> &[f64] {
        self.kernel.lengthscales()
    }

    /// log p(y).
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.factor.log_marginal_likelihood()
    }

    /// ∂ log p(y) / ∂θ for every parameter ([`FleetError::Gp`] with gp-core's allocation error
    /// when the dense solver's C⁻¹ cannot be allocated).
    pub fn gradient(&self) -> Result<CoregGradient> {
        let parts = self.factor.gradient_parts()?;
        Ok(CoregGradient {
            g_params: self.kernel.g_gradient(&parts.block_sums),
            lengthscales: parts.lengthscales,
            noise_variance: parts.noise_variance,
        })
    }

    /// Latent predictive mean and variance of the target at the rows of `x_star`.
    pub fn predict(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        self.factor.predict(x_star)
    }

    /// The same model with another factorisation (for checks and benchmarks).
    pub fn with_solver(&self, solver: SolverKind) -> Result<Self> {
        let mut gp = Self::new(
            self.factor.data().clone(),
            self.target,
            self.kernel.clone(),
            self.noise,
            solver,
            &self.jitter_policy,
        )?;
        gp.optimisation = self.optimisation.clone();
        Ok(gp)
    }
}

/// A fleet error inside gp-core's optimiser: gp-core's own errors as they are, the others kept
/// whole as the source.
fn to_gp_error(e: FleetError) -> gp_core::GpError {
    match e {
        FleetError::Gp(g) => g,
        other => gp_core::GpError::External(gp_core::ExternalError::new(other)),
    }
}

/// The fleet gradient split by parameter kind, as `cargo xtask gp eval` reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetGradient {
    /// ∂/∂l_d.
    pub lengthscales: Vec<f64>,
    /// ∂/∂w_{t,s} per source.
    pub w_target: Vec<f64>,
    /// ∂/∂w_{s,s} per source.
    pub w_source: Vec<f64>,
    /// ∂/∂κ_m.
    pub kappa: Vec<f64>,
    /// ∂/∂α_m = 2 α_m ∂/∂κ_m.
    pub alpha: Vec<f64>,
    /// ∂/∂σ².
    pub noise_variance: f64,
}

impl FleetGp {
    /// Fits the sparse fleet GP for `target` from the reference initialisation (l = 1, κ = 0.5,
    /// w = 0.5·N(0,1)/√(M−1) drawn from `rng`) plus `config.restarts` random starts.
    ///
    /// ```
    /// use fleet_coreg::{CoregFitConfig, FleetData, FleetGp};
    /// use rand::SeedableRng;
    /// // Target: sin(x) from 4 samples; source: 2 sin(x) from 30 samples.
    /// let xt: Vec<Vec<f64>> = (0..4).map(|i| vec![i as f64 * 1.5]).collect();
    /// let xs: Vec<Vec<f64>> = (0..30).map(|i| vec![i as f64 * 0.2]).collect();
    /// let data = FleetData::from_rows(&[
    ///     (xt.clone(), xt.iter().map(|x| x[0].sin()).collect()),
    ///     (xs.clone(), xs.iter().map(|x| 2.0 * x[0].sin()).collect()),
    /// ]).unwrap();
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// let config = CoregFitConfig::default().check(data.dims()).unwrap();
    /// let gp = FleetGp::fit(data, 0, &config, &mut rng).unwrap();
    /// assert!(gp.target_correlation()[1].abs() > 0.9);
    /// ```
    pub fn fit<R: Rng>(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        config: &ValidCoregFit,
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

    /// The gradient split by parameter kind.
    pub fn fleet_gradient(&self) -> Result<FleetGradient> {
        let g = self.gradient()?;
        let n = self.kernel.members() - 1;
        let kappa = g.g_params[2 * n..].to_vec();
        let alpha = self
            .kernel
            .alpha()
            .iter()
            .zip(&kappa)
            .map(|(a, gk)| 2.0 * a * gk)
            .collect();
        Ok(FleetGradient {
            lengthscales: g.lengthscales,
            w_target: g.g_params[..n].to_vec(),
            w_source: g.g_params[n..2 * n].to_vec(),
            kappa,
            alpha,
            noise_variance: g.noise_variance,
        })
    }
}

impl IcmGp {
    /// Fits the full-rank ICM for `target` from GPy's initialisation (W = 0.5·N(0,1)/√M,
    /// κ = 0.5, l = 1, drawn from `rng`) plus `config.restarts` random starts. Dense solver only.
    pub fn fit<R: Rng>(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        config: &ValidCoregFit,
        rng: &mut R,
    ) -> Result<Self> {
        let data = data.into();
        let m = data.members();
        Self::fit_rank(data, target, m, config, rng)
    }

    /// [`IcmGp::fit`] with W of rank `rank` (1 ≤ rank ≤ M; M × rank, started as GPy starts it,
    /// 0.5·N(0,1)/√rank).
    pub fn fit_rank<R: Rng>(
        data: impl Into<Arc<FleetData>>,
        target: usize,
        rank: usize,
        config: &ValidCoregFit,
        rng: &mut R,
    ) -> Result<Self> {
        let data = data.into();
        let initial = IcmKernel::gpy_start(data.members(), rank, data.dims(), rng)?;
        let config = ValidCoregFit {
            config: CoregFitConfig {
                solver: SolverKind::Dense,
                ..config.config.clone()
            },
            ..config.clone()
        };
        Self::fit_from(data, target, initial, &config, rng)
    }
}
