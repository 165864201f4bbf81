//! The error type of every fallible operation in this crate.

/// What went wrong in an environment, a fleet, a wake model or the JSON-lines driver.
///
/// Every variant names the offending quantity, so a message such as
/// `state has dimension 3, mountain-car expects 2` is enough to find the mistake.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// A state vector of the wrong length.
    #[error("state has dimension {got}, {env} expects {expected}")]
    StateDimension {
        /// The environment's name.
        env: String,
        /// The environment's state dimension.
        expected: usize,
        /// The length that was passed.
        got: usize,
    },
    /// An action vector of the wrong length.
    #[error("action has dimension {got}, {env} expects {expected}")]
    ActionDimension {
        /// The environment's name.
        env: String,
        /// The environment's action dimension.
        expected: usize,
        /// The length that was passed.
        got: usize,
    },
    /// A NaN or infinite entry in a state, an action or a yaw vector.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// Which vector ("state", "action", "yaw").
        what: &'static str,
        /// Position of the entry.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A state outside the box the environment's states live in ([`crate::Env::state_bounds`]),
    /// given to the JSON-lines driver: its dynamics are not defined there.
    #[error(
        "state[{index}] = {value:?} is outside {env}'s state box [{low:?}, {high:?}] (the state \
         is in the environment's own units, see `cargo xtask env step --help`)"
    )]
    OutsideStateBox {
        /// Environment name.
        env: String,
        /// Position of the entry.
        index: usize,
        /// The offending value.
        value: f64,
        /// Lower end of that dimension.
        low: f64,
        /// Upper end of that dimension.
        high: f64,
    },
    /// An action that is not an element of the environment's discrete action grid.
    #[error("action {action:?} is not in the action grid of {env} (allowed: {allowed})")]
    ActionNotInGrid {
        /// The environment's name.
        env: String,
        /// The action that was passed.
        action: Vec<f64>,
        /// A description of the allowed actions.
        allowed: String,
    },
    /// A physical or model parameter outside its valid range.
    #[error("invalid parameter {name} = {value}: {requirement}")]
    InvalidParameter {
        /// The parameter's name.
        name: String,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A malformed power/thrust table.
    #[error("invalid power curve: {0}")]
    InvalidPowerCurve(String),
    /// A field of a power/thrust table that is not a number.
    #[error("invalid power curve: line {line}: {field:?}: {source}")]
    PowerCurveNumber {
        /// 1-based line number.
        line: usize,
        /// The field as written.
        field: String,
        /// The parser's error.
        source: std::num::ParseFloatError,
    },
    /// A yaw vector whose length differs from the number of turbines.
    #[error("{got} yaw angles for a row of {expected} turbines")]
    YawCount {
        /// Number of turbines in the row.
        expected: usize,
        /// Number of yaw angles passed.
        got: usize,
    },
    /// A fleet name that is none of `mountain-car`, `cart-pole`, `wind-farm`, `yaw-row-N`.
    #[error(
        "unknown fleet {0:?} (expected mountain-car, cart-pole, wind-farm or yaw-row-N, N = 2…8)"
    )]
    UnknownFleet(String),
    /// A member index beyond the fleet's size.
    #[error("member {member} out of range: fleet {fleet} has {members} members")]
    MemberOutOfRange {
        /// The fleet's name.
        fleet: String,
        /// The index that was asked for.
        member: usize,
        /// Number of members in the fleet.
        members: usize,
    },
    /// A fleet whose per-member sample counts do not match its members.
    #[error("fleet {fleet} has {members} members but {counts} sample counts")]
    SampleCounts {
        /// The fleet's name.
        fleet: String,
        /// Number of members.
        members: usize,
        /// Number of sample counts.
        counts: usize,
    },
    /// A line of the JSON-lines driver that could not be parsed (or its response written).
    #[error("line {line}: invalid JSON input: {source}")]
    Json {
        /// 1-based line number.
        line: usize,
        /// The parser's error.
        source: serde_json::Error,
    },
    /// A batch too large to allocate.
    #[error("a batch of {count} transitions cannot be allocated ({bytes:.3e} bytes)")]
    BatchTooLarge {
        /// Transitions asked for.
        count: usize,
        /// The bytes they would take.
        bytes: f64,
    },
    /// A line of the JSON-lines driver longer than a request can be.
    #[error("line {line}: longer than {limit} bytes")]
    LineTooLong {
        /// 1-based line number.
        line: usize,
        /// The limit.
        limit: u64,
    },
    /// A line of the JSON-lines driver that is not UTF-8 text.
    #[error("line {line}: not valid UTF-8 text")]
    NotUtf8 {
        /// 1-based line number.
        line: usize,
    },
    /// An error of the environment on a given line of the JSON-lines driver.
    #[error("line {line}: {source}")]
    Line {
        /// 1-based line number.
        line: usize,
        /// The underlying error.
        source: Box<EnvError>,
    },
    /// Reading the input or writing the output of the JSON-lines driver failed.
    #[error("i/o error: {0}")]
    Io(#[from] std::io::Error),
}

/// Shorthand for results of this crate.
pub type Result<T, E = EnvError> = std::result::Result<T, E>;

/// Checks that `values` has length `expected` and finite entries (used for states).
pub(crate) fn check_state(env: &str, state: &[f64], expected: usize) -> Result<()> {
    if state.len() != expected {
        return Err(EnvError::StateDimension {
            env: env.to_string(),
            expected,
            got: state.len(),
        });
    }
    check_finite("state", state)
}

/// Checks that `action` has length `expected` and finite entries.
pub(crate) fn check_action(env: &str, action: &[f64], expected: usize) -> Result<()> {
    if action.len() != expected {
        return Err(EnvError::ActionDimension {
            env: env.to_string(),
            expected,
            got: action.len(),
        });
    }
    check_finite("action", action)
}

/// Checks that every entry of `values` is finite.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(EnvError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Builds an [`EnvError::InvalidParameter`] unless `ok` holds.
pub(crate) fn require(ok: bool, name: &str, value: f64, requirement: &'static str) -> Result<()> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(EnvError::InvalidParameter {
            name: name.to_string(),
            value,
            requirement,
        })
    }
}
