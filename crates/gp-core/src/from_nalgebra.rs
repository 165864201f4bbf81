//! Inputs from nalgebra (cargo feature `nalgebra`).
//!
//! gp-core computes with faer matrices (one sample per row, one input dimension per column) and
//! takes targets as slices. Both libraries store matrices column-major, so a contiguous nalgebra
//! matrix is viewed as a faer matrix without copying ([`mat_ref_from_nalgebra`]); any other
//! matrix or view (strided, transposed, a block of a larger matrix) is copied
//! ([`mat_from_nalgebra`]). A `DVector` is already a slice (`as_slice`); strided vector views
//! are copied by [`vec_from_nalgebra`].
//!
//! ```
//! use gp_core::{ExactGp, JitterPolicy, SquaredExponential, mat_ref_from_nalgebra};
//! use nalgebra::{DMatrix, DVector};
//!
//! // Three samples of one input, as nalgebra holds them.
//! let x = DMatrix::from_column_slice(3, 1, &[0.0, 1.0, 2.0]);
//! let y = DVector::from_vec(vec![0.0, 1.0, 0.0]);
//! let kernel = SquaredExponential::new(1.0, vec![1.0])?;
//! let gp = ExactGp::fit(mat_ref_from_nalgebra(&x), y.as_slice(), kernel, 1e-6, &JitterPolicy::default())?;
//! let p = gp.predict(mat_ref_from_nalgebra(&x))?;
//! assert!((p.mean[1] - 1.0).abs() < 1e-4);
//! # Ok::<(), gp_core::GpError>(())
//! ```

use ::nalgebra::storage::{IsContiguous, RawStorage};
use ::nalgebra::{Dim, Matrix, U1};
use faer::{Mat, MatRef};

/// A faer view of a contiguous nalgebra matrix (`DMatrix`, `SMatrix`, a view of whole columns):
/// the same memory, no copy.
pub fn mat_ref_from_nalgebra<R, C, S>(m: &Matrix<f64, R, C, S>) -> MatRef<'_, f64>
where
    R: Dim,
    C: Dim,
    S: RawStorage<f64, R, C> + IsContiguous,
{
    let (nrows, ncols) = m.shape();
    MatRef::from_column_major_slice(m.as_slice(), nrows, ncols)
}

/// A faer copy of any nalgebra matrix or view (strided and transposed views included).
pub fn mat_from_nalgebra<R, C, S>(m: &Matrix<f64, R, C, S>) -> Mat<f64>
where
    R: Dim,
    C: Dim,
    S: RawStorage<f64, R, C>,
{
    let (nrows, ncols) = m.shape();
    Mat::from_fn(nrows, ncols, |i, j| m[(i, j)])
}

/// The entries of an nalgebra column vector or vector view, in order (for a `DVector`,
/// `as_slice` gives them without a copy).
pub fn vec_from_nalgebra<R, S>(v: &Matrix<f64, R, U1, S>) -> Vec<f64>
where
    R: Dim,
    S: RawStorage<f64, R, U1>,
{
    v.iter().copied().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::nalgebra::{DMatrix, DVector, Matrix3x2};

    #[test]
    fn views_and_copies_hold_the_same_entries() {
        let m = DMatrix::from_fn(4, 3, |i, j| (10 * i + j) as f64);
        let view = mat_ref_from_nalgebra(&m);
        let copy = mat_from_nalgebra(&m);
        assert_eq!((view.nrows(), view.ncols()), (4, 3));
        for i in 0..4 {
            for j in 0..3 {
                assert_eq!(view[(i, j)], m[(i, j)]);
                assert_eq!(copy[(i, j)], m[(i, j)]);
            }
        }
        // No copy: the view reads nalgebra's memory.
        assert_eq!(view.as_ptr(), m.as_ptr());
        // Strided views and transposes are copied entry by entry.
        let block = m.view((1, 1), (2, 2));
        let b = mat_from_nalgebra(&block);
        assert_eq!((b[(0, 0)], b[(1, 1)], b[(1, 0)]), (11.0, 22.0, 21.0));
        let t = mat_from_nalgebra(&m.transpose());
        assert_eq!((t.nrows(), t[(2, 3)]), (3, 32.0));
        let s = Matrix3x2::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        assert_eq!(mat_ref_from_nalgebra(&s)[(2, 1)], 6.0);
        let v = DVector::from_vec(vec![1.0, 2.0, 3.0]);
        assert_eq!(vec_from_nalgebra(&v), v.as_slice());
        assert_eq!(vec_from_nalgebra(&m.column(2)), vec![2.0, 12.0, 22.0, 32.0]);
        assert_eq!(
            vec_from_nalgebra(&m.row(1).transpose()),
            vec![10.0, 11.0, 12.0]
        );
    }

    #[test]
    fn a_gp_on_nalgebra_inputs_equals_one_on_faer_inputs() {
        use crate::{ExactGp, JitterPolicy, SquaredExponential};
        let x = DMatrix::from_fn(12, 2, |i, j| ((i * (j + 3)) % 7) as f64 * 0.3);
        let y = DVector::from_fn(12, |i, _| (i as f64 * 0.7).sin());
        let faer_x = Mat::from_fn(12, 2, |i, j| x[(i, j)]);
        let kernel = SquaredExponential::new(1.3, vec![0.8, 1.1]).unwrap();
        let fit = |x: MatRef<'_, f64>| {
            ExactGp::fit(
                x,
                y.as_slice(),
                kernel.clone(),
                1e-4,
                &JitterPolicy::default(),
            )
            .unwrap()
        };
        let (a, b) = (fit(mat_ref_from_nalgebra(&x)), fit(faer_x.as_ref()));
        assert_eq!(
            a.log_marginal_likelihood().to_bits(),
            b.log_marginal_likelihood().to_bits()
        );
    }
}
