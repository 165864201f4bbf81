use crate::common;

use common::*;
use gp_core::faer::Mat;
use gprl::{
    Absorbing, Continuation, GprlError, Operator, Policy, PolicyIterationConfig, Problem, Reward,
    SpectralRadius, SupportSet, TransitionTable, ValueGp, ValueGpConfig, evaluation_system,
    greedy_actions, policy_iteration, solve_evaluation,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn fitted_value_gp(seed: u64) -> (SupportSet, ValueGp) {
    let mut r = rng(seed);
    let support = SupportSet::latin_hypercube(60, &[(-1.0, 1.0), (-2.0, 2.0)], &mut r).unwrap();
    let values: Vec<f64> = support
        .points()
        .iter()
        .map(|p| (2.0 * p[0]).sin() + 0.3 * p[1] * p[1])
        .collect();
    let gp = ValueGp::fit(
        &ValueGpConfig::default().check(&support).unwrap(),
        &values,
        None,
        &mut r,
    )
    .unwrap();
    (support, gp)
}

#[test]
fn expected_kernel_row_and_reward_match_monte_carlo() {
    let (_, vgp) = fitted_value_gp(1);
    let reward = Reward::new(vec![0, 1], vec![0.2, -0.5], vec![0.3, 0.6]).unwrap();
    let mut r = rng(99);
    for (mean, var) in [
        ([0.1, 0.4], [0.05, 0.2]),
        ([-0.7, 1.1], [0.3, 0.01]),
        ([0.0, 0.0], [0.0, 0.5]),
    ] {
        let mut w = vec![0.0; 60];
        vgp.expected_kernel_row(&mean, &var, &mut w);
        let kernel =
            gp_core::SquaredExponential::new(vgp.signal_variance(), vgp.lengthscales().to_vec())
                .unwrap();
        let samples = 40_000;
        let mut sum_k = vec![0.0; 60];
        let mut sum_k2 = vec![0.0; 60];
        let (mut sum_r, mut sum_r2) = (0.0, 0.0);
        for _ in 0..samples {
            let s: Vec<f64> = (0..2)
                .map(|d| mean[d] + var[d].sqrt() * gp_core::standard_normal(&mut r))
                .collect();
            let k = kernel
                .cross(Mat::from_fn(1, 2, |_, j| s[j]).as_ref(), vgp.support())
                .unwrap();
            for j in 0..60 {
                sum_k[j] += k[(0, j)];
                sum_k2[j] += k[(0, j)] * k[(0, j)];
            }
            let rv = reward.at(&s);
            sum_r += rv;
            sum_r2 += rv * rv;
        }
        let n = samples as f64;
        for j in 0..60 {
            let m = sum_k[j] / n;
            let se = ((sum_k2[j] / n - m * m) / n).sqrt();
            assert!(
                (w[j] - m).abs() <= 4.0 * se + 1e-12,
                "W_{j}: closed form {} Monte Carlo {m} ± {se}",
                w[j]
            );
        }
        let m = sum_r / n;
        let se = ((sum_r2 / n - m * m) / n).sqrt();
        let closed = reward.expected(&mean, &var);
        assert!(
            (closed - m).abs() <= 4.0 * se + 1e-12,
            "r: closed form {closed} Monte Carlo {m} ± {se}"
        );
    }
}

#[test]
fn zero_variance_reduces_to_kernel_and_density() {
    let (_, vgp) = fitted_value_gp(2);
    let kernel =
        gp_core::SquaredExponential::new(vgp.signal_variance(), vgp.lengthscales().to_vec())
            .unwrap();
    let mu = [0.3, -0.8];
    let mut w = vec![0.0; 60];
    vgp.expected_kernel_row(&mu, &[0.0, 0.0], &mut w);
    let k = kernel
        .cross(Mat::from_fn(1, 2, |_, j| mu[j]).as_ref(), vgp.support())
        .unwrap();
    for j in 0..60 {
        assert!((w[j] - k[(0, j)]).abs() <= 1e-14 * (1.0 + k[(0, j)].abs()));
    }
    let reward = Reward::new(vec![1], vec![-0.5], vec![0.25]).unwrap();
    let density = (-0.5 * ((mu[1] + 0.5) / 0.25f64).powi(2)).exp()
        / (0.25 * (2.0 * std::f64::consts::PI).sqrt());
    assert!((reward.expected(&mu, &[0.0, 0.0]) - density).abs() < 1e-14 * density);
    assert_eq!(reward.expected(&mu, &[0.0, 0.0]), reward.at(&mu));
}

#[test]
fn evaluation_solves_the_bellman_equation() {
    let model = integrator(0.1, 0.01);
    let mut r = rng(3);
    let support = SupportSet::latin_hypercube(80, &[(-1.0, 1.0)], &mut r).unwrap();
    let actions = vec![vec![-1.0], vec![0.0], vec![1.0]];
    let reward = Reward::new(vec![0], vec![0.0], vec![0.2]).unwrap();
    let table = TransitionTable::new(&model, &support, &actions, &reward).unwrap();
    let values: Vec<f64> = support.points().iter().map(|p| reward.at(p)).collect();
    let vgp = ValueGp::fit(
        &ValueGpConfig::default().check(&support).unwrap(),
        &values,
        None,
        &mut r,
    )
    .unwrap();
    let absorbing = vec![false; 80];
    let acts = greedy_actions(&table, &vgp, 0.95, &absorbing).unwrap();
    let (p, rr) = evaluation_system(&table, &vgp, &acts, &absorbing, 0.0).unwrap();
    let v = solve_evaluation(p.as_ref(), &rr, 0.95);
    for i in 0..80 {
        let pv: f64 = (0..80).map(|j| p[(i, j)] * v[j]).sum();
        let rhs = rr[i] + 0.95 * pv;
        assert!(
            (v[i] - rhs).abs() <= 1e-9 * v[i].abs().max(rhs.abs()).max(1e-300),
            "row {i}: {} vs {rhs}",
            v[i]
        );
    }
}

fn rollout(policy: &Policy, model: &gprl::IndependentDims, start: f64, steps: usize) -> Vec<f64> {
    let mut s = start;
    let mut path = vec![s];
    for _ in 0..steps {
        let a = policy.act(model, &[s]).unwrap()[0];
        s += 0.1 * a;
        path.push(s);
    }
    path
}

/// The 1-D integrator s' = s + 0.1a with its goal at 0 (reward width 0.1), solved by policy
/// iteration with γ = 0.9 over 60 support points in [−1, 1]: the model, the result, the policy.
fn solved_integrator(
    actions: &[f64],
) -> (gprl::IndependentDims, gprl::PolicyIterationResult, Policy) {
    let model = integrator(0.1, 0.0);
    let mut r = rng(4);
    let support = SupportSet::latin_hypercube(60, &[(-1.0, 1.0)], &mut r).unwrap();
    let actions: Vec<Vec<f64>> = actions.iter().map(|&a| vec![a]).collect();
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
        ..Default::default()
    };
    let result = policy_iteration(&problem, &config, &mut r).unwrap();
    let policy = Policy::new(&result.value_gp, actions.clone(), reward.clone(), 0.9).unwrap();
    (model, result, policy)
}

#[test]
fn integrator_policy_pushes_towards_the_goal_from_both_sides() {
    let (model, result, policy) = solved_integrator(&[-1.0, -0.5, 0.0, 0.5, 1.0]);
    for s in [0.3, 0.55, 0.8] {
        assert!(
            policy.act(&model, &[s]).unwrap()[0] < 0.0,
            "at {s} the policy must push left"
        );
        assert!(
            policy.act(&model, &[-s]).unwrap()[0] > 0.0,
            "at {} the policy must push right",
            -s
        );
    }
    for start in [0.8, -0.8] {
        let path = rollout(&policy, &model, start, 30);
        assert!(
            path.iter().any(|s| s.abs() < 0.1),
            "rollout from {start}: {path:?}"
        );
        assert!(
            path.last().unwrap().abs() < 0.1,
            "rollout from {start} must stay near the goal: {path:?}"
        );
    }
    // The value function peaks at the goal.
    let grid = Mat::from_fn(3, 1, |i, _| [-0.8, 0.0, 0.8][i]);
    let v = result.value_gp.predict(grid.as_ref()).unwrap().mean;
    assert!(v[1] > v[0] && v[1] > v[2], "{v:?}");
}

#[test]
fn absorbing_end_of_a_chain_keeps_value_zero() {
    // s ∈ [0, 1]; s' = s + 0.1a; the goal at 1; states below 0.15 are absorbing with value 0.
    let model = integrator(0.1, 0.0);
    let mut r = rng(5);
    let support = SupportSet::latin_hypercube(50, &[(0.0, 1.0)], &mut r).unwrap();
    let actions = vec![vec![-1.0], vec![1.0]];
    let reward = Reward::new(vec![0], vec![1.0], vec![0.3]).unwrap();
    let absorbing = |s: &[f64]| s[0] < 0.15;
    let problem = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: Some(Absorbing {
            is_absorbing: &absorbing,
            value: 0.0,
        }),
    };
    let config = PolicyIterationConfig {
        gamma: 0.9,
        max_iterations: 5,
        ..Default::default()
    };
    let result = policy_iteration(&problem, &config, &mut rng(6)).unwrap();
    let mut pairs: Vec<(f64, f64, bool)> = support
        .points()
        .iter()
        .zip(&result.values)
        .zip(&result.absorbing)
        .map(|((p, &v), &a)| (p[0], v, a))
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    for &(s, v, a) in &pairs {
        assert_eq!(a, s < 0.15);
        if a {
            assert_eq!(v, 0.0, "absorbing state {s} must keep value 0");
        }
    }
    let free: Vec<f64> = pairs.iter().filter(|p| !p.2).map(|p| p.1).collect();
    assert!(free.iter().all(|&v| v > 0.0));
    let min = free.iter().cloned().fold(f64::INFINITY, f64::min);
    assert_eq!(
        free[0], min,
        "the state next to the absorbing end has the smallest value: {free:?}"
    );
    assert!(
        free[0] < free[free.len() / 2] && free[free.len() / 2] < free[free.len() - 1] + 1.0,
        "values must rise away from the absorbing end: {free:?}"
    );
    assert!(free[free.len() / 2] - free[0] > 1.0, "{free:?}");

    // Without termination, one iteration is exactly the plain closed form of the initial fit.
    let plain = Problem {
        absorbing: None,
        ..problem
    };
    let one = PolicyIterationConfig {
        gamma: 0.9,
        max_iterations: 1,
        ..Default::default()
    };
    let mut r1 = rng(7);
    let res = policy_iteration(&plain, &one, &mut r1).unwrap();
    let mut r2 = rng(7);
    let v0: Vec<f64> = support.points().iter().map(|p| reward.at(p)).collect();
    let vgp = ValueGp::fit(
        &ValueGpConfig::default().check(&support).unwrap(),
        &v0,
        None,
        &mut r2,
    )
    .unwrap();
    let table = TransitionTable::new(&model, &support, &actions, &reward).unwrap();
    let none = vec![false; 50];
    let acts = greedy_actions(&table, &vgp, 0.9, &none).unwrap();
    let (p, rr) = evaluation_system(&table, &vgp, &acts, &none, 0.0).unwrap();
    let v = solve_evaluation(p.as_ref(), &rr, 0.9);
    assert_eq!(res.support_actions, acts);
    for (a, b) in res.values.iter().zip(&v) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
    assert!(!res.absorbing.iter().any(|&a| a));
}

#[test]
fn same_seed_gives_bit_identical_results() {
    let model = integrator(0.1, 0.002);
    let actions: Vec<Vec<f64>> = [-1.0, 0.0, 1.0].iter().map(|&a| vec![a]).collect();
    let reward = Reward::new(vec![0], vec![0.0], vec![0.2]).unwrap();
    let run = |seed: u64| {
        let mut r = rng(seed);
        let support = SupportSet::latin_hypercube(40, &[(-1.0, 1.0)], &mut r).unwrap();
        let problem = Problem {
            model: &model,
            support: &support,
            actions: &actions,
            reward: &reward,
            absorbing: None,
        };
        let res = policy_iteration(&problem, &PolicyIterationConfig::default(), &mut r).unwrap();
        let policy = Policy::new(&res.value_gp, actions.clone(), reward.clone(), 0.99).unwrap();
        let acts: Vec<usize> = (0..21)
            .map(|i| policy.act_index(&model, &[-1.0 + 0.1 * i as f64]).unwrap())
            .collect();
        (support, res.values, acts)
    };
    let (s1, v1, a1) = run(11);
    let (s2, v2, a2) = run(11);
    assert_eq!(s1, s2);
    assert_eq!(
        v1.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        v2.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(a1, a2);
    let (s3, _, _) = run(12);
    assert_ne!(s1, s3);
}

#[test]
fn latin_hypercube_is_centred_and_stratified() {
    let s = SupportSet::latin_hypercube(10, &[(0.0, 1.0), (-5.0, 5.0)], &mut rng(1)).unwrap();
    for d in 0..2 {
        let (lo, hi) = s.bounds()[d];
        let mut cells: Vec<usize> = s
            .points()
            .iter()
            .map(|p| {
                let t = (p[d] - lo) / (hi - lo) * 10.0 - 0.5;
                assert!(
                    (t - t.round()).abs() < 1e-9,
                    "not at a cell centre: {}",
                    p[d]
                );
                t.round() as usize
            })
            .collect();
        cells.sort();
        assert_eq!(
            cells,
            (0..10).collect::<Vec<_>>(),
            "one point per cell in dimension {d}"
        );
    }
}

#[test]
fn diagnostics_and_operator_options() {
    let model = integrator(0.1, 0.01);
    let mut r = rng(8);
    let support = SupportSet::latin_hypercube(40, &[(-1.0, 1.0)], &mut r).unwrap();
    let actions = vec![vec![-1.0], vec![1.0]];
    let reward = Reward::new(vec![0], vec![0.0], vec![0.2]).unwrap();
    let problem = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    let config = PolicyIterationConfig {
        spectral_radius: SpectralRadius::EveryIteration,
        max_iterations: 4,
        ..Default::default()
    };
    let res = policy_iteration(&problem, &config, &mut r).unwrap();
    for rec in &res.records {
        let rho = rec.spectral_radius.unwrap();
        assert!(
            rho <= rec.norm_bound.unwrap() * (1.0 + 1e-9),
            "ρ {rho} exceeds the bound {:?}",
            rec.norm_bound
        );
        assert!(rec.min_value <= rec.max_value);
    }
    assert_eq!(
        res.contraction_violated,
        res.records
            .iter()
            .any(|r| r.spectral_radius.unwrap() >= 1.0)
    );
    let normalised = PolicyIterationConfig {
        operator: Operator::RowNormalised,
        ..config
    };
    let res = policy_iteration(&problem, &normalised, &mut r).unwrap();
    for rec in &res.records {
        assert!(rec.max_negative_row_mass == Some(0.0));
        assert!(
            rec.spectral_radius.unwrap() <= 0.99 + 1e-9,
            "a normalised operator is a contraction"
        );
    }
}

#[test]
fn bad_configuration_returns_errors() {
    let model = integrator(0.1, 0.0);
    let mut r = rng(9);
    let support = SupportSet::latin_hypercube(10, &[(-1.0, 1.0)], &mut r).unwrap();
    let reward = Reward::new(vec![0], vec![0.0], vec![0.2]).unwrap();
    let actions = vec![vec![1.0]];
    let empty: Vec<Vec<f64>> = vec![];
    let p = Problem {
        model: &model,
        support: &support,
        actions: &empty,
        reward: &reward,
        absorbing: None,
    };
    assert!(matches!(
        policy_iteration(&p, &PolicyIterationConfig::default(), &mut r),
        Err(GprlError::EmptyActionGrid)
    ));
    let p = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    for gamma in [1.0, -0.1, f64::NAN] {
        let c = PolicyIterationConfig {
            gamma,
            ..Default::default()
        };
        assert!(matches!(
            policy_iteration(&p, &c, &mut r),
            Err(GprlError::InvalidDiscount(_))
        ));
    }
    let wide = vec![vec![1.0, 2.0]];
    let p = Problem {
        model: &model,
        support: &support,
        actions: &wide,
        reward: &reward,
        absorbing: None,
    };
    assert!(matches!(
        policy_iteration(&p, &PolicyIterationConfig::default(), &mut r),
        Err(GprlError::DimensionMismatch { .. })
    ));
    let support2 = SupportSet::latin_hypercube(10, &[(-1.0, 1.0), (0.0, 1.0)], &mut r).unwrap();
    let p = Problem {
        model: &model,
        support: &support2,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    assert!(matches!(
        policy_iteration(&p, &PolicyIterationConfig::default(), &mut r),
        Err(GprlError::DimensionMismatch { .. })
    ));
    let bad_reward = Reward {
        dims: vec![3],
        goal: vec![0.0],
        sigma: vec![0.1],
        periods: Vec::new(),
    };
    let p = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &bad_reward,
        absorbing: None,
    };
    assert!(matches!(
        policy_iteration(&p, &PolicyIterationConfig::default(), &mut r),
        Err(GprlError::DimensionMismatch { .. })
    ));
    assert!(Reward::new(vec![0], vec![0.0], vec![-0.1]).is_err());
    assert!(SupportSet::latin_hypercube(0, &[(0.0, 1.0)], &mut r).is_err());
    assert!(SupportSet::latin_hypercube(5, &[(1.0, 0.0)], &mut r).is_err());
    // A model that returns NaN: the error names the support point and the action.
    struct Broken;
    impl gprl::ScalarModel for Broken {
        fn predict_scalar(
            &self,
            x: gp_core::faer::MatRef<'_, f64>,
        ) -> gprl::Result<gp_core::Prediction> {
            let mean = (0..x.nrows())
                .map(|i| if i == 7 { f64::NAN } else { 0.0 })
                .collect();
            Ok(gp_core::Prediction {
                mean,
                variance: vec![0.0; x.nrows()],
            })
        }
    }
    let broken = gprl::IndependentDims::new(
        vec![Box::new(Broken)],
        vec![gprl::OutputKind::Delta],
        vec![0],
        1,
    )
    .unwrap();
    let two = vec![vec![-1.0], vec![1.0]];
    let p = Problem {
        model: &broken,
        support: &support,
        actions: &two,
        reward: &reward,
        absorbing: None,
    };
    match policy_iteration(&p, &PolicyIterationConfig::default(), &mut r) {
        Err(GprlError::NonFinitePrediction {
            point: 3,
            action: 1,
            ..
        }) => {}
        other => panic!("expected a non-finite prediction at point 3, action 1: {other:?}"),
    }
}

#[test]
fn policy_round_trips_through_json() {
    let model = integrator(0.1, 0.0);
    let mut r = rng(10);
    let support = SupportSet::latin_hypercube(30, &[(-1.0, 1.0)], &mut r).unwrap();
    let actions: Vec<Vec<f64>> = [-1.0, 0.0, 1.0].iter().map(|&a| vec![a]).collect();
    let reward = Reward::new(vec![0], vec![0.0], vec![0.1]).unwrap();
    let problem = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    let res = policy_iteration(
        &problem,
        &PolicyIterationConfig {
            gamma: 0.9,
            ..Default::default()
        },
        &mut r,
    )
    .unwrap();
    let policy = Policy::new(&res.value_gp, actions, reward, 0.9).unwrap();
    let json = serde_json::to_string(&policy).unwrap();
    let back: Policy = serde_json::from_str(&json).unwrap();
    for i in 0..41 {
        let s = [-1.0 + 0.05 * i as f64];
        assert_eq!(
            policy.act_index(&model, &s).unwrap(),
            back.act_index(&model, &s).unwrap()
        );
    }
    let rebuilt = back.value_gp().unwrap();
    let x = Mat::from_fn(5, 1, |i, _| -0.5 + 0.25 * i as f64);
    let (a, b) = (
        res.value_gp.predict(x.as_ref()).unwrap(),
        rebuilt.predict(x.as_ref()).unwrap(),
    );
    for i in 0..5 {
        assert!((a.mean[i] - b.mean[i]).abs() < 1e-9 * (1.0 + a.mean[i].abs()));
    }
}

#[test]
fn deeper_look_ahead_is_the_recursion_of_one_step_values() {
    let (model, _, one) = solved_integrator(&[-1.0, 0.0, 1.0]);
    let (actions, reward) = (one.actions.clone(), one.reward.clone());
    assert_eq!(one.lookahead, 1);
    let same = one.clone().with_lookahead(1).unwrap();
    let two = one.clone().with_lookahead(2).unwrap();
    let three = one.clone().with_lookahead(3).unwrap();
    for s in [-0.7, -0.2, 0.05, 0.4, 0.9] {
        assert_eq!(
            one.action_values(&model, &[s]).unwrap(),
            same.action_values(&model, &[s]).unwrap()
        );
        // Q₂(s, a) = r(s + 0.1a) + γ max_a' Q₁(s + 0.1a, a') for this zero-variance model.
        let q2 = two.action_values(&model, &[s]).unwrap();
        let q3 = three.action_values(&model, &[s]).unwrap();
        for (k, a) in actions.iter().enumerate() {
            let next = s + 0.1 * a[0];
            let r_next = reward.expected(&[next], &[0.0]);
            let best = |p: &Policy| {
                p.action_values(&model, &[next])
                    .unwrap()
                    .into_iter()
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let want2 = r_next + 0.9 * best(&one);
            let want3 = r_next + 0.9 * best(&two);
            assert!(
                (q2[k] - want2).abs() <= 1e-12 * want2.abs().max(1.0),
                "{s}, {k}"
            );
            assert!(
                (q3[k] - want3).abs() <= 1e-12 * want3.abs().max(1.0),
                "{s}, {k}"
            );
        }
    }
    // Deeper policies still steer to the goal from both sides.
    for p in [&two, &three] {
        for start in [0.8, -0.8] {
            let path = rollout(p, &model, start, 30);
            assert!(
                path.last().unwrap().abs() < 0.1,
                "depth {}: {path:?}",
                p.lookahead
            );
        }
    }
    for bad in [0, 4] {
        assert!(matches!(
            one.clone().with_lookahead(bad),
            Err(GprlError::InvalidConfig(_))
        ));
    }
    // A depth that did not come through `with_lookahead` (a hand-edited saved policy) is refused
    // when acting, not expanded into actions^depth predictions.
    let mut edited = one.clone();
    edited.lookahead = 7;
    assert!(matches!(
        edited.action_values(&model, &[0.3]),
        Err(GprlError::InvalidConfig(_))
    ));
    // Policies saved before the field existed load as one-step policies.
    let mut json: serde_json::Value = serde_json::to_value(&two).unwrap();
    json.as_object_mut().unwrap().remove("lookahead");
    let old: Policy = serde_json::from_value(json).unwrap();
    assert_eq!(old.lookahead, 1);
}

#[test]
fn a_keep_or_rest_look_ahead_is_the_recursion_over_keeping_or_resting() {
    let (model, _, one) = solved_integrator(&[-1.0, 0.0, 1.0]);
    let actions = one.actions.clone();
    let rest = 1; // the zero step
    let plans = |depth| {
        one.clone()
            .with_continuation(Continuation::KeepOrRest { rest })
            .unwrap()
            .with_lookahead(depth)
            .unwrap()
    };
    let (two, three, five) = (plans(2), plans(3), plans(5));
    // Deeper than 3 only through keep-or-rest plans, and not beyond MAX_PLAN_DEPTH.
    assert!(one.clone().with_lookahead(5).is_err());
    assert!(five.clone().with_continuation(Continuation::Every).is_err());
    assert!(
        one.clone()
            .with_continuation(Continuation::KeepOrRest { rest })
            .unwrap()
            .with_lookahead(gprl::MAX_PLAN_DEPTH + 1)
            .is_err()
    );
    let every = one.clone().with_lookahead(3).unwrap();
    // Q of keeping action a for the remaining `left` decisions or resting from some point on.
    fn plan_value(
        one: &Policy,
        model: &dyn gprl::TransitionModel,
        s: f64,
        a: usize,
        rest: usize,
        left: usize,
    ) -> f64 {
        if left == 1 {
            return one.action_values(model, &[s]).unwrap()[a];
        }
        let next = s + 0.1 * one.actions[a][0];
        let r = one.reward.expected(&[next], &[0.0]);
        let keep = plan_value(one, model, next, a, rest, left - 1);
        let stop = plan_value(one, model, next, rest, rest, left - 1);
        r + 0.9 * keep.max(stop)
    }
    for s in [-0.7, -0.2, 0.05, 0.4, 0.9] {
        let q2 = two.action_values(&model, &[s]).unwrap();
        let q3 = three.action_values(&model, &[s]).unwrap();
        let q5 = five.action_values(&model, &[s]).unwrap();
        let full = every.action_values(&model, &[s]).unwrap();
        for k in 0..actions.len() {
            let want2 = plan_value(&one, &model, s, k, rest, 2);
            let want3 = plan_value(&one, &model, s, k, rest, 3);
            let want5 = plan_value(&one, &model, s, k, rest, 5);
            assert!(
                (q5[k] - want5).abs() <= 1e-12 * want5.abs().max(1.0),
                "{s} {k}"
            );
            assert!(
                (q2[k] - want2).abs() <= 1e-12 * want2.abs().max(1.0),
                "{s} {k}"
            );
            assert!(
                (q3[k] - want3).abs() <= 1e-12 * want3.abs().max(1.0),
                "{s} {k}"
            );
            // The plans are a subset of the full tree's.
            assert!(q3[k] <= full[k] + 1e-12 * full[k].abs().max(1.0), "{s} {k}");
        }
    }
    // A rest action outside the grid is refused, and so is a hand-edited one when acting.
    assert!(matches!(
        one.clone()
            .with_continuation(Continuation::KeepOrRest { rest: 3 }),
        Err(GprlError::InvalidConfig(_))
    ));
    let mut edited = three.clone();
    edited.continuation = Continuation::KeepOrRest { rest: 9 };
    assert!(edited.action_values(&model, &[0.3]).is_err());
    // Through JSON and back, and policies saved before the field load with every action.
    let back: Policy = serde_json::from_str(&serde_json::to_string(&three).unwrap()).unwrap();
    assert_eq!(back, three);
    let mut json: serde_json::Value = serde_json::to_value(&every).unwrap();
    assert!(json.get("continuation").is_none());
    json.as_object_mut().unwrap().remove("continuation");
    let old: Policy = serde_json::from_value(json).unwrap();
    assert_eq!(old.continuation, Continuation::Every);
}
