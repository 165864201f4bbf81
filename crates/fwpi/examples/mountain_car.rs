//! Learns a policy for the mountain-car target from fleet data and prints the rollout.
//!
//! `cargo run --release -p fwpi --example mountain_car [fleet|single|joint|icm|oracle] [seed] [stable|paper]`
//!
//! The default is the fleet target with seed 0 under fwpi's stable planner, which reaches the
//! goal. In the full study the fleet target succeeds in 98% of the seeds 0–49 under the stable
//! planner (seed 7 fails) and in 68% under the paper's planner (seed 0 is one of its failures; see
//! docs/results.md for why).

use fwpi::{Benchmark, Case, Planner, TargetType, run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let target: TargetType = args.next().as_deref().unwrap_or("fleet").parse()?;
    let seed: u64 = args.next().map_or(Ok(0), |s| s.parse())?;
    let planner: Planner = args.next().map_or(Ok(Planner::Stable), |s| s.parse())?;
    let benchmark = match planner {
        Planner::Paper => Benchmark::mountain_car(),
        Planner::Stable => Benchmark::mountain_car().stable(),
    };
    let case = Case {
        benchmark,
        level: None,
    };
    let out = run("example", &case, target, seed)?;
    let r = &out.record;
    println!("mountain car, target type {target}, seed {seed}, {planner} planner");
    println!(
        "  transition models fitted in {:.3} s, policy iteration {:.3} s ({} iterations, converged: {})",
        r.fit_seconds, r.policy_iteration_seconds, r.iterations, r.converged
    );
    if let Some(c) = &r.correlation {
        for (name, m) in ["Δposition", "Δvelocity"].iter().zip(c) {
            println!(
                "  corr(target, ·) for {name}: [{:.3}, {:.3}, {:.3}]",
                m[0][0], m[0][1], m[0][2]
            );
        }
    }
    // Replay the rollout with the learned agent to print it.
    let fleet = case.benchmark.fleet()?;
    let env = fleet.target();
    let mut state = r.start_state.clone();
    println!("  step   position   velocity/0.07   action");
    for t in 0..r.steps {
        let a = out.agent.act_in_model_units(&state)?;
        if t % 10 == 0 || t + 1 == r.steps {
            println!(
                "  {t:4}   {:8.4}   {:13.4}   {:6.2}",
                state[0], state[1], a[0]
            );
        }
        state = env.step(&state, &a)?;
    }
    println!(
        "  {} after {} steps; metric (sum of squared distances to the goal) {:.2}",
        if r.success == Some(true) {
            "reached the goal"
        } else {
            "did not reach the goal"
        },
        r.steps,
        r.metric
    );
    println!("  total wall time {:.3} s", r.seconds);
    Ok(())
}
