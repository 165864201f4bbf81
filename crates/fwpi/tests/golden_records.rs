//! Golden records: records change only on purpose.
//!
//! A few short runs (each benchmark under both planners, fleet and single, and the other target
//! types once; a three-turbine yaw row's fleet target; one seed; [`Benchmark::smoke_test`]'s sizes, which still go through every stage
//! of a run, with the benchmark's own optimiser settings so that the fits stop as they do in the
//! study) are compared, timings aside, with the records kept in
//! `tests/data/golden-records.jsonl`. A change that moves any of them fails here until the same
//! commit
//!
//! 1. raises `fwpi::study::NUMERICS_VERSION` (so a results directory of the older code is not
//!    resumed by the newer one),
//! 2. rewrites the file: `FWPI_BLESS_GOLDEN=1 cargo test -p fwpi --test integration golden_records`
//!    (refused while the version is the one the file was written under), and
//! 3. says in docs/results.md what moved, under a heading of its own that names the version
//!    ("Numerics version N"; checked here).

use std::path::PathBuf;

use fwpi::study::{NUMERICS_VERSION, RunRecord};
use fwpi::{Benchmark, Case, ModelKind, TargetType, run};
use serde_json::Value;

const SEED: u64 = 5;
const BLESS: &str = "FWPI_BLESS_GOLDEN";

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden-records.jsonl")
}

/// The benchmark cut to smoke-test sizes, its fits' optimiser settings kept.
fn short(benchmark: Benchmark) -> Benchmark {
    let optimiser = benchmark.learn.model.optimiser.clone();
    let mut b = benchmark.smoke_test();
    b.learn.model.optimiser = optimiser;
    b
}

fn runs() -> Vec<(Benchmark, TargetType)> {
    let mut out = Vec::new();
    for paper in [
        Benchmark::mountain_car(),
        Benchmark::cart_pole(),
        Benchmark::wind_farm(),
    ] {
        for b in [paper.clone(), paper.stable()] {
            for target in [
                TargetType::Learned(ModelKind::Fleet),
                TargetType::Learned(ModelKind::Single),
            ] {
                out.push((short(b.clone()), target));
            }
        }
    }
    for target in [
        TargetType::Learned(ModelKind::Joint),
        TargetType::Learned(ModelKind::Icm),
        TargetType::Oracle,
    ] {
        out.push((short(Benchmark::mountain_car()), target));
    }
    out.push((short(Benchmark::cart_pole().stable()), TargetType::Oracle));
    // A yaw row (commanded-yaw inputs, the rows' own fit settings): its fleet target.
    let row = fwpi::RowLength::new(3).expect("3 turbines is a row length");
    out.push((
        short(Benchmark::yaw_row(row).stable()),
        TargetType::Learned(ModelKind::Fleet),
    ));
    out
}

fn record(benchmark: Benchmark, target: TargetType) -> RunRecord {
    let case = Case {
        benchmark,
        level: None,
    };
    let mut r = run("golden", &case, target, SEED)
        .unwrap_or_else(|e| panic!("{} {target}: {e}", case.benchmark.name))
        .record;
    r.seconds = 0.0;
    r.fit_seconds = 0.0;
    r.policy_iteration_seconds = 0.0;
    r
}

fn header() -> String {
    serde_json::json!({ "numerics_version": NUMERICS_VERSION }).to_string()
}

/// The fields of `a` and `b` that differ, as `name: a → b`.
fn differences(a: &str, b: &str) -> Vec<String> {
    let (Ok(Value::Object(a)), Ok(Value::Object(b))) = (
        serde_json::from_str::<Value>(a),
        serde_json::from_str::<Value>(b),
    ) else {
        return vec![format!("{a} → {b}")];
    };
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| {
            let show = |v: Option<&Value>| v.map_or("(absent)".to_string(), Value::to_string);
            format!("{k}: {} → {}", show(a.get(k)), show(b.get(k)))
        })
        .collect()
}

#[test]
fn records_match_the_golden_records() {
    let lines: Vec<String> = runs()
        .into_iter()
        .map(|(b, t)| serde_json::to_string(&record(b, t)).expect("a record serialises"))
        .collect();
    let path = golden_path();
    let kept = std::fs::read_to_string(&path).unwrap_or_default();
    let mut kept_lines = kept.lines();
    let kept_header = kept_lines.next().unwrap_or_default().to_string();
    let kept_records: Vec<&str> = kept_lines.collect();
    let kept_version = serde_json::from_str::<Value>(&kept_header)
        .ok()
        .and_then(|v| v["numerics_version"].as_u64());
    let moved: Vec<String> = lines
        .iter()
        .enumerate()
        .filter_map(|(i, line)| {
            let old = kept_records.get(i).copied().unwrap_or("(no record)");
            (old != line).then(|| {
                let r: RunRecord = serde_json::from_str(line).expect("own record");
                format!(
                    "run {i} ({} {} {}): {}",
                    r.benchmark,
                    r.planner,
                    r.target,
                    differences(old, line).join("; ")
                )
            })
        })
        .chain((kept_records.len() > lines.len()).then(|| {
            format!(
                "{} kept records beyond the runs",
                kept_records.len() - lines.len()
            )
        }))
        .collect();
    if std::env::var_os(BLESS).is_some() {
        if !moved.is_empty() && kept_version == Some(u64::from(NUMERICS_VERSION)) {
            panic!(
                "records moved but NUMERICS_VERSION is still {NUMERICS_VERSION}, the version the \
                 golden records were written under: raise it first\n{}",
                moved.join("\n")
            );
        }
        let mut text = header();
        text.push('\n');
        for line in &lines {
            text.push_str(line);
            text.push('\n');
        }
        std::fs::write(&path, text).expect("writing the golden records");
        eprintln!("golden records written: {}", path.display());
        return;
    }
    assert!(
        moved.is_empty(),
        "{} of {} golden records moved (if on purpose: raise NUMERICS_VERSION, rerun with \
         {BLESS}=1 and say in docs/results.md what moved):\n{}",
        moved.len(),
        lines.len(),
        moved.join("\n")
    );
    assert_eq!(
        kept_version,
        Some(u64::from(NUMERICS_VERSION)),
        "the golden records were written under numerics version {kept_version:?}, the code is at \
         {NUMERICS_VERSION}: rerun with {BLESS}=1"
    );
}

#[test]
fn the_results_document_says_what_moved_at_this_numerics_version() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/results.md");
    let text = std::fs::read_to_string(&path).expect("docs/results.md");
    let heading = format!("Numerics version {NUMERICS_VERSION}");
    assert!(
        text.lines()
            .any(|l| l.starts_with('#') && l.trim_start_matches('#').trim().starts_with(&heading)),
        "docs/results.md has no heading \"{heading}\": say there what moved at this version"
    );
}
