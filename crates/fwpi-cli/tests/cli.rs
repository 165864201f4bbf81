//! The `fwpi` command line end to end: on the shipped CSV, on bad input, and against the
//! library.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use fwpi::envs::{Env, MountainCar};
use fwpi::{BenchmarkName, Planner, ProblemSpec};

/// A change to a spec's JSON.
type Edit = fn(&mut serde_json::Value);

fn fwpi() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fwpi"))
}

fn repo_file(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// A fresh directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fwpi-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs a command that must fail; returns its standard error.
fn run_err(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(!out.status.success(), "{cmd:?} succeeded");
    assert_eq!(out.status.code(), Some(1), "{cmd:?}: an error, not a panic");
    String::from_utf8(out.stderr).unwrap()
}

fn write_spec(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join("spec.json");
    std::fs::write(&path, run_ok(fwpi().args(["spec", name]))).unwrap();
    path
}

/// `fwpi act` on `agent`, its standard input and output piped.
fn spawn_act(agent: &Path) -> std::process::Child {
    fwpi()
        .arg("act")
        .arg("--agent")
        .arg(agent)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The shipped CSV is what the documented command writes.
#[test]
fn the_shipped_csv_is_what_simulate_writes() {
    let written = run_ok(fwpi().args(["simulate", "mountain-car", "--seed", "0"]));
    let shipped =
        std::fs::read_to_string(repo_file("examples/data/mountain-car-fleet.csv")).unwrap();
    assert_eq!(written, shipped);
}

/// spec → fit → learn → act on the shipped CSV; the agent, driven over `fwpi act` with
/// gymnasium-unit states, reaches the goal of the true mountain car.
#[test]
fn spec_fit_learn_act_on_the_shipped_csv_reaches_the_goal() {
    let dir = scratch("e2e");
    let spec = write_spec(&dir, "mountain-car");
    let data = repo_file("examples/data/mountain-car-fleet.csv");
    let model = dir.join("model.json");
    let printed = run_ok(
        fwpi()
            .args(["fit", "--noise", "learn", "--target", "target", "--out"])
            .arg(&model)
            .arg("--data")
            .arg(&data)
            .arg("--spec")
            .arg(&spec),
    );
    assert!(
        printed.contains("Δposition") && printed.contains("Δvelocity"),
        "{printed}"
    );
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    for d in fit["dims"].as_array().unwrap() {
        let corr = d["correlation"].as_array().unwrap();
        assert_eq!(corr.len(), 3);
        // The paper's finding: the target trusts source A (power 1e-3) more than source B (1e-4).
        let (a, b) = (corr[1].as_f64().unwrap(), corr[2].as_f64().unwrap());
        assert!(a > 0.9 && a > b.abs(), "corr row {corr:?}");
        assert!(d["noise_learned"].as_bool().unwrap());
        assert!(d["noise_variance"].as_f64().unwrap() > 0.0);
    }
    let agent = dir.join("agent.json");
    run_ok(
        fwpi()
            .args(["learn", "--target", "target", "--seed", "0", "--out"])
            .arg(&agent)
            .arg("--data")
            .arg(&data)
            .arg("--spec")
            .arg(&spec),
    );

    let mut act = spawn_act(&agent);
    let mut input = act.stdin.take().unwrap();
    let mut output = BufReader::new(act.stdout.take().unwrap());
    let env = MountainCar::new(MountainCar::TARGET_POWER).unwrap();
    for start in [-0.6, -0.5, -0.4] {
        // The env's state is (x, v/0.07); the agent's data units are gymnasium's (x, v).
        let mut state = vec![start, 0.0];
        let mut steps = 0;
        while !env.is_terminal(&state) && steps < 200 {
            let observation = [state[0], state[1] * MountainCar::MAX_SPEED];
            writeln!(input, "{}", serde_json::json!({ "state": observation })).unwrap();
            let mut line = String::new();
            output.read_line(&mut line).unwrap();
            let answer: serde_json::Value = serde_json::from_str(&line).unwrap();
            let force = answer["action"][0]
                .as_f64()
                .unwrap_or_else(|| panic!("{line}"));
            state = env.step(&state, &[force]).unwrap();
            steps += 1;
        }
        assert!(
            env.is_terminal(&state),
            "from x = {start}: not at the goal after {steps} steps"
        );
    }
    drop(input);
    assert!(act.wait().unwrap().success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every built-in spec prints as JSON that reads back as the library's spec and checks.
#[test]
fn printed_specs_read_back_and_check() {
    for name in BenchmarkName::ALL {
        for &planner in Planner::ALL {
            let text = run_ok(fwpi().args(["spec", name.name(), "--planner", planner.name()]));
            let spec: ProblemSpec = serde_json::from_str(&text).unwrap();
            assert_eq!(spec, ProblemSpec::builtin(name, planner).unwrap());
            spec.check().unwrap();
        }
    }
}

/// Bad input: a clear error naming the file, line and column, exit 1, and nothing written.
#[test]
fn bad_input_is_refused_with_its_place_and_nothing_is_written() {
    let dir = scratch("bad");
    let spec = write_spec(&dir, "mountain-car");
    let good = std::fs::read_to_string(repo_file("examples/data/mountain-car-fleet.csv")).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    let with_line = |k: usize, new: &str| {
        let mut l = lines.clone();
        l[k] = new;
        l.join("\n") + "\n"
    };
    let target_rows: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| l.starts_with("target,"))
        .collect();
    let sources: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| l.starts_with("source-"))
        .collect();
    let cases: Vec<(&str, String, &str, Vec<&str>)> = vec![
        (
            "missing column",
            good.replace("next_velocity", "next_speed"),
            "target",
            vec!["line 1", "\"next_velocity\""],
        ),
        (
            "not a number",
            with_line(5, "target,0.1,abc,0.5,0.1,0.0"),
            "target",
            vec!["line 6", "column \"velocity\"", "\"abc\" is not a number"],
        ),
        (
            "not finite",
            with_line(7, "target,0.1,0.0,NaN,0.1,0.0"),
            "target",
            vec!["line 8", "column \"force\"", "not a finite number"],
        ),
        (
            "short row",
            with_line(3, "target,0.1,0.0"),
            "target",
            vec!["line 4", "fields"],
        ),
        (
            "unknown target",
            good.clone(),
            "car-9",
            vec!["no member \"car-9\"", "target, source-a, source-b"],
        ),
        (
            "one target sample",
            format!("{}\n{}\n{}\n", lines[0], target_rows[0], sources.join("\n")),
            "target",
            vec!["1 transition(s)", "at least 2"],
        ),
        (
            "empty member",
            with_line(2, ",0.1,0.0,0.5,0.1,0.0"),
            "target",
            vec!["line 3", "member name is empty"],
        ),
    ];
    for (what, csv, target, expected) in cases {
        let data = dir.join("data.csv");
        std::fs::write(&data, &csv).unwrap();
        let agent = dir.join("agent.json");
        for cmd in ["learn", "fit"] {
            let mut c = fwpi();
            c.arg(cmd)
                .arg("--data")
                .arg(&data)
                .arg("--spec")
                .arg(&spec)
                .args(["--target", target, "--out"])
                .arg(&agent);
            let err = run_err(&mut c);
            assert!(err.contains(&data.display().to_string()), "{what}: {err}");
            for e in &expected {
                assert!(err.contains(e), "{what} ({cmd}): expected {e:?} in {err}");
            }
            assert!(!agent.exists(), "{what}: {cmd} wrote its output");
        }
    }
    // Specs that do not validate.
    let base: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&spec).unwrap()).unwrap();
    let edits: Vec<(&str, Edit, &str)> = vec![
        (
            "gamma 1",
            |v| v["learn"]["policy_iteration"]["gamma"] = 1.0.into(),
            "discount",
        ),
        (
            "continuous actions (no grid) after a deeper look-ahead",
            |v| {
                v["action"]["grid"] = serde_json::json!([]);
                v["learn"]["lookahead"] = 2.into();
            },
            "action search",
        ),
        (
            "low ≥ high",
            |v| v["state"][1]["low"] = 0.1.into(),
            "low < high",
        ),
        (
            "unknown field",
            |v| v["state"][0]["scael"] = 2.0.into(),
            "unknown field `scael`",
        ),
        (
            "reward on a missing dim",
            |v| v["reward"][0]["dim"] = "speed".into(),
            "\"speed\"",
        ),
        (
            "grid outside the box",
            |v| v["action"]["grid"][0][0] = 2.0.into(),
            "outside",
        ),
        (
            "zero scale",
            |v| v["state"][0]["scale"] = 0.0.into(),
            "scale",
        ),
    ];
    let data = repo_file("examples/data/mountain-car-fleet.csv");
    for (what, edit, expected) in edits {
        let mut v = base.clone();
        edit(&mut v);
        let bad = dir.join("bad-spec.json");
        std::fs::write(&bad, v.to_string()).unwrap();
        let agent = dir.join("agent.json");
        let err = run_err(
            fwpi()
                .arg("learn")
                .arg("--data")
                .arg(&data)
                .arg("--spec")
                .arg(&bad)
                .args(["--target", "target", "--out"])
                .arg(&agent),
        );
        assert!(
            err.contains("bad-spec.json") && err.contains(expected),
            "{what}: {err}"
        );
        assert!(!agent.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// States outside the spec's box are used and counted in a warning.
#[test]
fn states_outside_the_box_draw_a_warning_with_the_count() {
    let dir = scratch("outside");
    let spec = write_spec(&dir, "mountain-car");
    let good = std::fs::read_to_string(repo_file("examples/data/mountain-car-fleet.csv")).unwrap();
    let data = dir.join("data.csv");
    std::fs::write(
        &data,
        format!("{good}source-b,0.7,0.0,0.5,0.6,0.0\nsource-b,-0.5,0.09,0.5,-0.45,0.07\n"),
    )
    .unwrap();
    let out = fwpi()
        .arg("fit")
        .arg("--data")
        .arg(&data)
        .arg("--spec")
        .arg(&spec)
        .args(["--target", "target"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("warning") && err.contains("2 of 222 transitions"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Malformed `act` lines get an error line and the agent keeps answering.
#[test]
fn act_answers_bad_lines_with_an_error_and_goes_on() {
    let dir = scratch("act");
    let spec = write_spec(&dir, "mountain-car");
    let agent = dir.join("agent.json");
    run_ok(
        fwpi()
            .arg("learn")
            .arg("--data")
            .arg(repo_file("examples/data/mountain-car-fleet.csv"))
            .arg("--spec")
            .arg(&spec)
            .args(["--target", "target", "--out"])
            .arg(&agent),
    );
    let mut act = spawn_act(&agent);
    act.stdin.take().unwrap().write_all(b"{\"state\": [-0.5, 0.0]}\nnot json\n{\"state\": [1.0]}\n{\"state\": [-0.5, 1e308]}\n{\"state\": [-0.5, 0.01]}\n").unwrap();
    let out = act.wait_with_output().unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5);
    for k in [0, 4] {
        assert!(lines[k]["action"][0].is_f64(), "{:?}", lines[k]);
    }
    assert!(lines[1]["error"].as_str().unwrap().starts_with("line 2"));
    assert!(
        lines[2]["error"]
            .as_str()
            .unwrap()
            .contains("expected 2 (position, velocity)")
    );
    assert!(lines[3]["error"].is_string(), "{:?}", lines[3]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Column order is free and extra columns are ignored: the same agent, to the bit.
#[test]
fn column_order_and_extra_columns_do_not_change_the_agent() {
    let dir = scratch("columns");
    let spec = write_spec(&dir, "mountain-car");
    let good = repo_file("examples/data/mountain-car-fleet.csv");
    let text = std::fs::read_to_string(&good).unwrap();
    // Columns reversed, and a comment column in front.
    let shuffled: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(k, l)| {
            let mut fields: Vec<&str> = l.split(',').collect();
            fields.reverse();
            let note = if k == 0 { "note" } else { "logged by hand" };
            format!("{note},{}", fields.join(","))
        })
        .collect();
    let other = dir.join("shuffled.csv");
    std::fs::write(&other, shuffled.join("\n") + "\n").unwrap();
    let mut agents = Vec::new();
    for data in [&good, &other] {
        let agent = dir.join("agent.json");
        run_ok(
            fwpi()
                .arg("learn")
                .arg("--data")
                .arg(data)
                .arg("--spec")
                .arg(&spec)
                .args(["--target", "target", "--out"])
                .arg(&agent),
        );
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&agent).unwrap()).unwrap();
        v["timings"] = serde_json::Value::Null;
        for r in v["diagnostics"]["records"].as_array_mut().unwrap() {
            r["seconds"] = serde_json::Value::Null;
        }
        agents.push(v);
    }
    assert_eq!(agents[0], agents[1]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--inducing M` fits sparse GPs (the spec's `learn.model.approximation`): `fit` says so in its
/// models, and `learn`'s agent keeps the inducing inputs, not the data.
#[test]
fn inducing_fits_sparse_models_in_fit_and_learn() {
    let dir = scratch("inducing");
    let spec = write_spec(&dir, "mountain-car");
    let data = repo_file("examples/data/mountain-car-fleet.csv");
    let model = dir.join("model.json");
    run_ok(
        fwpi()
            .args(["fit", "--target", "target", "--inducing", "15", "--out"])
            .arg(&model)
            .arg("--data")
            .arg(&data)
            .arg("--spec")
            .arg(&spec),
    );
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    for d in fit["dims"].as_array().unwrap() {
        let saved = &d["model"];
        assert_eq!(saved["kind"], "sparse", "{saved}");
        assert_eq!(d["correlation"].as_array().unwrap().len(), 3);
    }
    let agent = dir.join("agent.json");
    run_ok(
        fwpi()
            .args(["learn", "--target", "target", "--inducing", "15"])
            .args(["--sparse-method", "fitc", "--out"])
            .arg(&agent)
            .arg("--data")
            .arg(&data)
            .arg("--spec")
            .arg(&spec),
    );
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&agent).unwrap()).unwrap();
    assert!(
        saved["models"]
            .as_array()
            .unwrap()
            .iter()
            .all(|m| m["kind"] == "sparse"),
        "{}",
        saved["models"]
    );
    // --sparse-method alone is refused by the parser (it needs --inducing).
    let out = fwpi()
        .args([
            "fit",
            "--target",
            "target",
            "--sparse-method",
            "fitc",
            "--data",
        ])
        .arg(&data)
        .arg("--spec")
        .arg(&spec)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `learn --model` and `learn --target-type` (its former name) are one flag, as in `fit`.
#[test]
fn model_and_target_type_are_one_flag() {
    let dir = scratch("model-flag");
    let spec = write_spec(&dir, "mountain-car");
    let data = repo_file("examples/data/mountain-car-fleet.csv");
    let mut agents = Vec::new();
    for (flag, name) in [("--model", "a.json"), ("--target-type", "b.json")] {
        let out = dir.join(name);
        run_ok(
            fwpi()
                .args(["learn", "--target", "target", flag, "single", "--out"])
                .arg(&out)
                .arg("--data")
                .arg(&data)
                .arg("--spec")
                .arg(&spec),
        );
        let agent: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert_eq!(agent["target_type"], "single");
        agents.push(agent["policy"].clone());
    }
    assert_eq!(agents[0], agents[1]);
    for flag in ["--model", "--target-type"] {
        let printed = run_ok(
            fwpi()
                .args(["fit", "--target", "target", flag, "joint", "--data"])
                .arg(&data)
                .arg("--spec")
                .arg(&spec),
        );
        assert!(printed.starts_with("joint model"), "{printed}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The fits report the optimiser's progress on standard error (one line per interval without
/// a terminal; `FWPI_PROGRESS_SECONDS=0` prints every evaluation), and never on standard
/// output, whose report is unchanged.
#[test]
fn fits_print_the_optimisers_progress_on_standard_error() {
    let dir = scratch("progress");
    let spec = write_spec(&dir, "mountain-car");
    let data = repo_file("examples/data/mountain-car-fleet.csv");
    let fit = |seconds: &str| {
        let out = fwpi()
            .env("FWPI_PROGRESS_SECONDS", seconds)
            .args(["fit", "--target", "target", "--data"])
            .arg(&data)
            .arg("--spec")
            .arg(&spec)
            .output()
            .unwrap();
        assert!(out.status.success());
        (
            String::from_utf8(out.stdout).unwrap(),
            String::from_utf8(out.stderr).unwrap(),
        )
    };
    let (every_out, every) = fit("0");
    let (quiet_out, quiet) = fit("3600");
    assert_eq!(every_out, quiet_out);
    assert!(!quiet.contains("evaluation"), "{quiet}");
    for dim in ["fitting Δposition (1 of 2)", "fitting Δvelocity (2 of 2)"] {
        assert!(
            every.contains(&format!("{dim}: evaluation 1 of start 1/1, objective ")),
            "{every}"
        );
    }
    let lines = every
        .lines()
        .filter(|l| l.contains(": evaluation "))
        .count();
    assert!(lines > 20, "{lines} progress lines:\n{every}");
    // `learn` reports its fits the same way, naming each output as it starts.
    let agent = dir.join("agent.json");
    let out = fwpi()
        .env("FWPI_PROGRESS_SECONDS", "0")
        .args(["learn", "--target", "target", "--out"])
        .arg(&agent)
        .arg("--data")
        .arg(&data)
        .arg("--spec")
        .arg(&spec)
        .output()
        .unwrap();
    assert!(out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    for output in ["Δposition (1 of 2)", "Δvelocity (2 of 2)"] {
        assert!(
            err.contains(&format!("fitting {output}: evaluation 1 of start 1/1")),
            "{err}"
        );
    }
    assert!(
        err.find("fitting Δposition") < err.find("fitting Δvelocity"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--exact` keeps every fit exact and cannot be combined with `--inducing`.
#[test]
fn exact_and_inducing_exclude_each_other() {
    let dir = scratch("exact-flag");
    let spec = write_spec(&dir, "mountain-car");
    let data = repo_file("examples/data/mountain-car-fleet.csv");
    let out = fwpi()
        .args(["fit", "--target", "target", "--exact", "--inducing", "5"])
        .arg("--data")
        .arg(&data)
        .arg("--spec")
        .arg(&spec)
        .output()
        .unwrap();
    // A usage error (clap's status 2), before any work.
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("cannot be used with"), "{err}");
    let model = dir.join("model.json");
    run_ok(
        fwpi()
            .args(["fit", "--target", "target", "--exact", "--out"])
            .arg(&model)
            .arg("--data")
            .arg(&data)
            .arg("--spec")
            .arg(&spec),
    );
    let fit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(fit["dims"][0]["model"]["kind"], "fleet");
    let _ = std::fs::remove_dir_all(&dir);
}
