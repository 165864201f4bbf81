//! The squared-exponential ARD kernel
//!
//! k(x, x') = s² exp(−½ Σ_d (x_d − x'_d)² / l_d²)
//!
//! Inputs are matrices with one sample per row and one input dimension per column. Distances are
//! accumulated dimension by dimension (never through ‖a‖² + ‖b‖² − 2aᵀb), because near-duplicate
//! inputs are the normal case for deterministic dynamics and the expanded form cancels badly there.

use faer::prelude::ReborrowMut;
use faer::{Mat, MatMut, MatRef};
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
        self.gram_unchecked(x)
    }

    /// K(X, X) without validation of the inputs. Only the lower triangle is evaluated and then
    /// mirrored, so the result is exactly symmetric. Fails only when the n × n matrix cannot be
    /// allocated ([`GpError::Allocation`]).
    pub fn gram_unchecked(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>> {
        let mut k = self.gram_lower_unchecked(x)?;
        let n = k.nrows();
        for j in 0..n {
            for i in 0..j {
                k[(i, j)] = k[(j, i)];
            }
        }
        Ok(k)
    }

    /// The lower triangle (diagonal included) of K(X, X) without validation of the inputs; the
    /// strictly upper part is zero. For consumers that read one triangle only (Cholesky
    /// factorisations, the likelihood gradient): mirroring is a strided pass over the whole
    /// matrix. Fails only when the n × n matrix cannot be allocated.
    pub fn gram_lower_unchecked(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>> {
        let n = x.nrows();
        let mut k = crate::alloc::try_zeros(n, n, "a Gram matrix K(X, X)")?;
        self.gram_lower_into(x, k.as_mut());
        Ok(k)
    }

    /// Writes the lower triangle (diagonal included) of K(X, X) into the lower triangle of the
    /// `n × n` matrix `out`, whatever it held; the strictly upper part is left alone. Lets a
    /// caller rebuild K in a buffer it already has (a retried Cholesky factorisation).
    pub(crate) fn gram_lower_into(&self, x: MatRef<'_, f64>, out: MatMut<'_, f64>) {
        let inputs = ScaledInputs::new(x, &self.lengthscales);
        let s2 = self.variance;
        fill_lower_columns(
            out,
            #[inline(always)]
            |j, col| {
                inputs.sq_dist_column(j, col);
                se_from_sq_dist(col, s2);
            },
        );
    }

    /// The cross-covariance K(A, B): `a.nrows() × b.nrows()`.
    pub fn cross(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<Mat<f64>> {
        self.check_inputs("first inputs", a)?;
        self.check_inputs("second inputs", b)?;
        self.cross_unchecked(a, b)
    }

    /// K(A, B) without validation; the caller guarantees matching, finite inputs. Fails only
    /// when the matrix cannot be allocated.
    pub fn cross_unchecked(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<Mat<f64>> {
        let (na, nb) = (a.nrows(), b.nrows());
        let mut k = crate::alloc::try_zeros(na, nb, "a cross-covariance K(A, B)")?;
        self.cross_into(a, b, &mut k);
        Ok(k)
    }

    /// K(A, B) without validation, written into `out` (what [`SquaredExponential::cross_unchecked`]
    /// returns in a new matrix). `out` keeps its allocation when it already has the shape `a.nrows() × b.nrows()`;
    /// otherwise it is replaced.
    pub fn cross_into(&self, a: MatRef<'_, f64>, b: MatRef<'_, f64>, out: &mut Mat<f64>) {
        let (na, nb) = (a.nrows(), b.nrows());
        ensure_shape(out, na, nb);
        let (lengthscales, s2) = (&self.lengthscales[..], self.variance);
        with_columns(a, |ac| {
            crate::simd::dispatch_wide(
                #[inline(always)]
                || {
                    for (d, &l) in lengthscales.iter().enumerate() {
                        let (ad, inv_l) = (ac.col(d).as_slice(), 1.0 / l);
                        for j in 0..nb {
                            let c = b[(j, d)] * inv_l;
                            let col = out.col_as_slice_mut(j);
                            if d == 0 {
                                for (o, &ai) in col.iter_mut().zip(ad) {
                                    *o = sq_dev(ai, inv_l, c);
                                }
                            } else {
                                accumulate_sq_dev(col, ad, inv_l, c);
                            }
                        }
                    }
                    for j in 0..nb {
                        crate::fastmath::se_in_place(out.col_as_slice_mut(j), s2);
                    }
                },
            )
        });
    }

    /// The lower triangle of K(X, X) packed column by column (column j, rows j..n, at
    /// [`packed_column`]`(n, j)`), without validation, into `out` (its allocation is kept): the
    /// values of [`SquaredExponential::gram_lower_unchecked`] bit for bit, in half the memory.
    pub fn gram_lower_packed_into(&self, x: MatRef<'_, f64>, out: &mut Vec<f64>) {
        let n = x.nrows();
        let (lengthscales, s2) = (&self.lengthscales[..], self.variance);
        out.clear();
        out.reserve(n * (n + 1) / 2);
        with_columns(x, |xc| {
            // One long exp loop over the packed triangle instead of n short ones (the columns
            // of a triangle are mostly loop tail).
            crate::simd::dispatch_wide(
                #[inline(always)]
                || {
                    for (d, &l) in lengthscales.iter().enumerate() {
                        let (xd, inv_l) = (xc.col(d).as_slice(), 1.0 / l);
                        let mut at = 0;
                        for j in 0..n {
                            let c = xd[j] * inv_l;
                            if d == 0 {
                                out.extend(xd[j..].iter().map(|&a| sq_dev(a, inv_l, c)));
                            } else {
                                accumulate_sq_dev(&mut out[at..at + n - j], &xd[j..], inv_l, c);
                            }
                            at += n - j;
                        }
                    }
                    crate::fastmath::se_in_place(out, s2);
                },
            )
        });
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
        let what = "a Gram-matrix derivative ∂K/∂θ";
        let mut out = Vec::with_capacity(1 + self.n_dims());
        let mut dk = crate::alloc::try_zeros(n, n, what)?;
        for j in 0..n {
            for i in 0..n {
                dk[(i, j)] = k[(i, j)] / self.variance;
            }
        }
        out.push(dk);
        for (d, &l) in self.lengthscales.iter().enumerate() {
            let l3 = l * l * l;
            let mut dk = crate::alloc::try_zeros(n, n, what)?;
            for j in 0..n {
                for i in 0..n {
                    let r = x[(i, d)] - x[(j, d)];
                    dk[(i, j)] = k[(i, j)] * r * r / l3;
                }
            }
            out.push(dk);
        }
        Ok(out)
    }
}

/// Calls `f(j, column)` with rows j.. of every column j of the square matrix `m`, run with the
/// dispatched instruction set: in place where the column is contiguous (every matrix gp-core
/// allocates), through a scratch column otherwise.
#[inline(always)]
fn fill_lower_columns(mut m: MatMut<'_, f64>, mut f: impl FnMut(usize, &mut [f64])) {
    let n = m.nrows().min(m.ncols());
    let mut scratch = Vec::new();
    crate::simd::dispatch(
        #[inline(always)]
        || {
            for j in 0..n {
                match m.rb_mut().col_mut(j).try_as_col_major_mut() {
                    Some(c) => f(j, &mut c.as_slice_mut()[j..n]),
                    None => {
                        scratch.clear();
                        scratch.resize(n - j, 0.0);
                        f(j, &mut scratch);
                        for (k, &v) in scratch.iter().enumerate() {
                            m[(j + k, j)] = v;
                        }
                    }
                }
            }
        },
    );
}

/// The inputs divided by their length scales, one column per dimension: everything a Gram entry
/// is computed from. A column of K(X, X) rebuilt from here has exactly the bits of the same
/// column of [`SquaredExponential::gram_lower_unchecked`], so the likelihood gradient can
/// recompute K a column at a time instead of storing it.
pub(crate) struct ScaledInputs {
    cols: Vec<Vec<f64>>,
}

impl ScaledInputs {
    pub(crate) fn new(x: MatRef<'_, f64>, lengthscales: &[f64]) -> Self {
        let cols = lengthscales
            .iter()
            .enumerate()
            .map(|(d, &l)| {
                let inv_l = 1.0 / l;
                (0..x.nrows()).map(|i| x[(i, d)] * inv_l).collect()
            })
            .collect();
        Self { cols }
    }

    /// out[k] = Σ_d (x̃_{j+k, d} − x̃_{j, d})² for k < out.len(), x̃ the scaled inputs: squared
    /// scaled distances from row j down column j (the first one is the diagonal, 0). Summed
    /// dimension by dimension from 0, like every other distance of this module.
    #[inline(always)]
    pub(crate) fn sq_dist_column(&self, j: usize, out: &mut [f64]) {
        out.fill(0.0);
        for col in &self.cols {
            let xj = col[j];
            for (o, &xi) in out.iter_mut().zip(&col[j..]) {
                let r = xi - xj;
                *o += r * r;
            }
        }
    }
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

/// Replaces `m` by an `nrows × ncols` zero matrix unless it has that shape already.
fn ensure_shape(m: &mut Mat<f64>, nrows: usize, ncols: usize) {
    if m.nrows() != nrows || m.ncols() != ncols {
        *m = Mat::zeros(nrows, ncols);
    }
}

/// Input columns as slices: one input dimension of every sample.
type Columns<'a> = MatRef<'a, f64, usize, usize, faer::ContiguousFwd>;

/// Runs `f` on `x` with contiguous columns: `x` itself when they are (every `Mat`), else on a
/// column-major copy.
fn with_columns<R>(x: MatRef<'_, f64>, f: impl FnOnce(Columns<'_>) -> R) -> R {
    if let Some(c) = x.try_as_col_major() {
        return f(c);
    }
    let owned = x.to_owned();
    match owned.as_ref().try_as_col_major() {
        Some(c) => f(c),
        // An owned `Mat` is column-major by construction.
        None => unreachable!("faer matrices have unit row stride"),
    }
}

/// (a/l − c)² with c a scaled coordinate: one dimension's term of a squared scaled distance
/// Σ_d (a_d/l_d − b_d/l_d)², with the operations of [`ScaledInputs`] (a · (1/l), then the
/// difference), so the same bits. The first dimension's term equals 0 + r² exactly, which is
/// how the distances start there.
#[inline(always)]
fn sq_dev(a: f64, inv_l: f64, c: f64) -> f64 {
    let r = a * inv_l - c;
    r * r
}

/// out_i += (a_i/l − c)² (the later dimensions of a squared scaled distance).
#[inline(always)]
fn accumulate_sq_dev(out: &mut [f64], a: &[f64], inv_l: f64, c: f64) {
    for (o, &ai) in out.iter_mut().zip(a) {
        *o += sq_dev(ai, inv_l, c);
    }
}

/// Where column j of a packed n × n lower triangle lies (rows j..n, column after column).
pub fn packed_column(n: usize, j: usize) -> std::ops::Range<usize> {
    // Columns 0..j hold n + (n − 1) + … + (n − j + 1) = j·n − j(j − 1)/2 entries.
    let start = j * n - j * j.saturating_sub(1) / 2;
    start..start + (n - j)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(n: usize, d: usize, seed: u64) -> Mat<f64> {
        // A small LCG: varied inputs, not statistical quality.
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        Mat::from_fn(n, d, |_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
        })
    }

    fn same_bits(a: &Mat<f64>, b: &Mat<f64>) -> bool {
        (a.nrows(), a.ncols()) == (b.nrows(), b.ncols())
            && (0..a.ncols())
                .all(|j| (0..a.nrows()).all(|i| a[(i, j)].to_bits() == b[(i, j)].to_bits()))
    }

    #[test]
    fn into_variants_reuse_buffers_and_match_the_allocating_ones() {
        let k = SquaredExponential::new(0.7, vec![0.3, 1.1, 2.0]).unwrap();
        let (a, b) = (inputs(13, 3, 1), inputs(6, 3, 2));
        // Garbage of the right shape, then a wrong shape: both give the same values.
        let mut out = Mat::from_fn(13, 6, |i, j| (i * j) as f64 - 3.0);
        k.cross_into(a.as_ref(), b.as_ref(), &mut out);
        assert!(same_bits(
            &out,
            &k.cross_unchecked(a.as_ref(), b.as_ref()).unwrap()
        ));
        let mut out = Mat::zeros(2, 2);
        k.cross_into(a.as_ref(), b.as_ref(), &mut out);
        assert!(same_bits(
            &out,
            &k.cross_unchecked(a.as_ref(), b.as_ref()).unwrap()
        ));

        let lower = k.gram_lower_unchecked(a.as_ref()).unwrap();
        let full = k.gram_unchecked(a.as_ref()).unwrap();
        for j in 0..13 {
            for i in 0..13 {
                let want = if i >= j { full[(i, j)] } else { 0.0 };
                assert_eq!(lower[(i, j)].to_bits(), want.to_bits());
            }
        }

        let mut packed = vec![1.0; 3];
        k.gram_lower_packed_into(a.as_ref(), &mut packed);
        assert_eq!(packed.len(), 13 * 14 / 2);
        for j in 0..13 {
            let col = &packed[packed_column(13, j)];
            for (i, v) in (j..13).zip(col) {
                assert_eq!(v.to_bits(), full[(i, j)].to_bits());
            }
        }

        // A row-major view (non-unit row stride) is read correctly.
        let at = Mat::from_fn(3, 13, |i, j| a[(j, i)]);
        assert!(same_bits(
            &k.cross_unchecked(at.transpose(), b.as_ref()).unwrap(),
            &k.cross_unchecked(a.as_ref(), b.as_ref()).unwrap()
        ));
        assert!(same_bits(
            &k.gram_lower_unchecked(at.transpose()).unwrap(),
            &lower
        ));
    }

    #[test]
    fn kernel_values_follow_the_definition() {
        let k = SquaredExponential::new(1.3, vec![0.5, 2.0]).unwrap();
        let (a, b) = (inputs(4, 2, 3), inputs(5, 2, 4));
        let c = k.cross_unchecked(a.as_ref(), b.as_ref()).unwrap();
        for i in 0..4 {
            for j in 0..5 {
                let r0 = (a[(i, 0)] - b[(j, 0)]) / 0.5;
                let r1 = (a[(i, 1)] - b[(j, 1)]) / 2.0;
                let want = 1.3 * (-0.5 * (r0 * r0 + r1 * r1)).exp();
                assert!((c[(i, j)] - want).abs() <= 1e-14 * want.max(1e-300));
            }
        }
    }
}
