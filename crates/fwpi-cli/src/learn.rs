//! `fwpi learn`: Algorithm 1 on the user's data, the agent saved as an agent file.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use fwpi::{TargetType, learn_from_data};

use crate::common::{DataArgs, Inputs, NoiseArg, write_file};

/// Random draws as [`fwpi::learn_from_data`] makes them.
pub fn run(
    input: &DataArgs,
    target_type: TargetType,
    seed: u64,
    noise: NoiseArg,
    out: &Path,
) -> Result<()> {
    // Before the work: an --out that cannot be written fails now, not after policy iteration.
    fwpi::check_output(out)?;
    let inputs = input.load(|spec| noise.apply(&mut spec.learn.model))?;
    let counts = inputs.member_counts();
    let Inputs {
        problem,
        data,
        target,
    } = inputs;
    note!(
        "learning for {:?} ({target_type} model, {} planner; transitions: {counts}) …",
        data.members[target],
        problem.planner(),
    );
    let clock = Instant::now();
    let agent = learn_from_data(&problem, &data, &input.target, target_type, seed)?;
    let d = &agent.diagnostics;
    let text = serde_json::to_string(&agent.to_saved()?)?;
    write_file(out, &text)?;
    note!(
        "done in {:.1} s (fit {:.1} s, policy iteration {:.1} s): {} iteration(s), {}; agent \
         written to {}",
        clock.elapsed().as_secs_f64(),
        agent.timings.fit_seconds,
        agent.timings.policy_iteration_seconds,
        d.iterations,
        if d.diverged {
            "DIVERGED (the values are not finite: try the stable planner)"
        } else if d.converged {
            "converged"
        } else {
            "stopped at the iteration cap"
        },
        out.display()
    );
    Ok(())
}
