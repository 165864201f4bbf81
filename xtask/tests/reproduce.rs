//! `cargo xtask reproduce` on a tiny study: results independent of --jobs, resume after an
//! interruption, shards that add up to the unsharded study.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use fwpi::study::RunRecord;
use fwpi::{Benchmark, Case, Experiment, TargetType};

fn tiny_study() -> Vec<Experiment> {
    let cases = |b: Benchmark| {
        vec![Case {
            benchmark: b.smoke_test(),
            level: None,
        }]
    };
    vec![
        Experiment {
            name: "mountain-car".into(),
            description: "tiny".into(),
            cases: cases(Benchmark::mountain_car()),
            targets: vec![TargetType::Single, TargetType::Fleet],
            runs: 3,
            first_seed: 0,
        },
        Experiment {
            name: "cart-pole".into(),
            description: "tiny".into(),
            cases: cases(Benchmark::cart_pole()),
            targets: vec![TargetType::Joint, TargetType::Icm],
            runs: 2,
            first_seed: 0,
        },
    ]
}

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("fwpi-repro-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Dir(p)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn config(dir: &Path) -> PathBuf {
    let path = dir.join("study.config.json");
    std::fs::write(&path, serde_json::to_string(&tiny_study()).unwrap()).unwrap();
    path
}

fn reproduce(config: &Path, out: &Path, extra: &[&str]) {
    let status = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["reproduce", "--quiet", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .args(extra)
        .status()
        .unwrap();
    assert!(status.success());
}

/// Every record of an output directory, keyed by run, timings zeroed.
fn records(out: &Path) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    for exp in ["mountain-car", "cart-pole"] {
        let Ok(entries) = std::fs::read_dir(out.join(exp)) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_str().unwrap().to_string();
            if !(name.starts_with("runs") && name.ends_with(".jsonl")) {
                continue;
            }
            for line in std::fs::read_to_string(&path).unwrap().lines() {
                let mut r: RunRecord = serde_json::from_str(line).unwrap();
                r.seconds = 0.0;
                r.fit_seconds = 0.0;
                r.policy_iteration_seconds = 0.0;
                let key = format!("{}|{}|{}", r.experiment, r.target, r.seed);
                assert!(
                    map.insert(key.clone(), serde_json::to_string(&r).unwrap())
                        .is_none(),
                    "{key} twice"
                );
            }
        }
    }
    map
}

#[test]
fn records_do_not_depend_on_the_number_of_jobs() {
    let dir = Dir::new("jobs");
    let cfg = config(&dir.0);
    let (one, two) = (dir.0.join("one"), dir.0.join("two"));
    reproduce(&cfg, &one, &["--jobs", "1"]);
    reproduce(&cfg, &two, &["--jobs", "2"]);
    let (a, b) = (records(&one), records(&two));
    assert_eq!(a.len(), 3 * 2 + 2 * 2);
    assert_eq!(a, b);
}

#[test]
fn an_interrupted_study_resumes_without_redoing_runs() {
    let dir = Dir::new("resume");
    let cfg = config(&dir.0);
    let full = dir.0.join("full");
    reproduce(&cfg, &full, &[]);
    let want = records(&full);

    let part = dir.0.join("part");
    reproduce(&cfg, &part, &["--runs", "1"]);
    assert_eq!(records(&part).len(), 2 + 2);
    // An interruption mid-write leaves half a line: it is ignored and that run redone.
    let file = part.join("mountain-car").join("runs.jsonl");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let last = lines.pop().unwrap();
    let cut = format!("{}\n{}", lines.join("\n"), &last[..last.len() / 2]);
    std::fs::write(&file, cut).unwrap();
    reproduce(&cfg, &part, &[]);
    let text = std::fs::read_to_string(&file).unwrap();
    let clean = text
        .lines()
        .filter(|l| serde_json::from_str::<RunRecord>(l).is_ok())
        .collect::<Vec<_>>()
        .join("\n")
        + "\n";
    std::fs::write(&file, clean).unwrap();
    assert_eq!(records(&part), want);
    // Everything is recorded: a third invocation performs no run.
    let before = std::fs::read_to_string(&file).unwrap();
    reproduce(&cfg, &part, &[]);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), before);
}

#[test]
fn shards_add_up_to_the_unsharded_study() {
    let dir = Dir::new("shards");
    let cfg = config(&dir.0);
    let whole = dir.0.join("whole");
    reproduce(&cfg, &whole, &[]);
    let sharded = dir.0.join("sharded");
    for shard in ["0/3", "1/3", "2/3"] {
        reproduce(&cfg, &sharded, &["--shard", shard]);
    }
    assert!(
        sharded
            .join("mountain-car")
            .join("runs.shard-1-of-3.jsonl")
            .exists()
    );
    assert_eq!(records(&sharded), records(&whole));
    // Every shard keeps its own invocation list (shards finishing together would otherwise
    // rewrite one study.json over each other); none writes the unsharded files.
    for i in 0..3 {
        let study =
            std::fs::read_to_string(sharded.join(format!("study.shard-{i}-of-3.json"))).unwrap();
        assert!(study.contains(&format!("\"{i}/3\"")), "{study}");
    }
    assert!(!sharded.join("study.json").exists());
    assert!(!sharded.join("mountain-car").join("runs.jsonl").exists());
}

#[test]
fn bad_shards_are_refused_before_anything_runs() {
    let dir = Dir::new("bad-shards");
    let cfg = config(&dir.0);
    for bad in ["3/2", "0/0", "a/b", "1"] {
        let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(["reproduce", "--quiet", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(dir.0.join("out"))
            .args(["--shard", bad])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "--shard {bad} accepted");
        assert!(
            stderr.starts_with("error: --shard") && !stderr.contains("panicked"),
            "--shard {bad}: {stderr}"
        );
    }
    assert!(!dir.0.join("out").exists());
}

#[test]
fn without_a_terminal_progress_is_plain_lines() {
    let dir = Dir::new("lines");
    let cfg = config(&dir.0);
    let out_dir = dir.0.join("out");
    // Standard error is a pipe here, as in a batch job.
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "reproduce",
            "--progress-interval",
            "0.05",
            "--shard",
            "1/2",
            "--config",
        ])
        .arg(&cfg)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().collect();
    // First of all: what runs and where the records go.
    let runs_file = out_dir.join("<experiment>").join("runs.shard-1-of-2.jsonl");
    assert!(
        lines[0].starts_with("reproduce: 5 runs to do (shard 1/2 of a study of 10 runs")
            && lines[0].contains(&format!("records go to {}", runs_file.display())),
        "{stderr}"
    );
    let progress: Vec<&&str> = lines
        .iter()
        .filter(|l| l.starts_with("progress: "))
        .collect();
    assert!(!progress.is_empty(), "{stderr}");
    assert!(
        progress
            .last()
            .unwrap()
            .starts_with("progress: 5/5 runs done (100%), 0 left, 0 failed, "),
        "{stderr}"
    );
    // No bar drawing (carriage returns, escape sequences) in a log.
    assert!(
        !stderr.contains('\r') && !stderr.contains('\u{1b}'),
        "{stderr:?}"
    );
}
