//! What the commands share: reading the spec and the data, writing files whole or not at all.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use fwpi::{BenchmarkName, FleetTransitions, Planner, ProblemSpec, ValidProblem};

/// The inputs of `fit` and `learn`.
#[derive(clap::Args)]
pub struct DataArgs {
    /// The fleet's transitions (CSV: member, the state and action columns, next_NAME per state).
    #[arg(long)]
    pub data: PathBuf,
    /// The problem spec (JSON, as `fwpi spec` prints it).
    #[arg(long)]
    pub spec: PathBuf,
    /// The member to learn for (a value of the data's member column).
    #[arg(long)]
    pub target: String,
}

/// The problem, the data and the target's index, checked in that order; nothing is written
/// before all three are valid.
pub struct Inputs {
    pub problem: ValidProblem,
    pub data: FleetTransitions,
    pub target: usize,
}

impl DataArgs {
    /// The spec (changed by `edit` before it is checked), then the data, then the target.
    pub fn load(&self, edit: impl FnOnce(&mut ProblemSpec)) -> Result<Inputs> {
        let problem = load_problem(&self.spec, edit)?;
        let data = FleetTransitions::read_csv(&self.data, &problem)?;
        let target = data.target(&self.target)?;
        if data.outside_box > 0 {
            eprintln!(
                "warning: {}: {} of {} transitions start from a state or take an action outside \
                 the spec's box (they are used; the box is where data are meant to be collected)",
                self.data.display(),
                data.outside_box,
                data.batches.iter().map(Vec::len).sum::<usize>()
            );
        }
        Ok(Inputs {
            problem,
            data,
            target,
        })
    }
}

impl Inputs {
    /// "name count" per member, for messages.
    pub fn member_counts(&self) -> String {
        let counts: Vec<String> = (self.data.members.iter())
            .zip(&self.data.batches)
            .map(|(m, b)| format!("{m} {}", b.len()))
            .collect();
        counts.join(", ")
    }
}

/// Reads a problem spec, changes it by `edit` (the command line's overrides) and checks it.
pub fn load_problem(path: &Path, edit: impl FnOnce(&mut ProblemSpec)) -> Result<ValidProblem> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let mut spec: ProblemSpec =
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?;
    edit(&mut spec);
    spec.check().with_context(|| format!("{}", path.display()))
}

/// The noise setting of `learn`.
#[derive(Clone, Copy, Debug)]
pub enum NoiseArg {
    /// The spec's model settings.
    Spec,
    /// Learned.
    Learn,
    /// Held at this variance.
    Fixed(f64),
}

impl std::str::FromStr for NoiseArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "spec" => Ok(NoiseArg::Spec),
            "learn" => Ok(NoiseArg::Learn),
            _ => parse_noise(s).map(NoiseArg::Fixed),
        }
    }
}

/// A noise variance given on the command line: finite and ≥ 0.
pub fn parse_noise(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "{s:?}: the noise variance must be `spec`, `learn` or a finite number ≥ 0"
        )),
    }
}

impl NoiseArg {
    /// Applies the setting to a model configuration.
    pub fn apply(self, model: &mut fwpi::ModelConfig) {
        match self {
            NoiseArg::Spec => {}
            NoiseArg::Learn => model.learn_noise = true,
            NoiseArg::Fixed(v) => {
                model.learn_noise = false;
                model.noise_variance = v;
            }
        }
    }
}

/// Writes `text` to `path` whole or not at all (a temporary file beside it, then a rename).
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    let Some(name) = path.file_name() else {
        bail!("{}: not a file name", path.display());
    };
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    std::fs::write(&tmp, text).with_context(|| format!("{}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}", path.display()))
}

/// `fwpi spec`.
pub fn print_spec(name: BenchmarkName, planner: Planner) -> Result<()> {
    let spec = ProblemSpec::builtin(name, planner)?;
    println!("{}", pretty_json(&serde_json::to_string_pretty(&spec)?));
    Ok(())
}

/// serde_json's indented JSON with every list of numbers (and list of such lists) on one line,
/// so that a spec's action grid and boxes read as rows instead of one number per line.
pub fn pretty_json(indented: &str) -> String {
    let lines: Vec<&str> = indented.lines().collect();
    let numeric = |l: &str| {
        l.trim()
            .chars()
            .all(|c| c.is_ascii_digit() || "[],.-+eE".contains(c))
            || l.trim().trim_end_matches(',') == "null"
    };
    let mut out = Vec::with_capacity(lines.len());
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if line.ends_with('[') {
            // The line that closes this list.
            let mut depth = 0i32;
            let mut close = None;
            for (k, l) in lines.iter().enumerate().skip(i) {
                depth += l.matches('[').count() as i32 - l.matches(']').count() as i32;
                if depth == 0 {
                    close = Some(k);
                    break;
                }
            }
            if let Some(j) = close
                && j > i
                && lines[i + 1..j].iter().all(|l| numeric(l))
            {
                let inner: Vec<&str> = lines[i + 1..j].iter().map(|l| l.trim()).collect();
                let inner = inner.join(" ").replace("[ ", "[").replace(" ]", "]");
                let tail = lines[j].trim_start().trim_start_matches(']');
                out.push(format!("{line}{inner}]{tail}"));
                i = j + 1;
                continue;
            }
        }
        out.push(line.to_string());
        i += 1;
    }
    out.join("\n")
}
