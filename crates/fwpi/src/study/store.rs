//! The study directory on disk: the one place that knows its format.
//!
//! `OUT/<experiment>/runs.jsonl` holds one [`RunRecord`] per line, `failures.jsonl` one
//! [`Failure`] per line; a shard `I/N` writes `runs.shard-I-of-N.jsonl` and
//! `failures.shard-I-of-N.jsonl` instead, and its invocation to `OUT/study.shard-I-of-N.json`
//! beside `OUT/study.json`. Reading merges them: a run key seen twice keeps its first record,
//! `runs.jsonl` first, then the shards in name order.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::OpenOptions;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::record::{RunKey, RunRecord, RunSpec};
use super::shard::Shard;
use crate::Experiment;
use crate::error::{FwpiError, Result};

/// One invocation of `reproduce` as recorded in `OUT/study.json` (unknown fields ignored,
/// missing ones defaulted).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Invocation {
    /// Wall time.
    pub wall_seconds: f64,
    /// Worker threads.
    pub threads: usize,
    /// Experiments covered.
    pub experiments: Vec<String>,
    /// Runs performed.
    pub runs_done: usize,
    /// Runs that failed.
    pub runs_failed: usize,
    /// Whether it was the quick study.
    pub quick: bool,
    /// The shard (written "I/N").
    pub shard: Option<Shard>,
}

/// `OUT/study.json`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Study {
    /// Invocations in order.
    pub invocations: Vec<Invocation>,
}

impl Study {
    /// Total wall time of the invocations (shards on different machines add up too).
    pub fn wall_seconds(&self) -> Option<f64> {
        (!self.invocations.is_empty())
            .then(|| self.invocations.iter().map(|i| i.wall_seconds).sum())
    }

    /// The most threads any invocation used.
    pub fn threads(&self) -> Option<usize> {
        self.invocations.iter().map(|i| i.threads).max()
    }

    /// Whether any invocation was the quick study.
    pub fn quick(&self) -> bool {
        self.invocations.iter().any(|i| i.quick)
    }
}

/// Reads `OUT/study.json` and the shards' `OUT/study.shard-I-of-N.json` (in that order, the
/// shards by name), their invocations in one list; Ok(None) if there is none of them.
pub fn load_study(out: &Path) -> Result<Option<Study>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(out)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("study.shard-") && n.ends_with(".json"))
                })
                .collect()
        })
        .unwrap_or_default();
    paths.sort();
    paths.insert(0, out.join("study.json"));
    let mut study: Option<Study> = None;
    for path in paths {
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                let part: Study =
                    serde_json::from_str(&text).map_err(|source| FwpiError::json(&path, source))?;
                study
                    .get_or_insert_with(Study::default)
                    .invocations
                    .extend(part.invocations);
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(FwpiError::io(&path, e)),
        }
    }
    Ok(study)
}

/// The records of a study directory.
#[derive(Debug, Clone, Default)]
pub struct Loaded {
    /// Unique records, in reading order.
    pub records: Vec<RunRecord>,
    /// Files read.
    pub files: Vec<PathBuf>,
    /// Records dropped because their run key was already seen.
    pub duplicates: usize,
    /// Lines that did not parse ("file:line: error"), e.g. a line cut short by an interruption.
    pub skipped_lines: Vec<String>,
    /// Runs of `failures*.jsonl` that never produced a record (run key → last error).
    pub failures: BTreeMap<RunKey, String>,
}

/// The `runs*.jsonl` files of an experiment directory: `runs.jsonl` first, then the others
/// (shards) in name order.
pub fn run_files(dir: &Path) -> Vec<PathBuf> {
    jsonl_files(dir, "runs")
}

/// `STEM*.jsonl` in `dir`: `STEM.jsonl` first, then the others (shards) in name order.
fn jsonl_files(dir: &Path, stem: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let main = format!("{stem}.jsonl");
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(stem) && n.ends_with(".jsonl"))
        })
        .collect();
    files.sort_by_key(|p| (p.file_name().is_none_or(|n| n != main.as_str()), p.clone()));
    files
}

/// A run that ended in an error: one line of `failures.jsonl` (the run is retried on the next
/// invocation).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Failure {
    /// The run.
    pub run: RunSpec,
    /// The error.
    pub error: String,
}

/// Reads every `OUT/*/runs*.jsonl` (known experiments first, in [`Experiment::catalogue`] order, then
/// other directories by name), deduplicating by run key (first occurrence wins).
pub fn load_records(out: &Path) -> Result<Loaded> {
    let entries = std::fs::read_dir(out).map_err(|e| FwpiError::io(out, e))?;
    let known: Vec<String> = Experiment::catalogue()
        .into_iter()
        .map(|e| e.name)
        .collect();
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort_by_key(|d| {
        let name = d
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string();
        (
            known.iter().position(|k| *k == name).unwrap_or(known.len()),
            name,
        )
    });
    let mut loaded = Loaded::default();
    let mut seen = HashSet::new();
    let mut failure_lines: Vec<(RunKey, String)> = Vec::new();
    for dir in dirs {
        for path in run_files(&dir) {
            read_runs(
                &path,
                |r| {
                    if seen.insert(r.key()) {
                        loaded.records.push(r);
                    } else {
                        loaded.duplicates += 1;
                    }
                },
                &mut loaded.skipped_lines,
            )?;
            loaded.files.push(path);
        }
        for path in jsonl_files(&dir, "failures") {
            let Ok(bytes) = std::fs::read(&path) else {
                continue;
            };
            let text = String::from_utf8_lossy(&bytes);
            for line in text.lines().filter(|l| !l.trim().is_empty()) {
                if let Ok(f) = serde_json::from_str::<Failure>(line) {
                    failure_lines.push((f.run.key(), f.error));
                }
            }
        }
    }
    for (key, error) in failure_lines {
        if !seen.contains(&key) {
            loaded.failures.insert(key, error);
        }
    }
    Ok(loaded)
}

/// The runs recorded in every `runs*.jsonl` of an experiment directory, by key (the first
/// record of a key), and the lines that did not parse ("file:line: error"; a line cut short by an
/// interruption: its run is redone).
pub fn recorded_runs(dir: &Path) -> Result<(HashMap<RunKey, RunRecord>, Vec<String>)> {
    let mut runs = HashMap::new();
    let mut unreadable = Vec::new();
    for path in run_files(dir) {
        read_runs(
            &path,
            |r| {
                runs.entry(r.key()).or_insert(r);
            },
            &mut unreadable,
        )?;
    }
    Ok((runs, unreadable))
}

/// Hands every record of the runs file `path` to `record`, in file order; a line that does not
/// parse is noted in `unreadable` as "file:line: error" and skipped.
fn read_runs(
    path: &Path,
    mut record: impl FnMut(RunRecord),
    unreadable: &mut Vec<String>,
) -> Result<()> {
    let file = std::fs::File::open(path).map_err(|e| FwpiError::io(path, e))?;
    // Bytes, not `lines()`: a line that is not UTF-8 (a damaged file) is one unreadable line,
    // not the end of reading.
    for (i, line) in BufReader::new(file).split(b'\n').enumerate() {
        let line = line.map_err(|e| FwpiError::io(path, e))?;
        let Ok(line) = std::str::from_utf8(&line) else {
            unreadable.push(format!("{}:{}: not UTF-8", path.display(), i + 1));
            continue;
        };
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<RunRecord>(line) {
            Ok(r) => record(r),
            Err(e) => unreadable.push(format!("{}:{}: {e}", path.display(), i + 1)),
        }
    }
    Ok(())
}

/// `STEM.EXT`, or `STEM.shard-I-of-N.EXT` for shard I of N: the files a shard writes are its own.
pub fn shard_file_name(stem: &str, ext: &str, shard: Option<Shard>) -> String {
    match shard {
        Some(shard) => shard.file_name(stem, ext),
        None => format!("{stem}.{ext}"),
    }
}

/// The writing side of a study directory, for one invocation (one shard, or the whole study).
#[derive(Debug, Clone)]
pub struct StudyWriter {
    out: PathBuf,
    shard: Option<Shard>,
}

impl StudyWriter {
    /// Writes into `out`, as shard `shard` of the study or as the whole study (None).
    pub fn new(out: impl Into<PathBuf>, shard: Option<Shard>) -> Self {
        Self {
            out: out.into(),
            shard,
        }
    }

    /// The runs file this invocation appends to for `experiment`.
    pub fn runs_file(&self, experiment: &str) -> PathBuf {
        self.out
            .join(experiment)
            .join(shard_file_name("runs", "jsonl", self.shard))
    }

    /// The failures file this invocation appends to for `experiment`.
    pub fn failures_file(&self, experiment: &str) -> PathBuf {
        self.out
            .join(experiment)
            .join(shard_file_name("failures", "jsonl", self.shard))
    }

    /// Locks the study (this shard of it) for this process, until the returned guard is dropped
    /// or the process ends (operating-system locks: a killed run leaves no stale lock behind).
    /// A second invocation on the same directory and shard is refused ([`FwpiError::Busy`])
    /// instead of computing every run a second time. The shards of one study run side by side:
    /// each holds the directory's lock shared and its shard's exclusively, while an unsharded
    /// invocation holds the directory's exclusively, so it and a shard never run on one
    /// directory at once.
    pub fn lock(&self) -> Result<StudyLock> {
        std::fs::create_dir_all(&self.out).map_err(|e| FwpiError::io(&self.out, e))?;
        let open = |path: &Path| {
            OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(path)
                .map_err(|e| FwpiError::io(path, e))
        };
        let busy = |path: PathBuf, e: std::fs::TryLockError| match e {
            std::fs::TryLockError::WouldBlock => FwpiError::Busy { path },
            std::fs::TryLockError::Error(e) => FwpiError::io(&path, e),
        };
        let directory = self.out.join(shard_file_name(".reproduce", "lock", None));
        let whole = open(&directory)?;
        let mut files = Vec::new();
        match self.shard {
            None => {
                whole.try_lock().map_err(|e| busy(directory, e))?;
                files.push(whole);
            }
            Some(_) => {
                whole.try_lock_shared().map_err(|e| busy(directory, e))?;
                files.push(whole);
                let path = self
                    .out
                    .join(shard_file_name(".reproduce", "lock", self.shard));
                let shard = open(&path)?;
                shard.try_lock().map_err(|e| busy(path, e))?;
                files.push(shard);
            }
        }
        Ok(StudyLock { _files: files })
    }

    /// The study file this invocation records itself in.
    pub fn study_file(&self) -> PathBuf {
        self.out.join(shard_file_name("study", "json", self.shard))
    }

    /// Creates the directory of `experiment` and returns the runs already recorded there (by any
    /// invocation or shard), by key, with the unreadable lines met. An interrupted write can leave the last
    /// line without its newline: one is added, so that the next record is not glued to it.
    pub fn open_experiment(
        &self,
        experiment: &str,
    ) -> Result<(HashMap<RunKey, RunRecord>, Vec<String>)> {
        let dir = self.out.join(experiment);
        std::fs::create_dir_all(&dir).map_err(|e| FwpiError::io(&dir, e))?;
        let runs = self.runs_file(experiment);
        // Only a regular file is read (a device such as /dev/full would never end).
        if runs.is_file()
            && let Ok(bytes) = std::fs::read(&runs)
            && bytes.last().is_some_and(|&b| b != b'\n')
        {
            append_line(&runs, "")?;
        }
        recorded_runs(&dir)
    }

    /// Appends `record` to its experiment's runs file.
    pub fn append_record(&self, record: &RunRecord) -> Result<()> {
        let path = self.runs_file(&record.experiment);
        let line =
            serde_json::to_string(record).map_err(|source| FwpiError::json(&path, source))?;
        append_line(&path, &line)
    }

    /// Appends `failure` to its experiment's failures file.
    pub fn append_failure(&self, failure: &Failure) -> Result<()> {
        let path = self.failures_file(&failure.run.experiment);
        let line =
            serde_json::to_string(failure).map_err(|source| FwpiError::json(&path, source))?;
        append_line(&path, &line)
    }

    /// This invocation's study file as it is (empty if there is none); an error for one that does
    /// not parse, so that a study can refuse to start rather than find out at its end.
    pub fn read_study(&self) -> Result<Study> {
        let path = self.study_file();
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                serde_json::from_str(&text).map_err(|source| FwpiError::json(&path, source))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Study::default()),
            Err(e) => Err(FwpiError::io(&path, e)),
        }
    }

    /// Adds `invocation` to this invocation's study file, written atomically (a reader or an
    /// interruption never meets half a file). Each shard keeps its own file: shards finishing at
    /// the same moment would otherwise read and rewrite one study.json over each other and lose
    /// invocations. A study file that does not parse is an error and is left as it is.
    pub fn record_invocation(&self, invocation: &Invocation) -> Result<()> {
        let path = self.study_file();
        let mut study = self.read_study()?;
        study.invocations.push(invocation.clone());
        let text = serde_json::to_string_pretty(&study)
            .map_err(|source| FwpiError::json(&path, source))?;
        crate::write_atomic(&path, text.as_bytes())
    }
}

/// Holds a study's lock ([`StudyWriter::lock`]) while it lives.
#[derive(Debug)]
pub struct StudyLock {
    _files: Vec<std::fs::File>,
}

fn append_line(path: &Path, line: &str) -> Result<()> {
    let mut f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| FwpiError::io(path, e))?;
    // One write of the whole line: a concurrent reader never sees half a record.
    f.write_all(format!("{line}\n").as_bytes())
        .and_then(|_| f.flush())
        .map_err(|e| FwpiError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_files_are_the_shards_own() {
        assert_eq!(shard_file_name("runs", "jsonl", None), "runs.jsonl");
        assert_eq!(
            shard_file_name("runs", "jsonl", Some(Shard::new(2, 5).unwrap())),
            "runs.shard-2-of-5.jsonl"
        );
        assert_eq!(
            shard_file_name("study", "json", Some(Shard::new(0, 1).unwrap())),
            "study.shard-0-of-1.json"
        );
    }
}
