//! Batch sampling, fleets, the JSON-lines driver, and proptests of every env's `step`.

use envs::{
    EnvError, Fleet, cart_pole_fleet, fleet_by_name, mountain_car_fleet,
    mountain_car_sensitivity_fleet, sample_batch, wind_farm_fleet,
};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn all_fleets() -> Vec<Fleet> {
    vec![mountain_car_fleet(), cart_pole_fleet(), wind_farm_fleet()]
}

#[test]
fn fleets_of_the_paper() {
    let mc = mountain_car_fleet();
    let powers: Vec<String> = mc.members.iter().map(|m| format!("{m:?}")).collect();
    assert_eq!(
        powers,
        [
            "MountainCar { power: 0.0015 }",
            "MountainCar { power: 0.001 }",
            "MountainCar { power: 0.0001 }"
        ]
    );
    assert_eq!(mc.samples, [20, 100, 100]);
    let cp = cart_pole_fleet();
    assert_eq!(cp.samples, [5, 50, 50]);
    assert_eq!(
        format!("{:?}", cp.members[2]),
        "CartPole { pole_mass: 0.5 }"
    );
    let wf = wind_farm_fleet();
    assert_eq!(wf.len(), 8);
    assert_eq!(wf.samples, [50; 8]);
    assert_eq!(wf.total_samples(), 400);
    let s = mountain_car_sensitivity_fleet(7e-4);
    assert_eq!(
        format!("{:?}", s.members[1]),
        "MountainCar { power: 0.0007 }"
    );
    assert_eq!(
        format!("{:?}", s.members[0]),
        "MountainCar { power: 0.0015 }"
    );
    assert_eq!(s.samples, [20, 100, 100]);
    for name in ["mountain-car", "cart-pole", "wind-farm"] {
        let f = fleet_by_name(name).unwrap();
        assert_eq!(f.name, name);
        assert!(f.members.iter().all(|m| m.name() == name));
    }
    assert!(matches!(
        fleet_by_name("pendulum"),
        Err(EnvError::UnknownFleet(_))
    ));
    assert!(matches!(
        mc.member(3),
        Err(EnvError::MemberOutOfRange { .. })
    ));
}

#[test]
fn identical_seeds_give_identical_batches() {
    for fleet in all_fleets() {
        let a = fleet.sample(&mut ChaCha8Rng::seed_from_u64(42)).unwrap();
        let b = fleet.sample(&mut ChaCha8Rng::seed_from_u64(42)).unwrap();
        assert_eq!(a, b, "{}", fleet.name);
        let c = fleet.sample(&mut ChaCha8Rng::seed_from_u64(43)).unwrap();
        assert_ne!(a, c, "{}", fleet.name);
        for (k, batch) in a.iter().enumerate() {
            assert_ne!(batch, &c[k], "{} member {k}", fleet.name);
        }
    }
}

#[test]
fn batches_have_the_right_counts_and_contents() {
    for fleet in all_fleets() {
        let batches = fleet.sample(&mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!(
            batches.iter().map(Vec::len).collect::<Vec<_>>(),
            fleet.samples,
            "{}",
            fleet.name
        );
        for (member, batch) in fleet.members.iter().zip(&batches) {
            let bounds = member.sampling_bounds();
            let grid = member.actions();
            for t in batch {
                assert_eq!(t.state.len(), member.state_dim());
                for (d, (&v, &(lo, hi))) in t.state.iter().zip(&bounds).enumerate() {
                    assert!(
                        v >= lo && v < hi,
                        "{}: state[{d}] = {v} outside [{lo}, {hi})",
                        fleet.name
                    );
                }
                assert!(grid.contains(&t.action));
                assert_eq!(member.step(&t.state, &t.action).unwrap(), t.next_state);
            }
        }
        // The batches are those of sample_batch drawn member by member from one generator.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (k, member) in fleet.members.iter().enumerate() {
            let b = sample_batch(member.as_ref(), fleet.samples[k], &mut rng).unwrap();
            assert_eq!(b, batches[k]);
        }
    }
}

#[test]
fn sampling_draw_order_is_as_documented() {
    use rand::RngExt;
    let fleet = mountain_car_fleet();
    let car = fleet.target();
    let batch = sample_batch(car, 3, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let actions = car.actions();
    for t in &batch {
        let u0: f64 = rng.random();
        let u1: f64 = rng.random();
        let a = rng.random_range(0..actions.len());
        assert_eq!(t.state, vec![-1.1 + (0.55 - -1.1) * u0, -1.0 + 2.0 * u1]);
        assert_eq!(t.action, actions[a]);
    }
    // The turbine row draws its two yaws only; the power entry is computed.
    let row = wind_farm_fleet();
    let row = row.target();
    let batch = sample_batch(row, 2, &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for t in &batch {
        let u0: f64 = rng.random();
        let u1: f64 = rng.random();
        let a = rng.random_range(0..9usize);
        let up = -0.975 + 1.95 * u0;
        let down = -0.975 + 1.95 * u1;
        assert_eq!(t.state[..2], [up, down]);
        assert_eq!(t.action, row.actions()[a]);
        let s = row.step(&[up, down, 0.0], &[0.0, 0.0]).unwrap();
        assert_eq!(t.state[2], s[2]);
    }
}

#[test]
fn sample_counts_must_match_members() {
    let mut fleet = cart_pole_fleet();
    fleet.samples.pop();
    assert!(matches!(
        fleet.sample(&mut ChaCha8Rng::seed_from_u64(0)),
        Err(EnvError::SampleCounts { .. })
    ));
    assert!(Fleet::new("x", fleet.members.clone(), vec![1]).is_err());
    // An invalid sensitivity level is reported when sampling.
    let bad = mountain_car_sensitivity_fleet(-1e-4);
    assert!(matches!(
        bad.sample(&mut ChaCha8Rng::seed_from_u64(0)),
        Err(EnvError::InvalidParameter { .. })
    ));
}

#[test]
fn json_lines_driver() {
    let input = "{\"state\": [-0.5, 0.0], \"action\": [1.0]}\n\n{\"state\": [0.44, 1.0], \"action\": [0.3]}\n";
    let mut out = Vec::new();
    envs::step_json_lines("mountain-car", 0, input.as_bytes(), &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<envs::StepResponse> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    let car = mountain_car_fleet();
    assert_eq!(
        lines[0].next_state,
        car.target().step(&[-0.5, 0.0], &[1.0]).unwrap()
    );
    assert!(!lines[0].terminal);
    assert!(lines[1].terminal);

    // Other members and fleets.
    let mut out = Vec::new();
    envs::step_json_lines(
        "cart-pole",
        2,
        "{\"state\":[0,0,0.3,0],\"action\":[-1]}".as_bytes(),
        &mut out,
    )
    .unwrap();
    let r: envs::StepResponse = serde_json::from_slice(&out).unwrap();
    assert_eq!(
        r.next_state,
        cart_pole_fleet().members[2]
            .step(&[0.0, 0.0, 0.3, 0.0], &[-1.0])
            .unwrap()
    );
    assert!(r.terminal);
    let mut out = Vec::new();
    envs::step_json_lines(
        "wind-farm",
        7,
        "{\"state\":[0,0,0],\"action\":[1,0]}".as_bytes(),
        &mut out,
    )
    .unwrap();
    let r: envs::StepResponse = serde_json::from_slice(&out).unwrap();
    assert_eq!(
        r.next_state,
        wind_farm_fleet().members[7]
            .step(&[0.0, 0.0, 0.0], &[1.0, 0.0])
            .unwrap()
    );

    // A bad line is answered with an error naming it, and the exchange goes on.
    let errors = |fleet: &str, member: usize, input: &str| -> Vec<Option<String>> {
        let mut out = Vec::new();
        envs::step_json_lines(fleet, member, input.as_bytes(), &mut out).unwrap();
        String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                v.get("error").map(|e| e.as_str().unwrap().to_string())
            })
            .collect()
    };
    let ok = "{\"state\": [-0.5, 0.0], \"action\": [1.0]}\n";
    let got = errors("mountain-car", 0, &format!("{ok}not json\n{ok}"));
    assert_eq!(got.len(), 3);
    assert!(got[0].is_none() && got[2].is_none());
    assert!(
        got[1]
            .as_ref()
            .unwrap()
            .starts_with("line 2: invalid JSON input")
    );
    let got = errors("mountain-car", 0, "{\"state\": [1], \"actions\": [1]}");
    assert!(
        got[0]
            .as_ref()
            .unwrap()
            .starts_with("line 1: invalid JSON input")
    );
    let got = errors(
        "mountain-car",
        0,
        &format!("{ok}{ok}{{\"state\": [0.1], \"action\": [1]}}"),
    );
    assert_eq!(
        got[2].as_deref(),
        Some("line 3: state has dimension 1, mountain-car expects 2")
    );
    let got = errors("cart-pole", 0, "{\"state\":[0,0,0,0],\"action\":[0.5]}");
    assert!(
        got[0]
            .as_ref()
            .unwrap()
            .starts_with("line 1: action [0.5] is not in")
    );
    // An unknown fleet or member ends the driver before any line.
    let err = |fleet: &str, member: usize| {
        envs::step_json_lines(fleet, member, ok.as_bytes(), Vec::new()).unwrap_err()
    };
    assert!(matches!(
        err("wind-farm", 8),
        EnvError::MemberOutOfRange {
            member: 8,
            members: 8,
            ..
        }
    ));
    assert!(matches!(err("acrobot", 0), EnvError::UnknownFleet(_)));
}

fn in_bounds(state: &[f64], bounds: &[(f64, f64)]) -> bool {
    state
        .iter()
        .zip(bounds)
        .all(|(&v, &(lo, hi))| v >= lo && v <= hi)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn mountain_car_step_stays_in_bounds_and_is_deterministic(
        member in 0usize..3, x in -1.5f64..1.0, v in -1.5f64..1.5, a in -3.0f64..3.0,
    ) {
        let fleet = mountain_car_fleet();
        let env = fleet.member(member).unwrap();
        let s = env.step(&[x, v], &[a]).unwrap();
        prop_assert!(in_bounds(&s, &env.state_bounds().unwrap()), "{s:?}");
        let again = env.step(&[x, v], &[a]).unwrap();
        prop_assert_eq!(s.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        again.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    }

    #[test]
    fn cart_pole_step_is_deterministic_and_finite(
        member in 0usize..3, x in -5.0f64..5.0, xd in -3.0f64..3.0, th in -0.5f64..0.5,
        thd in -3.0f64..3.0, right in any::<bool>(),
    ) {
        let fleet = cart_pole_fleet();
        let env = fleet.member(member).unwrap();
        let a = [if right { 1.0 } else { -1.0 }];
        let s = env.step(&[x, xd, th, thd], &a).unwrap();
        prop_assert!(s.iter().all(|v| v.is_finite()));
        prop_assert_eq!(s, env.step(&[x, xd, th, thd], &a).unwrap());
    }

    #[test]
    fn wind_farm_step_stays_in_bounds_and_is_deterministic(
        member in 0usize..8, up in -1.0f64..=1.0, down in -1.0f64..=1.0, p in 0.0f64..200.0,
        action in 0usize..9,
    ) {
        let fleet = wind_farm_fleet();
        let env = fleet.member(member).unwrap();
        let a = env.actions()[action].clone();
        let s = env.step(&[up, down, p], &a).unwrap();
        prop_assert!(in_bounds(&s, &env.state_bounds().unwrap()), "{s:?}");
        prop_assert!(s[2] > 50.0 && s[2] < 105.0, "power {}", s[2]);
        prop_assert_eq!(s, env.step(&[up, down, p], &a).unwrap());
    }

    #[test]
    fn sampling_is_deterministic_per_seed(seed in any::<u64>(), which in 0usize..3) {
        let fleet = &all_fleets()[which];
        let env = fleet.target();
        let a = sample_batch(env, 5, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let b = sample_batch(env, 5, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        prop_assert_eq!(a, b);
    }
}
