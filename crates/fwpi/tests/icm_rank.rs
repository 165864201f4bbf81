//! The icm target's W of a chosen rank (`learn.model.icm_rank`): fitted, saved and refused.

use crate::common;

use fwpi::{Agent, BenchmarkName, DimModel, ModelKind, Planner, ProblemSpec, learn_from_data};

fn spec_with_rank(rank: Option<usize>) -> ProblemSpec {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    spec.learn.model.icm_rank = rank;
    spec
}

fn icm_ranks(agent: &Agent) -> Vec<usize> {
    agent
        .models()
        .iter()
        .map(|m| match m.as_ref() {
            DimModel::Icm(gp) => gp.kernel().rank(),
            other => panic!("an icm agent has icm models, got {other:?}"),
        })
        .collect()
}

#[test]
fn an_icm_agent_of_rank_one_fits_one_shared_latent_and_survives_its_file() {
    let spec = spec_with_rank(Some(1));
    // An absent rank is not written: specs and run keys of the full-rank ICM stay as they were.
    assert!(
        !serde_json::to_string(&spec_with_rank(None))
            .unwrap()
            .contains("icm_rank")
    );
    let text = serde_json::to_string(&spec).unwrap();
    assert!(text.contains("\"icm_rank\":1"), "{text}");
    let problem = spec.check().unwrap();
    let data = common::simulated(&spec, BenchmarkName::MountainCar, vec![15, 40, 40], 3);
    let agent = learn_from_data(&problem, &data, "target", ModelKind::Icm, 3).unwrap();
    assert_eq!(icm_ranks(&agent), [1, 1]);
    for m in agent.models() {
        common::assert_rank_one_plus_diagonal(m.g().unwrap().as_ref());
    }
    let full = learn_from_data(
        &spec_with_rank(None).check().unwrap(),
        &data,
        "target",
        ModelKind::Icm,
        3,
    )
    .unwrap();
    assert_eq!(icm_ranks(&full), [3, 3]);
    // The file keeps the rank, and the loaded agent acts as the learned one.
    let saved = serde_json::to_string(&agent.to_saved().unwrap()).unwrap();
    let back = Agent::from_saved(serde_json::from_str(&saved).unwrap()).unwrap();
    assert_eq!(icm_ranks(&back), [1, 1]);
    for state in [[-0.5, 0.0], [0.2, 0.03], [-1.0, -0.05]] {
        assert_eq!(back.act(&state).unwrap(), agent.act(&state).unwrap());
    }
}

#[test]
fn an_impossible_icm_rank_is_refused() {
    let e = spec_with_rank(Some(0)).check().unwrap_err().to_string();
    assert!(e.contains("icm_rank"), "{e}");
    // More columns than members: refused when the members are known, with the rank named.
    let spec = spec_with_rank(Some(4));
    let problem = spec.check().unwrap();
    let data = common::simulated(&spec, BenchmarkName::MountainCar, vec![10, 20, 20], 3);
    let e = learn_from_data(&problem, &data, "target", ModelKind::Icm, 3)
        .unwrap_err()
        .to_string();
    assert!(e.contains("rank"), "{e}");
    // Other target types do not use it.
    learn_from_data(&problem, &data, "target", ModelKind::Single, 3).unwrap();
}
