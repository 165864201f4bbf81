//! `cargo xtask reproduce` on a tiny study: results independent of --jobs, resume after an
//! interruption, shards that add up to the unsharded study.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use fwpi::study::RunRecord;
use fwpi::{Benchmark, Case, Experiment, ModelKind, TargetType};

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
            targets: vec![
                TargetType::Learned(ModelKind::Single),
                TargetType::Learned(ModelKind::Fleet),
            ],
            runs: 3,
            first_seed: 0,
        },
        Experiment {
            name: "cart-pole".into(),
            description: "tiny".into(),
            cases: cases(Benchmark::cart_pole()),
            targets: vec![
                TargetType::Learned(ModelKind::Joint),
                TargetType::Learned(ModelKind::Icm),
            ],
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

/// `reproduce` with `args` after `--out OUT`, its start message and progress lines on standard
/// error: (success, standard error).
fn try_reproduce_verbose(out: &Path, args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["reproduce", "--out"])
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// `reproduce` with `args` after `--quiet --out OUT`: (success, standard error).
fn try_reproduce(out: &Path, args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["reproduce", "--quiet", "--out"])
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn runs_written(out: &Path) -> usize {
    records(out).len()
}

#[test]
fn bad_configurations_stop_the_study_before_any_run() {
    let dir = Dir::new("bad-config");
    let study = serde_json::to_value(tiny_study()).unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: [(&str, Edit); 4] = [
        (
            "unknown field `gama`",
            Box::new(|v| {
                v[0]["cases"][0]["benchmark"]["learn"]["policy_iteration"]["gama"] = 0.9.into()
            }),
        ),
        (
            "discount",
            Box::new(|v| {
                v[1]["cases"][0]["benchmark"]["learn"]["policy_iteration"]["gamma"] = 1.0.into()
            }),
        ),
        (
            "plain directory name",
            Box::new(|v| v[0]["name"] = "../outside".into()),
        ),
        (
            "dimension 7",
            Box::new(|v| v[0]["cases"][0]["benchmark"]["metric"]["dims"][1] = 7.into()),
        ),
    ];
    for (says, edit) in cases {
        let mut v = study.clone();
        edit(&mut v);
        let cfg = dir.0.join("bad.json");
        std::fs::write(&cfg, v.to_string()).unwrap();
        let out = dir.0.join("out");
        let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
        assert!(!ok, "{says}: accepted");
        assert!(
            err.contains(says) && !err.contains("panicked"),
            "{says}: {err}"
        );
        assert_eq!(runs_written(&out), 0, "{says}: runs were computed");
        assert!(!dir.0.join("outside").exists());
    }
}

#[test]
fn a_changed_configuration_is_refused_not_reused() {
    let dir = Dir::new("changed-config");
    let cfg = config(&dir.0);
    let out = dir.0.join("out");
    reproduce(&cfg, &out, &[]);
    let before = records(&out);
    let mut changed = tiny_study();
    changed[0].cases[0].benchmark.max_steps += 1;
    std::fs::write(&cfg, serde_json::to_string(&changed).unwrap()).unwrap();
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(!ok && err.contains("under another configuration"), "{err}");
    assert_eq!(records(&out), before, "the records were touched");
    // The same configuration again: everything is recorded, nothing is redone.
    std::fs::write(&cfg, serde_json::to_string(&tiny_study()).unwrap()).unwrap();
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert_eq!(records(&out), before);
}

#[test]
fn a_second_process_on_the_same_study_is_refused() {
    let dir = Dir::new("lock");
    let cfg = config(&dir.0);
    let out = dir.0.join("out");
    let held = fwpi::study::StudyWriter::new(&out, None).lock().unwrap();
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(
        !ok && err.contains("another process is writing this study"),
        "{err}"
    );
    assert_eq!(runs_written(&out), 0);
    // Nor does a shard run beside an unsharded invocation (they would compute the same runs).
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap(), "--shard", "0/2"]);
    assert!(
        !ok && err.contains("another process is writing this study"),
        "{err}"
    );
    assert_eq!(runs_written(&out), 0);
    drop(held);
    // The shards of one study run side by side, and an unsharded invocation waits for them.
    let shard = fwpi::study::StudyWriter::new(&out, Some("1/2".parse().unwrap()))
        .lock()
        .unwrap();
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap(), "--shard", "0/2"]);
    assert!(ok, "{err}");
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(
        !ok && err.contains("another process is writing this study"),
        "{err}"
    );
    drop(shard);
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(ok, "{err}");
}

#[test]
fn a_line_that_is_not_utf8_is_skipped_by_resume_and_report() {
    let dir = Dir::new("utf8");
    let cfg = config(&dir.0);
    let out = dir.0.join("out");
    reproduce(&cfg, &out, &[]);
    let before = records(&out).len();
    let runs = out.join("mountain-car").join("runs.jsonl");
    let mut bytes = std::fs::read(&runs).unwrap();
    bytes.extend_from_slice(b"{\"experiment\": \"\xff\xfe\"}\n");
    std::fs::write(&runs, &bytes).unwrap();
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(err.contains("not UTF-8"), "{err}");
    let loaded = fwpi::study::load_records(&out).unwrap();
    assert_eq!(loaded.records.len(), before);
    assert_eq!(loaded.skipped_lines.len(), 1, "{:?}", loaded.skipped_lines);
}

#[test]
fn a_corrupted_study_file_is_refused_before_any_run() {
    let dir = Dir::new("bad-study-json");
    let cfg = config(&dir.0);
    let out = dir.0.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("study.json"), "{\"invocations\": [").unwrap();
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(!ok && err.contains("study.json"), "{err}");
    assert_eq!(runs_written(&out), 0);
    // Left as it was, for its owner to look at.
    assert_eq!(
        std::fs::read_to_string(out.join("study.json")).unwrap(),
        "{\"invocations\": ["
    );
}

#[test]
fn two_cases_of_one_benchmark_are_two_sets_of_runs() {
    let dir = Dir::new("two-cases");
    let mut study = tiny_study();
    study.truncate(1);
    let mut other = study[0].cases[0].clone();
    other.benchmark.max_steps += 3;
    study[0].cases.push(other);
    study[0].runs = 2;
    let cfg = dir.0.join("two.json");
    std::fs::write(&cfg, serde_json::to_string(&study).unwrap()).unwrap();
    let out = dir.0.join("out");
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(ok, "{err}");
    let loaded = fwpi::study::load_records(&out).unwrap();
    // 2 cases × 2 target types × 2 seeds, none dropped as a duplicate.
    assert_eq!((loaded.records.len(), loaded.duplicates), (8, 0));
    let cases: std::collections::BTreeSet<usize> = loaded.records.iter().map(|r| r.case).collect();
    assert_eq!(cases, [0, 1].into());
    // The summary keeps the two cases apart, each with its own runs.
    let summary = fwpi::study::summarise(&loaded.records, None);
    let e = summary.experiment("mountain-car").unwrap();
    assert_eq!(
        e.cases.len(),
        2,
        "{:?}",
        e.cases.iter().map(|c| &c.key).collect::<Vec<_>>()
    );
    for c in &e.cases {
        assert!(c.targets.iter().all(|(_, s)| s.runs == 2), "{:?}", c.key);
    }
    // After an interruption (the last records lost) the same command resumes: nothing there
    // is taken for a changed configuration.
    let file = out.join("mountain-car").join("runs.jsonl");
    let text = std::fs::read_to_string(&file).unwrap();
    let kept: Vec<&str> = text.lines().take(5).collect();
    std::fs::write(&file, kept.join("\n") + "\n").unwrap();
    let (ok, err) = try_reproduce_verbose(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(err.contains("3 runs to do"), "{err}");
    let again = fwpi::study::load_records(&out).unwrap();
    assert_eq!((again.records.len(), again.duplicates), (8, 0));
}

#[test]
fn runs_with_one_computation_are_computed_once_and_shared() {
    let dir = Dir::new("shared");
    let mut study = tiny_study();
    study.truncate(1);
    // A second experiment whose case computes what the first one's does: a level (a label)
    // and the fleet's own sample counts written out change nothing that is computed.
    let mut twin = study[0].clone();
    twin.name = "twin".into();
    twin.cases[0].level = Some(4.0);
    let samples = twin.cases[0].benchmark.fleet().unwrap().samples;
    twin.cases[0].benchmark.samples = Some(samples);
    twin.targets = vec![TargetType::Learned(ModelKind::Fleet)];
    study.push(twin);
    let cfg = dir.0.join("shared.json");
    std::fs::write(&cfg, serde_json::to_string(&study).unwrap()).unwrap();
    let out = dir.0.join("out");
    let (ok, err) = try_reproduce_verbose(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(ok, "{err}");
    // 3 seeds × (single, fleet) + 3 fleet runs of the twin, computed 6 times.
    assert!(
        err.contains("6 runs to do") && err.contains("3 records shared"),
        "{err}"
    );
    let loaded = fwpi::study::load_records(&out).unwrap();
    assert_eq!(loaded.records.len(), 9);
    let get = |e: &str, seed: u64| {
        loaded
            .records
            .iter()
            .find(|r| {
                r.experiment == e
                    && r.target == TargetType::Learned(ModelKind::Fleet)
                    && r.seed == seed
            })
            .unwrap()
            .clone()
    };
    for seed in 0..3 {
        let (a, b) = (get("mountain-car", seed), get("twin", seed));
        assert_eq!(a.computed_by, None);
        assert_eq!(b.computed_by.as_deref(), Some("mountain-car"));
        assert_eq!(
            (b.level, a.computation.clone()),
            (Some(4.0), b.computation.clone())
        );
        assert_ne!(a.config, b.config);
        let strip = |mut r: RunRecord| {
            r.experiment.clear();
            r.level = None;
            r.config.clear();
            r.computed_by = None;
            serde_json::to_string(&r).unwrap()
        };
        assert_eq!(strip(a), strip(b));
    }
    // A twin run lost is copied back from the record of its computation, not recomputed.
    let file = out.join("twin").join("runs.jsonl");
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&file, text.lines().next().unwrap().to_string() + "\n").unwrap();
    let (ok, err) = try_reproduce_verbose(&out, &["--config", cfg.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        err.contains("0 runs to do") && err.contains("2 records copied"),
        "{err}"
    );
    assert_eq!(fwpi::study::load_records(&out).unwrap().records.len(), 9);
}

/// A write error (here: the disk is full) stops the study at once, naming the file, instead of
/// computing every run for nothing.
#[cfg(unix)]
#[test]
fn a_write_error_stops_the_study_at_once_naming_the_file() {
    if !Path::new("/dev/full").exists() {
        return;
    }
    let dir = Dir::new("disk-full");
    let out = dir.0.join("out");
    let mut study = tiny_study();
    study.truncate(1);
    study[0].runs = 6;
    let cfg = dir.0.join("one.config.json");
    std::fs::write(&cfg, serde_json::to_string(&study).unwrap()).unwrap();
    std::fs::create_dir_all(out.join("mountain-car")).unwrap();
    let runs = out.join("mountain-car/runs.jsonl");
    std::os::unix::fs::symlink("/dev/full", &runs).unwrap();
    let (ok, err) = try_reproduce(&out, &["--config", cfg.to_str().unwrap(), "--jobs", "1"]);
    assert!(!ok, "a study that cannot write its records must fail");
    assert!(err.contains(&runs.display().to_string()), "{err}");
    assert!(err.contains("No space left"), "{err}");
    // Stopped at once: no invocation was recorded as finished.
    assert!(!out.join("study.json").exists());
}
