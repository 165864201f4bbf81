//! The wake model against the check values of docs/wind-model.md §6, symmetries and reference lines, and
//! the turbine-row environment built on it.

use envs::{
    Env, EnvError, NREL_5MW_CSV, PowerCurve, Termination, Turbine, TurbineRow, TurbineRowConfig,
    WakeParams, WakeRow,
};
use gprl::OutputKind;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn assert_rel(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        rel(got, want) <= tol,
        "{what}: got {got:.16e}, want {want:.16e} (relative error {:.2e})",
        rel(got, want)
    );
}

fn row(eta_down: f64) -> TurbineRow {
    TurbineRow::new(eta_down).unwrap()
}

#[test]
fn check_values_to_1e9_relative() {
    // yaw up, yaw down, η down, P up, P down, total (docs/wind-model.md §6).
    let table = [
        (
            0.0,
            0.0,
            1.0,
            704994.6005627943,
            322376.576964511,
            1027371.1775273052,
        ),
        (
            29.0,
            0.0,
            1.0,
            548032.1000056971,
            499855.8781750439,
            1047887.978180741,
        ),
        (
            25.5,
            3.25,
            1.0,
            581438.3833374275,
            463943.00723861,
            1045381.3905760376,
        ),
        (
            0.0,
            0.0,
            0.9,
            704994.6005627943,
            290138.9192680598,
            995133.5198308541,
        ),
    ];
    for (up, down, eta, p_up, p_down, total) in table {
        let r = row(eta);
        let ops = r.operating_points(up, down).unwrap();
        let case = format!("yaws ({up}, {down}), eta {eta}");
        assert_rel(ops[0].power, p_up, 1e-9, &format!("P up, {case}"));
        assert_rel(ops[1].power, p_down, 1e-9, &format!("P down, {case}"));
        assert_rel(
            r.total_power_w(up, down).unwrap(),
            total,
            1e-9,
            &format!("total, {case}"),
        );
        assert_rel(ops[0].power + ops[1].power, total, 1e-9, &case);
    }
}

#[test]
fn upstream_rotor_speed_and_power_law() {
    let r = row(1.0);
    for yaw in [-45.0, -29.0, -7.5, 0.0, 1.0, 13.0, 29.0, 44.0, 45.0] {
        let ops = r.operating_points(yaw, 3.0).unwrap();
        assert_rel(ops[0].rotor_speed, 5.887988725240845, 1e-12, "upstream V");
        let cos: f64 = yaw.to_radians().cos();
        let want = 704994.6005627943 * cos.powf(1.88);
        assert_rel(
            ops[0].power,
            want,
            1e-9,
            &format!("upstream power at {yaw}°"),
        );
    }
}

#[test]
fn near_wake_length_and_initial_widths_at_zero_yaw() {
    let r = row(1.0);
    let ct = r.operating_points(0.0, 0.0).unwrap()[0].ct;
    let g = WakeParams::default().wake_geometry(ct, 0.0);
    assert_rel(g.near_wake_length, 384.8973193556313, 1e-9, "x0 - x_t");
    let want = 126.0 / (2.0 * 2f64.sqrt());
    assert_rel(g.sigma_y0, want, 1e-12, "sigma_y0");
    assert_rel(g.sigma_z0, want, 1e-12, "sigma_z0");
    assert_eq!(g.initial_deflection, 0.0);
    // Yawed, the near wake shortens and the wake is pushed toward -y for a positive yaw.
    let yawed = WakeParams::default().wake_geometry(ct, 20.0);
    assert!(yawed.near_wake_length < g.near_wake_length);
    assert!(yawed.initial_deflection < 0.0);
    assert!(yawed.sigma_y0 < yawed.sigma_z0);
}

#[test]
fn symmetric_in_each_yaw() {
    let r = row(1.0);
    for (a, b) in [
        (29.0, 0.0),
        (25.5, 3.25),
        (10.0, -7.0),
        (41.0, 17.5),
        (3.0, 44.0),
    ] {
        let p = r.total_power_w(a, b).unwrap();
        for (sa, sb) in [(-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
            let q = r.total_power_w(sa * a, sb * b).unwrap();
            assert_rel(
                q,
                p,
                1e-12,
                &format!("P({a}, {b}) against P({}, {})", sa * a, sb * b),
            );
        }
    }
}

#[test]
fn integer_yaw_optimum_and_current_practice() {
    let r = row(1.0);
    let best = r.integer_yaw_optimum();
    assert!(
        best.yaw_up_deg.abs() == 29.0 && best.yaw_down_deg == 0.0,
        "optimum at ({}, {})",
        best.yaw_up_deg,
        best.yaw_down_deg
    );
    assert_rel(best.power_w, 1047887.978, 1e-9, "optimum");
    assert_rel(
        r.total_power_w(best.yaw_up_deg, best.yaw_down_deg).unwrap(),
        best.power_w,
        0.0,
        "power at the optimum's yaws",
    );
    assert_rel(
        r.total_power_w(-29.0, 0.0).unwrap(),
        best.power_w,
        1e-12,
        "mirror optimum",
    );
    // The same scan written out: no integer yaw pair beats the optimum by more than 1 µW.
    for up in -45..=45 {
        for down in -45..=45 {
            let p = r.total_power_w(f64::from(up), f64::from(down)).unwrap();
            assert!(p <= best.power_w + 1e-6, "({up}, {down}): {p} W");
        }
    }
    assert_rel(
        r.current_practice_power_w(),
        1027371.178,
        1e-9,
        "current practice",
    );
    assert_eq!(
        r.current_practice_power_w(),
        r.total_power_w(0.0, 0.0).unwrap()
    );
}

#[test]
fn efficiency_scales_downstream_power_only() {
    let full = row(1.0).operating_points(12.0, -4.0).unwrap();
    let worn = row(0.8).operating_points(12.0, -4.0).unwrap();
    assert_eq!(full[0], worn[0]);
    assert_rel(worn[1].power, 0.8 * full[1].power, 1e-14, "eta 0.8");
    assert_eq!(full[1].rotor_speed, worn[1].rotor_speed);
}

#[test]
fn embedded_nrel_5mw_table() {
    // The table is crates/envs/data/nrel_5mw_power_thrust.csv, embedded at compile time: its
    // header, first and last knots.
    let lines: Vec<&str> = NREL_5MW_CSV.lines().collect();
    assert_eq!(
        lines[0],
        "wind_speed_m_s,power_coefficient_cp,thrust_coefficient_ct"
    );
    assert_eq!(lines[1], "0.0,0.0,1.10610965");
    assert_eq!(lines.last(), Some(&"30.0,0.0,0.0"));
    let curve = PowerCurve::nrel_5mw();
    let (v, cp, ct) = curve.knots();
    assert_eq!((v.len(), cp.len(), ct.len()), (28, 28, 28));
    assert!((curve.interpolate_cp(2.5) - 0.15643578).abs() < 1e-15); // scipy-style: at a knot up to rounding
    assert_eq!(curve.cp(-1.0), 0.0);
    assert_eq!(curve.ct(-1.0), 0.99);
    assert_eq!(curve.ct(1.0), 0.9999); // the table's Ct exceeds 1 at low speeds
    assert_eq!(curve.ct(35.0), 0.0001); // extrapolated below 0
    assert_eq!(curve.cp(35.0), 0.0);
    // Linear extrapolation beyond the last knot, unclamped.
    let slope = (0.0 - 0.04889237) / (30.0 - 24.56926707);
    assert!((curve.interpolate_cp(31.0) - slope).abs() < 1e-15);
}

#[test]
fn rows_of_any_length_and_generic_sites() {
    let t = |x: f64| Turbine {
        x,
        y: 0.0,
        efficiency: 1.0,
    };
    // Order of the turbines in the input does not matter.
    let params = WakeParams::default();
    let a = WakeRow::new(
        params,
        PowerCurve::nrel_5mw(),
        vec![t(0.0), t(500.0), t(1000.0)],
    )
    .unwrap();
    let b = WakeRow::new(
        params,
        PowerCurve::nrel_5mw(),
        vec![t(1000.0), t(0.0), t(500.0)],
    )
    .unwrap();
    let pa = a.powers(&[10.0, -5.0, 0.0]).unwrap();
    let pb = b.powers(&[0.0, 10.0, -5.0]).unwrap();
    assert_eq!(pa, vec![pb[1], pb[2], pb[0]]);
    // The third turbine sits in two wakes and produces less than the second.
    let p0 = a.powers(&[0.0, 0.0, 0.0]).unwrap();
    assert!(p0[2] < p0[1] && p0[1] < p0[0], "{p0:?}");
    // The two-turbine prefix is unchanged by a third turbine downstream.
    let two = WakeRow::new(params, PowerCurve::nrel_5mw(), vec![t(0.0), t(500.0)]).unwrap();
    assert_eq!(two.powers(&[10.0, -5.0]).unwrap()[..], pa[..2]);
    // Short spacings (near wake), high and low wind, strong shear: finite, non-negative power.
    for (spacing, wind, shear, ti) in [
        (100.0, 6.0, 0.12, 0.1),
        (40.0, 6.0, 0.12, 0.1),
        (300.0, 2.0, 0.12, 0.06),
        (300.0, 3.0, 0.0, 0.1),
        (500.0, 11.0, 0.2, 0.15),
        (500.0, 24.0, 0.3, 0.0),
        (700.0, 28.0, 0.5, 0.1),
    ] {
        let config = TurbineRowConfig {
            spacing,
            wake: WakeParams {
                wind_speed: wind,
                shear,
                turbulence_intensity: ti,
                ..WakeParams::default()
            },
            ..TurbineRowConfig::default()
        };
        let r = TurbineRow::from_config(config).unwrap();
        for (up, down) in [(0.0, 0.0), (25.0, -10.0), (-45.0, 45.0), (7.0, 0.0)] {
            let ops = r.operating_points(up, down).unwrap();
            for op in ops {
                assert!(
                    op.power.is_finite() && op.power >= 0.0,
                    "{spacing} {wind} {shear}: {op:?}"
                );
                assert!(op.rotor_speed.is_finite());
            }
            assert!(ops[1].rotor_speed <= ops[0].rotor_speed + 1e-12);
        }
    }
    // At 100 m the downstream rotor is in the near wake: steering has little effect there.
    let near = TurbineRow::from_config(TurbineRowConfig {
        spacing: 100.0,
        ..Default::default()
    })
    .unwrap();
    let g =
        WakeParams::default().wake_geometry(near.operating_points(0.0, 0.0).unwrap()[0].ct, 0.0);
    assert!(g.near_wake_length > 100.0);
}

#[test]
fn near_and_far_wake_join_continuously() {
    // Moving the downstream turbine across x0 changes its rotor speed continuously.
    let params = WakeParams::default();
    let probe = |x: f64, yaw: f64| {
        let t = |x: f64| Turbine {
            x,
            y: 0.0,
            efficiency: 1.0,
        };
        let r = WakeRow::new(params, PowerCurve::nrel_5mw(), vec![t(0.0), t(x)]).unwrap();
        r.evaluate(&[yaw, 0.0]).unwrap()[1].rotor_speed
    };
    for yaw in [0.0, 20.0] {
        let ct = WakeRow::new(
            params,
            PowerCurve::nrel_5mw(),
            vec![Turbine {
                x: 0.0,
                y: 0.0,
                efficiency: 1.0,
            }],
        )
        .unwrap()
        .evaluate(&[0.0])
        .unwrap()[0]
            .ct;
        let x0 = params.wake_geometry(ct, yaw).near_wake_length;
        let before = probe(x0 - 1e-7, yaw);
        let after = probe(x0 + 1e-7, yaw);
        assert!(
            (before - after).abs() < 1e-7,
            "yaw {yaw}: {before} vs {after}"
        );
    }
}

#[test]
fn turbine_row_env() {
    let r = row(1.0);
    assert_eq!(r.name(), "wind-farm");
    assert_eq!((r.state_dim(), r.action_dim(), r.max_steps()), (3, 2, 50));
    let dims = r.state_dims();
    assert_eq!(dims.len(), 3);
    assert!(dims[0].model_input && dims[1].model_input && !dims[2].model_input);
    assert_eq!(
        dims.iter().map(|d| d.output).collect::<Vec<_>>(),
        [OutputKind::Delta, OutputKind::Delta, OutputKind::Absolute]
    );
    let actions = r.actions();
    assert_eq!(actions.len(), 9);
    assert_eq!(actions[0], vec![-1.0, -1.0]);
    assert_eq!(actions[1], vec![-1.0, 0.0]);
    assert_eq!(actions[3], vec![0.0, -1.0]);
    assert_eq!(actions[8], vec![1.0, 1.0]);
    assert_eq!(r.termination(), Termination::Never);
    let reward = r.reward();
    assert_eq!(
        (reward.dims, reward.goal, reward.sigma),
        (vec![2], vec![107.0], vec![5.0])
    );

    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let start = r.reset(&mut rng);
    assert_eq!(start[..2], [0.0, 0.0]);
    assert_rel(start[2], 102.73711775273052, 1e-9, "start power");
    assert!(!r.is_terminal(&start));

    // Stepping the upstream yaw to 29° one degree at a time reaches the optimum.
    let mut s = start;
    for _ in 0..29 {
        s = r.step(&s, &[1.0, 0.0]).unwrap();
    }
    assert!((s[0] * 45.0 - 29.0).abs() < 1e-12);
    assert_rel(s[2], 104.7887978180741, 1e-9, "power after 29 steps");
    // The input power entry does not matter.
    let mut other = s.clone();
    other[2] = 55.0;
    assert_eq!(
        r.step(&s, &[0.0, 1.0]).unwrap(),
        r.step(&other, &[0.0, 1.0]).unwrap()
    );
    // Yaws clip at ±45°.
    let edge = r.step(&[1.0, -1.0, 80.0], &[1.0, -1.0]).unwrap();
    assert_eq!(edge[..2], [1.0, -1.0]);
    assert_rel(
        edge[2],
        r.total_power_w(45.0, -45.0).unwrap() / 1e4,
        1e-15,
        "clipped",
    );
}

#[test]
fn turbine_row_errors() {
    for eta in [0.0, -0.5, 1.1, f64::NAN] {
        assert!(
            matches!(TurbineRow::new(eta), Err(EnvError::InvalidParameter { .. })),
            "{eta}"
        );
    }
    for spacing in [0.0, -100.0, f64::INFINITY] {
        let config = TurbineRowConfig {
            spacing,
            ..Default::default()
        };
        assert!(matches!(
            TurbineRow::from_config(config),
            Err(EnvError::InvalidParameter { .. })
        ));
    }
    let bad_wind = TurbineRowConfig {
        wake: WakeParams {
            wind_speed: -3.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(TurbineRow::from_config(bad_wind).is_err());
    let r = row(1.0);
    let s = [0.0, 0.0, 100.0];
    assert!(matches!(
        r.step(&s, &[0.5, 0.0]),
        Err(EnvError::ActionNotInGrid { .. })
    ));
    assert!(matches!(
        r.step(&s, &[2.0, 0.0]),
        Err(EnvError::ActionNotInGrid { .. })
    ));
    assert!(matches!(
        r.step(&s, &[1.0]),
        Err(EnvError::ActionDimension { .. })
    ));
    assert!(matches!(
        r.step(&s[..2], &[1.0, 0.0]),
        Err(EnvError::StateDimension { .. })
    ));
    assert!(matches!(
        r.step(&[f64::NAN, 0.0, 1.0], &[1.0, 0.0]),
        Err(EnvError::NonFinite { .. })
    ));
    assert!(matches!(
        r.row().total_power(&[0.0]),
        Err(EnvError::YawCount { .. })
    ));
    assert!(matches!(
        r.row().total_power(&[90.0, 0.0]),
        Err(EnvError::InvalidParameter { .. })
    ));
    assert!(PowerCurve::new(vec![1.0, 1.0], vec![0.0, 0.0], vec![0.0, 0.0]).is_err());
    assert!(PowerCurve::from_csv("v,cp,ct\n1,0.1\n").is_err());
}

#[test]
fn turbine_row_serde_round_trip() {
    let r = TurbineRow::from_config(TurbineRowConfig {
        downstream_efficiency: 0.9,
        spacing: 450.0,
        ..Default::default()
    })
    .unwrap();
    let json = serde_json::to_string(&r).unwrap();
    let back: TurbineRow = serde_json::from_str(&json).unwrap();
    assert_eq!(back, r);
    // A partial config takes the defaults; an invalid one is rejected.
    let partial: TurbineRow = serde_json::from_str(r#"{"downstream_efficiency": 0.8}"#).unwrap();
    assert_eq!(partial.downstream_efficiency(), 0.8);
    assert_eq!(partial.spacing(), 500.0);
    assert!(serde_json::from_str::<TurbineRow>(r#"{"spacing": -1}"#).is_err());
}

#[test]
fn turbine_row_debug_is_short() {
    assert_eq!(
        format!("{:?}", row(0.9)),
        "TurbineRow { downstream_efficiency: 0.9, upstream_efficiency: 1.0, spacing: 500.0, \
         wind_speed: 6.0, turbulence_intensity: 0.1, shear: 0.12, .. }"
    );
}
