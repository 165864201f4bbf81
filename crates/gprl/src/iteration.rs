//! GP policy iteration (Rasmussen & Kuss 2003, as the paper uses it; maths.md §3).
//!
//! ```text
//! v ← R(s_i)                                           (immediate reward at the support points)
//! fit the value GP to v
//! repeat
//!   improvement:  a*_i = argmax_a  r(μ_ia, σ²_ia) + γ W(μ_ia, σ²_ia)ᵀ K_inv v     (first a wins ties)
//!   evaluation:   P_i = W(μ_ia*, σ²_ia*)ᵀ K_inv,   solve (I − γP) v = r(a*)         (faer LU)
//!   refit the value GP to v
//! until mean((v_new − v_old)²) < tolerance or the iteration cap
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

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result, check_finite};
use crate::model::{GaussianStates, TransitionModel};
use crate::reward::Reward;
use crate::support::SupportSet;
use crate::value::{ValueGp, ValueGpConfig};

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
    /// Discount factor γ ∈ [0, 1).
    pub gamma: f64,
    /// Stop when mean((v_new − v_old)²) falls below this.
    pub tolerance: f64,
    /// Iteration cap.
    pub max_iterations: usize,
    /// The value GP's fit.
    pub value_gp: ValueGpConfig,
    /// When the exact spectral radius of γP is computed.
    pub spectral_radius: SpectralRadius,
    /// The evaluation operator.
    pub operator: Operator,
}

impl Default for PolicyIterationConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            tolerance: 1e-5,
            max_iterations: 20,
            value_gp: ValueGpConfig::default(),
            spectral_radius: SpectralRadius::Final,
            operator: Operator::ClosedForm,
        }
    }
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
    /// Support states whose greedy action changed.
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
    /// Whether the tolerance was reached.
    pub converged: bool,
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
}

/// Transition predictions and expected rewards at every (support state, action) pair,
/// computed once: they do not change between iterations.
#[derive(Debug, Clone)]
pub struct TransitionTable {
    actions: usize,
    dims: usize,
    /// Predicted next-state means, row i·A + a for support state i and action a.
    pub mean: Mat<f64>,
    /// Predicted next-state variances, same layout.
    pub variance: Mat<f64>,
    /// r(μ, σ²) per pair, same layout.
    pub reward: Vec<f64>,
}

impl TransitionTable {
    /// Predicts `model` at every (support state, action) pair and the expected rewards.
    pub fn new(
        model: &dyn TransitionModel,
        support: &SupportSet,
        actions: &[Vec<f64>],
        reward: &Reward,
    ) -> Result<Self> {
        let s = support.matrix();
        let pred = predict_all(model, s.as_ref(), actions)?;
        let dims = s.ncols();
        let mut m = vec![0.0; dims];
        let mut v = vec![0.0; dims];
        let rewards = (0..pred.mean.nrows())
            .map(|r| {
                for d in 0..dims {
                    m[d] = pred.mean[(r, d)];
                    v[d] = pred.variance[(r, d)];
                }
                reward.expected(&m, &v)
            })
            .collect();
        Ok(Self {
            actions: actions.len(),
            dims,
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
}

/// The greedy action per support state: argmax_a r_ia + γ W_iaᵀ β (first action wins ties;
/// absorbing states get action 0, which is never used).
pub fn greedy_actions(
    table: &TransitionTable,
    value_gp: &ValueGp,
    gamma: f64,
    absorbing: &[bool],
) -> Result<Vec<usize>> {
    let n = table.points();
    let beta = value_gp.beta();
    let mut row = vec![0.0; n];
    let mut scratch = (vec![0.0; table.dims], vec![0.0; table.dims]);
    (0..n)
        .map(|i| {
            if absorbing[i] {
                return Ok(0);
            }
            let mut best = (f64::NEG_INFINITY, 0usize);
            for a in 0..table.actions {
                let r = table.row(i, a);
                table.kernel_row(value_gp, r, &mut scratch, &mut row);
                let q = table.reward[r] + gamma * dot(&row, beta);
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
    let tolerance_ok = config.tolerance >= 0.0;
    if !tolerance_ok || config.max_iterations == 0 {
        return Err(GprlError::InvalidConfig(format!(
            "tolerance must be ≥ 0 and the iteration cap ≥ 1 (got {}, {})",
            config.tolerance, config.max_iterations
        )));
    }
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
    if p.mean.nrows() != n * na || p.variance.nrows() != n * na {
        return Err(GprlError::Model(format!(
            "model returned {} rows for {} pairs",
            p.mean.nrows(),
            n * na
        )));
    }
    for r in 0..n * na {
        for d in 0..states.ncols() {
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
    Ok(p)
}

/// Spectral radius of a square matrix (max |λ|).
pub fn spectral_radius(m: MatRef<'_, f64>) -> Result<f64> {
    let eig = m
        .eigenvalues()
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
    let table = TransitionTable::new(problem.model, support, problem.actions, problem.reward)?;
    let absorbing: Vec<bool> = support
        .points()
        .iter()
        .map(|p| problem.absorbing.is_some_and(|a| (a.is_absorbing)(p)))
        .collect();
    let absorbing_value = problem.absorbing.map_or(0.0, |a| a.value);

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
    let mut value_gp = ValueGp::fit(support, &values, &config.value_gp, None, rng)?;
    let mut actions = vec![usize::MAX; n];
    let mut records = Vec::new();
    let (mut converged, mut diverged, mut violated) = (false, false, false);

    for iteration in 1..=config.max_iterations {
        let clock = std::time::Instant::now();
        let new_actions = greedy_actions(&table, &value_gp, config.gamma, &absorbing)?;
        let t_improve = clock.elapsed().as_secs_f64();
        let changed = new_actions
            .iter()
            .zip(&actions)
            .filter(|(a, b)| a != b)
            .count();
        actions = new_actions;
        let (mut p, r_sel) =
            evaluation_system(&table, &value_gp, &actions, &absorbing, absorbing_value);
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
            norm_bound = norm_bound.max(config.gamma * abs_sum);
            negative_mass = negative_mass.max(neg);
        }
        let last = iteration == config.max_iterations;
        let want_exact = match config.spectral_radius {
            SpectralRadius::Bound => false,
            SpectralRadius::EveryIteration => true,
            SpectralRadius::Final => last,
        };
        let new_values = solve_evaluation(p.as_ref(), &r_sel, config.gamma);
        let mut radius = None;
        let compute_radius = |p: &Mat<f64>| -> Result<f64> {
            let gp = Mat::from_fn(n, n, |i, j| config.gamma * p[(i, j)]);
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
        let done = mse < config.tolerance;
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
    Ok(PolicyIterationResult {
        iterations: records.len(),
        converged,
        diverged,
        contraction_violated: violated,
        records,
        values,
        support_actions: actions,
        absorbing,
        value_gp,
    })
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
