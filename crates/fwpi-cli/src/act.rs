//! `fwpi act`: a learned agent over JSON lines, so that a program in any language can drive it.

use std::io::{BufRead, Write};
use std::path::Path;

use anyhow::{Context, Result};
use fwpi::Agent;
use serde::{Deserialize, Serialize};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    state: Vec<f64>,
}

#[derive(Serialize)]
struct Answer<'a> {
    action: &'a [f64],
}

/// Answers every line of standard input at once. A line that is not a request gets
/// `{"error": "..."}` and the loop goes on (the caller decides); a closed input ends it.
pub fn run(path: &Path) -> Result<()> {
    let agent = Agent::load(path)?;
    let stdin = std::io::stdin();
    let mut out = std::io::stdout().lock();
    for (k, line) in stdin.lock().lines().enumerate() {
        let line = line.context("reading standard input")?;
        if line.trim().is_empty() {
            continue;
        }
        let answer = serde_json::from_str::<Request>(&line)
            .map_err(|e| format!("line {}: {e}", k + 1))
            .and_then(|r| {
                agent
                    .act_on_observation(&r.state)
                    .map_err(|e| format!("line {}: {e}", k + 1))
            });
        let text = match &answer {
            Ok(action) => serde_json::to_string(&Answer { action })?,
            Err(e) => serde_json::json!({ "error": e }).to_string(),
        };
        writeln!(out, "{text}")?;
        out.flush()?;
    }
    Ok(())
}
