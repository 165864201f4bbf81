//! `cargo xtask bench fleet-scaling`: log likelihood + gradient of the fleet GP, dense against
//! block, as the fleet grows (N_t = 20 target samples, 50 per source, D = 3, M = 2 … 1000), and at
//! the GPy fixture's shape (M = 3 with 20/100/100 samples).
//!
//! The block solver is timed as the optimiser uses it: each evaluation refactorises in the
//! previous one's storage (`block_seconds`); `block_first_seconds` is a factorisation from
//! scratch. The dense solver is timed from scratch and skipped where one evaluation would take
//! over a minute (its N × N matrices need gigabytes from M = 256 on).
//!
//! Speed goals, checked at the end (and failing the command with `--check`):
//! - the fixture shape ≤ 200 µs per evaluation;
//! - M = 1000 ≤ 100 ms, and at most 9× M = 128 (linear: 1000 / 128 = 7.8).
//!
//! The work per source is constant, but M = 128's blocks (about 6.5 MB) stay in the last-level
//! cache between the solver's two passes over the sources and M = 1000's (about 50 MB) do not, so
//! the ratio measures the memory hierarchy as much as the algorithm.
//!
//! Writes `results/bench/fleet_scaling.json`: {"rows": [{"members", "samples", "dense_seconds",
//! "block_seconds", "block_first_seconds"}], "fixture": {…}, "goals": [{"goal", "value",
//! "limit", "met"}]}. Times are the best of several evaluations (wall clock: other processes
//! only ever make an evaluation slower).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use fleet_coreg::{CoregFactor, FleetData, FleetKernel, SolverKind};
use gp_core::JitterPolicy;
use gp_core::faer::Mat;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// The fleet sizes timed.
const MEMBERS: [usize; 11] = [2, 3, 4, 8, 16, 32, 64, 128, 256, 512, 1000];
/// Noise variance of the timed factorisations (well conditioned: no jitter).
const NOISE: f64 = 1e-2;

#[derive(Serialize)]
struct Row {
    members: usize,
    samples: usize,
    dense_seconds: Option<f64>,
    block_seconds: f64,
    block_first_seconds: f64,
}

#[derive(Serialize)]
struct Goal {
    goal: String,
    value: f64,
    limit: f64,
    met: bool,
}

#[derive(Serialize)]
struct Report {
    rows: Vec<Row>,
    fixture: Row,
    goals: Vec<Goal>,
}

/// Samples per member: the target first (member 0).
fn fleet(sizes: &[usize], seed: u64) -> (Arc<FleetData>, FleetKernel) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let members = sizes.len();
    let data = sizes
        .iter()
        .enumerate()
        .map(|(m, &n)| {
            let x = Mat::from_fn(n, 3, |_, _| rng.random::<f64>() * 2.0 - 1.0);
            let y = (0..n)
                .map(|i| (1.0 + 0.05 * m as f64) * (2.0 * x[(i, 0)]).sin() + x[(i, 1)] * x[(i, 2)])
                .collect();
            (x, y)
        })
        .collect();
    let kernel = FleetKernel::new(
        members,
        0,
        (0..members - 1).map(|k| 0.5 + 0.001 * k as f64).collect(),
        vec![0.8; members - 1],
        &vec![0.3; members],
        vec![0.7, 0.9, 1.3],
    )
    .expect("valid benchmark kernel");
    (
        Arc::new(FleetData::new(data).expect("valid benchmark data")),
        kernel,
    )
}

/// The sample counts of a fleet of `members`: 20 for the target, 50 per source.
fn scaling_sizes(members: usize) -> Vec<usize> {
    std::iter::once(20)
        .chain(std::iter::repeat_n(50, members - 1))
        .collect()
}

fn new_factor(
    data: &Arc<FleetData>,
    kernel: &FleetKernel,
    solver: SolverKind,
) -> anyhow::Result<CoregFactor> {
    CoregFactor::new(
        data.clone(),
        0,
        kernel.arrowhead(),
        kernel.lengthscales(),
        NOISE,
        solver,
        &JitterPolicy::default(),
    )
    .map_err(anyhow::Error::from)
}

/// Likelihood and gradient of a factor, as the optimiser's objective computes them.
fn evaluate(f: &CoregFactor, kernel: &FleetKernel) -> anyhow::Result<()> {
    let parts = f.gradient_parts().map_err(anyhow::Error::from)?;
    std::hint::black_box((
        f.log_marginal_likelihood(),
        kernel.g_gradient(&parts.block_sums),
        parts,
    ));
    Ok(())
}

/// Seconds of one evaluation from scratch: the best of `reps`.
fn time_fresh(
    data: &Arc<FleetData>,
    kernel: &FleetKernel,
    solver: SolverKind,
    reps: usize,
) -> anyhow::Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let start = Instant::now();
        let f = new_factor(data, kernel, solver)?;
        evaluate(&f, kernel)?;
        best = best.min(start.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// Seconds of one optimiser-style block evaluation (refactorised in the previous one's storage):
/// the best of `reps`, after one warm-up evaluation.
fn time_reused(data: &Arc<FleetData>, kernel: &FleetKernel, reps: usize) -> anyhow::Result<f64> {
    let mut f = new_factor(data, kernel, SolverKind::Block)?;
    evaluate(&f, kernel)?;
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let start = Instant::now();
        f = f
            .refactor(
                kernel.arrowhead(),
                kernel.lengthscales(),
                NOISE,
                &JitterPolicy::default(),
            )
            .map_err(anyhow::Error::from)?;
        evaluate(&f, kernel)?;
        best = best.min(start.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// Repetitions for a block timing: about a second in all, between 10 and 2000 (the best of
/// fewer than 10 large-fleet evaluations still carries the noise of a busy machine).
fn block_reps(samples: usize) -> usize {
    (200_000 / samples.max(1)).clamp(10, 2000)
}

fn ms(seconds: f64) -> String {
    format!("{:.3} ms", seconds * 1e3)
}

pub fn fleet_scaling(out_dir: &Path, max_members: usize, check: bool) -> anyhow::Result<()> {
    let mut rows = Vec::new();
    let mut dense_estimate = 0.0f64;
    let mut last_dense: Option<(usize, f64)> = None;
    for members in MEMBERS.into_iter().filter(|&m| m <= max_members) {
        let (data, kernel) = fleet(&scaling_sizes(members), members as u64);
        let samples = data.total_samples();
        let reps = block_reps(samples);
        let block = time_reused(&data, &kernel, reps)?;
        let block_first = time_fresh(&data, &kernel, SolverKind::Block, reps.min(20))?;
        // Dense costs O(N³): extrapolate from the last measurement and skip beyond a minute.
        if let Some((n, t)) = last_dense {
            dense_estimate = t * (samples as f64 / n as f64).powi(3);
        }
        let dense = if dense_estimate < 60.0 {
            let reps = if dense_estimate < 1.0 { 5 } else { 1 };
            let t = time_fresh(&data, &kernel, SolverKind::Dense, reps)?;
            last_dense = Some((samples, t));
            Some(t)
        } else {
            None
        };
        crate::note!(
            "members {members:5}  samples {samples:6}  block {:>11}  (from scratch {:>11})  dense {}",
            ms(block),
            ms(block_first),
            dense.map_or(
                format!("skipped (estimated {:.0} s, over a minute)", dense_estimate),
                |d| format!("{} ({:.0}× block)", ms(d), d / block)
            )
        );
        rows.push(Row {
            members,
            samples,
            dense_seconds: dense,
            block_seconds: block,
            block_first_seconds: block_first,
        });
    }

    let (data, kernel) = fleet(&[20, 100, 100], 1);
    let samples = data.total_samples();
    let fixture = Row {
        members: 3,
        samples,
        dense_seconds: Some(time_fresh(&data, &kernel, SolverKind::Dense, 200)?),
        block_seconds: time_reused(&data, &kernel, 2000)?,
        block_first_seconds: time_fresh(&data, &kernel, SolverKind::Block, 2000)?,
    };
    crate::note!(
        "fixture shape (M = 3, 20/100/100): block {:.1} µs  (from scratch {:.1} µs)  dense {:.1} µs",
        fixture.block_seconds * 1e6,
        fixture.block_first_seconds * 1e6,
        fixture.dense_seconds.unwrap_or(f64::NAN) * 1e6
    );

    let mut goals = vec![Goal {
        goal: "fixture shape, block, seconds per evaluation".into(),
        value: fixture.block_seconds,
        limit: 200e-6,
        met: fixture.block_seconds <= 200e-6,
    }];
    let block_at = |m: usize| {
        rows.iter()
            .find(|r| r.members == m)
            .map(|r| r.block_seconds)
    };
    if let Some(t1000) = block_at(1000) {
        goals.push(Goal {
            goal: "M = 1000, block, seconds per evaluation".into(),
            value: t1000,
            limit: 0.1,
            met: t1000 <= 0.1,
        });
        if let Some(t128) = block_at(128) {
            let ratio = t1000 / t128;
            goals.push(Goal {
                goal: "M = 1000 against M = 128, block (linear: 7.8)".into(),
                value: ratio,
                limit: 9.0,
                met: ratio <= 9.0,
            });
        }
    }
    for g in &goals {
        crate::note!(
            "goal {}: {:.4e} (limit {:.4e}) {}",
            g.goal,
            g.value,
            g.limit,
            if g.met { "met" } else { "MISSED" }
        );
    }

    let dir = out_dir.join("bench");
    std::fs::create_dir_all(&dir)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let path = dir.join("fleet_scaling.json");
    let missed = goals.iter().filter(|g| !g.met).count();
    let report = Report {
        rows,
        fixture,
        goals,
    };
    fwpi::write_atomic(
        &path,
        serde_json::to_string_pretty(&report)
            .map_err(anyhow::Error::from)?
            .as_bytes(),
    )?;
    crate::note!("wrote {}", path.display());
    if check && missed > 0 {
        return Err(anyhow::anyhow!("{missed} speed goal(s) missed"));
    }
    Ok(())
}
