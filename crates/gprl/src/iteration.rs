//! GP policy iteration: the loop (the maths are on [`policy_iteration`]).

mod config;
mod evaluation;
mod held;
mod improvement;
mod transition_table;

pub use config::{
    Absorbing, Convergence, Operator, PolicyIterationConfig, Problem, SpectralRadius,
    ValidPolicyIteration,
};
pub(crate) use config::{check_repeat, discount, one};
pub use evaluation::{evaluation_system, solve_evaluation, spectral_radius};
use held::{KERNEL_ROW_BUDGET, KernelRows, evaluate_held, explicit_operator};
pub use improvement::greedy_actions;
use improvement::greedy_by;
pub use transition_table::TransitionTable;
pub(crate) use transition_table::{predict_held, predict_held_pairs};

use faer::{Mat, MatRef};
use gp_core::internal::dot;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::search::ActionSearch;
use crate::value::ValueGp;

/// Diagnostics of one iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// 1-based iteration number.
    pub iteration: usize,
    /// mean((v_new − v_old)²).
    pub mean_squared_change: f64,
    /// ‖γP‖_∞ = γ max_i Σ_j |P_ij| (≥ the spectral radius), where P was formed: every
    /// iteration of the explicit form (evidence refits, the paper), the last iteration of the
    /// held form (or every one under [`SpectralRadius::EveryIteration`]).
    pub norm_bound: Option<f64>,
    /// ρ(γP) when computed.
    pub spectral_radius: Option<f64>,
    /// The largest negative mass of a row of P, max_i Σ_j max(−P_ij, 0), where P was formed
    /// (as `norm_bound`).
    pub max_negative_row_mass: Option<f64>,
    /// Smallest and largest support value.
    pub min_value: f64,
    /// Largest support value.
    pub max_value: f64,
    /// Support states whose greedy action changed (all of them at the first iteration).
    pub actions_changed: usize,
    /// Wall time of the improvement step, of the evaluation (building P, the solve and the
    /// diagnostics), and of the value-GP refit, in seconds. Not serialised (zero when read
    /// back): a serialised record is the computation's, the same in every run of it.
    #[serde(default, skip_serializing)]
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
    /// Per support state, the action the planning search ([`PolicyIterationConfig::search`])
    /// found better than its greedy grid action at the last improvement (the evaluation
    /// followed it), or None (no search, no better action, or an absorbing state).
    pub support_search: Vec<Option<Vec<f64>>>,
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
/// spectral radius itself when asked, and the smallest support value (under held
/// hyperparameters P is formed at the last iteration only; see below).
///
/// ## Held hyperparameters
///
/// When the value GP keeps its hyperparameters between fits ([`crate::ValueHyperparameters`]
/// other than evidence) and the operator is the closed form, C = K_V + σ²I and every
/// W(μ_ia, σ²_ia) stay the same for the rest of the run, and the iteration works in the
/// coordinates β = C⁻¹v: improvement is Q = r + γ W β (one pass over the kernel rows, kept while
/// they fit 512 MiB, recomputed block by block otherwise) and evaluation solves
/// (C − γ W_sel) β = r, v = r + γ W_sel β. Neither K_inv nor the (N·A) × N product W K_inv is
/// formed on the way; P = W_sel K_inv is formed at the last iteration for its diagnostics
/// (docs/derivations.md §6.7).
///
/// ## Held actions (macro-actions)
///
/// With `action_repeat` k > 1 a decision holds its action for k steps: the transition table
/// predicts k steps ahead, each from the previous step's predicted mean (the variances as the
/// model propagates them, [`crate::TransitionModel::predict_uncertain`]), its reward is the
/// discounted sum Σ_{t=1..k} γ^{t−1} r(μ_t, σ²_t) of the steps' expected rewards, and the
/// continuation is discounted by γ^k. A state's absorbing region is checked at the support
/// states only, not along a held action's steps.
///
/// ## Actions beyond the grid
///
/// With [`PolicyIterationConfig::search`] (held form only), every improvement refines each
/// support state's greedy grid action a₀ by a compass search of the action box on
/// Q_i(a) = r(s_i, a) + γ^k W(μ_ia, σ²_ia)ᵀ β ([`crate::ActionSearch`]; all states' trials of a
/// round are predicted as one batch), and where the searched action's Q beats a₀'s, the
/// evaluation takes its row: W_sel,i = W(μ_ia, σ²_ia) and r_i its held reward, predicted for
/// that action. The policy counts as unchanged when every grid action and every searched action
/// is the previous iteration's, which gives the same values exactly. Each improvement costs
/// 2·(action dimensions)·rounds held predictions and kernel rows per support state at most.
pub fn policy_iteration<R: Rng + ?Sized>(
    problem: &Problem<'_>,
    config: &PolicyIterationConfig,
    rng: &mut R,
) -> Result<PolicyIterationResult> {
    config.check(problem)?.run(rng)
}

/// What one improvement + evaluation produced, before the convergence test.
struct Step {
    actions: Vec<usize>,
    /// The searched action per support state where it beat the grid's.
    searched: Vec<Option<Vec<f64>>>,
    /// The held form's W_sel (the explicit form's P is `p`).
    w_sel: Option<Mat<f64>>,
    /// The new support values (non-finite where the evaluation diverged).
    values: Vec<f64>,
    /// P of the greedy actions where it was formed (the explicit form forms it every
    /// iteration; the held form only where a diagnostic needs it).
    p: Option<Mat<f64>>,
    t_improve: f64,
}

/// ‖γP‖_∞ and the largest negative row mass of P.
fn operator_norms(p: &Mat<f64>, gamma: f64) -> (f64, f64) {
    let (n, m) = (p.nrows(), p.ncols());
    let mut norm_bound: f64 = 0.0;
    let mut negative_mass: f64 = 0.0;
    for i in 0..n {
        let (mut abs_sum, mut neg) = (0.0, 0.0);
        for j in 0..m {
            let v = p[(i, j)];
            abs_sum += v.abs();
            if v < 0.0 {
                neg -= v;
            }
        }
        norm_bound = norm_bound.max(gamma * abs_sum);
        negative_mass = negative_mass.max(neg);
    }
    (norm_bound, negative_mass)
}

/// The held form's state: the basis its kernel rows and C belong to.
struct HeldBasis {
    gp: ValueGp,
    rows: KernelRows,
    covariance: Mat<f64>,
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
        // Kernel rows and C of the basis the held form works in, while hyperparameters are held
        // (the explicit form, with P = W K_inv every iteration, is the paper's and serves the
        // row-normalised operator).
        let held_form = config.operator == Operator::ClosedForm;
        let mut held: Option<HeldBasis> = None;
        let mut actions = vec![usize::MAX; n];
        let mut searched: Vec<Option<Vec<f64>>> = vec![None; n];
        let mut records = Vec::new();
        let (mut converged, mut diverged, mut violated) = (false, false, false);

        for iteration in 1..=config.max_iterations {
            let clock = std::time::Instant::now();
            if held.as_ref().is_some_and(|h| !h.gp.shares_basis(&value_gp)) {
                held = None;
            }
            if held.is_none() && held_form && value_config.holds(&value_gp) {
                held = Some(HeldBasis {
                    rows: KernelRows::new(&table, &value_gp, KERNEL_ROW_BUDGET),
                    covariance: value_gp.covariance()?,
                    gp: value_gp.clone(),
                });
            }
            let last = iteration == config.max_iterations;
            let step = match &held {
                Some(h) => {
                    self.held_step(&table, h, &value_gp, &absorbing, absorbing_value, clock)?
                }
                None => {
                    self.explicit_step(&table, &value_gp, &absorbing, absorbing_value, clock)?
                }
            };
            let changed = (0..n)
                .filter(|&i| step.actions[i] != actions[i] || step.searched[i] != searched[i])
                .count();
            actions = step.actions;
            searched = step.searched;
            let new_values = step.values;
            let finite = new_values.iter().all(|v| v.is_finite());
            let mse = new_values
                .iter()
                .zip(&values)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                / n as f64;
            let done = finite
                && match config.convergence {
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
            // The held form forms P only where the diagnostics of the loop's last iteration (or
            // of every iteration, when asked) need it.
            let p = match step.p {
                Some(p) => Some(p),
                None if !finite
                    || done
                    || last
                    || config.spectral_radius == SpectralRadius::EveryIteration =>
                {
                    let w_sel = step.w_sel.as_ref().expect("only the held form defers P");
                    Some(explicit_operator(w_sel.as_ref(), value_gp.k_inv()?))
                }
                None => None,
            };
            let norms = p.as_ref().map(|p| operator_norms(p, gamma));
            let compute_radius = |p: &Mat<f64>| -> Result<f64> {
                let gp = Mat::from_fn(n, n, |i, j| gamma * p[(i, j)]);
                spectral_radius(gp.as_ref())
            };
            if !finite {
                diverged = true;
                let rho = compute_radius(p.as_ref().expect("formed for a divergence"))?;
                violated |= rho >= 1.0;
                records.push(IterationRecord {
                    iteration,
                    mean_squared_change: f64::INFINITY,
                    norm_bound: norms.map(|n| n.0),
                    spectral_radius: Some(rho),
                    max_negative_row_mass: norms.map(|n| n.1),
                    min_value: f64::NAN,
                    max_value: f64::NAN,
                    actions_changed: changed,
                    seconds: [
                        step.t_improve,
                        clock.elapsed().as_secs_f64() - step.t_improve,
                        0.0,
                    ],
                });
                break;
            }
            let want_exact = match config.spectral_radius {
                SpectralRadius::Bound => false,
                SpectralRadius::EveryIteration => true,
                SpectralRadius::Final => last,
            };
            let mut radius = None;
            if want_exact || (done && config.spectral_radius == SpectralRadius::Final) {
                let rho = compute_radius(p.as_ref().expect("formed where a radius is wanted"))?;
                violated |= rho >= 1.0;
                radius = Some(rho);
            }
            values = new_values;
            let t_eval = clock.elapsed().as_secs_f64() - step.t_improve;
            value_gp = ValueGp::fit(value_config, &values, Some(&value_gp), rng)?;
            let t_fit = clock.elapsed().as_secs_f64() - step.t_improve - t_eval;
            records.push(IterationRecord {
                iteration,
                mean_squared_change: mse,
                norm_bound: norms.map(|n| n.0),
                spectral_radius: radius,
                max_negative_row_mass: norms.map(|n| n.1),
                min_value: values.iter().cloned().fold(f64::INFINITY, f64::min),
                max_value: values.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
                actions_changed: changed,
                seconds: [step.t_improve, t_eval, t_fit],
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
            support_search: searched,
            absorbing,
            value_gp,
            setup_seconds,
        })
    }

    /// The explicit form (the paper's): greedy actions with the value GP's β, P = W_sel K_inv,
    /// (row-normalised where asked), and the LU solve of (I − γP) v = r.
    fn explicit_step(
        &self,
        table: &TransitionTable,
        value_gp: &ValueGp,
        absorbing: &[bool],
        absorbing_value: f64,
        clock: std::time::Instant,
    ) -> Result<Step> {
        let gamma = self.config().decision_discount();
        let actions = greedy_actions(table, value_gp, gamma, absorbing)?;
        let t_improve = clock.elapsed().as_secs_f64();
        let (mut p, r_sel) =
            evaluation_system(table, value_gp, &actions, absorbing, absorbing_value)?;
        let n = table.points();
        if self.config().operator == Operator::RowNormalised {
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
        let values = solve_evaluation(p.as_ref(), &r_sel, gamma);
        Ok(Step {
            searched: vec![None; actions.len()],
            actions,
            values,
            p: Some(p),
            w_sel: None,
            t_improve,
        })
    }

    /// The held form (module `held`): Q = r + γ W β over the kept or recomputed kernel rows,
    /// refined by the planning search where there is one, then (C − γ W_sel) β = r.
    fn held_step(
        &self,
        table: &TransitionTable,
        basis: &HeldBasis,
        value_gp: &ValueGp,
        absorbing: &[bool],
        absorbing_value: f64,
        clock: std::time::Instant,
    ) -> Result<Step> {
        let gamma = self.config().decision_discount();
        let wb = basis.rows.times(table, &basis.gp, value_gp.beta());
        let actions = greedy_by(table, absorbing, |r| gamma * wb[r])?;
        let rows = selected_rows(table, &actions, absorbing);
        let found = match &self.config().search {
            Some(search) => {
                let starts: Vec<(usize, f64)> = rows
                    .iter()
                    .enumerate()
                    .filter_map(|(i, r)| r.map(|r| (i, table.reward[r] + gamma * wb[r])))
                    .collect();
                search_support(
                    self.problem(),
                    self.config(),
                    search,
                    &basis.gp,
                    value_gp.beta(),
                    &actions,
                    &starts,
                )?
            }
            None => Vec::new(),
        };
        let t_improve = clock.elapsed().as_secs_f64();
        let mut w_sel = basis.rows.selected(table, &basis.gp, &rows);
        let mut r_sel: Vec<f64> = rows
            .iter()
            .map(|r| r.map_or(absorbing_value, |r| table.reward[r]))
            .collect();
        let mut searched = vec![None; actions.len()];
        for (i, better) in found {
            for (j, &w) in better.kernel_row.iter().enumerate() {
                w_sel[(i, j)] = w;
            }
            r_sel[i] = better.reward;
            searched[i] = Some(better.action);
        }
        let (values, _beta) =
            evaluate_held(basis.covariance.as_ref(), w_sel.as_ref(), &r_sel, gamma);
        Ok(Step {
            actions,
            searched,
            values,
            p: None,
            w_sel: Some(w_sel),
            t_improve,
        })
    }
}

/// The table row of each support state's action (None for an absorbing state).
fn selected_rows(
    table: &TransitionTable,
    actions: &[usize],
    absorbing: &[bool],
) -> Vec<Option<usize>> {
    actions
        .iter()
        .zip(absorbing)
        .enumerate()
        .map(|(i, (&a, &abs))| (!abs).then(|| table.row(i, a)))
        .collect()
}

/// What the evaluation needs of a searched action: its expected kernel row W(μ, σ²) and its
/// held reward.
struct Better {
    action: Vec<f64>,
    kernel_row: Vec<f64>,
    reward: f64,
}

/// The planning search (module doc of [`crate::search`]): from each start (support state i,
/// Q of its greedy grid action `actions[i]`), a compass search of the action box on
/// Q_i(a) = r(s_i, a) + γ^k W(μ_ia, σ²_ia)ᵀ β, all states' trials of a round predicted as one
/// batch. Returns the states whose search beat the grid, with what their evaluation needs.
fn search_support(
    problem: &Problem<'_>,
    config: &PolicyIterationConfig,
    search: &ActionSearch,
    basis: &ValueGp,
    beta: &[f64],
    actions: &[usize],
    starts: &[(usize, f64)],
) -> Result<Vec<(usize, Better)>> {
    let support = problem.support.matrix();
    let (n, dims) = (support.nrows(), support.ncols());
    let gamma = config.decision_discount();
    let predict = |states: &[usize], batch: MatRef<'_, f64>| {
        let s = Mat::from_fn(batch.nrows(), dims, |r, d| support[(states[r], d)]);
        predict_held_pairs(
            problem.model,
            s.as_ref(),
            batch,
            problem.reward,
            config.action_repeat,
            config.gamma,
        )
    };
    let mut row = vec![0.0; n];
    let kernel_row = |pred: &crate::model::GaussianStates, r: usize, out: &mut [f64]| {
        let mean: Vec<f64> = (0..dims).map(|d| pred.mean[(r, d)]).collect();
        let var: Vec<f64> = (0..dims).map(|d| pred.variance[(r, d)]).collect();
        basis.expected_kernel_row(&mean, &var, out);
    };
    let found = search.run_batch(
        starts
            .iter()
            .map(|&(i, q)| (problem.actions[actions[i]].clone(), q))
            .collect(),
        |items, batch| {
            let states: Vec<usize> = items.iter().map(|&k| starts[k].0).collect();
            let (pred, rewards) = predict(&states, batch.as_ref())?;
            Ok((0..batch.nrows())
                .map(|r| {
                    kernel_row(&pred, r, &mut row);
                    rewards[r] + gamma * dot(&row, beta)
                })
                .collect())
        },
    )?;
    let better: Vec<(usize, Vec<f64>)> = found
        .into_iter()
        .zip(starts)
        .filter(|((_, q), (_, q0))| q > q0)
        .map(|((a, _), &(i, _))| (i, a))
        .collect();
    if better.is_empty() {
        return Ok(Vec::new());
    }
    let states: Vec<usize> = better.iter().map(|(i, _)| *i).collect();
    let batch = Mat::from_fn(better.len(), problem.model.action_dim(), |r, d| {
        better[r].1[d]
    });
    let (pred, rewards) = predict(&states, batch.as_ref())?;
    Ok(better
        .into_iter()
        .enumerate()
        .map(|(r, (i, action))| {
            let mut w = vec![0.0; n];
            kernel_row(&pred, r, &mut w);
            (
                i,
                Better {
                    action,
                    kernel_row: w,
                    reward: rewards[r],
                },
            )
        })
        .collect())
}
