//! Transitions of a built-in fleet's simulators in data units: data to try the own-data path on.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{FwpiError, Result};
use crate::experiment::Benchmark;
use crate::names::BenchmarkName;
use crate::planner::Planner;

use super::data::MemberData;
use super::spec::ProblemSpec;

/// The member names of a simulated fleet: `target`, then `source-a`, `source-b`, …
pub fn member_name(m: usize) -> String {
    match m {
        0 => "target".into(),
        _ => format!("source-{}", (b'a' + ((m - 1) % 26) as u8) as char),
    }
}

/// Each member's transitions drawn as the benchmark's runs draw them (uniform states in the
/// sampling box, uniform grid actions, one true step), member by member from one generator
/// seeded with `seed`, in the data units of [`ProblemSpec::builtin`]; `samples` per member,
/// target first (None: the paper's counts).
pub fn simulate_fleet(
    name: BenchmarkName,
    samples: Option<Vec<usize>>,
    seed: u64,
) -> Result<Vec<MemberData>> {
    let mut benchmark = Benchmark::paper(name);
    if let Some(s) = samples {
        let members = benchmark.fleet()?.len();
        if s.len() != members {
            return Err(FwpiError::Invalid(format!(
                "the {name} fleet has {members} members, {} sample counts given",
                s.len()
            )));
        }
        benchmark.samples = Some(s);
    }
    let fleet = benchmark.fleet()?;
    let problem = ProblemSpec::builtin(name, Planner::Stable)?.check()?;
    crate::size::check_samples(
        &fleet.samples,
        2 * problem.state_dim() + problem.action_dim(),
    )?;
    let units = problem.units();
    let to_data = |values: &[f64], dims: &[super::DimUnits]| -> Vec<f64> {
        values
            .iter()
            .zip(dims)
            .map(|(v, u)| u.to_data(*v))
            .collect()
    };
    let batches = fleet.sample(&mut ChaCha8Rng::seed_from_u64(seed))?;
    Ok(batches
        .iter()
        .enumerate()
        .map(|(m, batch)| MemberData {
            name: member_name(m),
            states: batch
                .iter()
                .map(|t| to_data(&t.state, &units.state))
                .collect(),
            actions: batch
                .iter()
                .map(|t| to_data(&t.action, &units.action))
                .collect(),
            next_states: batch
                .iter()
                .map(|t| to_data(&t.next_state, &units.state))
                .collect(),
        })
        .collect())
}
