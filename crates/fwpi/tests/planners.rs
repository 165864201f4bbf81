//! The two planners: experiment names, the planner label in records, the stable planner's
//! settings, the sample-efficiency study, and a stable run that controls.

use fwpi::gprl::{Convergence, SupportDesign, ValueHyperparameters};
use fwpi::{
    Benchmark, Case, Experiment, FleetSpec, GoalInPlanning, ModelKind, Planner, StablePlanner,
    TargetType, WAKE_FIT_ITERATIONS, run,
};

#[test]
fn planners_have_names_suffixes_and_parse_back() {
    for &p in Planner::ALL {
        assert_eq!(p.name().parse::<Planner>().unwrap(), p);
        assert_eq!(p.to_string(), p.name());
    }
    assert!("evidence".parse::<Planner>().is_err());
    assert_eq!(Planner::Paper.suffix(), "");
    assert_eq!(Planner::Stable.suffix(), "-stable");
}

#[test]
fn the_stable_study_renames_every_experiment_and_keeps_the_paper_one() {
    let paper = Experiment::paper_study();
    let stable = Experiment::stable_study();
    assert!(paper.iter().all(|e| e.planner() == Planner::Paper));
    assert!(stable.iter().all(|e| e.planner() == Planner::Stable));
    let names: Vec<&str> = stable.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "mountain-car-stable",
            "cart-pole-stable",
            "wind-farm-stable",
            "sensitivity-stable",
            "icm-stable",
            "oracle-stable",
            "sample-efficiency-stable"
        ]
    );
    // Everything but the planner is the paper experiment's: fleets, samples, episodes, metrics,
    // target types, seeds.
    for s in &stable {
        let p = paper
            .iter()
            .find(|p| format!("{}-stable", p.name) == s.name)
            .unwrap();
        assert_eq!(
            (p.runs, p.first_seed, &p.targets),
            (s.runs, s.first_seed, &s.targets)
        );
        for (cp, cs) in p.cases.iter().zip(&s.cases) {
            let (bp, bs) = (&cp.benchmark, &cs.benchmark);
            assert_eq!(cp.level, cs.level);
            assert_eq!(
                (&bp.name, &bp.fleet, &bp.samples),
                (&bs.name, &bs.fleet, &bs.samples)
            );
            assert_eq!((bp.max_steps, &bp.metric), (bs.max_steps, &bs.metric));
            // The model settings are the paper experiment's but for the fits' iteration cap,
            // which the stable planner sets: 200 on the wind farm, GPy's 1,000 elsewhere.
            let mut model = bp.learn.model.clone();
            model.optimiser.max_iters = bs.learn.model.optimiser.max_iters;
            assert_eq!(model, bs.learn.model);
            let cap = if bp.fleet == FleetSpec::WindFarm {
                WAKE_FIT_ITERATIONS
            } else {
                bp.learn.model.optimiser.max_iters
            };
            assert_eq!(bs.learn.model.optimiser.max_iters, cap, "{}", bs.name);
            assert_eq!(bp.learn.model.optimiser.max_iters, 1000, "GPy's cap");
            assert_eq!(bs.planner, Planner::Stable);
        }
    }
    // Turning a stable experiment stable again changes nothing.
    assert_eq!(stable[0].clone().under(Planner::Stable), stable[0]);
    assert_eq!(
        Experiment::all().len(),
        paper.len() + stable.len(),
        "the default study is both"
    );
}

#[test]
fn the_stable_planner_holds_its_hyperparameters_on_a_grid() {
    for (bench, plan) in [
        (
            Benchmark::mountain_car().stable(),
            StablePlanner::mountain_car(),
        ),
        (Benchmark::cart_pole().stable(), StablePlanner::cart_pole()),
        (Benchmark::wind_farm().stable(), StablePlanner::wind_farm()),
    ] {
        assert_eq!(bench.support, plan.support);
        assert!(matches!(bench.support.design, SupportDesign::Grid { .. }));
        let pi = &bench.learn.policy_iteration;
        assert!(matches!(
            pi.value_gp.hyperparameters,
            ValueHyperparameters::Fixed { .. }
        ));
        assert!(matches!(
            pi.convergence,
            Convergence::PolicyUnchanged { .. }
        ));
        assert_eq!(pi.gamma, 0.99);
    }
    assert_eq!(
        Benchmark::mountain_car().stable().learn.goal,
        GoalInPlanning::Absorbing
    );
    assert_eq!(
        Benchmark::cart_pole()
            .stable()
            .learn
            .policy_iteration
            .action_repeat,
        3
    );
    assert_eq!(Benchmark::mountain_car().learn.goal, GoalInPlanning::Ignore);
}

#[test]
fn the_sample_efficiency_study_has_the_target_sample_count_as_its_level() {
    let e = Experiment::sample_efficiency();
    let cells: Vec<(String, f64, usize)> = e
        .cases
        .iter()
        .map(|c| {
            let samples = c.benchmark.fleet().unwrap().samples;
            assert_eq!(samples[0] as f64, c.level.unwrap());
            (c.benchmark.name.to_string(), c.level.unwrap(), samples[1])
        })
        .collect();
    let mc: Vec<f64> = cells
        .iter()
        .filter(|c| c.0 == "mountain-car")
        .map(|c| c.1)
        .collect();
    let cp: Vec<f64> = cells
        .iter()
        .filter(|c| c.0 == "cart-pole")
        .map(|c| c.1)
        .collect();
    assert_eq!(mc, [3.0, 5.0, 10.0, 20.0, 40.0]);
    assert_eq!(cp, [2.0, 5.0, 10.0, 20.0, 50.0]);
    assert!(
        cells
            .iter()
            .all(|c| c.2 == if c.0 == "mountain-car" { 100 } else { 50 })
    );
    assert!(
        e.targets.contains(&TargetType::Learned(ModelKind::Icm))
            && !e.targets.contains(&TargetType::Oracle)
    );
}

#[test]
fn a_stable_run_with_the_true_dynamics_drives_the_mountain_car_to_the_goal() {
    let case = Case {
        benchmark: Benchmark::mountain_car().stable(),
        level: None,
    };
    for seed in [0, 1] {
        let out = run("planners", &case, TargetType::Oracle, seed).unwrap();
        let r = &out.record;
        assert_eq!(r.planner, Planner::Stable);
        assert_eq!(r.success, Some(true), "seed {seed}: {r:?}");
        assert!(r.converged && !r.contraction_violated && !r.negative_values);
        assert!(r.spectral_radius.unwrap() < 1.0);
    }
    // The paper's planner labels its records too.
    let paper = Case {
        benchmark: Benchmark::mountain_car().smoke_test(),
        level: None,
    };
    let out = run(
        "planners",
        &paper,
        TargetType::Learned(ModelKind::Single),
        0,
    )
    .unwrap();
    assert_eq!(out.record.planner, Planner::Paper);
}
