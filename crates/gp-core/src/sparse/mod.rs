//! Sparse approximations of the SE-ARD GP: the collapsed variational bound (VFE, Titsias 2009)
//! and FITC (Snelson & Ghahramani 2006), their analytic gradients (kernel, noise, inducing
//! inputs), a predictive that keeps only the m inducing inputs, seeded k-means++ selection of
//! the inducing inputs and evidence maximisation.
//!
//! Cost O(N m²) time and O(m² + m·1024) memory for N points and m inducing inputs: the data are
//! visited in chunks and no N × N (nor N × m) matrix is formed. A single-output GP is the
//! coregionalized bound of `bound` with one member and G = [s²].

mod bound;
mod fit;
mod inducing;

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

pub use bound::{
    CoregSparseBound, CoregSparseGradient, SparseMember, SparseMethod, SparseProblem,
    coreg_sparse_bound,
};
pub use fit::{FittedSparseGp, SparseFitConfig, ValidSparseFit, fit_sparse};
pub use inducing::select_inducing;

use crate::cholesky::JitterPolicy;
use crate::error::{GpError, Result, ensure_finite_matrix};
use crate::kernel::SquaredExponential;
use crate::regression::{Prediction, dot, validate_training_set};

/// Gradient of a sparse bound with respect to the natural parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseGradient {
    /// ∂F/∂s².
    pub variance: f64,
    /// ∂F/∂l_d.
    pub lengthscales: Vec<f64>,
    /// ∂F/∂σ².
    pub noise_variance: f64,
    /// ∂F/∂Z (m × D).
    pub inducing: Mat<f64>,
}

impl SparseGradient {
    /// The gradient with respect to log s², log l_d and log σ² (θ ∂F/∂θ), inducing inputs as
    /// they are: the scale an optimiser on log parameters sees.
    pub fn log_scale(&self, kernel: &SquaredExponential, noise_variance: f64) -> Self {
        Self {
            variance: self.variance * kernel.variance(),
            lengthscales: self
                .lengthscales
                .iter()
                .zip(kernel.lengthscales())
                .map(|(g, l)| g * l)
                .collect(),
            noise_variance: self.noise_variance * noise_variance,
            inducing: self.inducing.clone(),
        }
    }
}

/// What a sparse GP predicts from: the inducing inputs, the kernel, the noise and two
/// m-sized pieces (w, Ξ), O(m²) per test point; no training data.
///
/// mean(x*) = k(x*, Z) w and var(x*) = s² − k(x*, Z) Ξ k(Z, x*) (latent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SparsePosterior {
    kernel: SquaredExponential,
    noise_variance: f64,
    /// Z row-major (m × D).
    inducing: Vec<f64>,
    weights: Vec<f64>,
    /// Ξ column-major (m × m).
    xi: Vec<f64>,
}

impl SparsePosterior {
    /// The posterior of member `member` of an evaluated coregionalized bound with unit-kernel
    /// length scales `lengthscales` and inducing inputs `z` (what fleet-coreg builds its target's
    /// predictive from).
    pub fn from_bound(
        bound: &CoregSparseBound,
        member: usize,
        lengthscales: &[f64],
        z: MatRef<'_, f64>,
        noise_variance: f64,
    ) -> Result<Self> {
        let (weights, xi, signal) = bound.predictive_parts(member)?;
        let m = xi.nrows();
        Ok(Self {
            kernel: SquaredExponential::new(signal, lengthscales.to_vec())?,
            noise_variance,
            inducing: (0..z.nrows())
                .flat_map(|k| (0..z.ncols()).map(move |d| z[(k, d)]))
                .collect(),
            weights,
            xi: (0..m).flat_map(|j| xi.col_as_slice(j).to_vec()).collect(),
        })
    }

    /// Checks a posterior read from a file: at least one inducing input, Z of m × D entries for
    /// the kernel's D, Ξ of m × m, every number finite, σ² ≥ 0 and a valid kernel.
    pub fn validate(&self) -> Result<()> {
        let m = self.weights.len();
        let d = self.kernel.n_dims();
        let invalid = |what: String| GpError::InvalidConfig(format!("sparse posterior: {what}"));
        SquaredExponential::new(self.kernel.variance(), self.kernel.lengthscales().to_vec())?;
        if m == 0 {
            return Err(invalid("no inducing input".into()));
        }
        if self.inducing.len() != m * d || self.xi.len() != m * m {
            return Err(invalid(format!(
                "{m} weights need {} inducing entries (m × D, D = {d}) and {} of Ξ, found {} and {}",
                m * d,
                m * m,
                self.inducing.len(),
                self.xi.len()
            )));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.inducing) && finite(&self.weights) && finite(&self.xi)) {
            return Err(invalid("a number is not finite".into()));
        }
        if !(self.noise_variance.is_finite() && self.noise_variance >= 0.0) {
            return Err(invalid(format!(
                "the noise variance {} must be finite and ≥ 0",
                self.noise_variance
            )));
        }
        Ok(())
    }

    /// The kernel (its variance is the member's prior variance).
    pub fn kernel(&self) -> &SquaredExponential {
        &self.kernel
    }

    /// The noise variance σ².
    pub fn noise_variance(&self) -> f64 {
        self.noise_variance
    }

    /// The inducing inputs Z (m × D).
    pub fn inducing(&self) -> MatRef<'_, f64> {
        MatRef::from_row_major_slice(&self.inducing, self.weights.len(), self.kernel.n_dims())
    }

    /// Latent predictive mean and variance at the rows of `x_star`.
    pub fn predict(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        let unit = SquaredExponential::unit(self.kernel.lengthscales().to_vec())?;
        let m = self.weights.len();
        let k = unit.cross(self.inducing(), x_star)?; // m × n*
        let s2 = self.kernel.variance();
        let n = x_star.nrows();
        let mut xk = Mat::<f64>::zeros(m, n);
        faer::linalg::matmul::matmul(
            xk.as_mut(),
            faer::Accum::Replace,
            MatRef::from_column_major_slice(&self.xi, m, m),
            k.as_ref(),
            1.0,
            faer::Par::Seq,
        );
        let mut mean = Vec::with_capacity(n);
        let mut variance = Vec::with_capacity(n);
        for j in 0..n {
            let kj = k.col_as_slice(j);
            mean.push(dot(kj, &self.weights));
            variance.push((s2 - dot(kj, xk.col_as_slice(j))).max(0.0));
        }
        Ok(Prediction { mean, variance })
    }

    /// Predictive distribution of a noisy observation (latent variance + σ²).
    pub fn predict_noisy(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        let mut p = self.predict(x_star)?;
        for v in &mut p.variance {
            *v += self.noise_variance;
        }
        Ok(p)
    }
}

/// A sparse SE-ARD GP conditioned on a training set: the value of its bound and its
/// predictive. The training data are not kept.
#[derive(Debug, Clone)]
pub struct SparseGp {
    method: SparseMethod,
    bound: f64,
    jitter: f64,
    posterior: SparsePosterior,
}

/// The single-output problem as the engine takes it.
fn single<'a>(x: MatRef<'a, f64>, y: &'a [f64], noise_variance: f64) -> [SparseMember<'a>; 1] {
    [SparseMember {
        x,
        y,
        noise: noise_variance,
    }]
}

fn validate(
    x: MatRef<'_, f64>,
    y: &[f64],
    kernel: &SquaredExponential,
    z: MatRef<'_, f64>,
) -> Result<()> {
    validate_training_set(x, y, kernel)?;
    if z.ncols() != kernel.n_dims() {
        return Err(GpError::DimensionMismatch {
            what: "inducing input dimensions against kernel length scales".into(),
            expected: kernel.n_dims(),
            found: z.ncols(),
        });
    }
    ensure_finite_matrix("inducing inputs", z)
}

impl SparseGp {
    /// Evaluates the sparse approximation `method` of the GP (kernel, σ² > 0) on (x, y) with
    /// inducing inputs `z`; K_ZZ gets jitter under `jitter` ([`GpError::CholeskyFailed`] when
    /// even the largest fails).
    ///
    /// ```
    /// use gp_core::{JitterPolicy, SparseGp, SparseMethod, SquaredExponential, matrix_from_rows};
    /// let xs: Vec<Vec<f64>> = (0..200).map(|i| vec![i as f64 / 20.0]).collect();
    /// let y: Vec<f64> = xs.iter().map(|x| x[0].sin()).collect();
    /// let x = matrix_from_rows(&xs)?;
    /// let z = matrix_from_rows(&(0..15).map(|i| vec![i as f64 * 10.0 / 14.0]).collect::<Vec<_>>())?;
    /// let kernel = SquaredExponential::new(1.0, vec![1.0])?;
    /// let gp = SparseGp::new(x.as_ref(), &y, kernel, 1e-4, z.as_ref(), SparseMethod::Vfe,
    ///     &JitterPolicy::default())?;
    /// let p = gp.predict(matrix_from_rows(&[vec![2.5]])?.as_ref())?;
    /// assert!((p.mean[0] - 2.5f64.sin()).abs() < 1e-3);
    /// # Ok::<(), gp_core::GpError>(())
    /// ```
    pub fn new(
        x: MatRef<'_, f64>,
        y: &[f64],
        kernel: SquaredExponential,
        noise_variance: f64,
        z: MatRef<'_, f64>,
        method: SparseMethod,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        validate(x, y, &kernel, z)?;
        let g = Mat::from_fn(1, 1, |_, _| kernel.variance());
        let members = single(x, y, noise_variance);
        let problem = SparseProblem {
            lengthscales: kernel.lengthscales(),
            z,
            g: g.as_ref(),
            members: &members,
            method,
            jitter,
        };
        let b = coreg_sparse_bound(&problem, false)?;
        let posterior =
            SparsePosterior::from_bound(&b, 0, kernel.lengthscales(), z, noise_variance)?;
        Ok(Self {
            method,
            bound: b.value,
            jitter: b.jitter,
            posterior,
        })
    }

    /// The approximation.
    pub fn method(&self) -> SparseMethod {
        self.method
    }

    /// The bound (VFE: a lower bound on log p(y)) or the FITC log likelihood.
    pub fn bound(&self) -> f64 {
        self.bound
    }

    /// The absolute jitter K_ZZ needed (0 when none).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// The kernel.
    pub fn kernel(&self) -> &SquaredExponential {
        self.posterior.kernel()
    }

    /// The noise variance σ².
    pub fn noise_variance(&self) -> f64 {
        self.posterior.noise_variance()
    }

    /// The inducing inputs.
    pub fn inducing(&self) -> MatRef<'_, f64> {
        self.posterior.inducing()
    }

    /// What prediction needs (O(m²) numbers, no training data).
    pub fn posterior(&self) -> &SparsePosterior {
        &self.posterior
    }

    /// Latent predictive mean and variance at the rows of `x_star`.
    pub fn predict(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        self.posterior.predict(x_star)
    }

    /// Predictive distribution of noisy observations.
    pub fn predict_noisy(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        self.posterior.predict_noisy(x_star)
    }
}

/// The sparse bound and its gradient (s², l, σ², Z), without keeping a model: two passes over
/// the data in chunks, O(N m²) time, O(m²) memory beyond the inputs.
pub fn sparse_bound_and_gradient(
    x: MatRef<'_, f64>,
    y: &[f64],
    kernel: &SquaredExponential,
    noise_variance: f64,
    z: MatRef<'_, f64>,
    method: SparseMethod,
    jitter: &JitterPolicy,
) -> Result<(f64, SparseGradient)> {
    validate(x, y, kernel, z)?;
    let g = Mat::from_fn(1, 1, |_, _| kernel.variance());
    let members = single(x, y, noise_variance);
    let problem = SparseProblem {
        lengthscales: kernel.lengthscales(),
        z,
        g: g.as_ref(),
        members: &members,
        method,
        jitter,
    };
    let b = coreg_sparse_bound(&problem, true)?;
    let g = b.gradient.expect("the gradient was asked for");
    Ok((
        b.value,
        SparseGradient {
            variance: g.g[(0, 0)],
            lengthscales: g.lengthscales,
            noise_variance: g.noise[0],
            inducing: g.inducing,
        },
    ))
}
