//! A built-in benchmark's problem spec, through JSON, learns exactly the agent of the
//! benchmark's own run from the same data and seed.

use fwpi::{
    Benchmark, BenchmarkName, Case, FleetTransitions, MemberData, ModelKind, Planner, ProblemSpec,
    TargetType, learn, run,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn saved_without_timings(agent: &fwpi::Agent) -> serde_json::Value {
    let mut v = serde_json::to_value(agent.to_saved().unwrap()).unwrap();
    v["timings"] = serde_json::Value::Null;
    for r in v["diagnostics"]["records"].as_array_mut().unwrap() {
        r["seconds"] = serde_json::Value::Null;
    }
    v
}

#[test]
fn a_spec_through_json_learns_the_benchmarks_agent() {
    // The yaw rows share one path whatever their length; rows beyond four turbines (81 and more
    // actions) would make this test slow.
    let short = |b: &BenchmarkName| !matches!(b, BenchmarkName::YawRow(n) if n.turbines() > 4);
    for name in BenchmarkName::ALL.into_iter().filter(short) {
        for &planner in Planner::ALL {
            let paper = Benchmark::paper(name);
            let benchmark = match planner {
                Planner::Paper => paper,
                Planner::Stable => paper.stable(),
            }
            .smoke_test();
            for kind in [ModelKind::Fleet, ModelKind::Single] {
                let target = TargetType::from(kind);
                let seed = 11;
                let case = Case {
                    benchmark: benchmark.clone(),
                    level: None,
                };
                let built_in = run("spec-test", &case, target, seed).unwrap();
                let text =
                    serde_json::to_string_pretty(&ProblemSpec::of(&benchmark).unwrap()).unwrap();
                let problem = serde_json::from_str::<ProblemSpec>(&text)
                    .unwrap()
                    .check()
                    .unwrap();
                // The same draws as the run: the support set, then the fleet's batches.
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let support = problem.support_set(&mut rng).unwrap();
                let batches = benchmark.fleet().unwrap().sample(&mut rng).unwrap();
                let agent = learn(&problem, &batches, 0, kind, &support, &mut rng).unwrap();
                assert_eq!(
                    saved_without_timings(&agent),
                    saved_without_timings(&built_in.agent),
                    "{name} {planner} {target}"
                );
            }
        }
    }
}

/// Data in data units convert to the model units the benchmark's runs use (to rounding: the
/// velocity's scale 0.07 is not a power of two), and the agent acts on observations in data
/// units.
#[test]
fn data_units_convert_to_model_units_and_back() {
    let benchmark = Benchmark::mountain_car().stable();
    let problem = ProblemSpec::of(&benchmark).unwrap().check().unwrap();
    let units = problem.units();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let batches = benchmark.fleet().unwrap().sample(&mut rng).unwrap();
    let to_data = |s: &[f64]| -> Vec<f64> {
        s.iter()
            .zip(&units.state)
            .map(|(v, u)| u.to_data(*v))
            .collect()
    };
    type Rows = Vec<Vec<f64>>;
    let rows: Vec<(Rows, Rows, Rows)> = batches
        .iter()
        .map(|b| {
            (
                b.iter().map(|t| to_data(&t.state)).collect(),
                b.iter().map(|t| t.action.clone()).collect(),
                b.iter().map(|t| to_data(&t.next_state)).collect(),
            )
        })
        .collect();
    let names = ["target", "source-a", "source-b"];
    let members: Vec<MemberData> = rows
        .iter()
        .zip(names)
        .map(|((s, a, n), name)| MemberData {
            name: name.to_string(),
            states: s.clone(),
            actions: a.clone(),
            next_states: n.clone(),
        })
        .collect();
    let data = FleetTransitions::from_rows("test", &members, &problem).unwrap();
    assert_eq!(data.members, names);
    for (got, want) in data.batches.iter().zip(&batches) {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            for (a, b) in g
                .state
                .iter()
                .chain(&g.next_state)
                .zip(w.state.iter().chain(&w.next_state))
            {
                assert!(
                    (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1.0),
                    "{a} vs {b}"
                );
            }
            assert_eq!(g.action, w.action);
        }
    }
    // Velocity 0.07 (data units) is 1 in model units; the agent's action is in data units.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let support = problem.support_set(&mut rng).unwrap();
    let agent = learn(
        &problem,
        &data.batches,
        0,
        ModelKind::Fleet,
        &support,
        &mut rng,
    )
    .unwrap();
    assert_eq!(
        agent.act(&[-0.5, 0.07]).unwrap(),
        agent.act_in_model_units(&[-0.5, 1.0]).unwrap()
    );
    assert!(agent.act(&[-0.5]).is_err());
}

/// gymnasium's discrete cart-pole action (0 pushes left, 1 right) maps onto the model's ±1 by
/// the spec's offset and scale, and the agent answers in 0/1.
#[test]
fn a_discrete_action_maps_through_offset_and_scale() {
    let mut spec = ProblemSpec::builtin(BenchmarkName::CartPole, Planner::Stable).unwrap();
    spec.action.dims[0] = fwpi::ActionDimSpec {
        name: "action".into(),
        low: 0.0,
        high: 1.0,
        scale: 0.5,
        offset: 0.5,
        increments: None,
    };
    spec.action.grid = vec![vec![0.0], vec![1.0]];
    let problem = spec.check().unwrap();
    assert_eq!(problem.actions(), [vec![-1.0], vec![1.0]]);
    assert_eq!(problem.units().action_to_data(&[-1.0]).unwrap(), vec![0.0]);
    assert_eq!(problem.units().action_to_model(&[1.0]).unwrap(), vec![1.0]);
}

/// A fuzzing finding: a spec whose support grid has 16 × 11,111,111,116 states aborted the
/// process allocating 4 TB; it is refused by the check.
#[test]
fn a_support_grid_too_large_to_allocate_is_refused() {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    spec.support.as_mut().unwrap().design = fwpi::gprl::SupportDesign::Grid {
        points_per_dim: vec![16, 11_111_111_116],
    };
    let err = spec.check().unwrap_err().to_string();
    assert!(err.contains("support") && err.contains("refused"), "{err}");
}

/// A yaw row's turns increment its yaws: its spec says so by name, the models see the commanded
/// yaws (N − 1 power inputs, not 2(N − 1)), and a yaw's Δ output is what the row adds to the
/// command (nothing inside the ±45° clip).
#[test]
fn a_yaw_rows_turns_increment_its_yaws() {
    let name = BenchmarkName::YawRow(fwpi::RowLength::new(4).unwrap());
    let spec = ProblemSpec::builtin(name, Planner::Stable).unwrap();
    let moved: Vec<Option<&str>> = spec
        .action
        .dims
        .iter()
        .map(|d| d.increments.as_deref())
        .collect();
    assert_eq!(moved, [Some("yaw_1"), Some("yaw_2"), Some("yaw_3")]);
    let problem = spec.check().unwrap();
    let layout = problem.layout();
    assert_eq!(layout.input_width(), 3);
    let fleet = Benchmark::paper(name).fleet().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let batches = fleet.sample(&mut rng).unwrap();
    let batch = &batches[0];
    for e in 0..3 {
        let (x, y) = layout.training_set(batch, e).unwrap();
        assert_eq!(x.ncols(), 3);
        for (i, t) in batch.iter().enumerate() {
            assert_eq!(x[(i, e)], t.state[e] + t.action[e] / 45.0);
            assert!(y[i].abs() < 1e-15, "residual {} of yaw {e}", y[i]);
        }
    }
    let (x, _) = layout.training_set(batch, 3).unwrap();
    assert_eq!(
        x.ncols(),
        3,
        "the power is a function of the commanded yaws"
    );
}

/// An increment of a state that does not exist, is no model input, or is moved twice is refused
/// when the spec is checked.
#[test]
fn impossible_increments_in_a_spec_are_refused() {
    let name = BenchmarkName::YawRow(fwpi::RowLength::new(3).unwrap());
    let spec = ProblemSpec::builtin(name, Planner::Stable).unwrap();
    let mut missing = spec.clone();
    missing.action.dims[0].increments = Some("yaw_9".into());
    let e = missing.check().unwrap_err().to_string();
    assert!(e.contains("yaw_9"), "{e}");
    let mut twice = spec.clone();
    twice.action.dims[1].increments = Some("yaw_1".into());
    assert!(twice.check().is_err());
    let mut not_input = spec;
    not_input.action.dims[0].increments = Some("power".into());
    let e = not_input.check().unwrap_err().to_string();
    assert!(e.contains("not a model input"), "{e}");
}

/// `FleetTransitions::write_csv` writes what `fwpi simulate` always wrote (a header, then the
/// member's name and the shortest round-trip decimals, comma-separated), quotes only a name
/// that needs it, and reads back as the very numbers written.
#[test]
fn written_csv_reads_back_as_the_same_transitions() {
    for name in [
        BenchmarkName::MountainCar,
        BenchmarkName::CartPole,
        BenchmarkName::WindFarm,
    ] {
        let problem = ProblemSpec::builtin(name, Planner::Stable)
            .unwrap()
            .check()
            .unwrap();
        let mut members = fwpi::simulate_fleet(name, None, 7).unwrap();
        let mut csv = Vec::new();
        FleetTransitions::write_csv(&members, &problem, &mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        // The format as hand-written before: one line per transition.
        let mut expected = format!("member,{}\n", fwpi::needed_columns(&problem).join(","));
        for m in &members {
            for ((s, a), n) in m.states.iter().zip(&m.actions).zip(&m.next_states) {
                expected.push_str(&m.name);
                for v in s.iter().chain(a).chain(n) {
                    expected.push_str(&format!(",{v}"));
                }
                expected.push('\n');
            }
        }
        assert_eq!(text, expected, "{name}");
        let read = FleetTransitions::from_reader(text.as_bytes(), "written", &problem).unwrap();
        let direct = FleetTransitions::from_rows("given", &members, &problem).unwrap();
        assert_eq!(read.members, direct.members);
        assert_eq!(read.batches, direct.batches, "{name}");

        // A name with a comma and a quote is quoted, and still reads back.
        members[1].name = "source \"a\", worn".into();
        let mut csv = Vec::new();
        FleetTransitions::write_csv(&members, &problem, &mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert!(text.contains("\"source \"\"a\"\", worn\","), "{text}");
        let read = FleetTransitions::from_reader(text.as_bytes(), "written", &problem).unwrap();
        assert_eq!(read.members[1], members[1].name);
        assert_eq!(read.batches[1], direct.batches[1]);
    }
}

/// A setting that cannot take effect is refused: goal states made absorbing in a spec without a
/// goal region (the cart-pole's termination is a failure region, the wind farm's none).
#[test]
fn an_absorbing_goal_without_a_goal_region_is_refused() {
    for name in [BenchmarkName::CartPole, BenchmarkName::WindFarm] {
        let mut spec = ProblemSpec::builtin(name, Planner::Stable).unwrap();
        assert!(spec.check().is_ok());
        spec.learn.goal = fwpi::GoalInPlanning::Absorbing;
        let err = spec.check().unwrap_err().to_string();
        assert!(
            err.contains("learn.goal") && err.contains("no goal region"),
            "{name}: {err}"
        );
    }
    // Where there is a goal region it is what the stable mountain car does.
    let spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    assert_eq!(spec.learn.goal, fwpi::GoalInPlanning::Absorbing);
    assert!(spec.check().is_ok());
}

/// A refused spec names the field at fault ([`fwpi::FwpiError::Setting`]), as a user would find
/// it in the JSON they wrote.
#[test]
fn a_refused_spec_names_the_field_at_fault() {
    let base = || ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    type Edit = fn(&mut ProblemSpec);
    let cases: [(Edit, &str); 9] = [
        (|s| s.state[1].low = f64::NAN, "state[1]"),
        (|s| s.state[0].name = "a b".into(), "state[0].name"),
        (|s| s.action.dims[0].scale = 0.0, "action.dims[0].scale"),
        (|s| s.action.grid[2] = vec![99.0], "action.grid[2]"),
        (|s| s.reward[0].dim = "speed".into(), "reward[0].dim"),
        (|s| s.reward[1].width = -1.0, "reward[1]"),
        (|s| s.learn.lookahead = 9, "learn.lookahead"),
        (
            |s| s.learn.policy_iteration.gamma = 1.5,
            "learn.policy_iteration",
        ),
        (
            |s| s.support.as_mut().unwrap().bounds = Some(vec![(0.0, 1.0)]),
            "support.bounds",
        ),
    ];
    for (edit, field) in cases {
        let mut spec = base();
        edit(&mut spec);
        match spec.check() {
            Err(fwpi::FwpiError::Setting { path, message }) => {
                assert_eq!(path, field, "{message}");
                assert!(!message.is_empty());
            }
            other => panic!("{field}: {other:?}"),
        }
    }
}
