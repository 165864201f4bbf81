//! `cargo xtask`: fwpi's task runner, as a library of commands (the binary is a thin clap
//! front end over these modules; the tests call them directly).
//!
//! - `cargo xtask gp eval FILE` / `cargo xtask gp fit FILE`: conformance with other GP libraries
//!   (JSON in, JSON out; see `docs/architecture.md`).
//! - `cargo xtask env step NAME --member K`: the true dynamics of a fleet member over JSON lines.
//! - `cargo xtask bench fleet-scaling`: dense against block fleet likelihoods as the fleet grows.
//! - `cargo xtask bench runs`: where a run's time goes, stage by stage.
//! - `cargo xtask bench large-data`: the sparse GPs (single and fleet) on 10³ … 10⁶ transitions.
//! - `cargo xtask bench fleet-wide`: every member of a large fleet its own target.
//! - `cargo xtask bench near-copies`: a near-copy of a source and the target's model.
//! - `cargo xtask reproduce`: every experiment of the paper; `cargo xtask report`: summary, report, figures.
//! - `cargo xtask cluster-check`: the Slurm job array of `docs/cluster.md` against an unsharded
//!   study (needs a running Slurm; not part of `cargo test`).

/// `println!` that returns a write error (a closed pipe: `cargo xtask … | head`) from the
/// enclosing function instead of panicking; `main` ends quietly on a closed pipe.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err(anyhow::Error::from)?
    }};
}

/// `eprintln!` that ignores a closed standard error (progress is for whoever watches; the
/// work goes on and its files are written).
#[macro_export]
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

pub mod bench;
pub mod cluster;
pub mod fleet_wide;
pub mod gp;
pub mod large_data;
pub mod near_copies;
pub mod plot;
pub mod progress;
pub mod report;
pub mod reproduce;
pub mod run_stages;
