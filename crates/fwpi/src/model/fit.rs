//! Fitting the transition GP of one output dimension, and the fitted models as one gprl
//! transition model.

use std::sync::Arc;

use envs::Transition;
use faer::{Mat, MatRef};
use fleet_coreg::{
    CoregFitConfig, CoregKernel, FleetData, FleetGp, FleetKernel, IcmGp, IcmKernel, SolverKind,
    SparseCoregFitConfig, SparseCoregGp, SparseFleetGp, SparseIcmGp, ValidSparseCoregFit,
    correlation,
};
use gp_core::{
    ExactGp, GpFitConfig, JitterPolicy, OptimiserConfig, ParamSetting, Prediction, SparseFitConfig,
    SparseMethod, SparsePosterior, SquaredExponential, Stall,
};
use gprl::{IndependentDims, ScalarModel};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::layout::StateLayout;
use super::target::ModelKind;
use crate::error::{FwpiError, Result};

/// How the transition GPs are fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Observation noise variance, fixed (the paper: 1e-8, deterministic dynamics), unless
    /// `learn_noise`.
    pub noise_variance: f64,
    /// Learn the noise variance by evidence maximisation with the other hyperparameters instead
    /// of holding `noise_variance` (which is then unused), starting from 10% of the variance of
    /// the outputs fitted (0.1 for constant outputs): for measured data. A start far below the
    /// noise often ends in a fit that interpolates the noise.
    #[serde(default, skip_serializing_if = "is_false")]
    pub learn_noise: bool,
    /// Random restarts after the first start (the reference code: none, and none by default).
    pub restarts: usize,
    /// Length-scale bounds (the reference: [1e-5, 1e5]).
    pub lengthscale_bounds: (f64, f64),
    /// Initial signal variance of the plain GPs (the reference: κ = 0.5).
    pub initial_signal_variance: f64,
    /// L-BFGS settings.
    pub optimiser: OptimiserConfig,
    /// Cholesky jitter policy.
    pub jitter: JitterPolicy,
    /// Factorisation of the fleet GP.
    pub solver: SolverKind,
    /// Fit on outputs divided by their standard deviation, then scale the fitted amplitudes
    /// (and the fixed noise) back. The model and its likelihood are unchanged; only the
    /// optimiser's start is put on the data's scale (the reference initialisation, κ = 0.5 and
    /// w ~ 0.5·N(0,1)/√(M−1), is ~10⁴ times too large for mountain car's Δposition). Off by
    /// default, as the reference: measured on 25 mountain-car seeds it did not help the fleet
    /// target (19/25 successes against 18/25) and hurt the single target (13/25 against 19/25),
    /// whose 20-sample fits then more often ended in a worse basin.
    pub standardise_outputs: bool,
    /// A sparse approximation of every fit (None: exact GPs, the paper's): for long logs, whose
    /// exact GPs are cubic in the rows (docs/derivations.md §10–11).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approximation: Option<Approximation>,
    /// The rank r of the icm target's W (G = W Wᵀ + diag(κ), W of M × r; None: r = M, the
    /// full-rank ICM of the paper's comparison). Rank 1 is one latent shared by the whole fleet:
    /// rM + M parameters instead of M² + M, and many similar sources can all be correlated with
    /// the target at once. Unused by the other target types.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub icm_rank: Option<usize>,
    /// Without `approximation`: the rows of the exact fit's largest dense factorisation above
    /// which a fit is sparse anyway, with [`Approximation::LONG_LOGS`] ([`Self::SPARSE_ABOVE`]
    /// when absent; `null`: exact at every size). The factorised rows are the target's for
    /// single, each member's for the fleet's block solver, all members' for joint, icm and the
    /// dense solver. Settings that hold the noise at zero or standardise the outputs stay
    /// exact.
    #[serde(
        default = "default_sparse_above",
        skip_serializing_if = "is_default_sparse_above"
    )]
    pub sparse_above: Option<usize>,
}

fn default_sparse_above() -> Option<usize> {
    Some(ModelConfig::SPARSE_ABOVE)
}

fn is_default_sparse_above(v: &Option<usize>) -> bool {
    *v == default_sparse_above()
}

/// A sparse approximation of the transition fits: m inducing inputs shared by the members
/// (chosen by seeded k-means++ on the fitted inputs, optionally optimised), the collapsed
/// variational bound (VFE) or FITC. The fitted model keeps only the inducing inputs and the
/// target's posterior over them: O(m²) per prediction, and an agent file of O(m²) numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Approximation {
    /// Number of inducing inputs m (≥ 1; more than the rows is the rows).
    pub inducing: usize,
    /// `"vfe"` (a lower bound on the exact evidence) or `"fitc"`.
    #[serde(default)]
    pub method: SparseMethod,
    /// Whether the inducing inputs are optimised with the hyperparameters.
    #[serde(default)]
    pub optimise_inducing: bool,
}

impl Approximation {
    /// What a fit above [`ModelConfig::sparse_above`] uses: 500 inducing inputs, VFE, the
    /// inducing inputs held where k-means++ put them, with its noise variance learned and the
    /// stall rule [`Self::LONG_LOG_STALL`] (docs/results.md, "Sparse GPs: when a fit becomes
    /// sparse").
    pub const LONG_LOGS: Approximation = Approximation {
        inducing: 500,
        method: SparseMethod::Vfe,
        optimise_inducing: false,
    };

    /// The stall rule of a fit made sparse for its length: the bound rose by less than 10⁻⁷ of
    /// itself over 20 evaluations (scipy's L-BFGS-B, GPy's optimiser, stops at a relative
    /// 2.2·10⁻⁹ per iteration).
    pub const LONG_LOG_STALL: Stall = Stall {
        evaluations: 20,
        relative: 1e-7,
    };
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl ModelConfig {
    /// The default of [`Self::sparse_above`]: rows of one dense factorisation above which a
    /// fit is sparse unless the settings say otherwise (measured in docs/results.md,
    /// "Sparse GPs: when a fit becomes sparse").
    pub const SPARSE_ABOVE: usize = 1000;

    /// The approximation a fit of `kind` for `target` uses on members of `rows` rows each:
    /// `approximation` when given, else [`Approximation::LONG_LOGS`] when the exact fit would
    /// factorise more than `sparse_above` rows at once (and the settings allow a sparse fit),
    /// else none.
    pub fn approximation_for(
        &self,
        kind: ModelKind,
        rows: &[usize],
        target: usize,
    ) -> Option<Approximation> {
        if self.approximation.is_some() {
            return self.approximation;
        }
        let limit = self.sparse_above?;
        let sparse_allowed =
            !self.standardise_outputs && (self.learn_noise || self.noise_variance > 0.0);
        let dense_rows = match kind {
            ModelKind::Single => rows.get(target).copied().unwrap_or(0),
            ModelKind::Fleet if self.solver == SolverKind::Block => {
                rows.iter().copied().max().unwrap_or(0)
            }
            _ => rows.iter().sum(),
        };
        (sparse_allowed && dense_rows > limit).then_some(Approximation::LONG_LOGS)
    }

    /// The settings of a fit made sparse for its length ([`Self::approximation_for`] without
    /// `approximation`): the noise variance learned (from 10⁻⁴ of the outputs' variance), since
    /// VFE needs a noise that takes up what the inducing inputs do not carry (with mountain car's
    /// 10⁻⁸ held, the fleet fit of Δvelocity lost its correlation with the near source), and a
    /// start ends when its bound has stalled ([`Approximation::LONG_LOG_STALL`]) unless the
    /// optimiser has a stall rule.
    fn for_long_logs(mut self) -> Self {
        self.learn_noise = true;
        if self.optimiser.stall.is_none() {
            self.optimiser.stall = Some(Approximation::LONG_LOG_STALL);
        }
        self
    }

    /// The noise setting of a fit: `noise` fixed, or learned from `noise` on.
    fn noise(&self, noise: f64) -> ParamSetting {
        if self.learn_noise {
            ParamSetting::Free { initial: noise }
        } else {
            ParamSetting::Fixed(noise)
        }
    }

    /// The rank of the icm target's W for a fleet of `members`: `icm_rank`, or the full rank.
    fn icm_rank_of(&self, members: usize) -> usize {
        self.icm_rank.unwrap_or(members)
    }

    /// The plain GP fit (single, joint) at noise variance `noise`.
    fn plain_fit(&self, noise: f64) -> GpFitConfig {
        GpFitConfig {
            signal_variance: ParamSetting::Free {
                initial: self.initial_signal_variance,
            },
            noise_variance: self.noise(noise),
            lengthscale_bounds: self.lengthscale_bounds,
            lengthscale_bounds_per_dim: None,
            initial_lengthscales: None,
            restarts: self.restarts,
            optimiser: self.optimiser.clone(),
            jitter: self.jitter,
        }
    }

    /// The fleet and ICM fit at noise variance `noise`.
    fn coreg_fit(&self, noise: f64) -> CoregFitConfig {
        CoregFitConfig {
            noise_variance: self.noise(noise),
            lengthscale_bounds: self.lengthscale_bounds,
            restarts: self.restarts,
            optimiser: self.optimiser.clone(),
            jitter: self.jitter,
            solver: self.solver,
        }
    }

    /// Checks the settings of every target type's fit for models with `layout`'s inputs, before
    /// any data: the noise, the length-scale bounds, the optimiser and the jitter policy. (A fit
    /// on standardised outputs checks its rescaled noise again when it has the data.) The fits
    /// take the checked settings, so none of them runs on settings that were not checked.
    pub fn check(&self, layout: &StateLayout) -> Result<ValidModelConfig> {
        self.check_inputs(layout.input_width())
    }

    /// The same settings with the noise variance held at `v`, or learned (from
    /// [`initial_noise_variance`] of the fitted outputs) when `noise` is None.
    pub fn with_noise(self, noise: Option<f64>) -> Self {
        match noise {
            Some(v) => Self {
                noise_variance: v,
                learn_noise: false,
                ..self
            },
            None => Self {
                learn_noise: true,
                ..self
            },
        }
    }

    /// [`check`](Self::check) for models of `dims` inputs.
    pub fn check_inputs(&self, dims: usize) -> Result<ValidModelConfig> {
        self.plain_fit(self.noise_variance).check(dims)?;
        self.coreg_fit(self.noise_variance).check(dims)?;
        if self.icm_rank == Some(0) {
            return Err(FwpiError::Invalid(
                "model.icm_rank: W needs at least one column (rank ≥ 1)".into(),
            ));
        }
        if let Some(a) = &self.approximation {
            if a.inducing == 0 {
                return Err(FwpiError::Invalid(
                    "model.approximation.inducing: a sparse fit needs at least one inducing input"
                        .into(),
                ));
            }
            if self.standardise_outputs {
                return Err(FwpiError::Invalid(
                    "model.approximation with model.standardise_outputs: a sparse fit is not \
                     rescaled; standardise the data's units instead"
                        .into(),
                ));
            }
            if !(self.learn_noise || self.noise_variance > 0.0) {
                return Err(FwpiError::Invalid(format!(
                    "model.approximation needs a positive noise variance, got {}",
                    self.noise_variance
                )));
            }
        }
        Ok(ValidModelConfig {
            config: self.clone(),
            inputs: dims,
        })
    }
}

/// A [`ModelConfig`] checked for models of a given number of inputs ([`ModelConfig::check`]):
/// what the fits take. It reads as the settings it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidModelConfig {
    config: ModelConfig,
    inputs: usize,
}

impl ValidModelConfig {
    /// The settings.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The number of model inputs they were checked for.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// The same settings with the progress hook tagged as output `e`'s
    /// ([`gp_core::FitProgress::for_output`]).
    fn for_output(&self, e: usize) -> Self {
        let mut tagged = self.clone();
        tagged.config.optimiser.progress = self.config.optimiser.progress.for_output(e);
        tagged
    }

    /// An error unless the settings were checked for `dims` inputs.
    fn check_for(&self, dims: usize) -> Result<()> {
        if dims != self.inputs {
            return Err(FwpiError::Invalid(format!(
                "the model settings were checked for {} inputs, the data have {dims}",
                self.inputs
            )));
        }
        Ok(())
    }
}

impl std::ops::Deref for ValidModelConfig {
    type Target = ModelConfig;

    fn deref(&self) -> &ModelConfig {
        &self.config
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            noise_variance: 1e-8,
            learn_noise: false,
            restarts: 0,
            lengthscale_bounds: (1e-5, 1e5),
            initial_signal_variance: 0.5,
            optimiser: OptimiserConfig {
                max_iters: 1000,
                ..OptimiserConfig::default()
            },
            jitter: JitterPolicy::default(),
            solver: SolverKind::Block,
            standardise_outputs: false,
            approximation: None,
            icm_rank: None,
            sparse_above: default_sparse_above(),
        }
    }
}

/// The fitted GP of one output dimension.
#[derive(Debug, Clone)]
pub enum DimModel {
    /// single or joint.
    Plain(ExactGp),
    /// fleet.
    Fleet(FleetGp),
    /// icm.
    Icm(IcmGp),
    /// A sparse approximation of single, joint or fleet ([`Approximation`]).
    Sparse(SparseModel),
}

/// A sparse model as fitted: the target's posterior over the inducing inputs, the bound at the
/// fit, and for a fleet its coregionalization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SparseModel {
    /// The target's predictive (inducing inputs, kernel, noise and O(m²) numbers).
    pub posterior: SparsePosterior,
    /// VFE's bound or FITC's log likelihood at the fitted parameters.
    pub bound: f64,
    /// The jitter K_ZZ's factorisation needed.
    pub jitter: f64,
    /// The coregionalization matrix G (fleet), row by row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub g: Option<Vec<Vec<f64>>>,
}

impl SparseModel {
    /// The saved form of a fitted sparse coregionalized GP (fleet or icm).
    fn of_coreg<K: CoregKernel>(fitted: &SparseCoregGp<K>) -> Self {
        let g = fitted.kernel().g();
        SparseModel {
            posterior: fitted.posterior().clone(),
            bound: fitted.bound(),
            jitter: fitted.jitter(),
            g: Some(
                (0..g.nrows())
                    .map(|i| (0..g.ncols()).map(|j| g[(i, j)]).collect())
                    .collect(),
            ),
        }
    }

    fn g_mat(&self) -> Option<Mat<f64>> {
        self.g
            .as_ref()
            .map(|g| Mat::from_fn(g.len(), g.len(), |i, j| g[i][j]))
    }
}

impl DimModel {
    /// corr(G) for fleet and icm models.
    pub fn correlation(&self) -> Option<Mat<f64>> {
        match self {
            DimModel::Plain(_) => None,
            DimModel::Fleet(gp) => Some(gp.correlation()),
            DimModel::Icm(gp) => Some(gp.correlation()),
            DimModel::Sparse(m) => m.g_mat().map(|g| correlation(g.as_ref())),
        }
    }

    /// The coregionalization matrix G for fleet and icm models.
    pub fn g(&self) -> Option<Mat<f64>> {
        match self {
            DimModel::Plain(_) => None,
            DimModel::Fleet(gp) => Some(gp.g()),
            DimModel::Icm(gp) => Some(gp.g()),
            DimModel::Sparse(m) => m.g_mat(),
        }
    }

    /// The SE length scales.
    pub fn lengthscales(&self) -> Vec<f64> {
        match self {
            DimModel::Plain(gp) => gp.kernel().lengthscales().to_vec(),
            DimModel::Fleet(gp) => gp.lengthscales().to_vec(),
            DimModel::Icm(gp) => gp.lengthscales().to_vec(),
            DimModel::Sparse(m) => m.posterior.kernel().lengthscales().to_vec(),
        }
    }

    /// The noise variance (fixed or learned).
    pub fn noise_variance(&self) -> f64 {
        match self {
            DimModel::Plain(gp) => gp.noise_variance(),
            DimModel::Fleet(gp) => gp.noise_variance(),
            DimModel::Icm(gp) => gp.noise_variance(),
            DimModel::Sparse(m) => m.posterior.noise_variance(),
        }
    }

    /// The jitter its factorisation needed.
    pub fn jitter(&self) -> f64 {
        match self {
            DimModel::Plain(gp) => gp.jitter(),
            DimModel::Fleet(gp) => gp.jitter(),
            DimModel::Icm(gp) => gp.jitter(),
            DimModel::Sparse(m) => m.jitter,
        }
    }

    /// The log marginal likelihood at the fitted parameters.
    pub fn log_marginal_likelihood(&self) -> f64 {
        match self {
            DimModel::Plain(gp) => gp.log_marginal_likelihood(),
            DimModel::Fleet(gp) => gp.log_marginal_likelihood(),
            DimModel::Icm(gp) => gp.log_marginal_likelihood(),
            DimModel::Sparse(m) => m.bound,
        }
    }

    /// Latent predictive mean and variance at model inputs.
    pub fn predict(&self, inputs: MatRef<'_, f64>) -> Result<Prediction> {
        Ok(match self {
            DimModel::Plain(gp) => gp.predict(inputs)?,
            DimModel::Fleet(gp) => gp.predict(inputs)?,
            DimModel::Icm(gp) => gp.predict(inputs)?,
            DimModel::Sparse(m) => m.posterior.predict(inputs)?,
        })
    }

    /// The same model with its output amplitudes multiplied by `scale` (the weights by `scale`,
    /// the signal variances and κ by `scale²`), conditioned on `data` with the configured noise
    /// and factorisation ([`DimModel::at`]). A plain GP is conditioned on the samples its target
    /// type trains on. The record of the fit that found the parameters is kept.
    ///
    /// This is how a model fitted on outputs y/c becomes the model of y (docs/derivations.md §5).
    fn rescaled(
        &self,
        scale: f64,
        data: Arc<FleetData>,
        kind: ModelKind,
        target: usize,
        config: &ModelConfig,
    ) -> Result<DimModel> {
        let s2 = scale * scale;
        // A fixed noise is the configured one exactly; a learned one is scaled back.
        let noise = if config.learn_noise {
            self.noise_variance() * s2
        } else {
            config.noise_variance
        };
        let kernel = match self {
            DimModel::Plain(gp) => ModelKernel::Plain(SquaredExponential::new(
                gp.kernel().variance() * s2,
                gp.kernel().lengthscales().to_vec(),
            )?),
            DimModel::Fleet(gp) => {
                let k = gp.kernel();
                ModelKernel::Fleet(FleetKernel::from_kappa(
                    k.members(),
                    k.target(),
                    k.w_target().iter().map(|w| w * scale).collect(),
                    k.w_source().iter().map(|w| w * scale).collect(),
                    k.kappa().iter().map(|v| v * s2).collect(),
                    k.lengthscales().to_vec(),
                )?)
            }
            DimModel::Icm(gp) => {
                let k = gp.kernel();
                ModelKernel::Icm(IcmKernel::new(
                    k.members(),
                    k.w().iter().map(|w| w * scale).collect(),
                    k.kappa().iter().map(|v| v * s2).collect(),
                    k.lengthscales().to_vec(),
                )?)
            }
            // Never rescaled: the check refuses standardised outputs with an approximation.
            DimModel::Sparse(m) => return Ok(DimModel::Sparse(m.clone())),
        };
        let mut rescaled = DimModel::at(
            kind,
            kernel,
            data,
            target,
            noise,
            config.solver,
            &config.jitter,
        )?;
        match (&mut rescaled, self) {
            (DimModel::Fleet(new), DimModel::Fleet(old)) => {
                new.set_optimisation(old.optimisation().cloned());
            }
            (DimModel::Icm(new), DimModel::Icm(old)) => {
                new.set_optimisation(old.optimisation().cloned());
            }
            _ => {}
        }
        Ok(rescaled)
    }

    /// The model of `kind` with `kernel`, conditioned on `data` (a plain GP on the
    /// samples its target type trains on, the target's or all pooled) with `noise_variance` on
    /// the diagonal and `jitter`'s policy (`JitterPolicy::none()`: the noise exactly, a matrix
    /// that does not factorise is an error); the fleet kernel factorised by `solver`, the ICM's
    /// densely. The one place a model is built at given hyperparameters: a rescaled fit, and
    /// `gp eval` / Python's `FleetGP.evaluate` ([`crate::regression_at`]).
    pub fn at(
        kind: ModelKind,
        kernel: ModelKernel,
        data: Arc<FleetData>,
        target: usize,
        noise_variance: f64,
        solver: SolverKind,
        jitter: &JitterPolicy,
    ) -> Result<DimModel> {
        Ok(match (kind, kernel) {
            (ModelKind::Single | ModelKind::Joint, ModelKernel::Plain(kernel)) => {
                let (x, y) = plain_training_set(&data, target, kind)?;
                DimModel::Plain(ExactGp::fit(
                    x.as_ref(),
                    &y,
                    kernel,
                    noise_variance,
                    jitter,
                )?)
            }
            (ModelKind::Fleet, ModelKernel::Fleet(kernel)) => DimModel::Fleet(FleetGp::new(
                data,
                target,
                kernel,
                noise_variance,
                solver,
                jitter,
            )?),
            (ModelKind::Icm, ModelKernel::Icm(kernel)) => DimModel::Icm(IcmGp::new(
                data,
                target,
                kernel,
                noise_variance,
                SolverKind::Dense,
                jitter,
            )?),
            (kind, _) => {
                return Err(FwpiError::Invalid(format!(
                    "the parameters given are not those of the {kind} model"
                )));
            }
        })
    }
}

/// The kernel of one output dimension's model at given hyperparameters ([`DimModel::at`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ModelKernel {
    /// single or joint.
    Plain(SquaredExponential),
    /// fleet.
    Fleet(FleetKernel),
    /// icm.
    Icm(IcmKernel),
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

/// The training set of `single` (the target's samples) or `joint` (all pooled).
pub(crate) fn plain_training_set(
    data: &FleetData,
    target: usize,
    kind: ModelKind,
) -> Result<(Mat<f64>, Vec<f64>)> {
    if target >= data.members() {
        return Err(FwpiError::Invalid(format!(
            "target {target} out of range for {} members",
            data.members()
        )));
    }
    Ok(if kind == ModelKind::Single {
        (data.x(target).to_owned(), data.y(target).to_vec())
    } else {
        data.pooled()
    })
}

/// The outputs a target type fits: the target's own for single, all members' pooled otherwise.
fn fitted_outputs(sets: &[(Mat<f64>, Vec<f64>)], kind: ModelKind, target: usize) -> Vec<f64> {
    match kind {
        ModelKind::Single => sets[target].1.clone(),
        _ => sets.iter().flat_map(|(_, y)| y.iter().copied()).collect(),
    }
}

/// A shared handle on a fitted model, usable as a gprl output model.
#[derive(Debug, Clone)]
pub struct SharedModel(pub Arc<DimModel>);

impl ScalarModel for SharedModel {
    fn predict_scalar(&self, inputs: MatRef<'_, f64>) -> gprl::Result<Prediction> {
        self.0
            .predict(inputs)
            .map_err(|e| gprl::GprlError::Model(Box::new(e)))
    }
}

/// Fits the model of output dimension `e` for `kind` from the fleet's batches (member
/// order; `target` indexes them).
///
/// The GP's inputs are the state dimensions `layout` marks as model inputs followed by the
/// action; its output is s'_e − s_e (Delta) or s'_e (Absolute) ([`StateLayout::training_set`]).
/// The target types differ in the training set and the kernel:
/// - **single**: the target's own samples, SE kernel with a fitted amplitude;
/// - **joint**: all members' samples pooled as one, same kernel;
/// - **fleet**: all samples with the sparse fleet kernel ([`FleetGp`]);
/// - **icm**: all samples with the full-rank ICM kernel ([`IcmGp`], dense);
/// - **oracle** fits nothing (an error): its model is [`TrueDynamics`](super::TrueDynamics).
pub fn fit_dimension<R: Rng>(
    batches: &[Vec<Transition>],
    layout: &StateLayout,
    e: usize,
    target: usize,
    kind: ModelKind,
    config: &ValidModelConfig,
    rng: &mut R,
) -> Result<DimModel> {
    if target >= batches.len() {
        return Err(FwpiError::Invalid(format!(
            "target {target} out of range for {} members",
            batches.len()
        )));
    }
    // The fits' progress says which output they are.
    let config = &config.for_output(e);
    let sets: Vec<(Mat<f64>, Vec<f64>)> = batches
        .iter()
        .map(|b| layout.training_set(b, e))
        .collect::<Result<_>>()?;
    // The scale of the outputs the model is fitted to (1 without standardisation).
    let scale = if config.standardise_outputs {
        let sd = output_variance(&fitted_outputs(&sets, kind, target)).sqrt();
        if sd > 0.0 && sd.is_finite() { sd } else { 1.0 }
    } else {
        1.0
    };
    let scaled: Vec<(Mat<f64>, Vec<f64>)> = sets
        .iter()
        .map(|(x, y)| (x.clone(), y.iter().map(|v| v / scale).collect()))
        .collect();
    let noise = if config.learn_noise {
        initial_noise_variance(&fitted_outputs(&scaled, kind, target))
    } else {
        config.noise_variance / (scale * scale)
    };
    let original = Arc::new(FleetData::new(sets)?);
    let scaled = Arc::new(FleetData::new(scaled)?);
    // Fit on the scaled outputs, then condition the same model, amplitudes scaled back, on the
    // original outputs.
    let fitted = fit_model(scaled, target, kind, config, noise, rng)?;
    fitted.rescaled(scale, original, kind, target, config)
}

/// The one fit of fwpi: `kind`'s model of one output fitted to `data` by evidence
/// maximisation with `config`'s settings, the noise variance starting at (or held at) `noise`
/// as `config.learn_noise` says; exact, or under `config.approximation`. [`fit_dimension`]
/// (learning from transitions) and [`crate::fit_regression`] (`gp fit`, Python's
/// `FleetGP.fit`) both fit through it.
pub(crate) fn fit_model<R: Rng>(
    data: Arc<FleetData>,
    target: usize,
    kind: ModelKind,
    config: &ValidModelConfig,
    noise: f64,
    rng: &mut R,
) -> Result<DimModel> {
    config.check_for(data.dims())?;
    let rows: Vec<usize> = (0..data.members()).map(|m| data.y(m).len()).collect();
    if let Some(approximation) = &config.approximation {
        return fit_sparse(data, target, kind, config, approximation, noise, rng);
    }
    if let Some(approximation) = &config.approximation_for(kind, &rows, target) {
        // Chosen for the data's length, not asked for: the fit is the long logs' (see
        // `Approximation::LONG_LOGS`).
        let long = config.config().clone().for_long_logs();
        let outputs: Vec<f64> = match kind {
            ModelKind::Single => data.y(target).to_vec(),
            _ => (0..data.members())
                .flat_map(|m| data.y(m).to_vec())
                .collect(),
        };
        // 10⁻⁴ of the outputs' variance: from 10% (the exact fits' start for learned noise) the
        // sparse fleet fit ended with the noise taking up the target's variation (docs/results.md,
        // "Sources with long logs").
        let start = 1e-3 * initial_noise_variance(&outputs);
        if kind == ModelKind::Fleet {
            return fit_long_fleet(
                data,
                target,
                config,
                &long,
                approximation,
                noise,
                start,
                rng,
            );
        }
        return fit_sparse(data, target, kind, &long, approximation, start, rng);
    }
    Ok(match kind {
        ModelKind::Single | ModelKind::Joint => {
            let (x, y) = plain_training_set(&data, target, kind)?;
            let plain_config = config.plain_fit(noise).check(x.ncols())?;
            DimModel::Plain(gp_core::fit_hyperparameters(x.as_ref(), &y, &plain_config, rng)?.gp)
        }
        ModelKind::Fleet | ModelKind::Icm => {
            let coreg_config = config.coreg_fit(noise).check(data.dims())?;
            if kind == ModelKind::Fleet {
                DimModel::Fleet(FleetGp::fit(data, target, &coreg_config, rng)?)
            } else {
                let rank = config.icm_rank_of(data.members());
                DimModel::Icm(IcmGp::fit_rank(data, target, rank, &coreg_config, rng)?)
            }
        }
    })
}

/// [`fit_model`] under a sparse approximation: single and joint through
/// `gp_core::fit_sparse`, fleet and icm through `fleet_coreg::SparseFleetGp` and
/// `SparseIcmGp` (inducing inputs shared by the members).
fn fit_sparse<R: Rng>(
    data: Arc<FleetData>,
    target: usize,
    kind: ModelKind,
    config: &ModelConfig,
    approximation: &Approximation,
    noise: f64,
    rng: &mut R,
) -> Result<DimModel> {
    let Approximation {
        inducing,
        method,
        optimise_inducing,
    } = *approximation;
    Ok(DimModel::Sparse(match kind {
        ModelKind::Single | ModelKind::Joint => {
            let (x, y) = plain_training_set(&data, target, kind)?;
            let sparse = SparseFitConfig {
                gp: config.plain_fit(noise),
                inducing: inducing.min(x.nrows()),
                method,
                optimise_inducing,
            }
            .check(x.ncols())?;
            let fitted = gp_core::fit_sparse(x.as_ref(), &y, &sparse, rng)?.gp;
            SparseModel {
                posterior: fitted.posterior().clone(),
                bound: fitted.bound(),
                jitter: fitted.jitter(),
                g: None,
            }
        }
        ModelKind::Fleet | ModelKind::Icm => {
            let sparse = sparse_coreg_fit(config, noise, approximation, &data)?;
            if kind == ModelKind::Fleet {
                SparseModel::of_coreg(&SparseFleetGp::fit(data, target, &sparse, rng)?)
            } else {
                let rank = config.icm_rank_of(data.members());
                SparseModel::of_coreg(&SparseIcmGp::fit_rank(data, target, rank, &sparse, rng)?)
            }
        }
    }))
}

/// The checked sparse fleet or icm fit of `config` at noise `noise` (held or the start) under
/// `approximation`, its inducing inputs at most the data's rows.
fn sparse_coreg_fit(
    config: &ModelConfig,
    noise: f64,
    approximation: &Approximation,
    data: &FleetData,
) -> Result<ValidSparseCoregFit> {
    let rows: usize = (0..data.members()).map(|m| data.y(m).len()).sum();
    Ok(SparseCoregFitConfig {
        coreg: config.coreg_fit(noise),
        inducing: approximation.inducing.min(rows),
        method: approximation.method,
        optimise_inducing: approximation.optimise_inducing,
    }
    .check(data.dims())?)
}

/// Rows kept per member by the exact fit that starts a long log's sparse fleet fit.
pub const LONG_LOG_WARM_ROWS: usize = 500;

/// Every member's rows thinned to at most `rows`, evenly spaced through its log (row i·n/rows
/// for i < rows): a deterministic subsample that spans a log recorded in time order.
fn thinned(data: &FleetData, rows: usize) -> Result<FleetData> {
    let members = (0..data.members())
        .map(|a| {
            let n = data.y(a).len();
            let keep: Vec<usize> = if n <= rows {
                (0..n).collect()
            } else {
                (0..rows).map(|i| i * n / rows).collect()
            };
            let x = data.x(a);
            (
                Mat::from_fn(keep.len(), x.ncols(), |i, d| x[(keep[i], d)]),
                keep.iter().map(|&i| data.y(a)[i]).collect(),
            )
        })
        .collect();
    Ok(FleetData::new(members)?)
}

/// The fleet's fit made sparse for its length, started where the exact fleet fit of a thinned
/// log ends ([`LONG_LOG_WARM_ROWS`] rows per member, the spec's settings and noise `noise`):
/// the target's few rows hardly weigh in a bound over tens of thousands of source rows, and
/// from the reference start the sparse fit stopped with the target barely correlated with its
/// near source (0.3 against the exact fits' 0.99; docs/results.md, "Sources with long logs").
/// The sparse fit then learns its noise from `start` or the warm fit's noise, the larger.
/// (Measured on one mountain-car fleet of 5 / 10⁴ / 10⁴ transitions: the reference start gave
/// correlations with the near source of 0.06 and 0.02 for Δposition and Δvelocity, the warm start
/// with the noise from 10% of the outputs' variance −0.11 and 0.82, from 10⁻⁴ of it 0.999 and
/// 0.98 and the highest bounds.)
#[allow(clippy::too_many_arguments)]
fn fit_long_fleet<R: Rng>(
    data: Arc<FleetData>,
    target: usize,
    exact: &ValidModelConfig,
    long: &ModelConfig,
    approximation: &Approximation,
    noise: f64,
    start: f64,
    rng: &mut R,
) -> Result<DimModel> {
    let warm_data = Arc::new(thinned(&data, LONG_LOG_WARM_ROWS)?);
    let coreg = exact.coreg_fit(noise).check(data.dims())?;
    let warm = FleetGp::fit(warm_data, target, &coreg, rng)?;
    let sparse = sparse_coreg_fit(long, start.max(warm.noise_variance()), approximation, &data)?;
    // The exact fit may end on Σρ² = 1 (docs/derivations.md §3.3), where G is singular and the
    // sparse bound, which factorises G, cannot start: each κ_a is lifted to 10⁻⁶ G_aa at least.
    let kernel = warm.kernel();
    let g = kernel.g();
    let mut params = kernel.g_params();
    let first_kappa = params.len() - data.members();
    for (a, kappa) in params[first_kappa..].iter_mut().enumerate() {
        *kappa = kappa.max(1e-6 * g[(a, a)]);
    }
    let start_kernel = kernel.with_params(&params, kernel.lengthscales().to_vec())?;
    let fitted = SparseFleetGp::fit_from(data, target, start_kernel, &sparse, rng)?;
    Ok(DimModel::Sparse(SparseModel::of_coreg(&fitted)))
}

/// The per-dimension models as one gprl transition model.
pub fn transition_model(models: &[Arc<DimModel>], layout: &StateLayout) -> Result<IndependentDims> {
    let boxed: Vec<Box<dyn ScalarModel>> = models
        .iter()
        .map(|m| Box::new(SharedModel(m.clone())) as Box<dyn ScalarModel>)
        .collect();
    Ok(IndependentDims::new(
        boxed,
        layout.kinds.clone(),
        layout.input_dims.clone(),
        layout.action_dim,
    )?
    .with_periods(layout.periods.clone())?
    .with_increments(layout.increments.clone())?
    .with_limits(layout.limits.clone())?)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    /// A fit runs only on settings checked for its inputs: settings checked for three inputs
    /// are refused on data of two, and settings that fail their check never become checked.
    #[test]
    fn fits_take_settings_checked_for_their_inputs() {
        let config = ModelConfig::default().check_inputs(3).unwrap();
        assert_eq!(config.inputs(), 3);
        assert_eq!(config.config(), &ModelConfig::default());
        let two = |n: usize| (Mat::from_fn(n, 2, |i, j| (i + j) as f64), vec![0.5; n]);
        let data = Arc::new(FleetData::new(vec![two(4), two(5)]).unwrap());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let err = fit_model(data, 0, ModelKind::Fleet, &config, 1e-2, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("checked for 3 inputs, the data have 2"),
            "{err}"
        );
        let zero_rank = ModelConfig {
            icm_rank: Some(0),
            ..ModelConfig::default()
        };
        assert!(zero_rank.check_inputs(2).is_err());
    }

    /// A thinned log keeps at most the given rows per member, evenly spaced from the first,
    /// and members already short enough whole.
    #[test]
    fn thinning_keeps_evenly_spaced_rows() {
        let member = |n: usize| {
            (
                Mat::from_fn(n, 2, |i, d| (10 * i + d) as f64),
                (0..n).map(|i| i as f64).collect::<Vec<f64>>(),
            )
        };
        let data = FleetData::new(vec![member(3), member(10), member(7)]).unwrap();
        let thin = thinned(&data, 4).unwrap();
        assert_eq!(thin.y(0), &[0.0, 1.0, 2.0]);
        assert_eq!(thin.y(1), &[0.0, 2.0, 5.0, 7.0]);
        assert_eq!(thin.y(2), &[0.0, 1.0, 3.0, 5.0]);
        for a in 0..3 {
            for (i, &y) in thin.y(a).iter().enumerate() {
                assert_eq!(thin.x(a)[(i, 0)], 10.0 * y);
                assert_eq!(thin.x(a)[(i, 1)], 10.0 * y + 1.0);
            }
        }
    }

    /// Scaling by 2 is exact in floating point, so a model rescaled by 2 onto outputs × 2 (and
    /// noise × 4) predicts exactly twice the mean and four times the variance.
    #[test]
    fn rescaling_scales_the_predictions() {
        let fleet = envs::mountain_car_fleet();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut batches = fleet.sample(&mut rng).unwrap();
        batches[0].truncate(6);
        for b in batches.iter_mut().skip(1) {
            b.truncate(10);
        }
        let layout = StateLayout::of(fleet.member(0).unwrap());
        let mut config = ModelConfig::default();
        config.optimiser.max_iters = 30;
        let doubled_config = ModelConfig {
            noise_variance: 4.0 * config.noise_variance,
            ..config.clone()
        };
        let doubled: Vec<(Mat<f64>, Vec<f64>)> = batches
            .iter()
            .map(|b| {
                let (x, y) = layout.training_set(b, 0).unwrap();
                (x, y.iter().map(|v| 2.0 * v).collect())
            })
            .collect();
        let doubled = Arc::new(FleetData::new(doubled).unwrap());
        let inputs = Mat::from_fn(5, 3, |i, j| 0.3 * (i as f64 - 2.0) + 0.1 * j as f64);
        for kind in [
            ModelKind::Single,
            ModelKind::Joint,
            ModelKind::Fleet,
            ModelKind::Icm,
        ] {
            let checked = config.check(&layout).unwrap();
            let model = fit_dimension(&batches, &layout, 0, 0, kind, &checked, &mut rng).unwrap();
            let rescaled = model
                .rescaled(2.0, doubled.clone(), kind, 0, &doubled_config)
                .unwrap();
            let (p, q) = (
                model.predict(inputs.as_ref()).unwrap(),
                rescaled.predict(inputs.as_ref()).unwrap(),
            );
            for i in 0..inputs.nrows() {
                assert_eq!(q.mean[i], 2.0 * p.mean[i], "{kind} mean {i}");
                assert_eq!(q.variance[i], 4.0 * p.variance[i], "{kind} variance {i}");
            }
        }
    }
}
