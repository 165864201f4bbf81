//! Policy iteration under held value-GP hyperparameters, in the coordinates β = C⁻¹v.
//!
//! With the hyperparameters held, C = K_V + σ²_V I and every expected kernel row
//! W_r = W(μ_r, σ²_r) of the transition table stay the same for the whole run, and the support
//! values v of a policy are C β. Both steps then need W and C only, never K_inv = C⁻¹ or
//! P = W K_inv:
//!
//! ```text
//! improvement:  Q_r = r_r + γ W_rᵀ β                         (one matrix–vector product)
//! evaluation:   v = r + γ W_sel C⁻¹ v   ⇔   (C − γ W_sel) β = r,   v = r + γ W_sel β
//! ```
//!
//! so an iteration costs one pass over the table's kernel rows and one N × N LU, and the
//! (N·A) × N × N product M = W K_inv of the explicit form is never formed. The kernel rows are
//! kept when they fit a memory budget ([`KernelRows`]) and recomputed block by block otherwise,
//! so memory stays O(N²) whatever the number of actions. P itself is formed only where a
//! diagnostic asks for it (the last iteration's ‖γP‖_∞ and ρ(γP)).

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};
use gp_core::internal::dot;

use crate::value::ValueGp;

use super::transition_table::TransitionTable;

/// Kernel rows are kept whole up to this many bytes (mountain car's 5,376 × 256 rows take 11
/// MB, cart-pole's 1,800 × 900 take 13 MB); above it they are recomputed per use.
pub(crate) const KERNEL_ROW_BUDGET: usize = 512 << 20;

/// Rows recomputed at a time when the kernel rows are not kept.
const BLOCK_ROWS: usize = 256;

/// The expected kernel rows W_r of every row of a transition table under one value-GP basis.
pub(crate) struct KernelRows {
    /// Column r is W_r (support points down the column), when kept.
    kept: Option<Mat<f64>>,
}

impl KernelRows {
    /// Computes and keeps the rows when they fit `budget` bytes.
    pub(crate) fn new(table: &TransitionTable, gp: &ValueGp, budget: usize) -> Self {
        let (n, rows) = (table.points(), table.mean.nrows());
        let bytes = n
            .saturating_mul(rows)
            .saturating_mul(std::mem::size_of::<f64>());
        let kept = (bytes <= budget).then(|| {
            let mut w = Mat::<f64>::zeros(n, rows);
            let mut scratch = (vec![0.0; table.dims], vec![0.0; table.dims]);
            for r in 0..rows {
                let col = w
                    .col_mut(r)
                    .try_as_col_major_mut()
                    .expect("a column of a Mat");
                table.kernel_row(gp, r, &mut scratch, col.as_slice_mut());
            }
            w
        });
        Self { kept }
    }

    /// W_rᵀ β for every row r of the table.
    pub(crate) fn times(&self, table: &TransitionTable, gp: &ValueGp, beta: &[f64]) -> Vec<f64> {
        let rows = table.mean.nrows();
        match &self.kept {
            Some(w) => (0..rows)
                .map(|r| {
                    let col = w.col(r).try_as_col_major().expect("a column of a Mat");
                    dot(col.as_slice(), beta)
                })
                .collect(),
            None => {
                let n = table.points();
                let mut row = vec![0.0; n];
                let mut scratch = (vec![0.0; table.dims], vec![0.0; table.dims]);
                let mut out = Vec::with_capacity(rows);
                for start in (0..rows).step_by(BLOCK_ROWS) {
                    for r in start..(start + BLOCK_ROWS).min(rows) {
                        table.kernel_row(gp, r, &mut scratch, &mut row);
                        out.push(dot(&row, beta));
                    }
                }
                out
            }
        }
    }

    /// W_sel: row i is W of table row `rows[i]`, or zero where `rows[i]` is None (an absorbing
    /// state).
    pub(crate) fn selected(
        &self,
        table: &TransitionTable,
        gp: &ValueGp,
        rows: &[Option<usize>],
    ) -> Mat<f64> {
        let n = table.points();
        let mut w = Mat::<f64>::zeros(rows.len(), n);
        let mut row = vec![0.0; n];
        let mut scratch = (vec![0.0; table.dims], vec![0.0; table.dims]);
        for (i, r) in rows.iter().enumerate() {
            let Some(r) = *r else { continue };
            match &self.kept {
                Some(kept) => {
                    for j in 0..n {
                        w[(i, j)] = kept[(j, r)];
                    }
                }
                None => {
                    table.kernel_row(gp, r, &mut scratch, &mut row);
                    for (j, &x) in row.iter().enumerate() {
                        w[(i, j)] = x;
                    }
                }
            }
        }
        w
    }
}

/// Solves (C − γ W_sel) β = r by LU with partial pivoting and returns (v, β) with
/// v = r + γ W_sel β (= C β).
pub(crate) fn evaluate_held(
    c: MatRef<'_, f64>,
    w_sel: MatRef<'_, f64>,
    r: &[f64],
    gamma: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = r.len();
    let a = Mat::from_fn(n, n, |i, j| c[(i, j)] - gamma * w_sel[(i, j)]);
    let lu = a.partial_piv_lu();
    let mut rhs = Mat::from_fn(n, 1, |i, _| r[i]);
    lu.solve_in_place(rhs.as_mut());
    let mut wb = Mat::<f64>::zeros(n, 1);
    faer::linalg::matmul::matmul(
        wb.as_mut(),
        faer::Accum::Replace,
        w_sel,
        rhs.as_ref(),
        1.0,
        faer::Par::Seq,
    );
    let values = (0..n).map(|i| r[i] + gamma * wb[(i, 0)]).collect();
    (values, rhs.col_as_slice(0).to_vec())
}

/// P = W_sel K_inv, for the diagnostics.
pub(crate) fn explicit_operator(w_sel: MatRef<'_, f64>, k_inv: MatRef<'_, f64>) -> Mat<f64> {
    let mut p = Mat::<f64>::zeros(w_sel.nrows(), k_inv.ncols());
    faer::linalg::matmul::matmul(
        p.as_mut(),
        faer::Accum::Replace,
        w_sel,
        k_inv,
        1.0,
        faer::Par::Seq,
    );
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iteration::{evaluation_system, greedy_actions, solve_evaluation};
    use crate::{
        IndependentDims, LengthScales, OutputKind, Reward, ScalarModel, SupportSet, ValueGpConfig,
        ValueHyperparameters,
    };
    use gp_core::Prediction;
    use rand::SeedableRng;

    /// s' = s + 0.1 a with a small predictive variance.
    struct Step;
    impl ScalarModel for Step {
        fn predict_scalar(&self, x: MatRef<'_, f64>) -> crate::Result<Prediction> {
            Ok(Prediction {
                mean: (0..x.nrows()).map(|i| 0.1 * x[(i, 1)]).collect(),
                variance: vec![0.01; x.nrows()],
            })
        }
    }

    #[test]
    fn the_held_form_gives_the_explicit_forms_actions_and_values() {
        let model = IndependentDims::new(vec![Box::new(Step)], vec![OutputKind::Delta], vec![0], 1)
            .unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let support = SupportSet::latin_hypercube(50, &[(-1.0, 1.0)], &mut rng).unwrap();
        let actions = vec![vec![-1.0], vec![0.0], vec![1.0]];
        let reward = Reward::new(vec![0], vec![0.0], vec![0.2]).unwrap();
        let table = TransitionTable::new(&model, &support, &actions, &reward).unwrap();
        let values: Vec<f64> = support.points().iter().map(|p| reward.at(p)).collect();
        let config = ValueGpConfig {
            hyperparameters: ValueHyperparameters::Fixed {
                signal_variance: 1.0,
                lengthscales: LengthScales::Absolute(vec![0.15]),
            },
            ..ValueGpConfig::default()
        };
        let gp = ValueGp::fit(&config.check(&support).unwrap(), &values, None, &mut rng).unwrap();
        let mut absorbing = vec![false; 50];
        absorbing[7] = true;
        let gamma = 0.95;

        let explicit_actions = greedy_actions(&table, &gp, gamma, &absorbing).unwrap();
        let (p, r) = evaluation_system(&table, &gp, &explicit_actions, &absorbing, 2.0).unwrap();
        let explicit_values = solve_evaluation(p.as_ref(), &r, gamma);

        for budget in [KERNEL_ROW_BUDGET, 0] {
            let rows = KernelRows::new(&table, &gp, budget);
            assert_eq!(rows.kept.is_some(), budget > 0);
            let wb = rows.times(&table, &gp, gp.beta());
            let held_actions =
                super::super::greedy_by(&table, &absorbing, |r| gamma * wb[r]).unwrap();
            assert_eq!(held_actions, explicit_actions);
            let selected: Vec<Option<usize>> = held_actions
                .iter()
                .enumerate()
                .map(|(i, &a)| (!absorbing[i]).then(|| table.row(i, a)))
                .collect();
            let w_sel = rows.selected(&table, &gp, &selected);
            assert!(
                (0..50).all(|j| w_sel[(7, j)] == 0.0),
                "an absorbing row is zero"
            );
            let r_sel: Vec<f64> = selected
                .iter()
                .map(|r| r.map_or(2.0, |r| table.reward[r]))
                .collect();
            assert_eq!(r_sel, r);
            let (v, beta) = evaluate_held(
                gp.covariance().unwrap().as_ref(),
                w_sel.as_ref(),
                &r_sel,
                gamma,
            );
            let scale = explicit_values.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (a, b) in v.iter().zip(&explicit_values) {
                assert!((a - b).abs() <= 1e-10 * scale, "{a} against {b}");
            }
            assert_eq!(v[7], 2.0, "an absorbing state keeps its value");
            // β is C⁻¹ v: the value GP refitted to v has the same β.
            let refit =
                ValueGp::fit(&config.check(&support).unwrap(), &v, Some(&gp), &mut rng).unwrap();
            let bs = beta.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (a, b) in refit.beta().iter().zip(&beta) {
                assert!((a - b).abs() <= 1e-8 * bs, "{a} against {b}");
            }
            // The diagnostics' P is the explicit form's.
            let p_held = explicit_operator(w_sel.as_ref(), gp.k_inv().unwrap());
            for i in 0..50 {
                for j in 0..50 {
                    assert!((p_held[(i, j)] - p[(i, j)]).abs() <= 1e-12 * (1.0 + p[(i, j)].abs()));
                }
            }
        }
        // Kept and recomputed rows give the same numbers to the bit.
        let kept = KernelRows::new(&table, &gp, KERNEL_ROW_BUDGET).times(&table, &gp, gp.beta());
        let recomputed = KernelRows::new(&table, &gp, 0).times(&table, &gp, gp.beta());
        assert_eq!(kept, recomputed);
    }
}
