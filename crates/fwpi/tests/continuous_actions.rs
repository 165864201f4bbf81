//! Continuous actions: a spec without an action grid gets one derived from the action box and
//! acts by a search of the box from the greedy grid action.

use crate::common;

use fwpi::{
    ActionDimSpec, ActionSearchSpec, BenchmarkName, FleetTransitions, MAX_DERIVED_GRID, ModelKind,
    Planner, ProblemSpec, learn_from_data,
};

fn continuous_mountain_car() -> ProblemSpec {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    spec.action.grid.clear();
    spec
}

fn fleet_data(spec: &ProblemSpec) -> FleetTransitions {
    common::simulated(spec, BenchmarkName::MountainCar, vec![20, 100, 100], 4)
}

#[test]
fn a_spec_without_a_grid_acts_anywhere_in_its_box_and_never_worse_than_its_grid() {
    let spec = continuous_mountain_car();
    let json = serde_json::to_value(&spec).unwrap();
    assert!(
        json["action"].get("grid").is_none(),
        "an absent grid is not written"
    );
    let back: ProblemSpec = serde_json::from_value(json).unwrap();
    assert_eq!(back, spec);
    let problem = spec.check().unwrap();
    // The force box [−1, 1]: its low, middle and high.
    assert_eq!(problem.actions(), &[vec![-1.0], vec![0.0], vec![1.0]]);
    let search = problem.action_search().expect("continuous actions search");
    assert_eq!(search.rounds, 12);
    assert_eq!(search.bounds, vec![(-1.0, 1.0)]);
    let data = fleet_data(&spec);
    let agent = learn_from_data(&problem, &data, "target", ModelKind::Single, 1).unwrap();
    // The same problem acting on its grid only.
    let mut gridded = spec.clone();
    gridded.action.grid = vec![vec![-1.0], vec![0.0], vec![1.0]];
    let grid_agent = learn_from_data(
        &gridded.check().unwrap(),
        &data,
        "target",
        ModelKind::Single,
        1,
    )
    .unwrap();
    assert_eq!(
        agent.diagnostics().support_values,
        grid_agent.diagnostics().support_values,
        "planning is on the grid either way"
    );
    let mut off_grid = 0;
    for i in 0..15 {
        for j in 0..9 {
            let state = [-1.1 + 1.65 * i as f64 / 14.0, -0.07 + 0.14 * j as f64 / 8.0];
            let a = agent.act(&state).unwrap();
            assert!((-1.0..=1.0).contains(&a[0]), "{a:?}");
            if ![-1.0, 0.0, 1.0].contains(&a[0]) {
                off_grid += 1;
            }
            // The grid's choice is where the search starts.
            let g = grid_agent.act(&state).unwrap();
            if a != g {
                assert!((a[0] - g[0]).abs() < 1.0 + 1e-12, "{a:?} from {g:?}");
            }
        }
    }
    assert!(
        off_grid > 0,
        "some state's best force lies between the grid's"
    );
}

#[test]
fn many_action_dimensions_get_a_star_and_a_search_needs_a_one_decision_look_ahead() {
    let mut spec = continuous_mountain_car();
    let dim = |k: usize| ActionDimSpec {
        name: format!("u{k}"),
        low: -2.0,
        high: 2.0,
        scale: 2.0,
        offset: 0.0,
        increments: None,
    };
    spec.action.dims = (0..4).map(dim).collect();
    let four = spec.check().unwrap();
    assert_eq!(four.actions().len(), 81);
    const { assert!(81 <= MAX_DERIVED_GRID) };
    // The middle of 3⁴ combinations, the first dimension varying slowest.
    assert_eq!(four.actions()[40], vec![0.0; 4]);
    spec.action.dims = (0..6).map(dim).collect();
    let six = spec.check().unwrap();
    // 3⁶ = 729 > 243: the middle, then each dimension at its low and high.
    assert_eq!(six.actions().len(), 13);
    assert_eq!(six.actions()[0], vec![0.0; 6]);
    assert_eq!(six.actions()[1], vec![-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(six.actions()[12], vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    // Steps of half the grid's spacing in model units (the box is ±1 there).
    assert_eq!(six.action_search().unwrap().steps, vec![0.5; 6]);

    let mut deep = continuous_mountain_car();
    deep.learn.lookahead = 2;
    let e = deep.check().unwrap_err().to_string();
    assert!(e.contains("look-ahead") || e.contains("lookahead"), "{e}");
    // A grid with a search asks for it.
    let mut searched = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    searched.action.search = Some(ActionSearchSpec {
        rounds: 3,
        planning: false,
    });
    assert_eq!(searched.check().unwrap().action_search().unwrap().rounds, 3);
    searched.action.search = Some(ActionSearchSpec {
        rounds: 0,
        planning: false,
    });
    assert!(searched.check().is_err());
    let plain = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    assert!(plain.check().unwrap().action_search().is_none());
}

#[test]
fn planning_with_the_search_takes_searched_actions_at_support_states() {
    let mut spec = continuous_mountain_car();
    spec.action.search = Some(ActionSearchSpec {
        rounds: 12,
        planning: true,
    });
    let json = serde_json::to_value(&spec).unwrap();
    assert_eq!(json["action"]["search"]["planning"], true);
    assert_eq!(serde_json::from_value::<ProblemSpec>(json).unwrap(), spec);
    let planned = spec.check().unwrap();
    assert!(planned.policy_iteration().search.is_some());
    let acting = continuous_mountain_car().check().unwrap();
    assert!(acting.policy_iteration().search.is_none());
    let data = fleet_data(&spec);
    let with = learn_from_data(&planned, &data, "target", ModelKind::Single, 1).unwrap();
    let without = learn_from_data(&acting, &data, "target", ModelKind::Single, 1).unwrap();
    let d = with.diagnostics();
    assert!(d.searched_support_points > 0, "no support state searched");
    assert_eq!(without.diagnostics().searched_support_points, 0);
    assert_ne!(d.support_values, without.diagnostics().support_values);
    // Planning over more actions than the grid's: the support values are at least the grid's
    // on average (each improvement takes a searched action only where its Q is higher).
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        mean(&d.support_values) >= mean(&without.diagnostics().support_values),
        "{} against {}",
        mean(&d.support_values),
        mean(&without.diagnostics().support_values)
    );
    // The paper's planner refits the value GP by evidence every iteration: no search there.
    let mut paper = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Paper).unwrap();
    paper.action.search = Some(ActionSearchSpec {
        rounds: 4,
        planning: true,
    });
    let e = paper.check().unwrap_err().to_string();
    assert!(e.contains("held value-GP hyperparameters"), "{e}");
}
