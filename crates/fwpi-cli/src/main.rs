//! `fwpi`: fleet-wide policy iteration on your own fleet's transition data.
//!
//! `fwpi spec` prints a problem spec to edit, `fwpi fit` fits the target's transition GPs and
//! shows what it learned from the fleet, `fwpi learn` runs Algorithm 1 and saves an agent, and
//! `fwpi act` answers states with actions over JSON lines. `fwpi simulate` writes transitions of
//! a built-in simulator in the same CSV format, to try the others on. The walk-through is the
//! README's "Your own fleet" section; the formats are in docs/own-fleet.md.

/// `println!` that returns a write error (a closed pipe) instead of panicking.
macro_rules! say {
    ($($arg:tt)*) => {
        crate::common::say(format_args!($($arg)*))?
    };
}

/// `eprintln!` that ignores a closed standard error instead of panicking.
macro_rules! note {
    ($($arg:tt)*) => {
        crate::common::note(format_args!($($arg)*))
    };
}

mod act;
mod common;
mod fit;
mod learn;
mod progress;
mod simulate;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fwpi::{BenchmarkName, ModelKind, Planner};

// GP fits allocate and free large matrices in loops; mimalloc is faster than the system
// allocator on them.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "fwpi",
    version,
    about = "Fleet-wide policy iteration on your own fleet's data"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a built-in problem spec as JSON: the template to edit for your own system.
    Spec {
        /// mountain-car, cart-pole or wind-farm.
        name: BenchmarkName,
        /// The planner the spec configures: stable (fwpi's, the default) or paper.
        #[arg(long, default_value = "stable")]
        planner: Planner,
    },
    /// Fit the target's transition GPs and print, per output dimension, the target's row of
    /// corr(G), the length scales, the noise variance and the log likelihood.
    Fit {
        #[command(flatten)]
        input: common::DataArgs,
        /// fleet, single, joint or icm (`--target-type` is the same flag, as `learn` once
        /// named it).
        #[arg(long, visible_alias = "target-type", default_value = "fleet")]
        model: ModelKind,
        /// The noise variance: `spec` (the spec's model settings, the default, as for
        /// `learn`), `learn`, or a number (model units) to hold.
        #[arg(long, default_value = "spec")]
        noise: common::NoiseArg,
        /// Seed of the fits' random initialisation.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Also write the fitted models (and what is printed) as JSON.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Learn a policy for the target (Algorithm 1) and save the agent.
    Learn {
        #[command(flatten)]
        input: common::DataArgs,
        /// The target's model: fleet, single, joint or icm (as `fit --model`; `--target-type`
        /// is the same flag, by its former name).
        #[arg(long, visible_alias = "target-type", default_value = "fleet")]
        model: ModelKind,
        /// Seed of the support design and the fits' random initialisation.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The noise variance: `spec` (the spec's model settings, the default), `learn`, or a
        /// number (model units) to hold.
        #[arg(long, default_value = "spec")]
        noise: common::NoiseArg,
        /// With `--target all`, each member's sources: `all` (every other member, the
        /// default) or `nearest-K` (the K members whose own GPs predict its transitions best).
        #[arg(long, value_parser = |s: &str| s.parse::<fwpi::Sources>().map_err(|e| e.to_string()))]
        sources: Option<fwpi::Sources>,
        /// Where to write the agent (JSON); with `--target all`, a directory (made if missing)
        /// that receives one agent file per member, OUT/MEMBER.json.
        #[arg(long)]
        out: PathBuf,
    },
    /// Answer JSON lines {"state": [...]} on standard input with {"action": [...]} lines, in the
    /// units of the data the agent learned from, one answer per line, flushed at once.
    Act {
        /// An agent written by `fwpi learn`.
        #[arg(long)]
        agent: PathBuf,
    },
    /// Write transitions of a built-in fleet's simulators as CSV in the data format of `fit`
    /// and `learn` (the data's units: gymnasium's for mountain car and cart-pole).
    Simulate {
        /// mountain-car, cart-pole or wind-farm.
        name: BenchmarkName,
        /// Transitions per member, target first (default: the paper's counts).
        #[arg(long, value_delimiter = ',')]
        samples: Option<Vec<usize>>,
        /// Seed of the draws.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where to write the CSV (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Spec { name, planner } => common::print_spec(name, planner),
        Command::Fit {
            input,
            model,
            noise,
            seed,
            out,
        } => fit::run(&input, model, noise, seed, out.as_deref()),
        Command::Learn {
            input,
            model,
            seed,
            noise,
            sources,
            out,
        } => learn::run(&input, model, sources, seed, noise, &out),
        Command::Act { agent } => act::run(&agent),
        Command::Simulate {
            name,
            samples,
            seed,
            out,
        } => simulate::run(name, samples, seed, out.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader closed the pipe (`fwpi spec … | head`): the end it asked for, quietly.
        Err(e) if closed_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            // Each cause once: most errors print their source already.
            note!("error: {}", fwpi::error_chain(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}

fn closed_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
