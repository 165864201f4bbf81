//! Log marginal likelihood + gradient of an SE-ARD GP for N = 100, 500, 2000 and D = 3.
//! The allocator is mimalloc, as in `cargo xtask`: each evaluation allocates and frees n × n
//! matrices, which the system allocator serves with fresh (zeroed) pages.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::Mat;
use gp_core::{JitterPolicy, SquaredExponential, log_marginal_likelihood_and_gradient};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("gp_core/lml_and_gradient");
    group.sample_size(10);
    for n in [100usize, 500, 2000] {
        let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
        let x = Mat::from_fn(n, 3, |_, _| rng.random::<f64>() * 4.0 - 2.0);
        let y: Vec<f64> = (0..n)
            .map(|i| (x[(i, 0)]).sin() + 0.5 * x[(i, 1)] * x[(i, 2)])
            .collect();
        let kernel = SquaredExponential::new(1.0, vec![0.8, 1.2, 1.5]).unwrap();
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                log_marginal_likelihood_and_gradient(
                    x.as_ref(),
                    &y,
                    &kernel,
                    1e-2,
                    &JitterPolicy::default(),
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
