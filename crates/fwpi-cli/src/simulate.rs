//! `fwpi simulate`: a built-in fleet's transitions in the CSV format of `fit` and `learn`.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use anyhow::Result;
use fwpi::{BenchmarkName, Planner, ProblemSpec, needed_columns, simulate_fleet};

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
    let mut text = format!("member,{}", needed_columns(&problem).join(","));
    text.push('\n');
    for (member, states, actions, next_states) in &members {
        for ((s, a), n) in states.iter().zip(actions).zip(next_states) {
            text.push_str(member);
            for v in s.iter().chain(a).chain(n) {
                // Rust prints the shortest decimal that reads back as the same number.
                write!(text, ",{v}")?;
            }
            text.push('\n');
        }
    }
    match out {
        Some(path) => write_file(path, &text),
        None => {
            // A closed pipe (`fwpi simulate … | head`) is an error `main` ends on quietly.
            std::io::stdout().lock().write_all(text.as_bytes())?;
            Ok(())
        }
    }
}
