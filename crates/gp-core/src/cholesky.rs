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
        if let Ok(llt) = a.llt(Side::Lower)
            && factor_is_finite(llt.L())
        {
            return Ok(Self { llt, jitter: 0.0 });
        }
        let mean_diag = (0..n).map(|i| a[(i, i)]).sum::<f64>() / n.max(1) as f64;
        let fail = |last| GpError::CholeskyFailed {
            size: n,
            last_jitter: last,
            max_relative: policy.max,
        };
        if !(mean_diag.is_finite() && mean_diag > 0.0) || policy.max == 0.0 {
            return Err(fail(0.0));
        }
        let mut eps = policy.initial;
        let mut work = a.to_owned();
        let mut last = 0.0;
        while eps <= policy.max * (1.0 + 1e-12) {
            let jitter = eps * mean_diag;
            for i in 0..n {
                work[(i, i)] = a[(i, i)] + jitter;
            }
            last = jitter;
            if let Ok(llt) = work.llt(Side::Lower)
                && factor_is_finite(llt.L())
            {
                return Ok(Self { llt, jitter });
            }
            eps *= policy.factor;
        }
        Err(fail(last))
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
