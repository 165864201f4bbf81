//! The JSON-lines stepping driver behind `cargo xtask env step NAME --member K`.

use crate::Env;
use crate::error::{EnvError, Result, check_finite};
use crate::fleet::fleet_by_name;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Read, Write};

/// Longer input lines are refused (a request of a thousand numbers takes under 30 kB).
const MAX_LINE_BYTES: u64 = 1 << 20;

/// One input line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRequest {
    /// The state to step from.
    pub state: Vec<f64>,
    /// The action to apply.
    pub action: Vec<f64>,
}

/// One output line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepResponse {
    /// The next state.
    pub next_state: Vec<f64>,
    /// Whether the next state is terminal.
    pub terminal: bool,
}

/// Reads one line of `input` without its newline into `line`, holding at most `limit` bytes:
/// `Ok(None)` at the end of the input, `Ok(Some(true))` for a line, `Ok(Some(false))` for a line
/// longer than `limit` (`line` is then empty and the rest of the line has been read and dropped,
/// chunk by chunk, so an endless line such as `/dev/zero` never fills the memory).
///
/// The line protocols (`cargo xtask env step`, `fwpi act`) read their input through it: bytes,
/// not `lines()`, so that a line that is not UTF-8 is answered by its number instead of ending
/// the exchange with the reader's anonymous "stream did not contain valid UTF-8".
pub fn read_line_bounded(
    input: &mut impl BufRead,
    line: &mut Vec<u8>,
    limit: u64,
) -> std::io::Result<Option<bool>> {
    line.clear();
    let n = input.by_ref().take(limit + 1).read_until(b'\n', line)?;
    if n == 0 {
        return Ok(None);
    }
    if line.last() == Some(&b'\n') {
        line.pop();
        return Ok(Some(true));
    }
    if (line.len() as u64) <= limit {
        // The last line, without a newline.
        return Ok(Some(true));
    }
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

/// Steps member `member` of the fleet `fleet_name` (`mountain-car`, `cart-pole`, `wind-farm`,
/// `yaw-row-N`) once per input line and writes one response line each.
///
/// ```
/// let input = b"{\"state\": [-0.5, 0.0], \"action\": [1.0]}\nnot json\n" as &[u8];
/// let mut output = Vec::new();
/// envs::step_json_lines("mountain-car", 0, input, &mut output)?;
/// let text = String::from_utf8(output).unwrap();
/// let lines: Vec<&str> = text.lines().collect();
/// assert!(lines[0].starts_with("{\"next_state\":[-0.49867684"));
/// assert!(lines[0].ends_with("\"terminal\":false}"));
/// assert!(lines[1].starts_with("{\"error\":\"line 2: invalid JSON input"));
/// # Ok::<(), envs::EnvError>(())
/// ```
///
/// Each non-blank input line is `{"state": [...], "action": [...]}`; each produces one output
/// line `{"next_state": [...], "terminal": bool}`, where `terminal` is
/// [`crate::Env::is_terminal`] of the next state. Numbers are written in the shortest form that
/// parses back to the same `f64`, so the output can be compared bit for bit with another
/// simulator. The output is flushed after every line, so the driver can be used interactively
/// through a pipe. A bad line (not UTF-8, longer than 1 MiB, not a request, a state outside the
/// box or of the wrong length, a step that leaves the finite numbers) is answered with
/// `{"error": "line N: …"}` and the exchange goes on. Blank lines are skipped (they count for the
/// line numbers). Only an unknown fleet or member (before any line is read) and a failed read or
/// write (a closed pipe) end it with an error.
pub fn step_json_lines(
    fleet_name: &str,
    member: usize,
    mut input: impl BufRead,
    mut output: impl Write,
) -> Result<()> {
    let fleet = fleet_by_name(fleet_name)?;
    let env = fleet.member(member)?;
    let mut bytes = Vec::new();
    let mut number = 0;
    while let Some(whole) = read_line_bounded(&mut input, &mut bytes, MAX_LINE_BYTES)? {
        number += 1;
        if whole && bytes.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let text = match step_line(env, number, &bytes, whole) {
            // Finite numbers only (checked): serialising cannot fail.
            Ok(response) => serde_json::to_string(&response).map_err(|source| EnvError::Json {
                line: number,
                source,
            })?,
            Err(e) => serde_json::json!({ "error": e.to_string() }).to_string(),
        };
        output.write_all(text.as_bytes())?;
        output.write_all(b"\n")?;
        output.flush()?;
    }
    Ok(())
}

/// The response to line `number` (`whole` is false for a line longer than [`MAX_LINE_BYTES`]);
/// every error names the line.
fn step_line(env: &dyn Env, number: usize, bytes: &[u8], whole: bool) -> Result<StepResponse> {
    if !whole {
        return Err(EnvError::LineTooLong {
            line: number,
            limit: MAX_LINE_BYTES,
        });
    }
    let line = std::str::from_utf8(bytes).map_err(|_| EnvError::NotUtf8 { line: number })?;
    let request: StepRequest = serde_json::from_str(line).map_err(|source| EnvError::Json {
        line: number,
        source,
    })?;
    let in_line = |e: EnvError| EnvError::Line {
        line: number,
        source: Box::new(e),
    };
    if let Some(bounds) = env.state_bounds() {
        let outside = request
            .state
            .iter()
            .zip(&bounds)
            .position(|(v, (lo, hi))| !(lo <= v && v <= hi));
        if let Some(index) = outside {
            return Err(in_line(EnvError::OutsideStateBox {
                env: env.name().to_string(),
                index,
                value: request.state[index],
                low: bounds[index].0,
                high: bounds[index].1,
            }));
        }
    }
    let next_state = env.step(&request.state, &request.action).map_err(in_line)?;
    // No null in the output: a step that leaves the finite numbers is an error.
    check_finite("next state", &next_state).map_err(in_line)?;
    let terminal = env.is_terminal(&next_state);
    Ok(StepResponse {
        next_state,
        terminal,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answers(input: &[u8]) -> Vec<serde_json::Value> {
        let mut output = Vec::new();
        step_json_lines("mountain-car", 0, input, &mut output).unwrap();
        String::from_utf8(output)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    #[test]
    fn a_line_that_is_not_utf8_is_answered_by_its_number_and_the_next_is_read() {
        let ok = b"{\"state\": [-0.5, 0.0], \"action\": [1.0]}\n";
        let mut input = ok.to_vec();
        input.extend_from_slice(b"{\"state\": [\xff]}\n");
        input.extend_from_slice(ok);
        let lines = answers(&input);
        assert_eq!(lines.len(), 3);
        assert!(lines[0]["next_state"].is_array());
        assert_eq!(lines[1]["error"], "line 2: not valid UTF-8 text");
        assert_eq!(lines[2], lines[0]);
    }

    #[test]
    fn an_endless_line_is_answered_by_its_length() {
        let input = std::io::BufReader::new(std::io::Read::take(std::io::repeat(0), 3 << 20));
        let mut output = Vec::new();
        step_json_lines("mountain-car", 0, input, &mut output).unwrap();
        let text = String::from_utf8(output).unwrap();
        assert_eq!(
            text.trim_end(),
            "{\"error\":\"line 1: longer than 1048576 bytes\"}"
        );
    }

    #[test]
    fn a_long_line_is_skipped_to_its_end() {
        let mut input = vec![b'x'; (MAX_LINE_BYTES + 10) as usize];
        input.extend_from_slice(b"\n{\"state\": [-0.5, 0.0], \"action\": [1.0]}");
        let lines = answers(&input);
        assert_eq!(lines.len(), 2);
        assert!(
            lines[0]["error"]
                .as_str()
                .unwrap()
                .starts_with("line 1: longer")
        );
        assert!(lines[1]["next_state"].is_array());
    }
}
