//! Fleet data files (`fwpi fit|learn --data`): any file is refused or read; small fleets are
//! learned from, and the agent acts with finite actions.
use std::sync::OnceLock;

use fwpi::{BenchmarkName, FleetTransitions, ModelKind, Planner, ProblemSpec, ValidProblem};

fn problem() -> &'static ValidProblem {
    static PROBLEM: OnceLock<ValidProblem> = OnceLock::new();
    PROBLEM.get_or_init(|| {
        let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
        // Small enough to learn in milliseconds.
        spec.support
            .as_mut()
            .expect("a built-in spec gives its support")
            .design = fwpi::gprl::SupportDesign::Grid {
            points_per_dim: vec![4, 4],
        };
        spec.learn.model.optimiser.max_iters = 20;
        spec.learn.policy_iteration.max_iterations = 2;
        spec.check().unwrap()
    })
}

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let problem = problem();
        let Ok(fleet) = FleetTransitions::from_reader(data, "fuzz.csv", problem) else {
            return;
        };
        let total: usize = fleet.batches.iter().map(Vec::len).sum();
        if total <= 40
            && let Some(name) = fleet.members.first()
            && let Ok(agent) = fwpi::learn_from_data(problem, &fleet, name, ModelKind::Fleet, 0)
            && let Ok(a) = agent.act(&[-0.5, 0.0])
        {
            fwpi_fuzz::assert_finite("action", &a);
        }
    });
}
