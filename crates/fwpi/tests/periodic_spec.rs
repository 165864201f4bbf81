//! A spec with a periodic (angle) dimension: data recorded wrapped or unwrapped give the same
//! agent, the change of the angle is modelled the short way round, and an angle recorded
//! wrapped but not declared periodic draws a warning naming it.

use std::f64::consts::PI;

use fwpi::{
    BenchmarkName, FleetTransitions, MemberData, ModelKind, Planner, ProblemSpec, RewardTerm,
    SupportSpec, TerminationSpec, learn_from_data,
};
use gprl::SupportDesign;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A pendulum (gymnasium's: θ = 0 upright, dt = 0.05 s, g = 10, m = l = 1, |ω| ≤ 8): the angle
/// in [−π, π) declared periodic or not, ω in [−8, 8], a torque in [−2, 2].
fn pendulum_spec(periodic: bool) -> ProblemSpec {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    spec.name = "pendulum".into();
    let (theta, omega) = (&mut spec.state[0].clone(), &mut spec.state[1].clone());
    theta.name = "theta".into();
    (theta.low, theta.high, theta.scale, theta.offset) = (-PI, PI, 1.0, 0.0);
    theta.periodic = periodic;
    omega.name = "omega".into();
    (omega.low, omega.high, omega.scale, omega.offset) = (-8.0, 8.0, 8.0, 0.0);
    spec.state = vec![theta.clone(), omega.clone()];
    let torque = &mut spec.action.dims[0];
    torque.name = "torque".into();
    (torque.low, torque.high, torque.scale) = (-2.0, 2.0, 2.0);
    spec.action.grid = vec![vec![-2.0], vec![0.0], vec![2.0]];
    spec.reward = vec![RewardTerm {
        dim: "theta".into(),
        goal: 0.0,
        width: 0.5,
    }];
    spec.termination = TerminationSpec::Never;
    // No goal region, so no absorbing goal (the mountain car's setting is refused here).
    spec.learn.goal = fwpi::GoalInPlanning::Ignore;
    spec.support = Some(SupportSpec {
        design: SupportDesign::Grid {
            points_per_dim: vec![8, 6],
        },
        bounds: None,
    });
    spec.learn.policy_iteration.max_iterations = 4;
    spec
}

type Rows = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// `n` transitions from uniform states and torques; θ as a wrapped sensor reads it (in
/// [−π, π)), or as a counter of turns (unwrapped: each transition shifted by a random whole
/// number of turns, its next angle continuing from its angle).
fn pendulum_data(n: usize, seed: u64, wrapped: bool) -> Rows {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let wrap = |t: f64| (t + PI).rem_euclid(2.0 * PI) - PI;
    let mut rows: Rows = Default::default();
    for _ in 0..n {
        let theta: f64 = rng.random_range(-PI..PI);
        let omega: f64 = rng.random_range(-8.0..8.0);
        let u: f64 = rng.random_range(-2.0..2.0);
        let turns = f64::from(rng.random_range(-2i32..=2));
        let next_omega = (omega + (15.0 * theta.sin() + 3.0 * u) * 0.05).clamp(-8.0, 8.0);
        let next_theta = theta + next_omega * 0.05;
        let (s, t) = if wrapped {
            (theta, wrap(next_theta))
        } else {
            (theta + 2.0 * PI * turns, next_theta + 2.0 * PI * turns)
        };
        rows.0.push(vec![s, omega]);
        rows.1.push(vec![u]);
        rows.2.push(vec![t, next_omega]);
    }
    rows
}

fn transitions(spec: &ProblemSpec, rows: &Rows) -> FleetTransitions {
    let problem = spec.check().unwrap();
    let members = [MemberData {
        name: "target".into(),
        states: rows.0.clone(),
        actions: rows.1.clone(),
        next_states: rows.2.clone(),
    }];
    FleetTransitions::from_rows("pendulum", &members, &problem).unwrap()
}

#[test]
fn wrapped_and_unwrapped_recordings_give_the_same_agent() {
    let spec = pendulum_spec(true);
    let problem = spec.check().unwrap();
    let wrapped = transitions(&spec, &pendulum_data(60, 3, true));
    let unwrapped = transitions(&spec, &pendulum_data(60, 3, false));
    assert!(wrapped.warnings().is_empty() && unwrapped.warnings().is_empty());
    let a = learn_from_data(&problem, &wrapped, "target", ModelKind::Single, 5).unwrap();
    let b = learn_from_data(&problem, &unwrapped, "target", ModelKind::Single, 5).unwrap();
    let (la, lb) = (
        &a.diagnostics().model_log_likelihoods,
        &b.diagnostics().model_log_likelihoods,
    );
    for (x, y) in la.iter().zip(lb) {
        assert!(
            (x - y).abs() <= 1e-6 * x.abs().max(1.0),
            "{la:?} against {lb:?}"
        );
    }
    let (va, vb) = (
        &a.diagnostics().support_values,
        &b.diagnostics().support_values,
    );
    for (x, y) in va.iter().zip(vb) {
        assert!((x - y).abs() <= 1e-6 * x.abs().max(1.0), "{x} against {y}");
    }
    // The same answers, whichever way the state is written.
    for k in 0..40 {
        let theta = -PI + 2.0 * PI * (k as f64 + 0.5) / 40.0;
        let omega = -6.0 + 0.3 * k as f64;
        let act = |agent: &fwpi::Agent, t: f64| agent.act(&[t, omega]).unwrap();
        assert_eq!(act(&a, theta), act(&b, theta));
        assert_eq!(act(&a, theta), act(&a, theta + 2.0 * PI));
        assert_eq!(act(&a, theta), act(&b, theta - 4.0 * PI));
    }
}

/// The root mean square error of `agent`'s predicted next angle on `rows`, measured round the
/// circle (model units are data units for θ).
fn angle_rmse(agent: &fwpi::Agent, rows: &Rows) -> f64 {
    let n = rows.0.len();
    let states = faer::Mat::from_fn(n, 2, |i, j| rows.0[i][j] / [1.0, 8.0][j]);
    let actions = faer::Mat::from_fn(n, 1, |i, _| rows.1[i][0] / 2.0);
    let predicted = agent
        .dynamics()
        .predict(states.as_ref(), actions.as_ref())
        .unwrap();
    let circle = |d: f64| (d + PI).rem_euclid(2.0 * PI) - PI;
    let sum: f64 = (0..n)
        .map(|i| circle(predicted.mean[(i, 0)] - rows.2[i][0]).powi(2))
        .sum();
    (sum / n as f64).sqrt()
}

#[test]
fn a_declared_period_models_the_change_across_the_wrap() {
    let rows = pendulum_data(200, 6, true);
    let crossings = (0..rows.0.len())
        .filter(|&i| (rows.2[i][0] - rows.0[i][0]).abs() > PI)
        .count();
    assert!(
        crossings > 0,
        "no transition of the training data crosses the wrap"
    );
    // Held-out transitions that cross the wrap: where an undeclared model has only the few
    // crossings of its training data to go by.
    let all = pendulum_data(4000, 40, true);
    let crossing: Vec<usize> = (0..all.0.len())
        .filter(|&i| (all.2[i][0] - all.0[i][0]).abs() > PI)
        .collect();
    let pick = |v: &Vec<Vec<f64>>| crossing.iter().map(|&i| v[i].clone()).collect::<Vec<_>>();
    let held_out: Rows = (pick(&all.0), pick(&all.1), pick(&all.2));
    assert!(held_out.0.len() > 50, "{} crossings", held_out.0.len());
    let fit = |periodic: bool| {
        let spec = pendulum_spec(periodic);
        let problem = spec.check().unwrap();
        let data = transitions(&spec, &rows);
        let agent = learn_from_data(&problem, &data, "target", ModelKind::Single, 5).unwrap();
        (data.warnings(), angle_rmse(&agent, &held_out))
    };
    let (declared_warnings, declared) = fit(true);
    let (undeclared_warnings, undeclared) = fit(false);
    assert!(declared_warnings.is_empty(), "{declared_warnings:?}");
    // The wrapped angle's jumps of nearly 2π are what an undeclared model must explain.
    assert!(
        declared < 0.01 && undeclared > 30.0 * declared,
        "held-out RMSE of the next angle: declared {declared}, undeclared {undeclared}"
    );
    assert_eq!(undeclared_warnings.len(), 1, "{undeclared_warnings:?}");
    assert!(
        undeclared_warnings[0].contains("\"theta\"") && undeclared_warnings[0].contains("periodic"),
        "{}",
        undeclared_warnings[0]
    );
}

#[test]
fn a_periodic_dimension_needs_the_stable_planner_and_a_support_box_within_its_period() {
    let mut spec = pendulum_spec(true);
    spec.learn = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Paper)
        .unwrap()
        .learn;
    let e = spec.check().unwrap_err().to_string();
    assert!(e.contains("periodic"), "{e}");
    let mut spec = pendulum_spec(true);
    spec.support.as_mut().unwrap().bounds = Some(vec![(-4.0, 4.0), (-8.0, 8.0)]);
    let e = spec.check().unwrap_err().to_string();
    assert!(e.contains("\"theta\"") && e.contains("period"), "{e}");
}

#[test]
fn the_built_in_benchmarks_data_draw_no_warning() {
    for name in BenchmarkName::ALL {
        let spec = ProblemSpec::builtin(name, Planner::Stable).unwrap();
        let problem = spec.check().unwrap();
        let fleet = fwpi::simulate_fleet(name, None, 1).unwrap();
        let data = FleetTransitions::from_rows("built-in", &fleet, &problem).unwrap();
        assert!(data.wrap_jumps.is_empty(), "{name}: {:?}", data.wrap_jumps);
    }
}
