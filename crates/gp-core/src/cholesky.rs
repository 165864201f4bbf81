//! Cholesky factorisation with a jitter policy.
//!
//! With a noise variance of 1e-8 on deterministic dynamics, C = K + σ²I is numerically singular
//! as soon as two inputs are close. The policy: try C itself; on failure add ε·mean(diag C) to
//! the diagonal with ε = 1e-10, multiplying ε by 10 on each retry up to a bound (1e-4 by
//! default); report the jitter that was used; beyond the bound return
//! [`GpError::CholeskyFailed`]. The factorisation never panics and never returns NaN silently.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::prelude::{Reborrow, ReborrowMut};
use faer::{Mat, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::alloc::{allocation_error, try_zeros};
use crate::error::{GpError, Result};

/// How much diagonal jitter may be added when a Cholesky factorisation fails.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
///
/// L is kept as one n × n matrix (lower triangle; the strictly upper part is zero), factorised
/// in place: building a factor needs no memory beyond that matrix.
#[derive(Debug, Clone)]
pub struct CholeskyFactor {
    l: Mat<f64>,
    jitter: f64,
}

impl CholeskyFactor {
    /// Factorises the symmetric matrix `a` (its lower triangle is read) under `policy`.
    ///
    /// Needs one n × n matrix besides `a` (the factor); [`GpError::Allocation`] when it cannot
    /// be had.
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
        Self::factor_with(n, policy, |mut w| {
            for j in 0..n {
                for i in j..n {
                    w[(i, j)] = a[(i, j)];
                }
            }
        })
    }

    /// Factorises under `policy` the symmetric `n × n` matrix whose lower triangle (diagonal
    /// included) `fill` writes into the buffer it is given, in that buffer: the only n × n
    /// allocation, and it becomes L.
    ///
    /// A failed attempt overwrites the buffer, so before each jittered retry `fill` is called
    /// again (it must write the whole lower triangle, whatever the buffer holds) and the jitter
    /// is added to its diagonal: rebuilding a kernel matrix costs O(n²) against the O(n³) of a
    /// factorisation, and keeping a copy for the retries would double the memory.
    pub fn factor_with(
        n: usize,
        policy: &JitterPolicy,
        mut fill: impl FnMut(MatMut<'_, f64>),
    ) -> Result<Self> {
        policy.validate()?;
        let mut w = try_zeros(n, n, "a Cholesky factor")?;
        let mut scratch = cholesky_scratch(n)?;
        fill(w.as_mut());
        let mean_diag = (0..n).map(|i| w[(i, i)]).sum::<f64>() / n.max(1) as f64;
        let mut last = 0.0;
        for (attempt, jitter) in policy.candidates(mean_diag).enumerate() {
            last = jitter;
            if attempt > 0 {
                fill(w.as_mut());
            }
            if jitter > 0.0 {
                for i in 0..n {
                    w[(i, i)] += jitter;
                }
            }
            if factor_in_place(w.as_mut(), &mut scratch) {
                return Ok(Self { l: w, jitter });
            }
        }
        Err(policy.failure(n, last))
    }

    /// Factorises `a` exactly as given (no jitter); None when it is not numerically positive
    /// definite. For solvers that run one jitter loop over several blocks.
    pub fn try_exact(a: MatRef<'_, f64>) -> Option<Self> {
        let n = a.nrows();
        let mut l = Mat::<f64>::zeros(n, n);
        l.copy_from_triangular_lower(a);
        let mut scratch = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
            n,
            Par::Seq,
            Default::default(),
        ));
        factor_in_place(l.as_mut(), &mut scratch).then_some(Self { l, jitter: 0.0 })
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
        self.l.nrows()
    }

    /// The lower-triangular factor L.
    pub fn l(&self) -> MatRef<'_, f64> {
        self.l.as_ref()
    }

    /// log det(C + jitter·I) = 2 Σ log L_ii.
    pub fn log_det(&self) -> f64 {
        let l = self.l.as_ref();
        2.0 * (0..l.nrows()).map(|i| l[(i, i)].ln()).sum::<f64>()
    }

    /// Solves (L Lᵀ) x = b for a vector.
    pub fn solve_vec(&self, b: &[f64]) -> Vec<f64> {
        let mut m = Mat::from_fn(b.len(), 1, |i, _| b[i]);
        self.solve_in_place(m.as_mut());
        m.col_as_slice(0).to_vec()
    }

    /// Solves (L Lᵀ) X = B in place.
    pub fn solve_in_place(&self, b: MatMut<'_, f64>) {
        // The LLᵀ solve needs no scratch memory.
        llt::solve::solve_in_place(self.l.as_ref(), b, Par::Seq, MemStack::new(&mut []));
    }

    /// Solves Lᵀ X = B in place.
    pub fn solve_lower_transpose_in_place(&self, b: MatMut<'_, f64>) {
        solve_upper_triangular_in_place(self.l.as_ref().transpose(), b, Par::Seq);
    }

    /// Solves L X = B in place (half a solve: used for predictive variances).
    pub fn solve_lower_in_place(&self, b: MatMut<'_, f64>) {
        solve_lower_triangular_in_place(self.l.as_ref(), b, Par::Seq);
    }

    /// The inverse (L Lᵀ)⁻¹ as a dense symmetric matrix (two n × n matrices: the result and
    /// L⁻¹, both allocated fallibly: [`GpError::Allocation`] when they cannot be had).
    /// [`CholeskyFactor::for_each_inverse_block`] gives the same numbers to round-off a block of
    /// columns at a time.
    pub fn inverse(&self) -> Result<Mat<f64>> {
        let n = self.dim();
        let mut out = try_zeros(n, n, "the inverse covariance C⁻¹")?;
        let mut scratch = MemBuffer::try_new(llt::inverse::inverse_scratch::<f64>(n, Par::Seq))
            .map_err(|_| allocation_error("the scratch space of C⁻¹", n, n))?;
        llt::inverse::inverse(
            out.as_mut(),
            self.l.as_ref(),
            Par::Seq,
            MemStack::new(&mut scratch),
        );
        // The routine writes the lower triangle; mirror it.
        for j in 0..n {
            for i in 0..j {
                out[(i, j)] = out[(j, i)];
            }
        }
        Ok(out)
    }

    /// Calls `f(j0, block)` for consecutive blocks of at most `width` columns of C⁻¹ =
    /// (L Lᵀ)⁻¹, from the first: `block` is C⁻¹[j0.., j0..j0 + w], the rows from j0 down (the
    /// part of those columns on and below the diagonal block; the part above is the transpose
    /// of earlier blocks).
    ///
    /// Each block is two triangular solves with L[j0.., j0..] (rows above j0 of the solution
    /// are not needed because L is lower triangular): n³/3 multiply–adds in all, as for the
    /// dense inverse, but in one `n × width` buffer instead of two n × n matrices.
    /// [`GpError::Allocation`] when that buffer cannot be had.
    pub fn for_each_inverse_block(
        &self,
        width: usize,
        mut f: impl FnMut(usize, MatRef<'_, f64>),
    ) -> Result<()> {
        let n = self.dim();
        let width = width.clamp(1, n.max(1));
        let mut buf = try_zeros(n, width, "a block of columns of the inverse covariance")?;
        let mut j0 = 0;
        while j0 < n {
            let (rows, cols) = (n - j0, width.min(n - j0));
            let mut block = buf.as_mut().submatrix_mut(0, 0, rows, cols);
            block.fill(0.0);
            for k in 0..cols {
                block[(k, k)] = 1.0;
            }
            let l22 = self.l.as_ref().submatrix(j0, j0, rows, rows);
            solve_lower_triangular_in_place(l22, block.rb_mut(), Par::Seq);
            solve_upper_triangular_in_place(l22.transpose(), block.rb_mut(), Par::Seq);
            f(j0, block.rb());
            j0 += cols;
        }
        Ok(())
    }
}

/// faer's scratch space for an n × n Cholesky factorisation (n values).
fn cholesky_scratch(n: usize) -> Result<MemBuffer> {
    let req = llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default());
    MemBuffer::try_new(req).map_err(|_| allocation_error("Cholesky scratch space", n, 1))
}

/// Factorises the lower triangle of `a` in place (faer's blocked left-looking LLᵀ, the routine
/// behind `Llt::new`, sequential so that results never depend on threads) and zeroes the
/// strictly upper part. False when `a` is not numerically positive definite: the contents of
/// `a` are then undefined.
fn factor_in_place(mut a: MatMut<'_, f64>, scratch: &mut MemBuffer) -> bool {
    let max_diag = (0..a.nrows()).map(|i| a[(i, i)]).fold(0.0, f64::max);
    let ok = llt::factor::cholesky_in_place(
        a.rb_mut(),
        Default::default(),
        Par::Seq,
        MemStack::new(scratch),
        Default::default(),
    )
    .is_ok();
    if !ok {
        return false;
    }
    let n = a.nrows();
    for j in 1..n {
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
    factor_is_finite(a.rb()) && pivots_are_sound(a.rb(), max_diag)
}

/// Whether every pivot L_ii² of a factor of an n × n matrix whose largest diagonal entry is
/// `max_diag` stands above rounding: L_ii² > n·ε·max_diag. A matrix that is singular in exact
/// arithmetic (two equal inputs at zero noise) still factorises in floating point, with a pivot
/// of about ε·A_ii made of rounding errors, and gives a log likelihood far beyond any true one
/// (seen: 5.76e17) and a meaningless mean; such a factor is refused, so the jitter policy retries
/// with jitter (reported) or the fit gets a typed error.
pub fn pivots_are_sound(l: MatRef<'_, f64>, max_diag: f64) -> bool {
    let tol = l.nrows() as f64 * f64::EPSILON * max_diag;
    (0..l.nrows()).all(|i| {
        let d = l[(i, i)];
        d * d > tol
    })
}

fn factor_is_finite(l: MatRef<'_, f64>) -> bool {
    (0..l.nrows()).all(|i| {
        let d = l[(i, i)];
        d.is_finite() && d > 0.0
    }) && (0..l.ncols()).all(|j| (j..l.nrows()).all(|i| l[(i, j)].is_finite()))
}
