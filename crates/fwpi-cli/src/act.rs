//! `fwpi act`: a learned agent over JSON lines ([`fwpi::act_json_lines`]), so that a program in
//! any language can drive it.

use std::path::Path;

use anyhow::Result;
use fwpi::Agent;

/// Answers every line of standard input at once. A line that is not a request (not UTF-8, not
/// JSON, a state the agent cannot act on) gets `{"error": "line N: ..."}` and the loop goes on
/// (the caller decides); a closed input ends it, a closed output too (quietly, in `main`).
pub fn run(path: &Path) -> Result<()> {
    let agent = Agent::load(path)?;
    let stdin = std::io::stdin();
    fwpi::act_json_lines(&agent, stdin.lock(), std::io::stdout().lock())?;
    Ok(())
}
