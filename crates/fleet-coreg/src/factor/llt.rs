//! Cholesky factorisations, solves and inverses of single blocks, in place on buffers the block
//! solver keeps: faer's routines (so the numbers of gp-core's `CholeskyFactor`), without copies.

use faer::dyn_stack::{MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{Conj, Mat, MatRef, Par};

/// Cholesky factorisation in place of the matrix whose lower triangle `a` holds: what
/// `gp_core::CholeskyFactor::try_exact` does (the same faer routine, so the same L), without copying.
/// On success `a`'s lower triangle holds L and true is returned; false when the matrix is not
/// numerically positive definite. The strictly upper part is neither read nor kept.
pub(super) fn cholesky_in_place(a: &mut Mat<f64>, stack: &mut MemStack) -> bool {
    let max_diag = (0..a.nrows()).map(|i| a[(i, i)]).fold(0.0, f64::max);
    let ok = llt::factor::cholesky_in_place(
        a.as_mut(),
        Default::default(),
        Par::Seq,
        stack,
        Default::default(),
    )
    .is_ok();
    // Pivots of rounding size mean a numerically singular block (gp-core's test, the same rule).
    ok && factor_is_finite(a.as_ref()) && gp_core::internal::pivots_are_sound(a.as_ref(), max_diag)
}

pub(super) fn cholesky_scratch(dim: usize) -> StackReq {
    llt::factor::cholesky_in_place_scratch::<f64>(dim, Par::Seq, Default::default())
}

/// Positive finite diagonal, finite lower triangle (the test of gp-core's factor), without early
/// exits so that the loop vectorises.
pub(super) fn factor_is_finite(l: MatRef<'_, f64>) -> bool {
    let mut ok = true;
    for j in 0..l.ncols().min(l.nrows()) {
        let d = l[(j, j)];
        ok &= d.is_finite() && d > 0.0;
        for v in &contiguous(l.col(j))[j..] {
            ok &= v.is_finite();
        }
    }
    ok
}

/// log det(L Lᵀ) = 2 Σ log L_ii.
pub(super) fn log_det(l: &Mat<f64>) -> f64 {
    2.0 * (0..l.nrows()).map(|i| l[(i, i)].ln()).sum::<f64>()
}

/// Solves (L Lᵀ) x = b in place for the N × 1 matrix `b` (as faer's Llt solve).
pub(super) fn llt_solve(l: &Mat<f64>, b: &mut Mat<f64>) {
    llt::solve::solve_in_place_with_conj(
        l.as_ref(),
        Conj::No,
        b.as_mut(),
        Par::Seq,
        MemStack::new(&mut []),
    );
}

/// (L Lᵀ)⁻¹ into the lower triangle of `out` (its strictly upper part is left alone).
pub(super) fn llt_inverse_lower(l: &Mat<f64>, out: &mut Mat<f64>, stack: &mut MemStack) {
    llt::inverse::inverse(out.as_mut(), l.as_ref(), Par::Seq, stack);
}

pub(super) fn inverse_scratch(dim: usize) -> StackReq {
    llt::inverse::inverse_scratch::<f64>(dim, Par::Seq)
}

/// (L Lᵀ)⁻¹ as a dense symmetric matrix (as faer's Llt inverse).
pub(super) fn llt_inverse(l: &Mat<f64>, stack: &mut MemStack) -> Mat<f64> {
    let n = l.nrows();
    let mut out = Mat::zeros(n, n);
    llt_inverse_lower(l, &mut out, stack);
    for j in 0..n {
        for i in 0..j {
            out[(i, j)] = out[(j, i)];
        }
    }
    out
}

/// A column of a column-major matrix (or column-major view) as a slice.
pub(super) fn contiguous(c: faer::ColRef<'_, f64>) -> &[f64] {
    c.try_as_col_major()
        .expect("matrices of this crate are column-major")
        .as_slice()
}
