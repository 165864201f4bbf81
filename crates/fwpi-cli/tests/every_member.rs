//! `fwpi learn --target all`: one agent file per member, each the agent `--target MEMBER`
//! learns (timings aside), and the outputs checked before the work.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fwpi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fwpi"))
        .args(args)
        .output()
        .unwrap()
}

/// `fwpi learn --data DATA --spec SPEC --target TARGET EXTRA… --out OUT`.
fn learn(data: &str, spec: &str, target: &str, extra: &[&str], out: &str) -> Output {
    let mut args = vec!["learn", "--data", data, "--spec", spec, "--target", target];
    args.extend_from_slice(extra);
    args.extend(["--out", out]);
    fwpi(&args)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fwpi-every-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small fleet's CSV (members `target`, `source-a`, `source-b`) and the mountain-car spec.
fn inputs(dir: &Path) -> (String, String) {
    let data = dir.join("fleet.csv");
    let spec = dir.join("spec.json");
    let path = |p: &Path| p.to_str().unwrap().to_string();
    let out = fwpi(&[
        "simulate",
        "mountain-car",
        "--samples",
        "12,12,12",
        "--out",
        &path(&data),
    ]);
    assert!(out.status.success());
    let out = fwpi(&["spec", "mountain-car"]);
    std::fs::write(&spec, out.stdout).unwrap();
    (path(&data), path(&spec))
}

/// An agent file's JSON.
fn agent_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn every_member_gets_the_agent_of_its_own_run() {
    let dir = scratch("agents");
    let (data, spec) = inputs(&dir);
    let agents = dir.join("agents");
    let out = learn(&data, &spec, "all", &[], agents.to_str().unwrap());
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("[3/3]"), "progress per member: {stderr}");
    let mut files: Vec<String> = std::fs::read_dir(&agents)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    assert_eq!(files, ["source-a.json", "source-b.json", "target.json"]);
    for member in ["target", "source-b"] {
        let one = dir.join(format!("{member}-alone.json"));
        let out = learn(&data, &spec, member, &[], one.to_str().unwrap());
        assert!(out.status.success());
        // Byte for byte: an agent file holds no timings.
        assert_eq!(
            std::fs::read(agents.join(format!("{member}.json"))).unwrap(),
            std::fs::read(&one).unwrap(),
            "{member}"
        );
    }
}

#[test]
fn an_out_that_is_a_file_or_member_names_that_are_not_file_names_are_refused() {
    let dir = scratch("refused");
    let (data, spec) = inputs(&dir);
    let file = dir.join("agent.json");
    std::fs::write(&file, "{}").unwrap();
    let out = learn(&data, &spec, "all", &[], file.to_str().unwrap());
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--out is a directory"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "{}");

    let text = std::fs::read_to_string(&data).unwrap();
    let renamed = dir.join("renamed.csv");
    std::fs::write(&renamed, text.replace("source-a,", "../escape,")).unwrap();
    let agents = dir.join("agents");
    let out = learn(
        renamed.to_str().unwrap(),
        &spec,
        "all",
        &[],
        agents.to_str().unwrap(),
    );
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("\"../escape\" cannot name an agent file"),
        "{stderr}"
    );
    assert!(
        !agents.exists(),
        "nothing is made before the names are checked"
    );
}

#[test]
fn nearest_sources_give_each_member_a_two_member_model() {
    let dir = scratch("nearest");
    let (data, spec) = inputs(&dir);
    let agents = dir.join("agents");
    let out = learn(
        &data,
        &spec,
        "all",
        &["--sources", "nearest-1"],
        agents.to_str().unwrap(),
    );
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("sources: nearest-1"), "{stderr}");
    for member in ["target", "source-a", "source-b"] {
        let agent = agent_json(&agents.join(format!("{member}.json")));
        for model in agent["models"].as_array().unwrap() {
            assert_eq!(model["members"].as_array().unwrap().len(), 2, "{member}");
        }
    }
    // --sources is for --target all only.
    let one = dir.join("one.json");
    let out = learn(
        &data,
        &spec,
        "target",
        &["--sources", "nearest-1"],
        one.to_str().unwrap(),
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8(out.stderr)
            .unwrap()
            .contains("--target all")
    );
}
