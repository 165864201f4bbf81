//! `cargo xtask bench fleet-scaling`: log likelihood + gradient of the fleet GP, dense against
//! block, as the fleet grows (N_t = 20 target samples, 50 per source, D = 3). Writes
//! `results/bench/fleet_scaling.json` as a list of {"members", "samples", "dense_seconds",
//! "block_seconds"} (dense is null where one evaluation would take over a minute).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use fleet_coreg::{CoregFactor, FleetData, FleetKernel, SolverKind};
use gp_core::JitterPolicy;
use gp_core::faer::Mat;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

#[derive(Serialize)]
struct Row {
    members: usize,
    samples: usize,
    dense_seconds: Option<f64>,
    block_seconds: f64,
}

fn fleet(members: usize, seed: u64) -> (Arc<FleetData>, FleetKernel) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data = (0..members)
        .map(|m| {
            let n = if m == 0 { 20 } else { 50 };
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

/// Seconds of one evaluation (likelihood and gradient): the best of `reps` timings.
fn time_one(
    data: &Arc<FleetData>,
    kernel: &FleetKernel,
    solver: SolverKind,
    reps: usize,
) -> Result<f64, String> {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let start = Instant::now();
        let f = CoregFactor::new(
            data.clone(),
            0,
            kernel.g(),
            kernel.lengthscales(),
            1e-2,
            solver,
            &JitterPolicy::default(),
        )
        .map_err(|e| e.to_string())?;
        std::hint::black_box((f.log_marginal_likelihood(), f.gradient_parts()));
        best = best.min(start.elapsed().as_secs_f64());
    }
    Ok(best)
}

pub fn fleet_scaling(out_dir: &Path, max_members: usize) -> Result<(), String> {
    let mut rows = Vec::new();
    let mut dense_estimate = 0.0f64;
    let mut last_dense: Option<(usize, f64)> = None;
    for members in [2usize, 3, 4, 8, 16, 32, 64, 128, 256]
        .into_iter()
        .filter(|&m| m <= max_members)
    {
        let (data, kernel) = fleet(members, members as u64);
        let samples = data.total_samples();
        let block = time_one(
            &data,
            &kernel,
            SolverKind::Block,
            if samples < 2000 { 20 } else { 5 },
        )?;
        // Dense costs O(N³): extrapolate from the last measurement and skip beyond a minute.
        if let Some((n, t)) = last_dense {
            dense_estimate = t * (samples as f64 / n as f64).powi(3);
        }
        let dense = if dense_estimate < 60.0 {
            let reps = if dense_estimate < 1.0 { 5 } else { 1 };
            let t = time_one(&data, &kernel, SolverKind::Dense, reps)?;
            last_dense = Some((samples, t));
            Some(t)
        } else {
            None
        };
        eprintln!(
            "members {members:4}  samples {samples:6}  block {:>10.3} ms  dense {}",
            block * 1e3,
            dense.map_or("skipped (over a minute)".into(), |d| format!(
                "{:.3} ms ({:.0}× block)",
                d * 1e3,
                d / block
            ))
        );
        rows.push(Row {
            members,
            samples,
            dense_seconds: dense,
            block_seconds: block,
        });
    }
    let dir = out_dir.join("bench");
    std::fs::create_dir_all(&dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let path = dir.join("fleet_scaling.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("writing {}: {e}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
