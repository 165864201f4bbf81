//! The pieces of the stable planner: support designs, held value-GP hyperparameters, the
//! held form's kernel rows, convergence by an unchanged policy, held actions.

use crate::common;

use common::*;
use gp_core::faer::Mat;
use gprl::{
    Convergence, LengthScales, Policy, PolicyIterationConfig, Problem, Reward, SupportDesign,
    SupportSet, TransitionTable, ValueGp, ValueGpConfig, ValueHyperparameters, policy_iteration,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn fixed(signal_variance: f64, lengthscales: LengthScales) -> ValueGpConfig {
    ValueGpConfig {
        hyperparameters: ValueHyperparameters::Fixed {
            signal_variance,
            lengthscales,
        },
        ..ValueGpConfig::default()
    }
}

#[test]
fn a_grid_is_the_cell_centres_of_the_box_and_draws_nothing() {
    let bounds = [(0.0, 1.0), (-2.0, 2.0), (5.0, 6.0)];
    let design = SupportDesign::Grid {
        points_per_dim: vec![4, 2, 1],
    };
    assert_eq!(design.points(), 8);
    let mut r = rng(1);
    let before: u64 = r.clone().random();
    let grid = SupportSet::from_design(&design, &bounds, &mut r).unwrap();
    let after: u64 = r.random();
    assert_eq!(before, after, "a grid must not draw from the generator");
    assert_eq!(grid.len(), 8);
    assert_eq!(grid.bounds(), &bounds);
    // The first dimension varies fastest; one point in a dimension sits at its centre.
    let expected: Vec<Vec<f64>> = (0..8)
        .map(|i| {
            vec![
                (i % 4) as f64 * 0.25 + 0.125,
                if i / 4 == 0 { -1.0 } else { 1.0 },
                5.5,
            ]
        })
        .collect();
    for (p, e) in grid.points().iter().zip(&expected) {
        for (a, b) in p.iter().zip(e) {
            assert!((a - b).abs() < 1e-15, "{p:?} against {e:?}");
        }
    }
    assert!(SupportSet::grid(&[3, 0, 1], &bounds).is_err());
    assert!(SupportSet::grid(&[3, 2], &bounds).is_err());
    assert_eq!(design.label(), "grid 4×2×1");
}

#[test]
fn a_maximin_latin_hypercube_is_stratified_and_at_least_as_spread_as_one_draw() {
    let bounds = [(0.0, 1.0), (-5.0, 5.0)];
    let n = 30;
    let min_distance = |s: &SupportSet| {
        let p = s.points();
        let mut best = f64::INFINITY;
        for i in 0..p.len() {
            for j in 0..i {
                let d = ((p[i][0] - p[j][0]) / 1.0).powi(2) + ((p[i][1] - p[j][1]) / 10.0).powi(2);
                best = best.min(d.sqrt());
            }
        }
        best
    };
    let first = SupportSet::latin_hypercube(n, &bounds, &mut rng(7)).unwrap();
    let best = SupportSet::maximin_latin_hypercube(n, 20, &bounds, &mut rng(7)).unwrap();
    assert!(min_distance(&best) >= min_distance(&first));
    assert!(
        min_distance(&best) > min_distance(&first),
        "20 candidates beat the first here"
    );
    // Still a centred Latin hypercube: one point per cell and dimension, at the cell centre.
    for (d, &(lo, hi)) in bounds.iter().enumerate() {
        let mut cells: Vec<usize> = best
            .points()
            .iter()
            .map(|p| {
                let u = (p[d] - lo) / (hi - lo) * n as f64;
                assert!((u - u.floor() - 0.5).abs() < 1e-9, "centred");
                u.floor() as usize
            })
            .collect();
        cells.sort_unstable();
        assert_eq!(cells, (0..n).collect::<Vec<_>>());
    }
    // Deterministic by seed; one candidate is the plain Latin hypercube.
    let again = SupportSet::maximin_latin_hypercube(n, 20, &bounds, &mut rng(7)).unwrap();
    assert_eq!(best, again);
    let one = SupportSet::maximin_latin_hypercube(n, 1, &bounds, &mut rng(7)).unwrap();
    assert_eq!(one, first);
    assert!(SupportSet::maximin_latin_hypercube(n, 0, &bounds, &mut rng(7)).is_err());
}

#[test]
fn fixed_hyperparameters_are_used_as_given_and_refits_share_the_factorisation() {
    let support = SupportSet::grid(&[12, 6], &[(-1.0, 1.0), (0.0, 3.0)]).unwrap();
    let values: Vec<f64> = support.points().iter().map(|p| p[0] * p[1]).collect();
    let config = fixed(0.7, LengthScales::BoxFraction(vec![0.25, 0.5]));
    let first = ValueGp::fit(&config.check(&support).unwrap(), &values, None, &mut rng(0)).unwrap();
    assert_eq!(first.signal_variance(), 0.7);
    assert_eq!(first.lengthscales(), &[0.5, 1.5]);
    let absolute = fixed(0.7, LengthScales::Absolute(vec![0.5, 1.5]));
    let same = ValueGp::fit(
        &absolute.check(&support).unwrap(),
        &values,
        None,
        &mut rng(0),
    )
    .unwrap();
    assert_eq!(same.beta(), first.beta());
    // A refit to other values reuses the factorisation and gives the β of a fresh fit.
    let other: Vec<f64> = support
        .points()
        .iter()
        .map(|p| (p[0] + p[1]).sin())
        .collect();
    let refit = ValueGp::fit(
        &config.check(&support).unwrap(),
        &other,
        Some(&first),
        &mut rng(0),
    )
    .unwrap();
    assert!(refit.shares_basis(&first) && config.check(&support).unwrap().holds(&refit));
    let fresh = ValueGp::fit(&config.check(&support).unwrap(), &other, None, &mut rng(0)).unwrap();
    assert!(!fresh.shares_basis(&first));
    for (a, b) in refit.beta().iter().zip(fresh.beta()) {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} against {b}");
    }
    let x = Mat::from_fn(3, 2, |i, j| [0.1, 0.7, -0.4][i] + j as f64);
    let (p, q) = (
        refit.predict(x.as_ref()).unwrap(),
        fresh.predict(x.as_ref()).unwrap(),
    );
    for i in 0..3 {
        assert!((p.mean[i] - q.mean[i]).abs() < 1e-10);
        assert!((p.variance[i] - q.variance[i]).abs() < 1e-10);
    }
    // Bad fixed settings are errors.
    let bad = fixed(0.7, LengthScales::Absolute(vec![0.5]));
    assert!(bad.check(&support).is_err());
    let bad = fixed(0.7, LengthScales::BoxFraction(vec![0.5, -1.0]));
    assert!(bad.check(&support).is_err());
    assert!(
        fixed(0.0, LengthScales::Absolute(vec![1.0, 1.0]))
            .check(&support)
            .is_err()
    );
}

#[test]
fn frozen_hyperparameters_follow_the_evidence_then_hold() {
    let mut r = rng(3);
    let support = SupportSet::latin_hypercube(40, &[(-1.0, 1.0)], &mut r).unwrap();
    let f = |k: f64| -> Vec<f64> { support.points().iter().map(|p| (k * p[0]).sin()).collect() };
    let config = ValueGpConfig {
        hyperparameters: ValueHyperparameters::FrozenAfter { fits: 2 },
        ..ValueGpConfig::default()
    };
    let a = ValueGp::fit(&config.check(&support).unwrap(), &f(1.0), None, &mut r).unwrap();
    assert!(!config.check(&support).unwrap().holds(&a));
    let b = ValueGp::fit(&config.check(&support).unwrap(), &f(6.0), Some(&a), &mut r).unwrap();
    assert!(!b.shares_basis(&a), "the second fit is an evidence fit");
    assert_ne!(a.lengthscales(), b.lengthscales());
    assert!(config.check(&support).unwrap().holds(&b));
    let c = ValueGp::fit(&config.check(&support).unwrap(), &f(2.0), Some(&b), &mut r).unwrap();
    assert!(c.shares_basis(&b), "then the hyperparameters are held");
    assert_eq!(c.lengthscales(), b.lengthscales());
    let zero = ValueGpConfig {
        hyperparameters: ValueHyperparameters::FrozenAfter { fits: 0 },
        ..ValueGpConfig::default()
    };
    assert!(zero.check(&support).is_err());
}

/// The 1-D integrator s' = s + 0.1a with its goal at 0 under held hyperparameters on a grid.
fn held_integrator(
    convergence: Convergence,
) -> (gprl::IndependentDims, gprl::PolicyIterationResult, Policy) {
    let model = integrator(0.1, 0.0);
    let support = SupportSet::grid(&[41], &[(-1.0, 1.0)]).unwrap();
    let actions: Vec<Vec<f64>> = [-1.0, 0.0, 1.0].iter().map(|&a| vec![a]).collect();
    let reward = Reward::new(vec![0], vec![0.0], vec![0.1]).unwrap();
    let problem = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    let config = PolicyIterationConfig {
        gamma: 0.9,
        convergence,
        max_iterations: 30,
        value_gp: fixed(1.0, LengthScales::Absolute(vec![0.1])),
        ..Default::default()
    };
    let result = policy_iteration(&problem, &config, &mut rng(0)).unwrap();
    let policy = Policy::new(&result.value_gp, actions, reward, 0.9).unwrap();
    (model, result, policy)
}

#[test]
fn held_hyperparameters_steer_the_integrator_and_converge_when_the_policy_is_unchanged() {
    let (model, result, policy) = held_integrator(Convergence::PolicyUnchanged {
        relative_tolerance: 1e-9,
    });
    assert!(result.converged, "{:?}", result.records);
    assert!(!result.negative_values && !result.contraction_violated);
    let last = result.records.last().unwrap();
    assert_eq!(last.actions_changed, 0);
    assert_eq!(
        last.mean_squared_change, 0.0,
        "an unchanged policy gives the same values"
    );
    assert!(
        result.records[..result.records.len() - 1]
            .iter()
            .all(|r| r.actions_changed > 0)
    );
    for s in [0.25, 0.5, 0.9] {
        assert_eq!(policy.act(&model, &[s]).unwrap(), &[-1.0], "at {s}");
        assert_eq!(policy.act(&model, &[-s]).unwrap(), &[1.0], "at {}", -s);
    }
    // The absolute test of the paper stops at the same iteration here (the values do not move).
    let (_, paper_rule, _) = held_integrator(Convergence::MeanSquaredChange { tolerance: 1e-12 });
    assert_eq!(paper_rule.iterations, result.iterations);
    // A negative tolerance is refused.
    let model = integrator(0.1, 0.0);
    let support = SupportSet::grid(&[5], &[(-1.0, 1.0)]).unwrap();
    let actions = vec![vec![1.0]];
    let reward = Reward::new(vec![0], vec![0.0], vec![0.1]).unwrap();
    let problem = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    let bad = PolicyIterationConfig {
        convergence: Convergence::PolicyUnchanged {
            relative_tolerance: -1.0,
        },
        ..Default::default()
    };
    assert!(policy_iteration(&problem, &bad, &mut rng(0)).is_err());
}

#[test]
fn a_held_action_predicts_its_steps_and_sums_their_discounted_rewards() {
    let (step, variance, repeat, gamma) = (0.1, 0.01, 3, 0.9);
    let model = integrator(step, variance);
    let support = SupportSet::from_points(vec![vec![-0.5], vec![0.2]]).unwrap();
    let actions = vec![vec![-1.0], vec![1.0]];
    let reward = Reward::new(vec![0], vec![0.0], vec![0.3]).unwrap();
    let table = TransitionTable::held(&model, &support, &actions, &reward, repeat, gamma).unwrap();
    assert_eq!(table.repeat(), 3);
    for (i, s) in [-0.5, 0.2].into_iter().enumerate() {
        for (a, u) in [-1.0, 1.0].into_iter().enumerate() {
            let row = table.row(i, a);
            let mut expected = 0.0;
            for t in 1..=repeat {
                let (m, v) = (s + t as f64 * step * u, t as f64 * variance);
                expected += gamma.powi(t as i32 - 1) * reward.expected(&[m], &[v]);
            }
            let end = s + repeat as f64 * step * u;
            assert!((table.mean[(row, 0)] - end).abs() < 1e-12);
            assert!((table.variance[(row, 0)] - repeat as f64 * variance).abs() < 1e-15);
            assert!((table.reward[row] - expected).abs() < 1e-12 * expected);
        }
    }
    // One step is the plain table.
    let one = TransitionTable::held(&model, &support, &actions, &reward, 1, gamma).unwrap();
    let plain = TransitionTable::new(&model, &support, &actions, &reward).unwrap();
    assert_eq!((one.mean, one.reward), (plain.mean, plain.reward));
    assert!(TransitionTable::held(&model, &support, &actions, &reward, 0, gamma).is_err());
}

#[test]
fn a_policy_looks_ahead_through_its_held_action_and_round_trips() {
    let (model, result, policy) = held_integrator(Convergence::PolicyUnchanged {
        relative_tolerance: 1e-9,
    });
    let held = policy.clone().with_action_repeat(2).unwrap();
    // Q with the action held for two steps: r(s + u) + γ r(s + 2u) + γ² V(s + 2u).
    let s = 0.37;
    let q = held.action_values(&model, &[s]).unwrap();
    let gp = &result.value_gp;
    for (k, u) in [-0.1, 0.0, 0.1].into_iter().enumerate() {
        let end = Mat::from_fn(1, 1, |_, _| s + 2.0 * u);
        let v = gp.predict(end.as_ref()).unwrap().mean[0];
        let r = &held.reward;
        let expected = r.at(&[s + u]) + 0.9 * r.at(&[s + 2.0 * u]) + 0.81 * v;
        assert!(
            (q[k] - expected).abs() < 1e-10,
            "{} against {expected}",
            q[k]
        );
    }
    let json = serde_json::to_string(&held).unwrap();
    let back: Policy = serde_json::from_str(&json).unwrap();
    assert_eq!(back, held);
    // Policies written before held actions existed act one step ahead.
    let mut old: serde_json::Value = serde_json::to_value(&policy).unwrap();
    old.as_object_mut().unwrap().remove("action_repeat");
    let old: Policy = serde_json::from_value(old).unwrap();
    assert_eq!(old.action_repeat, 1);
    assert!(policy.clone().with_action_repeat(0).is_err());
}

#[test]
fn the_grid_mean_variance_is_the_mean_of_the_predicted_variances() {
    let mut r = rng(11);
    for (bounds, n) in [
        (vec![(-1.2, 0.6), (-1.0, 1.0)], 30),
        (vec![(-1.0, 1.0), (-2.0, 2.0), (0.0, 3.0)], 17),
        (vec![(-1.0, 1.0)], 9),
        (vec![(-1.0, 1.0), (0.0, 1.0)], 1),
    ] {
        // A hypercube (every coordinate distinct) and a grid (each coordinate repeated, the
        // case the distinct-coordinate Gram matrices serve).
        let grid_points: Vec<usize> = (0..bounds.len()).map(|d| [6, 5, 4][d]).collect();
        for support in [
            SupportSet::latin_hypercube(60, &bounds, &mut r).unwrap(),
            SupportSet::grid(&grid_points, &bounds).unwrap(),
        ] {
            let values: Vec<f64> = support
                .points()
                .iter()
                .map(|p| (3.0 * p[0]).sin() + p.iter().sum::<f64>())
                .collect();
            let lengthscales = vec![0.4; bounds.len()];
            let config = fixed(0.8, LengthScales::Absolute(lengthscales));
            let gp = ValueGp::fit(&config.check(&support).unwrap(), &values, None, &mut r).unwrap();
            // The grid fwpi::value_grid lays out: the first dimension fastest, others at the centre.
            let dims = bounds.len();
            let t = |d: usize, k: usize| {
                let (lo, hi) = bounds[d];
                if n == 1 {
                    0.5 * (lo + hi)
                } else {
                    lo + (hi - lo) * k as f64 / (n - 1) as f64
                }
            };
            let grid = Mat::from_fn(n * n, dims, |row, d| match d {
                0 => t(0, row % n),
                1 => t(1, row / n),
                _ => 0.5 * (bounds[d].0 + bounds[d].1),
            });
            let p = gp.predict(grid.as_ref()).unwrap();
            let direct = p.variance.iter().sum::<f64>() / p.variance.len() as f64;
            let fast = gp.mean_variance_on_grid(&bounds, n).unwrap();
            assert!(
                (fast - direct).abs() <= 1e-9 * direct.abs().max(1e-12),
                "{dims} dims, n = {n}, {} support states: {fast} against {direct}",
                support.len()
            );
        }
    }
    let support = SupportSet::latin_hypercube(10, &[(0.0, 1.0)], &mut r).unwrap();
    let values = vec![1.0; 10];
    let config = fixed(1.0, LengthScales::Absolute(vec![0.3]));
    let gp = ValueGp::fit(&config.check(&support).unwrap(), &values, None, &mut r).unwrap();
    assert!(
        gp.mean_variance_on_grid(&[(0.0, 1.0), (0.0, 1.0)], 5)
            .is_err()
    );
}
