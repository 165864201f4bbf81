//! Tiny end-to-end runs of every benchmark and target type, agent save/load, metrics.

use fwpi::gprl;
use fwpi::{
    Agent, Benchmark, Case, Experiment, Metric, ModelKind, Rollout, Success, TargetType, run,
};

fn tiny(b: Benchmark) -> Benchmark {
    b.smoke_test()
}

#[test]
fn every_benchmark_and_target_type_runs_end_to_end() {
    for bench in [
        Benchmark::mountain_car(),
        Benchmark::cart_pole(),
        Benchmark::wind_farm(),
    ] {
        let case = Case {
            benchmark: tiny(bench),
            level: None,
        };
        for target in [
            TargetType::Learned(ModelKind::Single),
            TargetType::Learned(ModelKind::Joint),
            TargetType::Learned(ModelKind::Fleet),
            TargetType::Learned(ModelKind::Icm),
        ] {
            let out = run("tiny", &case, target, 3)
                .unwrap_or_else(|e| panic!("{} {target}: {e}", case.benchmark.name));
            let r = &out.record;
            assert_eq!(r.target, target);
            assert!(
                r.metric.is_finite(),
                "{} {target}: metric {}",
                r.benchmark,
                r.metric
            );
            assert!(r.steps >= 1 && r.steps <= 12);
            assert!((1..=2).contains(&r.iterations));
            assert_eq!(
                r.correlation.is_some(),
                matches!(
                    target,
                    TargetType::Learned(ModelKind::Fleet) | TargetType::Learned(ModelKind::Icm)
                )
            );
            if let Some(c) = &r.correlation {
                let m = case.benchmark.fleet().unwrap().len();
                assert_eq!(c.len(), out.agent.models().len());
                for corr in c {
                    assert_eq!(corr.len(), m);
                    assert_eq!(corr[0][0], 1.0);
                }
            }
            assert!(r.value_mean_variance >= 0.0);
            match case.benchmark.success {
                Success::None => assert!(r.success.is_none()),
                _ => assert!(r.success.is_some()),
            }
            if target == TargetType::Oracle {
                assert!(out.agent.models().is_empty() && r.fit_seconds == 0.0);
                let path =
                    std::env::temp_dir().join(format!("fwpi-oracle-{}.json", std::process::id()));
                assert!(
                    out.agent.save(&path).is_err(),
                    "an oracle agent cannot be saved"
                );
            }
            if case.benchmark.name == fwpi::BenchmarkName::CartPole {
                assert!(
                    r.absorbing_support_points > 0,
                    "the wide support box reaches the failure region"
                );
            }
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let case = Case {
        benchmark: tiny(Benchmark::mountain_car()),
        level: None,
    };
    let a = run("tiny", &case, TargetType::Learned(ModelKind::Fleet), 5)
        .unwrap()
        .record;
    let b = run("tiny", &case, TargetType::Learned(ModelKind::Fleet), 5)
        .unwrap()
        .record;
    let strip = |mut r: fwpi::study::RunRecord| {
        r.seconds = 0.0;
        r.fit_seconds = 0.0;
        r.policy_iteration_seconds = 0.0;
        serde_json::to_string(&r).unwrap()
    };
    assert_eq!(strip(a), strip(b));
    // Every target type sees the same support points and batches: single and fleet runs of one
    // seed start from the same support set (the rollout start comes after the model draws and
    // may differ).
    let s = run("tiny", &case, TargetType::Learned(ModelKind::Single), 5).unwrap();
    let f = run("tiny", &case, TargetType::Learned(ModelKind::Fleet), 5).unwrap();
    assert_eq!(
        s.agent.policy().value.support,
        f.agent.policy().value.support
    );
}

#[test]
fn saved_agents_act_identically() {
    for target in [
        TargetType::Learned(ModelKind::Single),
        TargetType::Learned(ModelKind::Fleet),
        TargetType::Learned(ModelKind::Icm),
    ] {
        let case = Case {
            benchmark: tiny(Benchmark::cart_pole()),
            level: None,
        };
        let out = run("tiny", &case, target, 1).unwrap();
        let path =
            std::env::temp_dir().join(format!("fwpi-agent-{}-{target}.json", std::process::id()));
        out.agent.save(&path).unwrap();
        let loaded = Agent::load(&path).unwrap();
        std::fs::remove_file(&path).ok();
        let states = [
            [0.0, 0.0, 0.0, 0.0],
            [0.1, -0.5, 0.05, 0.3],
            [-1.0, 1.0, -0.15, -1.0],
            [2.0, 0.2, 0.1, 0.0],
        ];
        for s in states {
            assert_eq!(
                out.agent.act_index_in_model_units(&s).unwrap(),
                loaded.act_index_in_model_units(&s).unwrap(),
                "{target} at {s:?}"
            );
            let (qa, qb) = (
                out.agent
                    .policy()
                    .action_values(out.agent.dynamics(), &s)
                    .unwrap(),
                loaded
                    .policy()
                    .action_values(loaded.dynamics(), &s)
                    .unwrap(),
            );
            for (a, b) in qa.iter().zip(&qb) {
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + a.abs()),
                    "{target}: Q {a} vs {b}"
                );
            }
        }
    }
    assert!(Agent::load(std::path::Path::new("/nonexistent/agent.json")).is_err());
}

#[test]
fn metrics_follow_the_experiment_definitions() {
    let states = vec![vec![0.0, 0.0], vec![0.2, 0.1], vec![0.45, 0.0]];
    let r = Rollout {
        states,
        actions: vec![vec![1.0]; 2],
        terminated: true,
    };
    let mc = Metric::SumSquaredDistance {
        dims: vec![0, 1],
        goal: vec![0.45, 0.0],
        horizon: 200,
        padding: 0.0,
    };
    // (0.2 − 0.45)² + 0.1² + 0: the start state is not scored, steps after the goal add 0.
    assert!((mc.score(&r).unwrap() - (0.0625 + 0.01)).abs() < 1e-15);
    assert_eq!(Success::ReachedGoal.of(&r, 200), Some(true));
    assert_eq!(Success::Survived.of(&r, 200), Some(false));
    let cp = Metric::SumSquaredDistance {
        dims: vec![0],
        goal: vec![0.0],
        horizon: 5,
        padding: 1.5,
    };
    // Two scored steps, three missing ones padded.
    assert!((cp.score(&r).unwrap() - (0.04 + 0.2025 + 3.0 * 1.5)).abs() < 1e-12);
    let wf = Metric::FinalValue {
        dim: 1,
        scale: 0.01,
    };
    assert_eq!(wf.score(&r).unwrap(), 0.0);
    // A metric that does not fit the states is an error, not a panic.
    let outside = Metric::SumSquaredDistance {
        dims: vec![0, 5],
        goal: vec![0.0, 0.0],
        horizon: 5,
        padding: 0.0,
    };
    assert!(
        outside
            .score(&r)
            .unwrap_err()
            .to_string()
            .contains("dimension 5")
    );
    let beyond = Metric::FinalValue { dim: 9, scale: 1.0 };
    assert!(beyond.score(&r).is_err());
    let empty = Rollout {
        states: Vec::new(),
        actions: Vec::new(),
        terminated: false,
    };
    assert!(wf.score(&empty).is_err());
    assert!(!wf.lower_is_better() && mc.lower_is_better());
    let full = Rollout {
        states: vec![vec![0.0]; 201],
        actions: vec![vec![0.0]; 200],
        terminated: false,
    };
    assert_eq!(Success::Survived.of(&full, 200), Some(true));
}

#[test]
fn experiments_are_defined_as_in_the_paper() {
    let mc = Experiment::mountain_car();
    assert_eq!(mc.runs, 50);
    assert_eq!(
        mc.targets,
        vec![
            TargetType::Learned(ModelKind::Joint),
            TargetType::Learned(ModelKind::Single),
            TargetType::Learned(ModelKind::Fleet)
        ]
    );
    let b = &mc.cases[0].benchmark;
    assert_eq!(b.fleet().unwrap().samples, vec![20, 100, 100]);
    assert_eq!(
        (
            b.support.design.points(),
            b.learn.policy_iteration.max_iterations
        ),
        (200, 20)
    );
    assert_eq!(
        b.learn.policy_iteration.convergence,
        gprl::Convergence::MeanSquaredChange { tolerance: 1e-5 }
    );
    assert_eq!(b.planner, fwpi::Planner::Paper);
    let cp = Benchmark::cart_pole();
    assert_eq!(cp.fleet().unwrap().samples, vec![5, 50, 50]);
    assert_eq!(
        (
            cp.support.design.points(),
            cp.learn.policy_iteration.max_iterations
        ),
        (300, 10)
    );
    let wf = Benchmark::wind_farm();
    assert_eq!(wf.fleet().unwrap().samples, vec![50; 8]);
    let s = Experiment::sensitivity();
    let levels: Vec<f64> = s.cases.iter().map(|c| c.level.unwrap()).collect();
    assert_eq!(levels.len(), 11);
    assert!((levels[0] - 5e-4).abs() < 1e-15 && (levels[10] - 1.5e-3).abs() < 1e-15);
    let icm = Experiment::icm();
    assert_eq!(
        icm.targets,
        vec![
            TargetType::Learned(ModelKind::Fleet),
            TargetType::Learned(ModelKind::Icm)
        ]
    );
    assert_eq!(icm.run_specs().len(), 2 * 2 * 50);
    // Experiments round-trip through JSON (so a variant can be written as a file).
    let json = serde_json::to_string(&Experiment::all()).unwrap();
    let back: Vec<Experiment> = serde_json::from_str(&json).unwrap();
    assert_eq!(back, Experiment::all());
    assert!(Experiment::by_name("nope").is_err());
}
