//! Fallible allocation of the matrices whose size grows with the square of the data.
//!
//! An n × n matrix of f64 takes 8n² bytes: 800 MB at n = 10,000, 320 GB at n = 200,000. faer's
//! own constructors (`Mat::zeros`, `Mat::from_fn`) abort or panic when the allocator refuses, so
//! every such matrix of gp-core is allocated here instead: the size is computed with checked
//! arithmetic, the memory is reserved through faer's fallible `Mat::try_reserve`, and a refusal
//! comes back as [`GpError::Allocation`] naming the shape and the bytes, before anything is
//! written. (Where the operating system overcommits memory, a request it accepts may still run
//! out of physical memory later; a request no machine could serve is always refused here.)

use faer::Mat;

use crate::error::{GpError, Result};

/// Bytes of a `rows × cols` matrix of f64, saturating at `u128::MAX` (never reached for
/// shapes that index memory, but the error message must not overflow either).
pub fn matrix_bytes(rows: usize, cols: usize) -> u128 {
    (rows as u128)
        .saturating_mul(cols as u128)
        .saturating_mul(std::mem::size_of::<f64>() as u128)
}

/// The error for a `rows × cols` matrix that cannot be allocated; `what` names its use.
pub fn allocation_error(what: &str, rows: usize, cols: usize) -> GpError {
    GpError::Allocation {
        what: what.to_string(),
        rows,
        cols,
        bytes: matrix_bytes(rows, cols),
    }
}

/// A `rows × cols` matrix of zeros, or [`GpError::Allocation`] when the memory cannot be had.
///
/// ```
/// use gp_core::{GpError, internal::try_zeros};
/// assert_eq!(try_zeros(3, 2, "a small matrix").unwrap().nrows(), 3);
/// // 2,000,000 × 2,000,000 f64 = 32 TB: refused without touching memory.
/// assert!(matches!(
///     try_zeros(2_000_000, 2_000_000, "a huge matrix"),
///     Err(GpError::Allocation { rows: 2_000_000, .. })
/// ));
/// ```
pub fn try_zeros(rows: usize, cols: usize, what: &str) -> Result<Mat<f64>> {
    let mut m = Mat::<f64>::new();
    // faer computes the padded size with checked arithmetic and asks the allocator without
    // panicking; both failures (size overflow, allocator refusal) are the same to a caller.
    m.try_reserve(rows, cols)
        .map_err(|_| allocation_error(what, rows, cols))?;
    // The capacity is in place, so this only writes the zeros.
    m.resize_with(rows, cols, |_, _| 0.0);
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bytes::format_bytes;

    #[test]
    fn sizes_are_counted_and_printed() {
        assert_eq!(matrix_bytes(10_000, 10_000), 800_000_000);
        assert_eq!(matrix_bytes(usize::MAX, usize::MAX), u128::MAX);
        assert_eq!(format_bytes(999), "999 B");
        assert_eq!(format_bytes(800_000_000), "800.0 MB");
        assert_eq!(format_bytes(matrix_bytes(2_000_000, 2_000_000)), "32.0 TB");
    }

    #[test]
    fn impossible_matrices_are_refused_with_their_shape() {
        for (rows, cols) in [(2_000_000, 2_000_000), (usize::MAX, 2), (1 << 40, 1 << 30)] {
            match try_zeros(rows, cols, "a test matrix") {
                Err(GpError::Allocation {
                    what,
                    rows: r,
                    cols: c,
                    bytes,
                }) => {
                    assert_eq!((r, c), (rows, cols));
                    assert_eq!(bytes, matrix_bytes(rows, cols));
                    assert_eq!(what, "a test matrix");
                }
                other => panic!("expected an allocation error, got {other:?}"),
            }
        }
        let m = try_zeros(5, 0, "an empty matrix").unwrap();
        assert_eq!((m.nrows(), m.ncols()), (5, 0));
    }
}
