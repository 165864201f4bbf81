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

use faer::prelude::ReborrowMut;
use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::cholesky::{CholeskyFactor, JitterPolicy};
use crate::error::{GpError, Result, ensure_finite, ensure_finite_matrix, ensure_non_negative};
use crate::fastmath::se_from_sq_dist;
use crate::kernel::{ScaledInputs, SquaredExponential};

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
/// The inputs and the factor are shared between clones and with [`ExactGp::with_targets`]:
/// conditioning the same GP on new targets costs one O(N²) solve. The factor is the only N × N
/// matrix held (8N² bytes: 800 MB at N = 10,000); C itself is not kept, the gradient recomputes
/// K a column at a time.
#[derive(Debug, Clone)]
pub struct ExactGp {
    kernel: SquaredExponential,
    noise_variance: f64,
    x: Arc<Mat<f64>>,
    y: Vec<f64>,
    factor: Arc<CholeskyFactor>,
    alpha: Vec<f64>,
}

/// Columns of C⁻¹ per block of the gradient: wide enough for faer's triangular solves to run at
/// matrix-multiply speed, small beside an N × N matrix (20 MB at N = 10,000).
const INVERSE_BLOCK_WIDTH: usize = 256;

/// Up to this many points the gradient takes C⁻¹ from one dense inverse (two N × N matrices,
/// 256 MB at the limit), which gives the numbers fits have always had; beyond, blocks of
/// [`INVERSE_BLOCK_WIDTH`] columns keep the memory at one N × N matrix.
const DENSE_INVERSE_MAX: usize = 4096;

impl ExactGp {
    /// Conditions the GP with `kernel` and noise variance `noise_variance` (≥ 0) on (x, y).
    ///
    /// Allocates one N × N matrix, in which C is built and factorised in place;
    /// [`GpError::Allocation`] (naming the size) when it cannot be had.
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
        // Only the lower triangle of C is read by the factorisation; a jittered retry rebuilds
        // it in the same buffer.
        let factor = CholeskyFactor::factor_with(x.nrows(), jitter, |mut c| {
            kernel.gram_lower_into(x.as_ref(), c.rb_mut());
            for i in 0..c.nrows() {
                c[(i, i)] += noise_variance;
            }
        })?;
        let alpha = factor.solve_vec(y);
        check_quadratic_form(y, &alpha)?;
        Ok(Self {
            kernel,
            noise_variance,
            x: Arc::new(x),
            y: y.to_vec(),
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
        let alpha = self.factor.solve_vec(y);
        check_quadratic_form(y, &alpha)?;
        Ok(Self {
            y: y.to_vec(),
            alpha,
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
    ///
    /// Up to 4,096 points C⁻¹ is faer's dense inverse. Beyond, it is formed a block of columns
    /// at a time from the factor ([`CholeskyFactor::for_each_inverse_block`]) and K a column at
    /// a time from the inputs, so the only memory beyond the GP itself is an N × 256 block
    /// (equal to the dense result to round-off); [`GpError::Allocation`] when even that cannot
    /// be had.
    pub fn gradient(&self) -> Result<LmlGradient> {
        if self.x.nrows() <= DENSE_INVERSE_MAX {
            self.gradient_dense_inverse()
        } else {
            self.gradient_in_blocks(INVERSE_BLOCK_WIDTH)
        }
    }

    /// [`ExactGp::gradient`] with C⁻¹ from faer's dense inverse: the numbers every fit up to
    /// [`DENSE_INVERSE_MAX`] points has always seen (the blocks agree to round-off, not bits).
    fn gradient_dense_inverse(&self) -> Result<LmlGradient> {
        let c_inv = self.factor.inverse()?;
        let mut sums = self.gradient_sums();
        sums.add_block(0, c_inv.as_ref());
        Ok(sums.finish(&self.kernel))
    }

    /// [`ExactGp::gradient`] with blocks of `width` columns of C⁻¹ (the result does not depend
    /// on it beyond round-off; tests use narrow blocks to cross block boundaries).
    pub(crate) fn gradient_in_blocks(&self, width: usize) -> Result<LmlGradient> {
        let mut sums = self.gradient_sums();
        self.factor
            .for_each_inverse_block(width, |j0, block| sums.add_block(j0, block))?;
        Ok(sums.finish(&self.kernel))
    }

    fn gradient_sums(&self) -> BlockSums<'_> {
        let x = Mat::as_ref(&self.x);
        BlockSums {
            gp: self,
            scaled: ScaledInputs::new(x, self.kernel.lengthscales()),
            sums: SeGradientSums::new(x),
            k_col: vec![0.0; x.nrows()],
            c_buf: Vec::new(),
        }
    }
}

/// The gradient's sums fed columns of C⁻¹ a block at a time, with K recomputed a column at a
/// time from the inputs (the same bits as the kernel matrix).
struct BlockSums<'a> {
    gp: &'a ExactGp,
    scaled: ScaledInputs,
    sums: SeGradientSums,
    k_col: Vec<f64>,
    c_buf: Vec<f64>,
}

impl BlockSums<'_> {
    /// Adds columns j0.. of C⁻¹, `block` holding rows j0.. of them.
    fn add_block(&mut self, j0: usize, block: MatRef<'_, f64>) {
        let s2 = self.gp.kernel.variance();
        let alpha = &self.gp.alpha;
        crate::simd::dispatch(
            #[inline(always)]
            || {
                for b in 0..block.ncols() {
                    let j = j0 + b;
                    // Rows j.. of column j of C⁻¹ and of K (K_jj = s² is not needed).
                    let c_inv = &column(block, b, &mut self.c_buf)[b..];
                    let k = &mut self.k_col[j..];
                    self.scaled.sq_dist_column(j, k);
                    se_from_sq_dist(&mut k[1..], s2);
                    self.sums.add_column(j, alpha, s2, c_inv, &k[1..]);
                }
            },
        )
    }

    fn finish(self, kernel: &SquaredExponential) -> LmlGradient {
        self.sums.finish(kernel)
    }
}

/// The running sums of ½ tr(Q ∂C/∂θ), Q = ααᵀ − C⁻¹, fed the lower triangle one column at a
/// time, in column order (so that every way of producing the columns adds in the same order).
struct SeGradientSums {
    /// Input columns, one per dimension.
    cols: Vec<Vec<f64>>,
    /// Q ∘ K below the diagonal of the current column.
    qk: Vec<f64>,
    g_var: f64,
    g_l: Vec<f64>,
    g_noise: f64,
}

impl SeGradientSums {
    fn new(x: MatRef<'_, f64>) -> Self {
        let n = x.nrows();
        Self {
            cols: (0..x.ncols())
                .map(|d| (0..n).map(|i| x[(i, d)]).collect())
                .collect(),
            qk: vec![0.0; n],
            g_var: 0.0,
            g_l: vec![0.0; x.ncols()],
            g_noise: 0.0,
        }
    }

    /// Adds column j: `c_inv` holds C⁻¹[j.., j] (diagonal first), `k` holds K[j+1.., j].
    #[inline(always)]
    fn add_column(&mut self, j: usize, alpha: &[f64], s2: f64, c_inv: &[f64], k: &[f64]) {
        let q_jj = alpha[j] * alpha[j] - c_inv[0];
        self.g_noise += q_jj;
        self.g_var += q_jj * s2;
        // Off-diagonal entries below the diagonal count twice.
        let lo = j + 1;
        let col_sum = crate::reduce::q_times_k(
            &mut self.qk[lo..],
            &alpha[lo..],
            alpha[j],
            1.0,
            &c_inv[1..],
            k,
        );
        self.g_var += 2.0 * col_sum;
        for (d, col) in self.cols.iter().enumerate() {
            self.g_l[d] += 2.0 * crate::reduce::weighted_sq_dev(&self.qk[lo..], &col[lo..], col[j]);
        }
    }

    fn finish(self, kernel: &SquaredExponential) -> LmlGradient {
        let s2 = kernel.variance();
        LmlGradient {
            variance: 0.5 * self.g_var / s2,
            lengthscales: self
                .g_l
                .iter()
                .zip(kernel.lengthscales())
                .map(|(g, l)| 0.5 * g / (l * l * l))
                .collect(),
            noise_variance: 0.5 * self.g_noise,
        }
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
///
/// Memory: one N × N matrix (C, factorised in place) and an N × 256 block of C⁻¹.
pub fn log_marginal_likelihood_and_gradient(
    x: MatRef<'_, f64>,
    y: &[f64],
    kernel: &SquaredExponential,
    noise_variance: f64,
    jitter: &JitterPolicy,
) -> Result<(f64, LmlGradient)> {
    let gp = ExactGp::fit(x, y, kernel.clone(), noise_variance, jitter)?;
    Ok((gp.log_marginal_likelihood(), gp.gradient()?))
}

/// Σ_i a_i b_i as one serial sum in index order (the dot product every crate of the workspace
/// uses where its bits matter).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// yᵀC⁻¹y ≥ 0 for every positive-definite C: a negative or non-finite value means the factor
/// is numerically singular (its pivots at round-off), and nothing computed from it can be trusted.
fn check_quadratic_form(y: &[f64], alpha: &[f64]) -> Result<()> {
    let q = dot(y, alpha);
    if q.is_finite() && q >= 0.0 {
        Ok(())
    } else {
        Err(GpError::NumericallySingular {
            size: y.len(),
            quadratic_form: q,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_negative_or_non_finite_quadratic_form_is_a_singular_factor() {
        assert!(check_quadratic_form(&[1.0, 2.0], &[0.5, 0.25]).is_ok());
        for alpha in [[-1.0, 0.0], [f64::NAN, 0.0], [f64::INFINITY, 0.0]] {
            match check_quadratic_form(&[1.0, 2.0], &alpha) {
                Err(GpError::NumericallySingular { size: 2, .. }) => {}
                other => panic!("{alpha:?}: {other:?}"),
            }
        }
    }
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// ½ tr((ααᵀ − C⁻¹) ∂C/∂θ) for the SE-ARD kernel plus white noise, given K (only its strictly
    /// lower triangle is read: the diagonal is s², so C may be passed in its place), α and C⁻¹.
    ///
    /// Only the lower triangle is visited: Q = ααᵀ − C⁻¹ and every ∂C/∂θ are symmetric.
    /// What `ExactGp::gradient` computed before it went blockwise, kept as a reference.
    fn se_gradient(
        x: MatRef<'_, f64>,
        kernel: &SquaredExponential,
        gram: MatRef<'_, f64>,
        alpha: &[f64],
        c_inv: MatRef<'_, f64>,
    ) -> LmlGradient {
        let n = x.nrows();
        let s2 = kernel.variance();
        let mut sums = SeGradientSums::new(x);
        let (mut c_buf, mut k_buf) = (Vec::new(), Vec::new());
        crate::simd::dispatch(
            #[inline(always)]
            || {
                for j in 0..n {
                    let c_col = &column(c_inv, j, &mut c_buf)[j..];
                    let k_col = &column(gram, j, &mut k_buf)[j + 1..];
                    sums.add_column(j, alpha, s2, c_col, k_col);
                }
            },
        );
        sums.finish(kernel)
    }

    /// A random SE-ARD problem: inputs in [−2, 2]^D, smooth targets plus noise.
    fn problem(seed: u64, n: usize, dims: usize) -> (Mat<f64>, Vec<f64>, SquaredExponential, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x = Mat::from_fn(n, dims, |_, _| rng.random::<f64>() * 4.0 - 2.0);
        let y = (0..n)
            .map(|i| {
                (0..dims).map(|d| (1.5 * x[(i, d)]).sin()).sum::<f64>() + 0.1 * rng.random::<f64>()
            })
            .collect();
        let ls = (0..dims).map(|_| 0.3 + 1.5 * rng.random::<f64>()).collect();
        let kernel = SquaredExponential::new(0.5 + rng.random::<f64>(), ls).unwrap();
        let noise = 10f64.powf(-3.0 * rng.random::<f64>() - 1.0);
        (x, y, kernel, noise)
    }

    /// ½ Σ_ij (α_i α_j − C⁻¹_ij) ∂C_ij/∂θ straight from the dense matrices (∂K from
    /// [`SquaredExponential::gram_derivatives`], C⁻¹ from faer's inverse), with ½ Σ_ij |terms|
    /// per parameter: the size round-off is relative to, since the sums cancel.
    fn dense_gradient(gp: &ExactGp) -> (Vec<f64>, Vec<f64>) {
        let x = gp.inputs();
        let n = x.nrows();
        let c_inv = gp.factor().inverse().unwrap();
        let mut dc = gp.kernel().gram_derivatives(x).unwrap();
        dc.push(Mat::identity(n, n));
        let a = gp.alpha();
        let (mut g, mut scale) = (vec![0.0; dc.len()], vec![0.0; dc.len()]);
        for (p, d) in dc.iter().enumerate() {
            for j in 0..n {
                for i in 0..n {
                    let t = (a[i] * a[j] - c_inv[(i, j)]) * d[(i, j)];
                    g[p] += 0.5 * t;
                    scale[p] += 0.5 * t.abs();
                }
            }
        }
        (g, scale)
    }

    fn flat(g: &LmlGradient) -> Vec<f64> {
        let mut v = vec![g.variance];
        v.extend(&g.lengthscales);
        v.push(g.noise_variance);
        v
    }

    /// The gradient from blocks of C⁻¹ and recomputed K against the dense formula and against
    /// [`se_gradient`] on the full inverse (what `ExactGp::gradient` computed before it went
    /// blockwise), across block widths that do and do not divide N. The sums agree to 1e-12 of
    /// the sum of their terms' magnitudes (round-off; a single small component can differ more
    /// relative to itself where its terms cancel).
    #[test]
    fn blockwise_gradient_agrees_with_the_dense_formulas() {
        for seed in 0..10u64 {
            let n = [1, 2, 7, 50, 129, 300, 513][seed as usize % 7];
            let dims = 1 + seed as usize % 3;
            let (x, y, kernel, noise) = problem(seed, n, dims);
            let gp = ExactGp::fit(
                x.as_ref(),
                &y,
                kernel.clone(),
                noise,
                &JitterPolicy::default(),
            )
            .unwrap();
            let (dense, scale) = dense_gradient(&gp);
            let gram = kernel.gram_lower_unchecked(x.as_ref()).unwrap();
            let full = flat(&se_gradient(
                x.as_ref(),
                &kernel,
                gram.as_ref(),
                gp.alpha(),
                gp.factor().inverse().unwrap().as_ref(),
            ));
            for width in [1, 3, 64, INVERSE_BLOCK_WIDTH] {
                let blocks = flat(&gp.gradient_in_blocks(width).unwrap());
                for p in 0..blocks.len() {
                    for (what, reference) in [("dense", dense[p]), ("full inverse", full[p])] {
                        assert!(
                            (blocks[p] - reference).abs() <= 1e-12 * scale[p],
                            "n {n}, D {dims}, width {width}, parameter {p}: {} against {what} {}",
                            blocks[p],
                            reference
                        );
                    }
                }
            }
            // Up to DENSE_INVERSE_MAX points the gradient is the full-inverse one, bit for bit.
            assert_eq!(flat(&gp.gradient().unwrap()), full, "n {n}, D {dims}");
        }
    }

    /// The factor built in place is faer's `Llt` of C bit for bit, jitter retries included, so
    /// α and the log likelihood are exactly what they were with a separate copy of C.
    #[test]
    fn factor_in_place_is_bit_identical_to_faer_llt() {
        use faer::Side;
        use faer::linalg::solvers::Llt;
        for (seed, n, noise) in [(1, 40, 1e-2), (2, 300, 1e-3), (3, 200, 0.0)] {
            let (mut x, y, kernel, _) = problem(seed, n, 1);
            if noise == 0.0 {
                // Duplicated inputs without noise: singular, so jitter is needed.
                for i in 0..n / 2 {
                    x[(n / 2 + i, 0)] = x[(i, 0)];
                }
            }
            let gp = ExactGp::fit(
                x.as_ref(),
                &y,
                kernel.clone(),
                noise,
                &JitterPolicy::default(),
            )
            .unwrap();
            assert_eq!(noise == 0.0, gp.jitter() > 0.0);
            let mut c = kernel.gram_unchecked(x.as_ref()).unwrap();
            for i in 0..n {
                c[(i, i)] += noise + gp.jitter();
            }
            let llt = Llt::new(c.as_ref(), Side::Lower).unwrap();
            for j in 0..n {
                for i in 0..n {
                    assert_eq!(gp.factor().l()[(i, j)].to_bits(), llt.L()[(i, j)].to_bits());
                }
            }
        }
    }

    /// An N × N matrix no machine can hold is refused with the typed error before anything is
    /// allocated or written: 10⁷ points need 800 TB, beyond the 128 TB a Linux process can
    /// address, so the request fails even where the system overcommits memory.
    #[test]
    fn impossible_training_sets_get_the_allocation_error() {
        let n = 10_000_000;
        let x = Mat::from_fn(n, 1, |i, _| i as f64);
        let y = vec![0.0; n];
        let kernel = SquaredExponential::new(1.0, vec![1.0]).unwrap();
        let started = std::time::Instant::now();
        let err = log_marginal_likelihood_and_gradient(
            x.as_ref(),
            &y,
            &kernel,
            0.1,
            &JitterPolicy::default(),
        )
        .unwrap_err();
        let GpError::Allocation {
            rows, cols, bytes, ..
        } = &err
        else {
            panic!("expected an allocation error, got {err:?}");
        };
        assert_eq!((*rows, *cols, *bytes), (n, n, 800_000_000_000_000));
        assert!(err.to_string().contains("800.0 TB"), "{err}");
        assert!(started.elapsed().as_secs() < 10);
    }
}
