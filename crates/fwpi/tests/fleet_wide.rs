//! Every member its own target (`fwpi::learn_fleet`): the agents of their own runs, and sources
//! chosen by how well each member's own GP predicts the target.

use envs::{MountainCar, sample_batch};
use fwpi::{
    BenchmarkName, FleetTransitions, ModelKind, Planner, ProblemSpec, Sources, ValidProblem, learn,
    learn_fleet, learn_from_data, nearest_sources,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn problem() -> ValidProblem {
    ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable)
        .unwrap()
        .check()
        .unwrap()
}

/// Five cars: 0 and 3 have the target's power, 1 and 4 a third of it, 2 twice it.
fn fleet() -> FleetTransitions {
    let powers = [1.0, 1.0 / 3.0, 2.0, 1.0, 1.0 / 3.0];
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let batches = powers
        .iter()
        .map(|p| {
            let car = MountainCar::new(MountainCar::TARGET_POWER * p).unwrap();
            sample_batch(&car, 15, &mut rng).unwrap()
        })
        .collect();
    FleetTransitions {
        source: "test".into(),
        members: (0..powers.len()).map(|k| format!("car-{k}")).collect(),
        batches,
        outside_box: 0,
        wrap_jumps: Vec::new(),
    }
}

#[test]
fn nearest_sources_are_the_members_of_the_same_power() {
    let nearest = nearest_sources(&problem(), &fleet(), 1, 0).unwrap();
    assert_eq!(
        nearest,
        vec![vec![3], vec![4], nearest[2].clone(), vec![0], vec![1]]
    );
    assert_ne!(nearest[2], vec![2]);
    let two = nearest_sources(&problem(), &fleet(), 2, 0).unwrap();
    assert!(
        two.iter()
            .enumerate()
            .all(|(t, s)| s.len() == 2 && !s.contains(&t))
    );
    assert!(nearest_sources(&problem(), &fleet(), 0, 0).is_err());
}

#[test]
fn agents_are_those_of_their_own_runs() {
    let (problem, data) = (problem(), fleet());
    let states = [[-0.5, 0.0], [-1.0, 0.03], [0.3, -0.05]];
    let all = learn_fleet(
        &problem,
        &data,
        ModelKind::Fleet,
        Sources::All,
        3,
        |_, _| {},
    );
    let nearest = learn_fleet(
        &problem,
        &data,
        ModelKind::Fleet,
        Sources::Nearest { k: 1 },
        3,
        |_, _| {},
    );
    for t in [0, 4] {
        let alone =
            learn_from_data(&problem, &data, &data.members[t], ModelKind::Fleet, 3).unwrap();
        let source = [3, 1][usize::from(t == 4)];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let support = problem.support_set(&mut rng).unwrap();
        let batches = [data.batches[t].clone(), data.batches[source].clone()];
        let pair = learn(&problem, &batches, 0, ModelKind::Fleet, &support, &mut rng).unwrap();
        let (all_t, nearest_t) = (all[t].as_ref().unwrap(), nearest[t].as_ref().unwrap());
        for s in states {
            assert_eq!(all_t.act(&s).unwrap(), alone.act(&s).unwrap());
            assert_eq!(nearest_t.act(&s).unwrap(), pair.act(&s).unwrap());
        }
        // The nearest-1 model has two members: the target and its source.
        assert!(
            nearest_t
                .correlations()
                .unwrap()
                .iter()
                .all(|row| row.len() == 2)
        );
    }
}

#[test]
fn sources_parse_and_print() {
    for (text, sources) in [
        ("all", Sources::All),
        ("nearest-3", Sources::Nearest { k: 3 }),
    ] {
        assert_eq!(text.parse::<Sources>().unwrap(), sources);
        assert_eq!(sources.to_string(), text);
    }
    for bad in ["nearest-0", "nearest-", "near", "nearest-x"] {
        assert!(bad.parse::<Sources>().is_err(), "{bad}");
    }
}
