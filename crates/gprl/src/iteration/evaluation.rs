//! Policy evaluation: P_i = W(μ_ia*, σ²_ia*)ᵀ K_inv for the greedy actions, the solve
//! (I − γP) v = r(a*), and the spectral radius of γP.

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};

use crate::error::{GprlError, Result};
use crate::value::ValueGp;

use super::transition_table::TransitionTable;

/// P = W_sel K_inv and r for the chosen actions; absorbing states get a zero row and r = value.
pub fn evaluation_system(
    table: &TransitionTable,
    value_gp: &ValueGp,
    actions: &[usize],
    absorbing: &[bool],
    absorbing_value: f64,
) -> Result<(Mat<f64>, Vec<f64>)> {
    let n = table.points();
    let mut w_sel = Mat::<f64>::zeros(n, n);
    let mut r_sel = vec![0.0; n];
    let mut row = vec![0.0; n];
    let mut scratch = (vec![0.0; table.dims], vec![0.0; table.dims]);
    for i in 0..n {
        if absorbing[i] {
            r_sel[i] = absorbing_value;
            continue;
        }
        let r = table.row(i, actions[i]);
        table.kernel_row(value_gp, r, &mut scratch, &mut row);
        for (j, &w) in row.iter().enumerate() {
            w_sel[(i, j)] = w;
        }
        r_sel[i] = table.reward[r];
    }
    let mut p = Mat::<f64>::zeros(n, n);
    faer::linalg::matmul::matmul(
        p.as_mut(),
        faer::Accum::Replace,
        w_sel.as_ref(),
        value_gp.k_inv()?,
        1.0,
        faer::Par::Seq,
    );
    Ok((p, r_sel))
}

/// Solves (I − γP) v = r by LU with partial pivoting (faer).
pub fn solve_evaluation(p: MatRef<'_, f64>, r: &[f64], gamma: f64) -> Vec<f64> {
    let n = r.len();
    let mut a = Mat::<f64>::identity(n, n);
    for j in 0..n {
        for i in 0..n {
            a[(i, j)] -= gamma * p[(i, j)];
        }
    }
    let lu = a.partial_piv_lu();
    let mut rhs = Mat::from_fn(n, 1, |i, _| r[i]);
    lu.solve_in_place(rhs.as_mut());
    rhs.col_as_slice(0).to_vec()
}

/// Spectral radius of a square matrix (max |λ|).
///
/// Rows that are entirely zero (absorbing support states) are deflated first: with row i zero, a
/// permutation makes the matrix block upper triangular with a zero block for i, so its
/// eigenvalues are 0 and those of the matrix without row and column i; repeated until no zero
/// row is left. Exact, cheaper (cart-pole's γP keeps a quarter of its rows), and it avoids a
/// matrix on which faer 0.24's Schur iteration never returned (a paper-planner cart-pole run,
/// 228 zero rows of 300; `tests/spectral_radius.rs`).
pub fn spectral_radius(m: MatRef<'_, f64>) -> Result<f64> {
    if m.nrows() != m.ncols() {
        return Err(GprlError::DimensionMismatch {
            what: "spectral radius of a non-square matrix".into(),
            expected: m.nrows(),
            found: m.ncols(),
        });
    }
    let mut keep: Vec<usize> = (0..m.nrows()).collect();
    loop {
        let before = keep.len();
        let live: Vec<usize> = keep
            .iter()
            .copied()
            .filter(|&i| keep.iter().any(|&j| m[(i, j)] != 0.0))
            .collect();
        keep = live;
        if keep.len() == before {
            break;
        }
    }
    if keep.is_empty() {
        return Ok(0.0);
    }
    let eig = if keep.len() == m.nrows() {
        m.eigenvalues()
    } else {
        Mat::from_fn(keep.len(), keep.len(), |i, j| m[(keep[i], keep[j])]).eigenvalues()
    }
    .map_err(GprlError::Eigenvalues)?;
    Ok(eig.iter().map(|z| z.norm()).fold(0.0, f64::max))
}
