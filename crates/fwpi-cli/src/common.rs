//! What the commands share: reading the spec and the data, writing files whole or not at all.

use std::path::{Path, PathBuf};

use std::io::Write;

use anyhow::{Context, Result};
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
    /// The member to learn for (a value of the data's member column); for `learn`, `all`
    /// learns one agent per member, each its own target.
    #[arg(long)]
    pub target: String,
    /// Fit sparse GPs with M inducing inputs (shared by the members, chosen by seeded
    /// k-means++), for long logs: O(N·M²) instead of O(N³) (the spec's
    /// learn.model.approximation; default: the spec's, which in the built-in specs is exact
    /// GPs up to 1,000 rows in one factorisation and 500 inducing inputs above).
    #[arg(long, value_name = "M", conflicts_with = "exact")]
    pub inducing: Option<usize>,
    /// Exact GPs at every size (the spec's learn.model.sparse_above set to null): a fit above
    /// 1,000 rows in one factorisation is otherwise sparse.
    #[arg(long)]
    pub exact: bool,
    /// The sparse approximation with --inducing: vfe (a lower bound on the evidence, the
    /// default) or fitc.
    #[arg(
        long,
        value_name = "METHOD",
        default_value = "vfe",
        requires = "inducing"
    )]
    pub sparse_method: SparseMethodArg,
}

/// `--sparse-method`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SparseMethodArg {
    /// The collapsed variational bound (Titsias 2009).
    Vfe,
    /// The fully independent training conditional (Snelson & Ghahramani 2006).
    Fitc,
}

impl DataArgs {
    /// The command line's change to the spec's model settings: `--inducing`, `--exact`.
    fn apply_sparse(&self, spec: &mut ProblemSpec) {
        if self.exact {
            spec.learn.model.approximation = None;
            spec.learn.model.sparse_above = None;
        }
        if let Some(inducing) = self.inducing {
            spec.learn.model.approximation = Some(fwpi::Approximation {
                inducing,
                method: match self.sparse_method {
                    SparseMethodArg::Vfe => fwpi::gp_core::SparseMethod::Vfe,
                    SparseMethodArg::Fitc => fwpi::gp_core::SparseMethod::Fitc,
                },
                optimise_inducing: false,
            });
        }
    }
}

/// The `--target` of `learn` that means every member.
pub const ALL_MEMBERS: &str = "all";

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
        let (problem, data) = self.load_fleet(edit)?;
        let target = data.target(&self.target)?;
        Ok(Inputs {
            problem,
            data,
            target,
        })
    }

    /// The spec (changed by `edit`) and the data, for a command that learns for every member;
    /// the data's warnings are printed.
    pub fn load_fleet(
        &self,
        edit: impl FnOnce(&mut ProblemSpec),
    ) -> Result<(ValidProblem, FleetTransitions)> {
        let problem = load_problem(&self.spec, |spec| {
            self.apply_sparse(spec);
            edit(spec)
        })?;
        let data = FleetTransitions::read_csv(&self.data, &problem)?;
        for warning in data.warnings() {
            note(format_args!("warning: {warning}"));
        }
        Ok((problem, data))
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

/// Larger spec files are refused unread (a spec of a million grid actions takes about 30 MB).
const MAX_SPEC_BYTES: u64 = 256 << 20;

/// The text of `path`, refused past `limit` bytes (and read no further: `/dev/zero`).
fn read_bounded(path: &Path, limit: u64) -> Result<String> {
    use std::io::Read;
    let file = std::fs::File::open(path).with_context(|| format!("{}", path.display()))?;
    let mut bytes = Vec::new();
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("{}", path.display()))?;
    if bytes.len() as u64 > limit {
        anyhow::bail!(
            "{}: larger than {limit} bytes, more than a problem spec can need",
            path.display()
        );
    }
    String::from_utf8(bytes).with_context(|| format!("{}: not UTF-8 text", path.display()))
}

/// Reads a problem spec, changes it by `edit` (the command line's overrides) and checks it.
pub fn load_problem(path: &Path, edit: impl FnOnce(&mut ProblemSpec)) -> Result<ValidProblem> {
    let text = read_bounded(path, MAX_SPEC_BYTES)?;
    let mut spec: ProblemSpec =
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?;
    edit(&mut spec);
    spec.check().with_context(|| format!("{}", path.display()))
}

/// The noise setting of `fit` and `learn` (`--noise spec|learn|V`, `spec` by default).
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

/// Writes `text` to `path` whole or not at all ([`fwpi::write_atomic`]: a temporary file of a
/// unique name beside it, then a rename; never over a FIFO or a device).
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    Ok(fwpi::write_atomic(path, text.as_bytes())?)
}

/// A line on standard output. A write error (a closed pipe: `fwpi spec … | head`) is returned,
/// and `main` ends quietly on a closed pipe.
pub fn say(args: std::fmt::Arguments<'_>) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_fmt(args)?;
    out.write_all(b"\n")?;
    Ok(())
}

/// A line on standard error (progress and warnings). A closed standard error is ignored: the
/// work goes on and its files are written.
pub fn note(args: std::fmt::Arguments<'_>) {
    let _ = writeln!(std::io::stderr().lock(), "{args}");
}

/// `fwpi spec`.
pub fn print_spec(name: BenchmarkName, planner: Planner) -> Result<()> {
    let spec = ProblemSpec::builtin(name, planner)?;
    say(format_args!(
        "{}",
        pretty_json(&serde_json::to_string_pretty(&spec)?)
    ))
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

/// The transition model's outputs by name: Δname for a state dimension that
/// is predicted as its change, name for one predicted as it is.
pub fn output_names(problem: &fwpi::ValidProblem) -> Vec<String> {
    let spec = problem.spec();
    (spec.state.iter().zip(&problem.layout().kinds))
        .map(|(d, kind)| match kind {
            fwpi::gprl::OutputKind::Delta => format!("Δ{}", d.name),
            fwpi::gprl::OutputKind::Absolute => d.name.clone(),
        })
        .collect()
}
