//! Every member its own target: one agent per fleet member, each borrowing from the others.
//!
//! The method's model is built around one target, but nothing in it prefers a member: a fleet
//! that wants a policy for every machine runs Algorithm 1 once per member, with that member as
//! the target and the rest as its sources. The runs share nothing but the (read-only) data, so
//! they run in parallel, and each draws from its own generator seeded with the same `seed`: the
//! agents are those of `learn_from_data` for each member, whatever the thread count.
//!
//! **Which sources.** The fleet kernel keeps the sources uncorrelated with each other, so the
//! target's correlations ρ_s with its sources obey Σ_s ρ_s² ≤ 1 (G is positive semi-definite):
//! with many similar sources no single one can be trusted much. [`Sources::Nearest`] gives each
//! target the k sources whose own GPs predict the target's transitions best (a single GP fitted
//! to each member's data, scored by its mean squared error on the target's transitions, relative
//! to the target's output variance, summed over the output dimensions), and fits the fleet model
//! on the target and those k only.

use std::sync::Arc;

use envs::Transition;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, learn_from_data, learn_seeded};
use crate::error::{FwpiError, Result};
use crate::model::{DimModel, ModelKind, fit_dimension};
use crate::problem::{FleetTransitions, ValidProblem};

/// The sources each member's fleet model borrows from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Sources {
    /// Every other member (the method as the paper states it).
    #[default]
    All,
    /// The k members whose own single GPs predict the target's transitions best.
    Nearest {
        /// How many sources (≥ 1).
        k: usize,
    },
}

/// One agent per member of `data`, in the members' order, with `sources` as each member's
/// sources; with [`Sources::All`], member k's agent is
/// `learn_from_data(problem, data, &data.members[k], kind, seed)`. Computed on rayon's
/// current thread pool; `on_done(k, &result)` is called as each member finishes (in the order
/// they finish, from worker threads), for progress. A member whose run fails has its error in
/// its place; the others are still learned.
///
/// ```
/// # fn main() -> fwpi::Result<()> {
/// use fwpi::{BenchmarkName, ModelKind, Planner, ProblemSpec, Sources};
/// let problem = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable)?.check()?;
/// let csv = "member,position,velocity,force,next_position,next_velocity\n\
///            a,-0.5,0.0,1.0,-0.4987,0.0189\n\
///            a,-0.3,0.2,-1.0,-0.2883,0.1671\n\
///            b,-0.5,0.0,1.0,-0.4985,0.0214\n\
///            b,0.1,-0.5,0.0,0.0639,-0.5151\n";
/// let data = fwpi::FleetTransitions::from_reader(csv.as_bytes(), "fleet.csv", &problem)?;
/// let agents = fwpi::learn_fleet(&problem, &data, ModelKind::Fleet, Sources::All, 0, |_, _| {});
/// assert_eq!(agents.len(), 2);
/// for agent in agents {
///     assert_eq!(agent?.act(&[-0.5, 0.0])?.len(), 1);
/// }
/// # Ok(())
/// # }
/// ```
pub fn learn_fleet(
    problem: &ValidProblem,
    data: &FleetTransitions,
    kind: ModelKind,
    sources: Sources,
    seed: u64,
    on_done: impl Fn(usize, &Result<Agent>) + Sync,
) -> Vec<Result<Agent>> {
    let chosen = match sources {
        Sources::All => None,
        Sources::Nearest { k } => Some(nearest_sources(problem, data, k, seed)),
    };
    (0..data.members.len())
        .into_par_iter()
        // One member per task: the runs are long and of unequal length.
        .with_max_len(1)
        .map(|t| {
            let agent = match &chosen {
                None => learn_from_data(problem, data, &data.members[t], kind, seed),
                Some(Err(e)) => Err(FwpiError::Invalid(format!("choosing the sources: {e}"))),
                Some(Ok(chosen)) => learn_with_sources(problem, data, t, &chosen[t], kind, seed),
            };
            on_done(t, &agent);
            agent
        })
        .collect()
}

/// Algorithm 1 for member `t` with the members `sources` as its only sources (the target first),
/// seeded as [`learn_from_data`].
fn learn_with_sources(
    problem: &ValidProblem,
    data: &FleetTransitions,
    t: usize,
    sources: &[usize],
    kind: ModelKind,
    seed: u64,
) -> Result<Agent> {
    // The same checks as learn_from_data's (at least two target transitions).
    data.target(&data.members[t])?;
    let batches: Vec<Vec<Transition>> = std::iter::once(t)
        .chain(sources.iter().copied())
        .map(|m| data.batches[m].clone())
        .collect();
    learn_seeded(problem, &batches, 0, kind, seed)
}

/// For every member of `data`, the `k` other members (indices, best first, ties by member
/// order) whose own single GPs predict its transitions best: a single GP per member and output
/// dimension fitted to that member's data with the problem's model settings (each from a
/// generator seeded with `seed`), scored on member t's transitions by the mean squared error of
/// its predictive mean relative to the variance of t's outputs, summed over the outputs.
/// What [`Sources::Nearest`] gives each target; also a measure of which members are alike.
pub fn nearest_sources(
    problem: &ValidProblem,
    data: &FleetTransitions,
    k: usize,
    seed: u64,
) -> Result<Vec<Vec<usize>>> {
    if k == 0 {
        return Err(FwpiError::Invalid("Sources::Nearest needs k ≥ 1".into()));
    }
    let batches = &data.batches;
    let layout = problem.layout();
    let dims = problem.state_dim();
    let config = problem.model_config();
    // One single GP per member and output dimension, each from its own seeded generator.
    let models: Vec<Vec<Arc<DimModel>>> = (0..batches.len())
        .into_par_iter()
        .map(|m| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..dims)
                .map(|e| {
                    fit_dimension(batches, layout, e, m, ModelKind::Single, config, &mut rng)
                        .map(Arc::new)
                })
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<_>>()?;
    (0..batches.len())
        .into_par_iter()
        .map(|t| {
            let mut scores = Vec::with_capacity(batches.len());
            let sets = (0..dims)
                .map(|e| layout.training_set(&batches[t], e))
                .collect::<Result<Vec<_>>>()?;
            for (s, model) in models.iter().enumerate() {
                if s == t {
                    continue;
                }
                let mut score = 0.0;
                for (e, (x, y)) in sets.iter().enumerate() {
                    let p = model[e].predict(x.as_ref())?;
                    let n = y.len() as f64;
                    let mean = y.iter().sum::<f64>() / n;
                    let var = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
                    let mse = (p.mean.iter().zip(y))
                        .map(|(a, b)| (a - b).powi(2))
                        .sum::<f64>()
                        / n;
                    score += mse / var.max(f64::MIN_POSITIVE);
                }
                scores.push((score, s));
            }
            scores.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            Ok(scores.into_iter().take(k).map(|(_, s)| s).collect())
        })
        .collect()
}

impl std::fmt::Display for Sources {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Sources::All => f.write_str("all"),
            Sources::Nearest { k } => write!(f, "nearest-{k}"),
        }
    }
}

impl std::str::FromStr for Sources {
    type Err = FwpiError;

    /// `all` or `nearest-K` (K ≥ 1).
    fn from_str(s: &str) -> Result<Self> {
        let unknown = || {
            FwpiError::Invalid(format!(
                "unknown sources {s:?} (expected all or nearest-K, K ≥ 1)"
            ))
        };
        match s {
            "all" => Ok(Sources::All),
            _ => match s.strip_prefix("nearest-").map(str::parse::<usize>) {
                Some(Ok(k)) if k >= 1 => Ok(Sources::Nearest { k }),
                _ => Err(unknown()),
            },
        }
    }
}
