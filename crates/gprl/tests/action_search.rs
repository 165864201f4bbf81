//! Actions beyond the grid: the compass search from the greedy grid action finds the continuous
//! optimum between grid points, never does worse than the grid, and is refused where it cannot
//! rank actions.

use crate::common;

use common::*;
use gprl::{
    ActionSearch, Convergence, LengthScales, Policy, PolicyIterationConfig, Problem, Reward,
    SupportSet, ValueGpConfig, ValueHyperparameters, policy_iteration,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The integrator s' = s + 0.1·a with a flat value function (every length scale far beyond the
/// box), so that the greedy action is the one whose next state has the largest reward: the
/// reward peaks at `goal`, and from s the best continuous action is (goal − s)/0.1 within ±1.
fn flat_policy(goal: f64) -> (gprl::IndependentDims, Policy) {
    let model = integrator(0.1, 0.0);
    let support = SupportSet::grid(&[5], &[(-1.0, 1.0)]).unwrap();
    let actions: Vec<Vec<f64>> = [-1.0, 0.0, 1.0].iter().map(|&a| vec![a]).collect();
    let reward = Reward::new(vec![0], vec![goal], vec![0.05]).unwrap();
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
            relative_tolerance: 1e-9,
        },
        max_iterations: 10,
        value_gp: ValueGpConfig {
            hyperparameters: ValueHyperparameters::Fixed {
                signal_variance: 1.0,
                lengthscales: LengthScales::Absolute(vec![1000.0]),
            },
            noise_variance: 0.1,
            ..ValueGpConfig::default()
        },
        ..Default::default()
    };
    let result = policy_iteration(&problem, &config, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    let policy = Policy::new(&result.value_gp, actions, reward, 0.9).unwrap();
    (model, policy)
}

#[test]
fn the_search_finds_the_optimum_between_grid_points() {
    let (model, grid_only) = flat_policy(0.037);
    // From 0 the grid's best is 0 (next state 0, against ±0.1); the optimum is a = 0.37.
    assert_eq!(grid_only.act(&model, &[0.0]).unwrap(), &[0.0]);
    let search = ActionSearch::from_grid(&grid_only.actions, vec![(-1.0, 1.0)], 20).unwrap();
    // Half the grid's spacing of 1.
    assert_eq!(search.steps, vec![0.5]);
    let searched = grid_only.clone().with_search(search).unwrap();
    let a = searched.act(&model, &[0.0]).unwrap();
    assert!((a[0] - 0.37).abs() < 1e-3, "{a:?}");
    // Where the optimum lies beyond the box, the search stops at its edge.
    let far = searched.act(&model, &[-0.5]).unwrap();
    assert_eq!(far, &[1.0]);
    // Its value is never below the grid action's: at every state the searched action's next
    // state is at least as close to the goal.
    for k in 0..21 {
        let s = -1.0 + 0.1 * k as f64;
        let g = grid_only.act(&model, &[s]).unwrap()[0];
        let c = searched.act(&model, &[s]).unwrap()[0];
        assert!(
            (s + 0.1 * c - 0.037).abs() <= (s + 0.1 * g - 0.037).abs() + 1e-12,
            "{s}"
        );
        assert!((-1.0..=1.0).contains(&c));
    }
    // It survives a file.
    let back: Policy = serde_json::from_str(&serde_json::to_string(&searched).unwrap()).unwrap();
    back.check(1, 1).unwrap();
    assert_eq!(back.act(&model, &[0.0]).unwrap(), a);
}

#[test]
fn searches_that_cannot_rank_actions_are_refused() {
    let (_, policy) = flat_policy(0.0);
    let wrong_dim = ActionSearch {
        bounds: vec![(-1.0, 1.0), (-1.0, 1.0)],
        steps: vec![0.5, 0.5],
        rounds: 4,
    };
    assert!(policy.clone().with_search(wrong_dim).is_err());
    let no_rounds = ActionSearch {
        bounds: vec![(-1.0, 1.0)],
        steps: vec![0.5],
        rounds: 0,
    };
    assert!(policy.clone().with_search(no_rounds).is_err());
    let zero_step = ActionSearch {
        bounds: vec![(-1.0, 1.0)],
        steps: vec![0.0],
        rounds: 4,
    };
    assert!(policy.clone().with_search(zero_step).is_err());
    let search = ActionSearch::from_grid(&policy.actions, vec![(-1.0, 1.0)], 4).unwrap();
    // A deeper look-ahead ranks by another value: refused in either order.
    let deep = policy.clone().with_lookahead(2).unwrap();
    let e = deep.with_search(search.clone()).unwrap_err().to_string();
    assert!(e.contains("look-ahead"), "{e}");
    let searched = policy.with_search(search).unwrap();
    assert!(searched.with_lookahead(2).is_err());
}

/// Policy iteration on the integrator s' = s + 0.1·a (variance 10⁻⁴) with a value GP of one
/// spacing, the grid {−1, 1} (no way to stay), the reward peaked at 0.037: grid-only planning,
/// then planning with the search.
fn planned(search: bool) -> (gprl::IndependentDims, gprl::PolicyIterationResult) {
    let model = integrator(0.1, 1e-4);
    let support = SupportSet::grid(&[21], &[(-1.0, 1.0)]).unwrap();
    let actions: Vec<Vec<f64>> = vec![vec![-1.0], vec![1.0]];
    let reward = Reward::new(vec![0], vec![0.037], vec![0.05]).unwrap();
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
            relative_tolerance: 1e-9,
        },
        max_iterations: 30,
        value_gp: ValueGpConfig {
            hyperparameters: ValueHyperparameters::Fixed {
                signal_variance: 1.0,
                lengthscales: LengthScales::Absolute(vec![0.1]),
            },
            noise_variance: 0.01,
            ..ValueGpConfig::default()
        },
        search: search.then(|| ActionSearch::from_grid(&actions, vec![(-1.0, 1.0)], 16).unwrap()),
        ..Default::default()
    };
    let result = policy_iteration(&problem, &config, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
    (model, result)
}

#[test]
fn planning_with_the_search_evaluates_the_searched_actions() {
    use gprl::TransitionModel;
    let (_, grid) = planned(false);
    assert!(grid.support_search.iter().all(Option::is_none));
    let (model, searched) = planned(true);
    let reward = Reward::new(vec![0], vec![0.037], vec![0.05]).unwrap();
    let support = SupportSet::grid(&[21], &[(-1.0, 1.0)]).unwrap();
    let beta = searched.value_gp.beta();
    let scale = searched.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut off_grid = 0;
    for (i, a) in searched.support_search.iter().enumerate() {
        let Some(a) = a else { continue };
        assert!((-1.0..=1.0).contains(&a[0]), "{a:?}");
        assert_ne!(a[0], [-1.0, 1.0][searched.support_actions[i]]);
        off_grid += 1;
        // The evaluation followed the searched action: v_i = r(s_i, a) + γ W(μ, σ²)ᵀ β.
        let s = &support.points()[i];
        let x = gp_core::faer::Mat::from_fn(1, 1, |_, _| s[0]);
        let u = gp_core::faer::Mat::from_fn(1, 1, |_, _| a[0]);
        let p = model.predict(x.as_ref(), u.as_ref()).unwrap();
        let (m, v) = ([p.mean[(0, 0)]], [p.variance[(0, 0)]]);
        let mut w = vec![0.0; support.len()];
        searched.value_gp.expected_kernel_row(&m, &v, &mut w);
        let bellman =
            reward.expected(&m, &v) + 0.9 * w.iter().zip(beta).map(|(w, b)| w * b).sum::<f64>();
        assert!(
            (searched.values[i] - bellman).abs() <= 1e-8 * scale,
            "state {i}: {} against {bellman}",
            searched.values[i]
        );
    }
    // Beside the goal (the support states 0 and 0.1) the grid can only overshoot; the search
    // stops nearer.
    assert!(off_grid >= 2, "{off_grid} searched states");
    assert!(searched.support_search[10].is_some() && searched.support_search[11].is_some());
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        mean(&searched.values) > mean(&grid.values),
        "{} against {}",
        mean(&searched.values),
        mean(&grid.values)
    );
}

#[test]
fn planning_with_the_search_needs_held_hyperparameters() {
    let model = integrator(0.1, 0.0);
    let support = SupportSet::grid(&[5], &[(-1.0, 1.0)]).unwrap();
    let actions: Vec<Vec<f64>> = vec![vec![-1.0], vec![1.0]];
    let reward = Reward::new(vec![0], vec![0.0], vec![0.05]).unwrap();
    let problem = Problem {
        model: &model,
        support: &support,
        actions: &actions,
        reward: &reward,
        absorbing: None,
    };
    let config = PolicyIterationConfig {
        search: Some(ActionSearch::from_grid(&actions, vec![(-1.0, 1.0)], 4).unwrap()),
        ..Default::default()
    };
    let err = config.check(&problem).unwrap_err().to_string();
    assert!(err.contains("held value-GP hyperparameters"), "{err}");
}
