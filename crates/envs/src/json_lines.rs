//! The JSON-lines stepping driver behind `cargo xtask env step NAME --member K`.

use crate::error::{EnvError, Result, check_finite};
use crate::fleet::fleet_by_name;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};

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
/// through a pipe. The first bad line stops the driver with an error naming its line number.
pub fn step_json_lines(
    fleet_name: &str,
    member: usize,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<()> {
    let fleet = fleet_by_name(fleet_name)?;
    let env = fleet.member(member)?;
    for (n, line) in input.lines().enumerate() {
        let line = line?;
        let number = n + 1;
        if line.trim().is_empty() {
            continue;
        }
        let request: StepRequest =
            serde_json::from_str(&line).map_err(|source| EnvError::Json {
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
