use crate::common;

use common::*;
use faer::Mat;
use gp_core::{
    GpError, GpFitConfig, JitterPolicy, OptimiserConfig, ParamSetting, ParameterSpace, Transform,
    fit_hyperparameters, maximise,
};

#[test]
fn fitting_recovers_known_lengthscales() {
    let mut r = rng(2024);
    let x = random_inputs(&mut r, 250, 2, 2.0);
    let true_ls = [0.6, 2.0];
    let f = draw_gp(&mut r, &x, 1.5, &true_ls);
    let noise: f64 = 1e-3;
    let y: Vec<f64> = f
        .iter()
        .map(|v| v + noise.sqrt() * gp_core::standard_normal(&mut r))
        .collect();
    let config = GpFitConfig {
        restarts: 3,
        ..Default::default()
    };
    let fitted = fit_hyperparameters(
        x.as_ref(),
        &y,
        &config.check(x.ncols()).unwrap(),
        &mut rng(1),
    )
    .unwrap();
    let ls = fitted.gp.kernel().lengthscales();
    for (got, want) in ls.iter().zip(true_ls) {
        assert!(
            (got / want - 1.0).abs() < 0.25,
            "lengthscale {got} against true {want}"
        );
    }
    let s2 = fitted.gp.kernel().variance();
    assert!(s2 > 0.5 && s2 < 4.5, "signal variance {s2}");
    let nv = fitted.gp.noise_variance();
    assert!(nv > 0.3e-3 && nv < 3e-3, "noise variance {nv}");
    // The best start is at least as good as the first start's result.
    let first = fitted.optimisation.starts[0].value.unwrap();
    assert!(fitted.optimisation.value >= first);
}

#[test]
fn same_seed_gives_bit_identical_parameters() {
    let mut r = rng(8);
    let x = random_inputs(&mut r, 60, 3, 1.0);
    let y: Vec<f64> = (0..60)
        .map(|i| (x[(i, 0)] * 2.0).sin() + x[(i, 1)] * x[(i, 2)])
        .collect();
    let config = GpFitConfig {
        noise_variance: ParamSetting::Fixed(1e-8),
        restarts: 3,
        ..Default::default()
    };
    let a = fit_hyperparameters(
        x.as_ref(),
        &y,
        &config.check(x.ncols()).unwrap(),
        &mut rng(42),
    )
    .unwrap();
    let b = fit_hyperparameters(
        x.as_ref(),
        &y,
        &config.check(x.ncols()).unwrap(),
        &mut rng(42),
    )
    .unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.optimisation.params), bits(&b.optimisation.params));
    assert_eq!(
        a.gp.log_marginal_likelihood().to_bits(),
        b.gp.log_marginal_likelihood().to_bits()
    );
    // A different seed changes the random starts.
    let c = fit_hyperparameters(
        x.as_ref(),
        &y,
        &config.check(x.ncols()).unwrap(),
        &mut rng(43),
    )
    .unwrap();
    assert_ne!(
        bits(a.optimisation.starts[1].params.as_ref().unwrap()),
        bits(c.optimisation.starts[1].params.as_ref().unwrap())
    );
}

#[test]
fn fixed_parameters_stay_fixed() {
    let mut r = rng(4);
    let x = random_inputs(&mut r, 30, 1, 2.0);
    let y: Vec<f64> = (0..30).map(|i| x[(i, 0)].sin()).collect();
    let config = GpFitConfig {
        signal_variance: ParamSetting::Fixed(1.0),
        noise_variance: ParamSetting::Fixed(1e-8),
        ..Default::default()
    };
    let fitted = fit_hyperparameters(
        x.as_ref(),
        &y,
        &config.check(x.ncols()).unwrap(),
        &mut rng(0),
    )
    .unwrap();
    assert_eq!(fitted.gp.kernel().variance(), 1.0);
    assert_eq!(fitted.gp.noise_variance(), 1e-8);
    assert!(fitted.gp.kernel().lengthscales()[0] != 1.0);
}

#[test]
fn a_failing_start_is_scored_failed_and_the_others_go_on() {
    // Objective: −(x−2)²; undefined (an error) for x > 10.
    let objective = |p: &[f64]| -> gp_core::Result<(f64, Vec<f64>)> {
        if p[0] > 10.0 {
            return Err(GpError::InvalidConfig("outside the domain".into()));
        }
        Ok((-(p[0] - 2.0).powi(2), vec![-2.0 * (p[0] - 2.0)]))
    };
    let space = ParameterSpace::new(vec![("x".into(), Transform::Identity)]).unwrap();
    let res = maximise(
        &objective,
        &space,
        &[vec![50.0], vec![-3.0], vec![7.0]],
        &OptimiserConfig::default(),
    )
    .unwrap();
    assert!(res.starts[0].value.is_none(), "{:?}", res.starts[0]);
    assert!(res.starts[0].termination.contains("outside the domain"));
    assert!((res.params[0] - 2.0).abs() < 1e-4);
    assert!(res.best_start == 1 || res.best_start == 2);
    // All starts failing is an error, not a panic.
    let err = maximise(
        &objective,
        &space,
        &[vec![11.0], vec![12.0]],
        &OptimiserConfig::default(),
    )
    .unwrap_err();
    assert!(matches!(err, GpError::OptimisationFailed { starts: 2, .. }));
}

#[test]
fn transforms_round_trip_and_differentiate() {
    let ts = [
        Transform::Identity,
        Transform::Softplus,
        Transform::Exp,
        Transform::LogLogistic { lo: 1e-5, hi: 1e5 },
        Transform::Logistic { lo: -2.0, hi: 3.0 },
    ];
    for t in ts {
        for x in [0.01, 0.5, 1.0, 2.5] {
            let u = t.inverse("x", x).unwrap();
            assert!((t.forward(u) - x).abs() < 1e-10 * (1.0 + x), "{t:?} at {x}");
            let h = 1e-6;
            let fd = (t.forward(u + h) - t.forward(u - h)) / (2.0 * h);
            assert!(
                (fd - t.derivative(u)).abs() < 1e-6 * (1.0 + fd.abs()),
                "{t:?}: {fd} vs {}",
                t.derivative(u)
            );
        }
    }
    assert!(Transform::Softplus.inverse("v", -1.0).is_err());
    assert!(
        Transform::LogLogistic { lo: 1.0, hi: 2.0 }
            .inverse("l", 3.0)
            .is_err()
    );
    assert!(
        Transform::LogLogistic { lo: 0.0, hi: 2.0 }
            .validate()
            .is_err()
    );
    // Softplus does not overflow on large steps.
    assert_eq!(Transform::Softplus.forward(800.0), 800.0);
}

#[test]
fn bad_inputs_return_errors() {
    let x = Mat::from_fn(4, 2, |i, j| (i + j) as f64);
    let y = vec![0.0, 1.0, 2.0, 3.0];
    let k = gp_core::SquaredExponential::new(1.0, vec![1.0, 1.0]).unwrap();
    let pol = JitterPolicy::default();
    let fit = |x: &Mat<f64>, y: &[f64], k: gp_core::SquaredExponential, noise: f64| {
        gp_core::ExactGp::fit(x.as_ref(), y, k, noise, &pol).map(|_| ())
    };
    // Empty training set.
    let empty = Mat::<f64>::zeros(0, 2);
    assert!(matches!(
        fit(&empty, &[], k.clone(), 0.1),
        Err(GpError::EmptyTrainingSet { .. })
    ));
    // Mismatched targets and inputs, inputs and kernel.
    assert!(matches!(
        fit(&x, &y[..3], k.clone(), 0.1),
        Err(GpError::DimensionMismatch {
            expected: 4,
            found: 3,
            ..
        })
    ));
    let k3 = gp_core::SquaredExponential::new(1.0, vec![1.0; 3]).unwrap();
    assert!(matches!(
        fit(&x, &y, k3, 0.1),
        Err(GpError::DimensionMismatch {
            expected: 3,
            found: 2,
            ..
        })
    ));
    // NaN and infinite inputs and targets.
    let mut xn = x.clone();
    xn[(2, 1)] = f64::NAN;
    assert!(matches!(
        fit(&xn, &y, k.clone(), 0.1),
        Err(GpError::NonFinite { index: 5, .. })
    ));
    let yi = vec![0.0, f64::INFINITY, 2.0, 3.0];
    assert!(matches!(
        fit(&x, &yi, k.clone(), 0.1),
        Err(GpError::NonFinite { index: 1, .. })
    ));
    // Invalid hyperparameters.
    for (s2, l) in [
        (0.0, 1.0),
        (-1.0, 1.0),
        (f64::NAN, 1.0),
        (1.0, 0.0),
        (1.0, -2.0),
        (1.0, f64::INFINITY),
    ] {
        assert!(matches!(
            gp_core::SquaredExponential::new(s2, vec![l]),
            Err(GpError::InvalidHyperparameter { .. })
        ));
    }
    assert!(matches!(
        fit(&x, &y, k.clone(), -1e-3),
        Err(GpError::InvalidHyperparameter { .. })
    ));
    assert!(matches!(
        fit(&x, &y, k.clone(), f64::NAN),
        Err(GpError::InvalidHyperparameter { .. })
    ));
    // Test inputs of the wrong width and with NaNs.
    let gp = gp_core::ExactGp::fit(x.as_ref(), &y, k.clone(), 0.1, &pol).unwrap();
    assert!(matches!(
        gp.predict(Mat::<f64>::zeros(2, 3).as_ref()),
        Err(GpError::DimensionMismatch { .. })
    ));
    let mut t = Mat::<f64>::zeros(2, 2);
    t[(1, 1)] = f64::NEG_INFINITY;
    assert!(matches!(
        gp.predict(t.as_ref()),
        Err(GpError::NonFinite { .. })
    ));
    // Fitting: ragged rows, empty data, bad configuration.
    assert!(matches!(
        gp_core::matrix_from_rows(&[vec![1.0, 2.0], vec![1.0]]),
        Err(GpError::DimensionMismatch { .. })
    ));
    let mut r = rng(0);
    assert!(matches!(
        GpFitConfig::default()
            .check(2)
            .and_then(|c| fit_hyperparameters(empty.as_ref(), &[], &c, &mut r)),
        Err(GpError::EmptyTrainingSet { .. })
    ));
    let bad = GpFitConfig {
        initial_lengthscales: Some(vec![1.0; 5]),
        ..Default::default()
    };
    assert!(matches!(
        bad.check(x.ncols())
            .and_then(|c| fit_hyperparameters(x.as_ref(), &y, &c, &mut r)),
        Err(GpError::DimensionMismatch { .. })
    ));
    let bad = GpFitConfig {
        lengthscale_bounds: (2.0, 1.0),
        ..Default::default()
    };
    assert!(matches!(
        bad.check(x.ncols())
            .and_then(|c| fit_hyperparameters(x.as_ref(), &y, &c, &mut r)),
        Err(GpError::InvalidConfig(_))
    ));
    let bad = GpFitConfig {
        noise_variance: ParamSetting::Fixed(-1.0),
        ..Default::default()
    };
    assert!(matches!(
        bad.check(x.ncols())
            .and_then(|c| fit_hyperparameters(x.as_ref(), &y, &c, &mut r)),
        Err(GpError::InvalidHyperparameter { .. })
    ));
}

#[test]
fn per_dimension_bounds_hold_the_fitted_lengthscales() {
    // The evidence wants long length scales here (a nearly linear function in dimension 0, a
    // constant in dimension 1); tight per-dimension upper bounds must hold them, and the global
    // bounds must be ignored where per-dimension ones are given.
    let mut r = rng(5);
    let x = random_inputs(&mut r, 40, 2, 1.0);
    let y: Vec<f64> = (0..40).map(|i| 0.5 * x[(i, 0)]).collect();
    let free = GpFitConfig {
        noise_variance: ParamSetting::Fixed(1e-4),
        restarts: 0,
        ..Default::default()
    };
    let unbounded =
        fit_hyperparameters(x.as_ref(), &y, &free.check(x.ncols()).unwrap(), &mut rng(1)).unwrap();
    let ls = unbounded.gp.kernel().lengthscales().to_vec();
    assert!(
        ls[0] > 1.0 && ls[1] > 1.0,
        "the unbounded fit is long: {ls:?}"
    );
    let bounds = vec![(0.05, 0.4), (0.1, 0.7)];
    let capped = GpFitConfig {
        lengthscale_bounds_per_dim: Some(bounds.clone()),
        ..free
    };
    let fitted = fit_hyperparameters(
        x.as_ref(),
        &y,
        &capped.check(x.ncols()).unwrap(),
        &mut rng(1),
    )
    .unwrap();
    for (d, (&l, &(lo, hi))) in fitted
        .gp
        .kernel()
        .lengthscales()
        .iter()
        .zip(&bounds)
        .enumerate()
    {
        assert!(
            l >= lo && l <= hi,
            "length scale {d} = {l} outside ({lo}, {hi})"
        );
    }
    // The cap binds: the optimum sits at the upper bounds.
    let got = fitted.gp.kernel().lengthscales();
    assert!(got[0] > 0.35 && got[1] > 0.6, "{got:?}");
}

/// The progress hook sees every evaluation of every start, in order, with the best value so
/// far; it changes neither the fit nor the settings' JSON or equality.
#[test]
fn the_progress_hook_sees_every_evaluation_and_changes_nothing() {
    use std::sync::{Arc, Mutex};
    let mut r = rng(5);
    let x = random_inputs(&mut r, 40, 2, 1.0);
    let y: Vec<f64> = (0..40)
        .map(|i| (x[(i, 0)] * 3.0).sin() + x[(i, 1)])
        .collect();
    let steps = Arc::new(Mutex::new(Vec::<gp_core::FitStep>::new()));
    let seen = steps.clone();
    let plain = GpFitConfig {
        restarts: 2,
        ..Default::default()
    };
    let hooked = GpFitConfig {
        optimiser: OptimiserConfig {
            progress: gp_core::FitProgress::new(move |s| seen.lock().unwrap().push(*s)),
            ..plain.optimiser.clone()
        },
        ..plain.clone()
    };
    assert!(hooked.optimiser.progress.is_set());
    assert_eq!(plain, hooked);
    assert_eq!(
        serde_json::to_string(&plain).unwrap(),
        serde_json::to_string(&hooked).unwrap()
    );
    let fit = |c: &GpFitConfig| {
        fit_hyperparameters(x.as_ref(), &y, &c.check(2).unwrap(), &mut rng(3)).unwrap()
    };
    let (a, b) = (fit(&plain), fit(&hooked));
    assert_eq!(
        a.gp.log_marginal_likelihood().to_bits(),
        b.gp.log_marginal_likelihood().to_bits()
    );
    let steps = steps.lock().unwrap();
    let starts = &b.optimisation.starts;
    assert_eq!(starts.len(), 3);
    assert_eq!(
        steps.len(),
        starts.iter().map(|s| s.evaluations).sum::<usize>()
    );
    for (k, outcome) in starts.iter().enumerate() {
        let mine: Vec<_> = steps.iter().filter(|s| s.start == k).collect();
        assert_eq!(mine.len(), outcome.evaluations);
        for (i, s) in mine.iter().enumerate() {
            assert_eq!((s.evaluation, s.starts), (i + 1, 3));
            assert!(s.best >= s.value);
            if i > 0 {
                assert!(s.best >= mine[i - 1].best);
            }
        }
        assert_eq!(mine.last().unwrap().best, outcome.value.unwrap());
    }
    assert!(steps.iter().all(|s| s.output.is_none()));
    // `for_output` tags every step it passes on, and leaves no hook as none.
    let tagged = Arc::new(Mutex::new(Vec::<gp_core::FitStep>::new()));
    let into = tagged.clone();
    let hook = gp_core::FitProgress::new(move |s| into.lock().unwrap().push(*s)).for_output(4);
    let tagged_config = GpFitConfig {
        optimiser: OptimiserConfig {
            progress: hook,
            ..plain.optimiser.clone()
        },
        ..plain.clone()
    };
    fit(&tagged_config);
    let tagged = tagged.lock().unwrap();
    assert_eq!(tagged.len(), steps.len());
    for (t, s) in tagged.iter().zip(steps.iter()) {
        assert_eq!(t.output, Some(4));
        assert_eq!(
            (t.start, t.evaluation, t.value.to_bits()),
            (s.start, s.evaluation, s.value.to_bits())
        );
    }
    assert!(!gp_core::FitProgress::none().for_output(1).is_set());
}

/// The stall rule ends a start whose best objective has stopped rising (relative to its size)
/// and keeps that best point; invalid rules are refused.
#[test]
fn a_stalled_start_stops_and_keeps_its_best_point() {
    use std::sync::{Arc, Mutex};
    let mut r = rng(9);
    let x = random_inputs(&mut r, 80, 2, 1.0);
    let y: Vec<f64> = (0..80)
        .map(|i| (x[(i, 0)] * 2.0).sin() * x[(i, 1)])
        .collect();
    let full = GpFitConfig {
        noise_variance: ParamSetting::Fixed(1e-6),
        restarts: 0,
        optimiser: OptimiserConfig {
            max_iters: 1000,
            ..OptimiserConfig::default()
        },
        ..Default::default()
    };
    let bests = Arc::new(Mutex::new(Vec::new()));
    let seen = bests.clone();
    let stall = gp_core::Stall {
        evaluations: 5,
        relative: 1e-4,
    };
    let stalling = GpFitConfig {
        optimiser: OptimiserConfig {
            stall: Some(stall),
            progress: gp_core::FitProgress::new(move |s| seen.lock().unwrap().push(s.best)),
            ..full.optimiser.clone()
        },
        ..full.clone()
    };
    let fit = |c: &GpFitConfig| {
        fit_hyperparameters(x.as_ref(), &y, &c.check(2).unwrap(), &mut rng(1)).unwrap()
    };
    let (a, b) = (fit(&full), fit(&stalling));
    let (sa, sb) = (&a.optimisation.starts[0], &b.optimisation.starts[0]);
    assert!(sb.termination.starts_with("stalled"), "{}", sb.termination);
    assert!(
        sb.evaluations < sa.evaluations,
        "{} against {}",
        sb.evaluations,
        sa.evaluations
    );
    let bests = bests.lock().unwrap();
    let n = bests.len();
    assert_eq!(n, sb.evaluations);
    let last = bests[n - 1];
    assert!(last - bests[n - 1 - stall.evaluations] < stall.relative * last.abs().max(1.0));
    // No earlier window had stalled.
    for k in stall.evaluations..n - 1 {
        assert!(
            bests[k] - bests[k - stall.evaluations] >= stall.relative * bests[k].abs().max(1.0)
        );
    }
    // The model is the best point reached, and it is close to the full fit's.
    assert_eq!(b.gp.log_marginal_likelihood(), sb.value.unwrap());
    assert!(sb.value.unwrap() <= sa.value.unwrap() + 1e-9 * sa.value.unwrap().abs());
    for bad in [
        gp_core::Stall {
            evaluations: 0,
            relative: 1e-4,
        },
        gp_core::Stall {
            evaluations: 3,
            relative: 0.0,
        },
    ] {
        let mut c = full.clone();
        c.optimiser.stall = Some(bad);
        assert!(c.check(2).is_err());
    }
}
