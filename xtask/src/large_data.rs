//! `cargo xtask bench large-data`: the sparse GPs of gp-core and fleet-coreg on growing data.
//!
//! Data: mountain-car transitions from the envs crate (input: position, scaled velocity and
//! action, D = 3; output: the change of the scaled velocity), states uniform in the spec's
//! sampling box and actions uniform on its grid. "single" fits N transitions of the target car
//! (power 1.5e−3); "fleet" fits 3 members, the target with 10% of N and the sources (powers
//! 1e−3 and 1e−4) 45% each (N = 5,000 gives the 500 / 2,250 / 2,250).
//!
//! For each N from 10³ up to `--max`: seconds of one bound + gradient at the initial
//! parameters (best of two), seconds and evaluations of a fit (one start, at most
//! `--fit-iters` L-BFGS iterations; noise variances free; `--fit-iters 0` times the bound
//! alone), the peak resident memory of that
//! row (VmHWM of /proc/self/status, reset before each row through /proc/self/clear_refs),
//! the held-out RMSE of the target's predictive mean on 2,000 fresh target transitions, and,
//! where N ≤ `--exact-max`, the exact GP fitted the same way: its RMSE, its log likelihood at
//! its optimum, and the VFE bound at the exact optimum's parameters (the gap the approximation
//! leaves at equal parameters); for the fleet there, also the fit `fwpi fit` and `fwpi learn`
//! make of such data by themselves (`fwpi::fit_regression` with the default model settings:
//! exact up to 1,000 rows per member, above that sparse with its noise learned, the stall rule
//! and a warm start): its seconds, held-out RMSE and bound (the CSV's `auto_` columns, printed
//! after the table's row). Prints a table and writes OUT/bench/large_data.csv.

use std::fmt::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use envs::{Env, MountainCar, sample_batch};
use fleet_coreg::{
    CoregFitConfig, FleetData, FleetGp, FleetKernel, SparseCoregFitConfig, SparseFleetGp,
};
use fwpi::{ModelConfig, ModelKind};
use gp_core::faer::Mat;
use gp_core::{
    GpFitConfig, JitterPolicy, OptimiserConfig, ParamSetting, SparseFitConfig, SparseGp,
    SparseMethod, SquaredExponential, fit_hyperparameters, fit_sparse, select_inducing,
    sparse_bound_and_gradient,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Options of the benchmark.
#[derive(Debug, Clone)]
pub struct LargeDataOptions {
    /// Largest N.
    pub max: usize,
    /// Inducing inputs m.
    pub inducing: usize,
    /// L-BFGS iterations per fit.
    pub fit_iters: u64,
    /// Largest N at which the exact GP is fitted too.
    pub exact_max: usize,
    /// Which models: "single", "fleet" or "both".
    pub kinds: String,
    /// The sizes to measure (empty: 10³, 3·10³, 10⁴, … up to `max`, and `max`).
    pub sizes: Vec<usize>,
}

const POWERS: [f64; 3] = [MountainCar::TARGET_POWER, 1e-3, 1e-4];
const HELD_OUT: usize = 2000;
const NOISE0: f64 = 1e-4;

/// `n` mountain-car transitions of a car of power `power`: inputs (x, v, a), outputs Δv.
fn transitions(power: f64, n: usize, rng: &mut ChaCha8Rng) -> Result<(Mat<f64>, Vec<f64>)> {
    let car = MountainCar::new(power)?;
    let batch = sample_batch(&car as &dyn Env, n, rng)?;
    let x = Mat::from_fn(n, 3, |i, d| {
        let t = &batch[i];
        if d < 2 { t.state[d] } else { t.action[0] }
    });
    let y = batch.iter().map(|t| t.next_state[1] - t.state[1]).collect();
    Ok((x, y))
}

fn rmse(pred: &[f64], truth: &[f64]) -> f64 {
    let s: f64 = pred.iter().zip(truth).map(|(p, t)| (p - t).powi(2)).sum();
    (s / truth.len() as f64).sqrt()
}

/// Resets the peak resident memory of this process (Linux ≥ 4.0); false where not possible.
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Peak resident memory in MB (VmHWM), None where /proc is not there.
fn peak_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1000.0)
}

/// One row of the table.
#[derive(Debug, Clone, Default)]
struct Row {
    kind: &'static str,
    n: usize,
    m: usize,
    eval_seconds: f64,
    fit_seconds: f64,
    fit_evaluations: usize,
    peak_mb: Option<f64>,
    bound_fitted: f64,
    rmse_sparse: f64,
    exact_fit_seconds: Option<f64>,
    rmse_exact: Option<f64>,
    exact_lml: Option<f64>,
    bound_at_exact: Option<f64>,
    auto_fit_seconds: Option<f64>,
    rmse_auto: Option<f64>,
    bound_auto: Option<f64>,
}

impl Row {
    fn gap(&self) -> Option<f64> {
        Some((self.exact_lml? - self.bound_at_exact?) / self.exact_lml?.abs())
    }

    /// The automatic fit's bound below the exact fit's log likelihood, relative.
    fn auto_gap(&self) -> Option<f64> {
        Some((self.exact_lml? - self.bound_auto?) / self.exact_lml?.abs())
    }
}

/// A row of the bound's timing alone (`--fit-iters 0`).
fn eval_only(kind: &'static str, n: usize, m: usize, eval_seconds: f64) -> Row {
    Row {
        kind,
        n,
        m,
        eval_seconds,
        peak_mb: peak_mb(),
        bound_fitted: f64::NAN,
        rmse_sparse: f64::NAN,
        ..Row::default()
    }
}

fn optimiser(iters: u64) -> OptimiserConfig {
    OptimiserConfig {
        max_iters: iters,
        ..OptimiserConfig::default()
    }
}

fn best_of_two(mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..2 {
        let t = Instant::now();
        f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

fn single_row(n: usize, opts: &LargeDataOptions, test: &(Mat<f64>, Vec<f64>)) -> Result<Row> {
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    let (x, y) = transitions(POWERS[0], n, &mut rng)?;
    reset_peak();
    let jitter = JitterPolicy::default();
    let z = select_inducing(x.as_ref(), opts.inducing, &mut ChaCha8Rng::seed_from_u64(1))?;
    let kernel = SquaredExponential::new(1.0, vec![1.0; 3])?;
    let eval_seconds = best_of_two(|| {
        sparse_bound_and_gradient(
            x.as_ref(),
            &y,
            &kernel,
            NOISE0,
            z.as_ref(),
            SparseMethod::Vfe,
            &jitter,
        )?;
        Ok(())
    })?;
    if opts.fit_iters == 0 {
        return Ok(eval_only("single", n, z.nrows(), eval_seconds));
    }
    let gp_config = GpFitConfig {
        noise_variance: ParamSetting::Free { initial: NOISE0 },
        restarts: 0,
        optimiser: optimiser(opts.fit_iters),
        ..GpFitConfig::default()
    };
    let config = SparseFitConfig {
        gp: gp_config.clone(),
        inducing: opts.inducing,
        method: SparseMethod::Vfe,
        optimise_inducing: false,
    }
    .check(3)?;
    let t = Instant::now();
    let fitted = fit_sparse(x.as_ref(), &y, &config, &mut ChaCha8Rng::seed_from_u64(1))?;
    let fit_seconds = t.elapsed().as_secs_f64();
    let rmse_sparse = rmse(&fitted.gp.predict(test.0.as_ref())?.mean, &test.1);
    let peak = peak_mb();
    let mut row = Row {
        kind: "single",
        n,
        m: z.nrows(),
        eval_seconds,
        fit_seconds,
        fit_evaluations: fitted
            .optimisation
            .starts
            .iter()
            .map(|s| s.evaluations)
            .sum(),
        peak_mb: peak,
        bound_fitted: fitted.gp.bound(),
        rmse_sparse,
        ..Row::default()
    };
    if n <= opts.exact_max {
        let t = Instant::now();
        let exact = fit_hyperparameters(
            x.as_ref(),
            &y,
            &gp_config.check(3)?,
            &mut ChaCha8Rng::seed_from_u64(1),
        )?;
        row.exact_fit_seconds = Some(t.elapsed().as_secs_f64());
        row.rmse_exact = Some(rmse(&exact.gp.predict(test.0.as_ref())?.mean, &test.1));
        row.exact_lml = Some(exact.gp.log_marginal_likelihood());
        let at = SparseGp::new(
            x.as_ref(),
            &y,
            exact.gp.kernel().clone(),
            exact.gp.noise_variance(),
            z.as_ref(),
            SparseMethod::Vfe,
            &jitter,
        )?;
        row.bound_at_exact = Some(at.bound());
    }
    Ok(row)
}

fn fleet_data(n: usize, seed: u64) -> Result<FleetData> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let nt = n / 10;
    let sizes = [nt, (n - nt) / 2, n - nt - (n - nt) / 2];
    let mut members = Vec::new();
    for (p, &s) in POWERS.iter().zip(&sizes) {
        members.push(transitions(*p, s, &mut rng)?);
    }
    Ok(FleetData::new(members)?)
}

fn fleet_row(n: usize, opts: &LargeDataOptions, test: &(Mat<f64>, Vec<f64>)) -> Result<Row> {
    let data = Arc::new(fleet_data(n, 100 + n as u64)?);
    reset_peak();
    let jitter = JitterPolicy::default();
    let z = select_inducing(
        data.pooled().0.as_ref(),
        opts.inducing,
        &mut ChaCha8Rng::seed_from_u64(1),
    )?;
    let kernel = FleetKernel::from_kappa(
        3,
        0,
        vec![0.3, 0.2],
        vec![0.4, -0.3],
        vec![0.5; 3],
        vec![1.0; 3],
    )?;
    let eval_seconds = best_of_two(|| {
        SparseFleetGp::bound_and_gradient(
            &data,
            &kernel,
            &[NOISE0; 3],
            z.as_ref(),
            SparseMethod::Vfe,
            &jitter,
        )?;
        Ok(())
    })?;
    if opts.fit_iters == 0 {
        return Ok(eval_only("fleet", n, z.nrows(), eval_seconds));
    }
    let coreg = CoregFitConfig {
        noise_variance: ParamSetting::Free { initial: NOISE0 },
        restarts: 0,
        optimiser: optimiser(opts.fit_iters),
        ..CoregFitConfig::default()
    };
    let config = SparseCoregFitConfig {
        coreg: coreg.clone(),
        inducing: opts.inducing,
        method: SparseMethod::Vfe,
        optimise_inducing: false,
    }
    .check(3)?;
    let t = Instant::now();
    let fitted = SparseFleetGp::fit(data.clone(), 0, &config, &mut ChaCha8Rng::seed_from_u64(1))?;
    let fit_seconds = t.elapsed().as_secs_f64();
    let rmse_sparse = rmse(&fitted.predict(test.0.as_ref())?.mean, &test.1);
    let peak = peak_mb();
    let opt = fitted
        .optimisation()
        .context("a fitted model has its optimisation")?;
    let mut row = Row {
        kind: "fleet",
        n,
        m: z.nrows(),
        eval_seconds,
        fit_seconds,
        fit_evaluations: opt.starts.iter().map(|s| s.evaluations).sum(),
        peak_mb: peak,
        bound_fitted: fitted.bound(),
        rmse_sparse,
        ..Row::default()
    };
    if n <= opts.exact_max {
        let t = Instant::now();
        let exact = FleetGp::fit(
            data.clone(),
            0,
            &coreg.check(3)?,
            &mut ChaCha8Rng::seed_from_u64(1),
        )?;
        row.exact_fit_seconds = Some(t.elapsed().as_secs_f64());
        row.rmse_exact = Some(rmse(&exact.predict(test.0.as_ref())?.mean, &test.1));
        row.exact_lml = Some(exact.log_marginal_likelihood());
        let at = SparseFleetGp::new(
            &data,
            0,
            exact.kernel().clone(),
            vec![exact.noise_variance(); 3],
            z.as_ref(),
            SparseMethod::Vfe,
            &jitter,
        )?;
        row.bound_at_exact = Some(at.bound());
        // What `fwpi fit` and `fwpi learn` do with these rows by themselves: the fit made
        // sparse for its length (noise learned, stall rule, warm start from the thinned exact fit).
        let config = ModelConfig::default().check_inputs(3)?;
        let t = Instant::now();
        let auto = fwpi::fit_regression(
            (*data).clone(),
            0,
            ModelKind::Fleet,
            &config,
            &mut ChaCha8Rng::seed_from_u64(1),
        )?;
        row.auto_fit_seconds = Some(t.elapsed().as_secs_f64());
        row.rmse_auto = Some(rmse(&auto.predict(test.0.as_ref())?.mean, &test.1));
        row.bound_auto = Some(auto.log_marginal_likelihood());
    }
    Ok(row)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".to_string(), |v| format!("{v:.digits$}"))
}

/// Runs the benchmark, prints the table and writes OUT/bench/large_data.csv.
pub fn large_data(out: &Path, opts: &LargeDataOptions) -> Result<()> {
    let mut sizes: Vec<usize> = [1_000, 3_000, 10_000, 30_000, 100_000, 300_000, 1_000_000]
        .into_iter()
        .filter(|&n| n <= opts.max)
        .collect();
    if sizes.last() != Some(&opts.max) && opts.max >= 1_000 {
        sizes.push(opts.max);
    }
    if !opts.sizes.is_empty() {
        sizes = opts.sizes.clone();
    }
    let test = transitions(POWERS[0], HELD_OUT, &mut ChaCha8Rng::seed_from_u64(999))?;
    let dir = out.join("bench");
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("large_data.csv");
    // The whole file is rewritten (atomically) after each row: a long run leaves every row
    // measured so far, and a reader never sees half a row.
    let mut csv = String::new();
    writeln!(
        csv,
        "kind,n,m,eval_seconds,fit_seconds,fit_evaluations,peak_mb,bound_fitted,rmse_sparse,exact_fit_seconds,rmse_exact,exact_lml,bound_at_exact,gap_relative,auto_fit_seconds,rmse_auto,bound_auto,auto_gap_relative"
    )?;
    fwpi::write_atomic(&path, csv.as_bytes())?;
    println!(
        "{:<7} {:>9} {:>4} {:>9} {:>9} {:>6} {:>9} {:>11} {:>11} {:>9} {:>11} {:>12} {:>12} {:>10}",
        "kind",
        "N",
        "m",
        "eval s",
        "fit s",
        "evals",
        "peak MB",
        "bound",
        "RMSE",
        "exact s",
        "exact RMSE",
        "exact lml",
        "bound@exact",
        "gap"
    );
    for &n in &sizes {
        for kind in ["single", "fleet"] {
            if opts.kinds != "both" && opts.kinds != kind {
                continue;
            }
            let row = if kind == "single" {
                single_row(n, opts, &test)?
            } else {
                fleet_row(n, opts, &test)?
            };
            println!(
                "{:<7} {:>9} {:>4} {:>9.3} {:>9.2} {:>6} {:>9} {:>11.2} {:>11.3e} {:>9} {:>11} {:>12} {:>12} {:>10}",
                row.kind,
                row.n,
                row.m,
                row.eval_seconds,
                row.fit_seconds,
                row.fit_evaluations,
                opt(row.peak_mb, 0),
                row.bound_fitted,
                row.rmse_sparse,
                opt(row.exact_fit_seconds, 2),
                row.rmse_exact.map_or("—".into(), |v| format!("{v:.3e}")),
                opt(row.exact_lml, 2),
                opt(row.bound_at_exact, 2),
                row.gap().map_or("—".into(), |v| format!("{v:.2e}")),
            );
            if let (Some(s), Some(r), Some(b)) =
                (row.auto_fit_seconds, row.rmse_auto, row.bound_auto)
            {
                println!(
                    "        fwpi's own fit of these rows: {s:.2} s, RMSE {r:.3e} ({:+.1}% against the exact GP's), bound {b:.2} ({:.2e} below the exact log likelihood)",
                    100.0 * (r / row.rmse_exact.unwrap_or(f64::NAN) - 1.0),
                    row.auto_gap().unwrap_or(f64::NAN),
                );
            }
            let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
            writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                row.kind,
                row.n,
                row.m,
                row.eval_seconds,
                row.fit_seconds,
                row.fit_evaluations,
                o(row.peak_mb),
                row.bound_fitted,
                row.rmse_sparse,
                o(row.exact_fit_seconds),
                o(row.rmse_exact),
                o(row.exact_lml),
                o(row.bound_at_exact),
                o(row.gap()),
                o(row.auto_fit_seconds),
                o(row.rmse_auto),
                o(row.bound_auto),
                o(row.auto_gap()),
            )?;
            fwpi::write_atomic(&path, csv.as_bytes())?;
        }
    }
    println!("wrote {}", path.display());
    Ok(())
}
