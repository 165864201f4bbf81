//! `fwpi._fwpi`: the compiled half of the Python package `fwpi` (the Python half, in
//! `python/fwpi`, turns dicts and paths into what these functions take).
//!
//! Every function converts its arguments once (float64 arrays of checked shapes, integers in
//! range, each error naming its argument), releases the GIL for the numerical work, and turns
//! every error of the Rust crates into one of the exception classes of `errors` (all of them
//! `ValueError`s, rooted at `fwpi.FwpiError`; I/O errors also `OSError`s, refused sizes also
//! `MemoryError`s) with the message. Sizes are checked by the library before anything is
//! allocated; as a last resort a panic in the work is caught here and raised as a
//! `RuntimeError` (never pyo3's `PanicException`, which `except Exception` does not catch).
//!
//! Built against the stable ABI (pyo3's `abi3-py39`): one extension for every CPython ≥ 3.9.

mod errors;
mod models;

use std::path::PathBuf;

use fwpi::fleet_coreg::{FleetData, SolverKind};
use fwpi::gp_core::faer::Mat;
use fwpi::{
    Agent as RustAgent, BenchmarkName, DimModel, FleetTransitions, MemberData, ModelKind, Planner,
    ProblemSpec, RegressionParams, fit_regression, learn_from_data, regression_at,
};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use errors::fwpi_error;

/// A member's name and its states, actions and next states as numpy arrays.
type MemberArrays<'py> = (
    String,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

fn value_error(e: impl std::fmt::Display) -> PyErr {
    fwpi_error(e.to_string())
}

/// `work` with a panic caught and raised as a `RuntimeError`: the interpreter and the caller's
/// `except Exception` survive a bug of the library.
fn guarded<T>(work: impl FnOnce() -> fwpi::Result<T>) -> PyResult<T> {
    caught(work)?.map_err(|e| errors::to_py_err(&e))
}

/// `work`'s result, or its panic as a `RuntimeError`.
fn caught<T>(work: impl FnOnce() -> T) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)) {
        Ok(result) => Ok(result),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(PyRuntimeError::new_err(format!(
                "internal error of fwpi (please report it): {what}"
            )))
        }
    }
}

/// `obj`'s `repr`, for messages.
fn repr(obj: &Bound<'_, PyAny>) -> String {
    obj.repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// An integer argument from 0 to usize::MAX (`default` when not given), or an error naming it.
fn usize_arg(name: &str, obj: Option<&Bound<'_, PyAny>>, default: usize) -> PyResult<usize> {
    let Some(obj) = obj else {
        return Ok(default);
    };
    obj.extract::<usize>().map_err(|_| {
        fwpi_error(format!(
            "{name}: expected an integer ≥ 0, got {}",
            repr(obj)
        ))
    })
}

/// A seed: an integer from 0 to 2⁶⁴ − 1 (0 when not given), or an error naming it.
fn seed_arg(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<u64> {
    let Some(obj) = obj else {
        return Ok(0);
    };
    obj.extract::<u64>().map_err(|_| {
        fwpi_error(format!(
            "{name}: expected an integer from 0 to 2**64 - 1, got {}",
            repr(obj)
        ))
    })
}

/// A list (or tuple, or any iterable but a string or a mapping) as its items, or a `TypeError`
/// naming the argument.
fn items<'py>(name: &str, what: &str, obj: &Bound<'py, PyAny>) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let refuse = || {
        PyTypeError::new_err(format!(
            "{name}: expected a list of {what}, got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "?".into())
        ))
    };
    if obj.is_none()
        || obj.is_instance_of::<pyo3::types::PyString>()
        || obj.is_instance_of::<pyo3::types::PyBytes>()
        || obj.is_instance_of::<pyo3::types::PyDict>()
    {
        return Err(refuse());
    }
    let iter = obj.try_iter().map_err(|_| refuse())?;
    iter.collect()
}

fn parse<T: std::str::FromStr>(what: &str, s: &str) -> PyResult<T>
where
    T::Err: std::fmt::Display,
{
    s.parse::<T>()
        .map_err(|e| fwpi_error(format!("{what}: {e}")))
}

/// `obj` as a contiguous float64 numpy array of `ndim` dimensions (lists, integer arrays and
/// other array-likes are converted; anything else is a `ValueError` naming `what`).
fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    ndim: usize,
    what: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let array = float_array_any(obj, what)?;
    let got: usize = array.getattr("ndim")?.extract()?;
    if got != ndim {
        let shape: Vec<usize> = array.getattr("shape")?.extract()?;
        return Err(fwpi_error(format!(
            "{what}: expected a {ndim}-d array, got shape {shape:?}"
        )));
    }
    Ok(array)
}

/// `obj` as a contiguous float64 numpy array of any shape (an error naming `what` otherwise).
fn float_array_any<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let numpy = py.import("numpy")?;
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", numpy.getattr("float64")?)?;
    numpy
        .call_method("ascontiguousarray", (obj,), Some(&kwargs))
        .map_err(|e| fwpi_error(format!("{what}: not an array of numbers ({e})")))
}

fn array2<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArray2<'py, f64>> {
    float_array(obj, 2, what)?.extract()
}

fn array1<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<PyReadonlyArray1<'py, f64>> {
    float_array(obj, 1, what)?.extract()
}

/// An error naming `what` at the first non-finite entry of `values`.
fn check_finite<'a>(what: &str, mut values: impl Iterator<Item = &'a f64>) -> PyResult<()> {
    match values.find(|x| !x.is_finite()) {
        Some(x) => Err(fwpi_error(format!("{what} has a non-finite entry ({x})"))),
        None => Ok(()),
    }
}

/// A (n, d) float64 array as a faer matrix.
fn matrix(what: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Mat<f64>> {
    let v = a.as_array();
    check_finite(what, v.iter())?;
    let (n, d) = v.dim();
    Ok(Mat::from_fn(n, d, |i, j| v[(i, j)]))
}

fn vector(what: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    let v = a.as_array();
    check_finite(what, v.iter())?;
    Ok(v.to_vec())
}

/// Rows of a (n, d) array.
fn rows(what: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec<f64>>> {
    let v = a.as_array();
    check_finite(what, v.iter())?;
    Ok(v.rows().into_iter().map(|r| r.to_vec()).collect())
}

/// The members' (inputs, outputs) as fleet data: as many `xs` as `ys`, each `x` (N_m, D) with
/// the same D, each `y` (N_m,).
fn fleet_data(xs: &Bound<'_, PyAny>, ys: &Bound<'_, PyAny>) -> PyResult<FleetData> {
    let xs = items("xs", "(N, D) arrays, one per member", xs)?;
    let ys = items("ys", "(N,) arrays, one per member", ys)?;
    if xs.len() != ys.len() || xs.is_empty() {
        return Err(fwpi_error(format!(
            "xs and ys must be lists of the same non-zero length (one array per member), got {} \
             and {}",
            xs.len(),
            ys.len()
        )));
    }
    let mut sets = Vec::with_capacity(xs.len());
    for (m, (x, y)) in xs.iter().zip(&ys).enumerate() {
        let x = matrix(&format!("xs[{m}]"), &array2(x, &format!("xs[{m}] (N, D)"))?)?;
        let y = vector(&format!("ys[{m}]"), &array1(y, &format!("ys[{m}] (N,)"))?)?;
        if x.nrows() != y.len() {
            return Err(fwpi_error(format!(
                "member {m}: xs[{m}] has {} rows but ys[{m}] has {} entries",
                x.nrows(),
                y.len()
            )));
        }
        sets.push((x, y));
    }
    FleetData::new(sets).map_err(value_error)
}

fn regression_model(model: &str) -> PyResult<ModelKind> {
    parse::<ModelKind>("model", model)
}

fn solver(name: &str) -> PyResult<SolverKind> {
    name.parse::<SolverKind>().map_err(value_error)
}

fn matrix_to_py<'py>(py: Python<'py>, m: &Mat<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect();
    PyArray2::from_vec2(py, &rows).map_err(value_error)
}

/// A GP over a fleet's samples (fleet, icm, single or joint), fitted or at given
/// hyperparameters: `FleetGP.fit(...)` or `FleetGP.evaluate(...)`.
#[pyclass(name = "FleetGP", module = "fwpi", frozen)]
struct FleetGp {
    model: DimModel,
    kind: ModelKind,
    target: usize,
    /// The members of the data.
    members: usize,
    /// The models of the other members, each built when it is first predicted.
    others: Vec<std::sync::OnceLock<DimModel>>,
}

/// A prediction: the mean, and the variance, the standard deviation or the covariance.
type Predicted<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>);

impl FleetGp {
    fn new(model: DimModel, kind: ModelKind, target: usize, members: usize) -> Self {
        Self {
            model,
            kind,
            target,
            members,
            others: (0..members).map(|_| std::sync::OnceLock::new()).collect(),
        }
    }

    /// The model that predicts `member` (the target's by default).
    fn model_of(&self, py: Python<'_>, member: Option<Bound<'_, PyAny>>) -> PyResult<&DimModel> {
        let member = usize_arg("member", member.as_ref(), self.target)?;
        if member >= self.members {
            return Err(fwpi_error(format!(
                "member: {member} out of range for {} members",
                self.members
            )));
        }
        if member == self.target {
            return Ok(&self.model);
        }
        let cell = &self.others[member];
        if let Some(model) = cell.get() {
            return Ok(model);
        }
        let built =
            py.detach(|| guarded(|| models::member_model(&self.model, self.kind, member)))?;
        // Another thread may have built it meanwhile: the same model, either is right.
        Ok(cell.get_or_init(|| built))
    }

    /// Test inputs (n, D) as a matrix; (n,) is n inputs when D = 1.
    fn inputs(&self, x: &Bound<'_, PyAny>) -> PyResult<Mat<f64>> {
        let dims = self.model.lengthscales().len();
        let x = if dims == 1 {
            let given = float_array_any(x, "x")?;
            if given.getattr("ndim")?.extract::<usize>()? == 1 {
                given.call_method1("reshape", ((-1i64, 1i64),))?
            } else {
                given
            }
        } else {
            x.clone()
        };
        matrix("x", &array2(&x, "x (n, D)")?)
    }

    fn json(&self) -> PyResult<String> {
        let saved = models::SavedFleetGp::of(&self.model, self.kind, self.target, self.members);
        serde_json::to_string(&saved).map_err(value_error)
    }

    fn from_json(text: &str, path: Option<&std::path::Path>) -> fwpi::Result<Self> {
        let saved: models::SavedFleetGp =
            serde_json::from_str(text).map_err(|source| fwpi::FwpiError::Json {
                path: path.map(PathBuf::from).unwrap_or_else(|| "FleetGP".into()),
                source,
            })?;
        let (model, kind, target, members) = saved.rebuild()?;
        Ok(Self::new(model, kind, target, members))
    }
}

#[pymethods]
impl FleetGp {
    /// Evidence maximisation: the noise variance learned when `noise_variance` is None, held
    /// otherwise (`noise`, its former name, is a deprecated alias). With `inducing=m`, a sparse
    /// GP (fleet, icm, single, joint) with m inducing inputs shared by the members:
    /// `sparse_method` "vfe" (a lower bound on the evidence) or "fitc", the inducing inputs
    /// chosen by seeded k-means++ and optimised when `optimise_inducing`. With `inducing=None`
    /// the fit is exact up to 1,000 rows in one factorisation (the target's for single, each
    /// member's for the fleet's block solver, all rows otherwise) and sparse with 500 inducing
    /// inputs above; `exact=True` keeps it exact at every size. `progress`, a callable, is
    /// called after every evaluation of the objective with a dict `{"start", "starts",
    /// "evaluation", "value", "best", "output"}` (`output` None here; for long fits; it changes
    /// nothing of the fit, and an exception it raises is raised when the fit ends).
    #[staticmethod]
    #[pyo3(signature = (xs, ys, target=None, model="fleet", noise_variance=None, restarts=None, seed=None, solver="block", inducing=None, sparse_method="vfe", optimise_inducing=false, *, noise=None, exact=false, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        py: Python<'_>,
        xs: &Bound<'_, PyAny>,
        ys: &Bound<'_, PyAny>,
        target: Option<Bound<'_, PyAny>>,
        model: &str,
        noise_variance: Option<f64>,
        restarts: Option<Bound<'_, PyAny>>,
        seed: Option<Bound<'_, PyAny>>,
        solver: &str,
        inducing: Option<Bound<'_, PyAny>>,
        sparse_method: &str,
        optimise_inducing: bool,
        noise: Option<f64>,
        exact: bool,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let progress = PyProgress::new(progress)?;
        let noise = match (noise_variance, noise) {
            (Some(_), Some(_)) => {
                return Err(fwpi_error(
                    "noise_variance and noise (its deprecated alias) are both given: give \
                     noise_variance only",
                ));
            }
            (None, Some(v)) => {
                let category = py.get_type::<pyo3::exceptions::PyDeprecationWarning>();
                PyErr::warn(
                    py,
                    &category,
                    c"FleetGP.fit: `noise` is deprecated, use `noise_variance` (the name \
                      FleetGP.evaluate and the noise_variance attribute use)",
                    1,
                )?;
                Some(v)
            }
            (given, None) => given,
        };
        let target = usize_arg("target", target.as_ref(), 0)?;
        let restarts = usize_arg("restarts", restarts.as_ref(), 0)?;
        let seed = seed_arg("seed", seed.as_ref())?;
        if exact && inducing.is_some() {
            return Err(fwpi_error(
                "exact=True with inducing: an exact GP has no inducing inputs",
            ));
        }
        let approximation = match inducing {
            None => None,
            Some(m) => Some(fwpi::Approximation {
                inducing: match usize_arg("inducing", Some(&m), 0)? {
                    0 => {
                        return Err(fwpi_error(
                            "inducing: at least 1 inducing input (or None for an exact GP)",
                        ));
                    }
                    m => m,
                },
                method: match sparse_method {
                    "vfe" => fwpi::gp_core::SparseMethod::Vfe,
                    "fitc" => fwpi::gp_core::SparseMethod::Fitc,
                    other => {
                        return Err(fwpi_error(format!(
                            "sparse_method: {other:?}: expected \"vfe\" or \"fitc\""
                        )));
                    }
                },
                optimise_inducing,
            }),
        };
        if let Some(v) = noise
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(fwpi_error(format!(
                "noise_variance: {v}: a noise variance must be finite and ≥ 0 (or None to \
                 learn it)"
            )));
        }
        let kind = regression_model(model)?;
        let solver = self::solver(solver)?;
        let data = fleet_data(xs, ys)?;
        let members = data.members();
        let fitted = py.detach(|| {
            guarded(|| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let config = fwpi::ModelConfig {
                    restarts,
                    solver,
                    approximation,
                    sparse_above: if exact {
                        None
                    } else {
                        fwpi::ModelConfig::default().sparse_above
                    },
                    optimiser: fwpi::gp_core::OptimiserConfig {
                        progress: progress.hook(),
                        ..fwpi::ModelConfig::default().optimiser
                    },
                    ..fwpi::ModelConfig::default()
                }
                .with_noise(noise)
                .check_inputs(data.dims())?;
                fit_regression(data, target, kind, &config, &mut rng)
            })
        });
        progress.raise()?;
        Ok(Self::new(fitted?, kind, target, members))
    }

    /// The model at the given hyperparameters (a dict as in `gp eval`, and as the `params` of
    /// a fit: fleet `lengthscales`, `w_target`, `w_source`, `alpha`; icm `lengthscales`, `w`,
    /// `kappa`; single and joint `lengthscales`, `variance`), the noise variance exactly on the
    /// diagonal.
    #[staticmethod]
    #[pyo3(signature = (xs, ys, params, noise_variance, target=None, model="fleet", solver="block"))]
    #[allow(clippy::too_many_arguments)]
    fn evaluate(
        py: Python<'_>,
        xs: &Bound<'_, PyAny>,
        ys: &Bound<'_, PyAny>,
        params: &Bound<'_, PyAny>,
        noise_variance: f64,
        target: Option<Bound<'_, PyAny>>,
        model: &str,
        solver: &str,
    ) -> PyResult<Self> {
        let target = usize_arg("target", target.as_ref(), 0)?;
        let kind = regression_model(model)?;
        let solver = self::solver(solver)?;
        // JSON without NaN: a NaN is refused here with the argument's name, not by the parser
        // as "expected value at line 1 column 19".
        let kwargs = pyo3::types::PyDict::new(py);
        kwargs.set_item("allow_nan", false)?;
        let text: String = py
            .import("json")?
            .call_method("dumps", (params,), Some(&kwargs))
            .map_err(|e| {
                fwpi_error(format!(
                    "params: every hyperparameter must be a finite number in a dict of lists \
                     ({e})"
                ))
            })?
            .extract()?;
        let invalid =
            |e: serde_json::Error| fwpi_error(format!("params for the {kind} model: {e}"));
        let params = match kind {
            ModelKind::Fleet => {
                RegressionParams::Fleet(serde_json::from_str(&text).map_err(invalid)?)
            }
            ModelKind::Icm => RegressionParams::Icm(serde_json::from_str(&text).map_err(invalid)?),
            _ => RegressionParams::Plain(serde_json::from_str(&text).map_err(invalid)?),
        };
        if !(noise_variance.is_finite() && noise_variance >= 0.0) {
            return Err(fwpi_error(format!(
                "noise_variance is {noise_variance}: a variance must be finite and ≥ 0"
            )));
        }
        let data = fleet_data(xs, ys)?;
        let members = data.members();
        let model = py.detach(|| {
            guarded(|| regression_at(data, target, kind, params, noise_variance, solver))
        })?;
        Ok(Self::new(model, kind, target, members))
    }

    /// The latent predictive mean and variance of the target (or of `member`) at the rows of
    /// `x` (n, D; a 1-d x of n entries when D = 1). With `noisy=True` the variance includes the
    /// noise; `return_std=True` gives the standard deviation instead of the variance, and
    /// `full_cov=True` the (n, n) covariance (exact models; its diagonal is the variance).
    #[pyo3(signature = (x, noisy=false, *, return_std=false, full_cov=false, member=None))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        noisy: bool,
        return_std: bool,
        full_cov: bool,
        member: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Predicted<'py>> {
        if return_std && full_cov {
            return Err(fwpi_error(
                "return_std and full_cov: ask for the standard deviations or the covariance, \
                 not both",
            ));
        }
        let x = self.inputs(x)?;
        let model = self.model_of(py, member)?;
        let noise = if noisy { model.noise_variance() } else { 0.0 };
        if full_cov {
            let (mean, mut cov) = py.detach(|| {
                guarded(|| {
                    Ok((
                        model.predict(x.as_ref())?.mean,
                        models::covariance(model, x.as_ref())?,
                    ))
                })
            })?;
            for i in 0..cov.nrows() {
                cov[(i, i)] += noise;
            }
            return Ok((mean.into_pyarray(py), matrix_to_py(py, &cov)?.into_any()));
        }
        let p = py.detach(|| guarded(|| model.predict(x.as_ref())))?;
        let spread: Vec<f64> = p
            .variance
            .iter()
            .map(|v| {
                if return_std {
                    (v + noise).sqrt()
                } else {
                    v + noise
                }
            })
            .collect();
        Ok((p.mean.into_pyarray(py), spread.into_pyarray(py).into_any()))
    }

    /// The hyperparameters as the dict `FleetGP.evaluate` takes, so that
    /// `FleetGP.evaluate(xs, ys, gp.params, gp.noise_variance, target=gp.target,
    /// model=gp.model)` is the same model (up to the rounding of α = √κ for fleet, and when
    /// the fit needed no jitter); None for a sparse fit.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        models::params(&self.model)
            .map_err(|e| errors::to_py_err(&e))?
            .map(|value| {
                let text = serde_json::to_string(&value).map_err(value_error)?;
                py.import("json")?.call_method1("loads", (text,))
            })
            .transpose()
    }

    /// corr(G) (M × M) for fleet and icm, None for single and joint.
    #[getter]
    fn correlation<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.model
            .correlation()
            .map(|c| matrix_to_py(py, &c))
            .transpose()
    }

    /// The coregionalization matrix G (M × M) for fleet and icm, None for single and joint.
    #[getter]
    fn coregionalization<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.model.g().map(|g| matrix_to_py(py, &g)).transpose()
    }

    /// The SE length scales, one per input dimension.
    #[getter]
    fn lengthscales<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.model.lengthscales().into_pyarray(py)
    }

    /// The noise variance (held or learned).
    #[getter]
    fn noise_variance(&self) -> f64 {
        self.model.noise_variance()
    }

    /// The log marginal likelihood.
    #[getter]
    fn log_marginal_likelihood(&self) -> f64 {
        self.model.log_marginal_likelihood()
    }

    /// The jitter the factorisation needed (0 for `evaluate`).
    #[getter]
    fn jitter(&self) -> f64 {
        self.model.jitter()
    }

    /// The number of inducing inputs of a sparse fit (None for an exact GP).
    #[getter]
    fn inducing(&self) -> Option<usize> {
        match &self.model {
            DimModel::Sparse(m) => Some(m.posterior.inducing().nrows()),
            _ => None,
        }
    }

    /// fleet, icm, single or joint.
    #[getter]
    fn model(&self) -> String {
        self.kind.to_string()
    }

    /// The target member's index.
    #[getter]
    fn target(&self) -> usize {
        self.target
    }

    /// The number of members of the data.
    #[getter]
    fn members(&self) -> usize {
        self.members
    }

    /// Writes the model as JSON (its data and kernel; a sparse fit its posterior), whole or
    /// not at all: the previous file stays intact when the write fails.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let text = self.json()?;
        py.detach(|| guarded(|| fwpi::write_atomic(&path, text.as_bytes())))
    }

    /// Reads a model written by `FleetGP.save` (one factorisation, no fitting: the same
    /// predictions and log likelihood).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| {
            guarded(|| {
                let text =
                    std::fs::read_to_string(&path).map_err(|source| fwpi::FwpiError::Io {
                        path: path.clone(),
                        source,
                    })?;
                Self::from_json(&text, Some(&path))
            })
        })
    }

    /// Pickling through the saved form.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let rebuild = py.import("fwpi._fwpi")?.getattr("_fleet_gp_from_json")?;
        Ok((rebuild, (self.json()?,)))
    }

    fn __repr__(&self) -> String {
        format!(
            "FleetGP(model={:?}, target={}, log_marginal_likelihood={:.6})",
            self.kind.to_string(),
            self.target,
            self.model.log_marginal_likelihood()
        )
    }
}

/// A `FleetGP` from its pickled form.
#[pyfunction]
fn _fleet_gp_from_json(py: Python<'_>, text: &str) -> PyResult<FleetGp> {
    py.detach(|| guarded(|| FleetGp::from_json(text, None)))
}

/// A learned agent: `act(state)` in the units of the data it learned from.
#[pyclass(name = "Agent", module = "fwpi", frozen)]
struct Agent(RustAgent);

#[pymethods]
impl Agent {
    /// The greedy action at `state` (data units): a state of shape (D,) gives an action of
    /// shape (A,), a batch of states (n, D) the actions (n, A). The actions are float32 when the
    /// states are (gymnasium's `Box` spaces), float64 otherwise.
    fn act<'py>(&self, py: Python<'py>, state: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let numpy = py.import("numpy")?;
        let given = numpy
            .call_method1("asarray", (state,))
            .map_err(|e| fwpi_error(format!("state: not an array of numbers ({e})")))?;
        let float32 = given.getattr("dtype")?.eq(numpy.getattr("float32")?)?;
        let ndim: usize = given.getattr("ndim")?.extract()?;
        let actions = match ndim {
            1 => {
                let state = array1(&given, "state")?.as_array().to_vec();
                let action = py.detach(|| guarded(|| self.0.act(&state)))?;
                action.into_pyarray(py).into_any()
            }
            2 => {
                let states = array2(&given, "state")?;
                let rows: Vec<Vec<f64>> = states
                    .as_array()
                    .rows()
                    .into_iter()
                    .map(|r| r.to_vec())
                    .collect();
                let actions = py.detach(|| {
                    guarded(|| {
                        rows.iter()
                            .map(|s| self.0.act(s))
                            .collect::<fwpi::Result<Vec<_>>>()
                    })
                })?;
                let width = self.0.layout().action_dim;
                let flat: Vec<f64> = actions.concat();
                flat.into_pyarray(py)
                    .into_any()
                    .call_method1("reshape", ((rows.len(), width),))?
            }
            _ => {
                return Err(fwpi_error(format!(
                    "state: expected a state (D,) or a batch of states (n, D), got {ndim} \
                     dimensions"
                )));
            }
        };
        if float32 {
            actions.call_method1("astype", (numpy.getattr("float32")?,))
        } else {
            Ok(actions)
        }
    }

    /// Writes the agent file (the same format as `fwpi learn --out`), whole or not at all: the
    /// previous file stays intact when the write fails (a full disk), and a path that is not a
    /// regular file (a FIFO, a device) is refused.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| guarded(|| self.0.save(&path)))
    }

    /// Reads an agent file written by `Agent.save` or `fwpi learn`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| guarded(|| RustAgent::load(&path))).map(Agent)
    }

    /// stable-baselines3's `predict`: `(action, None)` for an observation (D,), `(actions,
    /// None)` for a batch (n, D), the actions as `act` gives them. The policy is deterministic
    /// and has no recurrent state: `state` and `episode_start` are accepted and unused, and
    /// `deterministic=False` gives the same greedy action (there is no exploration noise to
    /// sample).
    #[pyo3(signature = (observation, state=None, episode_start=None, deterministic=true))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        observation: &Bound<'py, PyAny>,
        state: Option<&Bound<'py, PyAny>>,
        episode_start: Option<&Bound<'py, PyAny>>,
        deterministic: bool,
    ) -> PyResult<(Bound<'py, PyAny>, Option<Py<PyAny>>)> {
        let _ = (state, episode_start, deterministic);
        Ok((self.act(py, observation)?, None))
    }

    /// Pickling through the agent file's JSON.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let saved = guarded(|| self.0.to_saved())?;
        let text = serde_json::to_string(&saved).map_err(value_error)?;
        let rebuild = py.import("fwpi._fwpi")?.getattr("_agent_from_json")?;
        Ok((rebuild, (text,)))
    }

    /// fleet, single, joint or icm.
    #[getter]
    fn target_type(&self) -> String {
        self.0.target_type().to_string()
    }

    /// Policy iterations run.
    #[getter]
    fn iterations(&self) -> usize {
        self.0.diagnostics().iterations
    }

    /// Whether policy iteration converged before its cap.
    #[getter]
    fn converged(&self) -> bool {
        self.0.diagnostics().converged
    }

    /// Whether the support values left the finite numbers (the paper's planner can diverge;
    /// the stable planner is the remedy).
    #[getter]
    fn diverged(&self) -> bool {
        self.0.diagnostics().diverged
    }

    /// Whether ρ(γP) ≥ 1 in some iteration where the spectral radius was computed: the
    /// closed-form evaluation was not a contraction there.
    #[getter]
    fn contraction_violated(&self) -> bool {
        self.0.diagnostics().contraction_violated
    }

    /// The planner settings derived from the data where the spec gave no `support` (a dict:
    /// the rule, the support design and box, spacing, reach per step, the value GP's length
    /// scales and the action hold, in model units), else None.
    #[getter]
    fn derived_settings<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.0
            .diagnostics()
            .derived
            .as_ref()
            .map(|d| {
                let text = serde_json::to_string(d).map_err(value_error)?;
                py.import("json")?.call_method1("loads", (text,))
            })
            .transpose()
    }

    /// corr(G) per state dimension (fleet and icm), as a list of M × M arrays.
    #[getter]
    fn correlations<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Vec<Bound<'py, PyArray2<f64>>>>> {
        self.0
            .correlations()
            .map(|dims| {
                dims.iter()
                    .map(|c| PyArray2::from_vec2(py, c).map_err(value_error))
                    .collect()
            })
            .transpose()
    }

    fn __repr__(&self) -> String {
        format!(
            "Agent(target_type={:?}, iterations={}, converged={})",
            self.0.target_type().to_string(),
            self.0.diagnostics().iterations,
            self.0.diagnostics().converged
        )
    }
}

/// A built-in problem spec as JSON text.
#[pyfunction]
#[pyo3(signature = (name, planner="stable"))]
fn spec_json(name: &str, planner: &str) -> PyResult<String> {
    let spec = ProblemSpec::builtin(
        parse::<BenchmarkName>("name", name)?,
        parse::<Planner>("planner", planner)?,
    )
    .map_err(value_error)?;
    serde_json::to_string(&spec).map_err(value_error)
}

/// A spec from its JSON text, checked. `file` is the spec file the text was read from, None for
/// a spec given as a dict: an error then names the field by its path
/// (`learn.policy_iteration.gama`), not a line and column of JSON the user never wrote. The
/// fits report their progress to `progress`.
fn problem(spec: &str, file: Option<&str>, progress: &PyProgress) -> PyResult<fwpi::ValidProblem> {
    let mut spec = parse_spec(spec, file)?;
    spec.learn.model.optimiser.progress = progress.hook();
    caught(|| spec.check())?.map_err(|e| errors::check_error(&e, file))
}

/// [`problem`] for learning: for one target, `progress` sees its fits; for every member
/// (`target` None) the fits report nothing and `progress` sees one call per agent learned
/// ([`learn_on`]).
fn learning_problem(
    spec: &str,
    file: Option<&str>,
    target: Option<&str>,
    progress: &PyProgress,
) -> PyResult<fwpi::ValidProblem> {
    match target {
        Some(_) => problem(spec, file, progress),
        None => problem(spec, file, &PyProgress::none()),
    }
}

/// A Python callable as the fits' progress hook ([`fwpi::gp_core::FitProgress`]): called,
/// with the GIL, after every evaluation of a fit's objective with a dict `{"start", "starts",
/// "evaluation", "value", "best", "output"}` (`output` the output dimension's index where
/// several are fitted, else None; or, learning every member, after each member's agent with
/// `{"member", "done", "members", "ok"}`). The first exception it raises is kept, the later
/// calls are skipped, and the exception is raised once the work returns (a hook cannot stop a
/// fit).
struct PyProgress {
    callback: Option<Py<PyAny>>,
    error: std::sync::Arc<std::sync::Mutex<Option<PyErr>>>,
}

impl PyProgress {
    fn new(callback: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        if let Some(c) = &callback
            && !c.is_callable()
        {
            return Err(PyTypeError::new_err(
                "progress: expected a callable taking one dict (or None)",
            ));
        }
        Ok(Self {
            callback: callback.map(Bound::unbind),
            error: Default::default(),
        })
    }

    /// No callback.
    fn none() -> Self {
        Self {
            callback: None,
            error: Default::default(),
        }
    }

    fn hook(&self) -> fwpi::gp_core::FitProgress {
        let Some(callback) = &self.callback else {
            return fwpi::gp_core::FitProgress::none();
        };
        let this = Self {
            callback: Some(Python::attach(|py| callback.clone_ref(py))),
            error: self.error.clone(),
        };
        fwpi::gp_core::FitProgress::new(move |step| {
            this.call(|d| {
                d.set_item("start", step.start)?;
                d.set_item("starts", step.starts)?;
                d.set_item("evaluation", step.evaluation)?;
                d.set_item("value", step.value)?;
                d.set_item("best", step.best)?;
                d.set_item("output", step.output)
            });
        })
    }

    /// Calls the callback, with the GIL, with the dict `fill` makes, unless it raised before
    /// (then its first exception is kept for [`PyProgress::raise`]).
    fn call(&self, fill: impl FnOnce(&Bound<'_, pyo3::types::PyDict>) -> PyResult<()>) {
        let Some(callback) = &self.callback else {
            return;
        };
        let mut error = self
            .error
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if error.is_some() {
            return;
        }
        Python::attach(|py| {
            let d = pyo3::types::PyDict::new(py);
            if let Err(e) = fill(&d).and_then(|()| callback.bind(py).call1((d,)).map(drop)) {
                *error = Some(e);
            }
        });
    }

    /// The callback's first exception, if it raised one.
    fn raise(&self) -> PyResult<()> {
        let mut error = self
            .error
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        error.take().map_or(Ok(()), Err)
    }
}

/// [`problem`]'s parse: serde with the path of every field it enters.
fn parse_spec(text: &str, file: Option<&str>) -> PyResult<ProblemSpec> {
    let mut de = serde_json::Deserializer::from_str(text);
    let parsed = serde_path_to_error::deserialize::<_, ProblemSpec>(&mut de);
    let (field, inner) = match parsed {
        Ok(spec) => match de.end() {
            Ok(()) => return Ok(spec),
            Err(e) => (None, e),
        },
        Err(e) => {
            let path = e.path().to_string();
            ((path != ".").then_some(path), e.into_inner())
        }
    };
    // serde_json's message ends with " at line L column C": kept for a file, dropped for a dict.
    let text = inner.to_string();
    let what = text
        .strip_suffix(&format!(
            " at line {} column {}",
            inner.line(),
            inner.column()
        ))
        .unwrap_or(&text);
    let known = |n: usize| (n > 0).then_some(n as u64);
    let (message, at) = match file {
        Some(file) => (
            format!(
                "{file}, line {}, column {}: {}{what}",
                inner.line(),
                inner.column(),
                field.as_ref().map(|f| format!("{f}: ")).unwrap_or_default()
            ),
            errors::Position {
                file: Some(file.to_string()),
                line: known(inner.line()),
                column: known(inner.column()),
            },
        ),
        None => (
            format!(
                "spec: {}{what}",
                field.as_ref().map(|f| format!("{f}: ")).unwrap_or_default()
            ),
            errors::Position::default(),
        ),
    };
    Err(errors::spec_error(message, field, at))
}

/// Algorithm 1 on a CSV file in the command line's format, for `target` or (None) every member.
#[pyfunction]
#[pyo3(signature = (path, spec, target, target_type="fleet", seed=None, sources="all", spec_file=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn learn_csv(
    py: Python<'_>,
    path: PathBuf,
    spec: &str,
    target: Option<&str>,
    target_type: &str,
    seed: Option<Bound<'_, PyAny>>,
    sources: &str,
    spec_file: Option<&str>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<Vec<(String, Agent)>> {
    let seed = seed_arg("seed", seed.as_ref())?;
    let target_type = parse::<ModelKind>("target_type", target_type)?;
    let sources = parse::<fwpi::Sources>("sources", sources)?;
    let progress = PyProgress::new(progress)?;
    let problem = learning_problem(spec, spec_file, target, &progress)?;
    let agents = learn_on(
        py,
        &problem,
        target,
        target_type,
        sources,
        seed,
        &progress,
        |problem| FleetTransitions::read_csv(&path, problem),
    );
    progress.raise()?;
    agents
}

/// Algorithm 1 on the data `read` gives: for the member `target`, or with `None` for every
/// member, each its own target ([`fwpi::learn_fleet`], in parallel). The agents with their
/// members' names, in the data's order; the data's warnings become Python warnings.
#[allow(clippy::too_many_arguments)]
fn learn_on(
    py: Python<'_>,
    problem: &fwpi::ValidProblem,
    target: Option<&str>,
    target_type: ModelKind,
    sources: fwpi::Sources,
    seed: u64,
    members_done: &PyProgress,
    read: impl FnOnce(&fwpi::ValidProblem) -> fwpi::Result<FleetTransitions> + Send,
) -> PyResult<Vec<(String, Agent)>> {
    let (agents, warnings) = py.detach(|| {
        guarded(|| {
            let data = read(problem)?;
            let agents = match target {
                Some(target) => vec![(
                    target.to_string(),
                    learn_from_data(problem, &data, target, target_type, seed)?,
                )],
                None => {
                    let done = std::sync::atomic::AtomicUsize::new(0);
                    let members = data.members.len();
                    let learned = fwpi::learn_fleet(
                        problem,
                        &data,
                        target_type,
                        sources,
                        seed,
                        |t, agent| {
                            let k = 1 + done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            members_done.call(|d| {
                                d.set_item("member", &data.members[t])?;
                                d.set_item("done", k)?;
                                d.set_item("members", members)?;
                                d.set_item("ok", agent.is_ok())
                            });
                        },
                    );
                    (data.members.iter().cloned())
                        .zip(learned)
                        .map(|(m, agent)| agent.map(|a| (m, a)))
                        .collect::<fwpi::Result<Vec<_>>>()?
                }
            };
            Ok((agents, data.warnings()))
        })
    })?;
    let mut warnings = warnings;
    // What the command line says after a learn, as warnings.
    for (member, agent) in &agents {
        let d = &agent.diagnostics();
        if d.diverged {
            warnings.push(format!(
                "{member:?}: policy iteration DIVERGED (the values are not finite: try the \
                 stable planner)"
            ));
        } else if !d.converged {
            warnings.push(format!(
                "{member:?}: policy iteration stopped at its iteration cap ({} iterations) \
                 without converging",
                d.iterations
            ));
        }
    }
    warn_all(py, &warnings)?;
    Ok(agents.into_iter().map(|(m, a)| (m, Agent(a))).collect())
}

/// The data's warnings ([`FleetTransitions::warnings`]) as Python `UserWarning`s, as the command
/// line prints them.
fn warn_all(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in warnings {
        let message =
            std::ffi::CString::new(w.replace('\0', " ")).map_err(|e| fwpi_error(e.to_string()))?;
        PyErr::warn(py, &category, &message, 1)?;
    }
    Ok(())
}

/// Algorithm 1 on arrays, for `target` or (None) every member: per member a name and (states,
/// actions, next states) in data units.
#[pyfunction]
#[pyo3(signature = (names, states, actions, next_states, spec, target, target_type="fleet", seed=None, sources="all", spec_file=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn learn_arrays(
    py: Python<'_>,
    names: Vec<String>,
    states: Vec<PyReadonlyArray2<'_, f64>>,
    actions: Vec<PyReadonlyArray2<'_, f64>>,
    next_states: Vec<PyReadonlyArray2<'_, f64>>,
    spec: &str,
    target: Option<&str>,
    target_type: &str,
    seed: Option<Bound<'_, PyAny>>,
    sources: &str,
    spec_file: Option<&str>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<Vec<(String, Agent)>> {
    let seed = seed_arg("seed", seed.as_ref())?;
    let target_type = parse::<ModelKind>("target_type", target_type)?;
    let sources = parse::<fwpi::Sources>("sources", sources)?;
    let progress = PyProgress::new(progress)?;
    let problem = learning_problem(spec, spec_file, target, &progress)?;
    if states.len() != names.len()
        || actions.len() != names.len()
        || next_states.len() != names.len()
    {
        return Err(fwpi_error(
            "one (states, actions, next_states) triple per member",
        ));
    }
    let mut members = Vec::with_capacity(names.len());
    for (k, name) in names.iter().enumerate() {
        members.push(MemberData {
            name: name.clone(),
            states: rows(&format!("{name}: states"), &states[k])?,
            actions: rows(&format!("{name}: actions"), &actions[k])?,
            next_states: rows(&format!("{name}: next states"), &next_states[k])?,
        });
    }
    let agents = learn_on(
        py,
        &problem,
        target,
        target_type,
        sources,
        seed,
        &progress,
        |problem| FleetTransitions::from_rows("data", &members, problem),
    );
    progress.raise()?;
    agents
}

/// Transitions of a built-in fleet's simulators in data units: per member (name, states,
/// actions, next states), drawn as `fwpi simulate` draws them.
#[pyfunction]
#[pyo3(signature = (name, samples=None, seed=None))]
fn simulate<'py>(
    py: Python<'py>,
    name: &str,
    samples: Option<Bound<'py, PyAny>>,
    seed: Option<Bound<'py, PyAny>>,
) -> PyResult<Vec<MemberArrays<'py>>> {
    let name = parse::<BenchmarkName>("name", name)?;
    let seed = seed_arg("seed", seed.as_ref())?;
    let samples = samples
        .map(|s| {
            items("samples", "sample counts, one per member", &s)?
                .iter()
                .enumerate()
                .map(|(m, n)| usize_arg(&format!("samples[{m}]"), Some(n), 0))
                .collect::<PyResult<Vec<usize>>>()
        })
        .transpose()?;
    let fleet = py.detach(|| guarded(|| fwpi::simulate_fleet(name, samples, seed)))?;
    fleet
        .into_iter()
        .map(|m| {
            Ok((
                m.name,
                PyArray2::from_vec2(py, &m.states).map_err(value_error)?,
                PyArray2::from_vec2(py, &m.actions).map_err(value_error)?,
                PyArray2::from_vec2(py, &m.next_states).map_err(value_error)?,
            ))
        })
        .collect()
}

/// An `Agent` from its pickled form.
#[pyfunction]
fn _agent_from_json(py: Python<'_>, text: &str) -> PyResult<Agent> {
    py.detach(|| {
        guarded(|| {
            let saved: fwpi::SavedAgent =
                serde_json::from_str(text).map_err(|source| fwpi::FwpiError::Json {
                    path: "Agent".into(),
                    source,
                })?;
            RustAgent::from_saved(saved)
        })
    })
    .map(Agent)
}

#[pymodule]
fn _fwpi(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<FleetGp>()?;
    m.add_class::<Agent>()?;
    m.add_function(wrap_pyfunction!(_fleet_gp_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(_agent_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(spec_json, m)?)?;
    m.add_function(wrap_pyfunction!(learn_csv, m)?)?;
    m.add_function(wrap_pyfunction!(learn_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    Ok(())
}
