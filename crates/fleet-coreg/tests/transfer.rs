use fleet_coreg::{CoregFitConfig, FleetData, FleetError, FleetGp, FleetKernel, IcmGp, SolverKind};
use gp_core::faer::Mat;
use gp_core::{GpFitConfig, JitterPolicy, ParamSetting};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn target_fn(x: &[f64]) -> f64 {
    (3.0 * x[0]).sin() + 0.5 * (2.0 * x[1]).cos()
}

fn unrelated_fn(x: &[f64]) -> f64 {
    (5.0 * x[1]).sin() * x[0] - 0.7 * (4.0 * x[0]).cos()
}

fn sample(rng: &mut ChaCha8Rng, n: usize, f: impl Fn(&[f64]) -> f64) -> (Mat<f64>, Vec<f64>) {
    let x = Mat::from_fn(n, 2, |_, _| rng.random::<f64>() * 2.0 - 1.0);
    let y = (0..n).map(|i| f(&[x[(i, 0)], x[(i, 1)]])).collect();
    (x, y)
}

fn rmse(pred: &[f64], truth: &[f64]) -> f64 {
    (pred
        .iter()
        .zip(truth)
        .map(|(p, t)| (p - t).powi(2))
        .sum::<f64>()
        / pred.len() as f64)
        .sqrt()
}

#[test]
fn the_target_borrows_from_the_correlated_source_only() {
    let mut rng = ChaCha8Rng::seed_from_u64(2025);
    let target = sample(&mut rng, 8, target_fn);
    let source_a = sample(&mut rng, 60, |x| 1.5 * target_fn(x));
    let source_b = sample(&mut rng, 60, unrelated_fn);
    let (xt, yt) = target.clone();
    let data = FleetData::new(vec![target, source_a, source_b]).unwrap();
    let config = CoregFitConfig {
        restarts: 3,
        ..Default::default()
    }
    .check(data.dims())
    .unwrap();
    let fleet = FleetGp::fit(data, 0, &config, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let corr = fleet.target_correlation();
    assert!(corr[1].abs() > 0.9, "corr(t, A) = {}", corr[1]);
    assert!(
        corr[1].abs() > corr[2].abs(),
        "corr(t, A) = {}, corr(t, B) = {}",
        corr[1],
        corr[2]
    );

    let single = gp_core::fit_hyperparameters(
        xt.as_ref(),
        &yt,
        &GpFitConfig {
            noise_variance: ParamSetting::Fixed(1e-8),
            restarts: 3,
            ..Default::default()
        }
        .check(xt.ncols())
        .unwrap(),
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    let (x_test, y_test) = sample(&mut rng, 200, target_fn);
    let e_fleet = rmse(&fleet.predict(x_test.as_ref()).unwrap().mean, &y_test);
    let e_single = rmse(&single.gp.predict(x_test.as_ref()).unwrap().mean, &y_test);
    assert!(
        e_fleet < e_single,
        "fleet RMSE {e_fleet} against single {e_single}"
    );
    assert!(e_fleet < 0.1, "fleet RMSE {e_fleet}");
    // The fit is reproducible bit for bit from its seed, and the ICM baseline also transfers.
    let again = FleetGp::fit(
        fleet.data().clone(),
        0,
        &config,
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    assert_eq!(
        again.log_marginal_likelihood().to_bits(),
        fleet.log_marginal_likelihood().to_bits()
    );
    let icm = IcmGp::fit(
        fleet.data().clone(),
        0,
        &config,
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    let e_icm = rmse(&icm.predict(x_test.as_ref()).unwrap().mean, &y_test);
    assert!(
        e_icm < e_single,
        "ICM RMSE {e_icm} against single {e_single}"
    );
}

#[test]
fn any_member_can_be_the_target() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let data = FleetData::new(vec![
        sample(&mut rng, 30, unrelated_fn),
        sample(&mut rng, 40, |x| 2.0 * target_fn(x)),
        sample(&mut rng, 6, target_fn),
    ])
    .unwrap();
    let config = CoregFitConfig::default().check(data.dims()).unwrap();
    let gp = FleetGp::fit(data, 2, &config, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert_eq!(gp.target(), 2);
    let corr = gp.target_correlation();
    assert_eq!(corr[2], 1.0);
    assert!(
        corr[1].abs() > 0.9 && corr[1].abs() > corr[0].abs(),
        "{corr:?}"
    );
}

#[test]
fn bad_input_gives_clear_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (x, y) = sample(&mut rng, 5, target_fn);
    let pol = JitterPolicy::default();
    // No members; inconsistent input dimensions; outputs of the wrong length; NaN.
    assert!(matches!(FleetData::new(vec![]), Err(FleetError::NoMembers)));
    let x3 = Mat::from_fn(4, 3, |_, _| 0.0);
    assert!(matches!(
        FleetData::new(vec![(x.clone(), y.clone()), (x3, vec![0.0; 4])]),
        Err(FleetError::DimensionMismatch {
            expected: 2,
            found: 3,
            ..
        })
    ));
    assert!(matches!(
        FleetData::new(vec![(x.clone(), y[..4].to_vec())]),
        Err(FleetError::DimensionMismatch { .. })
    ));
    let mut xn = x.clone();
    xn[(1, 1)] = f64::NAN;
    assert!(matches!(
        FleetData::new(vec![(xn, y.clone())]),
        Err(FleetError::NonFinite { .. })
    ));
    let mut yn = y.clone();
    yn[0] = f64::INFINITY;
    assert!(matches!(
        FleetData::new(vec![(x.clone(), yn)]),
        Err(FleetError::NonFinite { .. })
    ));
    // An empty source is fine; an empty target is not.
    let data = FleetData::new(vec![(x.clone(), y.clone()), (Mat::zeros(0, 2), vec![])]).unwrap();
    let k = FleetKernel::new(2, 0, vec![0.5], vec![0.5], &[0.3, 0.3], vec![1.0, 1.0]).unwrap();
    let gp = FleetGp::new(data.clone(), 0, k, 1e-4, SolverKind::Block, &pol).unwrap();
    assert!(gp.log_marginal_likelihood().is_finite());
    let k1 = FleetKernel::new(2, 1, vec![0.5], vec![0.5], &[0.3, 0.3], vec![1.0, 1.0]).unwrap();
    assert!(matches!(
        FleetGp::new(data.clone(), 1, k1, 1e-4, SolverKind::Block, &pol),
        Err(FleetError::EmptyTarget { target: 1 })
    ));
    assert!(matches!(
        FleetGp::fit(
            data.clone(),
            1,
            &CoregFitConfig::default().check(2).unwrap(),
            &mut rng
        ),
        Err(FleetError::EmptyTarget { target: 1 })
    ));
    // Target out of range, in the kernel and in the model.
    assert!(matches!(
        FleetKernel::new(2, 2, vec![0.5], vec![0.5], &[0.3, 0.3], vec![1.0, 1.0]),
        Err(FleetError::TargetOutOfRange {
            target: 2,
            members: 2
        })
    ));
    assert!(matches!(
        FleetGp::fit(
            data.clone(),
            5,
            &CoregFitConfig::default().check(2).unwrap(),
            &mut rng
        ),
        Err(FleetError::TargetOutOfRange {
            target: 5,
            members: 2
        })
    ));
    // Parameters of the wrong length or domain.
    assert!(matches!(
        FleetKernel::new(3, 0, vec![0.5], vec![0.5, 0.1], &[0.3; 3], vec![1.0, 1.0]),
        Err(FleetError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        FleetKernel::new(2, 0, vec![f64::NAN], vec![0.5], &[0.3; 2], vec![1.0, 1.0]),
        Err(FleetError::NonFinite { .. })
    ));
    assert!(matches!(
        FleetKernel::new(2, 0, vec![0.5], vec![0.5], &[0.3; 2], vec![-1.0, 1.0]),
        Err(FleetError::InvalidParameter { .. })
    ));
    let k = FleetKernel::new(2, 0, vec![0.5], vec![0.5], &[0.3, 0.3], vec![1.0, 1.0, 1.0]).unwrap();
    assert!(matches!(
        FleetGp::new(data.clone(), 0, k, 1e-4, SolverKind::Block, &pol),
        Err(FleetError::DimensionMismatch { .. })
    ));
    // Test inputs of the wrong width.
    assert!(matches!(
        gp.predict(Mat::zeros(2, 5).as_ref()),
        Err(FleetError::DimensionMismatch { .. })
    ));
    // A negative noise variance.
    let k = FleetKernel::new(2, 0, vec![0.5], vec![0.5], &[0.3, 0.3], vec![1.0, 1.0]).unwrap();
    assert!(matches!(
        FleetGp::new(data, 0, k, -1.0, SolverKind::Dense, &pol),
        Err(FleetError::InvalidParameter { .. })
    ));
}
