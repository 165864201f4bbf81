//! Agent files are checked when they are read: an edited file that loads can act, and one that
//! could not act is refused with the reason.

use fwpi::{Agent, Benchmark, Case, SavedAgent, TargetType, run};
use serde_json::Value;

fn saved_agent() -> Value {
    let case = Case {
        benchmark: Benchmark::mountain_car().smoke_test(),
        level: None,
    };
    let out = run("agent-files", &case, TargetType::Single, 0).unwrap();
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
    assert_eq!(agent.act(&[-0.5, 0.0]).unwrap().len(), 1);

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
