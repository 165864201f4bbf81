//! Policy improvement: the greedy action of every support state,
//! a*_i = argmax_a r(μ_ia, σ²_ia) + γ W(μ_ia, σ²_ia)ᵀ K_inv v (the first action wins ties).

use gp_core::internal::dot;

use crate::error::{GprlError, Result};
use crate::value::ValueGp;

use super::transition_table::TransitionTable;

/// The first action with the largest r_ia + `future`(row i·A + a) per support state (ties to the
/// first; absorbing states get action 0, which is never used); a non-finite Q is an error.
pub(crate) fn greedy_by(
    table: &TransitionTable,
    absorbing: &[bool],
    mut future: impl FnMut(usize) -> f64,
) -> Result<Vec<usize>> {
    (0..table.points())
        .map(|i| {
            if absorbing[i] {
                return Ok(0);
            }
            let mut best = (f64::NEG_INFINITY, 0usize);
            for a in 0..table.actions {
                let r = table.row(i, a);
                let q = table.reward[r] + future(r);
                if !q.is_finite() {
                    return Err(GprlError::NonFinitePrediction {
                        point: i,
                        action: a,
                        what: format!("action value Q = {q}"),
                    });
                }
                if q > best.0 {
                    best = (q, a);
                }
            }
            Ok(best.1)
        })
        .collect()
}

/// The greedy action per support state: argmax_a r_ia + γ W_iaᵀ β (first action wins ties;
/// absorbing states get action 0, which is never used).
pub fn greedy_actions(
    table: &TransitionTable,
    value_gp: &ValueGp,
    gamma: f64,
    absorbing: &[bool],
) -> Result<Vec<usize>> {
    let beta = value_gp.beta();
    let mut row = vec![0.0; table.points()];
    let mut scratch = (vec![0.0; table.dims], vec![0.0; table.dims]);
    greedy_by(table, absorbing, |r| {
        table.kernel_row(value_gp, r, &mut scratch, &mut row);
        gamma * dot(&row, beta)
    })
}
