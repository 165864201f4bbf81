//! Mountain car and cart-pole: hand-computed steps, walls, clipping and termination.

use envs::{CartPole, Env, EnvError, MountainCar, Termination, cart_pole_fleet};
use gprl::OutputKind;

fn close(got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len());
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol, "entry {i}: got {g:.17}, want {w:.17}");
    }
}

#[test]
fn mountain_car_hand_computed_steps() {
    // (-0.5, 0), a = 1, power 1.5e-3:
    //   v = 0.0015 - 0.0025 cos(-1.5) = 0.0015 - 0.0025 * 0.0707372016677029 = 0.00132315699583...
    //   x = -0.5 + v = -0.49867684300416926;  v / 0.07 = 0.018902242797582038
    let car = MountainCar::default();
    close(
        &car.step(&[-0.5, 0.0], &[1.0]).unwrap(),
        &[-0.49867684300416926, 0.018902242797582038],
        1e-15,
    );
    // Source A, a negative action inside [-1, 1].
    let a = MountainCar { power: 1e-3 };
    close(
        &a.step(&[0.3, -0.5], &[-0.4]).unwrap(),
        &[0.2630459750793233, -0.5279146417239523],
        1e-15,
    );
    // Source B, an action beyond 1 is clipped to 1.
    let b = MountainCar { power: 1e-4 };
    let want = [-0.9834250187584989, 0.23678544630715878];
    close(&b.step(&[-1.0, 0.2], &[2.0]).unwrap(), &want, 1e-15);
    close(&b.step(&[-1.0, 0.2], &[1.0]).unwrap(), &want, 0.0);
}

#[test]
fn mountain_car_left_wall_stops_the_car() {
    let car = MountainCar::default();
    // Heading left fast near the wall: x clips to -1.2 and v becomes 0.
    let s = car.step(&[-1.19, -1.0], &[-1.0]).unwrap();
    assert_eq!(s, vec![-1.2, 0.0]);
    // At the wall with v = 0 the slope pushes right again: not stopped.
    let s2 = car.step(&s, &[0.0]).unwrap();
    assert!(s2[0] > -1.2 && s2[1] > 0.0, "{s2:?}");
}

#[test]
fn mountain_car_clips_velocity_and_position() {
    let car = MountainCar::default();
    // Full speed and full throttle: velocity stays at the limit.
    let s = car.step(&[-0.52, 1.0], &[1.0]).unwrap();
    assert_eq!(s[1], 1.0);
    assert_eq!(s[0], -0.52 + 0.07);
    let s = car.step(&[-0.52, -1.0], &[-1.0]).unwrap();
    assert_eq!(s[1], -1.0);
    // The right end: position clips to 0.6 (the velocity is kept, as in gym).
    let s = car.step(&[0.59, 1.0], &[1.0]).unwrap();
    assert_eq!(s[0], 0.6);
    assert!(s[1] > 0.0);
}

#[test]
fn mountain_car_terminal_only_at_goal_with_non_negative_velocity() {
    let car = MountainCar::default();
    assert!(car.is_terminal(&[0.45, 0.0]));
    assert!(car.is_terminal(&[0.5, 0.3]));
    assert!(car.is_terminal(&[0.6, 0.0]));
    assert!(!car.is_terminal(&[0.45, -1e-12]));
    assert!(!car.is_terminal(&[0.449999, 1.0]));
    assert!(!car.is_terminal(&[-0.5, 0.0]));
    assert!(!car.is_terminal(&[0.5]));
    assert_eq!(car.termination(), Termination::Goal);
}

#[test]
fn mountain_car_description() {
    let car = MountainCar::default();
    assert_eq!(
        (
            car.name(),
            car.state_dim(),
            car.action_dim(),
            car.max_steps()
        ),
        ("mountain-car", 2, 1, 200)
    );
    let actions = car.actions();
    assert_eq!(actions.len(), 21);
    assert_eq!(actions[0], vec![-1.0]);
    assert_eq!(actions[10], vec![0.0]);
    assert_eq!(actions[20], vec![1.0]);
    assert!((actions[3][0] + 0.7).abs() < 1e-15);
    assert_eq!(car.sampling_bounds(), vec![(-1.1, 0.55), (-1.0, 1.0)]);
    assert_eq!(car.support_bounds(), car.sampling_bounds());
    assert_eq!(car.state_bounds(), Some(vec![(-1.2, 0.6), (-1.0, 1.0)]));
    assert!(
        car.state_dims()
            .iter()
            .all(|d| d.model_input && d.output == OutputKind::Delta)
    );
    let r = car.reward();
    assert_eq!(
        (r.dims, r.goal, r.sigma),
        (vec![0, 1], vec![0.45, 0.0], vec![0.05, 0.05])
    );
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..100 {
        let s = car.reset(&mut rng);
        assert!((-0.6..-0.4).contains(&s[0]) && s[1] == 0.0);
    }
}

#[test]
fn mountain_car_errors() {
    let car = MountainCar::default();
    assert!(matches!(
        car.step(&[0.0], &[0.0]),
        Err(EnvError::StateDimension {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        car.step(&[0.0, 0.0], &[0.0, 1.0]),
        Err(EnvError::ActionDimension { .. })
    ));
    assert!(matches!(
        car.step(&[f64::NAN, 0.0], &[0.0]),
        Err(EnvError::NonFinite { index: 0, .. })
    ));
    assert!(matches!(
        car.step(&[0.0, 0.0], &[f64::INFINITY]),
        Err(EnvError::NonFinite { .. })
    ));
    assert!(matches!(
        MountainCar::new(-1e-3),
        Err(EnvError::InvalidParameter { .. })
    ));
    assert!(MountainCar::new(f64::NAN).is_err());
    assert!(matches!(
        MountainCar { power: -1.0 }.step(&[0.0, 0.0], &[0.0]),
        Err(EnvError::InvalidParameter { .. })
    ));
    assert!(MountainCar::new(0.0).is_ok());
    let msg = car.step(&[0.0, 0.0, 0.0], &[0.0]).unwrap_err().to_string();
    assert_eq!(msg, "state has dimension 3, mountain-car expects 2");
}

#[test]
fn cart_pole_hand_computed_steps_per_pole_mass() {
    // With F = 10a, m_tot = 1 + m_p, ml = 0.5 m_p (values from the formulas of docs/experiments.md §4.1).
    // E.g. m_p = 0.1, s = (0.1, 0.2, 0.05, -0.3), a = 1: temp = 9.091113..., θ̈ = -13.8252...,
    // ẍ = 9.7187..., so ẋ' = 0.2 + 0.02 ẍ = 0.39437..., θ̇' = -0.3 + 0.02 θ̈ = -0.57650...
    let cases = [
        (
            0.1,
            [
                0.10400000000000001,
                0.39437493421822034,
                0.044000000000000004,
                -0.5765041484814735,
            ],
            [
                -0.052000000000000005,
                -1.292781152458149,
                -0.134,
                1.0419898309354563,
            ],
        ),
        (
            0.2,
            [
                0.10400000000000001,
                0.38901963972363374,
                0.044000000000000004,
                -0.5684812458250335,
            ],
            [
                -0.052000000000000005,
                -1.28592792308149,
                -0.134,
                1.031825418438303,
            ],
        ),
        (
            0.5,
            [
                0.10400000000000001,
                0.37439133945021685,
                0.044000000000000004,
                -0.5465662177642171,
            ],
            [
                -0.052000000000000005,
                -1.2673037903823652,
                -0.134,
                1.0042029127914969,
            ],
        ),
    ];
    for (m, push_right, push_left) in cases {
        let env = CartPole { pole_mass: m };
        close(
            &env.step(&[0.1, 0.2, 0.05, -0.3], &[1.0]).unwrap(),
            &push_right,
            1e-14,
        );
        close(
            &env.step(&[-0.03, -1.1, -0.15, 0.8], &[-1.0]).unwrap(),
            &push_left,
            1e-14,
        );
    }
}

#[test]
fn cart_pole_terminal_thresholds() {
    let env = CartPole::default();
    assert_eq!(
        CartPole::THETA_THRESHOLD,
        12.0 * 2.0 * std::f64::consts::PI / 360.0
    );
    assert!((CartPole::THETA_THRESHOLD - 0.20944).abs() < 1e-5);
    assert!(!env.is_terminal(&[0.0, 0.0, 0.0, 0.0]));
    assert!(!env.is_terminal(&[2.4, 5.0, 0.0, 0.0]));
    assert!(!env.is_terminal(&[-2.4, 0.0, CartPole::THETA_THRESHOLD, 0.0]));
    assert!(!env.is_terminal(&[0.0, 0.0, -CartPole::THETA_THRESHOLD, 3.0]));
    assert!(env.is_terminal(&[2.4000001, 0.0, 0.0, 0.0]));
    assert!(env.is_terminal(&[-2.4000001, 0.0, 0.0, 0.0]));
    assert!(env.is_terminal(&[0.0, 0.0, 0.2095, 0.0]));
    assert!(env.is_terminal(&[0.0, 0.0, -0.2095, 0.0]));
    assert!(!env.is_terminal(&[0.0, 0.0, 0.0]));
    assert_eq!(env.termination(), Termination::Absorbing { value: 0.0 });
}

#[test]
fn cart_pole_members_differ() {
    let fleet = cart_pole_fleet();
    let s = [0.05, -0.4, 0.1, 0.6];
    for a in [[-1.0], [1.0]] {
        let next: Vec<Vec<f64>> = fleet
            .members
            .iter()
            .map(|m| m.step(&s, &a).unwrap())
            .collect();
        for i in 0..3 {
            for j in i + 1..3 {
                assert_ne!(next[i][1], next[j][1], "members {i} and {j}, ẋ");
                assert_ne!(next[i][3], next[j][3], "members {i} and {j}, θ̇");
            }
        }
    }
}

#[test]
fn cart_pole_description_and_errors() {
    let env = CartPole::default();
    assert_eq!(
        (
            env.name(),
            env.state_dim(),
            env.action_dim(),
            env.max_steps()
        ),
        ("cart-pole", 4, 1, 200)
    );
    assert_eq!(env.actions(), vec![vec![-1.0], vec![1.0]]);
    assert_eq!(env.state_bounds(), None);
    assert_eq!(env.sampling_bounds()[0], (-0.15, 0.15));
    assert_eq!(env.support_bounds()[0], (-4.8, 4.8));
    assert_eq!(env.support_bounds()[2], (-0.42, 0.42));
    let r = env.reward();
    assert_eq!(
        (r.dims, r.goal, r.sigma),
        (vec![0, 2], vec![0.0, 0.0], vec![0.2, 0.2])
    );
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let s = env.reset(&mut rng);
    assert!(s.len() == 4 && s.iter().all(|v| (-0.05..0.05).contains(v)));

    let s = [0.0; 4];
    for a in [0.0, 0.5, -2.0, 10.0] {
        assert!(
            matches!(env.step(&s, &[a]), Err(EnvError::ActionNotInGrid { .. })),
            "{a}"
        );
    }
    assert!(matches!(
        env.step(&s[..3], &[1.0]),
        Err(EnvError::StateDimension { .. })
    ));
    assert!(matches!(
        env.step(&[0.0, 0.0, f64::NAN, 0.0], &[1.0]),
        Err(EnvError::NonFinite { index: 2, .. })
    ));
    assert!(matches!(
        CartPole::new(-0.1),
        Err(EnvError::InvalidParameter { .. })
    ));
    assert!(matches!(
        CartPole { pole_mass: -0.1 }.step(&s, &[1.0]),
        Err(EnvError::InvalidParameter { .. })
    ));
}

#[test]
fn reward_spec_evaluates_a_normalised_gaussian() {
    let r = MountainCar::default().reward();
    let peak = 1.0 / (2.0 * std::f64::consts::PI * 0.05 * 0.05);
    assert!((r.evaluate(&[0.45, 0.0]).unwrap() - peak).abs() < 1e-9 * peak);
    let off = r.evaluate(&[0.5, 0.0]).unwrap();
    assert!((off - peak * (-0.5f64).exp()).abs() < 1e-9 * peak);
}

#[test]
fn reward_spec_rejects_bad_states_and_specs() {
    let r = MountainCar::default().reward();
    assert!(matches!(
        r.evaluate(&[0.45]),
        Err(EnvError::StateDimension {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        r.evaluate(&[f64::NAN, 0.0]),
        Err(EnvError::NonFinite { index: 0, .. })
    ));
    let mut short = r.clone();
    short.goal.pop();
    assert!(matches!(
        short.evaluate(&[0.45, 0.0]),
        Err(EnvError::InvalidParameter { .. })
    ));
    let mut flat = r.clone();
    flat.sigma[1] = 0.0;
    assert!(matches!(
        flat.evaluate(&[0.45, 0.0]),
        Err(EnvError::InvalidParameter { .. })
    ));
}
