//! Periodic state dimensions: an angle's model, reward, value GP and policy go the short way
//! round, and states recorded a period apart are the same state.

use crate::common;

use common::Linear;
use gp_core::faer::Mat;
use gprl::{
    Convergence, IndependentDims, LengthScales, ModelInputs, OutputKind, Period, Policy,
    PolicyIterationConfig, Problem, Reward, SupportDesign, SupportSet, TransitionModel, ValueGp,
    ValueGpConfig, ValueHyperparameters, policy_iteration,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn angle() -> Period {
    Period::new(-PI, 2.0 * PI).unwrap()
}

/// θ' = θ + 0.3 a on the circle [−π, π).
fn rotor() -> IndependentDims {
    IndependentDims::new(
        vec![Box::new(Linear {
            coefficients: vec![0.0, 0.0, 0.3],
            variance: 1e-4,
        })],
        vec![OutputKind::Delta],
        vec![0],
        1,
    )
    .unwrap()
    .with_periods(vec![Some(angle())])
    .unwrap()
}

#[test]
fn a_periodic_input_is_seen_as_cos_and_sin_and_a_prediction_wraps() {
    let inputs = ModelInputs::new(vec![0, 1], vec![Some(angle()), None], 1).unwrap();
    assert_eq!(inputs.width(), 4);
    let s = Mat::from_fn(2, 2, |i, j| [[3.0, 0.5], [3.0 - 2.0 * PI, 0.5]][i][j]);
    let a = Mat::from_fn(2, 1, |_, _| 1.0);
    let x = inputs.matrix(s.as_ref(), a.as_ref());
    for j in 0..4 {
        assert!(
            (x[(0, j)] - x[(1, j)]).abs() < 1e-12,
            "a period apart is the same input"
        );
    }
    let angle_of: f64 = 3.0 + PI;
    assert!(
        (x[(0, 0)] - angle_of.cos()).abs() < 1e-15 && (x[(0, 1)] - angle_of.sin()).abs() < 1e-15
    );
    let model = rotor();
    let state = Mat::from_fn(1, 1, |_, _| 3.0);
    let push = Mat::from_fn(1, 1, |_, _| 1.0);
    let p = model.predict(state.as_ref(), push.as_ref()).unwrap();
    assert!(
        (p.mean[(0, 0)] - (3.3 - 2.0 * PI)).abs() < 1e-12,
        "{}",
        p.mean[(0, 0)]
    );
}

#[test]
fn a_periodic_reward_is_continuous_across_the_wrap() {
    let reward = Reward::new(vec![0], vec![PI - 0.05], vec![0.3])
        .unwrap()
        .with_periods(&[Some(angle())])
        .unwrap();
    let just_past = reward.at(&[-PI + 0.05]);
    let just_short = reward.at(&[PI - 0.15]);
    assert!(
        (just_past - just_short).abs() < 1e-12 * just_past,
        "{just_past} {just_short}"
    );
    let plain = Reward::new(vec![0], vec![PI - 0.05], vec![0.3]).unwrap();
    assert!(plain.at(&[-PI + 0.05]) < 1e-10);
    assert!(reward.at(&[PI - 0.05]) <= reward.peak() * (1.0 + 1e-15));
}

#[test]
fn the_periodic_value_gp_is_periodic() {
    let support = SupportSet::grid(&[24], &[(-PI, PI)])
        .unwrap()
        .with_periods(vec![Some(angle())])
        .unwrap();
    let values: Vec<f64> = support.points().iter().map(|p| p[0].cos() + 2.0).collect();
    let config = ValueGpConfig {
        hyperparameters: ValueHyperparameters::Fixed {
            signal_variance: 1.0,
            lengthscales: LengthScales::Absolute(vec![0.6]),
        },
        noise_variance: 1e-4,
        ..ValueGpConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let gp = ValueGp::fit(&config.check(&support).unwrap(), &values, None, &mut rng).unwrap();
    let at = |x: f64| {
        let m = Mat::from_fn(1, 1, |_, _| x);
        gp.predict(m.as_ref()).unwrap().mean[0]
    };
    // Continuous across ±π, and the interpolant of cos + 2 is accurate there too.
    assert!((at(PI - 1e-6) - at(-PI + 1e-6)).abs() < 1e-4);
    assert!((at(-PI + 0.01) - ((-PI + 0.01f64).cos() + 2.0)).abs() < 1e-2);
    // The expected kernel row of a state near −π reaches the support states near π.
    let mut row = vec![0.0; support.len()];
    gp.expected_kernel_row(&[-PI + 0.01], &[0.01], &mut row);
    let last = row[support.len() - 1];
    assert!(last > 0.5 * row[0], "{last} against {}", row[0]);
    // Evidence fits of the periodic kernel are refused.
    let evidence = ValueGpConfig::default();
    assert!(evidence.check(&support).is_err());
    let grid = gp.mean_variance_on_grid(&[(-PI, PI)], 50).unwrap();
    let direct: f64 = (0..50 * 50)
        .map(|r| {
            let k = r % 50;
            let x = -PI + 2.0 * PI * k as f64 / 49.0;
            let m = Mat::from_fn(1, 1, |_, _| x);
            gp.predict(m.as_ref()).unwrap().variance[0]
        })
        .sum::<f64>()
        / 2500.0;
    // Both are a difference of two numbers of the prior's size: compare on that scale.
    let prior = gp.function().value_scale.powi(2) * gp.signal_variance();
    assert!((grid - direct).abs() <= 1e-10 * prior, "{grid} {direct}");
}

/// From just past −π the goal just short of π is two small steps down, not twenty up.
#[test]
fn the_policy_goes_the_short_way_round() {
    let model = rotor();
    let support = SupportSet::from_design(
        &SupportDesign::Grid {
            points_per_dim: vec![40],
        },
        &[(-PI, PI)],
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap()
    .with_periods(vec![Some(angle())])
    .unwrap();
    let actions = vec![vec![-1.0], vec![0.0], vec![1.0]];
    let reward = Reward::new(vec![0], vec![PI - 0.3], vec![0.3])
        .unwrap()
        .with_periods(&[Some(angle())])
        .unwrap();
    let problem = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    let config = PolicyIterationConfig {
        gamma: 0.9,
        convergence: Convergence::PolicyUnchanged {
            relative_tolerance: 1e-6,
        },
        value_gp: ValueGpConfig {
            hyperparameters: ValueHyperparameters::Fixed {
                signal_variance: 1.0,
                lengthscales: LengthScales::Absolute(vec![0.4]),
            },
            noise_variance: 0.01,
            ..ValueGpConfig::default()
        },
        ..PolicyIterationConfig::default()
    };
    let result = policy_iteration(&problem, &config, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    assert!(result.converged);
    let policy = Policy::new(&result.value_gp, actions.clone(), reward.clone(), 0.9).unwrap();
    assert_eq!(policy.act(&model, &[-PI + 0.2]).unwrap(), &[-1.0]);
    assert_eq!(policy.act(&model, &[0.2]).unwrap(), &[1.0]);
    // The policy round-trips with its periods.
    let back: Policy = serde_json::from_str(&serde_json::to_string(&policy).unwrap()).unwrap();
    assert_eq!(back.act(&model, &[-PI + 0.2]).unwrap(), &[-1.0]);
}
