//! A fleet's transition data: the CSV format of the `fwpi` command line, read into model units.

use std::path::Path;

use envs::Transition;

use crate::error::{FwpiError, Result};

use super::check::ValidProblem;

/// Every member's transitions, in model units, members in the order they first appear.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetTransitions {
    /// Where the data came from (a file name, for messages).
    pub source: String,
    /// Member names.
    pub members: Vec<String>,
    /// One batch per member, in model units.
    pub batches: Vec<Vec<Transition>>,
    /// Transitions whose state or action has an entry outside the spec's box (kept, and worth a
    /// warning: the box is where data are meant to be collected; next states may leave it).
    pub outside_box: usize,
}

/// One member's states, actions and next states, row by row.
pub type MemberColumns = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// One member's transitions in data units, row by row: states, actions and next states.
#[derive(Debug, Clone, Copy)]
pub struct MemberRows<'a> {
    /// The member's name.
    pub name: &'a str,
    /// One state per row.
    pub states: &'a [Vec<f64>],
    /// One action per row.
    pub actions: &'a [Vec<f64>],
    /// One next state per row.
    pub next_states: &'a [Vec<f64>],
}

impl<'a> MemberRows<'a> {
    /// One entry per member from the names and the (states, actions, next states) of each.
    pub fn zip(names: &'a [String], columns: &'a [MemberColumns]) -> Vec<Self> {
        names
            .iter()
            .zip(columns)
            .map(|(name, (s, a, n))| MemberRows {
                name,
                states: s,
                actions: a,
                next_states: n,
            })
            .collect()
    }
}

fn data_error(
    source: &str,
    line: Option<u64>,
    column: Option<&str>,
    message: impl Into<String>,
) -> FwpiError {
    FwpiError::Data {
        source_name: source.to_string(),
        line,
        column: column.map(str::to_string),
        message: message.into(),
    }
}

impl FleetTransitions {
    /// The index of member `name`, which must have at least two transitions (the target's model
    /// needs them).
    pub fn target(&self, name: &str) -> Result<usize> {
        let index = self.members.iter().position(|m| m == name).ok_or_else(|| {
            data_error(
                &self.source,
                None,
                None,
                format!(
                    "no member {name:?} (the members are {})",
                    self.members.join(", ")
                ),
            )
        })?;
        let n = self.batches[index].len();
        if n < 2 {
            return Err(data_error(
                &self.source,
                None,
                None,
                format!("the target {name:?} has {n} transition(s): it needs at least 2"),
            ));
        }
        Ok(index)
    }

    /// Reads the CSV format of the `fwpi` command line (docs/own-fleet.md): a header row with
    /// `member`, then one column per state dimension, per action dimension and per next-state
    /// dimension (`next_<state name>`), in any order, extra columns ignored; one transition per
    /// row, in data units. Errors name the file, the line and the column: a missing column, a
    /// field that is not a finite number, an empty member name, a malformed row.
    pub fn read_csv(path: &Path, problem: &ValidProblem) -> Result<Self> {
        let source = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| FwpiError::io(path, e))?;
        Self::from_reader(std::io::BufReader::new(file), &source, problem)
    }

    /// [`FleetTransitions::read_csv`] from any reader, `source` naming it in messages.
    pub fn from_reader<R: std::io::Read>(
        reader: R,
        source: &str,
        problem: &ValidProblem,
    ) -> Result<Self> {
        let csv_error = |e: csv::Error| {
            let line = e.position().map(|p| p.line());
            data_error(source, line, None, csv_message(&e))
        };
        let mut csv = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(reader);
        let header = csv.headers().map_err(csv_error)?.clone();
        let spec = problem.spec();
        let column = |name: &str| -> Result<usize> {
            let hits: Vec<usize> = header
                .iter()
                .enumerate()
                .filter(|(_, h)| *h == name)
                .map(|(i, _)| i)
                .collect();
            match hits.as_slice() {
                [i] => Ok(*i),
                [] => Err(data_error(
                    source,
                    Some(1),
                    Some(name),
                    format!(
                        "the header has no column {name:?} (it needs member, {})",
                        needed_columns(problem).join(", ")
                    ),
                )),
                _ => Err(data_error(
                    source,
                    Some(1),
                    Some(name),
                    "the header names this column twice",
                )),
            }
        };
        let member_col = column("member")?;
        // The states', the actions' and the next states' columns, in that order.
        let names = needed_columns(problem);
        let cols = names
            .iter()
            .map(|n| column(n))
            .collect::<Result<Vec<_>>>()?;
        let (ns, na) = (spec.state.len(), spec.action.dims.len());
        let mut members: Vec<String> = Vec::new();
        let mut rows: Vec<MemberColumns> = Vec::new();
        for record in csv.records() {
            let record = record.map_err(csv_error)?;
            let line = record.position().map(|p| p.line());
            let member = record.get(member_col).unwrap_or("");
            if member.is_empty() {
                return Err(data_error(
                    source,
                    line,
                    Some("member"),
                    "the member name is empty",
                ));
            }
            let values = cols
                .iter()
                .zip(&names)
                .map(|(&i, name)| {
                    let text = record.get(i).unwrap_or("");
                    match text.parse::<f64>() {
                        Ok(v) if v.is_finite() => Ok(v),
                        Ok(_) => Err(data_error(
                            source,
                            line,
                            Some(name),
                            format!("{text:?} is not a finite number"),
                        )),
                        Err(_) => Err(data_error(
                            source,
                            line,
                            Some(name),
                            format!("{text:?} is not a number"),
                        )),
                    }
                })
                .collect::<Result<Vec<f64>>>()?;
            let (state, rest) = values.split_at(ns);
            let (action, next) = rest.split_at(na);
            let (state, action, next) = (state.to_vec(), action.to_vec(), next.to_vec());
            let m = match members.iter().position(|x| x == member) {
                Some(m) => m,
                None => {
                    members.push(member.to_string());
                    rows.push(Default::default());
                    members.len() - 1
                }
            };
            rows[m].0.push(state);
            rows[m].1.push(action);
            rows[m].2.push(next);
        }
        if members.is_empty() {
            return Err(data_error(source, None, None, "there are no transitions"));
        }
        Self::from_rows(source, &MemberRows::zip(&members, &rows), problem)
    }

    /// Transitions given member by member in data units (the Python package's arrays): each row
    /// of the right lengths and finite, converted to model units.
    pub fn from_rows(
        source: &str,
        members: &[MemberRows<'_>],
        problem: &ValidProblem,
    ) -> Result<Self> {
        let units = problem.units();
        let spec = problem.spec();
        let mut outside_box = 0;
        let mut names = Vec::with_capacity(members.len());
        let mut batches = Vec::with_capacity(members.len());
        for m in members {
            if names.iter().any(|n| n == m.name) {
                return Err(data_error(
                    source,
                    None,
                    None,
                    format!("member {:?} given twice", m.name),
                ));
            }
            if m.states.len() != m.actions.len() || m.states.len() != m.next_states.len() {
                return Err(data_error(
                    source,
                    None,
                    None,
                    format!(
                        "member {:?}: {} states, {} actions and {} next states (one each per \
                         transition)",
                        m.name,
                        m.states.len(),
                        m.actions.len(),
                        m.next_states.len()
                    ),
                ));
            }
            let mut batch = Vec::with_capacity(m.states.len());
            for (k, ((s, a), n)) in m
                .states
                .iter()
                .zip(m.actions)
                .zip(m.next_states)
                .enumerate()
            {
                let at = |e: FwpiError| {
                    data_error(
                        source,
                        None,
                        None,
                        format!("member {:?}, transition {k}: {e}", m.name),
                    )
                };
                let outside = s
                    .iter()
                    .zip(&spec.state)
                    .any(|(v, d)| *v < d.low || *v > d.high)
                    || a.iter()
                        .zip(&spec.action.dims)
                        .any(|(v, d)| *v < d.low || *v > d.high);
                batch.push(Transition {
                    state: units.state_to_model(s).map_err(at)?,
                    action: units.action_to_model(a).map_err(at)?,
                    next_state: units.state_to_model(n).map_err(at)?,
                });
                outside_box += usize::from(outside);
            }
            names.push(m.name.to_string());
            batches.push(batch);
        }
        Ok(Self {
            source: source.to_string(),
            members: names,
            batches,
            outside_box,
        })
    }
}

/// The column of a state dimension's next value: `next_<name>`.
pub(crate) fn next_column(name: &str) -> String {
    format!("next_{name}")
}

/// The columns a problem's data need, after `member`.
pub fn needed_columns(problem: &ValidProblem) -> Vec<String> {
    let spec = problem.spec();
    spec.state
        .iter()
        .map(|d| d.name.clone())
        .chain(spec.action.dims.iter().map(|d| d.name.clone()))
        .chain(spec.state.iter().map(|d| next_column(&d.name)))
        .collect()
}

fn csv_message(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("the row has {len} fields, the header {expected_len}"),
        csv::ErrorKind::Utf8 { .. } => "the row is not valid UTF-8".into(),
        csv::ErrorKind::Io(io) => format!("reading failed: {io}"),
        _ => e.to_string(),
    }
}
