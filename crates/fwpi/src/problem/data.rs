//! A fleet's transition data: the CSV format of the `fwpi` command line, read into model units.

use std::path::Path;

use envs::Transition;
use gprl::OutputKind;

use crate::error::{FwpiError, Result};

use super::check::ValidProblem;
use super::spec::next_column;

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
    /// A periodic dimension is never outside: it is taken into its period.
    pub outside_box: usize,
    /// State dimensions whose change is modelled, not declared periodic, whose value jumps by nearly the width of their
    /// box (at least 3/4 of it) in some transitions, with the number of such transitions: the
    /// mark of an angle recorded wrapped, whose model the jumps break.
    pub wrap_jumps: Vec<(String, usize)>,
}

/// One member's transitions in data units, row by row: what `fwpi simulate` writes, the CSV
/// reader reads and the Python package's arrays hold, before conversion to model units.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MemberData {
    /// The member's name.
    pub name: String,
    /// One state per row.
    pub states: Vec<Vec<f64>>,
    /// One action per row.
    pub actions: Vec<Vec<f64>>,
    /// One next state per row.
    pub next_states: Vec<Vec<f64>>,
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
    /// What is worth a warning about the data (none on data collected as the spec says): the
    /// transitions outside the spec's box, and dimensions that look like undeclared angles.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.outside_box > 0 {
            out.push(format!(
                "{}: {} of {} transitions start from a state or take an action outside the \
                 spec's box (they are used; the box is where data are meant to be collected)",
                self.source,
                self.outside_box,
                self.batches.iter().map(Vec::len).sum::<usize>()
            ));
        }
        for (name, count) in &self.wrap_jumps {
            out.push(format!(
                "{}: in {count} transitions state {name:?} jumps by nearly the width of its box: \
                 if it is an angle recorded wrapped, declare it periodic (\"periodic\": true, \
                 the box one period) so that its change is taken the short way round",
                self.source
            ));
        }
        out
    }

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

    /// Writes `members`' transitions (data units) in the CSV format [`read_csv`](Self::read_csv)
    /// reads: the header `member` and [`needed_columns`], then one row per transition, each
    /// number as the shortest decimal that reads back as the same `f64` (so a file read back
    /// holds the very numbers written). A name with a comma or a quote is quoted. An error is
    /// the writer's, or a row whose length does not match the header's.
    ///
    /// ```
    /// use fwpi::{BenchmarkName, FleetTransitions, Planner, ProblemSpec, simulate_fleet};
    /// let problem = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable)?.check()?;
    /// let members = simulate_fleet(BenchmarkName::MountainCar, Some(vec![2, 3, 3]), 0)?;
    /// let mut csv = Vec::new();
    /// FleetTransitions::write_csv(&members, &problem, &mut csv)?;
    /// let text = String::from_utf8(csv)?;
    /// assert!(text.starts_with("member,position,velocity,force,next_position,next_velocity\n"));
    /// assert_eq!(text.lines().count(), 1 + 2 + 3 + 3);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn write_csv<W: std::io::Write>(
        members: &[MemberData],
        problem: &ValidProblem,
        out: W,
    ) -> std::io::Result<()> {
        let mut csv = csv::Writer::from_writer(out);
        let mut header = vec!["member".to_string()];
        header.extend(needed_columns(problem));
        csv.write_record(&header)?;
        let mut record = Vec::with_capacity(header.len());
        for m in members {
            let rows = m.states.iter().zip(&m.actions).zip(&m.next_states);
            for ((s, a), n) in rows {
                record.clear();
                record.push(m.name.clone());
                // Rust prints the shortest decimal that reads back as the same number.
                record.extend(s.iter().chain(a).chain(n).map(f64::to_string));
                csv.write_record(&record)?;
            }
        }
        csv.flush()
    }

    /// Reads the CSV format of the `fwpi` command line (docs/own-fleet.md): a header row with
    /// `member`, then one column per state dimension, per action dimension and per next-state
    /// dimension (`next_<state name>`), in any order, extra columns ignored; one transition per
    /// row, in data units. Errors name the file, the line and the column: a missing column, a
    /// field that is not a finite number, an empty member name, a malformed row.
    pub fn read_csv(path: &Path, problem: &ValidProblem) -> Result<Self> {
        let source = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| FwpiError::io(path, e))?;
        if let Ok(meta) = file.metadata()
            && meta.is_file()
            && meta.len() > crate::MAX_DATA_BYTES
        {
            return Err(data_error(
                &source,
                None,
                None,
                format!(
                    "{} bytes, more than the {} a data file may have (fwpi::MAX_DATA_BYTES)",
                    meta.len(),
                    crate::MAX_DATA_BYTES
                ),
            ));
        }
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
        // Bounded: a parser that buffers a record never holds more than a row can need.
        let reader =
            crate::bounded::Bounded::new(reader, crate::MAX_DATA_BYTES, crate::MAX_LINE_BYTES);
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
        // Member name → index: one lookup per row, whatever the number of members.
        let mut index: std::collections::HashMap<String, usize> = Default::default();
        let mut rows: Vec<MemberData> = Vec::new();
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
                        Ok(v) if v.is_finite() && v.abs() <= MAX_DATA_VALUE => Ok(v),
                        Ok(v) if v.is_finite() => Err(data_error(
                            source,
                            line,
                            Some(name),
                            format!(
                                "{v:e} is too large for a GP fit (its square overflows): at most \
                                 {MAX_DATA_VALUE:e} in magnitude"
                            ),
                        )),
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
            let m = match index.get(member) {
                Some(&m) => m,
                None => {
                    rows.push(MemberData {
                        name: member.to_string(),
                        ..MemberData::default()
                    });
                    index.insert(member.to_string(), rows.len() - 1);
                    rows.len() - 1
                }
            };
            rows[m].states.push(state);
            rows[m].actions.push(action);
            rows[m].next_states.push(next);
        }
        if rows.is_empty() {
            return Err(data_error(source, None, None, "there are no transitions"));
        }
        Self::from_rows(source, &rows, problem)
    }

    /// Transitions given member by member in data units (the Python package's arrays): each row
    /// of the right lengths and finite, converted to model units.
    pub fn from_rows(source: &str, members: &[MemberData], problem: &ValidProblem) -> Result<Self> {
        let units = problem.units();
        let spec = problem.spec();
        let mut outside_box = 0;
        let layout = problem.layout();
        let mut jumps = vec![0usize; spec.state.len()];
        let columns = needed_columns(problem);
        let mut names = Vec::with_capacity(members.len());
        let mut batches = Vec::with_capacity(members.len());
        // A set: one lookup per member, whatever their number.
        let mut seen = std::collections::HashSet::with_capacity(members.len());
        for m in members {
            if !seen.insert(m.name.as_str()) {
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
                .zip(&m.actions)
                .zip(&m.next_states)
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
                let values = s.iter().chain(a.iter()).chain(n.iter());
                if let Some((v, column)) =
                    (values.zip(&columns)).find(|(v, _)| v.is_finite() && v.abs() > MAX_DATA_VALUE)
                {
                    return Err(data_error(
                        source,
                        None,
                        Some(column),
                        format!(
                            "member {:?}, transition {k}: {v:e} is too large for a GP fit (its \
                             square overflows): at most {MAX_DATA_VALUE:e} in magnitude",
                            m.name
                        ),
                    ));
                }
                let outside = s
                    .iter()
                    .zip(&spec.state)
                    .any(|(v, d)| !d.periodic && (*v < d.low || *v > d.high))
                    || a.iter()
                        .zip(&spec.action.dims)
                        .any(|(v, d)| *v < d.low || *v > d.high);
                if s.len() == spec.state.len() && n.len() == spec.state.len() {
                    for (e, d) in spec.state.iter().enumerate() {
                        let delta = d.output == OutputKind::Delta;
                        if delta && !d.periodic && (n[e] - s[e]).abs() >= 0.75 * (d.high - d.low) {
                            jumps[e] += 1;
                        }
                    }
                }
                let mut state = units.state_to_model(s).map_err(at)?;
                let mut next_state = units.state_to_model(n).map_err(at)?;
                layout.wrap(&mut state);
                layout.wrap(&mut next_state);
                batch.push(Transition {
                    state,
                    action: units.action_to_model(a).map_err(at)?,
                    next_state,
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
            wrap_jumps: spec
                .state
                .iter()
                .zip(jumps)
                .filter(|&(_, count)| count > 0)
                .map(|(d, count)| (d.name.clone(), count))
                .collect(),
        })
    }
}

/// Larger data values are refused with their line and column: squared in a kernel or a
/// likelihood they overflow, and the fit would fail without saying which row caused it.
const MAX_DATA_VALUE: f64 = 1e100;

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
