//! Actions beyond the grid: a compass search of the action box from the best grid action.
//!
//! Planning chooses among the grid's actions at the support states; acting need not. The paper
//! notes that the values of arbitrary actions "can be maximized using standard stochastic
//! optimizers for continuous action spaces". [`ActionSearch`] does it deterministically: from
//! the greedy grid action a₀ at the state, a compass (pattern) search over the action box on
//! the policy's one-decision action value
//!
//! Q(s, a) = Σ_{t=1..k} γ^{t−1} r(μ_t, σ²_t) + γ^k W(μ_k, σ²_k)ᵀ β
//!
//! (k the hold): every round tries a ± h_d along each action dimension d (clipped to the box),
//! moves to the best trial if it beats the current action, and halves every step h when none
//! does. Each round predicts 2·(action dimensions) held transitions; the search never returns an
//! action worse than a₀ and stops after `rounds` rounds.

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result};

/// A compass search of the action box from the greedy grid action ([`crate::Policy::act`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSearch {
    /// The action box (model units), one (low, high) per action dimension.
    pub bounds: Vec<(f64, f64)>,
    /// The first step along each action dimension (model units; halved when no trial improves).
    pub steps: Vec<f64>,
    /// Rounds of trials at most.
    pub rounds: usize,
}

/// Rounds of a search at most: each round predicts 2·(action dimensions) held transitions.
pub const MAX_SEARCH_ROUNDS: usize = 64;

impl ActionSearch {
    /// A search whose first step along each dimension is half the grid's spacing there (the
    /// smallest gap between distinct grid values; a quarter of the box where the grid has one
    /// value), over `bounds`.
    pub fn from_grid(grid: &[Vec<f64>], bounds: Vec<(f64, f64)>, rounds: usize) -> Result<Self> {
        let steps = (0..bounds.len())
            .map(|d| {
                let mut values: Vec<f64> = grid.iter().filter_map(|a| a.get(d).copied()).collect();
                values.sort_by(f64::total_cmp);
                values.dedup();
                let gap = values
                    .windows(2)
                    .map(|w| w[1] - w[0])
                    .fold(f64::INFINITY, f64::min);
                if gap.is_finite() {
                    0.5 * gap
                } else {
                    0.25 * (bounds[d].1 - bounds[d].0)
                }
            })
            .collect();
        let search = Self {
            bounds,
            steps,
            rounds,
        };
        search.check(search.bounds.len())?;
        Ok(search)
    }

    /// Refuses a search of the wrong dimension, an empty or non-finite box, non-positive steps
    /// or a round count outside 1 … [`MAX_SEARCH_ROUNDS`].
    pub fn check(&self, action_dim: usize) -> Result<()> {
        let bad = |what: String| Err(GprlError::InvalidConfig(format!("action search: {what}")));
        if self.bounds.len() != action_dim || self.steps.len() != action_dim {
            return bad(format!(
                "{} bounds and {} steps for {action_dim} action dimensions",
                self.bounds.len(),
                self.steps.len()
            ));
        }
        if !(1..=MAX_SEARCH_ROUNDS).contains(&self.rounds) {
            return bad(format!(
                "rounds must be 1 to {MAX_SEARCH_ROUNDS}, got {}",
                self.rounds
            ));
        }
        for (d, (&(lo, hi), &h)) in self.bounds.iter().zip(&self.steps).enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi && h.is_finite() && h > 0.0) {
                return bad(format!(
                    "dimension {d}: the box [{lo}, {hi}] and the step {h} must be finite with \
                     low ≤ high and a positive step"
                ));
            }
        }
        Ok(())
    }

    /// Refuses a look-ahead deeper than one decision: the search ranks actions by their
    /// one-decision value, which a deeper look-ahead's first choice is not made by.
    pub fn check_lookahead(depth: usize) -> Result<()> {
        if depth > 1 {
            return Err(GprlError::InvalidConfig(format!(
                "an action search ranks actions one decision ahead: it cannot follow a \
                 look-ahead of {depth} decisions"
            )));
        }
        Ok(())
    }

    /// The best action found from `start` by compass search on `value` (the values of a batch
    /// of candidate actions, one row each), with its value; `start_value` is `value`(start).
    pub(crate) fn run(
        &self,
        start: &[f64],
        start_value: f64,
        mut value: impl FnMut(&Mat<f64>) -> Result<Vec<f64>>,
    ) -> Result<(Vec<f64>, f64)> {
        let dims = start.len();
        let mut best = (start.to_vec(), start_value);
        let mut steps = self.steps.clone();
        for _ in 0..self.rounds {
            let mut trials = Vec::with_capacity(2 * dims);
            for d in 0..dims {
                for sign in [-1.0, 1.0] {
                    let (lo, hi) = self.bounds[d];
                    let moved = (best.0[d] + sign * steps[d]).clamp(lo, hi);
                    if moved != best.0[d] {
                        let mut a = best.0.clone();
                        a[d] = moved;
                        trials.push(a);
                    }
                }
            }
            if trials.is_empty() {
                break;
            }
            let batch = Mat::from_fn(trials.len(), dims, |r, d| trials[r][d]);
            let values = value(&batch)?;
            let (k, &v) = values
                .iter()
                .enumerate()
                .fold(
                    (0, &f64::NEG_INFINITY),
                    |m, (k, v)| if *v > *m.1 { (k, v) } else { m },
                );
            if v > best.1 {
                best = (trials.swap_remove(k), v);
            } else {
                for h in &mut steps {
                    *h *= 0.5;
                }
            }
        }
        Ok(best)
    }
}
