//! The JSON-lines protocol of `fwpi act`: one request `{"state": [...]}` per line in, one
//! answer per line out, so that a program in any language can drive an agent.

use std::io::{BufRead, Write};

use serde::{Deserialize, Serialize};

use crate::agent::Agent;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    state: Vec<f64>,
}

#[derive(Serialize)]
struct Answer<'a> {
    action: &'a [f64],
}

/// Longer request lines are answered with an error (and skipped to their end) instead of being
/// held in memory: a state of a thousand numbers takes under 30 kB.
pub const MAX_REQUEST_BYTES: u64 = 1 << 20;

/// The answer to one request line.
fn answer(agent: &Agent, number: usize, bytes: &[u8], whole: bool) -> String {
    let at = |e: String| format!("line {number}: {e}");
    let action = if !whole {
        Err(at(format!("longer than {MAX_REQUEST_BYTES} bytes")))
    } else {
        std::str::from_utf8(bytes)
            .map_err(|e| at(format!("not valid UTF-8 text ({e})")))
            .and_then(|text| serde_json::from_str::<Request>(text).map_err(|e| at(e.to_string())))
            .and_then(|r| (agent.act(&r.state)).map_err(|e| at(crate::error_chain(&e))))
    };
    match &action {
        // Finite numbers (the agent's actions are grid actions): serialising cannot fail.
        Ok(action) => serde_json::to_string(&Answer { action })
            .unwrap_or_else(|e| serde_json::json!({ "error": at(e.to_string()) }).to_string()),
        Err(e) => serde_json::json!({ "error": e }).to_string(),
    }
}

/// Answers every line of `input` on `output`, flushed line by line: `{"action": [...]}` in the
/// data's units, or `{"error": "line N: ..."}` for a line that is not a request (not UTF-8 text,
/// not JSON, longer than [`MAX_REQUEST_BYTES`], a state the agent cannot act on), after which
/// the exchange goes on. Blank lines are skipped (they count for the line numbers). Ends at the
/// end of `input`, or with the error of a failed read or write (a closed pipe).
pub fn act_json_lines(
    agent: &Agent,
    mut input: impl BufRead,
    mut output: impl Write,
) -> std::io::Result<()> {
    let mut line = Vec::new();
    let mut number = 0;
    while let Some(whole) = envs::read_line_bounded(&mut input, &mut line, MAX_REQUEST_BYTES)? {
        number += 1;
        if whole && line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let text = answer(agent, number, &line, whole);
        writeln!(output, "{text}")?;
        output.flush()?;
    }
    Ok(())
}
