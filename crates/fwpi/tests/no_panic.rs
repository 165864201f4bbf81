//! Any input: Ok or Err, never a panic, and no non-finite number in an output. Agent files and
//! experiment configurations with their numbers and lists changed at random, and env step lines
//! with arbitrary states and actions (a bounded number of cases: the fuzzers go further).

use std::sync::OnceLock;

use fwpi::{Agent, Benchmark, Case, Experiment, SavedAgent, TargetType, run};
use proptest::prelude::*;
use serde_json::Value;

/// Numbers that break things: zero, signs, the float range's ends, non-integers where counts are.
const NASTY: [f64; 12] = [
    0.0, -1.0, 1.0, 0.5, 5.0, -0.0, 1e308, -1e308, 1e-308, 1e20, 3.0, 1e6,
];

/// A change of one leaf: a number replaced, or a list emptied, cut short or grown.
#[derive(Debug, Clone)]
enum Edit {
    Number(usize, f64),
    Empty(usize),
    Truncate(usize),
    Duplicate(usize),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        4 => (any::<usize>(), prop::sample::select(NASTY.to_vec())).prop_map(|(i, v)| Edit::Number(i, v)),
        1 => any::<usize>().prop_map(Edit::Empty),
        1 => any::<usize>().prop_map(Edit::Truncate),
        1 => any::<usize>().prop_map(Edit::Duplicate),
    ];
    prop::collection::vec(edit, 1..4)
}

/// JSON pointers to every number (`numbers`) and every list (`lists`) of `v`.
fn leaves(v: &Value, at: &str, numbers: &mut Vec<String>, lists: &mut Vec<String>) {
    match v {
        Value::Number(_) => numbers.push(at.to_string()),
        Value::Array(a) => {
            lists.push(at.to_string());
            for (k, x) in a.iter().enumerate() {
                leaves(x, &format!("{at}/{k}"), numbers, lists);
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                leaves(x, &format!("{at}/{k}"), numbers, lists);
            }
        }
        _ => {}
    }
}

fn apply(mut v: Value, edits: &[Edit]) -> Value {
    for e in edits {
        let (mut numbers, mut lists) = (Vec::new(), Vec::new());
        leaves(&v, "", &mut numbers, &mut lists);
        match *e {
            Edit::Number(i, x) if !numbers.is_empty() => {
                if let Some(leaf) = v.pointer_mut(&numbers[i % numbers.len()]) {
                    *leaf = serde_json::json!(x);
                }
            }
            Edit::Empty(i) | Edit::Truncate(i) | Edit::Duplicate(i) if !lists.is_empty() => {
                let Some(Value::Array(a)) = v.pointer_mut(&lists[i % lists.len()]) else {
                    continue;
                };
                match e {
                    Edit::Empty(_) => a.clear(),
                    Edit::Truncate(_) => {
                        a.pop();
                    }
                    _ => {
                        if let Some(first) = a.first().cloned() {
                            a.push(first);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    v
}

fn smoke_case() -> Case {
    Case {
        benchmark: Benchmark::mountain_car().smoke_test(),
        level: None,
    }
}

fn saved_agent() -> &'static Value {
    static AGENT: OnceLock<Value> = OnceLock::new();
    AGENT.get_or_init(|| {
        let out = run("no-panic", &smoke_case(), TargetType::Fleet, 0).unwrap();
        serde_json::to_value(out.agent.to_saved().unwrap()).unwrap()
    })
}

fn finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn edited_agent_files_load_and_act_or_are_refused(
        e in edits(),
        state in prop::collection::vec(prop::sample::select(NASTY.to_vec()), 0..4),
    ) {
        let v = apply(saved_agent().clone(), &e);
        let agent = serde_json::from_value::<SavedAgent>(v)
            .ok()
            .and_then(|saved| Agent::from_saved(saved).ok());
        if let Some(agent) = agent {
            if let Ok(a) = agent.act(&state) {
                prop_assert!(finite(&a), "{a:?}");
            }
            if let Ok(a) = agent.act(&[-0.5, 0.0]) {
                prop_assert!(finite(&a), "{a:?}");
            }
        }
    }

    #[test]
    fn edited_experiment_configurations_are_checked_or_refused(e in edits()) {
        let exp = Experiment {
            name: "no-panic".into(),
            description: "edited".into(),
            cases: vec![smoke_case()],
            targets: vec![TargetType::Fleet, TargetType::Single],
            runs: 1,
            first_seed: 0,
        };
        let v = apply(serde_json::to_value(exp).unwrap(), &e);
        if let Ok(exp) = serde_json::from_value::<Experiment>(v) {
            let _ = exp.check();
        }
    }

    #[test]
    fn env_step_lines_answer_or_refuse(
        env in prop::sample::select(vec!["mountain-car", "cart-pole", "wind-farm"]),
        member in 0usize..9,
        state in prop::collection::vec(prop::sample::select(NASTY.to_vec()), 0..5),
        action in prop::collection::vec(prop::sample::select(NASTY.to_vec()), 0..3),
    ) {
        let line = serde_json::json!({"state": state, "action": action}).to_string() + "\n";
        let mut out = Vec::new();
        if fwpi::envs::step_json_lines(env, member, line.as_bytes(), &mut out).is_ok() {
            let text = String::from_utf8(out).unwrap();
            prop_assert!(!text.contains("null"), "{text}");
        }
    }
}
