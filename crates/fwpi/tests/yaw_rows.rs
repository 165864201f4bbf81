//! The yaw rows as a benchmark family (docs/experiments.md §17): names, specs in data units,
//! simulated data, the gain-fraction metric, the stable planner's settings, the experiment
//! outside the default study, and runs through `fwpi::run`.

use envs::{YawRow, YawRowConfig};
use fwpi::gprl::{LengthScales, SupportDesign, ValueHyperparameters};
use fwpi::{
    Benchmark, BenchmarkName, Case, Experiment, ExperimentName, Metric, ModelKind, Planner,
    ProblemSpec, Rollout, RowLength, StablePlanner, TargetType, run, simulate_fleet,
    yaw_row_optimum,
};

fn length(n: usize) -> RowLength {
    RowLength::new(n).unwrap()
}

#[test]
fn every_row_length_is_a_benchmark_with_its_own_name() {
    for n in 2..=8 {
        let name: BenchmarkName = format!("yaw-row-{n}").parse().unwrap();
        assert_eq!(name, BenchmarkName::YawRow(length(n)));
        assert_eq!(
            serde_json::to_string(&name).unwrap(),
            format!("\"yaw-row-{n}\"")
        );
        let b = Benchmark::paper(name);
        assert_eq!(b.name, name);
        assert_eq!(b.fleet().unwrap().len(), 8);
        assert!(!b.metric.lower_is_better());
        assert!(name.metric_label().ends_with("higher is better"));
    }
    let err = "yaw-row-9"
        .parse::<BenchmarkName>()
        .unwrap_err()
        .to_string();
    assert!(err.contains("yaw-row-N"), "{err}");
}

#[test]
fn the_metric_is_the_fraction_of_the_target_rows_optimal_gain() {
    let n = length(3);
    let b = Benchmark::yaw_row(n);
    let target = YawRow::new(YawRowConfig::new(3)).unwrap();
    let optimum = yaw_row_optimum(n);
    let Metric::GainFraction {
        dim,
        zero,
        optimum: best,
    } = b.metric.clone()
    else {
        panic!("{:?}", b.metric)
    };
    assert_eq!((dim, zero), (2, 0.0));
    assert_eq!(best, target.power_entry(optimum.power_w));
    // Scored on episodes: zero yaw 0, the optimal yaws 1, half-way in power ½.
    let score = |last: Vec<f64>| {
        b.metric
            .score(&Rollout {
                states: vec![target.zero_yaw_state(), last],
                actions: vec![vec![0.0, 0.0]],
                terminated: false,
            })
            .unwrap()
    };
    assert_eq!(score(target.zero_yaw_state()), 0.0);
    let at_optimum = target.state_at(&optimum.yaws_deg).unwrap();
    assert!((score(at_optimum) - 1.0).abs() < 1e-12);
    assert!((score(vec![0.3, 0.1, 0.5 * best]) - 0.5).abs() < 1e-12);
    // The same number as the optimiser's own fraction, in watts.
    let yaws = [-20.0, -25.0];
    let s = target.state_at(&yaws).unwrap();
    let watts = target.total_power_w(&yaws).unwrap();
    assert!((score(s) - optimum.gain_fraction(watts)).abs() < 1e-9);
    // A metric whose optimum is not above its baseline is refused.
    for bad in [(1.0, 1.0), (1.0, 0.5), (0.0, f64::NAN)] {
        let m = Metric::GainFraction {
            dim: 2,
            zero: bad.0,
            optimum: bad.1,
        };
        assert!(m.check(3).is_err(), "{bad:?}");
    }
    assert!(
        b.metric.check(2).is_err(),
        "dimension 2 of a 2-dimensional state"
    );
}

#[test]
fn specs_round_trip_and_speak_watts_and_degrees() {
    for n in [2, 3, 5] {
        for &planner in Planner::ALL {
            let spec = ProblemSpec::builtin(BenchmarkName::YawRow(length(n)), planner).unwrap();
            let text = serde_json::to_string_pretty(&spec).unwrap();
            let back: ProblemSpec = serde_json::from_str(&text).unwrap();
            assert_eq!(back, spec);
            assert_eq!(spec.name, format!("yaw-row-{n}"));
            let names: Vec<&str> = spec.state.iter().map(|d| d.name.as_str()).collect();
            let mut want: Vec<String> = (1..n).map(|i| format!("yaw_{i}")).collect();
            want.push("power".into());
            assert_eq!(names, want);
            assert_eq!(spec.action.grid.len(), 3usize.pow(n as u32 - 1));
            let problem = back.check().unwrap();
            // A state of the row in data units: degrees and the total power in watts.
            let row = YawRow::new(YawRowConfig::new(n)).unwrap();
            let yaws: Vec<f64> = (0..n - 1).map(|i| -25.0 - i as f64).collect();
            let watts = row.total_power_w(&yaws).unwrap();
            let mut data = yaws.clone();
            data.push(watts);
            let model = problem.units().state_to_model(&data).unwrap();
            let want = row.state_at(&yaws).unwrap();
            for (a, b) in model.iter().zip(&want) {
                assert!((a - b).abs() < 1e-9, "{model:?} against {want:?}");
            }
            // The reward's goal is the unwaked power in watts.
            assert!((spec.reward[0].goal - row.unwaked_power_w()).abs() < 1e-3);
        }
    }
}

#[test]
fn simulated_rows_are_in_watts_and_degrees() {
    let name = BenchmarkName::YawRow(length(3));
    let members = simulate_fleet(name, Some(vec![5; 8]), 4).unwrap();
    assert_eq!(members.len(), 8);
    assert_eq!(members[0].name, "target");
    let target = YawRow::new(YawRowConfig::new(3)).unwrap();
    let (states, actions, next) = (
        &members[0].states,
        &members[0].actions,
        &members[0].next_states,
    );
    assert_eq!((states.len(), actions.len(), next.len()), (5, 5, 5));
    for (s, (a, n)) in states.iter().zip(actions.iter().zip(next)) {
        assert!(s[..2].iter().all(|y| y.abs() <= 45.0 * 0.975));
        let watts = target.total_power_w(&s[..2]).unwrap();
        assert!((s[2] - watts).abs() < 1e-6 * watts, "{s:?}");
        let moved: Vec<f64> = s[..2].iter().zip(a).map(|(y, d)| y + d).collect();
        assert!((n[2] - target.total_power_w(&moved).unwrap()).abs() < 1e-6 * watts);
    }
    assert!(simulate_fleet(name, Some(vec![5; 3]), 4).is_err());
}

#[test]
fn the_stable_planner_holds_a_flat_value_function_on_every_row() {
    for n in RowLength::ALL {
        let plan = StablePlanner::yaw_row(n);
        assert_eq!(
            plan.support.design,
            SupportDesign::MaximinLatinHypercube {
                points: 25,
                candidates: 20
            }
        );
        let pi = &plan.policy_iteration;
        assert_eq!(pi.action_repeat, 3);
        // The look-ahead's rest action is the zero turn of the row's grid.
        let grid = envs::Env::actions(&YawRow::new(YawRowConfig::new(n.turbines())).unwrap());
        let (depth, continuation) = plan.lookahead;
        let fwpi::gprl::Continuation::KeepOrRest { rest } = continuation else {
            panic!("{continuation:?}")
        };
        assert_eq!(depth, 5);
        assert!(grid[rest].iter().all(|&t| t == 0.0), "{:?}", grid[rest]);
        let ValueHyperparameters::Fixed {
            signal_variance,
            lengthscales: LengthScales::Absolute(l),
        } = &pi.value_gp.hyperparameters
        else {
            panic!("{:?}", pi.value_gp.hyperparameters)
        };
        assert_eq!(*signal_variance, 1.0);
        assert_eq!(l, &vec![1000.0; n.turbines()]);
        let b = Benchmark::yaw_row(n).stable();
        assert_eq!(b.planner, Planner::Stable);
        assert_eq!(b.support, plan.support);
        assert_eq!(b.learn.policy_iteration, plan.policy_iteration);
        assert_eq!((b.learn.lookahead, b.learn.continuation), plan.lookahead);
        assert_eq!(
            (b.learn.model.restarts, b.learn.model.standardise_outputs),
            (fwpi::ROW_FIT_RESTARTS, true)
        );
        // The fleet, the samples, the episode and the metric stay the paper planner's.
        let paper = Benchmark::yaw_row(n);
        assert_eq!(
            (b.fleet, b.max_steps, b.metric),
            (paper.fleet, 50, paper.metric)
        );
    }
}

#[test]
fn the_rows_experiment_is_outside_the_default_study() {
    let e = Experiment::wind_farm_rows().under(Planner::Stable);
    assert_eq!(e.name, "wind-farm-rows-stable");
    assert_eq!(
        ExperimentName::of(&e.name),
        Some((ExperimentName::WindFarmRows, Planner::Stable))
    );
    let names: Vec<BenchmarkName> = e.cases.iter().map(|c| c.benchmark.name).collect();
    assert_eq!(
        names,
        (2..=6)
            .map(|n| BenchmarkName::YawRow(length(n)))
            .collect::<Vec<_>>()
    );
    assert_eq!(
        e.targets,
        [
            TargetType::Learned(ModelKind::Joint),
            TargetType::Learned(ModelKind::Single),
            TargetType::Learned(ModelKind::Fleet),
            TargetType::Learned(ModelKind::Icm),
            TargetType::Oracle
        ]
    );
    assert_eq!((e.runs, e.first_seed), (20, 0));
    e.check().unwrap();
    assert!(Experiment::all().iter().all(|x| !x.name.contains("rows")));
    assert!(
        Experiment::all()
            .iter()
            .flat_map(|x| &x.cases)
            .all(|c| !matches!(c.benchmark.name, BenchmarkName::YawRow(_)))
    );
    assert_eq!(Experiment::optional()[0], e);
    assert_eq!(Experiment::by_name("wind-farm-rows-stable").unwrap(), e);
    assert_eq!(
        Experiment::catalogue().len(),
        Experiment::all().len() + Experiment::optional().len()
    );
}

#[test]
fn a_smoke_test_of_three_turbines_runs_through_fwpi_run() {
    let case = Case {
        benchmark: Benchmark::yaw_row(length(3)).stable().smoke_test(),
        level: None,
    };
    let env_fleet = case.benchmark.fleet().unwrap();
    assert_eq!(env_fleet.samples, vec![4, 8, 8, 8, 8, 8, 8, 8]);
    for target in [
        TargetType::Learned(ModelKind::Joint),
        TargetType::Learned(ModelKind::Single),
        TargetType::Learned(ModelKind::Fleet),
        TargetType::Oracle,
    ] {
        let out = run("rows-smoke", &case, target, 5).unwrap();
        let r = &out.record;
        assert_eq!(r.benchmark, BenchmarkName::YawRow(length(3)));
        assert_eq!((r.steps, r.success), (12, None));
        assert_eq!(r.start_state, vec![0.0; 3]);
        // The metric is the final state's share of the optimal gain, on the true dynamics.
        let Metric::GainFraction { optimum, .. } = case.benchmark.metric else {
            unreachable!()
        };
        assert_eq!(r.metric, r.final_state[2] / optimum);
        let target_env = env_fleet.target();
        let yaws: Vec<f64> = r.final_state[..2].iter().map(|y| y * 45.0).collect();
        let truth = YawRow::new(YawRowConfig::new(3)).unwrap();
        assert_eq!(r.final_state, truth.state_at(&yaws).unwrap());
        assert!(r.metric <= 1.0 + 1e-12, "{target}: {}", r.metric);
        assert_eq!(target_env.state_dim(), 3);
        match target {
            TargetType::Learned(ModelKind::Fleet) => {
                let c = r.correlation.as_ref().unwrap();
                assert_eq!((c.len(), c[0].len(), c[0][0][0]), (3, 8, 1.0));
            }
            TargetType::Oracle => assert!(out.agent.models().is_empty()),
            _ => assert!(r.correlation.is_none()),
        }
    }
}

/// With the true dynamics the stable planner climbs the 3-turbine row to its optimum
/// (docs/results.md, "Rows of N turbines": 0.9948 on every seed).
#[test]
fn with_the_true_dynamics_the_stable_planner_reaches_the_optimum_of_three_turbines() {
    let case = Case {
        benchmark: Benchmark::yaw_row(length(3)).stable(),
        level: None,
    };
    let out = run("rows-oracle", &case, TargetType::Oracle, 100).unwrap();
    assert!(out.record.metric > 0.99, "{}", out.record.metric);
    assert!(out.record.converged);
}
