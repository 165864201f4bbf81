//! The transition table: the model's Gaussian next state and the expected reward at every
//! (support state, action) pair, predicted once per run.

use faer::{Mat, MatRef};

use crate::error::{GprlError, Result};
use crate::model::{GaussianStates, TransitionModel};
use crate::reward::Reward;
use crate::support::SupportSet;
use crate::value::ValueGp;

use super::config::check_repeat;

/// Transition predictions and expected rewards at every (support state, action) pair,
/// computed once: they do not change between iterations.
#[derive(Debug, Clone)]
pub struct TransitionTable {
    pub(crate) actions: usize,
    pub(crate) dims: usize,
    repeat: usize,
    /// Predicted next-state means, row i·A + a for support state i and action a (after the
    /// held action's last step).
    pub mean: Mat<f64>,
    /// Predicted next-state variances, same layout.
    pub variance: Mat<f64>,
    /// r(μ, σ²) per pair, same layout (a held action: Σ_{t=1..k} γ^{t−1} r(μ_t, σ²_t)).
    pub reward: Vec<f64>,
}

impl TransitionTable {
    /// Predicts `model` one step ahead at every (support state, action) pair, and the expected
    /// rewards.
    pub fn new(
        model: &dyn TransitionModel,
        support: &SupportSet,
        actions: &[Vec<f64>],
        reward: &Reward,
    ) -> Result<Self> {
        Self::held(model, support, actions, reward, 1, 1.0)
    }

    /// Predicts `model` `repeat` steps ahead under each action held, and the discounted sums of
    /// the steps' expected rewards (γ per step).
    pub fn held(
        model: &dyn TransitionModel,
        support: &SupportSet,
        actions: &[Vec<f64>],
        reward: &Reward,
        repeat: usize,
        gamma: f64,
    ) -> Result<Self> {
        check_repeat(repeat)?;
        let s = support.matrix();
        let (pred, rewards) = predict_held(model, s.as_ref(), actions, reward, repeat, gamma)?;
        Ok(Self {
            actions: actions.len(),
            dims: s.ncols(),
            repeat,
            mean: pred.mean,
            variance: pred.variance,
            reward: rewards,
        })
    }

    /// Row of support state i and action a.
    pub fn row(&self, i: usize, a: usize) -> usize {
        i * self.actions + a
    }

    /// Number of support states.
    pub fn points(&self) -> usize {
        self.mean.nrows() / self.actions
    }

    /// Steps each action is held for.
    pub fn repeat(&self) -> usize {
        self.repeat
    }

    /// W(μ_ia, σ²_ia) into `out`, using `scratch` (two vectors of the state dimension).
    pub(crate) fn kernel_row(
        &self,
        value_gp: &ValueGp,
        r: usize,
        scratch: &mut (Vec<f64>, Vec<f64>),
        out: &mut [f64],
    ) {
        for d in 0..self.dims {
            scratch.0[d] = self.mean[(r, d)];
            scratch.1[d] = self.variance[(r, d)];
        }
        value_gp.expected_kernel_row(&scratch.0, &scratch.1, out);
    }
}

/// Checks a batch prediction of `rows` state–action pairs (row r is state r / na, action r % na).
fn check_prediction(p: &GaussianStates, rows: usize, dims: usize, na: usize) -> Result<()> {
    if p.mean.nrows() != rows || p.variance.nrows() != rows {
        return Err(GprlError::DimensionMismatch {
            what: "rows of the model's prediction against state–action pairs".into(),
            expected: rows,
            found: if p.mean.nrows() != rows {
                p.mean.nrows()
            } else {
                p.variance.nrows()
            },
        });
    }
    for r in 0..rows {
        for d in 0..dims {
            let (m, v) = (p.mean[(r, d)], p.variance[(r, d)]);
            if !m.is_finite() || !v.is_finite() || v < 0.0 {
                return Err(GprlError::NonFinitePrediction {
                    point: r / na,
                    action: r % na,
                    what: format!("dimension {d}: mean {m}, variance {v}"),
                });
            }
        }
    }
    Ok(())
}

/// Predicts the model at every (state, action) pair of `states` × `actions`, checking finiteness.
pub(crate) fn predict_all(
    model: &dyn TransitionModel,
    states: MatRef<'_, f64>,
    actions: &[Vec<f64>],
) -> Result<GaussianStates> {
    let (n, na) = (states.nrows(), actions.len());
    let s = Mat::from_fn(n * na, states.ncols(), |r, d| states[(r / na, d)]);
    let a = Mat::from_fn(n * na, model.action_dim(), |r, d| actions[r % na][d]);
    let p = model.predict(s.as_ref(), a.as_ref())?;
    check_prediction(&p, n * na, states.ncols(), na)?;
    Ok(p)
}

/// `repeat` steps under each action held, from every state of `states`, row-major by state:
/// the predicted state after the last step and Σ_{t=1..k} γ^{t−1} r(μ_t, σ²_t). `repeat` was
/// checked by the caller (`check_repeat`).
pub(crate) fn predict_held(
    model: &dyn TransitionModel,
    states: MatRef<'_, f64>,
    actions: &[Vec<f64>],
    reward: &Reward,
    repeat: usize,
    gamma: f64,
) -> Result<(GaussianStates, Vec<f64>)> {
    let na = actions.len();
    let pred = predict_all(model, states, actions)?;
    let a = Mat::from_fn(pred.mean.nrows(), model.action_dim(), |r, d| {
        actions[r % na][d]
    });
    held_from(model, pred, a.as_ref(), na, reward, repeat, gamma)
}

/// `repeat` steps from state row r of `states` under action row r of `actions` held: as
/// [`predict_held`], one pair per row.
pub(crate) fn predict_held_pairs(
    model: &dyn TransitionModel,
    states: MatRef<'_, f64>,
    actions: MatRef<'_, f64>,
    reward: &Reward,
    repeat: usize,
    gamma: f64,
) -> Result<(GaussianStates, Vec<f64>)> {
    let pred = model.predict(states, actions)?;
    check_prediction(&pred, states.nrows(), states.ncols(), 1)?;
    held_from(model, pred, actions, 1, reward, repeat, gamma)
}

/// The held steps after the first prediction `pred` of the pairs whose actions are the rows of
/// `a` (`na` actions per state, for the error's indices).
fn held_from(
    model: &dyn TransitionModel,
    mut pred: GaussianStates,
    a: MatRef<'_, f64>,
    na: usize,
    reward: &Reward,
    repeat: usize,
    gamma: f64,
) -> Result<(GaussianStates, Vec<f64>)> {
    let dims = pred.mean.ncols();
    let rows = pred.mean.nrows();
    let mut m = vec![0.0; dims];
    let mut v = vec![0.0; dims];
    let mut expected = |p: &GaussianStates, r: usize| {
        for d in 0..dims {
            m[d] = p.mean[(r, d)];
            v[d] = p.variance[(r, d)];
        }
        reward.expected(&m, &v)
    };
    let mut rewards: Vec<f64> = (0..rows).map(|r| expected(&pred, r)).collect();
    if repeat > 1 {
        let mut weight = 1.0;
        for _ in 1..repeat {
            weight *= gamma;
            pred = model.predict_uncertain(pred.mean.as_ref(), pred.variance.as_ref(), a)?;
            check_prediction(&pred, rows, dims, na)?;
            for (r, total) in rewards.iter_mut().enumerate() {
                *total += weight * expected(&pred, r);
            }
        }
    }
    Ok((pred, rewards))
}
