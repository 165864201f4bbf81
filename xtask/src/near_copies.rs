//! `cargo xtask bench near-copies`: what a near-copy of a source does to the target's model.
//!
//! The paper's mountain-car fleet (target power 1.5 × 10⁻³ with `target` transitions, sources
//! 1.0 × 10⁻³ and 1.0 × 10⁻⁴ with `source` transitions each), then the same fleet with a third
//! source of power 1.05 × 10⁻³ (a near-copy of the first source, its own transitions), then with
//! an exact copy of the first source's transitions, then with three near-copies (1.05, 0.95 and
//! 1.1 × 10⁻³). For each fleet and seed, the target's transition GPs (the stable planner's model
//! settings) under the fleet model with every source, the full-rank ICM, the ICM of rank 1 (one
//! latent shared by the fleet, `model.icm_rank`), the fleet model with the nearest source only
//! (`fwpi::nearest_sources`) and the single model, scored by the RMSE of the predictive mean on `held_out` fresh target transitions,
//! relative to the standard deviation of the held-out outputs, averaged over the output
//! dimensions. Prints the mean over seeds and writes OUT/bench/near_copies.csv.

use std::fmt::Write;
use std::path::Path;

use anyhow::Result;
use envs::{MountainCar, Transition, sample_batch};
use fwpi::{
    Benchmark, FleetTransitions, ModelConfig, ModelKind, ProblemSpec, ValidProblem, fit_dimension,
    nearest_sources,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The settings of one measurement.
#[derive(Debug, Clone)]
pub struct NearCopiesOptions {
    /// Seeds 0..N−1.
    pub seeds: u64,
    /// Target transitions.
    pub target: usize,
    /// Transitions per source.
    pub source: usize,
    /// Fresh target transitions the models are scored on.
    pub held_out: usize,
}

const FLEETS: [&str; 4] = ["paper", "near-copy", "exact-copy", "near-copies-3"];
const MODELS: [&str; 5] = ["fleet", "icm", "icm-rank-1", "fleet-nearest-1", "single"];

/// The relative held-out RMSE of the target's models fitted on `batches` (target first).
fn score(
    problem: &ValidProblem,
    config: &ModelConfig,
    batches: &[Vec<Transition>],
    held_out: &[Transition],
    kind: ModelKind,
    seed: u64,
) -> Result<f64> {
    let layout = problem.layout();
    let config = config.check(layout)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut total = 0.0;
    for e in 0..problem.state_dim() {
        let model = fit_dimension(batches, layout, e, 0, kind, &config, &mut rng)?;
        let (x, y) = layout.training_set(held_out, e)?;
        let p = model.predict(x.as_ref())?;
        let n = y.len() as f64;
        let mean = y.iter().sum::<f64>() / n;
        let sd = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let mse = (p.mean.iter().zip(&y))
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / n;
        total += mse.sqrt() / sd;
    }
    Ok(total / problem.state_dim() as f64)
}

/// Runs the measurement, prints the table and writes OUT/bench/near_copies.csv.
pub fn near_copies(out: &Path, opts: &NearCopiesOptions) -> Result<()> {
    anyhow::ensure!(
        opts.seeds >= 1 && opts.target >= 2 && opts.source >= 2 && opts.held_out >= 2,
        "near-copies needs at least one seed and two transitions of each kind"
    );
    let problem = ProblemSpec::of(&Benchmark::mountain_car().stable())?.check()?;
    let car = |power: f64| MountainCar::new(power);
    let (target, a, b, copy) = (car(1.5e-3)?, car(1.0e-3)?, car(1.0e-4)?, car(1.05e-3)?);
    let (copy2, copy3) = (car(0.95e-3)?, car(1.1e-3)?);
    let config = problem.learn().model.clone();
    let rank_one = ModelConfig {
        icm_rank: Some(1),
        ..config.clone()
    };
    let mut csv = String::from("seed,fleet,model,relative_rmse\n");
    let mut sums = vec![[0.0; MODELS.len()]; FLEETS.len()];
    for seed in 0..opts.seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let t = sample_batch(&target, opts.target, &mut rng)?;
        let sa = sample_batch(&a, opts.source, &mut rng)?;
        let sb = sample_batch(&b, opts.source, &mut rng)?;
        let sc = sample_batch(&copy, opts.source, &mut rng)?;
        let held_out = sample_batch(&target, opts.held_out, &mut rng)?;
        // Drawn after the held-out set, so the first three fleets are those of the measurement
        // without the fourth.
        let sc2 = sample_batch(&copy2, opts.source, &mut rng)?;
        let sc3 = sample_batch(&copy3, opts.source, &mut rng)?;
        let fleets = [
            vec![t.clone(), sa.clone(), sb.clone()],
            vec![t.clone(), sa.clone(), sb.clone(), sc.clone()],
            vec![t.clone(), sa.clone(), sb.clone(), sa.clone()],
            vec![t, sa, sb, sc, sc2, sc3],
        ];
        for (f, batches) in fleets.iter().enumerate() {
            let data = FleetTransitions {
                source: FLEETS[f].into(),
                members: (0..batches.len()).map(|k| format!("m{k}")).collect(),
                batches: batches.clone(),
                outside_box: 0,
                wrap_jumps: Vec::new(),
            };
            let nearest = nearest_sources(&problem, &data, 1, seed)?[0][0];
            for (m, model) in MODELS.iter().enumerate() {
                let fit = |config: &ModelConfig, batches: &[Vec<Transition>], t: ModelKind| {
                    score(&problem, config, batches, &held_out, t, seed)
                };
                let value = match *model {
                    "fleet" => fit(&config, batches, ModelKind::Fleet)?,
                    "icm" => fit(&config, batches, ModelKind::Icm)?,
                    "icm-rank-1" => fit(&rank_one, batches, ModelKind::Icm)?,
                    "fleet-nearest-1" => {
                        let pair = [batches[0].clone(), batches[nearest].clone()];
                        fit(&config, &pair, ModelKind::Fleet)?
                    }
                    _ => fit(&config, batches, ModelKind::Single)?,
                };
                sums[f][m] += value;
                writeln!(csv, "{seed},{},{model},{value}", FLEETS[f])?;
            }
        }
        eprintln!("seed {seed} done");
    }
    println!(
        "relative held-out RMSE of the target's model (mean over {} seeds; target {}, sources \
         {} each)",
        opts.seeds, opts.target, opts.source
    );
    println!(
        "{:<12} {}",
        "fleet",
        MODELS.map(|m| format!("{m:>16}")).join("")
    );
    for (f, row) in sums.iter().enumerate() {
        let cells: Vec<String> = row
            .iter()
            .map(|v| format!("{:>16.4}", v / opts.seeds as f64))
            .collect();
        println!("{:<12} {}", FLEETS[f], cells.join(""));
    }
    let dir = out.join("bench");
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("near_copies.csv");
    fwpi::write_atomic(&path, csv.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}
