//! `cargo xtask gp eval|fit`: the JSON conformance interface; its schema (every input and output
//! field, the errors, examples) is `docs/gp-json.md`.
//!
//! Models: `fleet` (the sparse fleet kernel, target `target`), `icm` (full-rank W Wᵀ + diag(κ)),
//! `single` (a plain SE GP on the target's samples) and `joint` (a plain SE GP on all samples
//! pooled). A given `noise_variance` is added to the diagonal exactly (and held fixed by `fit`);
//! without one, `fit` learns it with the other hyperparameters and `eval` refuses the input.

use fleet_coreg::{FleetData, FleetGp, IcmGp, SolverKind};
use fwpi::{DimModel, ModelConfig, ModelKind, RegressionParams, fit_regression, regression_at};
use gp_core::ExactGp;
use gp_core::faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Member {
    x: Vec<Vec<f64>>,
    y: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Input {
    model: String,
    #[serde(default)]
    target: usize,
    members: Vec<Member>,
    /// σ²; absent or `null`: learned by `fit`, an error for `eval`.
    #[serde(default)]
    noise_variance: Option<f64>,
    #[serde(default)]
    params: Option<Value>,
    #[serde(default)]
    test_x: Vec<Vec<f64>>,
    #[serde(default)]
    restarts: Option<usize>,
    #[serde(default)]
    seed: Option<u64>,
    #[serde(default)]
    solver: Option<String>,
}

#[derive(Debug, Serialize)]
pub struct Output {
    model: String,
    log_marginal_likelihood: f64,
    gradient: Value,
    mean: Vec<f64>,
    variance: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    params: Option<Value>,
    /// The noise variance `fit` held fixed or learned (`eval` prints none: it is the input's).
    #[serde(skip_serializing_if = "Option::is_none")]
    noise_variance: Option<f64>,
    jitter: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    correlation: Option<Vec<Vec<f64>>>,
}

impl Output {
    /// The output if every number in it is finite: JSON has no NaN or infinity (serde would
    /// write `null`), and a non-finite likelihood, gradient or prediction means the input was out
    /// of range (outputs near the float limits, length scales near zero).
    pub fn finite(self) -> anyhow::Result<Self> {
        fn value_finite(v: &Value) -> bool {
            match v {
                Value::Null => false,
                Value::Number(n) => n.as_f64().is_some_and(f64::is_finite),
                Value::Array(a) => a.iter().all(value_finite),
                Value::Object(o) => o.values().all(value_finite),
                Value::Bool(_) | Value::String(_) => true,
            }
        }
        let mut numbers = [self.log_marginal_likelihood, self.jitter]
            .into_iter()
            .chain(self.noise_variance)
            .chain(self.mean.iter().copied())
            .chain(self.variance.iter().copied())
            .chain(self.correlation.iter().flatten().flatten().copied());
        let finite = numbers.all(f64::is_finite)
            && value_finite(&self.gradient)
            && self.params.as_ref().is_none_or(value_finite);
        if finite {
            Ok(self)
        } else {
            anyhow::bail!(
                "the result is not finite (log marginal likelihood {}): the inputs are out of \
                 the range this GP can compute with (outputs near the float limits, length \
                 scales near 0); rescale them",
                self.log_marginal_likelihood
            )
        }
    }
}

fn parse(text: &str) -> anyhow::Result<Input> {
    let input: Input =
        serde_json::from_str(text).map_err(|e| anyhow::anyhow!("invalid input JSON: {e}"))?;
    // JSON cannot spell NaN or infinity (and serde_json refuses numbers beyond the float
    // range), so only a negative variance can get here; checked up front so the error names
    // the field rather than a model's internal parameter.
    if let Some(v) = input.noise_variance
        && !(v.is_finite() && v >= 0.0)
    {
        anyhow::bail!("\"noise_variance\" is {v}: a variance must be finite and ≥ 0");
    }
    Ok(input)
}

fn rows(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn data_of(input: &Input) -> anyhow::Result<FleetData> {
    let members: Vec<(Vec<Vec<f64>>, Vec<f64>)> = input
        .members
        .iter()
        .map(|m| (m.x.clone(), m.y.clone()))
        .collect();
    FleetData::from_rows(&members).map_err(anyhow::Error::from)
}

fn test_inputs(input: &Input, dims: usize) -> anyhow::Result<Mat<f64>> {
    if input.test_x.is_empty() {
        return Ok(Mat::zeros(0, dims));
    }
    gp_core::matrix_from_rows(&input.test_x).map_err(|e| anyhow::anyhow!("test_x: {e}"))
}

fn solver_of(input: &Input) -> anyhow::Result<SolverKind> {
    match input.solver.as_deref() {
        None => Ok(SolverKind::Block),
        Some(name) => Ok(name.parse::<SolverKind>()?),
    }
}

fn params<T: for<'de> Deserialize<'de>>(input: &Input) -> anyhow::Result<T> {
    let p = input
        .params
        .clone()
        .ok_or_else(|| anyhow::anyhow!("eval needs \"params\""))?;
    serde_json::from_value(p)
        .map_err(|e| anyhow::anyhow!("invalid params for model {}: {e}", input.model))
}

fn fleet_output(gp: &FleetGp, x_star: &Mat<f64>, with_params: bool) -> anyhow::Result<Output> {
    let g = gp.fleet_gradient().map_err(anyhow::Error::from)?;
    let p = gp.predict(x_star.as_ref()).map_err(anyhow::Error::from)?;
    let k = gp.kernel();
    Ok(Output {
        model: "fleet".into(),
        log_marginal_likelihood: gp.log_marginal_likelihood(),
        gradient: json!({
            "lengthscales": g.lengthscales, "w_target": g.w_target, "w_source": g.w_source, "alpha": g.alpha,
        }),
        mean: p.mean,
        variance: p.variance,
        params: with_params.then(|| {
            json!({
                "lengthscales": k.lengthscales(), "w_target": k.w_target(), "w_source": k.w_source(),
                "alpha": k.alpha(), "G": rows(&gp.g()),
            })
        }),
        noise_variance: with_params.then(|| gp.noise_variance()),
        jitter: gp.jitter(),
        correlation: Some(rows(&gp.correlation())),
    })
}

fn icm_output(gp: &IcmGp, x_star: &Mat<f64>, with_params: bool) -> anyhow::Result<Output> {
    let g = gp.gradient().map_err(anyhow::Error::from)?;
    let m = gp.kernel().members();
    let p = gp.predict(x_star.as_ref()).map_err(anyhow::Error::from)?;
    let k = gp.kernel();
    let w_rows = |v: &[f64]| v.chunks(m).map(<[f64]>::to_vec).collect::<Vec<_>>();
    Ok(Output {
        model: "icm".into(),
        log_marginal_likelihood: gp.log_marginal_likelihood(),
        gradient: json!({
            "lengthscales": g.lengthscales, "w": w_rows(&g.g_params[..m * m]), "kappa": g.g_params[m * m..],
        }),
        mean: p.mean,
        variance: p.variance,
        params: with_params.then(|| {
            json!({ "lengthscales": k.lengthscales(), "w": w_rows(k.w()), "kappa": k.kappa(), "G": rows(&gp.g()) })
        }),
        noise_variance: with_params.then(|| gp.noise_variance()),
        jitter: gp.jitter(),
        correlation: Some(rows(&gp.correlation())),
    })
}

fn plain_output(
    model: &str,
    gp: &ExactGp,
    x_star: &Mat<f64>,
    with_params: bool,
) -> anyhow::Result<Output> {
    let g = gp.gradient().map_err(anyhow::Error::from)?;
    let p = gp.predict(x_star.as_ref()).map_err(anyhow::Error::from)?;
    Ok(Output {
        model: model.into(),
        log_marginal_likelihood: gp.log_marginal_likelihood(),
        gradient: json!({ "lengthscales": g.lengthscales, "variance": g.variance }),
        mean: p.mean,
        variance: p.variance,
        params: with_params.then(|| {
            json!({ "lengthscales": gp.kernel().lengthscales(), "variance": gp.kernel().variance() })
        }),
        noise_variance: with_params.then(|| gp.noise_variance()),
        jitter: gp.jitter(),
        correlation: None,
    })
}

/// The model named in the input (fleet, icm, single, joint).
fn model_of(input: &Input) -> anyhow::Result<ModelKind> {
    Ok(input.model.parse::<ModelKind>()?)
}

/// The JSON output of a model of `fwpi::regression`.
fn output(
    model: &str,
    gp: &DimModel,
    x_star: &Mat<f64>,
    with_params: bool,
) -> anyhow::Result<Output> {
    match gp {
        DimModel::Fleet(gp) => fleet_output(gp, x_star, with_params),
        DimModel::Icm(gp) => icm_output(gp, x_star, with_params),
        DimModel::Plain(gp) => plain_output(model, gp, x_star, with_params),
        DimModel::Sparse(_) => Err(anyhow::anyhow!(
            "gp eval and gp fit compute exact models only (a sparse approximation is a problem \
             spec's model.approximation)"
        )),
    }
}

/// `gp eval`: everything at the given hyperparameters (no jitter is added in eval: the given
/// noise variance goes onto the diagonal exactly, or the command fails).
pub fn eval(text: &str) -> anyhow::Result<Output> {
    let input = parse(text)?;
    let noise_variance = input.noise_variance.ok_or_else(|| {
        anyhow::anyhow!(
            "eval needs \"noise_variance\" (the observation noise variance to put on the \
             diagonal); only fit can learn it when it is absent"
        )
    })?;
    let model = model_of(&input)?;
    let data = data_of(&input)?;
    let x_star = test_inputs(&input, data.dims())?;
    let params = match model {
        ModelKind::Fleet => RegressionParams::Fleet(params(&input)?),
        ModelKind::Icm => RegressionParams::Icm(params(&input)?),
        _ => RegressionParams::Plain(params(&input)?),
    };
    // Only the fleet model has a choice of solver (icm is dense, the plain GPs one Cholesky).
    let solver = if model == ModelKind::Fleet {
        solver_of(&input)?
    } else {
        SolverKind::Dense
    };
    let gp = regression_at(data, input.target, model, params, noise_variance, solver)?;
    output(&input.model, &gp, &x_star, false)
}

/// `gp fit`: evidence maximisation (at the given noise variance, or learning it too when none is
/// given), then `eval` at the optimum.
pub fn fit(text: &str, restarts: usize, seed: u64) -> anyhow::Result<Output> {
    let input = parse(text)?;
    let data = data_of(&input)?;
    let x_star = test_inputs(&input, data.dims())?;
    let restarts = input.restarts.unwrap_or(restarts);
    let mut rng = ChaCha8Rng::seed_from_u64(input.seed.unwrap_or(seed));
    let solver = solver_of(&input)?;
    let model = model_of(&input)?;
    let config = fit_config(&input, restarts, solver).check_inputs(data.dims())?;
    let gp = fit_regression(data, input.target, model, &config, &mut rng)?;
    output(&input.model, &gp, &x_star, true)
}

/// The fit's settings: a spec's `learn.model` defaults ([`ModelConfig::default`], as Python's
/// `FleetGP.fit` has them) with the input's noise (learned when it gives none), `restarts` and
/// `solver`.
fn fit_config(input: &Input, restarts: usize, solver: SolverKind) -> ModelConfig {
    ModelConfig {
        restarts,
        solver,
        ..ModelConfig::default()
    }
    .with_noise(input.noise_variance)
}

/// Wall seconds of `reps` fits of the input, each from its JSON rows to the fitted model (as the
/// Python package's `FleetGP.fit` goes from arrays): `cargo xtask bench regression`, the Rust
/// side of the Python binding's overhead benchmark.
pub fn time_fits(text: &str, reps: usize) -> anyhow::Result<Vec<f64>> {
    let input = parse(text)?;
    let model = model_of(&input)?;
    let solver = solver_of(&input)?;
    (0..reps)
        .map(|_| {
            let clock = std::time::Instant::now();
            let data = data_of(&input)?;
            let mut rng = ChaCha8Rng::seed_from_u64(input.seed.unwrap_or(0));
            let config = fit_config(&input, input.restarts.unwrap_or(0), solver)
                .check_inputs(data.dims())?;
            fit_regression(data, input.target, model, &config, &mut rng)?;
            Ok(clock.elapsed().as_secs_f64())
        })
        .collect()
}
