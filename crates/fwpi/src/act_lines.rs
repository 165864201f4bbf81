//! The JSON-lines protocol of `fwpi act`: one request `{"state": [...]}` per line in, one
//! answer per line out, so that a program in any language can drive an agent.

use std::io::{BufRead, Read, Write};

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

/// One line of `input` without its newline into `line`: `Ok(None)` at the end of the input,
/// `Ok(Some(false))` for a line longer than [`MAX_REQUEST_BYTES`] (its rest is read and dropped).
fn next_line(input: &mut impl BufRead, line: &mut Vec<u8>) -> std::io::Result<Option<bool>> {
    line.clear();
    let n = input
        .by_ref()
        .take(MAX_REQUEST_BYTES + 1)
        .read_until(b'\n', line)?;
    if n == 0 {
        return Ok(None);
    }
    if line.last() == Some(&b'\n') {
        line.pop();
        return Ok(Some(true));
    }
    if (line.len() as u64) <= MAX_REQUEST_BYTES {
        // The last line, without a newline.
        return Ok(Some(true));
    }
    // Drop the rest of the long line, chunk by chunk.
    loop {
        let buf = input.fill_buf()?;
        if buf.is_empty() {
            break;
        }
        match buf.iter().position(|&b| b == b'\n') {
            Some(i) => {
                input.consume(i + 1);
                break;
            }
            None => {
                let n = buf.len();
                input.consume(n);
            }
        }
    }
    line.clear();
    Ok(Some(false))
}

/// The answer to one request line.
fn answer(agent: &Agent, number: usize, bytes: &[u8], whole: bool) -> String {
    let at = |e: String| format!("line {number}: {e}");
    let action = if !whole {
        Err(at(format!("longer than {MAX_REQUEST_BYTES} bytes")))
    } else {
        std::str::from_utf8(bytes)
            .map_err(|e| at(format!("not valid UTF-8 text ({e})")))
            .and_then(|text| serde_json::from_str::<Request>(text).map_err(|e| at(e.to_string())))
            .and_then(|r| {
                (agent.act_on_observation(&r.state)).map_err(|e| at(crate::error_chain(&e)))
            })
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
    while let Some(whole) = next_line(&mut input, &mut line)? {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_lines_are_cut_and_the_next_line_is_read() {
        let mut text = vec![b'x'; (MAX_REQUEST_BYTES + 10) as usize];
        text.extend_from_slice(b"\nnext\nlast");
        let mut input = text.as_slice();
        let mut line = Vec::new();
        assert_eq!(next_line(&mut input, &mut line).unwrap(), Some(false));
        assert_eq!(next_line(&mut input, &mut line).unwrap(), Some(true));
        assert_eq!(line, b"next");
        assert_eq!(next_line(&mut input, &mut line).unwrap(), Some(true));
        assert_eq!(line, b"last");
        assert_eq!(next_line(&mut input, &mut line).unwrap(), None);
    }
}
