//! Saved models: a fitted model as its training data and kernel, rebuilt without refitting.

use faer::MatRef;
use fleet_coreg::{FleetData, FleetGp, FleetKernel, IcmGp, IcmKernel, SolverKind};
use gp_core::{ExactGp, JitterPolicy, SquaredExponential};
use serde::{Deserialize, Serialize};

use super::fit::{DimModel, SparseModel};
use crate::error::Result;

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
    /// A sparse model: the target's posterior over its inducing inputs, not the data.
    Sparse(SparseModel),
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
            DimModel::Sparse(m) => SavedModel::Sparse(m.clone()),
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
            SavedModel::Sparse(m) => {
                m.posterior.validate()?;
                if let Some(g) = &m.g
                    && g.iter().any(|row| row.len() != g.len())
                {
                    return Err(crate::error::FwpiError::Invalid(
                        "a saved sparse model's G is not square".into(),
                    ));
                }
                DimModel::Sparse(m.clone())
            }
        })
    }
}
