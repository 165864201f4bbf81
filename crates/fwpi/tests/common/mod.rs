//! Helpers shared by the integration tests.

use fwpi::{BenchmarkName, FleetTransitions, ProblemSpec, simulate_fleet};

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
    FleetTransitions::from_rows("simulated", &members, &problem).unwrap()
}

/// Asserts that a three-member G has the form w wᵀ + diag κ (κ ≥ 0), as a rank-1 ICM's has: its
/// off-diagonal entries are w_a w_b, so G01 · G12 / G02 = w1², which lies in [0, G11]
/// (G11 = w1² + κ1); a full-rank G need not obey this.
pub fn assert_rank_one_plus_diagonal(g: gp_core::faer::MatRef<'_, f64>) {
    let w1_sq = g[(0, 1)] * g[(1, 2)] / g[(0, 2)];
    assert!(
        (0.0..=g[(1, 1)] * (1.0 + 1e-9)).contains(&w1_sq),
        "G01 · G12 / G02 = {w1_sq}, G11 = {}",
        g[(1, 1)]
    );
}
