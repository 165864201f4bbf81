//! The `long-logs-stable` experiment: the built-in mountain car and cart-pole with long source
//! logs, outside the default study, and a run whose fleet fit passes the row limit.

use fwpi::{
    BenchmarkName, Case, Experiment, ExperimentName, LONG_LOG_SOURCES, ModelKind, Planner,
    TargetType, run,
};

#[test]
fn the_long_logs_experiment_varies_the_sources_logs_only() {
    let e = Experiment::long_logs().under(Planner::Stable);
    assert_eq!(e.name, "long-logs-stable");
    assert_eq!(
        ExperimentName::of(&e.name),
        Some((ExperimentName::LongLogs, Planner::Stable))
    );
    assert_eq!(Experiment::by_name("long-logs-stable").unwrap(), e);
    assert!(Experiment::optional().contains(&e));
    assert!(Experiment::all().iter().all(|x| x.name != e.name));
    assert_eq!(
        e.targets,
        [
            TargetType::Learned(ModelKind::Single),
            TargetType::Learned(ModelKind::Fleet)
        ]
    );
    assert_eq!((e.runs, e.first_seed), (10, 0));
    e.check().unwrap();
    let mut expected = Vec::new();
    for name in [BenchmarkName::MountainCar, BenchmarkName::CartPole] {
        for target in [5, 20] {
            for source in LONG_LOG_SOURCES {
                expected.push((name, vec![target, source, source], source as f64));
            }
        }
    }
    let got: Vec<_> = e
        .cases
        .iter()
        .map(|c| {
            let samples = c.benchmark.fleet().unwrap().samples;
            (c.benchmark.name, samples, c.level.unwrap())
        })
        .collect();
    assert_eq!(got, expected);
    // Everything else is the stable benchmark's.
    for c in &e.cases {
        let mut plain = match c.benchmark.name {
            BenchmarkName::MountainCar => fwpi::Benchmark::mountain_car(),
            _ => fwpi::Benchmark::cart_pole(),
        }
        .stable();
        plain.samples = c.benchmark.samples.clone();
        assert_eq!(plain, c.benchmark);
    }
}

/// A study run whose sources pass the row limit fits the fleet target sparse and goes through
/// every stage; the single target's own rows stay exact. (The limit is lowered so that a
/// smoke test's fit is quick.)
#[test]
fn a_run_past_the_row_limit_goes_through_every_stage() {
    let mut benchmark = fwpi::Benchmark::mountain_car().stable().smoke_test();
    benchmark.samples = Some(vec![4, 60, 60]);
    benchmark.learn.model.sparse_above = Some(50);
    let case = Case {
        benchmark,
        level: Some(60.0),
    };
    for target in [ModelKind::Fleet, ModelKind::Single] {
        let out = run("long-logs-smoke", &case, TargetType::Learned(target), 3).unwrap();
        assert_eq!(out.record.steps, 12);
        assert!(out.record.metric.is_finite());
    }
    // The same run with exact fits ends elsewhere: the limit changed the fleet fit.
    let mut exact = case.clone();
    exact.benchmark.learn.model.sparse_above = None;
    let a = run(
        "long-logs-smoke",
        &case,
        TargetType::Learned(ModelKind::Fleet),
        3,
    )
    .unwrap();
    let b = run(
        "long-logs-smoke",
        &exact,
        TargetType::Learned(ModelKind::Fleet),
        3,
    )
    .unwrap();
    assert_ne!(a.record.correlation, b.record.correlation);
}
