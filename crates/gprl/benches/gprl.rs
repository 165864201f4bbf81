//! One policy-iteration sweep at mountain car's size (200 support points, 21 actions, 2 state
//! dimensions), without and with the value-GP refit, and a full 20-iteration run. The
//! transition model is a GP per state dimension fitted to 120 samples of mountain-car dynamics.
//! The allocator is mimalloc, as in `cargo xtask reproduce`: the fits allocate and free
//! n × n matrices in a loop, which the system allocator serves with fresh pages.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{Criterion, criterion_group, criterion_main};
use gp_core::faer::Mat;
use gp_core::{GpFitConfig, ParamSetting};
use gprl::{
    IndependentDims, OutputKind, PolicyIterationConfig, Problem, Reward, ScalarModel,
    SpectralRadius, SupportSet, TransitionTable, ValueGp, ValueGpConfig, evaluation_system,
    greedy_actions, policy_iteration, solve_evaluation,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn mountain_car_step(x: f64, v_obs: f64, a: f64) -> (f64, f64) {
    let mut v = v_obs * 0.07 + a.clamp(-1.0, 1.0) * 1.5e-3 - 0.0025 * (3.0 * x).cos();
    v = v.clamp(-0.07, 0.07);
    let mut xn = (x + v).clamp(-1.2, 0.6);
    if xn <= -1.2 && v < 0.0 {
        v = 0.0;
        xn = -1.2;
    }
    (xn, v / 0.07)
}

fn model(rng: &mut ChaCha8Rng) -> IndependentDims {
    let n = 120;
    let x = Mat::from_fn(n, 3, |_, j| match j {
        0 => -1.1 + 1.65 * rng.random::<f64>(),
        1 => -1.0 + 2.0 * rng.random::<f64>(),
        _ => -1.0 + 0.1 * rng.random_range(0..21) as f64,
    });
    let mut models: Vec<Box<dyn ScalarModel>> = Vec::new();
    for d in 0..2 {
        let y: Vec<f64> = (0..n)
            .map(|i| {
                let (xn, vn) = mountain_car_step(x[(i, 0)], x[(i, 1)], x[(i, 2)]);
                if d == 0 {
                    xn - x[(i, 0)]
                } else {
                    vn - x[(i, 1)]
                }
            })
            .collect();
        let cfg = GpFitConfig {
            noise_variance: ParamSetting::Fixed(1e-8),
            restarts: 0,
            ..Default::default()
        };
        models.push(Box::new(
            gp_core::fit_hyperparameters(x.as_ref(), &y, &cfg.check(x.ncols()).unwrap(), rng)
                .unwrap()
                .gp,
        ));
    }
    IndependentDims::new(models, vec![OutputKind::Delta; 2], vec![0, 1], 1).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let model = model(&mut rng);
    let support = SupportSet::latin_hypercube(200, &[(-1.1, 0.55), (-1.0, 1.0)], &mut rng).unwrap();
    let actions: Vec<Vec<f64>> = (0..21).map(|i| vec![-1.0 + 0.1 * i as f64]).collect();
    let reward = Reward::new(vec![0, 1], vec![0.45, 0.0], vec![0.05, 0.05]).unwrap();
    let table = TransitionTable::new(&model, &support, &actions, &reward).unwrap();
    let values: Vec<f64> = support.points().iter().map(|p| reward.at(p)).collect();
    let vcfg = ValueGpConfig::default().check(&support).unwrap();
    let vgp = ValueGp::fit(&vcfg, &values, None, &mut rng).unwrap();
    let absorbing = vec![false; 200];

    let mut group = c.benchmark_group("gprl");
    group.sample_size(10);
    group.bench_function("sweep_without_value_refit", |b| {
        b.iter(|| {
            let acts = greedy_actions(&table, &vgp, 0.99, &absorbing).unwrap();
            let (p, r) = evaluation_system(&table, &vgp, &acts, &absorbing, 0.0).unwrap();
            solve_evaluation(p.as_ref(), &r, 0.99)
        })
    });
    group.bench_function("sweep_with_value_refit", |b| {
        b.iter(|| {
            let acts = greedy_actions(&table, &vgp, 0.99, &absorbing).unwrap();
            let (p, r) = evaluation_system(&table, &vgp, &acts, &absorbing, 0.0).unwrap();
            let v = solve_evaluation(p.as_ref(), &r, 0.99);
            ValueGp::fit(&vcfg, &v, Some(&vgp), &mut ChaCha8Rng::seed_from_u64(1)).unwrap()
        })
    });
    group.bench_function("value_gp_fit_200", |b| {
        b.iter(|| ValueGp::fit(&vcfg, &values, None, &mut ChaCha8Rng::seed_from_u64(1)).unwrap())
    });
    for (name, warm) in [
        ("full_20_iterations", false),
        ("full_20_iterations_warm_start", true),
    ] {
        let config = PolicyIterationConfig {
            convergence: gprl::Convergence::MeanSquaredChange { tolerance: 0.0 },
            max_iterations: 20,
            spectral_radius: SpectralRadius::Bound,
            value_gp: ValueGpConfig {
                warm_start: warm,
                ..Default::default()
            },
            ..Default::default()
        };
        let problem = Problem {
            model: &model,
            support: &support,
            actions: &actions,
            reward: &reward,
            absorbing: None,
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                policy_iteration(&problem, &config, &mut ChaCha8Rng::seed_from_u64(2)).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
