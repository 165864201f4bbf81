//! The yaw row of N turbines (docs/wind-model.md §8): its dynamics against the wake model, the
//! two-turbine case against the wind farm's row, its fleet, and the optimisers of its yaws.

use envs::{
    Env, EnvError, PowerCurve, SerialRefine, Turbine, TurbineRow, WakeParams, WakeRow, YawRow,
    YawRowConfig, uniform, wind_farm_fleet, yaw_row_fleet,
};
use gprl::OutputKind;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn row(n: usize) -> YawRow {
    YawRow::new(YawRowConfig::new(n)).unwrap()
}

/// The same row built by hand: turbines at 0, 500, 1000, … m, efficiencies `etas`.
fn wake_row(etas: &[f64]) -> WakeRow {
    let turbines = etas
        .iter()
        .enumerate()
        .map(|(i, &efficiency)| Turbine {
            x: 500.0 * i as f64,
            y: 0.0,
            efficiency,
        })
        .collect();
    WakeRow::new(WakeParams::default(), PowerCurve::nrel_5mw(), turbines).unwrap()
}

#[test]
fn the_state_holds_the_controlled_yaws_and_the_power_above_zero_yaw() {
    for n in 2..=8 {
        let r = row(n);
        let dims = r.state_dims();
        assert_eq!((r.state_dim(), r.action_dim(), dims.len()), (n, n - 1, n));
        for (i, d) in dims[..n - 1].iter().enumerate() {
            assert_eq!(d.name, format!("yaw_{}", i + 1));
            assert!(d.model_input && d.output == OutputKind::Delta);
        }
        assert_eq!(dims[n - 1].name, "power");
        assert!(!dims[n - 1].model_input && dims[n - 1].output == OutputKind::Absolute);
        assert_eq!(r.power_unit_w(), 5e3 * n as f64);
        let hand = wake_row(&vec![1.0; n]);
        assert_eq!(
            r.zero_yaw_power_w(),
            hand.total_power(&vec![0.0; n]).unwrap()
        );
        assert_eq!(r.reset(&mut ChaCha8Rng::seed_from_u64(0)), vec![0.0; n]);
        // The unwaked power: every turbine at the first one's free-stream operating point.
        let single = hand.powers(&vec![0.0; n]).unwrap()[0];
        assert!((r.unwaked_power_w() - n as f64 * single).abs() < 1e-6 * single);
        let reward = r.reward();
        let free = r.power_entry(r.unwaked_power_w());
        assert_eq!(reward.dims, vec![n - 1]);
        assert!((reward.goal[0] - free).abs() < 1e-9 && reward.sigma == reward.goal);
    }
}

#[test]
fn steps_add_the_action_clip_to_45_degrees_and_take_the_power_from_the_wake_model() {
    let r = row(4);
    let hand = wake_row(&[1.0; 4]);
    let state = r.state_at(&[44.5, -10.0, 0.25]).unwrap();
    let next = r.step(&state, &[1.0, -1.0, 0.0]).unwrap();
    // 44.5 + 1 is clipped to 45; the others move by the action.
    let yaws = [45.0, -11.0, 0.25];
    for (got, want) in next[..3].iter().zip(yaws) {
        assert!((got * 45.0 - want).abs() < 1e-12, "{got} against {want}");
    }
    assert_eq!(next[0], 1.0);
    let mut all = next[..3].iter().map(|y| y * 45.0).collect::<Vec<_>>();
    all.push(0.0); // the last turbine faces the wind
    let watts = hand.total_power(&all).unwrap();
    assert_eq!(next[3], (watts - r.zero_yaw_power_w()) / r.power_unit_w());
    // The power entry of the state does not enter the dynamics.
    let mut other = state.clone();
    other[3] = 123.0;
    assert_eq!(r.step(&other, &[1.0, -1.0, 0.0]).unwrap(), next);
    // Clipping at −45° too.
    let low = r.step(&r.state_at(&[-45.0, 0.0, 0.0]).unwrap(), &[-1.0, 0.0, 0.0]);
    assert_eq!(low.unwrap()[0], -1.0);
}

#[test]
fn bad_steps_and_rows_are_errors() {
    let r = row(3);
    let s = r.zero_yaw_state();
    assert!(matches!(
        r.step(&s, &[0.5, 0.0]),
        Err(EnvError::ActionNotInGrid { .. })
    ));
    assert!(matches!(
        r.step(&s, &[0.0]),
        Err(EnvError::ActionDimension { .. })
    ));
    assert!(matches!(
        r.step(&s[..2], &[0.0, 0.0]),
        Err(EnvError::StateDimension { .. })
    ));
    assert!(matches!(
        r.step(&[f64::NAN, 0.0, 0.0], &[0.0, 0.0]),
        Err(EnvError::NonFinite { .. })
    ));
    for n in [0, 1, 9] {
        assert!(YawRow::new(YawRowConfig::new(n)).is_err(), "{n} turbines");
    }
    let with = |f: &dyn Fn(&mut YawRowConfig)| {
        let mut c = YawRowConfig::new(3);
        f(&mut c);
        YawRow::new(c)
    };
    assert!(with(&|c| c.efficiencies[1] = 0.0).is_err());
    assert!(with(&|c| c.efficiencies[2] = 1.1).is_err());
    assert!(with(&|c| c.spacing = -1.0).is_err());
    assert!(with(&|c| c.yaw_steps = vec![]).is_err());
    assert!(with(&|c| c.yaw_steps = vec![1.0, 1.0]).is_err());
    assert!(with(&|c| c.yaw_steps = vec![50.0]).is_err());
    assert!(with(&|c| c.wake.wind_speed = 0.0).is_err());
}

#[test]
fn actions_are_the_row_major_product_of_the_yaw_steps() {
    let r = row(3);
    let a = r.actions();
    assert_eq!(a.len(), 9);
    assert_eq!(a[0], vec![-1.0, -1.0]);
    assert_eq!(a[1], vec![-1.0, 0.0]);
    assert_eq!(a[3], vec![0.0, -1.0]);
    assert_eq!(a[8], vec![1.0, 1.0]);
    assert_eq!(row(6).actions().len(), 243);
    let mut c = YawRowConfig::new(3);
    c.yaw_steps = vec![-2.0, 2.0];
    let two = YawRow::new(c).unwrap();
    assert_eq!(
        two.actions(),
        vec![
            vec![-2.0, -2.0],
            vec![-2.0, 2.0],
            vec![2.0, -2.0],
            vec![2.0, 2.0]
        ]
    );
    assert!(two.step(&two.zero_yaw_state(), &[2.0, -2.0]).is_ok());
    assert!(two.step(&two.zero_yaw_state(), &[1.0, 0.0]).is_err());
}

#[test]
fn two_turbines_are_the_wind_farm_row_with_its_downstream_yaw_at_zero() {
    for (member, turbine_row) in yaw_row_fleet(2)
        .unwrap()
        .members
        .iter()
        .zip(&wind_farm_fleet().members)
    {
        let state = member.reset(&mut ChaCha8Rng::seed_from_u64(0));
        let wind = turbine_row.reset(&mut ChaCha8Rng::seed_from_u64(0));
        let mut s = state.clone();
        let mut w = wind.clone();
        for action in [1.0, 1.0, -1.0, 1.0, 1.0] {
            s = member.step(&s, &[action]).unwrap();
            w = turbine_row.step(&w, &[action, 0.0]).unwrap();
            assert_eq!(s[0], w[0]);
            assert_eq!(w[1], 0.0);
            // Both in 10 kW; the yaw row's power measured from zero yaw.
            assert!(
                (s[1] - (w[2] - wind[2])).abs() < 1e-9,
                "{} against {}",
                s[1],
                w[2] - wind[2]
            );
        }
    }
    // The target row in watts, at any upstream yaw.
    let (r, t) = (row(2), TurbineRow::new(1.0).unwrap());
    for yaw in [-40.0, -28.8, 0.0, 3.3, 29.0] {
        assert_eq!(
            r.total_power_w(&[yaw]).unwrap(),
            t.total_power_w(yaw, 0.0).unwrap()
        );
    }
}

#[test]
fn sampling_draws_the_controlled_yaws_only() {
    let r = row(5);
    let mut a = ChaCha8Rng::seed_from_u64(9);
    let mut b = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..50 {
        let s = r.sample_state(&mut a);
        let yaws: Vec<f64> = (0..4).map(|_| uniform(&mut b, -0.975, 0.975)).collect();
        assert_eq!(&s[..4], &yaws[..]);
        let degrees: Vec<f64> = yaws.iter().map(|y| y * 45.0).collect();
        assert_eq!(s[4], r.power_entry(r.total_power_w(&degrees).unwrap()));
        let bounds = r.sampling_bounds();
        assert!(
            s.iter()
                .zip(&bounds)
                .all(|(v, (lo, hi))| lo <= v && v <= hi)
        );
    }
}

#[test]
fn the_fleet_degrades_every_turbine_but_the_first() {
    for n in 2..=8 {
        let fleet = yaw_row_fleet(n).unwrap();
        assert_eq!((fleet.len(), fleet.samples.clone()), (8, vec![50; 8]));
        assert_eq!(fleet.name, format!("yaw-row-{n}"));
        for (m, eta) in [1.0, 0.9, 0.9, 0.9, 0.8, 0.8, 0.8, 0.8].iter().enumerate() {
            let mut etas = vec![*eta; n];
            etas[0] = 1.0;
            let hand = wake_row(&etas);
            let yaws: Vec<f64> = (0..n - 1).map(|i| -20.0 - i as f64).collect();
            let mut all = yaws.clone();
            all.push(0.0);
            let member = fleet.member(m).unwrap();
            let zero = member.reset(&mut ChaCha8Rng::seed_from_u64(0));
            let s = member.step(&zero, &vec![0.0; n - 1]).unwrap();
            assert_eq!(s, vec![0.0; n], "member {m}: zero yaw is the origin");
            let y = YawRow::new(YawRowConfig::with_efficiencies(etas)).unwrap();
            assert_eq!(
                y.total_power_w(&yaws).unwrap(),
                hand.total_power(&all).unwrap()
            );
        }
    }
    assert!(yaw_row_fleet(9).is_err() && yaw_row_fleet(1).is_err());
    assert!(envs::fleet_by_name("yaw-row-4").is_ok());
    for bad in ["yaw-row-9", "yaw-row-x", "yaw-row-"] {
        assert!(matches!(
            envs::fleet_by_name(bad),
            Err(EnvError::UnknownFleet(_))
        ));
    }
}

#[test]
fn rows_round_trip_through_json() {
    let mut c = YawRowConfig::with_efficiencies(vec![1.0, 0.9, 0.8]);
    c.spacing = 630.0;
    c.wake.wind_speed = 8.0;
    let r = YawRow::new(c).unwrap();
    let text = serde_json::to_string(&r).unwrap();
    let back: YawRow = serde_json::from_str(&text).unwrap();
    assert_eq!(back, r);
    let short: YawRow = serde_json::from_str(r#"{"efficiencies": [1, 1, 1]}"#).unwrap();
    assert_eq!(short, row(3));
    assert!(serde_json::from_str::<YawRow>(r#"{"efficiencies": [1]}"#).is_err());
}

/// Two turbines, one controlled yaw: serial refine finds the best yaw of a 0.01° scan of ±45°.
#[test]
fn serial_refine_finds_the_one_yaw_optimum_of_a_fine_scan() {
    let r = row(2);
    let scan = r.exhaustive_search(0.01).unwrap();
    assert_eq!(scan.evaluations, 9001);
    let sr = r.optimum();
    assert!(sr.power_w >= scan.power_w - 1e-9, "{sr:?} against {scan:?}");
    assert!(
        (sr.yaws_deg[0].abs() - scan.yaws_deg[0].abs()).abs() <= 0.01,
        "{sr:?} against {scan:?}"
    );
    // The known optimum of the paper's row (docs/wind-model.md §6): near 29° (the best integer).
    assert!((sr.yaws_deg[0].abs() - 28.8).abs() < 0.1, "{sr:?}");
    assert!(sr.gain_w() > 20_000.0 && sr.gain_w() < 21_000.0);
    assert_eq!(sr.gain_fraction(sr.power_w), 1.0);
    assert_eq!(sr.gain_fraction(sr.zero_yaw_power_w), 0.0);
}

/// Three turbines, two controlled yaws: serial refine agrees with an exhaustive search on a 0.5°
/// grid (and is at least as good: it refines to 0.001°), and no yaws on a 0.01° grid within 0.5°
/// of its answer beat it.
#[test]
fn serial_refine_agrees_with_exhaustive_search_on_three_turbines() {
    for etas in [vec![1.0, 1.0, 1.0], vec![1.0, 0.8, 0.8]] {
        let r = YawRow::new(YawRowConfig::with_efficiencies(etas)).unwrap();
        let grid = r.exhaustive_search(0.5).unwrap();
        assert_eq!(grid.evaluations, 181 * 181);
        let sr = r.optimum();
        assert!(sr.power_w >= grid.power_w, "{sr:?} against {grid:?}");
        assert!(
            (sr.power_w - grid.power_w) < 1e-3 * sr.gain_w(),
            "{sr:?} against {grid:?}"
        );
        let mut local = f64::NEG_INFINITY;
        for i in -50..=50 {
            for j in -50..=50 {
                let yaws = [
                    sr.yaws_deg[0] + 0.01 * f64::from(i),
                    sr.yaws_deg[1] + 0.01 * f64::from(j),
                ];
                local = local.max(r.total_power_w(&yaws).unwrap());
            }
        }
        assert!(sr.power_w >= local - 1e-3, "{sr:?}: {local} nearby");
        // Up to the row's mirror symmetry (every yaw's sign flipped).
        let sign = sr.yaws_deg[0].signum() * grid.yaws_deg[0].signum();
        for (a, b) in sr.yaws_deg.iter().zip(&grid.yaws_deg) {
            assert!((a - sign * b).abs() <= 0.5, "{sr:?} against {grid:?}");
        }
        // The gain is real: both turbines yawed, well above zero yaw.
        assert!(sr.yaws_deg.iter().all(|y| y.abs() > 20.0));
        assert!(sr.gain_w() > 0.05 * sr.zero_yaw_power_w);
    }
}

#[test]
fn optimiser_settings_are_checked() {
    let r = row(3);
    assert!(r.exhaustive_search(0.0).is_err());
    assert!(r.exhaustive_search(f64::NAN).is_err());
    assert!(row(8).exhaustive_search(0.5).is_err(), "181^7 points");
    for bad in [
        SerialRefine {
            coarse_yaws: 1,
            ..SerialRefine::default()
        },
        SerialRefine {
            refine_steps: 0,
            ..SerialRefine::default()
        },
    ] {
        assert!(r.serial_refine(&bad).is_err());
    }
    // One cycle of the coarse pass alone is the best yaw per turbine on the integer grid.
    let coarse = r
        .serial_refine(&SerialRefine {
            refinements: 0,
            max_cycles: 1,
            ..SerialRefine::default()
        })
        .unwrap();
    assert!(coarse.yaws_deg.iter().all(|y| y.fract() == 0.0));
    assert!(coarse.power_w <= r.optimum().power_w);
}
