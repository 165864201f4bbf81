//! Actions that increment a state dimension: the models see the commanded value s + f·a + o in
//! place of s and a, and a Δ output is what the system adds to the command.

use crate::common;

use common::Linear;
use gp_core::faer::Mat;
use gprl::{Increment, IndependentDims, ModelInputs, OutputKind, Period, TransitionModel};

fn turn(state: usize, action: usize) -> Increment {
    Increment {
        state,
        action,
        factor: 0.5,
        offset: 0.25,
    }
}

#[test]
fn an_incremented_state_is_seen_as_its_commanded_value_and_its_action_is_no_input() {
    // States (s0, s1), actions (a0, a1); a1 moves s1.
    let inputs = ModelInputs::new(vec![0, 1], Vec::new(), 2)
        .unwrap()
        .with_increments(vec![turn(1, 1)])
        .unwrap();
    assert_eq!(inputs.width(), 3, "s0, s1 + 0.5 a1 + 0.25, a0");
    let s = Mat::from_fn(2, 2, |i, d| [[1.0, 2.0], [-1.0, 0.5]][i][d]);
    let a = Mat::from_fn(2, 2, |i, k| [[3.0, 4.0], [0.0, -2.0]][i][k]);
    let x = inputs.matrix(s.as_ref(), a.as_ref());
    assert_eq!(
        (0..2)
            .map(|i| (0..3).map(|j| x[(i, j)]).collect::<Vec<_>>())
            .collect::<Vec<_>>(),
        vec![vec![1.0, 4.25, 3.0], vec![-1.0, -0.25, 0.0]]
    );
    assert_eq!(inputs.delta_origin(1, 2.0, |k| [3.0, 4.0][k]), 4.25);
    assert_eq!(inputs.delta_origin(0, 1.0, |k| [3.0, 4.0][k]), 1.0);
}

#[test]
fn a_delta_output_of_an_incremented_state_is_added_to_the_command() {
    // The model of s0's change predicts a constant residual of −0.1 from the one input
    // (the commanded value): s0' = s0 + 0.5 a + 0.25 − 0.1.
    let model = IndependentDims::new(
        vec![Box::new(Linear {
            coefficients: vec![0.0],
            variance: 1e-3,
        })],
        vec![OutputKind::Delta],
        vec![0],
        1,
    )
    .unwrap()
    .with_increments(vec![turn(0, 0)])
    .unwrap();
    let s = Mat::from_fn(1, 1, |_, _| 1.0);
    let a = Mat::from_fn(1, 1, |_, _| 2.0);
    let p = model.predict(s.as_ref(), a.as_ref()).unwrap();
    assert_eq!(p.mean[(0, 0)], 2.25);
    assert_eq!(p.variance[(0, 0)], 1e-3);
    // From an uncertain state the command's variance is the state's, added to the model's.
    let v = Mat::from_fn(1, 1, |_, _| 0.02);
    let q = model
        .predict_uncertain(s.as_ref(), v.as_ref(), a.as_ref())
        .unwrap();
    assert_eq!(q.mean[(0, 0)], 2.25);
    assert!((q.variance[(0, 0)] - 0.021).abs() < 1e-15);
}

#[test]
fn impossible_increments_are_refused() {
    let base = || ModelInputs::new(vec![0, 1], Vec::new(), 2).unwrap();
    let refused = |incs: Vec<Increment>| base().with_increments(incs).is_err();
    assert!(refused(vec![turn(0, 2)]), "an action that does not exist");
    assert!(
        refused(vec![turn(0, 0), turn(0, 1)]),
        "one state moved twice"
    );
    assert!(
        refused(vec![turn(0, 0), turn(1, 0)]),
        "one action moving two states"
    );
    assert!(
        ModelInputs::new(vec![1], Vec::new(), 1)
            .unwrap()
            .with_increments(vec![turn(0, 0)])
            .is_err(),
        "a state that is no model input"
    );
    let mut zero = turn(0, 0);
    zero.factor = 0.0;
    assert!(refused(vec![zero]), "a factor of zero");
    let mut nan = turn(0, 0);
    nan.offset = f64::NAN;
    assert!(refused(vec![nan]), "a non-finite offset");
    let angle = Period::new(-std::f64::consts::PI, 2.0 * std::f64::consts::PI).unwrap();
    assert!(
        ModelInputs::new(vec![0], vec![Some(angle)], 1)
            .unwrap()
            .with_increments(vec![turn(0, 0)])
            .is_err(),
        "a periodic state"
    );
    assert!(base().with_increments(vec![turn(0, 0), turn(1, 1)]).is_ok());
}
