//! One seeded run of a case.

use std::time::Instant;

use faer::Mat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, learn, learn_with_true_dynamics};
use crate::error::Result;
use crate::model::TargetType;
use crate::planner::Planner;
use crate::problem::ProblemSpec;
use crate::rollout::rollout;
use crate::study::{RunRecord, computation_hash, config_hash};

use super::Case;

/// Points per side of the grid the record's `value_mean_variance` averages over.
const VALUE_GRID: usize = 100;

/// An n × n grid over the first two dimensions of `bounds` (others at their centre), row-major
/// with the first dimension fastest; n = 1 is the box's centre.
pub fn value_grid(bounds: &[(f64, f64)], n: usize) -> Mat<f64> {
    let dims = bounds.len();
    Mat::from_fn(n * n, dims, |r, d| {
        let (lo, hi) = bounds[d];
        let t = |k: usize| {
            if n == 1 {
                0.5 * (lo + hi)
            } else {
                lo + (hi - lo) * k as f64 / (n - 1) as f64
            }
        };
        match d {
            0 => t(r % n),
            1 => t(r / n),
            _ => 0.5 * (lo + hi),
        }
    })
}

/// The result of one run: the record and the agent (for figures of the value function).
pub struct RunOutput {
    /// The record.
    pub record: RunRecord,
    /// The learned agent.
    pub agent: Agent,
    /// Where the run's time went.
    pub stages: StageSeconds,
}

/// Wall time of each stage of a run, in seconds ([`run`] fills it; the learner's share comes
/// from [`crate::Timings`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageSeconds {
    /// Drawing the support set and the fleet's transition batches.
    pub sample: f64,
    /// Fitting the transition GPs.
    pub transition_fit: f64,
    /// The transition table: every support state and action through the model.
    pub transition_table: f64,
    /// Policy improvement (all iterations).
    pub improvement: f64,
    /// Policy evaluation (all iterations).
    pub evaluation: f64,
    /// Value-GP fits (all iterations, the first included).
    pub value_fit: f64,
    /// The rollout of the learned policy.
    pub rollout: f64,
    /// The value GP's mean variance on a 100 × 100 grid (a reported diagnostic).
    pub value_grid: f64,
    /// The whole run.
    pub total: f64,
}

/// Runs one case for `target` with `seed`.
pub fn run(experiment: &str, case: &Case, target: TargetType, seed: u64) -> Result<RunOutput> {
    let start = Instant::now();
    let b = &case.benchmark;
    let fleet = b.fleet()?;
    let env = fleet.target();
    // The benchmark as a problem spec: learning knows the system only through it.
    let problem = ProblemSpec::of(b)?.check()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (problem, support, batches) = match b.derived {
        None => {
            let support = problem.support_set(&mut rng)?;
            (problem, support, fleet.sample(&mut rng)?)
        }
        // Settings derived from the run's own transitions: the data first, then the design.
        Some(rule) => {
            let batches = fleet.sample(&mut rng)?;
            let (problem, _) = problem.with_derived_settings(&batches, rule)?;
            let support = problem.support_set(&mut rng)?;
            (problem, support, batches)
        }
    };
    let sample_seconds = start.elapsed().as_secs_f64();
    let agent = match target {
        TargetType::Oracle => {
            learn_with_true_dynamics(fleet.members[0].clone(), &problem, &support, &mut rng)?
        }
        TargetType::Learned(kind) => learn(&problem, &batches, 0, kind, &support, &mut rng)?,
    };
    let start_state = env.reset(&mut rng);
    let rollout_clock = Instant::now();
    let episode = rollout(&agent, env, start_state.clone(), b.max_steps)?;
    let rollout_seconds = rollout_clock.elapsed().as_secs_f64();
    let grid_clock = Instant::now();
    let value_gp = agent.policy().value_gp()?;
    let value_mean_variance = match b.planner {
        // The paper planner's records keep the prediction at every grid point.
        Planner::Paper => {
            let grid = value_grid(problem.support_bounds(), VALUE_GRID);
            let pred = value_gp.predict(grid.as_ref())?;
            pred.variance.iter().sum::<f64>() / pred.variance.len() as f64
        }
        // The same mean from the kernel's product form, O(n N²) instead of O(n² N²).
        Planner::Stable => value_gp.mean_variance_on_grid(problem.support_bounds(), VALUE_GRID)?,
    };
    let value_grid_seconds = grid_clock.elapsed().as_secs_f64();
    let d = &agent.diagnostics();
    let record = RunRecord {
        experiment: experiment.to_string(),
        // A study sets the case's index in its experiment (`RunSpec::case`); a lone run has one.
        case: 0,
        benchmark: b.name,
        planner: b.planner,
        target,
        seed,
        level: case.level,
        metric: b.metric.score(&episode)?,
        success: b.success.of(&episode, b.max_steps),
        steps: episode.steps(),
        iterations: d.iterations,
        converged: d.converged,
        diverged: d.diverged,
        contraction_violated: d.contraction_violated,
        negative_values: d.negative_values,
        spectral_radius: d.records.last().and_then(|r| r.spectral_radius),
        max_norm_bound: d
            .records
            .iter()
            .filter_map(|r| r.norm_bound)
            .fold(0.0, f64::max),
        min_support_value: d
            .support_values
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min),
        max_support_value: d
            .support_values
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max),
        seconds: start.elapsed().as_secs_f64(),
        fit_seconds: agent.timings().fit_seconds,
        policy_iteration_seconds: agent.timings().policy_iteration_seconds,
        correlation: agent.correlations(),
        value_mean_variance,
        model_jitter: d.model_jitter.clone(),
        absorbing_support_points: d.absorbing_support_points,
        start_state,
        final_state: episode.states.last().expect("non-empty").clone(),
        config: config_hash(case),
        computation: computation_hash(b),
        computed_by: None,
    };
    let t = agent.timings();
    let stages = StageSeconds {
        sample: sample_seconds,
        transition_fit: t.fit_seconds,
        transition_table: t.table_seconds,
        improvement: t.improvement_seconds,
        evaluation: t.evaluation_seconds,
        value_fit: t.value_fit_seconds,
        rollout: rollout_seconds,
        value_grid: value_grid_seconds,
        total: record.seconds,
    };
    Ok(RunOutput {
        record,
        agent,
        stages,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_grids_span_the_box_and_one_point_is_its_centre() {
        let bounds = [(-1.2, 0.6), (-1.0, 1.0), (0.0, 4.0)];
        let g = value_grid(&bounds, 3);
        assert_eq!((g.nrows(), g.ncols()), (9, 3));
        assert_eq!((g[(0, 0)], g[(8, 1)], g[(4, 2)]), (-1.2, 1.0, 2.0));
        assert!((g[(2, 0)] - 0.6).abs() < 1e-15);
        let c = value_grid(&bounds, 1);
        assert_eq!(
            (c.nrows(), c[(0, 0)], c[(0, 1)]),
            (1, 0.5 * (-1.2 + 0.6), 0.0)
        );
        assert_eq!(value_grid(&bounds, 0).nrows(), 0);
    }
}
