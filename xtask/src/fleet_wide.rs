//! `cargo xtask bench fleet-wide`: every member of a large fleet its own target.
//!
//! A fleet of `members` mountain cars whose engine powers are drawn uniformly within ±`spread`
//! of the paper's target power (1.5 × 10⁻³), each with `samples` transitions of its own drawn
//! uniformly over the sampling box. `fwpi::learn_fleet` learns one agent per member, under the
//! stable planner, with the fleet model (each member borrowing from all the others, or from its
//! nearest few: `--sources`) and with the single model (its own data only); each agent then drives its own car from a start state drawn
//! as the benchmark draws it, and succeeds as the benchmark's runs do (the goal within the
//! step cap). Prints the wall time of each fleet-wide learn and the success counts, and writes
//! OUT/bench/fleet_wide.csv (one row per member and model).

use std::fmt::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use envs::{Env, MountainCar, sample_batch};
use fwpi::{Benchmark, FleetTransitions, ModelKind, ProblemSpec, Sources, learn_fleet, rollout};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The settings of one measurement.
#[derive(Debug, Clone)]
pub struct FleetWideOptions {
    /// Fleet members.
    pub members: usize,
    /// Transitions per member.
    pub samples: usize,
    /// Half-width of the powers' range, relative to the target's power.
    pub spread: f64,
    /// Seed of the powers, the data, the learning and the start states.
    pub seed: u64,
    /// The fleet model's source choices to measure (the single model is measured once).
    pub sources: Vec<Sources>,
}

/// What one member's agent did in its own car.
struct Outcome {
    seconds: f64,
    success: bool,
    steps: usize,
}

/// Runs the measurement, prints the summary and writes OUT/bench/fleet_wide.csv.
pub fn fleet_wide(out: &Path, opts: &FleetWideOptions) -> Result<()> {
    anyhow::ensure!(
        opts.members >= 2 && opts.samples >= 2,
        "a fleet needs at least 2 members of at least 2 transitions"
    );
    anyhow::ensure!(
        opts.spread.is_finite() && (0.0..1.0).contains(&opts.spread),
        "--spread is a fraction of the target's power in [0, 1)"
    );
    let benchmark = Benchmark::mountain_car().stable();
    let problem = ProblemSpec::of(&benchmark)?.check()?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut cars = Vec::with_capacity(opts.members);
    let mut batches = Vec::with_capacity(opts.members);
    for _ in 0..opts.members {
        let factor = 1.0 + opts.spread * (2.0 * rng.random::<f64>() - 1.0);
        let car = MountainCar::new(MountainCar::TARGET_POWER * factor)?;
        batches.push(sample_batch(&car, opts.samples, &mut rng)?);
        cars.push(Arc::new(car));
    }
    let data = FleetTransitions {
        source: "fleet-wide".into(),
        members: (0..opts.members).map(|k| format!("car-{k}")).collect(),
        batches,
        outside_box: 0,
        wrap_jumps: Vec::new(),
    };
    let dir = out.join("bench");
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("fleet_wide.csv");
    let mut csv = String::from("model,sources,member,power,seconds,success,steps\n");
    println!(
        "{} mountain cars, powers within ±{:.0}% of {:e}, {} transitions each, stable planner, \
         {} threads",
        opts.members,
        100.0 * opts.spread,
        MountainCar::TARGET_POWER,
        opts.samples,
        rayon::current_num_threads()
    );
    let runs = (opts.sources.iter().map(|&s| (ModelKind::Fleet, s)))
        .chain([(ModelKind::Single, Sources::All)]);
    for (kind, sources) in runs {
        let clock = Instant::now();
        let agents = learn_fleet(&problem, &data, kind, sources, opts.seed, |_, _| {});
        let wall = clock.elapsed().as_secs_f64();
        let mut outcomes = Vec::with_capacity(agents.len());
        for (k, agent) in agents.into_iter().enumerate() {
            let agent = agent?;
            let car = &cars[k];
            let mut start_rng = ChaCha8Rng::seed_from_u64(opts.seed.wrapping_add(k as u64));
            let start = car.reset(&mut start_rng);
            let episode = rollout(&agent, car.as_ref(), start, benchmark.max_steps)?;
            outcomes.push(Outcome {
                seconds: agent.timings().fit_seconds + agent.timings().policy_iteration_seconds,
                // The mountain car's rule always decides (None is for benchmarks without one).
                success: benchmark
                    .success
                    .of(&episode, benchmark.max_steps)
                    .unwrap_or(false),
                steps: episode.steps(),
            });
        }
        let successes = outcomes.iter().filter(|o| o.success).count();
        let mean_seconds = outcomes.iter().map(|o| o.seconds).sum::<f64>() / outcomes.len() as f64;
        let label = match kind {
            ModelKind::Single => kind.to_string(),
            _ => format!("{kind} ({sources})"),
        };
        println!(
            "{label:<19}: all {} agents in {wall:.1} s wall ({mean_seconds:.2} s per agent \
             on one thread); {successes}/{} reach the goal in their own car",
            outcomes.len(),
            outcomes.len()
        );
        for (k, o) in outcomes.iter().enumerate() {
            writeln!(
                csv,
                "{kind},{sources},car-{k},{},{},{},{}",
                cars[k].power, o.seconds, o.success, o.steps
            )?;
        }
    }
    fwpi::write_atomic(&path, csv.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}
