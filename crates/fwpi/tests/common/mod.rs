//! Helpers shared by the integration tests.

use fwpi::{BenchmarkName, FleetTransitions, MemberRows, ProblemSpec, simulate_fleet};

/// The built-in fleet `name`'s simulated transitions (`samples` per member, drawn with `seed`)
/// read through `spec`, as `fwpi learn` reads a data file.
pub fn simulated(
    spec: &ProblemSpec,
    name: BenchmarkName,
    samples: Vec<usize>,
    seed: u64,
) -> FleetTransitions {
    let problem = spec.check().unwrap();
    let members = simulate_fleet(name, Some(samples), seed).unwrap();
    let rows: Vec<MemberRows> = members
        .iter()
        .map(|(n, s, a, x)| MemberRows {
            name: n,
            states: s,
            actions: a,
            next_states: x,
        })
        .collect();
    FleetTransitions::from_rows("simulated", &rows, &problem).unwrap()
}
