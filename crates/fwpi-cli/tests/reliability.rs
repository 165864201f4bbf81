//! The `fwpi` command line on input of absurd sizes, closed pipes, outputs that are not regular
//! files, concurrent writers and bytes that are not text: clean errors (exit 1, one message),
//! quiet ends, and files that are whole or untouched.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn fwpi() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fwpi"))
}

fn repo_file(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fwpi-reliab-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs a command that must fail cleanly (exit 1, no panic); returns its standard error.
fn run_err(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{cmd:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

fn write_spec(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let out = fwpi().args(["spec", "mountain-car"]).output().unwrap();
    let mut spec: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    edit(&mut spec);
    let path = dir.join("spec.json");
    std::fs::write(&path, spec.to_string()).unwrap();
    path
}

fn learn(spec: &Path, out: &Path) -> Command {
    let mut cmd = fwpi();
    cmd.arg("learn")
        .arg("--data")
        .arg(repo_file("examples/data/mountain-car-fleet.csv"))
        .arg("--spec")
        .arg(spec)
        .args(["--target", "target", "--out"])
        .arg(out);
    cmd
}

#[test]
fn sizes_that_cannot_be_allocated_are_refused_with_their_bytes() {
    for samples in ["1000000000000,1,1", "18446744073709551615,1,1"] {
        let err = run_err(fwpi().args(["simulate", "mountain-car", "--samples", samples]));
        assert!(
            err.contains("bytes") && err.contains("transitions"),
            "{err}"
        );
    }
    let dir = scratch("sizes");
    let agent = dir.join("agent.json");
    // A 1000 × 1000 support grid.
    let spec = write_spec(&dir, |s| {
        s["support"]["design"] =
            serde_json::json!({"kind": "grid", "points_per_dim": [1000, 1000]});
    });
    let err = run_err(&mut learn(&spec, &agent));
    assert!(
        err.contains("1000000 support states") && err.contains("bytes"),
        "{err}"
    );
    // 500,000 grid actions.
    let spec = write_spec(&dir, |s| {
        let grid: Vec<Vec<f64>> = (0..500_000)
            .map(|k| vec![-1.0 + 2.0 * k as f64 / 499_999.0])
            .collect();
        s["action"]["grid"] = serde_json::json!(grid);
    });
    let err = run_err(&mut learn(&spec, &agent));
    assert!(
        err.contains("500000 actions") && err.contains("bytes"),
        "{err}"
    );
    assert!(!agent.exists());
    // A data file that never ends.
    let spec = write_spec(&dir, |_| {});
    let err = run_err(
        fwpi()
            .args(["fit", "--data", "/dev/zero", "--target", "target", "--spec"])
            .arg(&spec),
    );
    assert!(
        err.contains("/dev/zero") && err.contains("longer than"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A pipe whose reader is gone before the command starts.
fn closed_pipe() -> std::io::PipeWriter {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    writer
}

#[test]
fn a_closed_pipe_ends_every_command_quietly() {
    let dir = scratch("pipes");
    let spec = write_spec(&dir, |_| {});
    let data = repo_file("examples/data/mountain-car-fleet.csv");
    let commands: Vec<Vec<String>> = vec![
        vec!["spec".into(), "mountain-car".into()],
        vec!["simulate".into(), "cart-pole".into()],
        vec![
            "fit".into(),
            "--data".into(),
            data.display().to_string(),
            "--spec".into(),
            spec.display().to_string(),
            "--target".into(),
            "target".into(),
        ],
    ];
    for args in &commands {
        let out = fwpi()
            .args(args)
            .stdout(closed_pipe())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert!(out.status.success(), "{args:?}: {stderr}");
        assert!(stderr.is_empty(), "{args:?}: {stderr}");
    }
    // `fwpi learn … 2>&1 | head -1`: its progress lines go nowhere, the agent is written.
    let agent = dir.join("agent.json");
    let out = learn(&spec, &agent)
        .stdout(closed_pipe())
        .stderr(closed_pipe())
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = std::fs::read_to_string(&agent).unwrap();
    serde_json::from_str::<serde_json::Value>(&text).unwrap();
    // `fwpi act` answering into a closed pipe.
    let mut act = fwpi()
        .arg("act")
        .arg("--agent")
        .arg(&agent)
        .stdin(Stdio::piped())
        .stdout(closed_pipe())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    act.stdin
        .take()
        .unwrap()
        .write_all(b"{\"state\": [-0.5, 0.0]}\n")
        .unwrap();
    let out = act.wait_with_output().unwrap();
    assert!(out.status.success());
    assert!(out.stderr.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn outputs_that_are_not_regular_files_are_refused_before_the_work() {
    let dir = scratch("outs");
    let spec = write_spec(&dir, |_| {});
    let err = run_err(fwpi().args(["simulate", "mountain-car", "--out", "/dev/null"]));
    assert!(err.contains("not a regular file"), "{err}");
    assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
    let fifo = dir.join("fifo");
    if Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let err = run_err(&mut learn(&spec, &fifo));
        assert!(err.contains("not a regular file"), "{err}");
        assert!(!std::fs::metadata(&fifo).unwrap().is_file());
    }
    // A missing directory fails at once, naming the directory (not a temporary file).
    let started = std::time::Instant::now();
    let err = run_err(&mut learn(&spec, &dir.join("no/such/dir/agent.json")));
    assert!(
        err.contains("does not exist") && !err.contains(".tmp"),
        "{err}"
    );
    assert!(
        started.elapsed().as_secs() < 5,
        "the check came after the work"
    );
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(left.len(), 2, "only the spec and the FIFO: {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Stress: writers of different outputs to one `--out` in parallel; every file read back is one
/// writer's whole CSV, and no temporary file is left.
#[test]
fn parallel_writers_of_one_out_never_mix() {
    let dir = scratch("race");
    let out = dir.join("out.csv");
    let counts = ["10,1,1", "39,1,1", "40,1,1", "7,2,2", "25,1,1", "3,3,3"];
    for _round in 0..4 {
        let children: Vec<_> = counts
            .iter()
            .map(|c| {
                fwpi()
                    .args(["simulate", "mountain-car", "--samples", c, "--out"])
                    .arg(&out)
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for child in children {
            let result = child.wait_with_output().unwrap();
            assert!(
                result.status.success(),
                "{}",
                String::from_utf8_lossy(&result.stderr)
            );
        }
        let text = std::fs::read_to_string(&out).unwrap();
        let rows = text.lines().count() - 1;
        let whole = counts.iter().any(|c| {
            let n: usize = c.split(',').map(|x| x.parse::<usize>().unwrap()).sum();
            n == rows
        });
        assert!(whole, "{rows} rows: a mix of outputs");
        assert!(text.starts_with("member,") && text.ends_with('\n'));
    }
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["out.csv"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn messages_name_each_cause_once_and_blame_the_flag() {
    let dir = scratch("messages");
    let spec = write_spec(&dir, |_| {});
    let err = run_err(
        fwpi()
            .args(["fit", "--target", "target", "--data"])
            .arg(dir.join("missing.csv"))
            .arg("--spec")
            .arg(&spec),
    );
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    let out = fwpi()
        .args([
            "fit", "--noise", "nan", "--target", "target", "--data", "x.csv",
        ])
        .arg("--spec")
        .arg(&spec)
        .output()
        .unwrap();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(!out.status.success());
    assert!(
        err.contains("--noise") && !err.contains("spec.json"),
        "{err}"
    );
    // A huge value: its line and column, in exponent form.
    let data = dir.join("huge.csv");
    let mut csv = std::fs::read_to_string(repo_file("examples/data/mountain-car-fleet.csv"))
        .unwrap()
        .lines()
        .take(5)
        .map(str::to_string)
        .collect::<Vec<_>>();
    let mut fields: Vec<String> = csv[3].split(',').map(str::to_string).collect();
    fields[2] = "1e308".into();
    csv[3] = fields.join(",");
    std::fs::write(&data, csv.join("\n") + "\n").unwrap();
    let err = run_err(
        fwpi()
            .args(["fit", "--target", "target", "--data"])
            .arg(&data)
            .arg("--spec")
            .arg(&spec),
    );
    assert!(
        err.contains("line 4") && err.contains("velocity") && err.contains("1e308"),
        "{err}"
    );
    assert!(err.len() < 400, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn act_answers_a_line_that_is_not_utf8_and_goes_on() {
    let dir = scratch("act-bytes");
    let spec = write_spec(&dir, |_| {});
    let agent = dir.join("agent.json");
    assert!(learn(&spec, &agent).output().unwrap().status.success());
    let mut act = fwpi()
        .arg("act")
        .arg("--agent")
        .arg(&agent)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    act.stdin
        .take()
        .unwrap()
        .write_all(b"{\"state\": [-0.5, 0.0]}\n{\"state\": [\xff\xfe]}\n{\"state\": [-0.5, 0.0]}\n")
        .unwrap();
    let out = act.wait_with_output().unwrap();
    assert!(out.status.success());
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    let error = lines[1]["error"].as_str().unwrap();
    assert!(
        error.starts_with("line 2") && error.contains("UTF-8"),
        "{error}"
    );
    assert_eq!(lines[0], lines[2]);
    let _ = std::fs::remove_dir_all(&dir);
}
