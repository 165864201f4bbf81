//! Planner settings derived from the problem and its data (a spec without `support`): what the
//! rule chooses, checked against the rule recomputed from the data, and the refusals.

use crate::common;

use fwpi::envs::Transition;
use fwpi::{
    Benchmark, BenchmarkName, DerivationRule, FleetTransitions, MAX_DERIVED_GRID_SUPPORT,
    ModelKind, Planner, ProblemSpec, RowLength, ValidProblem, learn, learn_from_data,
};
use gprl::{SupportDesign, SupportSet, ValueHyperparameters};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A built-in spec with its planner settings left to be derived.
fn underived(name: BenchmarkName) -> ProblemSpec {
    let mut spec = ProblemSpec::builtin(name, Planner::Stable).unwrap();
    spec.support = None;
    spec
}

/// The built-in fleet's simulated transitions read through `spec` (seed 7).
fn fleet_data(spec: &ProblemSpec, name: BenchmarkName, samples: Vec<usize>) -> FleetTransitions {
    common::simulated(spec, name, samples, 7)
}

/// The hold the rule gives, recomputed from the transitions: the smallest h with h · max_d
/// (median |Δs_d| / spacing_d) ≥ 1 over the value dimensions, at most 8.
fn expected_hold(data: &FleetTransitions, spacing: &[f64], value_dims: &[bool]) -> usize {
    let fastest = (0..spacing.len())
        .filter(|&d| value_dims[d])
        .map(|d| {
            let mut steps: Vec<f64> = (data.batches.iter().flatten())
                .map(|t| (t.next_state[d] - t.state[d]).abs())
                .collect();
            steps.sort_by(f64::total_cmp);
            let n = steps.len();
            let median = if n % 2 == 1 {
                steps[n / 2]
            } else {
                0.5 * (steps[n / 2 - 1] + steps[n / 2])
            };
            median / spacing[d]
        })
        .fold(0.0, f64::max);
    ((1.0 / fastest).ceil() as usize).clamp(1, 8)
}

fn held_lengthscales(problem: &ValidProblem) -> Vec<f64> {
    match &problem.learn().policy_iteration.value_gp.hyperparameters {
        ValueHyperparameters::Fixed { lengthscales, .. } => match lengthscales {
            gprl::LengthScales::Absolute(l) => l.clone(),
            other => panic!("absolute length scales expected, got {other:?}"),
        },
        other => panic!("held hyperparameters expected, got {other:?}"),
    }
}

#[test]
fn mountain_car_gets_a_grid_in_its_state_box_and_a_hold_from_its_reach() {
    let spec = underived(BenchmarkName::MountainCar);
    let pending = spec.check().unwrap();
    assert_eq!(
        pending.pending_derivation(),
        Some(DerivationRule::default())
    );
    let data = fleet_data(&spec, BenchmarkName::MountainCar, vec![20, 100, 100]);
    let (problem, derived) = pending.ready_for(&data.batches).unwrap();
    let derived = derived.expect("a spec without support derives its settings");
    assert_eq!(problem.pending_derivation(), None);
    assert_eq!(problem.planner(), Planner::Stable);
    // 400 support states in two value dimensions: 20 × 20 cell centres in the state box.
    assert_eq!(
        derived.design,
        SupportDesign::Grid {
            points_per_dim: vec![20, 20]
        }
    );
    let boxed: Vec<(f64, f64)> = (spec.state.iter())
        .map(|d| ((d.low - d.offset) / d.scale, (d.high - d.offset) / d.scale))
        .collect();
    assert_eq!(derived.support_box, boxed);
    assert_eq!(problem.support_bounds(), boxed.as_slice());
    for d in 0..2 {
        let spacing = (boxed[d].1 - boxed[d].0) / 20.0;
        assert!((derived.spacing[d] - spacing).abs() < 1e-12);
    }
    assert_eq!(held_lengthscales(&problem), derived.spacing);
    let hold = expected_hold(&data, &derived.spacing, &derived.value_dims);
    assert_eq!(derived.hold, hold);
    assert_eq!(problem.learn().policy_iteration.action_repeat, hold);
    assert!(hold > 1, "one step moves the car by a third of a spacing");
    // The goal is the episode's end: absorbing in planning.
    assert_eq!(problem.learn().goal, fwpi::GoalInPlanning::Absorbing);
    assert!(
        derived.summary().contains("grid 20×20"),
        "{}",
        derived.summary()
    );
}

#[test]
fn cart_pole_widens_its_box_to_the_failure_bounds_and_the_row_power_gets_one_point() {
    let spec = underived(BenchmarkName::CartPole);
    let data = fleet_data(&spec, BenchmarkName::CartPole, vec![10, 50, 50]);
    let pending = spec.check().unwrap();
    let (problem, derived) = pending.ready_for(&data.batches).unwrap();
    let derived = derived.unwrap();
    // The data are drawn near upright (|x| ≤ 0.15); the cart fails beyond |x| = 2.4.
    assert_eq!(spec.state[0].low, -0.15);
    assert_eq!(derived.support_box[0], (-2.4, 2.4));
    assert_eq!(
        problem
            .spec()
            .support
            .as_ref()
            .unwrap()
            .bounds
            .as_ref()
            .unwrap()[0],
        (-2.4, 2.4)
    );
    // 400^(1/4) = 4.47, raised to the minimum of five points per dimension.
    assert_eq!(
        derived.design,
        SupportDesign::Grid {
            points_per_dim: vec![5, 5, 5, 5]
        }
    );
    assert_eq!(
        derived.hold,
        expected_hold(&data, &derived.spacing, &derived.value_dims)
    );

    let spec = underived(BenchmarkName::WindFarm);
    let data_wf = fleet_data(&spec, BenchmarkName::WindFarm, vec![20; 8]);
    let pending = spec.check().unwrap();
    let (problem, derived) = pending.ready_for(&data_wf.batches).unwrap();
    let derived = derived.unwrap();
    // The power is computed from the yaws, not a model input: one point, a flat length scale.
    assert_eq!(derived.value_dims, vec![true, true, false]);
    assert_eq!(
        derived.design,
        SupportDesign::Grid {
            points_per_dim: vec![20, 20, 1]
        }
    );
    assert_eq!(held_lengthscales(&problem)[2], 1000.0);
}

#[test]
fn five_value_dimensions_are_a_maximin_hypercube_of_the_budget() {
    // A row of six turbines: five yaws (value dimensions) and the row's power.
    let bench = Benchmark::yaw_row(RowLength::new(6).unwrap()).stable();
    let mut spec = ProblemSpec::of(&bench).unwrap();
    spec.support = None;
    spec.derive = Some(DerivationRule {
        support_points: 300,
        ..DerivationRule::default()
    });
    let pending = spec.check().unwrap();
    // Transitions that turn every yaw by one step of 1° (model units: 1/45), the power moving.
    let step = 1.0 / 45.0;
    let batches: Vec<Vec<Transition>> = vec![
        (0..20)
            .map(|k| {
                let mut state = vec![0.01 * k as f64; 6];
                state[5] = 80.0;
                let mut next = state.iter().map(|x| x + step).collect::<Vec<_>>();
                next[5] = 81.0;
                Transition {
                    state,
                    action: vec![1.0; 5],
                    next_state: next,
                }
            })
            .collect(),
    ];
    let (problem, derived) = pending.ready_for(&batches).unwrap();
    let derived = derived.unwrap();
    // 5⁵ = 3,125 grid states would exceed MAX_DERIVED_GRID_SUPPORT: a hypercube of 300.
    assert!(5usize.pow(5) > MAX_DERIVED_GRID_SUPPORT);
    assert!(matches!(
        derived.design,
        SupportDesign::MaximinLatinHypercube { points: 300, .. }
    ));
    assert_eq!(
        derived.value_dims,
        vec![true, true, true, true, true, false]
    );
    // The hypercube's spacing along a yaw: its range over 300^(1/5).
    let side = 300f64.powf(0.2);
    for d in 0..5 {
        let (lo, hi) = derived.support_box[d];
        assert!((derived.spacing[d] - (hi - lo) / side).abs() < 1e-12);
    }
    // One step moves each yaw by 1/45: the hold reaches a spacing, at most 8 steps.
    let expected = ((derived.spacing[0] / step).ceil() as usize).min(8);
    assert_eq!(derived.hold, expected);
    let support = problem
        .support_set(&mut ChaCha8Rng::seed_from_u64(0))
        .unwrap();
    assert_eq!(support.len(), 300);
}

#[test]
fn refusals_say_what_to_change() {
    let mut both = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    both.derive = Some(DerivationRule::default());
    let e = both.check().unwrap_err().to_string();
    assert!(e.contains("not both"), "{e}");

    let mut paper = underived(BenchmarkName::MountainCar);
    paper.planner = Planner::Paper;
    let e = paper.check().unwrap_err().to_string();
    assert!(e.contains("\"stable\""), "{e}");

    let mut zero = underived(BenchmarkName::MountainCar);
    zero.derive = Some(DerivationRule {
        hold_spacings: 0.0,
        ..DerivationRule::default()
    });
    assert!(zero.check().is_err());

    // `learn` plans on a support set it is given: a problem still to be derived is refused.
    let spec = underived(BenchmarkName::MountainCar);
    let problem = spec.check().unwrap();
    let data = fleet_data(&spec, BenchmarkName::MountainCar, vec![10, 20, 20]);
    let support = SupportSet::grid(&[4, 4], &[(-1.2, 0.6), (-1.0, 1.0)]).unwrap();
    let e = learn(
        &problem,
        &data.batches,
        0,
        ModelKind::Single,
        &support,
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("derive"), "{e}");
}

#[test]
fn an_agent_learns_from_a_spec_without_planner_settings_and_says_what_it_chose() {
    let spec = underived(BenchmarkName::MountainCar);
    let text = serde_json::to_string(&spec).unwrap();
    assert!(
        !text.contains("\"support\""),
        "an absent support is not written"
    );
    let read: ProblemSpec = serde_json::from_str(&text).unwrap();
    assert_eq!(read, spec);
    let problem = read.check().unwrap();
    let data = fleet_data(&spec, BenchmarkName::MountainCar, vec![20, 100, 100]);
    let a = learn_from_data(&problem, &data, "target", ModelKind::Fleet, 3).unwrap();
    let b = learn_from_data(&problem, &data, "target", ModelKind::Fleet, 3).unwrap();
    let derived = a.diagnostics().derived.as_ref().expect("derived settings");
    assert_eq!(a.diagnostics().derived, b.diagnostics().derived);
    assert_eq!(a.policy().value.support.len(), 400);
    assert_eq!(
        a.diagnostics().support_values,
        b.diagnostics().support_values
    );
    // The saved agent keeps what was derived.
    let saved = serde_json::to_string(&a.to_saved().unwrap()).unwrap();
    let back: fwpi::SavedAgent = serde_json::from_str(&saved).unwrap();
    assert_eq!(back.diagnostics.derived.as_ref(), Some(derived));
    // A spec that gives its support learns as before, with nothing derived.
    let given = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    let c = learn_from_data(
        &given.check().unwrap(),
        &data,
        "target",
        ModelKind::Single,
        3,
    )
    .unwrap();
    assert!(c.diagnostics().derived.is_none());
}
