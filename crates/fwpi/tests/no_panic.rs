//! Any input: Ok or Err, never a panic, and no non-finite number in an output. Agent files,
//! experiment configurations and problem specs with their numbers and lists changed at random,
//! env step lines with arbitrary states and actions, and fleet CSV files with fields, rows and
//! bytes changed at random (a bounded number of cases: the fuzzers go further).

use std::sync::OnceLock;

use fwpi::{
    Agent, Benchmark, BenchmarkName, Case, Experiment, FleetTransitions, ModelKind, Planner,
    ProblemSpec, SavedAgent, TargetType, learn_from_data, run,
};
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
        let out = run(
            "no-panic",
            &smoke_case(),
            TargetType::Learned(ModelKind::Fleet),
            0,
        )
        .unwrap();
        serde_json::to_value(out.agent.to_saved().unwrap()).unwrap()
    })
}

fn finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

/// What a spec that passed its check promises: dimensions, a non-empty grid of finite actions
/// of the action dimension (in the action box where actions are bounded), finite units, a
/// finite support box with low < high per state dimension, a finite reward peak, and a check
/// that passes again on the spec it kept. Returns a message for the first broken promise.
fn checked_spec_invariants(problem: &fwpi::ValidProblem) -> Result<(), String> {
    let (sd, ad) = (problem.state_dim(), problem.action_dim());
    let spec = problem.spec();
    if sd == 0 || ad == 0 || sd != spec.state.len() || ad != spec.action.dims.len() {
        return Err(format!(
            "dimensions {sd}/{ad} of a spec of {}/{}",
            spec.state.len(),
            spec.action.dims.len()
        ));
    }
    if problem.actions().is_empty() {
        return Err("no action".into());
    }
    for a in problem.actions() {
        if a.len() != ad || !finite(a) {
            return Err(format!("action {a:?}"));
        }
    }
    let units = problem.units();
    for u in units.state.iter().chain(&units.action) {
        if !(u.scale.is_finite() && u.scale > 0.0 && u.offset.is_finite()) {
            return Err(format!("units {u:?}"));
        }
    }
    let bounds = problem.support_bounds();
    if bounds.len() != sd
        || !bounds
            .iter()
            .all(|&(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi)
    {
        return Err(format!("support box {bounds:?}"));
    }
    if !problem.reward().peak().is_finite() {
        return Err("reward peak".into());
    }
    if problem.learn().policy_iteration.gamma.partial_cmp(&1.0) != Some(std::cmp::Ordering::Less) {
        return Err(format!("γ = {}", problem.learn().policy_iteration.gamma));
    }
    spec.check()
        .map(|_| ())
        .map_err(|e| format!("the kept spec fails its check again: {e}"))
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
            if let Ok(a) = agent.act_in_model_units(&state) {
                prop_assert!(finite(&a), "{a:?}");
            }
            if let Ok(a) = agent.act_in_model_units(&[-0.5, 0.0]) {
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
            targets: vec![TargetType::Learned(ModelKind::Fleet), TargetType::Learned(ModelKind::Single)],
            runs: 1,
            first_seed: 0,
        };
        let v = apply(serde_json::to_value(exp).unwrap(), &e);
        if let Ok(exp) = serde_json::from_value::<Experiment>(v)
            && let Ok(valid) = exp.check()
        {
            // A checked experiment has runs to do, each with a problem that passes its check.
            let checked = valid.experiment();
            prop_assert!(checked.runs >= 1 && !checked.targets.is_empty() && !checked.cases.is_empty());
            let specs = valid.run_specs();
            prop_assert_eq!(specs.len(), checked.runs * checked.targets.len() * checked.cases.len());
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
            // One answer: an error naming line 1, or a next state of finite numbers.
            let text = String::from_utf8(out).unwrap();
            prop_assert_eq!(text.lines().count(), 1, "{}", text);
            let answer: serde_json::Value = serde_json::from_str(text.trim_end()).unwrap();
            match answer.get("error") {
                Some(e) => prop_assert!(e.as_str().unwrap().starts_with("line 1: "), "{}", e),
                None => prop_assert!(answer["next_state"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .all(|v| v.as_f64().is_some_and(f64::is_finite)), "{}", text),
            }
        }
    }
}

/// The shipped mountain-car CSV's first rows (a small fleet: the learning stays fast).
fn small_csv() -> &'static str {
    static CSV: OnceLock<String> = OnceLock::new();
    CSV.get_or_init(|| {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/data/mountain-car-fleet.csv"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let mut keep = vec![lines[0]];
        keep.extend(lines.iter().filter(|l| l.starts_with("target,")).take(6));
        keep.extend(lines.iter().filter(|l| l.starts_with("source-a,")).take(8));
        keep.join("\n") + "\n"
    })
}

/// A change of a CSV text: a field replaced, a row dropped or repeated, a byte inserted.
#[derive(Debug, Clone)]
enum CsvEdit {
    Field(usize, usize, String),
    DropRow(usize),
    RepeatRow(usize),
    Byte(usize, u8),
}

fn csv_edits() -> impl Strategy<Value = Vec<CsvEdit>> {
    let text = prop::sample::select(vec![
        "", "nan", "inf", "-1e308", "1e400", "0x10", " 1 ", "\"", "target", "source-a", "a,b", "é",
    ])
    .prop_map(str::to_string);
    let edit = prop_oneof![
        3 => (any::<usize>(), any::<usize>(), text).prop_map(|(r, c, t)| CsvEdit::Field(r, c, t)),
        1 => any::<usize>().prop_map(CsvEdit::DropRow),
        1 => any::<usize>().prop_map(CsvEdit::RepeatRow),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| CsvEdit::Byte(i, b)),
    ];
    prop::collection::vec(edit, 1..4)
}

fn apply_csv(text: &str, edits: &[CsvEdit]) -> Vec<u8> {
    let mut rows: Vec<Vec<String>> = text
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let mut bytes = None;
    for e in edits {
        let n = rows.len().max(1);
        match e {
            CsvEdit::Field(r, c, t) => {
                if let Some(row) = rows.get_mut(r % n) {
                    let k = c % row.len().max(1);
                    if let Some(f) = row.get_mut(k) {
                        *f = t.clone();
                    }
                }
            }
            CsvEdit::DropRow(r) if !rows.is_empty() => {
                rows.remove(r % n);
            }
            CsvEdit::RepeatRow(r) if !rows.is_empty() => {
                let row = rows[r % n].clone();
                rows.insert(r % n, row);
            }
            CsvEdit::Byte(i, b) => bytes = Some((*i, *b)),
            _ => {}
        }
    }
    let mut out: Vec<u8> = rows
        .iter()
        .map(|r| r.join(","))
        .collect::<Vec<_>>()
        .join("\n")
        .into_bytes();
    if let Some((i, b)) = bytes {
        let at = i % (out.len() + 1);
        out.insert(at, b);
    }
    out
}

fn mountain_car_spec() -> &'static Value {
    static SPEC: OnceLock<Value> = OnceLock::new();
    SPEC.get_or_init(|| {
        let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
        // Small enough to learn in milliseconds.
        spec.support.as_mut().unwrap().design = fwpi::gprl::SupportDesign::Grid {
            points_per_dim: vec![4, 4],
        };
        spec.learn.model.optimiser.max_iters = 20;
        spec.learn.policy_iteration.max_iterations = 2;
        serde_json::to_value(spec).unwrap()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn edited_problem_specs_are_checked_or_refused(e in edits()) {
        for name in BenchmarkName::ALL {
            let spec = ProblemSpec::builtin(name, Planner::Stable).unwrap();
            let v = apply(serde_json::to_value(spec).unwrap(), &e);
            if let Ok(spec) = serde_json::from_value::<ProblemSpec>(v)
                && let Ok(problem) = spec.check()
            {
                let kept = checked_spec_invariants(&problem);
                prop_assert!(kept.is_ok(), "{name} with {e:?}: {}", kept.unwrap_err());
            }
        }
    }

    #[test]
    fn edited_fleet_csv_files_learn_or_are_refused(e in csv_edits(), spec_edits in edits()) {
        let csv = apply_csv(small_csv(), &e);
        let spec = apply(mountain_car_spec().clone(), &spec_edits[..spec_edits.len().min(1)]);
        let Ok(problem) = serde_json::from_value::<ProblemSpec>(spec).map_err(|_| ()).and_then(|s| s.check().map_err(|_| ())) else {
            return Ok(());
        };
        if let Ok(data) = FleetTransitions::from_reader(csv.as_slice(), "edited.csv", &problem)
            && let Ok(agent) = learn_from_data(&problem, &data, "target", ModelKind::Fleet, 0)
            && let Ok(a) = agent.act(&[-0.5, 0.0])
        {
            prop_assert!(finite(&a), "{a:?}");
        }
    }
}
