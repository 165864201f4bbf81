//! Cholesky factorisation with a jitter policy.
//!
//! With a noise variance of 1e-8 on deterministic dynamics, C = K + σ²I is numerically singular
//! as soon as two inputs are close. The policy: try C itself; on failure add ε·mean(diag C) to
//! the diagonal with ε = 1e-10, multiplying ε by 10 on each retry up to a bound (1e-4 by
//! default); report the jitter that was used; beyond the bound return
//! [`GpError::CholeskyFailed`]. The factorisation never panics and never returns NaN silently.

use faer::linalg::solvers::{DenseSolveCore, Llt, Solve};
use faer::{Mat, MatRef, Side};
use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result};

/// How much diagonal jitter may be added when a Cholesky factorisation fails.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JitterPolicy {
    /// First relative jitter ε (times mean(diag)).
    pub initial: f64,
    /// Factor applied to ε after each failed attempt.
    pub factor: f64,
    /// Largest relative jitter tried.
    pub max: f64,
}

impl Default for JitterPolicy {
    fn default() -> Self {
        Self {
            initial: 1e-10,
            factor: 10.0,
            max: 1e-4,
        }
    }
}

impl JitterPolicy {
    /// A policy that never adds jitter: the factorisation of C itself or an error.
    pub fn none() -> Self {
        Self {
            initial: 0.0,
            factor: 10.0,
            max: 0.0,
        }
    }

    /// Checks that the policy can terminate.
    pub fn validate(&self) -> Result<()> {
        let ok = self.initial.is_finite()
            && self.max.is_finite()
            && self.initial >= 0.0
            && self.max >= 0.0
            && (self.max == 0.0
                || (self.initial > 0.0 && self.factor.is_finite() && self.factor > 1.0));
        if ok {
            Ok(())
        } else {
            Err(GpError::InvalidConfig(format!(
                "jitter policy needs 0 < initial, factor > 1, finite max (or max = 0): {self:?}"
            )))
        }
    }
}

impl JitterPolicy {
    /// The absolute jitters to try, in order, for a matrix whose mean diagonal is `mean_diag`:
    /// 0 first, then ε·mean_diag for ε = initial, initial·factor, … ≤ max. Only 0 when the mean
    /// diagonal is not a positive finite number or the policy allows no jitter.
    pub fn candidates(&self, mean_diag: f64) -> impl Iterator<Item = f64> + use<> {
        let usable =
            mean_diag.is_finite() && mean_diag > 0.0 && self.max > 0.0 && self.initial > 0.0;
        let (initial, factor, max) = (self.initial, self.factor, self.max * (1.0 + 1e-12));
        let mut eps = if usable { initial } else { f64::INFINITY };
        let mut first = true;
        std::iter::from_fn(move || {
            if first {
                first = false;
                return Some(0.0);
            }
            if eps <= max {
                let j = eps * mean_diag;
                eps *= factor;
                Some(j)
            } else {
                None
            }
        })
    }

    /// The error for a matrix of size `size` that failed with jitter `last_jitter`.
    pub fn failure(&self, size: usize, last_jitter: f64) -> GpError {
        GpError::CholeskyFailed {
            size,
            last_jitter,
            max_relative: self.max,
        }
    }
}

/// A Cholesky factor C + jitter·I = L Lᵀ together with the jitter that made it succeed.
#[derive(Debug, Clone)]
pub struct CholeskyFactor {
    llt: Llt<f64>,
    jitter: f64,
}

impl CholeskyFactor {
    /// Factorises the symmetric matrix `a` (its lower triangle is read) under `policy`.
    pub fn new(a: MatRef<'_, f64>, policy: &JitterPolicy) -> Result<Self> {
        policy.validate()?;
        let n = a.nrows();
        if a.ncols() != n {
            return Err(GpError::DimensionMismatch {
                what: "Cholesky of a non-square matrix (columns against rows)".into(),
                expected: n,
                found: a.ncols(),
            });
        }
        let mean_diag = (0..n).map(|i| a[(i, i)]).sum::<f64>() / n.max(1) as f64;
        // The copy for jittered attempts is made only once the plain attempt has failed.
        let mut work: Option<Mat<f64>> = None;
        let mut last = 0.0;
        for jitter in policy.candidates(mean_diag) {
            last = jitter;
            let attempt = if jitter > 0.0 {
                let w = work.get_or_insert_with(|| a.to_owned());
                for i in 0..n {
                    w[(i, i)] = a[(i, i)] + jitter;
                }
                w.llt(Side::Lower)
            } else {
                a.llt(Side::Lower)
            };
            if let Ok(llt) = attempt
                && factor_is_finite(llt.L())
            {
                return Ok(Self { llt, jitter });
            }
        }
        Err(policy.failure(n, last))
    }

    /// Factorises `a` exactly as given (no jitter); None when it is not numerically positive
    /// definite. For solvers that run one jitter loop over several blocks.
    pub fn try_exact(a: MatRef<'_, f64>) -> Option<Self> {
        let llt = a.llt(Side::Lower).ok()?;
        factor_is_finite(llt.L()).then_some(Self { llt, jitter: 0.0 })
    }

    /// Records the jitter that was added to the matrix before [`CholeskyFactor::try_exact`].
    pub fn with_jitter(mut self, jitter: f64) -> Self {
        self.jitter = jitter;
        self
    }

    /// The absolute jitter added to the diagonal (0 when none was needed).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// Size of the factorised matrix.
    pub fn dim(&self) -> usize {
        self.llt.L().nrows()
    }

    /// The lower-triangular factor L.
    pub fn l(&self) -> MatRef<'_, f64> {
        self.llt.L()
    }

    /// log det(C + jitter·I) = 2 Σ log L_ii.
    pub fn log_det(&self) -> f64 {
        let l = self.llt.L();
        2.0 * (0..l.nrows()).map(|i| l[(i, i)].ln()).sum::<f64>()
    }

    /// Solves (L Lᵀ) x = b for a vector.
    pub fn solve_vec(&self, b: &[f64]) -> Vec<f64> {
        let mut m = Mat::from_fn(b.len(), 1, |i, _| b[i]);
        self.llt.solve_in_place(m.as_mut());
        m.col_as_slice(0).to_vec()
    }

    /// Solves (L Lᵀ) X = B in place.
    pub fn solve_in_place(&self, b: faer::MatMut<'_, f64>) {
        self.llt.solve_in_place(b);
    }

    /// Solves Lᵀ X = B in place.
    pub fn solve_lower_transpose_in_place(&self, b: faer::MatMut<'_, f64>) {
        faer::linalg::triangular_solve::solve_upper_triangular_in_place(
            self.llt.L().transpose(),
            b,
            faer::Par::Seq,
        );
    }

    /// Solves L X = B in place (half a solve: used for predictive variances).
    pub fn solve_lower_in_place(&self, b: faer::MatMut<'_, f64>) {
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            self.llt.L(),
            b,
            faer::Par::Seq,
        );
    }

    /// The inverse (L Lᵀ)⁻¹ as a dense symmetric matrix.
    pub fn inverse(&self) -> Mat<f64> {
        self.llt.inverse()
    }
}

fn factor_is_finite(l: MatRef<'_, f64>) -> bool {
    (0..l.nrows()).all(|i| {
        let d = l[(i, i)];
        d.is_finite() && d > 0.0
    }) && (0..l.ncols()).all(|j| (j..l.nrows()).all(|i| l[(i, j)].is_finite()))
}
