//! Criterion benches: one turbine-row step, and batches of transition samples.

use criterion::{Criterion, criterion_group, criterion_main};
use envs::{Env, TurbineRow, cart_pole_fleet, mountain_car_fleet, sample_batch, wind_farm_fleet};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn steps(c: &mut Criterion) {
    let row = TurbineRow::new(1.0).unwrap();
    let state = [25.0 / 45.0, 3.0 / 45.0, 104.0];
    c.bench_function("turbine_row_step", |b| {
        b.iter(|| {
            row.step(black_box(&state), black_box(&[1.0, -1.0]))
                .unwrap()
        })
    });
    c.bench_function("turbine_row_total_power", |b| {
        b.iter(|| row.total_power_w(black_box(25.5), black_box(3.25)).unwrap())
    });
    let mc = mountain_car_fleet();
    c.bench_function("mountain_car_step", |b| {
        b.iter(|| {
            mc.target()
                .step(black_box(&[-0.5, 0.1]), black_box(&[0.3]))
                .unwrap()
        })
    });
    let cp = cart_pole_fleet();
    c.bench_function("cart_pole_step", |b| {
        b.iter(|| {
            cp.target()
                .step(black_box(&[0.1, 0.2, 0.05, -0.3]), black_box(&[1.0]))
                .unwrap()
        })
    });
}

fn batches(c: &mut Criterion) {
    let row = TurbineRow::new(1.0).unwrap();
    c.bench_function("turbine_row_batch_400", |b| {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        b.iter(|| sample_batch(&row, 400, &mut rng).unwrap())
    });
    let farm = wind_farm_fleet();
    c.bench_function("wind_farm_fleet_sample_400", |b| {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        b.iter(|| farm.sample(&mut rng).unwrap())
    });
    let mc = mountain_car_fleet();
    c.bench_function("mountain_car_fleet_sample_220", |b| {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        b.iter(|| mc.sample(&mut rng).unwrap())
    });
}

criterion_group!(benches, steps, batches);
criterion_main!(benches);
