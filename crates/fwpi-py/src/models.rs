//! What `FleetGP` adds to [`DimModel`] from the crates' public APIs: the hyperparameters as
//! `evaluate` takes them, the model of another member, the full predictive covariance and a
//! saved form.

use fwpi::fleet_coreg::{CoregKernel, FleetData, SolverKind};
use fwpi::gp_core::faer::{Mat, MatRef};
use fwpi::gp_core::{CholeskyFactor, JitterPolicy, SquaredExponential};
use fwpi::{
    DimModel, FleetParams, FwpiError, IcmParams, ModelKernel, ModelKind, PlainParams, Result,
    SavedModel,
};
use serde::{Deserialize, Serialize};

/// The hyperparameters of an exact model as `FleetGP.evaluate` (and `gp eval`) takes them, None
/// for a sparse fit (which `evaluate` cannot build).
pub fn params(model: &DimModel) -> Result<Option<serde_json::Value>> {
    let value = match model {
        DimModel::Fleet(gp) => {
            let k = gp.kernel();
            serde_json::to_value(FleetParams {
                lengthscales: k.lengthscales().to_vec(),
                w_target: k.w_target().to_vec(),
                w_source: k.w_source().to_vec(),
                alpha: k.alpha(),
            })
        }
        DimModel::Icm(gp) => {
            let k = gp.kernel();
            serde_json::to_value(IcmParams {
                lengthscales: k.lengthscales().to_vec(),
                w: k.w().chunks(k.rank()).map(<[f64]>::to_vec).collect(),
                kappa: k.kappa().to_vec(),
            })
        }
        DimModel::Plain(gp) => serde_json::to_value(PlainParams {
            lengthscales: gp.kernel().lengthscales().to_vec(),
            variance: gp.kernel().variance(),
        }),
        DimModel::Sparse(_) => return Ok(None),
    };
    value
        .map(Some)
        .map_err(|e| FwpiError::Invalid(format!("the parameters as JSON: {e}")))
}

/// The model that predicts member `member` (≠ the target) of a fitted `model` of `kind`: the
/// same kernel, noise and data conditioned for that member (fleet and icm; the dense
/// factorisation, since the block one is built around the kernel's own target), the model
/// itself for joint (one function for all members), an error for single and sparse fits, which
/// keep only what the target needs.
pub fn member_model(model: &DimModel, kind: ModelKind, member: usize) -> Result<DimModel> {
    // The same kernel and noise, conditioned for `member` (DimModel::at, densely factorised).
    let (data, kernel, noise, jitter) = match model {
        DimModel::Fleet(gp) => (
            gp.data(),
            ModelKernel::Fleet(gp.kernel().clone()),
            gp.noise_variance(),
            gp.jitter_policy(),
        ),
        DimModel::Icm(gp) => (
            gp.data(),
            ModelKernel::Icm(gp.kernel().clone()),
            gp.noise_variance(),
            gp.jitter_policy(),
        ),
        DimModel::Plain(_) if kind == ModelKind::Joint => return Ok(model.clone()),
        DimModel::Plain(_) => {
            return Err(FwpiError::Invalid(format!(
                "member {member}: a {kind} model is fitted to its target's samples alone and \
                 predicts only its target"
            )));
        }
        DimModel::Sparse(_) => {
            return Err(FwpiError::Invalid(format!(
                "member {member}: a sparse fit keeps the posterior of its target alone and \
                 predicts only its target (fits above 1,000 rows in one factorisation are \
                 sparse unless exact=True)"
            )));
        }
    };
    check_dense(data, member)?;
    DimModel::at(
        kind,
        kernel,
        std::sync::Arc::new(data.clone()),
        member,
        noise,
        SolverKind::Dense,
        jitter,
    )
}

/// The latent predictive covariance (n × n) of the model's target (the member it was built
/// for) at the rows of `x`, from the model's kernel, noise and jitter: Σ = K** − K*ᵀ C⁻¹ K*.
/// Exact models only (a sparse fit keeps no covariance between test inputs). Its diagonal is
/// the variance `predict` gives, up to round-off.
pub fn covariance(model: &DimModel, x: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let dims = model.lengthscales().len();
    if x.ncols() != dims {
        return Err(FwpiError::Invalid(format!(
            "x: {} columns, but the model's inputs have dimension {dims}",
            x.ncols()
        )));
    }
    if (0..x.nrows()).any(|i| (0..x.ncols()).any(|j| !x[(i, j)].is_finite())) {
        return Err(FwpiError::Invalid("x has a non-finite entry".into()));
    }
    match model {
        DimModel::Plain(gp) => {
            let kernel = gp.kernel();
            check_size(gp.inputs().nrows(), x.nrows(), false)?;
            let kss = kernel.cross(x, x)?;
            let mut v = kernel.cross(gp.inputs(), x)?;
            gp.factor().solve_lower_in_place(v.as_mut());
            Ok(subtract_gram(kss, v.as_ref()))
        }
        DimModel::Fleet(gp) => coreg_covariance(
            gp.data(),
            gp.kernel(),
            gp.target(),
            gp.noise_variance() + gp.jitter(),
            x,
        ),
        DimModel::Icm(gp) => coreg_covariance(
            gp.data(),
            gp.kernel(),
            gp.target(),
            gp.noise_variance() + gp.jitter(),
            x,
        ),
        DimModel::Sparse(_) => Err(FwpiError::Invalid(
            "full_cov: a sparse fit keeps no covariance between test inputs (predict the \
             variances, or fit an exact GP: exact=True)"
                .into(),
        )),
    }
}

/// `kss − vᵀ v`.
fn subtract_gram(mut kss: Mat<f64>, v: MatRef<'_, f64>) -> Mat<f64> {
    let n = kss.nrows();
    for j in 0..n {
        for i in 0..n {
            let dot: f64 = v
                .col(i)
                .iter()
                .zip(v.col(j).iter())
                .map(|(a, b)| a * b)
                .sum();
            kss[(i, j)] -= dot;
        }
    }
    kss
}

/// Refuses a covariance whose dense arrays (C of `samples`², K* and Σ) would exceed
/// [`fwpi::MAX_RUN_BYTES`].
fn check_size(samples: usize, tests: usize, with_c: bool) -> Result<()> {
    let (n, t) = (samples as f64, tests as f64);
    let bytes = 8.0 * (if with_c { n * n } else { 0.0 } + n * t + t * t);
    refuse_past_limit(
        || format!("a full covariance at {tests} inputs over {samples} samples"),
        bytes,
    )
}

/// [`FwpiError::TooLarge`] when `bytes` exceed [`fwpi::MAX_RUN_BYTES`]: refused before any
/// allocation (where memory is overcommitted, a request too large for the machine might
/// otherwise be granted and the process killed when the matrix is written).
fn refuse_past_limit(what: impl FnOnce() -> String, bytes: f64) -> Result<()> {
    if bytes > fwpi::MAX_RUN_BYTES as f64 {
        return Err(FwpiError::TooLarge {
            what: what(),
            bytes,
        });
    }
    Ok(())
}

/// Refuses the dense factorisation of another member's model past [`fwpi::MAX_RUN_BYTES`].
fn check_dense(data: &FleetData, member: usize) -> Result<()> {
    let n = data.total_samples() as f64;
    refuse_past_limit(
        || {
            format!(
                "the model of member {member} (a dense factorisation of {} samples)",
                data.total_samples()
            )
        },
        8.0 * n * n,
    )
}

/// The covariance of member `member` of a coregionalized GP, with C = G ⊗ K + `diagonal`·I
/// assembled and factorised densely: O((ΣN)³) whatever the model's solver.
fn coreg_covariance<K: CoregKernel>(
    data: &FleetData,
    kernel: &K,
    member: usize,
    diagonal: f64,
    x: MatRef<'_, f64>,
) -> Result<Mat<f64>> {
    let g = kernel.g();
    let m = data.members();
    let total = data.total_samples();
    check_size(total, x.nrows(), true)?;
    let unit = SquaredExponential::unit(kernel.lengthscales().to_vec())?;
    let (stacked, _) = data.pooled();
    let owner: Vec<usize> = (0..m)
        .flat_map(|a| std::iter::repeat_n(a, data.n_samples(a)))
        .collect();
    let mut c = unit.cross(stacked.as_ref(), stacked.as_ref())?;
    for j in 0..total {
        for i in 0..total {
            c[(i, j)] *= g[(owner[i], owner[j])];
        }
        c[(j, j)] += diagonal;
    }
    let factor = CholeskyFactor::new(c.as_ref(), &JitterPolicy::none())?;
    drop(c);
    let mut ks = unit.cross(stacked.as_ref(), x)?;
    for j in 0..x.nrows() {
        for i in 0..total {
            ks[(i, j)] *= g[(member, owner[i])];
        }
    }
    factor.solve_lower_in_place(ks.as_mut());
    let mut kss = unit.cross(x, x)?;
    let g_mm = g[(member, member)];
    for j in 0..x.nrows() {
        for i in 0..x.nrows() {
            kss[(i, j)] *= g_mm;
        }
    }
    Ok(subtract_gram(kss, ks.as_ref()))
}

/// A `FleetGP` as saved (`FleetGP.save`, pickling): what it is and its model
/// ([`SavedModel`]: the data and kernel of an exact model, the posterior of a sparse one).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedFleetGp {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always 1.
    pub version: u32,
    /// fleet, icm, single or joint.
    pub model: String,
    /// The target member.
    pub target: usize,
    /// The members of the data it was fitted to.
    pub members: usize,
    /// The model.
    pub saved: SavedModel,
}

/// The `format` of a saved `FleetGP`.
pub const FORMAT: &str = "fwpi.FleetGP";

impl SavedFleetGp {
    /// The saved form.
    pub fn of(model: &DimModel, kind: ModelKind, target: usize, members: usize) -> Self {
        Self {
            format: FORMAT.into(),
            version: 1,
            model: kind.to_string(),
            target,
            members,
            saved: SavedModel::of(model),
        }
    }

    /// The model again (one factorisation under the default jitter policy, which is how it was
    /// fitted, or no jitter if it needed none: the same numbers), with its kind, target and
    /// member count, each checked against the others.
    pub fn rebuild(&self) -> Result<(DimModel, ModelKind, usize, usize)> {
        if self.format != FORMAT || self.version != 1 {
            return Err(FwpiError::Invalid(format!(
                "not a saved FleetGP of version 1 (format {:?}, version {})",
                self.format, self.version
            )));
        }
        let kind: ModelKind = self.model.parse()?;
        let model = self.saved.rebuild(&JitterPolicy::default())?;
        let consistent = match (&model, kind) {
            (DimModel::Fleet(gp), ModelKind::Fleet) => {
                gp.target() == self.target && gp.data().members() == self.members
            }
            (DimModel::Icm(gp), ModelKind::Icm) => {
                gp.target() == self.target && gp.data().members() == self.members
            }
            (DimModel::Plain(_), ModelKind::Single | ModelKind::Joint) => true,
            (DimModel::Sparse(_), _) => true,
            _ => false,
        };
        if !consistent || self.target >= self.members {
            return Err(FwpiError::Invalid(format!(
                "a saved FleetGP whose model does not match its kind {kind}, target {} and {} \
                 members",
                self.target, self.members
            )));
        }
        Ok((model, kind, self.target, self.members))
    }
}
