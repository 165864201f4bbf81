//! The command line's entry points under arbitrary input: `fwpi act` answers every line of
//! arbitrary bytes with one JSON line (an action or an error) and goes on; `fwpi simulate`
//! with arbitrary sample counts writes its CSV or fails cleanly. Never a panic or an abort (a
//! bounded number of cases, each a process: the fuzzers go further).

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use proptest::prelude::*;

fn fwpi() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fwpi"))
}

/// An agent learned once from the shipped CSV.
fn agent() -> &'static PathBuf {
    static AGENT: OnceLock<PathBuf> = OnceLock::new();
    AGENT.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("fwpi-cli-no-panic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let spec = dir.join("spec.json");
        let out = fwpi().args(["spec", "mountain-car"]).output().unwrap();
        std::fs::write(&spec, out.stdout).unwrap();
        let agent = dir.join("agent.json");
        let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../examples/data/mountain-car-fleet.csv");
        let status = fwpi()
            .arg("learn")
            .arg("--data")
            .arg(data)
            .arg("--spec")
            .arg(&spec)
            .args(["--target", "target", "--out"])
            .arg(&agent)
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
        agent
    })
}

/// A request line: a valid one, JSON with nasty numbers, or arbitrary bytes (no newline).
fn line() -> impl Strategy<Value = Vec<u8>> {
    let number = prop_oneof![
        Just("1e308".to_string()),
        Just("-0.5".to_string()),
        Just("NaN".to_string()),
        Just("0".to_string()),
        (-2.0f64..2.0).prop_map(|v| v.to_string()),
    ];
    prop_oneof![
        3 => prop::collection::vec(number, 0..4)
            .prop_map(|v| format!("{{\"state\": [{}]}}", v.join(", ")).into_bytes()),
        2 => prop::collection::vec(any::<u8>().prop_filter("a line", |b| *b != b'\n'), 1..40),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn act_answers_every_line_of_arbitrary_bytes(lines in prop::collection::vec(line(), 1..8)) {
        let mut child = fwpi()
            .arg("act")
            .arg("--agent")
            .arg(agent())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut input = Vec::new();
        for l in &lines {
            input.extend_from_slice(l);
            input.push(b'\n');
        }
        child.stdin.take().unwrap().write_all(&input).unwrap();
        let out = child.wait_with_output().unwrap();
        prop_assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let answered = lines
            .iter()
            .filter(|l| !l.iter().all(u8::is_ascii_whitespace))
            .count();
        let text = String::from_utf8(out.stdout).unwrap();
        prop_assert_eq!(text.lines().count(), answered);
        for l in text.lines() {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let ok = v["action"].as_array().is_some_and(|a| a.iter().all(|x| x.is_f64()))
                || v["error"].is_string();
            prop_assert!(ok, "{}", l);
        }
    }

    #[test]
    fn simulate_writes_or_refuses_any_sample_counts(
        counts in prop::collection::vec(prop_oneof![0usize..5, Just(usize::MAX), Just(1usize << 40)], 0..5),
    ) {
        let list: Vec<String> = counts.iter().map(usize::to_string).collect();
        let mut cmd = fwpi();
        cmd.args(["simulate", "mountain-car"]);
        if !list.is_empty() {
            cmd.args(["--samples", &list.join(",")]);
        }
        let out = cmd.output().unwrap();
        let code = out.status.code();
        prop_assert!(code == Some(0) || code == Some(1), "{:?}: {}", code, String::from_utf8_lossy(&out.stderr));
        if code == Some(0) {
            prop_assert!(String::from_utf8(out.stdout).unwrap().starts_with("member,"));
        }
    }
}
