//! `fwpi simulate`: a built-in fleet's transitions in the CSV format of `fit` and `learn`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, bail};
use fwpi::{Benchmark, BenchmarkName, Planner, ProblemSpec};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::common::write_file;

/// The member names of a simulated fleet: `target`, then `source-a`, `source-b`, …
pub fn member_name(m: usize) -> String {
    match m {
        0 => "target".into(),
        _ => format!("source-{}", (b'a' + ((m - 1) % 26) as u8) as char),
    }
}

/// Draws each member's transitions as the benchmark's runs do (uniform states in the sampling
/// box, uniform grid actions, one true step), member by member, from one generator seeded with
/// `seed`, and writes them in data units.
pub fn run(
    name: BenchmarkName,
    samples: Option<Vec<usize>>,
    seed: u64,
    out: Option<&Path>,
) -> Result<()> {
    let mut benchmark = Benchmark::paper(name);
    if let Some(s) = samples {
        let members = benchmark.fleet()?.len();
        if s.len() != members {
            bail!(
                "--samples: the {name} fleet has {members} members, {} counts given",
                s.len()
            );
        }
        benchmark.samples = Some(s);
    }
    let fleet = benchmark.fleet()?;
    let problem = ProblemSpec::builtin(name, Planner::Stable)?.check()?;
    let units = problem.units();
    let spec = problem.spec();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let batches = fleet.sample(&mut rng)?;
    let mut header = vec!["member".to_string()];
    header.extend(spec.state.iter().map(|d| d.name.clone()));
    header.extend(spec.action.dims.iter().map(|d| d.name.clone()));
    header.extend(spec.state.iter().map(|d| format!("next_{}", d.name)));
    let mut text = header.join(",");
    text.push('\n');
    for (m, batch) in batches.iter().enumerate() {
        for t in batch {
            text.push_str(&member_name(m));
            let state = t.state.iter().zip(&units.state).map(|(v, u)| u.to_data(*v));
            let action = t
                .action
                .iter()
                .zip(&units.action)
                .map(|(v, u)| u.to_data(*v));
            let next = t
                .next_state
                .iter()
                .zip(&units.state)
                .map(|(v, u)| u.to_data(*v));
            for v in state.chain(action).chain(next) {
                // Rust prints the shortest decimal that reads back as the same number.
                write!(text, ",{v}")?;
            }
            text.push('\n');
        }
    }
    match out {
        Some(path) => write_file(path, &text),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}
