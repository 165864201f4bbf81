//! `cargo xtask reproduce`: every experiment of the paper and its supplement.
//!
//! Runs are independent and run in parallel (rayon); each finished run is appended to
//! `OUT/<experiment>/runs.jsonl` at once, and a rerun skips the runs already recorded, so an
//! interrupted study loses nothing. Every run is seeded and sequential inside, so the records do
//! not depend on `--jobs` (timings aside). Runs of several experiments that compute the same
//! thing (the same [`fwpi::study::computation_hash`], target type and seed: `icm`'s fleet runs
//! are `mountain-car`'s, `sample-efficiency` at the paper's sample count is the flat
//! experiment, …) are computed once and the record written for each of them (`computed_by`
//! names the experiment that computed it); a record lost from one of them is copied back from
//! another's.
//!
//! `--shard I/N` runs the study's computations number I, I + N, I + 2N, … (see [`in_shard`]), e.g. as
//! task I of a Slurm job array of N tasks (`docs/cluster.md`). Shards may share `OUT` on a
//! network file system at the same time: each writes only files of its own
//! (`runs.shard-I-of-N.jsonl`, `failures.shard-I-of-N.jsonl`, `OUT/study.shard-I-of-N.json`),
//! because appends from several machines to one file are not atomic on NFS. `cargo xtask
//! report` reads them all.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use fwpi::{BenchmarkName, Experiment, ExperimentName, Planner, TargetType, ValidExperiment};

use crate::progress::{self, Progress};
use std::collections::{HashMap, HashSet};

use fwpi::study::{
    Failure, Invocation, RunKey, RunRecord, RunSpec, Shard, StudyWriter, computation_hash,
};
use rayon::prelude::*;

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
    /// Run only every N-th run starting at I (see [`in_shard`]).
    pub shard: Option<Shard>,
    /// No progress bar or lines.
    pub quiet: bool,
    /// Time between plain progress lines when standard error is not a terminal.
    pub progress_interval: Duration,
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
            let kind = ExperimentName::of(&e.name).map(|(kind, _)| kind);
            if kind == Some(ExperimentName::Sensitivity) {
                e.cases.retain(|c| keep(&[5e-4, 1e-3, 1.5e-3], c.level));
            }
            if kind == Some(ExperimentName::SampleEfficiency) {
                e.cases.retain(|c| match c.benchmark.name {
                    BenchmarkName::MountainCar => keep(&[3.0, 20.0], c.level),
                    _ => keep(&[2.0, 5.0], c.level),
                });
            }
            e
        })
        .collect()
}

/// Parses `--planner`: paper, stable or both.
pub fn parse_planners(s: &str) -> anyhow::Result<Vec<Planner>> {
    match s {
        "both" => Ok(Planner::ALL.to_vec()),
        other => other
            .parse::<Planner>()
            .map(|p| vec![p])
            .map_err(|_| anyhow::anyhow!("--planner {other:?}: expected paper, stable or both")),
    }
}

/// The experiments `options` selects (built-in, quick or from `--config`, with `--runs`).
pub fn select(options: &Options) -> anyhow::Result<Vec<Experiment>> {
    let pool = match &options.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
            serde_json::from_str::<Vec<Experiment>>(&text).map_err(|e| {
                anyhow::anyhow!("{}: not a list of experiments: {e}", path.display())
            })?
        }
        None if options.quick => quick_experiments(),
        // Optional experiments (outside the default study) run only when named.
        None if !options.experiments.is_empty() => Experiment::catalogue(),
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
            let (base, planner) = Planner::split_name(name);
            let wanted: Vec<String> = if planner == Planner::Stable {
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
                return Err(anyhow::anyhow!(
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

/// Whether the computation numbered `index` (counting the distinct computations of the selected
/// experiments' runs in order of their first run, from 0; the runs that share it go with it)
/// belongs to `shard` (None: the whole study). Round robin rather than contiguous blocks:
/// the experiments differ in cost by a factor of a hundred, and dealing the runs out like cards
/// gives every shard about the same mix, so the shards of an array finish at about the same time.
pub fn in_shard(index: usize, shard: Option<Shard>) -> bool {
    shard.is_none_or(|shard| shard.contains(index))
}

/// Runs the study; returns the number of runs performed.
pub fn reproduce(options: &Options) -> anyhow::Result<Invocation> {
    let started = Instant::now();
    // Every configuration is checked before the first run: a bad one stops the study here.
    let experiments: Vec<ValidExperiment> = select(options)?
        .iter()
        .map(Experiment::check)
        .collect::<fwpi::Result<_>>()?;
    let writer = StudyWriter::new(&options.out, options.shard);
    let _lock = writer.lock()?;
    // A study file that does not parse would be found only after every run: refuse it now.
    writer.read_study()?;
    // The study's runs grouped by what they compute (computation hash, target type, seed):
    // each group is computed once and its record written for every run in it.
    let mut groups: Vec<Vec<(usize, RunSpec)>> = Vec::new();
    let mut group_of: HashMap<(String, TargetType, u64), usize> = HashMap::new();
    for (k, e) in experiments.iter().enumerate() {
        let computations: Vec<String> = e
            .cases
            .iter()
            .map(|c| computation_hash(&c.benchmark))
            .collect();
        for spec in e.run_specs() {
            let key = (computations[spec.case].clone(), spec.target, spec.seed);
            let g = *group_of.entry(key).or_insert_with(|| {
                groups.push(Vec::new());
                groups.len() - 1
            });
            groups[g].push((k, spec));
        }
    }
    let study_runs: usize = groups.iter().map(Vec::len).sum();
    let mut recorded: Vec<HashMap<RunKey, RunRecord>> = Vec::new();
    let mut identities: Vec<HashSet<_>> = Vec::new();
    for e in &experiments {
        let (done, unreadable) = writer.open_experiment(&e.name)?;
        for line in unreadable {
            // A line cut short by an interruption: its run is redone.
            crate::note!("warning: unreadable line ignored, its run is redone: {line}");
        }
        identities.push(done.keys().map(RunKey::identity).collect());
        recorded.push(done);
    }
    // Runs recorded under another configuration of the same case: reusing them would be stale,
    // computing beside them would mix two settings in one summary.
    let mut stale: Vec<String> = Vec::new();
    let mut todo: Vec<Vec<(usize, RunSpec)>> = Vec::new();
    let mut copies: Vec<(RunRecord, RunSpec)> = Vec::new();
    let (mut skipped, mut mine_runs) = (0usize, 0usize);
    for (g, group) in groups.into_iter().enumerate() {
        if !in_shard(g, options.shard) {
            continue;
        }
        mine_runs += group.len();
        let mut missing = Vec::new();
        let mut found: Option<RunRecord> = None;
        for (k, spec) in group {
            let key = spec.key();
            if let Some(r) = recorded[k].get(&key) {
                skipped += 1;
                found.get_or_insert_with(|| r.clone());
            } else if identities[k].contains(&key.identity()) {
                stale.push(key.to_string());
            } else {
                missing.push((k, spec));
            }
        }
        match found {
            // Another experiment's record of the same computation answers the rest.
            Some(r) => copies.extend(missing.into_iter().map(|(_, spec)| (r.clone(), spec))),
            None if !missing.is_empty() => todo.push(missing),
            None => {}
        }
    }
    if let Some(first) = stale.first() {
        anyhow::bail!(
            "{} holds records of {} of these runs under another configuration (the first: {first}, \
             recorded with another configuration hash): a changed configuration needs another \
             --out, or the old records removed",
            options.out.display(),
            stale.len(),
        );
    }
    for (record, spec) in &copies {
        writer.append_record(&record.shared_with(spec))?;
    }
    let computations = todo.len();
    let to_write: usize = todo.iter().map(Vec::len).sum();
    let mode = progress::mode(options.quiet, std::io::stderr().is_terminal());
    let bar = Progress::new(mode, computations);
    // A batch job's log should say first of all what it is doing and where the results go.
    bar.println(start_message(
        options,
        &writer,
        &experiments,
        Counts {
            computations,
            runs: to_write,
            copied: copies.len(),
            skipped,
            study: study_runs,
            shard: mine_runs,
        },
    ));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
        .build()
        .map_err(anyhow::Error::from)?;
    let write_lock = Mutex::new(());
    let failed = Mutex::new(0usize);
    let first_error: Mutex<Option<fwpi::FwpiError>> = Mutex::new(None);
    let write_failed = AtomicBool::new(false);
    bar.run(options.progress_interval, || {
        pool.install(|| {
            // One job per run: runs take from 0.05 s to 10 s, and rayon's adaptive splitting would
            // otherwise hand the last few hundred runs to one thread as a single leaf while the
            // others sit idle (seen at the end of a full study: one busy thread for 20 minutes).
            todo.par_iter().with_max_len(1).for_each(|group| {
                // A write error stops the study: the runs not yet started are not computed for
                // nothing (the error names the file).
                if write_failed.load(Ordering::Relaxed) {
                    return;
                }
                let (k, spec) = &group[0];
                let e = &experiments[*k];
                let case = &e.cases[spec.case];
                let result = fwpi::run(&e.name, case, spec.target, spec.seed);
                let _guard = write_lock
                    .lock()
                    .expect("no thread panics while holding the lock");
                let ok = result.is_ok();
                let mut written = Ok(());
                match result {
                    Ok(out) => {
                        let mut record = out.record;
                        record.case = spec.case;
                        for (i, (_, other)) in group.iter().enumerate() {
                            let line = if i == 0 {
                                record.clone()
                            } else {
                                record.shared_with(other)
                            };
                            written = written.and(writer.append_record(&line));
                        }
                    }
                    Err(err) => {
                        *failed.lock().expect("lock") += group.len();
                        let error = err.to_string();
                        bar.println(format!("run failed: {}: {error}", spec.key()));
                        for (_, other) in group {
                            let f = Failure {
                                run: other.clone(),
                                error: error.clone(),
                            };
                            written = written.and(writer.append_failure(&f));
                        }
                    }
                };
                if let Err(msg) = written {
                    write_failed.store(true, Ordering::Relaxed);
                    first_error.lock().expect("lock").get_or_insert(msg);
                }
                bar.inc(ok, || {
                    format!("{} {} seed {}", spec.experiment, spec.target, spec.seed)
                });
            })
        })
    });
    if let Some(err) = first_error.into_inner().expect("lock") {
        return Err(err.into());
    }
    let invocation = Invocation {
        wall_seconds: started.elapsed().as_secs_f64(),
        threads: options.jobs.max(1),
        experiments: experiments.iter().map(|e| e.name.clone()).collect(),
        runs_done: to_write + copies.len(),
        runs_failed: failed.into_inner().expect("lock"),
        quick: options.quick,
        shard: options.shard,
    };
    writer.record_invocation(&invocation)?;
    Ok(invocation)
}

/// How many runs an invocation has before it.
struct Counts {
    /// Computations to run.
    computations: usize,
    /// Records they write (a computation shared by several experiments writes one each).
    runs: usize,
    /// Records copied from another experiment's record of the same computation.
    copied: usize,
    /// Runs already recorded.
    skipped: usize,
    /// Runs of the whole study.
    study: usize,
    /// Runs of this shard (the whole study when unsharded).
    shard: usize,
}

/// What an invocation is about to do, and where its records go.
fn start_message(
    options: &Options,
    writer: &StudyWriter,
    experiments: &[ValidExperiment],
    counts: Counts,
) -> String {
    let plural = |n: usize, what: &str| format!("{n} {what}{}", if n == 1 { "" } else { "s" });
    let scope = match options.shard {
        Some(shard) => format!(
            "shard {shard} of a study of {}, {} of them in this shard",
            plural(counts.study, "run"),
            counts.shard
        ),
        None => format!("a study of {}", plural(counts.study, "run")),
    };
    let mut notes = String::new();
    if counts.runs > counts.computations {
        notes.push_str(&format!(
            ", {} shared by experiments with the same computation",
            plural(counts.runs - counts.computations, "record")
        ));
    }
    if counts.copied > 0 {
        notes.push_str(&format!(
            ", {} copied from the same computation recorded for another experiment",
            plural(counts.copied, "record")
        ));
    }
    if counts.skipped > 0 {
        notes.push_str(&format!(
            ", {} already recorded and skipped",
            counts.skipped
        ));
    }
    format!(
        "reproduce: {} to do ({scope} in {}{notes}) on {}; records go to {}, failures to {}",
        plural(counts.computations, "run"),
        plural(experiments.len(), "experiment"),
        plural(options.jobs.max(1), "thread"),
        writer.runs_file("<experiment>").display(),
        writer.failures_file("<experiment>").display(),
    )
}

/// Parses `--shard I/N` (0 ≤ I < N, [`Shard`]).
pub fn parse_shard(s: &str) -> anyhow::Result<Shard> {
    s.parse::<Shard>().map_err(|e| match e {
        fwpi::FwpiError::Setting { message, .. } => anyhow::anyhow!("--shard {message}"),
        other => other.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_disjoint_and_cover_the_study() {
        let options = Options {
            experiments: Vec::new(),
            planners: Planner::ALL.to_vec(),
            runs: None,
            quick: true,
            config: None,
            out: PathBuf::new(),
            jobs: 1,
            shard: None,
            quiet: true,
            progress_interval: Duration::from_secs(10),
        };
        let keys: Vec<fwpi::study::RunKey> = select(&options)
            .unwrap()
            .iter()
            .flat_map(|e| e.run_specs())
            .map(|s| s.key())
            .collect();
        assert!(keys.len() > 100);
        for n in [1, 2, 3, 4, 7, keys.len(), keys.len() + 5] {
            let mut owner = vec![None; keys.len()];
            for i in 0..n {
                for (index, o) in owner.iter_mut().enumerate() {
                    if in_shard(index, Some(Shard::new(i, n).unwrap())) {
                        assert_eq!(*o, None, "run {index} in shards {o:?} and {i} of {n}");
                        *o = Some(i);
                    }
                }
            }
            assert!(owner.iter().all(Option::is_some), "{n} shards miss runs");
            // Round robin: shard sizes differ by at most one run.
            let sizes: Vec<usize> = (0..n)
                .map(|i| owner.iter().filter(|&&o| o == Some(i)).count())
                .collect();
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 1, "{n} shards: sizes {lo}..{hi}");
        }
        assert!((0..keys.len()).all(|k| in_shard(k, None)));
    }

    #[test]
    fn bad_shards_are_errors() {
        assert_eq!(parse_shard("1/4").unwrap(), Shard::new(1, 4).unwrap());
        assert_eq!(parse_shard(" 0 / 1 ").unwrap(), Shard::new(0, 1).unwrap());
        for (bad, says) in [
            ("3/2", "I must be below N"),
            ("2/2", "I must be below N"),
            ("0/0", "at least 1"),
            ("a/b", "\"a\" is not a whole number"),
            ("1/b", "\"b\" is not a whole number"),
            ("-1/2", "is not a whole number"),
            ("3", "expected I/N"),
            ("", "expected I/N"),
        ] {
            let err = parse_shard(bad).unwrap_err().to_string();
            assert!(err.contains(says), "{bad:?}: {err}");
        }
    }
}
