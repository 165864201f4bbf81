//! `fwpi simulate`: a built-in fleet's transitions in the CSV format of `fit` and `learn`.

use std::io::Write as _;
use std::path::Path;

use anyhow::Result;
use fwpi::{BenchmarkName, FleetTransitions, Planner, ProblemSpec, simulate_fleet};

use crate::common::write_file;

/// Writes [`fwpi::simulate_fleet`]'s transitions as CSV (to standard output without `out`).
pub fn run(
    name: BenchmarkName,
    samples: Option<Vec<usize>>,
    seed: u64,
    out: Option<&Path>,
) -> Result<()> {
    if let Some(path) = out {
        fwpi::check_output(path)?;
    }
    let members = simulate_fleet(name, samples, seed)?;
    let problem = ProblemSpec::builtin(name, Planner::Stable)?.check()?;
    let mut csv = Vec::new();
    FleetTransitions::write_csv(&members, &problem, &mut csv)?;
    match out {
        Some(path) => write_file(path, std::str::from_utf8(&csv)?),
        None => {
            // A closed pipe (`fwpi simulate … | head`) is an error `main` ends on quietly.
            std::io::stdout().lock().write_all(&csv)?;
            Ok(())
        }
    }
}
