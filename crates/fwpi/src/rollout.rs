//! Rollouts of an agent on a true environment, and the paper's metrics.

use envs::Env;
use serde::{Deserialize, Serialize};

use crate::agent::Agent;
use crate::error::{FwpiError, Result};

/// One episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// The start state and every state reached after each step.
    pub states: Vec<Vec<f64>>,
    /// The action taken at each step.
    pub actions: Vec<Vec<f64>>,
    /// Whether the episode ended in a terminal state before the step cap.
    pub terminated: bool,
}

impl Rollout {
    /// Steps taken.
    pub fn steps(&self) -> usize {
        self.actions.len()
    }
}

/// Runs the agent from `start` until the environment's terminal condition or `max_steps`.
pub fn rollout(agent: &Agent, env: &dyn Env, start: Vec<f64>, max_steps: usize) -> Result<Rollout> {
    let mut states = vec![start];
    let mut actions = Vec::new();
    let mut terminated = env.is_terminal(&states[0]);
    while !terminated && actions.len() < max_steps {
        let s = states.last().expect("states start non-empty");
        let a = agent.act_in_model_units(s)?;
        let next = env.step(s, &a)?;
        terminated = env.is_terminal(&next);
        actions.push(a);
        states.push(next);
    }
    Ok(Rollout {
        states,
        actions,
        terminated,
    })
}

/// How an episode is scored (docs/experiments.md §11).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Metric {
    /// Σ_t ‖s_t\[dims\] − goal‖² over the states reached after each step, `horizon` steps; each
    /// step missing after termination adds `padding` (mountain car: 0, the goal was reached;
    /// cart-pole: 2.4² + 0.20944², the pole fell). Lower is better.
    SumSquaredDistance {
        /// Dimensions measured.
        dims: Vec<usize>,
        /// Goal on those dimensions.
        goal: Vec<f64>,
        /// Steps scored.
        horizon: usize,
        /// Added for each step missing after termination.
        padding: f64,
    },
    /// `scale · s_T[dim]` after the last step (the wind farm's power in MW). Higher is better.
    FinalValue {
        /// Dimension.
        dim: usize,
        /// Scale factor.
        scale: f64,
    },
    /// The fraction of an optimal gain the last state reaches, `(s_T[dim] − zero) / (optimum −
    /// zero)`: 1 at the optimum, 0 at the baseline, negative below it (a yaw row's power
    /// against its power at zero yaw and at the optimal yaws). Higher is better.
    GainFraction {
        /// Dimension.
        dim: usize,
        /// The baseline value of that dimension (the power at zero yaw, state units).
        zero: f64,
        /// Its optimal value (the power at the optimal yaws, state units), > `zero`.
        optimum: f64,
    },
}

impl Metric {
    /// The score of an episode (an error for a metric that does not fit the episode's states,
    /// see [`Metric::check`], or an episode without states).
    pub fn score(&self, rollout: &Rollout) -> Result<f64> {
        let Some(last) = rollout.states.last() else {
            return Err(FwpiError::Invalid("an episode without states".into()));
        };
        for s in &rollout.states {
            self.check(s.len())?;
        }
        Ok(match self {
            Metric::SumSquaredDistance {
                dims,
                goal,
                horizon,
                padding,
            } => {
                let reached = &rollout.states[1..];
                let scored = reached.len().min(*horizon);
                let sum: f64 = reached[..scored]
                    .iter()
                    .map(|s| {
                        dims.iter()
                            .zip(goal)
                            .map(|(&d, g)| (s[d] - g).powi(2))
                            .sum::<f64>()
                    })
                    .sum();
                sum + (horizon - scored) as f64 * padding
            }
            Metric::FinalValue { dim, scale } => scale * last[*dim],
            Metric::GainFraction { dim, zero, optimum } => (last[*dim] - zero) / (optimum - zero),
        })
    }

    /// Checks the metric against a system of `state_dim` state dimensions: every scored dimension
    /// exists, one goal coordinate per dimension, all numbers finite.
    pub fn check(&self, state_dim: usize) -> Result<()> {
        let invalid = |what: String| Err(FwpiError::Invalid(format!("metric: {what}")));
        match self {
            Metric::SumSquaredDistance {
                dims,
                goal,
                padding,
                ..
            } => {
                if dims.len() != goal.len() {
                    return invalid(format!(
                        "{} dimensions but {} goal coordinates",
                        dims.len(),
                        goal.len()
                    ));
                }
                if let Some(d) = dims.iter().find(|&&d| d >= state_dim) {
                    return invalid(format!("dimension {d} of a {state_dim}-dimensional state"));
                }
                if !(goal.iter().all(|g| g.is_finite()) && padding.is_finite()) {
                    return invalid("goal and padding must be finite".into());
                }
            }
            Metric::FinalValue { dim, scale } => {
                if *dim >= state_dim {
                    return invalid(format!(
                        "dimension {dim} of a {state_dim}-dimensional state"
                    ));
                }
                if !scale.is_finite() {
                    return invalid(format!("scale {scale} is not finite"));
                }
            }
            Metric::GainFraction { dim, zero, optimum } => {
                if *dim >= state_dim {
                    return invalid(format!(
                        "dimension {dim} of a {state_dim}-dimensional state"
                    ));
                }
                if !(zero.is_finite() && optimum.is_finite() && optimum > zero) {
                    return invalid(format!(
                        "the optimum {optimum} must be finite and above the baseline {zero}"
                    ));
                }
            }
        }
        Ok(())
    }

    /// Whether lower scores are better.
    pub fn lower_is_better(&self) -> bool {
        matches!(self, Metric::SumSquaredDistance { .. })
    }

    /// An axis label of the metric that names its kind and direction, whatever the
    /// benchmark ([`crate::BenchmarkName::metric_label`] names the state dimensions of the paper's).
    pub fn label(&self) -> &'static str {
        match self {
            Metric::SumSquaredDistance { .. } => "Σ squared distance to the goal, lower is better",
            Metric::FinalValue { .. } => "final value, higher is better",
            Metric::GainFraction { .. } => "fraction of the optimal gain, higher is better",
        }
    }
}

/// What counts as a success (docs/experiments.md §11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Success {
    /// The episode reached a terminal (goal) state within the cap (mountain car).
    ReachedGoal,
    /// The episode ran the full cap without terminating (cart-pole).
    Survived,
    /// No success criterion (wind farm).
    None,
}

impl Success {
    /// Whether the episode succeeded (None for experiments without a criterion).
    pub fn of(&self, rollout: &Rollout, max_steps: usize) -> Option<bool> {
        match self {
            Success::ReachedGoal => Some(rollout.terminated),
            Success::Survived => Some(!rollout.terminated && rollout.steps() >= max_steps),
            Success::None => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::experiment::{Benchmark, Experiment};

    #[test]
    fn labels_name_the_kind_and_the_direction() {
        let mc = Benchmark::mountain_car();
        assert_eq!(
            mc.metric.label(),
            "Σ squared distance to the goal, lower is better"
        );
        assert_eq!(
            mc.name.metric_label(),
            "Σ_t ‖(x, v/0.07) − goal‖², lower is better"
        );
        let wind = Benchmark::wind_farm();
        assert_eq!(wind.metric.label(), "final value, higher is better");
        assert_eq!(
            wind.name.metric_label(),
            "final power (MW), higher is better"
        );
        // Every benchmark of the study has a label that says which way is better, and says it
        // the way its metric orders runs.
        for e in Experiment::all() {
            for c in &e.cases {
                let label = c.benchmark.name.metric_label();
                let lower = c.benchmark.metric.lower_is_better();
                assert_eq!(
                    label.ends_with("lower is better"),
                    lower,
                    "{}",
                    c.benchmark.name
                );
            }
        }
    }
}
