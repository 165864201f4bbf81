//! The JSON-lines stepping driver behind `cargo xtask env step NAME --member K`.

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

/// Steps member `member` of the fleet `fleet_name` (`mountain-car`, `cart-pole`, `wind-farm`)
/// once per input line and writes one response line each.
///
/// ```
/// let input = b"{\"state\": [-0.5, 0.0], \"action\": [1.0]}\n" as &[u8];
/// let mut output = Vec::new();
/// envs::step_json_lines("mountain-car", 0, input, &mut output)?;
/// let text = String::from_utf8(output).unwrap();
/// assert!(text.starts_with("{\"next_state\":[-0.49867684"));
/// assert!(text.trim_end().ends_with("\"terminal\":false}"));
/// # Ok::<(), envs::EnvError>(())
/// ```
///
/// Each non-blank input line is `{"state": [...], "action": [...]}`; each produces one output
/// line `{"next_state": [...], "terminal": bool}`, where `terminal` is
/// [`crate::Env::is_terminal`] of the next state. Numbers are written in the shortest form that
/// parses back to the same `f64`, so the output can be compared bit for bit with another
/// simulator. The output is flushed after every line, so the driver can be used interactively
/// through a pipe. The first bad line (not UTF-8, not a request, a state outside the box) stops
/// the driver with an error naming its line number.
pub fn step_json_lines(
    fleet_name: &str,
    member: usize,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<()> {
    let fleet = fleet_by_name(fleet_name)?;
    let env = fleet.member(member)?;
    // Bytes, not `lines()`: a line that is not UTF-8 is refused by its number, not as the
    // reader's anonymous "stream did not contain valid UTF-8"; and a line is read up to
    // MAX_LINE_BYTES, never held whole (`/dev/zero` is one endless line).
    let mut input = input;
    let mut bytes = Vec::new();
    let mut number = 0;
    loop {
        bytes.clear();
        let read = (&mut input)
            .take(MAX_LINE_BYTES + 1)
            .read_until(b'\n', &mut bytes)?;
        if read == 0 {
            break;
        }
        number += 1;
        if bytes.last() == Some(&b'\n') {
            bytes.pop();
        } else if bytes.len() as u64 > MAX_LINE_BYTES {
            return Err(EnvError::LineTooLong {
                line: number,
                limit: MAX_LINE_BYTES,
            });
        }
        let line = std::str::from_utf8(&bytes).map_err(|_| EnvError::NotUtf8 { line: number })?;
        if line.trim().is_empty() {
            continue;
        }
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
        let response = StepResponse {
            next_state,
            terminal,
        };
        serde_json::to_writer(&mut output, &response).map_err(|source| EnvError::Json {
            line: number,
            source,
        })?;
        output.write_all(b"\n")?;
        output.flush()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_that_is_not_utf8_is_refused_by_its_number() {
        let mut input = b"{\"state\": [-0.5, 0.0], \"action\": [1.0]}\n".to_vec();
        input.extend_from_slice(b"{\"state\": [\xff]}\n");
        let mut output = Vec::new();
        let err = step_json_lines("mountain-car", 0, input.as_slice(), &mut output).unwrap_err();
        assert!(matches!(err, EnvError::NotUtf8 { line: 2 }), "{err}");
        assert_eq!(err.to_string(), "line 2: not valid UTF-8 text");
        // The first line was answered.
        assert_eq!(String::from_utf8(output).unwrap().lines().count(), 1);
    }

    #[test]
    fn an_endless_line_is_refused_by_its_length() {
        let input = std::io::BufReader::new(std::io::repeat(0));
        let err = step_json_lines("mountain-car", 0, input, Vec::new()).unwrap_err();
        assert!(
            matches!(err, EnvError::LineTooLong { line: 1, .. }),
            "{err}"
        );
    }
}
