//! `cargo xtask cluster-check`: the Slurm job array of `docs/cluster.md`, run for real.
//!
//! It runs a small study twice, once unsharded on this machine and once as a job array of
//! `scripts/fwpi-array.sbatch` followed by the dependent merge job `scripts/fwpi-merge.sbatch`,
//! and compares the records the merge read with the unsharded ones, everything but the
//! wall-clock timings. Not part of `cargo test`: it needs a running Slurm (on one machine:
//! `sudo scripts/slurm-single-node.sh start`) and takes minutes.
//!
//! From the shards' timings it also measures how well a shard keeps its CPUs busy (the shard
//! efficiency: the run seconds a shard computed over its CPUs × its wall time), and with
//! `--project DIR` projects the wall time of the study in DIR (a finished `reproduce` results
//! directory, e.g. the full default study) on a cluster: [`projected_wall`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::progress::duration;
use fwpi::study::{RunRecord, Study, load_records, load_study};

/// What to check.
#[derive(Debug, Clone)]
pub struct Options {
    /// Array tasks, i.e. shards.
    pub shards: usize,
    /// CPUs per array task (each task runs with `--jobs` this many).
    pub cpus_per_task: usize,
    /// `reproduce` options that select the study (the same for both runs).
    pub study: Vec<String>,
    /// Working directory (on a file system the nodes share).
    pub dir: PathBuf,
    /// Give up (and cancel the jobs) after this long.
    pub timeout: Duration,
    /// A finished study to project onto a cluster from the shards' efficiency, and the cores
    /// per node of the projection.
    pub project: Option<(PathBuf, usize)>,
}

/// The wall time of a study on `nodes` nodes of `cores` cores, one shard per node:
///
/// ```text
/// wall ≈ W / (nodes · cores · efficiency) + longest + merge
/// ```
///
/// with W the study's run seconds (each run's wall time where it was measured, a record shared
/// by experiments counted once), `efficiency` the measured fraction of a shard's CPU time that
/// went to runs (a shard's last runs leave cores idle; starting and writing records cost a
/// little), `longest` the longest run (the array cannot end before it) and `merge` the time the
/// merge job takes to read every record and write the report. Queue wait is left out.
pub fn projected_wall(
    run_seconds: f64,
    efficiency: f64,
    longest: f64,
    merge: f64,
    nodes: usize,
    cores: usize,
) -> f64 {
    run_seconds / ((nodes * cores) as f64 * efficiency) + longest + merge
}

/// The shards' efficiency: the run seconds they computed over Σ CPUs × shard wall seconds.
fn shard_efficiency(run_seconds: f64, shard_walls: &[f64], cpus: usize) -> f64 {
    let capacity: f64 = shard_walls.iter().map(|w| w * cpus as f64).sum();
    if capacity > 0.0 {
        run_seconds / capacity
    } else {
        1.0
    }
}

/// The run seconds of `records` (a record shared by experiments counted once, where it was
/// computed), the longest run and the number of runs computed.
fn computed_run_seconds(records: &[RunRecord]) -> (f64, f64, usize) {
    let own = records.iter().filter(|r| r.computed_by.is_none());
    let (mut total, mut longest, mut runs) = (0.0, 0.0f64, 0);
    for r in own {
        total += r.seconds;
        longest = longest.max(r.seconds);
        runs += 1;
    }
    (total, longest, runs)
}

/// Times `xtask report` on a copy of `study`'s records (what the merge job does), in seconds.
fn merge_seconds(exe: &Path, study: &Path, scratch: &Path) -> anyhow::Result<f64> {
    remove_dir(scratch)?;
    copy_tree(study, scratch)?;
    let t = Instant::now();
    let status = Command::new(exe)
        .args(["report", "--out"])
        .arg(scratch)
        .status()
        .map_err(|e| anyhow::anyhow!("running {} report: {e}", exe.display()))?;
    if !status.success() {
        return Err(anyhow::anyhow!(
            "the report on {} failed: {status}",
            scratch.display()
        ));
    }
    Ok(t.elapsed().as_secs_f64())
}

/// Copies a results directory's files (records and study files; figures and reports too).
fn copy_tree(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(to).map_err(|e| anyhow::anyhow!("creating {}: {e}", to.display()))?;
    for entry in
        std::fs::read_dir(from).map_err(|e| anyhow::anyhow!("reading {}: {e}", from.display()))?
    {
        let entry = entry.map_err(|e| anyhow::anyhow!("reading {}: {e}", from.display()))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst)
                .map_err(|e| anyhow::anyhow!("copying {}: {e}", src.display()))?;
        }
    }
    Ok(())
}

/// Record fields that measure wall-clock time and so differ from one execution to the next.
pub const TIMING_FIELDS: [&str; 3] = ["seconds", "fit_seconds", "policy_iteration_seconds"];

/// The repository root (the check runs its scripts from there).
fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

fn command_output(cmd: &mut Command) -> anyhow::Result<String> {
    let shown = format!("{cmd:?}");
    let out = cmd
        .output()
        .map_err(|e| anyhow::anyhow!("{shown}: {e} (is Slurm installed and on PATH?)"))?;
    if !out.status.success() {
        return Err(anyhow::anyhow!(
            "{shown}: {}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// `sbatch --parsable` prints `ID` or `ID;CLUSTER`.
fn job_id(parsable: &str) -> anyhow::Result<String> {
    let id = parsable.split(';').next().unwrap_or("").trim();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(anyhow::anyhow!("sbatch printed {parsable:?}, not a job id"));
    }
    Ok(id.to_string())
}

/// The states of a job's tasks (one for a plain job, one per task for an array) from
/// `scontrol show job -o`, as (JobState, ExitCode) pairs.
fn job_states(id: &str) -> anyhow::Result<Vec<(String, String)>> {
    let text = command_output(Command::new("scontrol").args(["show", "job", "-o", id]))?;
    let field = |line: &str, name: &str| {
        line.split_whitespace()
            .find_map(|w| w.strip_prefix(name))
            .unwrap_or("?")
            .to_string()
    };
    Ok(text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| (field(l, "JobState="), field(l, "ExitCode=")))
        .collect())
}

fn finished(state: &str) -> bool {
    !matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "CONFIGURING"
            | "COMPLETING"
            | "SUSPENDED"
            | "REQUEUED"
            | "RESIZING"
    )
}

/// A record as JSON without its timings.
fn untimed(r: &RunRecord) -> anyhow::Result<Value> {
    let mut v = serde_json::to_value(r).map_err(anyhow::Error::from)?;
    if let Value::Object(m) = &mut v {
        for f in TIMING_FIELDS {
            m.remove(f);
        }
    }
    Ok(v)
}

/// Every record of a study directory by run key, timings removed; errors on duplicates,
/// unreadable lines and runs that failed, which a clean check must not have.
fn untimed_records(out: &Path) -> anyhow::Result<BTreeMap<String, Value>> {
    let loaded = load_records(out)?;
    if loaded.duplicates > 0 || !loaded.skipped_lines.is_empty() || !loaded.failures.is_empty() {
        return Err(anyhow::anyhow!(
            "{}: {} duplicate records, {} unreadable lines, {} failed runs",
            out.display(),
            loaded.duplicates,
            loaded.skipped_lines.len(),
            loaded.failures.len()
        ));
    }
    loaded
        .records
        .iter()
        .map(|r| Ok((r.key().to_string(), untimed(r)?)))
        .collect()
}

/// The differences between two sets of records, by run key (empty if none).
pub fn differences(want: &BTreeMap<String, Value>, got: &BTreeMap<String, Value>) -> Vec<String> {
    let mut out = Vec::new();
    for (k, w) in want {
        match got.get(k) {
            None => out.push(format!("missing from the array's results: {k}")),
            Some(g) if g != w => {
                let fields: Vec<String> = match (w, g) {
                    (Value::Object(a), Value::Object(b)) => a
                        .keys()
                        .chain(b.keys())
                        .filter(|f| a.get(*f) != b.get(*f))
                        .cloned()
                        .collect::<std::collections::BTreeSet<_>>()
                        .into_iter()
                        .collect(),
                    _ => vec!["(whole record)".into()],
                };
                out.push(format!("{k}: differs in {}", fields.join(", ")));
            }
            Some(_) => {}
        }
    }
    for k in got.keys().filter(|k| !want.contains_key(*k)) {
        out.push(format!("not in the unsharded study: {k}"));
    }
    out
}

/// `summary.json` without what depends on timing: keys that end in `seconds`, `threads`, and of
/// the paper's claims those that weigh timings (claim (vi): is the fleet model cheaper to fit
/// than icm), of which only the id is kept.
fn untimed_summary(out: &Path) -> anyhow::Result<Value> {
    fn strip(v: &mut Value) {
        match v {
            Value::Object(m) => {
                m.retain(|k, _| !k.ends_with("seconds") && k != "threads");
                m.values_mut().for_each(strip);
            }
            Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let path = out.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
    let mut v: Value =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    strip(&mut v);
    if let Some(Value::Array(claims)) = v.get_mut("claims") {
        for c in claims {
            if c.to_string().contains("seconds")
                && let Value::Object(m) = c
            {
                m.retain(|k, _| k == "id" || k == "planner");
            }
        }
    }
    Ok(v)
}

/// The paths (`summary.json/experiments/icm/…`) at which `a` and `b` differ, the deepest ones.
fn json_differences(a: &Value, b: &Value, path: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => json_differences(p, q, &format!("{path}/{k}"), out),
                    _ => out.push(format!("{path}/{k}")),
                }
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                json_differences(p, q, &format!("{path}/{i}"), out);
            }
        }
        _ if a != b => out.push(path.to_string()),
        _ => {}
    }
}

fn remove_dir(path: &Path) -> anyhow::Result<()> {
    match std::fs::remove_dir_all(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(anyhow::anyhow!("removing {}: {e}", path.display())),
    }
}

/// Runs the check; Ok only if the array's merged records equal the unsharded study's.
pub fn check(options: &Options) -> anyhow::Result<()> {
    if options.shards == 0 || options.cpus_per_task == 0 {
        return Err(anyhow::anyhow!(
            "--shards and --cpus-per-task must be at least 1"
        ));
    }
    let root = repo_root();
    // The binary cargo just built for `cargo xtask`: the array runs exactly this build.
    let exe = std::env::current_exe().map_err(|e| anyhow::anyhow!("locating this binary: {e}"))?;
    let nodes =
        command_output(Command::new("sinfo").args(["-h", "-o", "%D %c %t"])).map_err(|e| {
            anyhow::anyhow!(
                "no Slurm to submit to ({e}); on one machine start one with `sudo \
                 scripts/slurm-single-node.sh start`"
            )
        })?;
    crate::note!("cluster-check: Slurm partitions (nodes, CPUs, state): {nodes}");
    let dir = if options.dir.is_absolute() {
        options.dir.clone()
    } else {
        root.join(&options.dir)
    };
    let (unsharded, sharded, logs) = (dir.join("unsharded"), dir.join("sharded"), dir.join("logs"));
    for d in [&unsharded, &sharded, &logs] {
        remove_dir(d)?;
    }
    std::fs::create_dir_all(&logs)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", logs.display()))?;

    // 1. The unsharded study, here, on all cores.
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    crate::note!(
        "cluster-check: 1/3 the unsharded study ({}) in {}",
        options.study.join(" "),
        unsharded.display()
    );
    let t = Instant::now();
    let status = Command::new(&exe)
        .arg("reproduce")
        .args(&options.study)
        .arg("--out")
        .arg(&unsharded)
        .args(["--jobs", &jobs.to_string()])
        .status()
        .map_err(|e| anyhow::anyhow!("running {}: {e}", exe.display()))?;
    if !status.success() {
        return Err(anyhow::anyhow!("the unsharded study failed: {status}"));
    }
    let unsharded_wall = t.elapsed();

    // 2. The array and its merge job, as docs/cluster.md submits them.
    let scripts = root.join("scripts");
    let sbatch = |args: &[String], script: &str, extra: &[String]| -> anyhow::Result<String> {
        let mut cmd = Command::new("sbatch");
        cmd.arg("--parsable")
            .args(args)
            .arg(scripts.join(script))
            .args(extra)
            .current_dir(&root)
            .env("FWPI_OUT", &sharded)
            .env("FWPI_XTASK", &exe);
        crate::note!(
            "cluster-check:   FWPI_OUT={} sbatch {} scripts/{script} {}",
            sharded.display(),
            args.join(" "),
            extra.join(" ")
        );
        job_id(&command_output(&mut cmd)?)
    };
    crate::note!(
        "cluster-check: 2/3 a job array of {} shards, {} CPU(s) each, then the merge job",
        options.shards,
        options.cpus_per_task
    );
    let t = Instant::now();
    let array = sbatch(
        &[
            format!("--array=0-{}", options.shards - 1),
            format!("--cpus-per-task={}", options.cpus_per_task),
            "--job-name=fwpi-check".into(),
            format!("--output={}/shard-%a.out", logs.display()),
        ],
        "fwpi-array.sbatch",
        &options.study,
    )?;
    let merge = sbatch(
        &[
            format!("--dependency=afterok:{array}"),
            "--kill-on-invalid-dep=yes".into(),
            "--job-name=fwpi-check-merge".into(),
            format!("--output={}/merge.out", logs.display()),
        ],
        "fwpi-merge.sbatch",
        &[],
    )?;
    crate::note!("cluster-check:   array job {array}, merge job {merge}; waiting");
    let mut last_note = Instant::now();
    let merge_state = loop {
        let states = job_states(&merge)?;
        let state = states.first().map_or("?".to_string(), |s| s.0.clone());
        if finished(&state) {
            break states.first().cloned().unwrap_or_default();
        }
        if t.elapsed() > options.timeout {
            // Only the two jobs this check submitted.
            let _ = Command::new("scancel").args([&array, &merge]).status();
            return Err(anyhow::anyhow!(
                "timed out after {}: jobs {array} and {merge} cancelled; logs in {}",
                duration(options.timeout),
                logs.display()
            ));
        }
        if last_note.elapsed() > Duration::from_secs(15) {
            let tasks = job_states(&array).unwrap_or_default();
            let mut count: BTreeMap<&str, usize> = BTreeMap::new();
            for (s, _) in &tasks {
                *count.entry(s.as_str()).or_default() += 1;
            }
            crate::note!(
                "cluster-check:   {} elapsed: array tasks {count:?}, merge {state}",
                duration(t.elapsed())
            );
            last_note = Instant::now();
        }
        std::thread::sleep(Duration::from_secs(2));
    };
    let array_wall = t.elapsed();
    let tasks = job_states(&array)?;
    let bad: Vec<String> = tasks
        .iter()
        .filter(|(s, code)| s != "COMPLETED" || code != "0:0")
        .map(|(s, code)| format!("{s} (exit {code})"))
        .collect();
    if !bad.is_empty() || merge_state.0 != "COMPLETED" || merge_state.1 != "0:0" {
        return Err(anyhow::anyhow!(
            "array tasks not all completed ({}), merge job {} (exit {}); logs in {}",
            if bad.is_empty() {
                "they did".to_string()
            } else {
                bad.join(", ")
            },
            merge_state.0,
            merge_state.1,
            logs.display()
        ));
    }

    // 3. The comparison.
    crate::note!("cluster-check: 3/3 comparing the merged records with the unsharded ones");
    let want = untimed_records(&unsharded)?;
    let got = untimed_records(&sharded)?;
    let mut problems = differences(&want, &got);
    let loaded = load_records(&sharded)?;
    for f in &loaded.files {
        let name = f.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if !name.starts_with("runs.shard-")
            || !name.ends_with(&format!("-of-{}.jsonl", options.shards))
        {
            problems.push(format!(
                "{}: not a file of this array's shards",
                f.display()
            ));
        }
    }
    let shard_study = |i: usize| -> Option<Study> {
        let path = sharded.join(format!("study.shard-{i}-of-{}.json", options.shards));
        serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
    };
    let mut shard_walls = Vec::new();
    for i in 0..options.shards {
        match shard_study(i) {
            Some(s) => shard_walls.push(s.wall_seconds().unwrap_or(0.0)),
            None => problems.push(format!("shard {i} left no study.shard-{i}-of-N.json")),
        }
    }
    if load_study(&sharded)?.is_none() {
        problems.push("the merge found no study files".into());
    }
    let mut paths = Vec::new();
    json_differences(
        &untimed_summary(&unsharded)?,
        &untimed_summary(&sharded)?,
        "summary.json",
        &mut paths,
    );
    problems.extend(
        paths
            .into_iter()
            .map(|p| format!("{p} differs (timings aside)")),
    );
    let run_seconds: f64 = loaded.records.iter().map(|r| r.seconds).sum();
    let longest = loaded.records.iter().map(|r| r.seconds).fold(0.0, f64::max);
    crate::note!(
        "cluster-check: {} records; unsharded {} on {jobs} threads; array of {} × {} CPU(s) {} \
         from submission to merged report; shards {} each; runs {:.0} s in all, the longest {:.1} s",
        want.len(),
        duration(unsharded_wall),
        options.shards,
        options.cpus_per_task,
        duration(array_wall),
        shard_walls
            .iter()
            .map(|s| format!("{s:.0} s"))
            .collect::<Vec<_>>()
            .join(", "),
        run_seconds,
        longest,
    );
    if want.is_empty() {
        problems.push("the study has no records".into());
    }
    let (computed, _, _) = computed_run_seconds(&loaded.records);
    let efficiency = shard_efficiency(computed, &shard_walls, options.cpus_per_task);
    crate::note!(
        "cluster-check: shard efficiency {efficiency:.2} (run seconds {computed:.0} over {} CPU(s) \
         × the shards' wall seconds)",
        options.cpus_per_task
    );
    if let Some((study, cores)) = &options.project {
        project(&exe, study, &dir, efficiency, *cores)?;
    }
    if problems.is_empty() {
        crate::note!(
            "cluster-check: passed: the array's merged records equal the unsharded study's \
             (timings aside)"
        );
        Ok(())
    } else {
        for p in problems.iter().take(20) {
            crate::note!("  {p}");
        }
        Err(anyhow::anyhow!(
            "cluster-check failed: {} difference(s); outputs in {}",
            problems.len(),
            dir.display()
        ))
    }
}

/// Prints the projected wall time of the finished study in `study` on 1 … 16 nodes of `cores`.
fn project(
    exe: &Path,
    study: &Path,
    dir: &Path,
    efficiency: f64,
    cores: usize,
) -> anyhow::Result<()> {
    let (run_seconds, longest, runs) = computed_run_seconds(&load_records(study)?.records);
    if runs == 0 {
        return Err(anyhow::anyhow!(
            "--project {}: no records to project",
            study.display()
        ));
    }
    crate::note!(
        "cluster-check: timing the merge of {} (its report, on a copy)",
        study.display()
    );
    let merge = merge_seconds(exe, study, &dir.join("projection-merge"))?;
    crate::note!(
        "cluster-check: projection of {} ({runs} runs computed, {run_seconds:.0} run seconds, \
         the longest {longest:.1} s, merge {merge:.0} s, shard efficiency {efficiency:.2}), \
         wall ≈ W / (nodes · cores · efficiency) + longest + merge, queue wait aside:",
        study.display()
    );
    for nodes in [1, 2, 4, 8, 16] {
        let wall = projected_wall(run_seconds, efficiency, longest, merge, nodes, cores);
        crate::note!(
            "cluster-check:   {nodes:>2} nodes × {cores} cores: {}",
            duration(Duration::from_secs_f64(wall))
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_projection_divides_the_run_time_and_adds_the_serial_parts() {
        // 4,800 run seconds on 8 × 2 cores at efficiency 0.8: 375 s, plus 10 s + 15 s.
        assert_eq!(projected_wall(4800.0, 0.8, 10.0, 15.0, 8, 2), 400.0);
        // More nodes never go below the longest run and the merge.
        assert!(projected_wall(4800.0, 0.8, 10.0, 15.0, 1 << 20, 2) > 25.0);
        assert_eq!(shard_efficiency(90.0, &[50.0, 50.0], 1), 0.9);
        assert_eq!(shard_efficiency(90.0, &[], 1), 1.0);
    }

    #[test]
    fn differences_name_runs_and_fields() {
        let want: BTreeMap<String, Value> = [
            ("a".to_string(), json!({"metric": 1.0, "steps": 3})),
            ("b".to_string(), json!({"metric": 2.0})),
        ]
        .into();
        assert!(differences(&want, &want).is_empty());
        let got: BTreeMap<String, Value> = [
            ("a".to_string(), json!({"metric": 1.5, "steps": 3})),
            ("c".to_string(), json!({"metric": 2.0})),
        ]
        .into();
        assert_eq!(
            differences(&want, &got),
            [
                "a: differs in metric",
                "missing from the array's results: b",
                "not in the unsharded study: c"
            ]
        );
    }

    #[test]
    fn json_differences_are_paths() {
        let a = json!({"x": {"y": [1, 2]}, "z": 1});
        let b = json!({"x": {"y": [1, 3]}, "w": 1});
        let mut out = Vec::new();
        json_differences(&a, &b, "s", &mut out);
        assert_eq!(out, ["s/w", "s/x/y/1", "s/z"]);
    }

    #[test]
    fn sbatch_job_ids() {
        assert_eq!(job_id("42\n").unwrap(), "42");
        assert_eq!(job_id("42;cluster").unwrap(), "42");
        assert!(job_id("Submitted batch job 42").is_err());
    }
}
