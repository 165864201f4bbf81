//! Every member its own target: one agent per fleet member, each borrowing from all the others.
//!
//! The method's model is built around one target, but nothing in it prefers a member: a fleet
//! that wants a policy for every machine runs Algorithm 1 once per member, with that member as
//! the target and the rest as its sources. The runs share nothing but the (read-only) data, so
//! they run in parallel, and each draws from its own generator seeded with the same `seed`: the
//! agents are those of `learn_from_data` for each member, whatever the thread count.

use rayon::prelude::*;

use crate::agent::{Agent, learn_from_data};
use crate::error::Result;
use crate::model::TargetType;
use crate::problem::{FleetTransitions, ValidProblem};

/// One agent per member of `data`, in the members' order: member k's is
/// `learn_from_data(problem, data, &data.members[k], target_type, seed)`, computed on rayon's
/// current thread pool. `on_done(k, &result)` is called as each member finishes (in the order
/// they finish, from worker threads), for progress. A member whose run fails has its error in
/// its place; the others are still learned.
///
/// ```
/// # fn main() -> fwpi::Result<()> {
/// use fwpi::{BenchmarkName, Planner, ProblemSpec, TargetType};
/// let problem = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable)?.check()?;
/// let csv = "member,position,velocity,force,next_position,next_velocity\n\
///            a,-0.5,0.0,1.0,-0.4987,0.0189\n\
///            a,-0.3,0.2,-1.0,-0.2883,0.1671\n\
///            b,-0.5,0.0,1.0,-0.4985,0.0214\n\
///            b,0.1,-0.5,0.0,0.0639,-0.5151\n";
/// let data = fwpi::FleetTransitions::from_reader(csv.as_bytes(), "fleet.csv", &problem)?;
/// let agents = fwpi::learn_fleet(&problem, &data, TargetType::Fleet, 0, |_, _| {});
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
    target_type: TargetType,
    seed: u64,
    on_done: impl Fn(usize, &Result<Agent>) + Sync,
) -> Vec<Result<Agent>> {
    (0..data.members.len())
        .into_par_iter()
        // One member per task: the runs are long and of unequal length.
        .with_max_len(1)
        .map(|k| {
            let agent = learn_from_data(problem, data, &data.members[k], target_type, seed);
            on_done(k, &agent);
            agent
        })
        .collect()
}
