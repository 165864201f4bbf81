//! Transition models per output dimension, for every target type (Algorithm 1, "Train
//! fleet-wide transition model").
//!
//! For each state dimension e one GP is fitted: its inputs are the state dimensions the
//! environment marks as model inputs followed by the action; its output is s'_e − s_e (Delta) or
//! s'_e (Absolute). The target types differ in the training set and the kernel:
//! - **single**: the target's own samples, SE kernel with a fitted amplitude;
//! - **joint**: all members' samples pooled as one, same kernel;
//! - **fleet**: all samples with the sparse fleet kernel (fleet-coreg);
//! - **icm**: all samples with the full-rank ICM kernel (fleet-coreg, dense).

use std::sync::Arc;

use envs::{Env, TargetKind, Transition};
use faer::{Mat, MatRef};
use fleet_coreg::{CoregFitConfig, FleetData, FleetGp, FleetKernel, IcmGp, IcmKernel, SolverKind};
use gp_core::{
    ExactGp, GpFitConfig, JitterPolicy, OptimiserConfig, ParamSetting, Prediction,
    SquaredExponential,
};
use gprl::{IndependentDims, OutputKind, ScalarModel};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};

/// How a target learns its transition model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetType {
    /// The target's own samples only (plain GP).
    Single,
    /// All samples pooled as one member (plain GP).
    Joint,
    /// The sparse fleet kernel over all samples (the paper's method).
    Fleet,
    /// The full-rank intrinsic coregionalization model over all samples.
    Icm,
    /// No learning: the target's true dynamics as a zero-variance model. A diagnostic that
    /// isolates the value stage (GPRL with a perfect model).
    Oracle,
}

impl TargetType {
    /// The lowercase name used in files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            TargetType::Single => "single",
            TargetType::Joint => "joint",
            TargetType::Fleet => "fleet",
            TargetType::Icm => "icm",
            TargetType::Oracle => "oracle",
        }
    }

    /// Parses a lowercase name.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "single" => Ok(TargetType::Single),
            "joint" => Ok(TargetType::Joint),
            "fleet" => Ok(TargetType::Fleet),
            "icm" => Ok(TargetType::Icm),
            other => Err(FwpiError::Invalid(format!(
                "unknown target type {other:?} (single, joint, fleet, icm)"
            ))),
        }
    }
}

impl std::fmt::Display for TargetType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the transition GPs are fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Observation noise variance, fixed (the paper: 1e-8, deterministic dynamics).
    pub noise_variance: f64,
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
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            noise_variance: 1e-8,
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
}

impl DimModel {
    /// corr(G) for fleet and icm models.
    pub fn correlation(&self) -> Option<Mat<f64>> {
        match self {
            DimModel::Plain(_) => None,
            DimModel::Fleet(gp) => Some(gp.correlation()),
            DimModel::Icm(gp) => Some(gp.correlation()),
        }
    }

    /// The coregionalization matrix G for fleet and icm models.
    pub fn g(&self) -> Option<Mat<f64>> {
        match self {
            DimModel::Plain(_) => None,
            DimModel::Fleet(gp) => Some(gp.g()),
            DimModel::Icm(gp) => Some(gp.g()),
        }
    }

    /// The SE length scales.
    pub fn lengthscales(&self) -> Vec<f64> {
        match self {
            DimModel::Plain(gp) => gp.kernel().lengthscales().to_vec(),
            DimModel::Fleet(gp) => gp.lengthscales().to_vec(),
            DimModel::Icm(gp) => gp.lengthscales().to_vec(),
        }
    }

    /// The jitter its factorisation needed.
    pub fn jitter(&self) -> f64 {
        match self {
            DimModel::Plain(gp) => gp.jitter(),
            DimModel::Fleet(gp) => gp.jitter(),
            DimModel::Icm(gp) => gp.jitter(),
        }
    }

    /// The log marginal likelihood at the fitted parameters.
    pub fn log_marginal_likelihood(&self) -> f64 {
        match self {
            DimModel::Plain(gp) => gp.log_marginal_likelihood(),
            DimModel::Fleet(gp) => gp.log_marginal_likelihood(),
            DimModel::Icm(gp) => gp.log_marginal_likelihood(),
        }
    }

    /// Latent predictive mean and variance at model inputs.
    pub fn predict(&self, inputs: MatRef<'_, f64>) -> Result<Prediction> {
        Ok(match self {
            DimModel::Plain(gp) => gp.predict(inputs)?,
            DimModel::Fleet(gp) => gp.predict(inputs)?,
            DimModel::Icm(gp) => gp.predict(inputs)?,
        })
    }
}

/// A shared handle on a fitted model, usable as a gprl output model.
#[derive(Debug, Clone)]
pub struct SharedModel(pub Arc<DimModel>);

impl ScalarModel for SharedModel {
    fn predict_scalar(&self, inputs: MatRef<'_, f64>) -> gprl::Result<Prediction> {
        self.0
            .predict(inputs)
            .map_err(|e| gprl::GprlError::Model(e.to_string()))
    }
}

/// Which state dimensions are model inputs, and what each output predicts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateLayout {
    /// State dimensions used as model inputs (before the action).
    pub input_dims: Vec<usize>,
    /// Per state dimension: the model predicts its change or its next value.
    pub kinds: Vec<OutputKind>,
    /// Action dimension.
    pub action_dim: usize,
}

impl StateLayout {
    /// The layout an environment declares.
    pub fn of(env: &dyn Env) -> Self {
        let dims = env.state_dims();
        Self {
            input_dims: dims
                .iter()
                .enumerate()
                .filter(|(_, d)| d.model_input)
                .map(|(i, _)| i)
                .collect(),
            kinds: dims
                .iter()
                .map(|d| match d.target {
                    TargetKind::Delta => OutputKind::Delta,
                    TargetKind::Absolute => OutputKind::Absolute,
                })
                .collect(),
            action_dim: env.action_dim(),
        }
    }

    /// Model inputs [s_inputs, a] and the output of dimension `e` for a batch of transitions.
    pub fn training_set(&self, batch: &[Transition], e: usize) -> Result<(Mat<f64>, Vec<f64>)> {
        let ni = self.input_dims.len();
        for (k, t) in batch.iter().enumerate() {
            if t.state.len() != self.kinds.len()
                || t.next_state.len() != self.kinds.len()
                || t.action.len() != self.action_dim
            {
                return Err(FwpiError::Invalid(format!(
                    "transition {k} has state/action/next-state lengths {}/{}/{}, expected {}/{}/{}",
                    t.state.len(),
                    t.action.len(),
                    t.next_state.len(),
                    self.kinds.len(),
                    self.action_dim,
                    self.kinds.len()
                )));
            }
        }
        let x = Mat::from_fn(batch.len(), ni + self.action_dim, |i, j| {
            if j < ni {
                batch[i].state[self.input_dims[j]]
            } else {
                batch[i].action[j - ni]
            }
        });
        let y = batch
            .iter()
            .map(|t| match self.kinds[e] {
                OutputKind::Delta => t.next_state[e] - t.state[e],
                OutputKind::Absolute => t.next_state[e],
            })
            .collect();
        Ok((x, y))
    }
}

/// Fits the model of output dimension `e` for `target_type` from the fleet's batches (member
/// order; `target` indexes them).
pub fn fit_dimension<R: Rng>(
    batches: &[Vec<Transition>],
    layout: &StateLayout,
    e: usize,
    target: usize,
    target_type: TargetType,
    config: &ModelConfig,
    rng: &mut R,
) -> Result<DimModel> {
    if target >= batches.len() {
        return Err(FwpiError::Invalid(format!(
            "target {target} out of range for {} members",
            batches.len()
        )));
    }
    let sets: Vec<(Mat<f64>, Vec<f64>)> = batches
        .iter()
        .map(|b| layout.training_set(b, e))
        .collect::<Result<_>>()?;
    // The scale of the outputs the model is fitted to (1 without standardisation).
    let scale = if config.standardise_outputs {
        let ys: Vec<f64> = match target_type {
            TargetType::Single => sets[target].1.clone(),
            _ => sets.iter().flat_map(|(_, y)| y.iter().copied()).collect(),
        };
        let n = ys.len() as f64;
        let mean = ys.iter().sum::<f64>() / n;
        let sd = (ys.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        if sd > 0.0 && sd.is_finite() { sd } else { 1.0 }
    } else {
        1.0
    };
    let scaled: Vec<(Mat<f64>, Vec<f64>)> = sets
        .iter()
        .map(|(x, y)| (x.clone(), y.iter().map(|v| v / scale).collect()))
        .collect();
    let s2 = scale * scale;
    let noise = config.noise_variance / s2;
    let plain_config = GpFitConfig {
        signal_variance: ParamSetting::Free {
            initial: config.initial_signal_variance,
        },
        noise_variance: ParamSetting::Fixed(noise),
        lengthscale_bounds: config.lengthscale_bounds,
        lengthscale_bounds_per_dim: None,
        initial_lengthscales: None,
        restarts: config.restarts,
        optimiser: config.optimiser.clone(),
        jitter: config.jitter,
    };
    let coreg_config = CoregFitConfig {
        noise_variance: ParamSetting::Fixed(noise),
        lengthscale_bounds: config.lengthscale_bounds,
        restarts: config.restarts,
        optimiser: config.optimiser.clone(),
        jitter: config.jitter,
        solver: config.solver,
    };
    // Fit on the scaled outputs, then condition the same model, amplitudes scaled back, on the
    // original outputs.
    let fleet_data = |s: Vec<(Mat<f64>, Vec<f64>)>| FleetData::new(s).map(Arc::new);
    let original = fleet_data(sets)?;
    Ok(match target_type {
        TargetType::Single | TargetType::Joint => {
            let (x, y) = if target_type == TargetType::Single {
                scaled[target].clone()
            } else {
                FleetData::new(scaled)?.pooled()
            };
            let fitted =
                gp_core::fit_hyperparameters(x.as_ref(), &y, &plain_config.check(x.ncols())?, rng)?
                    .gp;
            let kernel = SquaredExponential::new(
                fitted.kernel().variance() * s2,
                fitted.kernel().lengthscales().to_vec(),
            )?;
            let (x, y) = if target_type == TargetType::Single {
                (original.x(target).to_owned(), original.y(target).to_vec())
            } else {
                original.pooled()
            };
            DimModel::Plain(ExactGp::fit(
                x.as_ref(),
                &y,
                kernel,
                config.noise_variance,
                &config.jitter,
            )?)
        }
        TargetType::Fleet => {
            let fitted = FleetGp::fit(
                fleet_data(scaled)?,
                target,
                &coreg_config.check(original.dims())?,
                rng,
            )?;
            let k = fitted.kernel();
            let kernel = FleetKernel::from_kappa(
                k.members(),
                target,
                k.w_target().iter().map(|w| w * scale).collect(),
                k.w_source().iter().map(|w| w * scale).collect(),
                k.kappa().iter().map(|v| v * s2).collect(),
                k.lengthscales().to_vec(),
            )?;
            let mut gp = FleetGp::new(
                original,
                target,
                kernel,
                config.noise_variance,
                config.solver,
                &config.jitter,
            )?;
            gp.set_optimisation(fitted.optimisation().cloned());
            DimModel::Fleet(gp)
        }
        TargetType::Oracle => {
            return Err(FwpiError::Invalid(
                "the oracle target type fits no model: use TrueDynamics".into(),
            ));
        }
        TargetType::Icm => {
            let fitted = IcmGp::fit(
                fleet_data(scaled)?,
                target,
                &coreg_config.check(original.dims())?,
                rng,
            )?;
            let k = fitted.kernel();
            let kernel = IcmKernel::new(
                k.members(),
                k.w().iter().map(|w| w * scale).collect(),
                k.kappa().iter().map(|v| v * s2).collect(),
                k.lengthscales().to_vec(),
            )?;
            let mut gp = IcmGp::new(
                original,
                target,
                kernel,
                config.noise_variance,
                SolverKind::Dense,
                &config.jitter,
            )?;
            gp.set_optimisation(fitted.optimisation().cloned());
            DimModel::Icm(gp)
        }
    })
}

/// An environment's true dynamics as a zero-variance transition model (the oracle target type).
#[derive(Debug, Clone)]
pub struct TrueDynamics(pub Arc<dyn Env>);

impl gprl::TransitionModel for TrueDynamics {
    fn state_dim(&self) -> usize {
        self.0.state_dim()
    }

    fn action_dim(&self) -> usize {
        self.0.action_dim()
    }

    fn predict(
        &self,
        states: MatRef<'_, f64>,
        actions: MatRef<'_, f64>,
    ) -> gprl::Result<gprl::GaussianStates> {
        let (n, d) = (states.nrows(), states.ncols());
        let mut mean = Mat::<f64>::zeros(n, d);
        for i in 0..n {
            let s: Vec<f64> = (0..d).map(|j| states[(i, j)]).collect();
            let a: Vec<f64> = (0..actions.ncols()).map(|j| actions[(i, j)]).collect();
            let next = self
                .0
                .step(&s, &a)
                .map_err(|e| gprl::GprlError::Model(e.to_string()))?;
            for j in 0..d {
                mean[(i, j)] = next[j];
            }
        }
        Ok(gprl::GaussianStates {
            mean,
            variance: Mat::zeros(n, d),
        })
    }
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
    )?)
}

/// A fitted model in a form that can be saved and rebuilt without refitting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum SavedModel {
    /// A plain SE GP.
    Plain {
        /// Training inputs.
        x: Vec<Vec<f64>>,
        /// Training outputs.
        y: Vec<f64>,
        /// Signal variance.
        variance: f64,
        /// Length scales.
        lengthscales: Vec<f64>,
        /// Noise variance.
        noise_variance: f64,
    },
    /// A fleet GP.
    Fleet {
        /// Per member: inputs and outputs.
        members: Vec<(Vec<Vec<f64>>, Vec<f64>)>,
        /// The fitted kernel.
        kernel: FleetKernel,
        /// Noise variance.
        noise_variance: f64,
        /// Factorisation.
        solver: SolverKind,
    },
    /// An ICM GP.
    Icm {
        /// Per member: inputs and outputs.
        members: Vec<(Vec<Vec<f64>>, Vec<f64>)>,
        /// The fitted kernel.
        kernel: IcmKernel,
        /// Predicted member.
        target: usize,
        /// Noise variance.
        noise_variance: f64,
    },
}

fn rows(m: MatRef<'_, f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn member_rows(data: &FleetData) -> Vec<(Vec<Vec<f64>>, Vec<f64>)> {
    (0..data.members())
        .map(|m| (rows(data.x(m)), data.y(m).to_vec()))
        .collect()
}

impl SavedModel {
    /// The saved form of a fitted model.
    pub fn of(model: &DimModel) -> Self {
        match model {
            DimModel::Plain(gp) => SavedModel::Plain {
                x: rows(gp.inputs()),
                y: gp.targets().to_vec(),
                variance: gp.kernel().variance(),
                lengthscales: gp.kernel().lengthscales().to_vec(),
                noise_variance: gp.noise_variance(),
            },
            DimModel::Fleet(gp) => SavedModel::Fleet {
                members: member_rows(gp.data()),
                kernel: gp.kernel().clone(),
                noise_variance: gp.noise_variance(),
                solver: gp.solver(),
            },
            DimModel::Icm(gp) => SavedModel::Icm {
                members: member_rows(gp.data()),
                kernel: gp.kernel().clone(),
                target: gp.target(),
                noise_variance: gp.noise_variance(),
            },
        }
    }

    /// Rebuilds the model (one factorisation, no fitting).
    pub fn rebuild(&self, jitter: &JitterPolicy) -> Result<DimModel> {
        Ok(match self {
            SavedModel::Plain {
                x,
                y,
                variance,
                lengthscales,
                noise_variance,
            } => {
                let x = gp_core::matrix_from_rows(x)?;
                let kernel = SquaredExponential::new(*variance, lengthscales.clone())?;
                DimModel::Plain(ExactGp::fit(
                    x.as_ref(),
                    y,
                    kernel,
                    *noise_variance,
                    jitter,
                )?)
            }
            SavedModel::Fleet {
                members,
                kernel,
                noise_variance,
                solver,
            } => {
                let data = FleetData::from_rows(members)?;
                DimModel::Fleet(FleetGp::new(
                    data,
                    kernel.target(),
                    kernel.clone(),
                    *noise_variance,
                    *solver,
                    jitter,
                )?)
            }
            SavedModel::Icm {
                members,
                kernel,
                target,
                noise_variance,
            } => {
                let data = FleetData::from_rows(members)?;
                DimModel::Icm(IcmGp::new(
                    data,
                    *target,
                    kernel.clone(),
                    *noise_variance,
                    SolverKind::Dense,
                    jitter,
                )?)
            }
        })
    }
}
