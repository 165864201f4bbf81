//! Actions beyond the grid: a compass search of the action box from the best grid action.
//!
//! Acting need not choose among the grid's actions, and planning need not either
//! ([`crate::PolicyIterationConfig::search`] runs the same search at every support state in
//! each improvement, all states' trials of a round in one batch: `run_batch`). The paper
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
        let mut walk = Walk::new(self, start.to_vec(), start_value);
        for _ in 0..self.rounds {
            let trials = walk.trials(self);
            if trials.is_empty() {
                break;
            }
            let batch = Mat::from_fn(trials.len(), start.len(), |r, d| trials[r][d]);
            let values = value(&batch)?;
            walk.update(trials, &values);
        }
        Ok(walk.best)
    }

    /// [`run`](Self::run) from many starts at once (one per item, each with its value): every
    /// round's trials of all unfinished items go to `value` as one batch, with the item of each
    /// row. Each item takes the steps `run` would take on its own.
    pub(crate) fn run_batch(
        &self,
        starts: Vec<(Vec<f64>, f64)>,
        mut value: impl FnMut(&[usize], &Mat<f64>) -> Result<Vec<f64>>,
    ) -> Result<Vec<(Vec<f64>, f64)>> {
        let dims = self.bounds.len();
        let mut walks: Vec<Walk> = starts
            .into_iter()
            .map(|(a, v)| Walk::new(self, a, v))
            .collect();
        let mut live: Vec<usize> = (0..walks.len()).collect();
        for _ in 0..self.rounds {
            let mut items = Vec::new();
            let mut trials: Vec<Vec<Vec<f64>>> = Vec::with_capacity(live.len());
            live.retain(|&k| {
                let t = walks[k].trials(self);
                if t.is_empty() {
                    return false;
                }
                items.extend(std::iter::repeat_n(k, t.len()));
                trials.push(t);
                true
            });
            if live.is_empty() {
                break;
            }
            let batch = {
                let rows: Vec<&Vec<f64>> = trials.iter().flatten().collect();
                Mat::from_fn(rows.len(), dims, |r, d| rows[r][d])
            };
            let values = value(&items, &batch)?;
            let mut offset = 0;
            for (&k, t) in live.iter().zip(trials) {
                let n = t.len();
                walks[k].update(t, &values[offset..offset + n]);
                offset += n;
            }
        }
        Ok(walks.into_iter().map(|w| w.best).collect())
    }
}

/// One compass search's state: the best action so far with its value, and the steps.
struct Walk {
    best: (Vec<f64>, f64),
    steps: Vec<f64>,
}

impl Walk {
    fn new(search: &ActionSearch, start: Vec<f64>, value: f64) -> Self {
        Self {
            best: (start, value),
            steps: search.steps.clone(),
        }
    }

    /// The best action moved by ± its step along each dimension (clipped to the box; moves
    /// the box stops are left out).
    fn trials(&self, search: &ActionSearch) -> Vec<Vec<f64>> {
        let mut trials = Vec::with_capacity(2 * self.steps.len());
        for d in 0..self.steps.len() {
            for sign in [-1.0, 1.0] {
                let (lo, hi) = search.bounds[d];
                let moved = (self.best.0[d] + sign * self.steps[d]).clamp(lo, hi);
                if moved != self.best.0[d] {
                    let mut a = self.best.0.clone();
                    a[d] = moved;
                    trials.push(a);
                }
            }
        }
        trials
    }

    /// Moves to the best trial if it beats the best action, else halves every step.
    fn update(&mut self, mut trials: Vec<Vec<f64>>, values: &[f64]) {
        let (k, &v) = values
            .iter()
            .enumerate()
            .fold(
                (0, &f64::NEG_INFINITY),
                |m, (k, v)| if *v > *m.1 { (k, v) } else { m },
            );
        if v > self.best.1 {
            self.best = (trials.swap_remove(k), v);
        } else {
            for h in &mut self.steps {
                *h *= 0.5;
            }
        }
    }
}
