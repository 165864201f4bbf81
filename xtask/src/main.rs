//! `cargo xtask`: the command line over the [`xtask`] library's modules.

use std::io::{BufReader, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};

use xtask::{
    bench, cluster, fleet_wide, gp, large_data, near_copies, report, reproduce, run_stages,
};

// GP fits allocate and free large matrices in tight loops; mimalloc is measured ~30% faster
// than glibc's allocator on them (the value-GP likelihood at 200 support points).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(name = "cargo xtask", about = "fwpi's task runner", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// GP conformance commands (JSON in, JSON out; the schema is docs/gp-json.md).
    Gp {
        #[command(subcommand)]
        command: GpCommand,
    },
    /// Environment commands.
    Env {
        #[command(subcommand)]
        command: EnvCommand,
    },
    /// Run every experiment of the paper and its supplement; write results, figures, a report.
    Reproduce {
        /// Run only this experiment (repeatable): mountain-car, cart-pole,
        /// cart-pole-no-termination, wind-farm, sensitivity, icm, oracle, sample-efficiency;
        /// under the stable planner each is NAME-stable. Outside the default study, run only
        /// when named: wind-farm-rows and long-logs (stable planner only).
        #[arg(long = "experiment")]
        experiments: Vec<String>,
        /// The planners to run the experiments under: paper (GP policy iteration as the paper
        /// has it), stable (fwpi's stable planner, experiments named NAME-stable) or both.
        #[arg(long, default_value = "both")]
        planner: String,
        /// Seeds 0..N−1 for every case and target type (default: 50).
        #[arg(long)]
        runs: Option<usize>,
        /// A small study that finishes in about a minute, for a first look (default output:
        /// results-quick/).
        #[arg(long)]
        quick: bool,
        /// Experiments from a JSON file (a list of fwpi::Experiment) instead of the built-in ones.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output directory (default: results/, or results-quick/ with --quick).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores; the results do not depend on it).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only every N-th run starting at I, 0 ≤ I < N (e.g. task I of a Slurm array of N
        /// tasks, see docs/cluster.md); merge the shards with `cargo xtask report`.
        #[arg(long)]
        shard: Option<String>,
        /// No progress bar or progress lines.
        #[arg(long)]
        quiet: bool,
        /// Seconds between the plain progress lines printed when standard error is not a
        /// terminal (a batch job's log); on a terminal a progress bar is drawn instead.
        #[arg(long, default_value_t = 10.0)]
        progress_interval: f64,
        /// Print the experiments that would run as a `--config` file (JSON) and run nothing.
        #[arg(long)]
        print_config: bool,
    },
    /// Rebuild summary.json, report.md and figures/ from the runs recorded in OUT (merging the
    /// shards' runs files).
    Report {
        /// Output directory of the study.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Skip the value-function contour figures (they recompute the best runs).
        #[arg(long)]
        no_value_contours: bool,
    },
    /// Check the Slurm job array of docs/cluster.md for real: run a small study unsharded and as
    /// an array of shards with a dependent merge job, and compare the records (needs a running
    /// Slurm, e.g. `sudo scripts/slurm-single-node.sh start`; takes minutes).
    ClusterCheck {
        /// Shards (array tasks).
        #[arg(long, default_value_t = 3)]
        shards: usize,
        /// CPUs per array task (each task runs with --jobs this many).
        #[arg(long, default_value_t = 1)]
        cpus_per_task: usize,
        /// Experiments of the quick study to run (repeatable, as for reproduce; default: all).
        #[arg(long = "experiment")]
        experiments: Vec<String>,
        /// The planners, as for reproduce: paper, stable or both.
        #[arg(long, default_value = "both")]
        planner: String,
        /// Seeds 0..N−1 for every case and target type (default: the quick study's two).
        #[arg(long)]
        runs: Option<usize>,
        /// Working directory, on a file system the nodes share (relative: to the repository).
        #[arg(long, default_value = "target/cluster-check")]
        dir: PathBuf,
        /// Minutes to wait for the array and the merge job before cancelling them.
        #[arg(long, default_value_t = 30)]
        timeout_minutes: u64,
        /// A finished study's results directory (e.g. the full default study) whose wall time
        /// on 1–16 nodes to project from the shards' measured efficiency (docs/cluster.md).
        #[arg(long)]
        project: Option<PathBuf>,
        /// Cores per node in the projection.
        #[arg(long, default_value_t = 2)]
        project_cores: usize,
    },
    /// Benchmarks that write their results under `results/bench/`.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Fleet GP likelihood + gradient, dense against block, for growing fleets.
    FleetScaling {
        /// Output directory (the JSON goes to OUT/bench/fleet_scaling.json).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Largest fleet to time.
        #[arg(long, default_value_t = 1000)]
        max_members: usize,
        /// Fail when a speed goal is missed.
        #[arg(long)]
        check: bool,
    },
    /// Wall seconds of repeated fits of a `gp fit` input in this process (JSON on standard
    /// output): the Rust side of the Python binding's overhead benchmark
    /// (crates/fwpi-py/bench/binding_overhead.py).
    Regression {
        /// A `gp fit` input (docs/gp-json.md).
        file: PathBuf,
        /// Fits to time.
        #[arg(long, default_value_t = 20)]
        reps: usize,
    },
    /// Where a run's time goes: mean seconds per stage for each benchmark under both planners,
    /// fleet and single targets, one run after the other on one thread.
    Runs {
        /// Output directory (the JSON goes to OUT/bench/run_stages.json).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Seeds 0..N−1 per run type.
        #[arg(long, default_value_t = 5)]
        seeds: u64,
        /// Only run types whose benchmark name contains this (e.g. mountain-car).
        #[arg(long)]
        only: Option<String>,
        /// Target types to time, comma-separated (fleet, single, joint, icm, oracle), or all.
        #[arg(long, default_value = "fleet,single")]
        targets: String,
        /// The planners: paper, stable or both.
        #[arg(long, default_value = "both")]
        planner: String,
    },
    /// Every member of a large fleet of mountain cars its own target (`fwpi learn --target
    /// all`): the wall time of all agents, fleet and single models, and each agent's success in
    /// its own car.
    FleetWide {
        /// Output directory (the CSV goes to OUT/bench/fleet_wide.csv).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Fleet members.
        #[arg(long, default_value_t = 100)]
        members: usize,
        /// Transitions per member.
        #[arg(long, default_value_t = 20)]
        samples: usize,
        /// Engine powers uniform within ± this fraction of the target's.
        #[arg(long, default_value_t = 0.2)]
        spread: f64,
        /// Seed of the powers, data, learning and start states.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The fleet model's sources to measure, comma-separated: all, nearest-K.
        #[arg(long, value_delimiter = ',', default_value = "all",
              value_parser = |s: &str| s.parse::<fwpi::Sources>().map_err(|e| e.to_string()))]
        sources: Vec<fwpi::Sources>,
    },
    /// What a near-copy of a source does to the target's model: the paper's mountain-car fleet,
    /// with a near-copy of a source, with an exact copy, with three near-copies; fleet, ICM, ICM
    /// of rank 1, fleet with the nearest source only and single models, scored on held-out
    /// target transitions.
    NearCopies {
        /// Output directory (the CSV goes to OUT/bench/near_copies.csv).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Seeds 0..N−1.
        #[arg(long, default_value_t = 10)]
        seeds: u64,
        /// Target transitions.
        #[arg(long, default_value_t = 20)]
        target: usize,
        /// Transitions per source.
        #[arg(long, default_value_t = 100)]
        source: usize,
        /// Held-out target transitions.
        #[arg(long, default_value_t = 1000)]
        held_out: usize,
    },
    /// The sparse GPs (single and fleet, D = 3, mountain-car transitions) for N = 10³ … MAX:
    /// seconds per bound + gradient, fit seconds, peak memory, held-out RMSE and the gap to the
    /// exact GP where it still fits.
    LargeData {
        /// Output directory (the CSV goes to OUT/bench/large_data.csv).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Largest N (10⁶ allowed).
        #[arg(long, default_value_t = 100_000)]
        max: usize,
        /// Inducing inputs.
        #[arg(long, default_value_t = 500)]
        inducing: usize,
        /// L-BFGS iterations per fit (one start); 0 times the bound alone, with no fits.
        #[arg(long, default_value_t = 100)]
        fit_iters: u64,
        /// Largest N at which the exact GP is fitted for comparison.
        #[arg(long, default_value_t = 3000)]
        exact_max: usize,
        /// single, fleet or both.
        #[arg(long, default_value = "both")]
        kinds: String,
        /// The sizes N to measure, comma-separated (default: 10³, 3·10³, 10⁴, … up to --max).
        #[arg(long, value_delimiter = ',')]
        sizes: Vec<usize>,
    },
}

#[derive(Subcommand)]
enum GpCommand {
    /// Log marginal likelihood, gradient and predictions at the given hyperparameters.
    Eval {
        /// Input JSON file (`-` for stdin).
        file: PathBuf,
    },
    /// Fit the hyperparameters by evidence maximisation, then evaluate at the optimum.
    ///
    /// Without a `noise_variance` in the input, the noise variance is learned too.
    Fit {
        /// Input JSON file (`-` for stdin).
        file: PathBuf,
        /// Random restarts after the first start (the JSON field `restarts` overrides; none by
        /// default, as in a spec's `learn.model` and Python's `FleetGP.fit`).
        #[arg(long, default_value_t = 0)]
        restarts: usize,
        /// Seed of the restarts (the JSON field `seed` overrides).
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

#[derive(Subcommand)]
enum EnvCommand {
    /// Step a fleet member's true dynamics: JSON lines {"state": [...], "action": [...]} on stdin,
    /// {"next_state": [...], "terminal": bool} on stdout.
    ///
    /// States and actions are in each environment's own units. mountain-car: state (x, v/0.07),
    /// the velocity divided by its maximum 0.07 (not gymnasium's raw velocity), x in [−1.2, 0.6]
    /// and v/0.07 in [−1, 1]; action: the force, clipped to [−1, 1]. cart-pole: state (x, ẋ, θ,
    /// θ̇) in metres, m/s, radians and rad/s (gymnasium's observation); action −1 or +1 (a force of
    /// ∓10 N, gymnasium's actions 0 and 1). wind-farm: state (upstream yaw/45°, downstream
    /// yaw/45°, row power/10 kW), yaws in [−1, 1]; action (Δ upstream, Δ downstream) in degrees
    /// from {−1, 0, 1}². A bad line (not UTF-8, not a request, a state outside the environment's
    /// state box, a step whose result is not finite) is answered with {"error": "line N: …"} and
    /// the next line is read.
    Step {
        /// mountain-car, cart-pole or wind-farm.
        name: String,
        /// Member of the fleet (0 is the target).
        #[arg(long, default_value_t = 0)]
        member: usize,
    },
}

fn read_input(file: &PathBuf) -> anyhow::Result<String> {
    if file.as_os_str() == "-" {
        std::io::read_to_string(std::io::stdin()).map_err(|e| anyhow::anyhow!("reading stdin: {e}"))
    } else {
        std::fs::read_to_string(file)
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", file.display()))
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Gp { command } => {
            let out = match command {
                GpCommand::Eval { file } => gp::eval(&read_input(&file)?)?.finite()?,
                GpCommand::Fit {
                    file,
                    restarts,
                    seed,
                } => gp::fit(&read_input(&file)?, restarts, seed)?.finite()?,
            };
            let mut stdout = std::io::stdout().lock();
            serde_json::to_writer_pretty(&mut stdout, &out).map_err(anyhow::Error::from)?;
            writeln!(stdout).map_err(anyhow::Error::from)
        }
        Command::Reproduce {
            experiments,
            planner,
            runs,
            quick,
            config,
            out,
            jobs,
            shard,
            quiet,
            progress_interval,
            print_config,
        } => {
            if !(progress_interval.is_finite() && progress_interval > 0.0) {
                return Err(anyhow::anyhow!(
                    "--progress-interval {progress_interval}: expected a positive number of seconds"
                ));
            }
            let options = reproduce::Options {
                experiments,
                planners: reproduce::parse_planners(&planner)?,
                runs,
                quick,
                config,
                out: out.unwrap_or_else(|| {
                    if quick {
                        "results-quick".into()
                    } else {
                        "results".into()
                    }
                }),
                jobs: jobs
                    .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
                shard: shard.as_deref().map(reproduce::parse_shard).transpose()?,
                quiet,
                progress_interval: Duration::from_secs_f64(progress_interval.min(86_400.0)),
            };
            if print_config {
                let experiments = reproduce::select(&options)?;
                let mut stdout = std::io::stdout().lock();
                serde_json::to_writer_pretty(&mut stdout, &experiments)
                    .map_err(anyhow::Error::from)?;
                return writeln!(stdout).map_err(anyhow::Error::from);
            }
            let inv = reproduce::reproduce(&options)?;
            xtask::note!(
                "{} runs in {:.1} s on {} thread{} ({} failed); results in {}",
                inv.runs_done,
                inv.wall_seconds,
                inv.threads,
                if inv.threads == 1 { "" } else { "s" },
                inv.runs_failed,
                options.out.display()
            );
            if options.shard.is_some() {
                xtask::note!(
                    "sharded run: merge the shards with `cargo xtask report --out {}`",
                    options.out.display()
                );
                return failed_runs(&inv);
            }
            let summary = report::report(&options.out)?;
            xtask::note!("{summary}");
            failed_runs(&inv)
        }
        Command::Report {
            out,
            no_value_contours,
        } => {
            let options = report::ReportOptions {
                value_contours: !no_value_contours,
                ..Default::default()
            };
            let summary = report::report_with(&out, &options)?;
            xtask::note!("{summary}");
            Ok(())
        }
        Command::ClusterCheck {
            shards,
            cpus_per_task,
            experiments,
            planner,
            runs,
            dir,
            timeout_minutes,
            project,
            project_cores,
        } => {
            // Validated here so that a typo fails before anything is submitted.
            reproduce::parse_planners(&planner)?;
            let mut study = vec!["--quick".to_string(), "--planner".into(), planner];
            for e in experiments {
                study.extend(["--experiment".into(), e]);
            }
            if let Some(n) = runs {
                study.extend(["--runs".into(), n.to_string()]);
            }
            cluster::check(&cluster::Options {
                shards,
                cpus_per_task,
                study,
                dir,
                timeout: Duration::from_secs(timeout_minutes.saturating_mul(60)),
                project: project.map(|p| (p, project_cores.max(1))),
            })
        }
        Command::Bench {
            command:
                BenchCommand::FleetScaling {
                    out,
                    max_members,
                    check,
                },
        } => bench::fleet_scaling(&out, max_members, check),
        Command::Bench {
            command: BenchCommand::Regression { file, reps },
        } => {
            let seconds = gp::time_fits(&read_input(&file)?, reps)?;
            xtask::say!(
                "{}",
                serde_json::json!({ "reps": reps, "seconds": seconds })
            );
            Ok(())
        }
        Command::Bench {
            command:
                BenchCommand::Runs {
                    out,
                    seeds,
                    only,
                    targets,
                    planner,
                },
        } => {
            let targets = if targets == "all" {
                Vec::new()
            } else {
                targets
                    .split(',')
                    .map(|t| t.trim().parse::<fwpi::TargetType>())
                    .collect::<Result<Vec<_>, _>>()?
            };
            let planners = reproduce::parse_planners(&planner)?;
            run_stages::run_stages(&out, seeds, only.as_deref(), &targets, &planners)
        }
        Command::Bench {
            command:
                BenchCommand::LargeData {
                    out,
                    max,
                    inducing,
                    fit_iters,
                    exact_max,
                    kinds,
                    sizes,
                },
        } => large_data::large_data(
            &out,
            &large_data::LargeDataOptions {
                max,
                inducing,
                fit_iters,
                exact_max,
                kinds,
                sizes,
            },
        ),
        Command::Bench {
            command:
                BenchCommand::FleetWide {
                    out,
                    members,
                    samples,
                    spread,
                    seed,
                    sources,
                },
        } => fleet_wide::fleet_wide(
            &out,
            &fleet_wide::FleetWideOptions {
                members,
                samples,
                spread,
                seed,
                sources,
            },
        ),
        Command::Bench {
            command:
                BenchCommand::NearCopies {
                    out,
                    seeds,
                    target,
                    source,
                    held_out,
                },
        } => near_copies::near_copies(
            &out,
            &near_copies::NearCopiesOptions {
                seeds,
                target,
                source,
                held_out,
            },
        ),
        Command::Env {
            command: EnvCommand::Step { name, member },
        } => envs::step_json_lines(
            &name,
            member,
            BufReader::new(std::io::stdin().lock()),
            std::io::stdout().lock(),
        )
        .map_err(anyhow::Error::from),
    }
}

/// A study in which a run failed ends with an error (after the other runs and the report), so
/// that a script or a batch job sees it.
fn failed_runs(inv: &fwpi::study::Invocation) -> anyhow::Result<()> {
    if inv.runs_failed > 0 {
        anyhow::bail!(
            "{} of {} runs failed (each is listed above as \"run failed\" and in \
             OUT/<experiment>/failures*.jsonl; the next invocation retries them)",
            inv.runs_failed,
            inv.runs_done
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        // The reader closed the pipe (`cargo xtask … | head`): the end it asked for, quietly.
        Err(e) if closed_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            // Each cause once: most errors print their source already.
            xtask::note!("error: {}", fwpi::error_chain(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}

fn closed_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        let io = c.downcast_ref::<std::io::Error>().or_else(|| {
            // The JSON-lines drivers wrap their i/o errors.
            match c.downcast_ref::<fwpi::envs::EnvError>() {
                Some(fwpi::envs::EnvError::Io(io)) => Some(io),
                _ => None,
            }
        });
        let json = c
            .downcast_ref::<serde_json::Error>()
            .and_then(serde_json::Error::io_error_kind);
        io.map(std::io::Error::kind).or(json) == Some(std::io::ErrorKind::BrokenPipe)
    })
}
