//! Log likelihood + gradient of the fleet GP, dense against block.
//! M = 3, 8, 32, 128, 512, 1000 members with N_t = 20 and N_s = 50 per source, D = 3; and the
//! fixture's shape, M = 3 with 20/100/100 samples.
//!
//! `Block` and `Dense` factorise from scratch (`CoregFactor::new`); `BlockReused` refactorises in
//! the previous evaluation's storage, as the optimiser does (`CoregFactor::refactor`). Speed
//! goals (checked by `cargo xtask bench fleet-scaling`): BlockReused at the fixture shape
//! ≤ 200 µs; at M = 1000 ≤ 100 ms and at most 9× M = 128.
//! The allocator is mimalloc, as in `cargo xtask`: each evaluation allocates and frees n × n
//! matrices, which the system allocator serves with fresh (zeroed) pages.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::sync::Arc;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fleet_coreg::{CoregFactor, FleetData, FleetKernel, SolverKind};
use gp_core::JitterPolicy;
use gp_core::faer::Mat;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn fleet(sizes: &[usize], seed: u64) -> (Arc<FleetData>, FleetKernel) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let members = sizes
        .iter()
        .enumerate()
        .map(|(m, &n)| {
            let x = Mat::from_fn(n, 3, |_, _| rng.random::<f64>() * 2.0 - 1.0);
            let y = (0..n)
                .map(|i| (1.0 + 0.1 * m as f64) * (2.0 * x[(i, 0)]).sin() + x[(i, 1)] * x[(i, 2)])
                .collect();
            (x, y)
        })
        .collect();
    let m = sizes.len();
    let kernel = FleetKernel::new(
        m,
        0,
        (0..m - 1).map(|k| 0.5 + 0.01 * k as f64).collect(),
        (0..m - 1).map(|k| 0.8 - 0.01 * k as f64).collect(),
        &vec![0.3; m],
        vec![0.7, 0.9, 1.3],
    )
    .unwrap();
    (Arc::new(FleetData::new(members).unwrap()), kernel)
}

fn summary(f: &CoregFactor, kernel: &FleetKernel) -> f64 {
    // The benchmark fleets are far too small for C⁻¹ to fail to allocate.
    let parts = f
        .gradient_parts()
        .expect("the gradient of a benchmark fleet");
    f.log_marginal_likelihood() + kernel.g_gradient(&parts.block_sums)[0] + parts.lengthscales[0]
}

fn evaluate(data: &Arc<FleetData>, kernel: &FleetKernel, solver: SolverKind) -> f64 {
    let f = CoregFactor::new(
        data.clone(),
        0,
        kernel.arrowhead(),
        kernel.lengthscales(),
        1e-2,
        solver,
        &JitterPolicy::default(),
    )
    .unwrap();
    summary(&f, kernel)
}

/// One optimiser-style evaluation: refactorise in `slot`'s storage.
fn evaluate_reused(
    data: &Arc<FleetData>,
    kernel: &FleetKernel,
    slot: &mut Option<CoregFactor>,
) -> f64 {
    let jitter = JitterPolicy::default();
    let f = match slot.take() {
        Some(f) => f.refactor(kernel.arrowhead(), kernel.lengthscales(), 1e-2, &jitter),
        None => CoregFactor::new(
            data.clone(),
            0,
            kernel.arrowhead(),
            kernel.lengthscales(),
            1e-2,
            SolverKind::Block,
            &jitter,
        ),
    }
    .unwrap();
    let v = summary(&f, kernel);
    *slot = Some(f);
    v
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("fleet_coreg/lml_and_gradient");
    group.sample_size(10);
    let (data, kernel) = fleet(&[20, 100, 100], 1);
    let mut slot = None;
    group.bench_function(BenchmarkId::new("BlockReused", "m3_20_100_100"), |b| {
        b.iter(|| evaluate_reused(&data, &kernel, &mut slot))
    });
    for solver in [SolverKind::Block, SolverKind::Dense] {
        group.bench_function(
            BenchmarkId::new(format!("{solver:?}"), "m3_20_100_100"),
            |b| b.iter(|| evaluate(&data, &kernel, solver)),
        );
    }
    for m in [3usize, 8, 32, 128, 512, 1000] {
        let sizes: Vec<usize> = std::iter::once(20)
            .chain(std::iter::repeat_n(50, m - 1))
            .collect();
        let (data, kernel) = fleet(&sizes, m as u64);
        let mut slot = None;
        group.bench_function(BenchmarkId::new("BlockReused", format!("m{m}")), |b| {
            b.iter(|| evaluate_reused(&data, &kernel, &mut slot))
        });
        for solver in [SolverKind::Block, SolverKind::Dense] {
            if solver == SolverKind::Dense
                && (m > 128 || (m > 32 && std::env::var_os("FLEET_BENCH_DENSE_ALL").is_none()))
            {
                // 6370 samples dense (M = 128): about 10 s per evaluation; opt in with the env
                // var. Beyond that the N × N matrices alone need gigabytes: never.
                continue;
            }
            group.bench_function(
                BenchmarkId::new(format!("{solver:?}"), format!("m{m}")),
                |b| b.iter(|| evaluate(&data, &kernel, solver)),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
