//! GP policy iteration: the loop (the maths are on [`policy_iteration`]).

mod config;
mod evaluation;
mod improvement;
mod transition_table;

pub use config::{
    Absorbing, Convergence, Operator, PolicyIterationConfig, Problem, SpectralRadius,
    ValidPolicyIteration,
};
pub(crate) use config::{check_repeat, discount, one};
pub use evaluation::{
    evaluation_system, evaluation_system_held, solve_evaluation, spectral_radius,
};
pub use improvement::{greedy_actions, greedy_actions_held};
pub use transition_table::TransitionTable;
pub(crate) use transition_table::predict_held;

use faer::Mat;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::value::ValueGp;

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

/// Runs GP policy iteration: checks `config` against `problem` once
/// ([`PolicyIterationConfig::check`]) and runs it ([`ValidPolicyIteration::run`]).
///
/// GP policy iteration (Rasmussen & Kuss 2003, as the paper uses it; docs/derivations.md).
///
/// ```text
/// v ← R(s_i)                                           (immediate reward at the support points)
/// fit the value GP to v
/// repeat
///   improvement:  a*_i = argmax_a  r(μ_ia, σ²_ia) + γ W(μ_ia, σ²_ia)ᵀ K_inv v     (first a wins ties)
///   evaluation:   P_i = W(μ_ia*, σ²_ia*)ᵀ K_inv,   solve (I − γP) v = r(a*)         (faer LU)
///   refit the value GP to v
/// until converged (the paper: mean((v_new − v_old)²) < tolerance) or the iteration cap
/// ```
///
/// The same raw v is used in both steps (the reference code used standardised values in the
/// improvement step, a scale slip not copied here). Support states an environment declares
/// absorbing (cart-pole's failure states) keep their fixed value: their rows of P are zero and
/// their r is that value, so the solve returns it there and the value GP carries the drop into
/// the look-ahead.
///
/// P = W K_inv is not a stochastic matrix: GP interpolation weights have negative lobes, and γP
/// can have spectral radius ≥ 1, in which case the closed form gives exploding or negative
/// values. Every iteration reports ‖γP‖_∞ (a cheap upper bound on the spectral radius), the
/// spectral radius itself when asked, and the smallest support value.
///
/// ## Held hyperparameters
///
/// When the value GP keeps its hyperparameters between fits ([`crate::ValueHyperparameters`]
/// other than evidence), K_inv and every W(μ_ia, σ²_ia) stay the same for the rest of the run, so
/// M = W_all K_inv (one row per support state and action) is formed once; improvement is then
/// Q = r + γ M v (a matrix–vector product) and P is M's rows of the greedy actions.
///
/// ## Held actions (macro-actions)
///
/// With `action_repeat` k > 1 a decision holds its action for k steps: the transition table
/// predicts k steps ahead, each from the previous step's predicted mean (the variances as the
/// model propagates them, [`crate::TransitionModel::predict_uncertain`]), its reward is the
/// discounted sum Σ_{t=1..k} γ^{t−1} r(μ_t, σ²_t) of the steps' expected rewards, and the
/// continuation is discounted by γ^k. A state's absorbing region is checked at the support
/// states only, not along a held action's steps.
pub fn policy_iteration<R: Rng + ?Sized>(
    problem: &Problem<'_>,
    config: &PolicyIterationConfig,
    rng: &mut R,
) -> Result<PolicyIterationResult> {
    config.check(problem)?.run(rng)
}

impl ValidPolicyIteration<'_> {
    /// Runs GP policy iteration on the problem the settings were checked for (the loop in the
    /// docs of [`policy_iteration`]). `rng` is passed to the value GP's evidence fits only.
    pub fn run<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<PolicyIterationResult> {
        let (problem, config, value_config) = (self.problem(), self.config(), self.value_gp());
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
        let mut value_gp = ValueGp::fit(value_config, &values, None, rng)?;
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
            if held.is_none() && value_config.holds(&value_gp) {
                held = Some((value_gp.clone(), table.propagator(&value_gp)));
            }
            let new_actions = match &held {
                Some((_, m)) => {
                    greedy_actions_held(&table, m.as_ref(), &values, gamma, &absorbing)?
                }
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
                Some((_, m)) => evaluation_system_held(
                    &table,
                    m.as_ref(),
                    &actions,
                    &absorbing,
                    absorbing_value,
                ),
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
            value_gp = ValueGp::fit(value_config, &values, Some(&value_gp), rng)?;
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
}
