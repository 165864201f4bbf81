//! `fwpi learn`: Algorithm 1 on the user's data, the agent saved as an agent file.

use std::path::Path;
use std::time::Instant;

use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Result, bail};
use fwpi::{ModelKind, Sources, learn_fleet, learn_from_data};

use crate::common::{ALL_MEMBERS, DataArgs, Inputs, NoiseArg, write_file};
use crate::progress::FitDisplay;

/// Random draws as [`fwpi::learn_from_data`] makes them.
pub fn run(
    input: &DataArgs,
    target_type: ModelKind,
    sources: Option<Sources>,
    seed: u64,
    noise: NoiseArg,
    out: &Path,
) -> Result<()> {
    if input.target == ALL_MEMBERS {
        return run_all(
            input,
            target_type,
            sources.unwrap_or_default(),
            seed,
            noise,
            out,
        );
    }
    if sources.is_some() {
        bail!("--sources chooses each member's sources with --target {ALL_MEMBERS}");
    }
    // Before the work: an --out that cannot be written fails now, not after policy iteration.
    fwpi::check_output(out)?;
    let display = FitDisplay::new();
    let inputs = input.load(|spec| {
        noise.apply(&mut spec.learn.model);
        spec.learn.model.optimiser.progress = display.hook();
    })?;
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
    display.begin("fitting the transition models");
    display.outputs(crate::common::output_names(&problem));
    let agent = learn_from_data(&problem, &data, &input.target, target_type, seed);
    display.finish();
    let agent = agent?;
    let d = &agent.diagnostics();
    if let Some(derived) = &d.derived {
        note!("{}", derived.summary());
    }
    let text = serde_json::to_string(&agent.to_saved()?)?;
    write_file(out, &text)?;
    note!(
        "done in {:.1} s (fit {:.1} s, policy iteration {:.1} s): {} iteration(s), {}; agent \
         written to {}",
        clock.elapsed().as_secs_f64(),
        agent.timings().fit_seconds,
        agent.timings().policy_iteration_seconds,
        d.iterations,
        outcome(&agent),
        out.display()
    );
    Ok(())
}

fn outcome(agent: &fwpi::Agent) -> &'static str {
    let d = &agent.diagnostics();
    if d.diverged {
        "DIVERGED (the values are not finite: try the stable planner)"
    } else if d.converged {
        "converged"
    } else {
        "stopped at the iteration cap"
    }
}

/// A member name that can be a file name on every system: letters, digits, `-`, `_`, `.`, not
/// starting with a dot.
fn file_name_of(member: &str) -> Option<String> {
    let ok = !member.is_empty()
        && !member.starts_with('.')
        && member
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    ok.then(|| format!("{member}.json"))
}

/// `--target all`: one agent per member, each its own target (`fwpi::learn_fleet`, in
/// parallel over the members), written to `OUT/<member>.json`.
fn run_all(
    input: &DataArgs,
    target_type: ModelKind,
    sources: Sources,
    seed: u64,
    noise: NoiseArg,
    out: &Path,
) -> Result<()> {
    // Before the work: the directory and every member's file name.
    if out.exists() && !out.is_dir() {
        bail!(
            "{}: with --target all, --out is a directory (one agent file per member)",
            out.display()
        );
    }
    let (problem, data) = input.load_fleet(|spec| noise.apply(&mut spec.learn.model))?;
    if data.members.iter().any(|m| m == ALL_MEMBERS) {
        bail!(
            "{}: a member is named {ALL_MEMBERS:?}, so --target {ALL_MEMBERS} is ambiguous: \
             rename the member",
            data.source
        );
    }
    let names = (data.members.iter())
        .map(|m| {
            file_name_of(m).ok_or_else(|| {
                anyhow::anyhow!(
                    "member {m:?} cannot name an agent file (letters, digits, '-', '_' and \
                     '.' only, not starting with '.')"
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if !out.exists() {
        std::fs::create_dir(out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    }
    for name in &names {
        fwpi::check_output(&out.join(name))?;
    }
    let members = data.members.len();
    note!(
        "learning for all {members} members ({target_type} model, {} planner, each its own \
         target, sources: {sources}, in parallel) …",
        problem.planner(),
    );
    let clock = Instant::now();
    let done = AtomicUsize::new(0);
    let agents = learn_fleet(&problem, &data, target_type, sources, seed, |k, agent| {
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        match agent {
            Ok(agent) => note!(
                "[{n}/{members}] {:?}: {} ({:.1} s)",
                data.members[k],
                outcome(agent),
                agent.timings().fit_seconds + agent.timings().policy_iteration_seconds
            ),
            Err(e) => note!(
                "[{n}/{members}] {:?}: failed: {}",
                data.members[k],
                fwpi::error_chain(e)
            ),
        }
    });
    let mut failed = Vec::new();
    for ((member, name), agent) in data.members.iter().zip(&names).zip(agents) {
        match agent {
            Ok(agent) => write_file(&out.join(name), &serde_json::to_string(&agent.to_saved()?)?)?,
            Err(_) => failed.push(member.as_str()),
        }
    }
    note!(
        "done in {:.1} s: {} agent(s) written to {}",
        clock.elapsed().as_secs_f64(),
        members - failed.len(),
        out.display()
    );
    if !failed.is_empty() {
        bail!(
            "{} of {members} member(s) failed: {}",
            failed.len(),
            failed.join(", ")
        );
    }
    Ok(())
}
