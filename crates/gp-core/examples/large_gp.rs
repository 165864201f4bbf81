//! One large SE-ARD GP, timed the way a new user would call it.
//!
//! ```text
//! cargo run --release -p gp-core --example large_gp -- [N] [D] [fit]
//! ```
//!
//! Times `ExactGp::fit` (kernel matrix and Cholesky factor), the log marginal likelihood and its
//! gradient for N points (default 10,000) in D dimensions (default 1), then the one-call
//! `log_marginal_likelihood_and_gradient`, and with `fit` a hyperparameter fit (L-BFGS, no
//! restarts). Prints the peak resident set size after each step (Linux: VmHWM of
//! /proc/self/status), so the memory of every step is visible too.

use std::time::Instant;

use faer::Mat;
use gp_core::{
    ExactGp, GpFitConfig, JitterPolicy, SquaredExponential, fit_hyperparameters,
    log_marginal_likelihood_and_gradient,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Peak resident set size of this process in MB (None off Linux).
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Seconds this (single-threaded) process has run on a CPU: on a shared machine the wall-clock
/// time also counts the time other processes had the cores (Linux: /proc/self/schedstat).
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

/// A point to measure from: wall clock and CPU time.
struct Mark(Instant, f64);

fn mark() -> Mark {
    Mark(Instant::now(), cpu_seconds())
}

fn report(what: &str, start: &Mark) {
    let peak = peak_rss_mb().map_or("?".into(), |m| format!("{m:.0} MB"));
    eprintln!(
        "{what:<44} {:>8.2} s wall {:>8.2} s CPU   peak RSS so far {peak}",
        start.0.elapsed().as_secs_f64(),
        cpu_seconds() - start.1
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(Ok(10_000), |a| a.parse())?;
    let dims: usize = args.get(1).map_or(Ok(1), |a| a.parse())?;
    let fit = args.iter().any(|a| a == "fit");

    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    let x = Mat::from_fn(n, dims, |_, _| rng.random::<f64>() * 10.0 - 5.0);
    let y: Vec<f64> = (0..n)
        .map(|i| (0..dims).map(|d| x[(i, d)].sin()).sum::<f64>() + 0.1 * rng.random::<f64>())
        .collect();
    let kernel = SquaredExponential::new(1.0, vec![0.8; dims])?;
    let noise = 1e-2;
    let jitter = JitterPolicy::default();
    eprintln!("N = {n}, D = {dims}");

    let total = mark();
    let start = mark();
    let gp = ExactGp::fit(x.as_ref(), &y, kernel.clone(), noise, &jitter)?;
    report("ExactGp::fit", &start);
    let start = mark();
    let lml = gp.log_marginal_likelihood();
    let grad = gp.gradient()?;
    report("log likelihood + gradient of the fitted GP", &start);
    report("fit + likelihood + gradient", &total);
    drop(gp);
    eprintln!("log p = {lml:.12e}, gradient = {grad:?}");

    let start = mark();
    let (lml2, grad2) =
        log_marginal_likelihood_and_gradient(x.as_ref(), &y, &kernel, noise, &jitter)?;
    report("log_marginal_likelihood_and_gradient", &start);
    eprintln!("log p = {lml2:.12e}, gradient = {grad2:?}");

    if fit {
        let config = GpFitConfig {
            restarts: 0,
            ..Default::default()
        };
        let start = mark();
        let fitted = fit_hyperparameters(x.as_ref(), &y, &config.check(x.ncols())?, &mut rng)?;
        report("fit_hyperparameters (one start)", &start);
        let s = &fitted.optimisation.starts[0];
        eprintln!(
            "{} iterations, {} evaluations, {}; s² = {:.4}, l = {:?}, σ² = {:.4e}, log p = {:.6}",
            s.iterations,
            s.evaluations,
            s.termination,
            fitted.gp.kernel().variance(),
            fitted.gp.kernel().lengthscales(),
            fitted.gp.noise_variance(),
            fitted.optimisation.value
        );
    }
    Ok(())
}
