//! `fwpi fit`: the target's transition GPs, and what they learned from the fleet.

use std::path::Path;

use anyhow::Result;
use fwpi::{DimModel, ModelKind, SavedModel, fit_dimension};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::common::{DataArgs, Inputs, NoiseArg, write_file};
use crate::progress::FitDisplay;

/// Fleets of at least this many rows get a progress line per output dimension.
const LONG_FIT_ROWS: usize = 1000;

/// One output dimension's fit, as printed and written.
#[derive(Serialize)]
struct DimFit {
    /// `Δname` (the model predicts the change) or `name` (the next value).
    output: String,
    /// The model's inputs: state dimensions, then the action.
    inputs: Vec<String>,
    /// The target's row of corr(G), in member order (fleet and icm).
    correlation: Option<Vec<f64>>,
    /// One per input (model units).
    lengthscales: Vec<f64>,
    /// Model units of the output, squared.
    noise_variance: f64,
    /// Whether the noise variance was learned.
    noise_learned: bool,
    log_likelihood: f64,
    jitter: f64,
    model: SavedModel,
}

#[derive(Serialize)]
struct FitFile<'a> {
    spec: &'a str,
    target: &'a str,
    members: &'a [String],
    model: ModelKind,
    seed: u64,
    dims: Vec<DimFit>,
}

/// Fits output dimension by dimension with the spec's model settings, the noise as `noise`
/// says (the spec's by default, as `learn` does).
pub fn run(
    input: &DataArgs,
    model: ModelKind,
    noise: NoiseArg,
    seed: u64,
    out: Option<&Path>,
) -> Result<()> {
    // Before the work: an --out that cannot be written fails now, not after the fits.
    if let Some(path) = out {
        fwpi::check_output(path)?;
    }
    let display = FitDisplay::new();
    let inputs = input.load(|spec| {
        noise.apply(&mut spec.learn.model);
        spec.learn.model.optimiser.progress = display.hook();
    })?;
    let counts = inputs.member_counts();
    let Inputs {
        problem,
        data,
        target,
    } = inputs;
    let spec = problem.spec();
    let layout = problem.layout();
    // A periodic input is two model inputs, its angle's cosine and sine.
    let inputs: Vec<String> = layout
        .input_dims
        .iter()
        .flat_map(|&d| {
            let name = &spec.state[d].name;
            match layout.period(d) {
                Some(_) => vec![format!("cos({name})"), format!("sin({name})")],
                None => vec![name.clone()],
            }
        })
        .chain(spec.action.dims.iter().map(|d| d.name.clone()))
        .collect();
    let config = problem.model_config();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut dims = Vec::new();
    // Exact fits of a thousand rows and more take seconds to minutes here: say what is done.
    let rows: usize = data.batches.iter().map(Vec::len).sum();
    let long = rows >= LONG_FIT_ROWS;
    let outputs = crate::common::output_names(&problem);
    for (e, output) in outputs.into_iter().enumerate() {
        let clock = std::time::Instant::now();
        let label = format!("fitting {output} ({} of {})", e + 1, spec.state.len());
        if long {
            display.println(format!("{label} …"));
        }
        display.begin(label);
        let fitted = fit_dimension(&data.batches, layout, e, target, model, config, &mut rng)?;
        if long {
            display.println(format!(
                "fitted {output} in {:.1} s",
                clock.elapsed().as_secs_f64()
            ));
        }
        dims.push(DimFit {
            output,
            inputs: inputs.clone(),
            correlation: fitted
                .correlation()
                .map(|c| (0..c.ncols()).map(|j| c[(target, j)]).collect()),
            lengthscales: fitted.lengthscales(),
            noise_variance: fitted.noise_variance(),
            // A fit made sparse for its length learns its noise whatever the spec holds.
            noise_learned: config.learn_noise
                || (config.approximation.is_none() && matches!(fitted, DimModel::Sparse(_))),
            log_likelihood: fitted.log_marginal_likelihood(),
            jitter: fitted.jitter(),
            model: SavedModel::of(&fitted),
        });
    }
    display.finish();
    say!(
        "{model} model of {:?} from {} (transitions: {counts})",
        data.members[target],
        data.source,
    );
    for d in &dims {
        say!("\n{}", d.output);
        if let Some(row) = &d.correlation {
            let cells: Vec<String> = data
                .members
                .iter()
                .zip(row)
                .map(|(m, c)| format!("{m} {c:.3}"))
                .collect();
            say!(
                "  corr({}, ·):     {}",
                data.members[target],
                cells.join(", ")
            );
        }
        let scales: Vec<String> = d
            .inputs
            .iter()
            .zip(&d.lengthscales)
            .map(|(n, l)| format!("{n} {l:.4}"))
            .collect();
        say!("  length scales:  {}", scales.join(", "));
        say!(
            "  noise variance: {:.4e} ({})",
            d.noise_variance,
            if d.noise_learned { "learned" } else { "held" }
        );
        say!("  log likelihood: {:.3}", d.log_likelihood);
    }
    if let Some(path) = out {
        let file = FitFile {
            spec: &spec.name,
            target: &data.members[target],
            members: &data.members,
            model,
            seed,
            dims,
        };
        write_file(path, &serde_json::to_string_pretty(&file)?)?;
        note!("models written to {}", path.display());
    }
    Ok(())
}
