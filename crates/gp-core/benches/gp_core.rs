//! Log marginal likelihood + gradient of an SE-ARD GP for N = 100, 500, 2000 and D = 3, and
//! beside it faer's Cholesky factorisation + inverse of the same C alone, the floor of the
//! evaluation as long as the gradient's trace terms read C⁻¹ (its ratio to the whole says how
//! much of an evaluation is ours), and for one large GP (N = 5000, D = 1; the cost grows as
//! N³, so N = 10,000 takes 8× as long: `cargo run --release -p gp-core --example large_gp` times that one with its memory).
//! The allocator is mimalloc, as in `cargo xtask`: each evaluation allocates and frees n × n
//! matrices, which the system allocator serves with fresh (zeroed) pages.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::Mat;
use gp_core::{
    CholeskyFactor, JitterPolicy, SquaredExponential, log_marginal_likelihood_and_gradient,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The noise variance of every benchmarked C = K + σ²I.
const NOISE: f64 = 1e-2;

/// The D = 3 training set of size `n` both groups of [`bench`] time.
fn problem(n: usize) -> (Mat<f64>, Vec<f64>, SquaredExponential) {
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    let x = Mat::from_fn(n, 3, |_, _| rng.random::<f64>() * 4.0 - 2.0);
    let y = (0..n)
        .map(|i| (x[(i, 0)]).sin() + 0.5 * x[(i, 1)] * x[(i, 2)])
        .collect();
    let kernel = SquaredExponential::new(1.0, vec![0.8, 1.2, 1.5]).unwrap();
    (x, y, kernel)
}

fn bench(c: &mut Criterion) {
    let sizes = [100usize, 500, 2000];
    let mut group = c.benchmark_group("gp_core/lml_and_gradient");
    group.sample_size(10);
    for n in sizes {
        let (x, y, kernel) = problem(n);
        bench_lml(&mut group, &x, &y, &kernel);
    }
    group.finish();
    let mut group = c.benchmark_group("gp_core/llt_and_inverse");
    group.sample_size(10);
    for n in sizes {
        let (x, _, kernel) = problem(n);
        let mut c = kernel.gram(x.as_ref()).unwrap();
        for i in 0..n {
            c[(i, i)] += NOISE;
        }
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                let factor = CholeskyFactor::try_exact(c.as_ref()).unwrap();
                factor.inverse().unwrap()
            })
        });
    }
    group.finish();
}

/// One large GP: the O(N³) factorisation and blockwise inverse dominate, the O(N²) kernel and
/// trace loops do not. Few samples, as each takes seconds.
fn bench_large(c: &mut Criterion) {
    let mut group = c.benchmark_group("gp_core/large_lml_and_gradient");
    group.sample_size(10);
    group.warm_up_time(std::time::Duration::from_secs(1));
    let n = 5000;
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    let x = Mat::from_fn(n, 1, |_, _| rng.random::<f64>() * 10.0 - 5.0);
    let y: Vec<f64> = (0..n)
        .map(|i| x[(i, 0)].sin() + 0.1 * rng.random::<f64>())
        .collect();
    let kernel = SquaredExponential::new(1.0, vec![0.8]).unwrap();
    bench_lml(&mut group, &x, &y, &kernel);
    group.finish();
}

/// Times the log likelihood + gradient at noise [`NOISE`], labelled by the number of points.
fn bench_lml(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    x: &Mat<f64>,
    y: &[f64],
    kernel: &SquaredExponential,
) {
    group.bench_with_input(
        BenchmarkId::from_parameter(x.nrows()),
        &x.nrows(),
        |b, _| {
            b.iter(|| {
                log_marginal_likelihood_and_gradient(
                    x.as_ref(),
                    y,
                    kernel,
                    NOISE,
                    &JitterPolicy::default(),
                )
                .unwrap()
            })
        },
    );
}

criterion_group!(benches, bench, bench_large);
criterion_main!(benches);
