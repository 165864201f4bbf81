//! `cargo xtask bench runs`: where a run's time goes, per benchmark, planner and target type, on
//! one thread. Prints a markdown table of mean seconds per stage and writes
//! `OUT/bench/run_stages.json` (one row per run type with the per-seed stage times).

use std::path::Path;

use fwpi::{Benchmark, Case, StageSeconds, TargetType, run};
use serde::Serialize;

#[derive(Serialize)]
struct Row {
    benchmark: String,
    planner: fwpi::Planner,
    target: TargetType,
    seeds: Vec<u64>,
    runs: Vec<StageSeconds>,
    mean: StageSeconds,
}

/// The run types timed: each benchmark under the paper's and the stable planner.
fn benchmarks() -> Vec<Benchmark> {
    let paper = [
        Benchmark::mountain_car(),
        Benchmark::cart_pole(),
        Benchmark::wind_farm(),
    ];
    paper
        .iter()
        .flat_map(|b| [b.clone(), b.clone().stable()])
        .collect()
}

fn mean(runs: &[StageSeconds]) -> StageSeconds {
    let n = runs.len().max(1) as f64;
    let sum = |f: fn(&StageSeconds) -> f64| runs.iter().map(f).sum::<f64>() / n;
    StageSeconds {
        sample: sum(|s| s.sample),
        transition_fit: sum(|s| s.transition_fit),
        transition_table: sum(|s| s.transition_table),
        improvement: sum(|s| s.improvement),
        evaluation: sum(|s| s.evaluation),
        value_fit: sum(|s| s.value_fit),
        rollout: sum(|s| s.rollout),
        value_grid: sum(|s| s.value_grid),
        total: sum(|s| s.total),
    }
}

/// The markdown table of mean stage times (milliseconds).
fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| run | seeds | sample | transition fit | table | improvement | evaluation | value-GP fit | rollout | value grid | total |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let m = &r.mean;
        let ms = |s: f64| format!("{:.1}", 1e3 * s);
        out.push_str(&format!(
            "| {} {} {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | **{}** |\n",
            r.benchmark,
            r.planner.name(),
            r.target.name(),
            r.seeds.len(),
            ms(m.sample),
            ms(m.transition_fit),
            ms(m.transition_table),
            ms(m.improvement),
            ms(m.evaluation),
            ms(m.value_fit),
            ms(m.rollout),
            ms(m.value_grid),
            ms(m.total),
        ));
    }
    out
}

/// Times `seeds` runs of every run type whose benchmark name contains `filter`, for each of
/// `targets` (every target type when empty), under
/// `planners`, one after the other on this thread.
pub fn run_stages(
    out: &Path,
    seeds: u64,
    filter: Option<&str>,
    targets: &[TargetType],
    planners: &[fwpi::Planner],
) -> anyhow::Result<()> {
    let targets = if targets.is_empty() {
        &TargetType::ALL[..]
    } else {
        targets
    };
    let mut rows = Vec::new();
    for benchmark in benchmarks() {
        if filter.is_some_and(|f| !benchmark.name.name().contains(f))
            || !planners.contains(&benchmark.planner)
        {
            continue;
        }
        for &target in targets {
            let case = Case {
                benchmark: benchmark.clone(),
                level: None,
            };
            let mut runs = Vec::new();
            for seed in 0..seeds {
                let output = run("bench", &case, target, seed)
                    .map_err(|e| anyhow::anyhow!("{} seed {seed}: {e}", benchmark.name))?;
                runs.push(output.stages);
            }
            let row = Row {
                benchmark: benchmark.name.to_string(),
                planner: benchmark.planner,
                target,
                seeds: (0..seeds).collect(),
                mean: mean(&runs),
                runs,
            };
            crate::note!(
                "{} {} {}: {:.3} s per run",
                row.benchmark,
                row.planner.name(),
                target.name(),
                row.mean.total
            );
            rows.push(row);
        }
    }
    crate::say!("{}", table(&rows));
    let dir = out.join("bench");
    std::fs::create_dir_all(&dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    let path = dir.join("run_stages.json");
    let json = serde_json::to_string_pretty(&rows).map_err(anyhow::Error::from)?;
    fwpi::write_atomic(&path, json.as_bytes())?;
    crate::note!("wrote {}", path.display());
    Ok(())
}
