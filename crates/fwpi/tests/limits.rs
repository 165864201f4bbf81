//! Declared limits: mountain car's wall as an end stop in the spec. The models are fitted on the
//! transitions that did not end at a limit and their predictions go through it; agent files keep
//! the limits; impossible limits are refused.

use fwpi::envs::{Env, MountainCar};
use fwpi::{
    BenchmarkName, FleetTransitions, LimitSpec, MemberData, ModelKind, Planner, ProblemSpec,
    learn_from_data,
};
use gp_core::faer::Mat;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The mountain-car spec over the whole track, with the wall declared or not.
fn whole_track(declared: bool) -> ProblemSpec {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    (spec.state[0].low, spec.state[0].high) = (-1.2, 0.6);
    if declared {
        spec.state[0].limit = Some(LimitSpec {
            low: Some(-1.2),
            high: None,
            stops: vec!["velocity".into()],
        });
    }
    spec
}

/// `n` transitions of the true mountain car from uniform states on the whole track, half of
/// them near the wall, in the spec's data units.
fn track_data(spec: &ProblemSpec, n: usize, seed: u64) -> FleetTransitions {
    let env = MountainCar::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut states, mut actions, mut nexts) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        // Half the states beside the wall and moving towards it, so that the kink is in the
        // data. The env steps in model units (velocity / 0.07); the rows are in the spec's.
        let s = if rng.random::<bool>() {
            vec![rng.random_range(-1.2..-1.15), rng.random_range(-1.0..0.0)]
        } else {
            vec![rng.random_range(-1.2..0.5), rng.random_range(-1.0..1.0)]
        };
        let a = vec![rng.random_range(-1.0..1.0)];
        let next = env.step(&s, &a).unwrap();
        states.push(vec![s[0], 0.07 * s[1]]);
        actions.push(a);
        nexts.push(vec![next[0], 0.07 * next[1]]);
    }
    let problem = spec.check().unwrap();
    let rows = [MemberData {
        name: "target".into(),
        states,
        actions,
        next_states: nexts,
    }];
    FleetTransitions::from_rows("track", &rows, &problem).unwrap()
}

#[test]
fn the_wall_is_applied_not_learned() {
    let declared = whole_track(true);
    let data = track_data(&declared, 120, 3);
    let at_wall = (data.batches[0].iter())
        .filter(|t| t.next_state[0] <= -1.2 + 1e-9)
        .count();
    assert!(
        at_wall >= 10,
        "the data must hit the wall ({at_wall} transitions)"
    );
    let problem = declared.check().unwrap();
    assert_eq!(problem.layout().limits.len(), 1);
    let free = problem.layout().free_transitions(&data.batches);
    assert_eq!(free[0].len(), data.batches[0].len() - at_wall);
    let agent = learn_from_data(&problem, &data, "target", ModelKind::Single, 1).unwrap();
    // Pushing into the wall from just beside it: the prediction stops there.
    let s = Mat::from_fn(3, 2, |i, d| {
        [[-1.19, -0.9], [-1.17, -0.8], [-1.18, -1.0]][i][d]
    });
    let a = Mat::from_fn(3, 1, |_, _| -1.0);
    let p = agent.dynamics().predict(s.as_ref(), a.as_ref()).unwrap();
    for i in 0..3 {
        assert_eq!(p.mean[(i, 0)], -1.2, "row {i}");
        assert!(p.mean[(i, 1)] >= 0.0, "row {i}: {}", p.mean[(i, 1)]);
    }
    // Undeclared, the model blurs the kink: its mean leaves the track.
    let plain = whole_track(false);
    let plain_agent = learn_from_data(
        &plain.check().unwrap(),
        &data,
        "target",
        ModelKind::Single,
        1,
    )
    .unwrap();
    let q = plain_agent
        .dynamics()
        .predict(s.as_ref(), a.as_ref())
        .unwrap();
    assert!(
        (0..3).any(|i| q.mean[(i, 0)] != -1.2),
        "an undeclared wall is not applied"
    );
    // An agent file keeps the limit.
    let saved = serde_json::to_string(&agent.to_saved().unwrap()).unwrap();
    let back = fwpi::Agent::from_saved(serde_json::from_str(&saved).unwrap()).unwrap();
    assert_eq!(back.layout().limits, agent.layout().limits);
    let r = back.dynamics().predict(s.as_ref(), a.as_ref()).unwrap();
    assert_eq!(r.mean, p.mean);
    // The spec round-trips through JSON.
    let text = serde_json::to_string(&declared).unwrap();
    assert_eq!(
        serde_json::from_str::<ProblemSpec>(&text).unwrap(),
        declared
    );
}

#[test]
fn impossible_limits_are_refused() {
    let refused = |limit: LimitSpec, what: &str| {
        let mut spec = whole_track(false);
        spec.state[0].limit = Some(limit);
        let e = spec.check().unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    };
    let limit = |low: Option<f64>, high: Option<f64>, stops: &[&str]| LimitSpec {
        low,
        high,
        stops: stops.iter().map(|s| s.to_string()).collect(),
    };
    refused(limit(None, None, &[]), "low");
    refused(limit(Some(0.5), Some(-0.5), &[]), "low < high");
    refused(limit(Some(-1.2), None, &["speed"]), "\"speed\"");
    refused(limit(Some(-1.2), None, &["position"]), "stops itself");
    refused(limit(Some(f64::NEG_INFINITY), None, &[]), "finite");
    // Every target transition at a limit leaves nothing to fit.
    let mut spec = whole_track(false);
    spec.state[0].limit = Some(limit(Some(10.0), None, &[]));
    let problem = spec.check().unwrap();
    let data = track_data(&spec, 10, 1);
    let e = learn_from_data(&problem, &data, "target", ModelKind::Single, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("declared limit"), "{e}");
}
