//! Agent files are checked when they are read: an edited file that loads can act, and one that
//! could not act is refused with the reason.

use fwpi::{Agent, Benchmark, Case, ModelKind, SavedAgent, TargetType, run};
use serde_json::Value;

fn saved_agent() -> Value {
    let case = Case {
        benchmark: Benchmark::mountain_car().smoke_test(),
        level: None,
    };
    let out = run(
        "agent-files",
        &case,
        TargetType::Learned(ModelKind::Single),
        0,
    )
    .unwrap();
    serde_json::to_value(out.agent.to_saved().unwrap()).unwrap()
}

fn load(v: &Value) -> fwpi::Result<Agent> {
    let saved: SavedAgent = serde_json::from_value(v.clone()).expect("still an agent file");
    Agent::from_saved(saved)
}

#[test]
fn edited_agent_files_are_refused_or_act() {
    let good = saved_agent();
    let agent = load(&good).unwrap();
    assert_eq!(agent.act_in_model_units(&[-0.5, 0.0]).unwrap().len(), 1);

    type Edit = fn(&mut Value);
    let edits: [(&str, Edit, &str); 8] = [
        (
            "no actions",
            |v| v["policy"]["actions"] = Value::Array(vec![]),
            "empty",
        ),
        (
            "a ragged support state",
            |v| v["policy"]["value"]["support"][3] = serde_json::json!([0.1]),
            "support state",
        ),
        (
            "a reward dimension out of range",
            |v| v["policy"]["reward"]["dims"][0] = 5.into(),
            "reward dimension",
        ),
        ("γ = 5", |v| v["policy"]["gamma"] = 5.0.into(), "discount"),
        (
            "a short β",
            |v| {
                v["policy"]["value"]["beta"].as_array_mut().unwrap().pop();
            },
            "β",
        ),
        (
            "a negative length scale",
            |v| v["policy"]["value"]["lengthscales"][0] = (-1.0).into(),
            "length scale",
        ),
        (
            "an action of the wrong dimension",
            |v| v["policy"]["actions"][0] = serde_json::json!([0.0, 1.0]),
            "action dimension",
        ),
        (
            "a missing transition model",
            |v| {
                v["models"].as_array_mut().unwrap().pop();
            },
            "one transition model per state dimension",
        ),
    ];
    for (what, edit, says) in edits {
        let mut v = good.clone();
        edit(&mut v);
        match load(&v) {
            Ok(_) => panic!("{what}: loaded"),
            Err(e) => assert!(e.to_string().contains(says), "{what}: {e}"),
        }
    }
}

/// The same data, spec and seed give the same agent file, byte for byte: the file keeps the
/// agent, not how long it took (its timings stay in memory). A version 1 file, which kept the
/// timings, still reads and acts alike.
#[test]
fn agent_files_are_byte_identical_across_runs_and_old_files_read() {
    let case = Case {
        benchmark: Benchmark::mountain_car().stable().smoke_test(),
        level: None,
    };
    let learn = || {
        run(
            "agent-files",
            &case,
            TargetType::Learned(ModelKind::Fleet),
            3,
        )
        .unwrap()
        .agent
    };
    let (first, second) = (learn(), learn());
    assert!(
        first.timings().fit_seconds > 0.0,
        "the run's timings are kept in memory"
    );
    let text = |a: &Agent| serde_json::to_string(&a.to_saved().unwrap()).unwrap();
    assert_eq!(text(&first), text(&second));
    let saved: Value = serde_json::from_str(&text(&first)).unwrap();
    assert_eq!(saved["version"], fwpi::AGENT_FORMAT_VERSION);
    assert!(saved.get("timings").is_none());
    assert!(
        saved["diagnostics"]["records"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r.get("seconds").is_none())
    );

    // Version 1: the same agent with its timings and per-iteration seconds.
    let mut old = saved.clone();
    old["version"] = 1.into();
    old["timings"] = serde_json::to_value(first.timings()).unwrap();
    for r in old["diagnostics"]["records"].as_array_mut().unwrap() {
        r["seconds"] = serde_json::json!([0.01, 0.02, 0.03]);
    }
    let read = load(&old).unwrap();
    assert_eq!(read.timings(), fwpi::Timings::default());
    for state in [[-0.5, 0.0], [0.2, 0.03], [-1.0, -0.05]] {
        assert_eq!(
            read.act_in_model_units(&state).unwrap(),
            first.act_in_model_units(&state).unwrap()
        );
    }
    assert_eq!(
        text(&read),
        text(&first),
        "read back, it is written as version 2"
    );
    let mut future = saved;
    future["version"] = 3.into();
    let err = load(&future).expect_err("version 3 refused").to_string();
    assert!(err.contains("unknown agent format version 3"), "{err}");
}
