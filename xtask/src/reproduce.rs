//! `cargo xtask reproduce`: every experiment of the paper and its supplement.
//!
//! Runs are independent and run in parallel (rayon); each finished run is appended to
//! `OUT/<experiment>/runs.jsonl` at once (sharded runs: `runs.shard-I-of-N.jsonl`), and a rerun
//! skips the runs already recorded, so an interrupted study loses nothing. Every run is seeded
//! and sequential inside, so the records do not depend on `--jobs` (timings aside).

use std::collections::HashSet;
use std::fs::OpenOptions;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use fwpi::{Experiment, Planner, RunRecord, RunSpec};

use crate::report::{Invocation, Study, run_files};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// Experiment names (empty: all), each under every selected planner (`mountain-car` is
    /// `mountain-car-stable` under the stable planner).
    pub experiments: Vec<String>,
    /// The planners whose experiments run.
    pub planners: Vec<Planner>,
    /// Seeds 0..runs−1 per case and target type (None: each experiment's default).
    pub runs: Option<usize>,
    /// The small study for a first look.
    pub quick: bool,
    /// Experiments from a JSON file (a list of `fwpi::Experiment`) instead of the built-in ones.
    pub config: Option<PathBuf>,
    /// Output directory.
    pub out: PathBuf,
    /// Worker threads.
    pub jobs: usize,
    /// Run only every N-th run starting at I.
    pub shard: Option<(usize, usize)>,
    /// No progress bar.
    pub quiet: bool,
}

/// A run that ended in an error (appended to `OUT/<experiment>/failures.jsonl`; it is retried on
/// the next invocation).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Failure {
    /// The run.
    pub run: RunSpec,
    /// The error.
    pub error: String,
}

/// The quick study: two seeds of everything, three sensitivity levels, two sample counts per
/// benchmark of the sample-efficiency study (the smallest and the paper's).
pub fn quick_experiments() -> Vec<Experiment> {
    let keep = |levels: &[f64], l: Option<f64>| {
        l.is_some_and(|l| levels.iter().any(|x| (x - l).abs() < 1e-12))
    };
    Experiment::all()
        .into_iter()
        .map(|mut e| {
            e.runs = 2;
            let base = e.name.trim_end_matches(Planner::Stable.suffix());
            if base == "sensitivity" {
                e.cases.retain(|c| keep(&[5e-4, 1e-3, 1.5e-3], c.level));
            }
            if base == "sample-efficiency" {
                e.cases.retain(|c| match c.benchmark.name.as_str() {
                    "mountain-car" => keep(&[3.0, 20.0], c.level),
                    _ => keep(&[2.0, 5.0], c.level),
                });
            }
            e
        })
        .collect()
}

/// Parses `--planner`: paper, stable or both.
pub fn parse_planners(s: &str) -> Result<Vec<Planner>, String> {
    match s {
        "both" => Ok(Planner::ALL.to_vec()),
        other => other
            .parse::<Planner>()
            .map(|p| vec![p])
            .map_err(|_| format!("--planner {other:?}: expected paper, stable or both")),
    }
}

/// The experiments `options` selects (built-in, quick or from `--config`, with `--runs`).
pub fn select(options: &Options) -> Result<Vec<Experiment>, String> {
    let pool = match &options.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("reading {}: {e}", path.display()))?;
            serde_json::from_str::<Vec<Experiment>>(&text)
                .map_err(|e| format!("{}: not a list of experiments: {e}", path.display()))?
        }
        None if options.quick => quick_experiments(),
        None => Experiment::all(),
    };
    let planned: Vec<Experiment> = pool
        .iter()
        .filter(|e| options.planners.contains(&e.planner()))
        .cloned()
        .collect();
    let mut chosen = if options.experiments.is_empty() {
        planned
    } else {
        let mut chosen: Vec<Experiment> = Vec::new();
        for name in &options.experiments {
            let base = name.trim_end_matches(Planner::Stable.suffix());
            let wanted: Vec<String> = if base != name {
                vec![name.clone()]
            } else {
                options
                    .planners
                    .iter()
                    .map(|p| format!("{base}{}", p.suffix()))
                    .collect()
            };
            let found: Vec<&Experiment> = planned
                .iter()
                .filter(|e| wanted.contains(&e.name))
                .collect();
            if found.is_empty() {
                let names: Vec<&str> = planned.iter().map(|e| e.name.as_str()).collect();
                return Err(format!(
                    "unknown experiment {name:?} for the selected planners (one of {})",
                    names.join(", ")
                ));
            }
            for e in found {
                if !chosen.iter().any(|c| c.name == e.name) {
                    chosen.push(e.clone());
                }
            }
        }
        chosen
    };
    if let Some(n) = options.runs {
        for e in &mut chosen {
            e.runs = n;
        }
    }
    Ok(chosen)
}

/// Keys of the runs recorded in every `runs*.jsonl` of an experiment directory.
pub fn recorded_keys(dir: &Path) -> Result<HashSet<String>, String> {
    let mut keys = HashSet::new();
    for path in run_files(dir) {
        let file =
            std::fs::File::open(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
        for (i, line) in BufReader::new(file).lines().enumerate() {
            let line = line.map_err(|e| format!("reading {}: {e}", path.display()))?;
            if line.trim().is_empty() {
                continue;
            }
            // A line cut short by an interruption is ignored (and its run redone).
            match serde_json::from_str::<RunRecord>(&line) {
                Ok(r) => {
                    keys.insert(r.key());
                }
                Err(_) => eprintln!(
                    "warning: {}:{}: unreadable line ignored",
                    path.display(),
                    i + 1
                ),
            }
        }
    }
    Ok(keys)
}

fn runs_file(out: &Path, experiment: &str, shard: Option<(usize, usize)>) -> PathBuf {
    let name = match shard {
        Some((i, n)) => format!("runs.shard-{i}-of-{n}.jsonl"),
        None => "runs.jsonl".to_string(),
    };
    out.join(experiment).join(name)
}

/// An interrupted write can leave a last line without its newline; the next record must not be
/// glued to it.
fn end_with_newline(path: &Path) -> Result<(), String> {
    let Ok(bytes) = std::fs::read(path) else {
        return Ok(());
    };
    if bytes.last().is_some_and(|&b| b != b'\n') {
        append_line(path, "")?;
    }
    Ok(())
}

fn append_line(path: &Path, line: &str) -> Result<(), String> {
    let mut f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| format!("opening {}: {e}", path.display()))?;
    // One write of the whole line: a concurrent reader never sees half a record.
    f.write_all(format!("{line}\n").as_bytes())
        .and_then(|_| f.flush())
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

/// Runs the study; returns the number of runs performed.
pub fn reproduce(options: &Options) -> Result<Invocation, String> {
    let started = Instant::now();
    if let Some((i, n)) = options.shard
        && (n == 0 || i >= n)
    {
        return Err(format!("--shard {i}/{n}: need 0 ≤ I < N"));
    }
    let experiments = select(options)?;
    let mut todo: Vec<(usize, RunSpec)> = Vec::new();
    let mut index = 0usize;
    let mut skipped = 0usize;
    for (k, e) in experiments.iter().enumerate() {
        let dir = options.out.join(&e.name);
        std::fs::create_dir_all(&dir)
            .map_err(|err| format!("creating {}: {err}", dir.display()))?;
        end_with_newline(&runs_file(&options.out, &e.name, options.shard))?;
        let done = recorded_keys(&dir)?;
        for spec in e.run_specs() {
            let mine = options.shard.is_none_or(|(i, n)| index % n == i);
            index += 1;
            if !mine {
                continue;
            }
            if done.contains(&spec.key()) {
                skipped += 1;
            } else {
                todo.push((k, spec));
            }
        }
    }
    let bar = if options.quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(todo.len() as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} runs, {eta} left  {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        if skipped > 0 {
            bar.println(format!(
                "{skipped} runs already recorded in {}: skipped",
                options.out.display()
            ));
        }
        bar
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
        .build()
        .map_err(|e| e.to_string())?;
    let write_lock = Mutex::new(());
    let failed = Mutex::new(0usize);
    let first_error: Mutex<Option<String>> = Mutex::new(None);
    pool.install(|| {
        // One job per run: runs take from 0.05 s to 10 s, and rayon's adaptive splitting would
        // otherwise hand the last few hundred runs to one thread as a single leaf while the
        // others sit idle (seen at the end of a full study: one busy thread for 20 minutes).
        todo.par_iter().with_max_len(1).for_each(|(k, spec)| {
            let e = &experiments[*k];
            let case = &e.cases[spec.case];
            let result = fwpi::run(&e.name, case, spec.target, spec.seed);
            let _guard = write_lock
                .lock()
                .expect("no thread panics while holding the lock");
            let written = match result {
                Ok(out) => {
                    let line = serde_json::to_string(&out.record).map_err(|e| e.to_string());
                    bar.set_message(format!(
                        "{} {} seed {}",
                        spec.experiment, spec.target, spec.seed
                    ));
                    line.and_then(|l| {
                        append_line(&runs_file(&options.out, &e.name, options.shard), &l)
                    })
                }
                Err(err) => {
                    *failed.lock().expect("lock") += 1;
                    let f = Failure {
                        run: spec.clone(),
                        error: err.to_string(),
                    };
                    bar.println(format!("run failed: {}: {}", spec.key(), f.error));
                    serde_json::to_string(&f)
                        .map_err(|e| e.to_string())
                        .and_then(|l| {
                            append_line(&options.out.join(&e.name).join("failures.jsonl"), &l)
                        })
                }
            };
            if let Err(msg) = written {
                first_error.lock().expect("lock").get_or_insert(msg);
            }
            bar.inc(1);
        })
    });
    bar.finish_and_clear();
    if let Some(msg) = first_error.into_inner().expect("lock") {
        return Err(msg);
    }
    let invocation = Invocation {
        wall_seconds: started.elapsed().as_secs_f64(),
        threads: options.jobs.max(1),
        experiments: experiments.iter().map(|e| e.name.clone()).collect(),
        runs_done: todo.len(),
        runs_failed: failed.into_inner().expect("lock"),
        quick: options.quick,
        shard: options.shard.map(|(i, n)| format!("{i}/{n}")),
    };
    let study_path = options.out.join("study.json");
    let mut study: Study = std::fs::read_to_string(&study_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    study.invocations.push(invocation.clone());
    std::fs::write(
        &study_path,
        serde_json::to_string_pretty(&study).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("writing {}: {e}", study_path.display()))?;
    Ok(invocation)
}

/// Parses "I/N".
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("--shard {s:?}: expected I/N"))?;
    let i = i
        .trim()
        .parse()
        .map_err(|_| format!("--shard {s:?}: I is not a number"))?;
    let n = n
        .trim()
        .parse()
        .map_err(|_| format!("--shard {s:?}: N is not a number"))?;
    Ok((i, n))
}
