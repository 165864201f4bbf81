//! Experiments are checked once, before any run: every built-in one passes, and each kind of bad
//! setting is refused with a message that names it.

use fwpi::{Benchmark, Case, Experiment, Metric, ModelKind, TargetType};

fn one_case(benchmark: Benchmark) -> Experiment {
    Experiment {
        name: "check".into(),
        description: "a bad setting".into(),
        cases: vec![Case {
            benchmark,
            level: None,
        }],
        targets: vec![TargetType::Learned(ModelKind::Fleet)],
        runs: 1,
        first_seed: 0,
    }
}

fn refused(e: &Experiment, says: &str) {
    let err = e
        .check()
        .expect_err("a bad setting must be refused")
        .to_string();
    assert!(err.contains(says), "expected {says:?} in: {err}");
}

#[test]
fn every_built_in_experiment_passes() {
    for e in Experiment::all() {
        let valid = e.check().unwrap_or_else(|err| panic!("{}: {err}", e.name));
        assert_eq!(valid.experiment(), &e);
    }
}

#[test]
fn bad_settings_are_refused_before_any_run() {
    let mut e = one_case(Benchmark::mountain_car());
    e.name = "../outside".into();
    refused(&e, "plain directory name");

    let mut e = one_case(Benchmark::mountain_car());
    e.runs = 0;
    refused(&e, "at least one case");

    let mut e = one_case(Benchmark::mountain_car());
    e.targets = vec![
        TargetType::Learned(ModelKind::Fleet),
        TargetType::Learned(ModelKind::Fleet),
    ];
    refused(&e, "listed twice");

    let mut b = Benchmark::mountain_car();
    b.samples = Some(vec![5, 5]);
    refused(&one_case(b), "sample counts");

    let mut b = Benchmark::mountain_car();
    b.metric = Metric::SumSquaredDistance {
        dims: vec![0, 5],
        goal: vec![0.45, 0.0],
        horizon: 200,
        padding: 0.0,
    };
    refused(&one_case(b), "dimension 5 of a 2-dimensional state");

    let mut b = Benchmark::wind_farm();
    b.metric = Metric::FinalValue { dim: 9, scale: 1.0 };
    refused(&one_case(b), "dimension 9");

    let mut b = Benchmark::cart_pole();
    b.learn.policy_iteration.gamma = 1.0;
    refused(&one_case(b), "case 0 (cart-pole)");

    let mut b = Benchmark::mountain_car();
    b.learn.model.noise_variance = -1.0;
    refused(&one_case(b), "case 0");

    let mut b = Benchmark::mountain_car();
    b.max_steps = 0;
    refused(&one_case(b), "episode cap");
}

#[test]
fn an_action_search_needs_an_environment_that_takes_any_action() {
    let search = Some(fwpi::ActionSearchSpec {
        rounds: 4,
        planning: true,
    });
    let mut cart_pole = Benchmark::cart_pole().stable();
    cart_pole.action_search = search;
    refused(&one_case(cart_pole), "takes its grid's actions only");
    let mut mountain_car = Benchmark::mountain_car().stable();
    mountain_car.action_search = search;
    one_case(mountain_car).check().unwrap();
    // The paper's planner refits the value GP every iteration: it cannot plan with the search.
    let mut paper = Benchmark::mountain_car();
    paper.action_search = search;
    refused(&one_case(paper), "held value-GP hyperparameters");
}
