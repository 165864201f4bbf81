//! The squared-exponential ARD kernel
//!
//! k(x, x') = s² exp(−½ Σ_d (x_d − x'_d)² / l_d²)
//!
//! Inputs are matrices with one sample per row and one input dimension per column. Distances are
//! accumulated dimension by dimension (never through ‖a‖² + ‖b‖² − 2aᵀb), because near-duplicate
//! inputs are the normal case for deterministic dynamics and the expanded form cancels badly there.

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result, ensure_finite_matrix, ensure_positive};
use crate::fastmath::se_from_sq_dist;

/// The squared-exponential kernel with automatic relevance determination (one length scale per
/// input dimension).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SquaredExponential {
    variance: f64,
    lengthscales: Vec<f64>,
}

impl SquaredExponential {
    /// A kernel with signal variance `variance` (s²) and the given length scales.
    ///
    /// Every value must be finite and strictly positive, and there must be at least one length
    /// scale.
    pub fn new(variance: f64, lengthscales: Vec<f64>) -> Result<Self> {
        ensure_positive("signal variance", variance)?;
        if lengthscales.is_empty() {
            return Err(GpError::InvalidConfig(
                "a kernel needs at least one length scale".into(),
            ));
        }
        for (d, &l) in lengthscales.iter().enumerate() {
            ensure_positive(&format!("lengthscale[{d}]"), l)?;
        }
        Ok(Self {
            variance,
            lengthscales,
        })
    }

    /// A kernel of unit signal variance, as used inside the fleet kernel where G carries the scale.
    pub fn unit(lengthscales: Vec<f64>) -> Result<Self> {
        Self::new(1.0, lengthscales)
    }

    /// Signal variance s².
    pub fn variance(&self) -> f64 {
        self.variance
    }

    /// Length scales l_d.
    pub fn lengthscales(&self) -> &[f64] {
        &self.lengthscales
    }

    /// Number of input dimensions.
    pub fn n_dims(&self) -> usize {
        self.lengthscales.len()
    }

    fn check_inputs(&self, what: &str, x: MatRef<'_, f64>) -> Result<()> {
        if x.ncols() != self.n_dims() {
            return Err(GpError::DimensionMismatch {
                what: format!("{what}: input dimensions against kernel length scales"),
                expected: self.n_dims(),
                found: x.ncols(),
            });
        }
        ensure_finite_matrix(what, x)
    }

    /// The Gram matrix K(X, X).
    pub fn gram(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>> {
        self.check_inputs("inputs", x)?;
        Ok(self.gram_unchecked(x))
    }

    /// K(X, X) without validation. Only the lower triangle is evaluated and then mirrored, so the
    /// result is exactly symmetric.
    pub fn gram_unchecked(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        let mut k = self.gram_lower_unchecked(x);
        let n = k.nrows();
        for j in 0..n {
            for i in 0..j {
                k[(i, j)] = k[(j, i)];
            }
        }
        k
    }

    /// The lower triangle (diagonal included) of K(X, X) without validation; the strictly upper
    /// part is zero. For consumers that read one triangle only (Cholesky factorisations, the
    /// likelihood gradient): mirroring is a strided pass over the whole matrix.
    pub fn gram_lower_unchecked(&self, x: MatRef<'_, f64>) -> Mat<f64> {
        let mut k = scaled_sq_dist_lower(x, &self.lengthscales);
        for j in 0..k.nrows() {
            se_from_sq_dist(&mut k.col_as_slice_mut(j)[j..], self.variance);
        }
        k
    }

    /// The cross-covariance K(A, B): `a.nrows() × b.nrows()`.
    pub fn cross(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<Mat<f64>> {
        self.check_inputs("first inputs", a)?;
        self.check_inputs("second inputs", b)?;
        Ok(self.cross_unchecked(a, b))
    }

    /// K(A, B) without validation; the caller guarantees matching, finite inputs.
    pub fn cross_unchecked(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
        let mut k = scaled_sq_dist(a, b, &self.lengthscales);
        for j in 0..k.ncols() {
            se_from_sq_dist(k.col_as_slice_mut(j), self.variance);
        }
        k
    }

    /// Prior variance k(x, x) = s² at every input.
    pub fn diag(&self) -> f64 {
        self.variance
    }

    /// ∂K(X,X)/∂θ for θ = (s², l_1, …, l_D), in that order.
    ///
    /// ∂K/∂s² = K/s² and ∂K/∂l_d = K ∘ (x_d − x'_d)² / l_d³. The likelihood gradient does not build
    /// these matrices (it accumulates the traces directly); they are here for users and tests.
    pub fn gram_derivatives(&self, x: MatRef<'_, f64>) -> Result<Vec<Mat<f64>>> {
        let k = self.gram(x)?;
        let n = x.nrows();
        let mut out = Vec::with_capacity(1 + self.n_dims());
        out.push(Mat::from_fn(n, n, |i, j| k[(i, j)] / self.variance));
        for (d, &l) in self.lengthscales.iter().enumerate() {
            let l3 = l * l * l;
            out.push(Mat::from_fn(n, n, |i, j| {
                let r = x[(i, d)] - x[(j, d)];
                k[(i, j)] * r * r / l3
            }));
        }
        Ok(out)
    }
}

/// Σ_d (a_id − b_jd)² / l_d² for every pair of rows, accumulated per dimension.
pub fn scaled_sq_dist(a: MatRef<'_, f64>, b: MatRef<'_, f64>, lengthscales: &[f64]) -> Mat<f64> {
    crate::simd::dispatch(
        #[inline(always)]
        || {
            let (na, nb) = (a.nrows(), b.nrows());
            let mut out = Mat::<f64>::zeros(na, nb);
            let mut col_a = vec![0.0; na];
            for (d, &l) in lengthscales.iter().enumerate() {
                let inv_l = 1.0 / l;
                for (i, c) in col_a.iter_mut().enumerate() {
                    *c = a[(i, d)] * inv_l;
                }
                for j in 0..nb {
                    let bj = b[(j, d)] * inv_l;
                    for (o, &ai) in out.col_as_slice_mut(j).iter_mut().zip(&col_a) {
                        let r = ai - bj;
                        *o += r * r;
                    }
                }
            }
            out
        },
    )
}

/// The lower triangle (diagonal included) of [`scaled_sq_dist`]`(x, x)`; the upper part is zero.
pub fn scaled_sq_dist_lower(x: MatRef<'_, f64>, lengthscales: &[f64]) -> Mat<f64> {
    crate::simd::dispatch(
        #[inline(always)]
        || {
            let n = x.nrows();
            let mut out = Mat::<f64>::zeros(n, n);
            let mut col = vec![0.0; n];
            for (d, &l) in lengthscales.iter().enumerate() {
                let inv_l = 1.0 / l;
                for (i, c) in col.iter_mut().enumerate() {
                    *c = x[(i, d)] * inv_l;
                }
                for j in 0..n {
                    let xj = col[j];
                    for (o, &xi) in out.col_as_slice_mut(j)[j..].iter_mut().zip(&col[j..]) {
                        let r = xi - xj;
                        *o += r * r;
                    }
                }
            }
            out
        },
    )
}

/// Builds an `n × d` input matrix from rows, checking that all rows have the same length and
/// every value is finite.
pub fn matrix_from_rows(rows: &[Vec<f64>]) -> Result<Mat<f64>> {
    let ncols = rows.first().map_or(0, Vec::len);
    for (i, r) in rows.iter().enumerate() {
        if r.len() != ncols {
            return Err(GpError::DimensionMismatch {
                what: format!("length of row {i}"),
                expected: ncols,
                found: r.len(),
            });
        }
    }
    let m = Mat::from_fn(rows.len(), ncols, |i, j| rows[i][j]);
    ensure_finite_matrix("rows", m.as_ref())?;
    Ok(m)
}
