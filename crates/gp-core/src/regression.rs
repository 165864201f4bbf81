//! Exact GP regression: fit, predict, log marginal likelihood and its analytic gradient.
//!
//! With C = K(X,X) + σ²I = L Lᵀ and α = C⁻¹y:
//!
//! ```text
//! mean(x*) = k(x*, X) α
//! var(x*)  = k(x*, x*) − k(x*, X) C⁻¹ k(X, x*)          (latent; + σ² for a noisy observation)
//! log p(y) = −½ yᵀα − Σ_i log L_ii − (N/2) log 2π
//! ∂ log p / ∂θ = ½ tr((α αᵀ − C⁻¹) ∂C/∂θ)
//! ```

use std::sync::Arc;

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::cholesky::{CholeskyFactor, JitterPolicy};
use crate::error::{GpError, Result, ensure_finite, ensure_finite_matrix, ensure_non_negative};
use crate::kernel::SquaredExponential;

/// ln(2π).
pub const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Predictive mean and variance at a batch of test inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Predictive means, one per test input.
    pub mean: Vec<f64>,
    /// Predictive variances, one per test input (never negative).
    pub variance: Vec<f64>,
}

/// Gradient of the log marginal likelihood with respect to the natural hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LmlGradient {
    /// ∂ log p / ∂s².
    pub variance: f64,
    /// ∂ log p / ∂l_d.
    pub lengthscales: Vec<f64>,
    /// ∂ log p / ∂σ².
    pub noise_variance: f64,
}

/// Validates a training set against a kernel: non-empty, consistent sizes, finite values.
pub fn validate_training_set(
    x: MatRef<'_, f64>,
    y: &[f64],
    kernel: &SquaredExponential,
) -> Result<()> {
    if x.nrows() == 0 {
        return Err(GpError::EmptyTrainingSet {
            what: "the training inputs".into(),
        });
    }
    if y.len() != x.nrows() {
        return Err(GpError::DimensionMismatch {
            what: "training targets against training inputs".into(),
            expected: x.nrows(),
            found: y.len(),
        });
    }
    if x.ncols() != kernel.n_dims() {
        return Err(GpError::DimensionMismatch {
            what: "training input dimensions against kernel length scales".into(),
            expected: kernel.n_dims(),
            found: x.ncols(),
        });
    }
    ensure_finite_matrix("training inputs", x)?;
    ensure_finite("training targets", y)
}

/// A GP conditioned on a training set: the Cholesky factor and α = C⁻¹y are kept.
///
/// The inputs, C and its factor are shared between clones and with [`ExactGp::with_targets`]:
/// conditioning the same GP on new targets costs one O(N²) solve.
#[derive(Debug, Clone)]
pub struct ExactGp {
    kernel: SquaredExponential,
    noise_variance: f64,
    x: Arc<Mat<f64>>,
    y: Vec<f64>,
    /// The lower triangle of C = K + σ²I (without jitter; the strictly upper part is zero); the
    /// gradient reads K off it.
    covariance: Arc<Mat<f64>>,
    factor: Arc<CholeskyFactor>,
    alpha: Vec<f64>,
}

impl ExactGp {
    /// Conditions the GP with `kernel` and noise variance `noise_variance` (≥ 0) on (x, y).
    ///
    /// ```
    /// use gp_core::{ExactGp, JitterPolicy, SquaredExponential, matrix_from_rows};
    /// let x = matrix_from_rows(&[vec![0.0], vec![1.0], vec![2.0]]).unwrap();
    /// let gp = ExactGp::fit(x.as_ref(), &[0.0, 1.0, 0.0],
    ///     SquaredExponential::new(1.0, vec![1.0]).unwrap(), 1e-6, &JitterPolicy::default()).unwrap();
    /// let p = gp.predict(x.as_ref()).unwrap();
    /// assert!((p.mean[1] - 1.0).abs() < 1e-4);
    /// ```
    pub fn fit(
        x: MatRef<'_, f64>,
        y: &[f64],
        kernel: SquaredExponential,
        noise_variance: f64,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        validate_training_set(x, y, &kernel)?;
        ensure_non_negative("noise variance", noise_variance)?;
        let x = x.to_owned();
        // Only the lower triangle of C is ever read (the factorisation and the gradient).
        let mut c = kernel.gram_lower_unchecked(x.as_ref());
        for i in 0..c.nrows() {
            c[(i, i)] += noise_variance;
        }
        let factor = CholeskyFactor::new(c.as_ref(), jitter)?;
        let alpha = factor.solve_vec(y);
        Ok(Self {
            kernel,
            noise_variance,
            x: Arc::new(x),
            y: y.to_vec(),
            covariance: Arc::new(c),
            factor: Arc::new(factor),
            alpha,
        })
    }

    /// The same GP (inputs, kernel, noise, factor) conditioned on other targets: α = C⁻¹y by
    /// two triangular solves, no refactorisation.
    pub fn with_targets(&self, y: &[f64]) -> Result<Self> {
        if y.len() != self.y.len() {
            return Err(GpError::DimensionMismatch {
                what: "new training targets against training inputs".into(),
                expected: self.y.len(),
                found: y.len(),
            });
        }
        ensure_finite("training targets", y)?;
        Ok(Self {
            y: y.to_vec(),
            alpha: self.factor.solve_vec(y),
            ..self.clone()
        })
    }

    /// The kernel.
    pub fn kernel(&self) -> &SquaredExponential {
        &self.kernel
    }

    /// The noise variance σ² (without jitter).
    pub fn noise_variance(&self) -> f64 {
        self.noise_variance
    }

    /// The absolute jitter the Cholesky factorisation needed (0 when none).
    pub fn jitter(&self) -> f64 {
        self.factor.jitter()
    }

    /// The training inputs.
    pub fn inputs(&self) -> MatRef<'_, f64> {
        Mat::as_ref(&self.x)
    }

    /// The training targets.
    pub fn targets(&self) -> &[f64] {
        &self.y
    }

    /// α = C⁻¹ y.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// The Cholesky factor of C (jitter included).
    pub fn factor(&self) -> &CholeskyFactor {
        &self.factor
    }

    /// Latent predictive mean and variance at the rows of `x_star`.
    pub fn predict(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        let k_star = self.kernel.cross(Mat::as_ref(&self.x), x_star)?; // n × m
        let m = x_star.nrows();
        let mut mean = vec![0.0; m];
        for (j, mj) in mean.iter_mut().enumerate() {
            *mj = dot(k_star.col_as_slice(j), &self.alpha);
        }
        let mut v = k_star;
        self.factor.solve_lower_in_place(v.as_mut());
        let s2 = self.kernel.diag();
        let variance = (0..m)
            .map(|j| {
                let c = v.col_as_slice(j);
                // The exact value is ≥ 0; round-off can push it a hair below.
                (s2 - dot(c, c)).max(0.0)
            })
            .collect();
        Ok(Prediction { mean, variance })
    }

    /// Predictive distribution of a noisy observation y* (latent variance + σ²).
    pub fn predict_noisy(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        let mut p = self.predict(x_star)?;
        for v in &mut p.variance {
            *v += self.noise_variance;
        }
        Ok(p)
    }

    /// log p(y | X, θ).
    pub fn log_marginal_likelihood(&self) -> f64 {
        let n = self.y.len() as f64;
        -0.5 * dot(&self.y, &self.alpha) - 0.5 * self.factor.log_det() - 0.5 * n * LN_2PI
    }

    /// ∂ log p(y) / ∂θ for θ = (s², l_1..l_D, σ²), using C⁻¹ (an O(N³) step).
    pub fn gradient(&self) -> LmlGradient {
        let c_inv = self.factor.inverse();
        se_gradient(
            Mat::as_ref(&self.x),
            &self.kernel,
            Mat::as_ref(&self.covariance),
            &self.alpha,
            c_inv.as_ref(),
        )
    }
}

/// ½ tr((ααᵀ − C⁻¹) ∂C/∂θ) for the SE-ARD kernel plus white noise, given K (only its strictly
/// lower triangle is read: the diagonal is s², so C may be passed in its place), α and C⁻¹.
///
/// Only the lower triangle is visited: Q = ααᵀ − C⁻¹ and every ∂C/∂θ are symmetric.
pub fn se_gradient(
    x: MatRef<'_, f64>,
    kernel: &SquaredExponential,
    gram: MatRef<'_, f64>,
    alpha: &[f64],
    c_inv: MatRef<'_, f64>,
) -> LmlGradient {
    let n = x.nrows();
    let dims = kernel.n_dims();
    let mut g_var = 0.0;
    let mut g_l = vec![0.0; dims];
    let mut g_noise = 0.0;
    let mut qk = vec![0.0; n];
    let (mut c_buf, mut k_buf) = (Vec::new(), Vec::new());
    let cols: Vec<Vec<f64>> = (0..dims)
        .map(|d| (0..n).map(|i| x[(i, d)]).collect())
        .collect();
    crate::simd::dispatch(
        #[inline(always)]
        || {
            for j in 0..n {
                let q_jj = alpha[j] * alpha[j] - c_inv[(j, j)];
                g_noise += q_jj;
                g_var += q_jj * kernel.variance();
                // Off-diagonal entries below the diagonal count twice.
                let lo = j + 1;
                let col_sum = crate::reduce::q_times_k(
                    &mut qk[lo..],
                    &alpha[lo..],
                    alpha[j],
                    1.0,
                    &column(c_inv, j, &mut c_buf)[lo..],
                    &column(gram, j, &mut k_buf)[lo..],
                );
                g_var += 2.0 * col_sum;
                for (d, col) in cols.iter().enumerate() {
                    g_l[d] += 2.0 * crate::reduce::weighted_sq_dev(&qk[lo..], &col[lo..], col[j]);
                }
            }
        },
    );
    let s2 = kernel.variance();
    LmlGradient {
        variance: 0.5 * g_var / s2,
        lengthscales: g_l
            .iter()
            .zip(kernel.lengthscales())
            .map(|(g, l)| 0.5 * g / (l * l * l))
            .collect(),
        noise_variance: 0.5 * g_noise,
    }
}

/// Column j of `m` as a slice: borrowed when `m` is column-major (every matrix this crate
/// builds), else copied into `buf`.
fn column<'a>(m: MatRef<'a, f64>, j: usize, buf: &'a mut Vec<f64>) -> &'a [f64] {
    match m.col(j).try_as_col_major() {
        Some(c) => c.as_slice(),
        None => {
            buf.clear();
            buf.extend(m.col(j).iter().copied());
            buf
        }
    }
}

/// Log marginal likelihood and its gradient in one call, without keeping the fitted model.
pub fn log_marginal_likelihood_and_gradient(
    x: MatRef<'_, f64>,
    y: &[f64],
    kernel: &SquaredExponential,
    noise_variance: f64,
    jitter: &JitterPolicy,
) -> Result<(f64, LmlGradient)> {
    let gp = ExactGp::fit(x, y, kernel.clone(), noise_variance, jitter)?;
    Ok((gp.log_marginal_likelihood(), gp.gradient()))
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
