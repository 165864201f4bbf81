//! Evidence maximisation machinery shared by every model of fwpi.
//!
//! An [`Objective`] gives a value to maximise (a log marginal likelihood) and its gradient with
//! respect to natural parameters. [`maximise`] runs argmin's L-BFGS with the More–Thuente line
//! search on the unconstrained vector of a [`ParameterSpace`] from each given start and keeps
//! the best. A start whose first evaluation fails is recorded as failed and the others go on;
//! a start that fails later (a line-search step into a region where the Cholesky factorisation
//! gives up) keeps the best point it had reached.

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result};
use crate::progress::{FitProgress, FitStep};
use crate::transform::ParameterSpace;

/// A function of natural parameters to maximise, with its gradient.
pub trait Objective {
    /// The value (e.g. a log marginal likelihood) and its gradient with respect to every natural
    /// parameter (fixed ones included; their entries are ignored).
    fn evaluate(&self, params: &[f64]) -> Result<(f64, Vec<f64>)>;
}

impl<F: Fn(&[f64]) -> Result<(f64, Vec<f64>)>> Objective for F {
    fn evaluate(&self, params: &[f64]) -> Result<(f64, Vec<f64>)> {
        self(params)
    }
}

/// Settings of one L-BFGS run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimiserConfig {
    /// Iteration cap per start.
    pub max_iters: u64,
    /// L-BFGS memory.
    pub memory: usize,
    /// Stop when the unconstrained gradient's norm falls below this.
    pub grad_tol: f64,
    /// Stop when the objective changes by less than this (absolute) between iterations.
    pub cost_tol: f64,
    /// Stop a start whose best objective has stalled (None: run to the tolerances or the cap,
    /// as GPy does).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stall: Option<Stall>,
    /// Called after every evaluation (for a display; never part of a file or a hash).
    #[serde(skip)]
    pub progress: FitProgress,
}

/// When a start has stalled: its best objective rose by less than `relative` · max(|best|, 1)
/// over its last `evaluations` evaluations. A relative rule, as scipy's L-BFGS-B stops (GPy's
/// optimiser, `factr`), where [`OptimiserConfig::cost_tol`] is absolute: on a bound of 10⁵
/// from 10⁴ rows an absolute 10⁻⁷ is never reached, and the last hundreds of iterations move
/// the objective in its tenth digit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stall {
    /// The window, in objective evaluations (≥ 1).
    pub evaluations: usize,
    /// The least relative rise of the best objective over the window that goes on (> 0).
    pub relative: f64,
}

impl Default for OptimiserConfig {
    fn default() -> Self {
        Self {
            max_iters: 200,
            memory: 10,
            grad_tol: 1e-5,
            cost_tol: 1e-7,
            stall: None,
            progress: FitProgress::none(),
        }
    }
}

impl OptimiserConfig {
    pub(crate) fn validate(&self) -> Result<()> {
        let tolerances_ok = self.grad_tol >= 0.0 && self.cost_tol >= 0.0;
        let stall_ok = self
            .stall
            .is_none_or(|s| s.evaluations >= 1 && s.relative.is_finite() && s.relative > 0.0);
        if self.memory == 0 || !tolerances_ok || !stall_ok {
            return Err(GpError::InvalidConfig(format!(
                "optimiser needs memory ≥ 1, non-negative tolerances and a stall rule (if any) \
                 of ≥ 1 evaluations and a finite relative rise > 0: {self:?}"
            )));
        }
        Ok(())
    }
}

/// What happened to one start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartOutcome {
    /// Index of the start in the list given to [`maximise`].
    pub start: usize,
    /// Objective at the start (None if it could not be evaluated).
    pub initial_value: Option<f64>,
    /// Best objective reached (None if the start failed).
    pub value: Option<f64>,
    /// Natural parameters at the best point reached.
    pub params: Option<Vec<f64>>,
    /// L-BFGS iterations.
    pub iterations: u64,
    /// Objective evaluations.
    pub evaluations: usize,
    /// Why the run ended (argmin's termination reason, or the error that ended it).
    pub termination: String,
}

/// The best of several starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimisationResult {
    /// Natural parameters of the best start.
    pub params: Vec<f64>,
    /// Objective there.
    pub value: f64,
    /// Index of the best start.
    pub best_start: usize,
    /// Every start's outcome.
    pub starts: Vec<StartOutcome>,
}

struct Evaluation {
    u: Vec<f64>,
    cost: f64,
    grad_u: Vec<f64>,
}

struct Problem<'a, O: Objective> {
    objective: &'a O,
    space: &'a ParameterSpace,
    /// Multiplies the cost and gradient handed to argmin (see [`run_start`]).
    scale: std::cell::Cell<f64>,
    last: RefCell<Option<Evaluation>>,
    best: RefCell<Option<(f64, Vec<f64>)>>,
    evaluations: RefCell<usize>,
    progress: &'a FitProgress,
    start: usize,
    starts: usize,
    stall: Option<Stall>,
    /// The best objective after each evaluation (for the stall rule).
    best_history: RefCell<Vec<f64>>,
    /// Set when the stall rule ended the start.
    stalled: std::cell::Cell<bool>,
}

impl<O: Objective> Problem<'_, O> {
    fn eval(&self, u: &[f64]) -> std::result::Result<(f64, Vec<f64>), argmin::core::Error> {
        let scale = self.scale.get();
        if let Some(e) = self.last.borrow().as_ref()
            && e.u == u
        {
            return Ok((scale * e.cost, e.grad_u.iter().map(|g| scale * g).collect()));
        }
        if u.iter().any(|v| !v.is_finite()) {
            return Err(argmin::core::Error::msg(
                "optimiser produced a non-finite parameter",
            ));
        }
        *self.evaluations.borrow_mut() += 1;
        let x = self.space.to_natural(u);
        let (value, grad_x) = self
            .objective
            .evaluate(&x)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))?;
        if !value.is_finite() || grad_x.iter().any(|g| !g.is_finite()) {
            return Err(argmin::core::Error::msg(
                "objective or gradient is not finite",
            ));
        }
        if grad_x.len() != self.space.len() {
            return Err(argmin::core::Error::msg(format!(
                "objective returned a gradient of length {} for {} parameters",
                grad_x.len(),
                self.space.len()
            )));
        }
        let grad_u: Vec<f64> = self
            .space
            .gradient_to_unconstrained(u, &grad_x)
            .into_iter()
            .map(|g| -g)
            .collect();
        let best_value = {
            let mut best = self.best.borrow_mut();
            if best.as_ref().is_none_or(|(b, _)| value > *b) {
                *best = Some((value, x));
            }
            best.as_ref().map_or(value, |(b, _)| *b)
        };
        self.progress.report(&FitStep {
            start: self.start,
            starts: self.starts,
            evaluation: *self.evaluations.borrow(),
            value,
            best: best_value,
            output: None,
        });
        if let Some(stall) = self.stall {
            let mut history = self.best_history.borrow_mut();
            history.push(best_value);
            if history.len() > stall.evaluations {
                let before = history[history.len() - 1 - stall.evaluations];
                if best_value - before < stall.relative * best_value.abs().max(1.0) {
                    self.stalled.set(true);
                    return Err(argmin::core::Error::msg("stalled"));
                }
            }
        }
        let scaled = (scale * -value, grad_u.iter().map(|g| scale * g).collect());
        *self.last.borrow_mut() = Some(Evaluation {
            u: u.to_vec(),
            cost: -value,
            grad_u,
        });
        Ok(scaled)
    }
}

fn run_start<O: Objective>(
    objective: &O,
    space: &ParameterSpace,
    (index, starts): (usize, usize),
    start: &[f64],
    config: &OptimiserConfig,
) -> StartOutcome {
    let failed = |termination: String| StartOutcome {
        start: index,
        initial_value: None,
        value: None,
        params: None,
        iterations: 0,
        evaluations: 0,
        termination,
    };
    let u0 = match space.to_unconstrained(start) {
        Ok(u) => u,
        Err(e) => return failed(format!("invalid start: {e}")),
    };
    let problem = Problem {
        objective,
        space,
        scale: std::cell::Cell::new(1.0),
        last: RefCell::new(None),
        best: RefCell::new(None),
        evaluations: RefCell::new(0),
        progress: &config.progress,
        start: index,
        starts,
        stall: config.stall,
        best_history: RefCell::new(Vec::new()),
        stalled: std::cell::Cell::new(false),
    };
    let initial = match problem.eval(&u0) {
        Ok((c, g)) => {
            // argmin's L-BFGS takes its first step along −g with unit step length. scipy's
            // L-BFGS-B (GPy's optimiser) scales that step to 1/‖g‖; without it a steep start
            // (a log likelihood of −870 with gradients in the thousands) jumps straight to a
            // bound of the length scales. Scaling the objective by 1/‖g₀‖ does the same; L-BFGS
            // is invariant to it afterwards, and the tolerances are scaled along so that they
            // keep their meaning on the unscaled objective.
            let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm > 1.0 && norm.is_finite() {
                problem.scale.set(1.0 / norm);
            }
            -c
        }
        Err(e) => {
            let mut f = failed(format!("start could not be evaluated: {e}"));
            f.evaluations = 1;
            return f;
        }
    };
    let mut iterations = 0;
    let termination = if u0.is_empty() {
        "no free parameters".to_string()
    } else {
        let scale = problem.scale.get();
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), config.memory)
            .with_tolerance_grad(config.grad_tol * scale)
            .and_then(|s| s.with_tolerance_cost(config.cost_tol * scale));
        match solver {
            Err(e) => format!("invalid solver settings: {e}"),
            Ok(solver) => {
                let run = Executor::new(&problem, solver)
                    .configure(|s| s.param(u0.clone()).max_iters(config.max_iters))
                    .run();
                match run {
                    Ok(res) => {
                        iterations = res.state().get_iter();
                        res.state()
                            .get_termination_reason()
                            .map_or_else(|| "running".to_string(), |r| r.text().to_string())
                    }
                    Err(e) => format!("stopped early: {e}"),
                }
            }
        }
    };
    // The stall rule ends a start by failing an evaluation, which argmin reports as the line
    // search's end (or as an error): say why it ended.
    let termination = match config.stall {
        Some(stall) if problem.stalled.get() => format!(
            "stalled: the best objective rose by less than {:e} (relative) over the last {} \
             evaluations",
            stall.relative, stall.evaluations
        ),
        _ => termination,
    };
    let evaluations = *problem.evaluations.borrow();
    let (value, params) = problem
        .best
        .into_inner()
        .expect("the start was evaluated successfully above");
    StartOutcome {
        start: index,
        initial_value: Some(initial),
        value: Some(value),
        params: Some(params),
        iterations,
        evaluations,
        termination,
    }
}

// argmin's Executor takes the problem by value; a shared reference is enough, so the best point
// seen survives an error inside the run.
impl<O: Objective> CostFunction for &Problem<'_, O> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        self.eval(u).map(|(c, _)| c)
    }
}

impl<O: Objective> Gradient for &Problem<'_, O> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, u: &Vec<f64>) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        self.eval(u).map(|(_, g)| g)
    }
}

/// Maximises `objective` over `space` from every start (natural parameter vectors, fixed entries
/// overwritten by their fixed values) and returns the best; ties go to the earlier start.
pub fn maximise<O: Objective>(
    objective: &O,
    space: &ParameterSpace,
    starts: &[Vec<f64>],
    config: &OptimiserConfig,
) -> Result<OptimisationResult> {
    config.validate()?;
    if starts.is_empty() {
        return Err(GpError::InvalidConfig(
            "at least one start is needed".into(),
        ));
    }
    let outcomes: Vec<StartOutcome> = starts
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let start = &space.with_fixed_checked(s);
            run_start(objective, space, (i, starts.len()), start, config)
        })
        .collect();
    let best = outcomes
        .iter()
        .filter_map(|o| o.value.map(|v| (o.start, v)))
        .fold(None::<(usize, f64)>, |acc, (i, v)| match acc {
            Some((_, b)) if b >= v => acc,
            _ => Some((i, v)),
        });
    match best {
        Some((i, v)) => Ok(OptimisationResult {
            params: outcomes[i]
                .params
                .clone()
                .expect("a start with a value has parameters"),
            value: v,
            best_start: i,
            starts: outcomes,
        }),
        None => Err(GpError::OptimisationFailed {
            starts: outcomes.len(),
            first_error: outcomes[0].termination.clone(),
        }),
    }
}

impl ParameterSpace {
    fn with_fixed_checked(&self, x: &[f64]) -> Vec<f64> {
        if x.len() == self.len() {
            self.with_fixed(x)
        } else {
            // Wrong length: leave it to `to_unconstrained` to report the mismatch.
            x.to_vec()
        }
    }
}

/// A standard normal draw by the Box–Muller transform (our own, so the numbers depend only on
/// the generator's stream).
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    use rand::RngExt;
    loop {
        let u1: f64 = rng.random();
        if u1 > 0.0 {
            let u2: f64 = rng.random();
            return (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        }
    }
}

/// A log-uniform draw in [lo, hi] (0 < lo ≤ hi).
pub fn log_uniform<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    use rand::RngExt;
    let t: f64 = rng.random();
    (lo.ln() + t * (hi.ln() - lo.ln())).exp()
}
