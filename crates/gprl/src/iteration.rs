//! GP policy iteration (Rasmussen & Kuss 2003, as the paper uses it; docs/derivations.md).
//!
//! ```text
//! v ← R(s_i)                                           (immediate reward at the support points)
//! fit the value GP to v
//! repeat
//!   improvement:  a*_i = argmax_a  r(μ_ia, σ²_ia) + γ W(μ_ia, σ²_ia)ᵀ K_inv v     (first a wins ties)
//!   evaluation:   P_i = W(μ_ia*, σ²_ia*)ᵀ K_inv,   solve (I − γP) v = r(a*)         (faer LU)
//!   refit the value GP to v
//! until converged (the paper: mean((v_new − v_old)²) < tolerance) or the iteration cap
//! ```
//!
//! The same raw v is used in both steps (the reference code used standardised values in the
//! improvement step, a scale slip not copied here). Support states an environment declares
//! absorbing (cart-pole's failure states) keep their fixed value: their rows of P are zero and
//! their r is that value, so the solve returns it there and the value GP carries the drop into
//! the look-ahead.
//!
//! P = W K_inv is not a stochastic matrix: GP interpolation weights have negative lobes, and γP
//! can have spectral radius ≥ 1, in which case the closed form gives exploding or negative
//! values. Every iteration reports ‖γP‖_∞ (a cheap upper bound on the spectral radius), the
//! spectral radius itself when asked, and the smallest support value.
//!
//! ## Held hyperparameters
//!
//! When the value GP keeps its hyperparameters between fits ([`crate::ValueHyperparameters`]
//! other than evidence), K_inv and every W(μ_ia, σ²_ia) stay the same for the rest of the run, so
//! M = W_all K_inv (one row per support state and action) is formed once; improvement is then
//! Q = r + γ M v (a matrix–vector product) and P is M's rows of the greedy actions.
//!
//! ## Held actions (macro-actions)
//!
//! With `action_repeat` k > 1 a decision holds its action for k steps: the transition table
//! predicts k steps ahead, each from the previous step's predicted mean (the variances as the
//! model propagates them, [`TransitionModel::predict_uncertain`]), its reward is the discounted
//! sum Σ_{t=1..k} γ^{t−1} r(μ_t, σ²_t) of the steps' expected rewards, and the continuation is
//! discounted by γ^k. A state's absorbing region is checked at the support states only, not
//! along a held action's steps.

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result, check_finite};
use crate::model::{GaussianStates, TransitionModel};
use crate::reward::Reward;
use crate::support::SupportSet;
use crate::value::{ValueGp, ValueGpConfig};

/// When policy iteration stops before its iteration cap.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Convergence {
    /// mean((v_new − v_old)²) < `tolerance` (the paper; an absolute test, so it rarely fires
    /// on values of size 10–10³).
    MeanSquaredChange {
        /// The tolerance.
        tolerance: f64,
    },
    /// The greedy action of every support state is the one of the previous iteration, and
    /// max_i |v_new − v_old| ≤ `relative_tolerance` · max_i |v_old|. With held value-GP
    /// hyperparameters an unchanged policy gives the same values exactly.
    PolicyUnchanged {
        /// The relative value tolerance.
        relative_tolerance: f64,
    },
}

impl Convergence {
    fn validate(&self) -> Result<()> {
        let t = match *self {
            Convergence::MeanSquaredChange { tolerance } => tolerance,
            Convergence::PolicyUnchanged { relative_tolerance } => relative_tolerance,
        };
        if t.is_nan() || t < 0.0 {
            return Err(GprlError::InvalidConfig(format!(
                "a convergence tolerance must be ≥ 0, got {t}"
            )));
        }
        Ok(())
    }
}

/// When the spectral radius of γP is computed exactly (an O(N³) eigenvalue problem).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SpectralRadius {
    /// Never: only the ∞-norm bound.
    Bound,
    /// At every iteration.
    EveryIteration,
    /// At the last iteration only.
    Final,
}

/// The evaluation operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Operator {
    /// The paper's closed form v = (I − γP)⁻¹ r with P = W K_inv (the default).
    ClosedForm,
    /// P with negative weights clipped to 0 and rows normalised to sum 1 (a contraction by
    /// construction; measured on the reference code to over-smooth the values).
    RowNormalised,
}

/// Settings of policy iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyIterationConfig {
    /// Discount factor γ ∈ [0, 1) per step.
    pub gamma: f64,
    /// When to stop before the cap.
    pub convergence: Convergence,
    /// Iteration cap.
    pub max_iterations: usize,
    /// The value GP's fit.
    pub value_gp: ValueGpConfig,
    /// When the exact spectral radius of γP is computed.
    pub spectral_radius: SpectralRadius,
    /// The evaluation operator.
    pub operator: Operator,
    /// Steps each decision holds its action for (1: the paper; see the module docs).
    #[serde(default = "one")]
    pub action_repeat: usize,
}

pub(crate) fn one() -> usize {
    1
}

impl Default for PolicyIterationConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            convergence: Convergence::MeanSquaredChange { tolerance: 1e-5 },
            max_iterations: 20,
            value_gp: ValueGpConfig::default(),
            spectral_radius: SpectralRadius::Final,
            operator: Operator::ClosedForm,
            action_repeat: 1,
        }
    }
}

impl PolicyIterationConfig {
    /// The discount of the continuation after one decision, γ^k for `action_repeat` k.
    pub fn decision_discount(&self) -> f64 {
        discount(self.gamma, self.action_repeat)
    }
}

/// γ^k (exactly γ for k = 1).
pub(crate) fn discount(gamma: f64, repeat: usize) -> f64 {
    gamma.powi(repeat as i32)
}

/// Support states that are absorbing with a fixed value (cart-pole's failure states: value 0).
#[derive(Clone, Copy)]
pub struct Absorbing<'a> {
    /// Whether a state is absorbing.
    pub is_absorbing: &'a (dyn Fn(&[f64]) -> bool + Sync),
    /// Its fixed value.
    pub value: f64,
}

/// A policy-iteration problem.
pub struct Problem<'a> {
    /// The dynamics model.
    pub model: &'a dyn TransitionModel,
    /// Support states.
    pub support: &'a SupportSet,
    /// The discrete action grid (each action of the model's action dimension).
    pub actions: &'a [Vec<f64>],
    /// The reward.
    pub reward: &'a Reward,
    /// Absorbing states with a fixed value (None: GPRL as published, no termination).
    pub absorbing: Option<Absorbing<'a>>,
}

/// Diagnostics of one iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 1-based iteration number.
    pub iteration: usize,
    /// mean((v_new − v_old)²).
    pub mean_squared_change: f64,
    /// ‖γP‖_∞ = γ max_i Σ_j |P_ij| (≥ the spectral radius).
    pub norm_bound: f64,
    /// ρ(γP) when computed.
    pub spectral_radius: Option<f64>,
    /// The largest negative mass of a row of P, max_i Σ_j max(−P_ij, 0).
    pub max_negative_row_mass: f64,
    /// Smallest and largest support value.
    pub min_value: f64,
    /// Largest support value.
    pub max_value: f64,
    /// Support states whose greedy action changed (all of them at the first iteration).
    pub actions_changed: usize,
    /// Wall time of the improvement step, of the evaluation (building P, the solve and the
    /// diagnostics), and of the value-GP refit, in seconds.
    pub seconds: [f64; 3],
}

/// What policy iteration produced.
#[derive(Debug, Clone)]
pub struct PolicyIterationResult {
    /// Iterations run.
    pub iterations: usize,
    /// Whether the convergence rule fired before the cap.
    pub converged: bool,
    /// Whether some final support value is negative although every reward (and the absorbing
    /// value) is ≥ 0: the closed form left the range a value can have.
    pub negative_values: bool,
    /// Whether an evaluation produced non-finite values (iteration stopped; the last finite
    /// values and value GP are kept).
    pub diverged: bool,
    /// Whether some iteration had ρ(γP) ≥ 1 (where the spectral radius was computed).
    pub contraction_violated: bool,
    /// Per-iteration diagnostics.
    pub records: Vec<IterationRecord>,
    /// Final support values.
    pub values: Vec<f64>,
    /// Greedy action index per support state (last improvement).
    pub support_actions: Vec<usize>,
    /// Which support states are absorbing.
    pub absorbing: Vec<bool>,
    /// The final value GP.
    pub value_gp: ValueGp,
    /// Wall time of the set-up before the first iteration, in seconds: the transition table
    /// (every support state and action through the model) and the first value-GP fit.
    pub setup_seconds: [f64; 2],
}

/// Transition predictions and expected rewards at every (support state, action) pair,
/// computed once: they do not change between iterations.
#[derive(Debug, Clone)]
pub struct TransitionTable {
    actions: usize,
    dims: usize,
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
    fn kernel_row(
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

    /// M = W_all K_inv: row i·A + a is W(μ_ia, σ²_ia)ᵀ K_inv, so that Q = r + γ M v and P is M's
    /// rows of the chosen actions. Formed once per run when the value GP's hyperparameters are
    /// held.
    pub fn propagator(&self, value_gp: &ValueGp) -> Mat<f64> {
        let n = self.points();
        let rows = self.mean.nrows();
        let mut w = Mat::<f64>::zeros(rows, n);
        let mut row = vec![0.0; n];
        let mut scratch = (vec![0.0; self.dims], vec![0.0; self.dims]);
        for r in 0..rows {
            self.kernel_row(value_gp, r, &mut scratch, &mut row);
            for (j, &x) in row.iter().enumerate() {
                w[(r, j)] = x;
            }
        }
        let mut m = Mat::<f64>::zeros(rows, n);
        faer::linalg::matmul::matmul(
            m.as_mut(),
            faer::Accum::Replace,
            w.as_ref(),
            value_gp.k_inv(),
            1.0,
            faer::Par::Seq,
        );
        m
    }
}

/// The first action with the largest r_ia + `future`(row i·A + a) per support state (ties to the
/// first; absorbing states get action 0, which is never used); a non-finite Q is an error.
fn greedy_by(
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

/// P = W_sel K_inv and r for the chosen actions; absorbing states get a zero row and r = value.
pub fn evaluation_system(
    table: &TransitionTable,
    value_gp: &ValueGp,
    actions: &[usize],
    absorbing: &[bool],
    absorbing_value: f64,
) -> (Mat<f64>, Vec<f64>) {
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
        value_gp.k_inv(),
        1.0,
        faer::Par::Seq,
    );
    (p, r_sel)
}

/// The greedy action per support state from the propagator M ([`TransitionTable::propagator`]):
/// argmax_a r_ia + γ (M v)_ia (first action wins ties; absorbing states get action 0).
pub fn greedy_actions_held(
    table: &TransitionTable,
    propagator: MatRef<'_, f64>,
    values: &[f64],
    gamma: f64,
    absorbing: &[bool],
) -> Result<Vec<usize>> {
    let mut mv = Mat::<f64>::zeros(propagator.nrows(), 1);
    let v = MatRef::from_column_major_slice(values, values.len(), 1);
    faer::linalg::matmul::matmul(
        mv.as_mut(),
        faer::Accum::Replace,
        propagator,
        v,
        1.0,
        faer::Par::Seq,
    );
    greedy_by(table, absorbing, |r| gamma * mv[(r, 0)])
}

/// P (M's rows of the chosen actions) and r; absorbing states get a zero row and r = value.
pub fn evaluation_system_held(
    table: &TransitionTable,
    propagator: MatRef<'_, f64>,
    actions: &[usize],
    absorbing: &[bool],
    absorbing_value: f64,
) -> (Mat<f64>, Vec<f64>) {
    let n = table.points();
    let mut p = Mat::<f64>::zeros(n, n);
    let mut r_sel = vec![0.0; n];
    for i in 0..n {
        if absorbing[i] {
            r_sel[i] = absorbing_value;
            continue;
        }
        let r = table.row(i, actions[i]);
        for j in 0..n {
            p[(i, j)] = propagator[(r, j)];
        }
        r_sel[i] = table.reward[r];
    }
    (p, r_sel)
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

fn validate(problem: &Problem<'_>, config: &PolicyIterationConfig) -> Result<()> {
    if !(0.0..1.0).contains(&config.gamma) {
        return Err(GprlError::InvalidDiscount(config.gamma));
    }
    config.convergence.validate()?;
    if config.max_iterations == 0 {
        return Err(GprlError::InvalidConfig(
            "the iteration cap must be ≥ 1".into(),
        ));
    }
    check_repeat(config.action_repeat)?;
    config.value_gp.validate()?;
    if problem.actions.is_empty() {
        return Err(GprlError::EmptyActionGrid);
    }
    let sd = problem.model.state_dim();
    if problem.support.dims() != sd {
        return Err(GprlError::DimensionMismatch {
            what: "support state dimension against the model".into(),
            expected: sd,
            found: problem.support.dims(),
        });
    }
    for a in problem.actions {
        if a.len() != problem.model.action_dim() {
            return Err(GprlError::DimensionMismatch {
                what: "action dimension against the model".into(),
                expected: problem.model.action_dim(),
                found: a.len(),
            });
        }
        check_finite("action grid", a)?;
    }
    problem.reward.validate(Some(sd))
}

/// Held actions of more than this many steps are refused (a typo, not a plan).
const MAX_ACTION_REPEAT: usize = 1000;

pub(crate) fn check_repeat(repeat: usize) -> Result<()> {
    if (1..=MAX_ACTION_REPEAT).contains(&repeat) {
        Ok(())
    } else {
        Err(GprlError::InvalidConfig(format!(
            "an action is held for 1 to {MAX_ACTION_REPEAT} steps, got {repeat}"
        )))
    }
}

/// Checks a batch prediction of `rows` state–action pairs (row r is state r / na, action r % na).
fn check_prediction(p: &GaussianStates, rows: usize, dims: usize, na: usize) -> Result<()> {
    if p.mean.nrows() != rows || p.variance.nrows() != rows {
        return Err(GprlError::Model(format!(
            "model returned {} rows for {rows} pairs",
            p.mean.nrows(),
        )));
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
/// the predicted state after the last step and Σ_{t=1..k} γ^{t−1} r(μ_t, σ²_t).
pub(crate) fn predict_held(
    model: &dyn TransitionModel,
    states: MatRef<'_, f64>,
    actions: &[Vec<f64>],
    reward: &Reward,
    repeat: usize,
    gamma: f64,
) -> Result<(GaussianStates, Vec<f64>)> {
    check_repeat(repeat)?;
    let (dims, na) = (states.ncols(), actions.len());
    let mut pred = predict_all(model, states, actions)?;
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
        let a = Mat::from_fn(rows, model.action_dim(), |r, d| actions[r % na][d]);
        let mut weight = 1.0;
        for _ in 1..repeat {
            weight *= gamma;
            pred =
                model.predict_uncertain(pred.mean.as_ref(), pred.variance.as_ref(), a.as_ref())?;
            check_prediction(&pred, rows, dims, na)?;
            for (r, total) in rewards.iter_mut().enumerate() {
                *total += weight * expected(&pred, r);
            }
        }
    }
    Ok((pred, rewards))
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
    .map_err(|e| GprlError::InvalidConfig(format!("eigenvalue computation failed: {e:?}")))?;
    Ok(eig.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// Runs GP policy iteration.
pub fn policy_iteration<R: Rng + ?Sized>(
    problem: &Problem<'_>,
    config: &PolicyIterationConfig,
    rng: &mut R,
) -> Result<PolicyIterationResult> {
    validate(problem, config)?;
    let support = problem.support;
    let n = support.len();
    let gamma = config.decision_discount();
    let setup_clock = std::time::Instant::now();
    let table = TransitionTable::held(
        problem.model,
        support,
        problem.actions,
        problem.reward,
        config.action_repeat,
        config.gamma,
    )?;
    let absorbing: Vec<bool> = support
        .points()
        .iter()
        .map(|p| problem.absorbing.is_some_and(|a| (a.is_absorbing)(p)))
        .collect();
    let absorbing_value = problem.absorbing.map_or(0.0, |a| a.value);
    let rewards_nonnegative = absorbing_value >= 0.0 && table.reward.iter().all(|&r| r >= 0.0);

    let mut values: Vec<f64> = support
        .points()
        .iter()
        .zip(&absorbing)
        .map(|(p, &abs)| {
            if abs {
                absorbing_value
            } else {
                problem.reward.at(p)
            }
        })
        .collect();
    let table_seconds = setup_clock.elapsed().as_secs_f64();
    let mut value_gp = ValueGp::fit(support, &values, &config.value_gp, None, rng)?;
    let setup_seconds = [
        table_seconds,
        setup_clock.elapsed().as_secs_f64() - table_seconds,
    ];
    // M = W_all K_inv with the value GP it was formed for, while hyperparameters are held.
    let mut held: Option<(ValueGp, Mat<f64>)> = None;
    let mut actions = vec![usize::MAX; n];
    let mut records = Vec::new();
    let (mut converged, mut diverged, mut violated) = (false, false, false);

    for iteration in 1..=config.max_iterations {
        let clock = std::time::Instant::now();
        if held
            .as_ref()
            .is_some_and(|(gp, _)| !gp.shares_basis(&value_gp))
        {
            held = None;
        }
        if held.is_none() && config.value_gp.holds(&value_gp) {
            held = Some((value_gp.clone(), table.propagator(&value_gp)));
        }
        let new_actions = match &held {
            Some((_, m)) => greedy_actions_held(&table, m.as_ref(), &values, gamma, &absorbing)?,
            None => greedy_actions(&table, &value_gp, gamma, &absorbing)?,
        };
        let t_improve = clock.elapsed().as_secs_f64();
        let changed = new_actions
            .iter()
            .zip(&actions)
            .filter(|(a, b)| a != b)
            .count();
        actions = new_actions;
        let (mut p, r_sel) = match &held {
            Some((_, m)) => {
                evaluation_system_held(&table, m.as_ref(), &actions, &absorbing, absorbing_value)
            }
            None => evaluation_system(&table, &value_gp, &actions, &absorbing, absorbing_value),
        };
        if config.operator == Operator::RowNormalised {
            for i in (0..n).filter(|&i| !absorbing[i]) {
                let mut sum = 0.0;
                for j in 0..n {
                    p[(i, j)] = p[(i, j)].max(0.0);
                    sum += p[(i, j)];
                }
                if sum > 0.0 {
                    for j in 0..n {
                        p[(i, j)] /= sum;
                    }
                }
            }
        }
        let mut norm_bound: f64 = 0.0;
        let mut negative_mass: f64 = 0.0;
        for i in 0..n {
            let (mut abs_sum, mut neg) = (0.0, 0.0);
            for j in 0..n {
                let v = p[(i, j)];
                abs_sum += v.abs();
                if v < 0.0 {
                    neg -= v;
                }
            }
            norm_bound = norm_bound.max(gamma * abs_sum);
            negative_mass = negative_mass.max(neg);
        }
        let last = iteration == config.max_iterations;
        let want_exact = match config.spectral_radius {
            SpectralRadius::Bound => false,
            SpectralRadius::EveryIteration => true,
            SpectralRadius::Final => last,
        };
        let new_values = solve_evaluation(p.as_ref(), &r_sel, gamma);
        let mut radius = None;
        let compute_radius = |p: &Mat<f64>| -> Result<f64> {
            let gp = Mat::from_fn(n, n, |i, j| gamma * p[(i, j)]);
            spectral_radius(gp.as_ref())
        };
        if new_values.iter().any(|v| !v.is_finite()) {
            diverged = true;
            let rho = compute_radius(&p)?;
            violated |= rho >= 1.0;
            records.push(IterationRecord {
                iteration,
                mean_squared_change: f64::INFINITY,
                norm_bound,
                spectral_radius: Some(rho),
                max_negative_row_mass: negative_mass,
                min_value: f64::NAN,
                max_value: f64::NAN,
                actions_changed: changed,
                seconds: [t_improve, clock.elapsed().as_secs_f64() - t_improve, 0.0],
            });
            break;
        }
        let mse = new_values
            .iter()
            .zip(&values)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / n as f64;
        let done = match config.convergence {
            Convergence::MeanSquaredChange { tolerance } => mse < tolerance,
            Convergence::PolicyUnchanged { relative_tolerance } => {
                let change = new_values
                    .iter()
                    .zip(&values)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                let size = values.iter().map(|v| v.abs()).fold(0.0, f64::max);
                iteration > 1 && changed == 0 && change <= relative_tolerance * size
            }
        };
        if want_exact || (done && config.spectral_radius == SpectralRadius::Final) {
            let rho = compute_radius(&p)?;
            violated |= rho >= 1.0;
            radius = Some(rho);
        }
        values = new_values;
        let t_eval = clock.elapsed().as_secs_f64() - t_improve;
        value_gp = ValueGp::fit(support, &values, &config.value_gp, Some(&value_gp), rng)?;
        let t_fit = clock.elapsed().as_secs_f64() - t_improve - t_eval;
        records.push(IterationRecord {
            iteration,
            mean_squared_change: mse,
            norm_bound,
            spectral_radius: radius,
            max_negative_row_mass: negative_mass,
            min_value: values.iter().cloned().fold(f64::INFINITY, f64::min),
            max_value: values.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            actions_changed: changed,
            seconds: [t_improve, t_eval, t_fit],
        });
        if done {
            converged = true;
            break;
        }
    }
    let negative_values = rewards_nonnegative && values.iter().any(|&v| v < 0.0);
    Ok(PolicyIterationResult {
        iterations: records.len(),
        converged,
        negative_values,
        diverged,
        contraction_violated: violated,
        records,
        values,
        support_actions: actions,
        absorbing,
        value_gp,
        setup_seconds,
    })
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
