//! Sparse transition fits (`learn.model.approximation`): predictions close to the exact fits',
//! agents that keep the posterior over the inducing inputs instead of the data, and settings
//! refused where a sparse fit cannot honour them.

use crate::common;

use fwpi::{
    Agent, Approximation, BenchmarkName, FleetTransitions, ModelKind, Planner, ProblemSpec,
    SavedAgent, ValidProblem, fit_dimension, learn_from_data, simulate_fleet,
};
use gp_core::SparseMethod;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn problem(approximation: Option<Approximation>) -> ValidProblem {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    spec.learn.model.learn_noise = true;
    spec.learn.model.approximation = approximation;
    spec.check().unwrap()
}

fn data(problem: &ValidProblem, samples: Vec<usize>, seed: u64) -> FleetTransitions {
    let fleet = simulate_fleet(BenchmarkName::MountainCar, Some(samples), seed).unwrap();
    FleetTransitions::from_rows("mountain-car", &fleet, problem).unwrap()
}

/// The root mean square error of each output dimension's predicted mean on the target's
/// transitions of `held_out`.
fn rmse(
    models: &[fwpi::DimModel],
    problem: &ValidProblem,
    held_out: &FleetTransitions,
) -> Vec<f64> {
    let layout = problem.layout();
    models
        .iter()
        .enumerate()
        .map(|(e, m)| {
            let (x, y) = layout.training_set(&held_out.batches[0], e).unwrap();
            let p = m.predict(x.as_ref()).unwrap();
            let sum: f64 = y
                .iter()
                .enumerate()
                .map(|(i, v)| (p.mean[i] - v).powi(2))
                .sum();
            (sum / y.len() as f64).sqrt()
        })
        .collect()
}

fn fit_all(
    problem: &ValidProblem,
    data: &FleetTransitions,
    target_type: ModelKind,
) -> Vec<fwpi::DimModel> {
    let config = problem.model_config();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    (0..problem.state_dim())
        .map(|e| {
            fit_dimension(
                &data.batches,
                problem.layout(),
                e,
                0,
                target_type,
                config,
                &mut rng,
            )
            .unwrap()
        })
        .collect()
}

#[test]
fn sparse_fits_predict_as_well_as_the_exact_ones() {
    let exact = problem(None);
    let sparse = problem(Some(Approximation {
        inducing: 200,
        method: SparseMethod::Vfe,
        optimise_inducing: false,
    }));
    let train = data(&exact, vec![30, 200, 200], 1);
    let held_out = data(&exact, vec![300, 1, 1], 9);
    for target_type in [ModelKind::Fleet, ModelKind::Single] {
        let e = rmse(&fit_all(&exact, &train, target_type), &exact, &held_out);
        let models = fit_all(&sparse, &train, target_type);
        assert!(
            models
                .iter()
                .all(|m| matches!(m, fwpi::DimModel::Sparse(_)))
        );
        let s = rmse(&models, &sparse, &held_out);
        for (d, (x, y)) in e.iter().zip(&s).enumerate() {
            assert!(
                *y <= 1.2 * x + 1e-6,
                "{target_type} dimension {d}: held-out RMSE sparse {y:e}, exact {x:e}"
            );
        }
        if target_type == ModelKind::Single {
            // 200 inducing inputs for the target's 30 rows are its rows: the exact GP.
            for (x, y) in e.iter().zip(&s) {
                assert!(
                    (x - y).abs() <= 1e-5 * x,
                    "single: sparse {y:e}, exact {x:e}"
                );
            }
        }
        if target_type == ModelKind::Fleet {
            let c = models[0].correlation().unwrap();
            assert_eq!((c.nrows(), c.ncols()), (3, 3));
            assert!((c[(0, 0)] - 1.0).abs() < 1e-12);
        }
    }
}

#[test]
fn a_sparse_agent_keeps_its_posterior_not_its_data() {
    let sparse = problem(Some(Approximation {
        inducing: 30,
        method: SparseMethod::Fitc,
        optimise_inducing: false,
    }));
    let train = data(&sparse, vec![20, 200, 200], 3);
    let agent = learn_from_data(&sparse, &train, "target", ModelKind::Fleet, 4).unwrap();
    let saved = agent.to_saved().unwrap();
    let text = serde_json::to_string(&saved).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    for m in value["models"].as_array().unwrap() {
        assert_eq!(m["kind"], "sparse", "{m}");
        assert!(m.get("members").is_none() && m.get("x").is_none());
    }
    let loaded = Agent::from_saved(serde_json::from_str::<SavedAgent>(&text).unwrap()).unwrap();
    for k in 0..20 {
        let state = [-1.0 + 0.07 * k as f64, -0.06 + 0.006 * k as f64];
        assert_eq!(agent.act(&state).unwrap(), loaded.act(&state).unwrap());
    }
}

#[test]
fn settings_a_sparse_fit_cannot_honour_are_refused() {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    spec.learn.model.approximation = Some(Approximation {
        inducing: 0,
        method: SparseMethod::Vfe,
        optimise_inducing: false,
    });
    assert!(spec.check().unwrap_err().to_string().contains("inducing"));
    spec.learn.model.approximation = Some(Approximation {
        inducing: 10,
        method: SparseMethod::Vfe,
        optimise_inducing: false,
    });
    spec.learn.model.standardise_outputs = true;
    assert!(
        spec.check()
            .unwrap_err()
            .to_string()
            .contains("standardise")
    );
    spec.learn.model.standardise_outputs = false;
    let problem = spec.check().unwrap();
    let train = data(&problem, vec![10, 20, 20], 5);
    // The icm target has a sparse fit too, of the rank icm_rank says.
    spec.learn.model.icm_rank = Some(1);
    let problem = spec.check().unwrap();
    let agent = learn_from_data(&problem, &train, "target", ModelKind::Icm, 0).unwrap();
    for m in agent.models() {
        let fwpi::DimModel::Sparse(sparse) = m.as_ref() else {
            panic!("a sparse icm fit is a sparse model, got {m:?}")
        };
        assert_eq!(sparse.posterior.inducing().nrows(), 10);
        common::assert_rank_one_plus_diagonal(m.g().unwrap().as_ref());
    }
}

/// The rule that makes a fit sparse without an approximation in the settings: above
/// `sparse_above` rows in the exact fit's largest factorisation (the target's for single, each
/// member's for the fleet's block solver, all rows for joint, icm and the dense solver), and
/// only where a sparse fit can honour the settings.
#[test]
fn fits_above_the_row_limit_are_sparse_unless_the_settings_say_exact() {
    use fwpi::ModelConfig;
    use fwpi::fleet_coreg::SolverKind;
    let auto = ModelConfig::default();
    assert_eq!(auto.sparse_above, Some(ModelConfig::SPARSE_ABOVE));
    let l = ModelConfig::SPARSE_ABOVE;
    let rows = [100, l, l + 1];
    let halves = [100, l / 2, l / 2];
    let long = Some(Approximation::LONG_LOGS);
    let rule = |kind, rows: &[usize], target| auto.approximation_for(kind, rows, target);
    assert_eq!(rule(ModelKind::Single, &rows, 0), None);
    assert_eq!(rule(ModelKind::Single, &rows, 2), long);
    assert_eq!(rule(ModelKind::Fleet, &[100, l, l], 0), None);
    assert_eq!(rule(ModelKind::Fleet, &rows, 0), long);
    assert_eq!(rule(ModelKind::Fleet, &halves, 0), None);
    assert_eq!(rule(ModelKind::Joint, &halves, 0), long);
    assert_eq!(rule(ModelKind::Icm, &halves, 0), long);
    let dense = ModelConfig {
        solver: SolverKind::Dense,
        ..ModelConfig::default()
    };
    assert_eq!(dense.approximation_for(ModelKind::Fleet, &halves, 0), long);
    // Exact at every size; a zero noise or standardised outputs cannot be sparse.
    for exact in [
        ModelConfig {
            sparse_above: None,
            ..ModelConfig::default()
        },
        ModelConfig {
            noise_variance: 0.0,
            ..ModelConfig::default()
        },
        ModelConfig {
            standardise_outputs: true,
            ..ModelConfig::default()
        },
    ] {
        assert_eq!(exact.approximation_for(ModelKind::Fleet, &rows, 0), None);
    }
    // A given approximation is used at every size.
    let given = Approximation {
        inducing: 7,
        ..Approximation::LONG_LOGS
    };
    let with = ModelConfig {
        approximation: Some(given),
        ..ModelConfig::default()
    };
    assert_eq!(
        with.approximation_for(ModelKind::Single, &[3], 0),
        Some(given)
    );
    // The default is not written, so specs and run keys read as before; null means exact.
    let json = serde_json::to_value(&auto).unwrap();
    assert!(json.get("sparse_above").is_none(), "{json}");
    let exact: ModelConfig = serde_json::from_value({
        let mut j = json.clone();
        j["sparse_above"] = serde_json::Value::Null;
        j
    })
    .unwrap();
    assert_eq!(exact.sparse_above, None);
    assert_eq!(
        serde_json::to_value(&exact).unwrap()["sparse_above"],
        serde_json::Value::Null
    );
    let back: ModelConfig = serde_json::from_value(json).unwrap();
    assert_eq!(back, auto);
}

/// A fit whose data pass the limit is sparse (its model keeps 500 inducing inputs at most),
/// and the same fit with `sparse_above: null` is exact.
#[test]
fn a_fit_past_the_limit_becomes_sparse() {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    spec.learn.model.learn_noise = true;
    spec.learn.model.sparse_above = Some(40);
    let past = spec.check().unwrap();
    spec.learn.model.sparse_above = None;
    let exact = spec.check().unwrap();
    let data = data(&past, vec![10, 45, 30], 4);
    for (problem, sparse) in [(&past, true), (&exact, false)] {
        for kind in [ModelKind::Fleet, ModelKind::Single] {
            let models = fit_all(problem, &data, kind);
            let is_sparse = matches!(models[0], fwpi::DimModel::Sparse(_));
            // Single fits the target's 10 rows: never past the limit.
            assert_eq!(is_sparse, sparse && kind == ModelKind::Fleet, "{kind}");
        }
    }
}

/// A fit made sparse for its length learns its noise variance even where the spec holds it
/// (VFE's noise takes up what the inducing inputs do not carry), and a fit asked to be sparse
/// keeps the spec's settings.
#[test]
fn a_fit_made_sparse_for_its_length_learns_its_noise() {
    let mut spec = ProblemSpec::builtin(BenchmarkName::MountainCar, Planner::Stable).unwrap();
    assert!(!spec.learn.model.learn_noise);
    let held = spec.learn.model.noise_variance;
    spec.learn.model.sparse_above = Some(40);
    let past = spec.check().unwrap();
    spec.learn.model.approximation = Some(Approximation::LONG_LOGS);
    let asked = spec.check().unwrap();
    let data = data(&past, vec![10, 45, 30], 4);
    let auto = fit_all(&past, &data, ModelKind::Fleet);
    let given = fit_all(&asked, &data, ModelKind::Fleet);
    for (a, g) in auto.iter().zip(&given) {
        assert!(matches!(a, fwpi::DimModel::Sparse(_)));
        assert!(matches!(g, fwpi::DimModel::Sparse(_)));
        assert_ne!(a.noise_variance(), held);
        assert_eq!(g.noise_variance(), held);
    }
}
