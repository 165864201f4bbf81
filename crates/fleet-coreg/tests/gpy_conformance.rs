//! Conformance with GPy on the fleet of three in `tests/data/gpy_fleet_m3.json` (GPy's numbers
//! for one fleet problem, kept in the repository): log likelihood, gradient and predictions at fixed
//! hyperparameters, and the best log likelihood over restarts at a fixed noise of 1.01e-6.

use fleet_coreg::{CoregFitConfig, FleetData, FleetGp, FleetKernel, SolverKind};
use gp_core::{JitterPolicy, ParamSetting};
use rand::SeedableRng;
use serde_json::Value;

fn fixture() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/gpy_fleet_m3.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(floats).collect()
}

fn data_of(input: &Value) -> FleetData {
    let members: Vec<(Vec<Vec<f64>>, Vec<f64>)> = input["members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (rows(&m["x"]), floats(&m["y"])))
        .collect();
    FleetData::from_rows(&members).unwrap()
}

fn matrix(r: &[Vec<f64>]) -> gp_core::faer::Mat<f64> {
    gp_core::matrix_from_rows(r).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn eval_matches_gpy_at_fixed_hyperparameters() {
    let f = fixture();
    let input = &f["eval"]["input"];
    let expected = &f["eval"]["expected"];
    let p = &input["params"];
    let data = data_of(input);
    let kernel = FleetKernel::new(
        3,
        0,
        floats(&p["w_target"]),
        floats(&p["w_source"]),
        &floats(&p["alpha"]),
        floats(&p["lengthscales"]),
    )
    .unwrap();
    let noise = input["noise_variance"].as_f64().unwrap();
    let test_x = matrix(&rows(&input["test_x"]));
    for solver in [SolverKind::Block, SolverKind::Dense] {
        let gp = FleetGp::new(
            data.clone(),
            0,
            kernel.clone(),
            noise,
            solver,
            &JitterPolicy::none(),
        )
        .unwrap();
        assert_eq!(gp.jitter(), 0.0);
        let lml = gp.log_marginal_likelihood();
        let want = expected["log_marginal_likelihood"].as_f64().unwrap();
        assert!(rel(lml, want) < 1e-8, "{solver:?}: lml {lml} vs GPy {want}");
        let g = gp.fleet_gradient().unwrap();
        for (key, got) in [
            ("lengthscales", &g.lengthscales),
            ("w_target", &g.w_target),
            ("w_source", &g.w_source),
            ("alpha", &g.alpha),
        ] {
            let want = floats(&expected["gradient"][key]);
            for (a, b) in got.iter().zip(&want) {
                assert!(
                    rel(*a, *b) < 1e-6,
                    "{solver:?} gradient {key}: {got:?} vs GPy {want:?}"
                );
            }
        }
        let pred = gp.predict(test_x.as_ref()).unwrap();
        for (key, got) in [("mean", &pred.mean), ("variance", &pred.variance)] {
            let want = floats(&expected[key]);
            assert_eq!(got.len(), want.len());
            for (a, b) in got.iter().zip(&want) {
                assert!(rel(*a, *b) < 1e-8, "{solver:?} {key}: {a} vs GPy {b}");
            }
        }
    }
}

#[test]
fn fit_reaches_gpy_best_log_likelihood() {
    let f = fixture();
    let input = &f["fit"]["input"];
    let gpy_best = f["fit"]["gpy_best_log_marginal_likelihood"]
        .as_f64()
        .unwrap();
    let data = data_of(input);
    let config = CoregFitConfig {
        noise_variance: ParamSetting::Fixed(input["noise_variance"].as_f64().unwrap()),
        restarts: 9,
        ..Default::default()
    }
    .check(data.dims())
    .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let gp = FleetGp::fit(data, 0, &config, &mut rng).unwrap();
    let lml = gp.log_marginal_likelihood();
    eprintln!(
        "fit: lml {lml} (GPy best {gpy_best}), ls {:?}, G {:?}, jitter {}",
        gp.lengthscales(),
        gp.g(),
        gp.jitter()
    );
    for s in &gp.optimisation().unwrap().starts {
        eprintln!(
            "  start {}: {:?} after {} iterations / {} evaluations: {}",
            s.start, s.value, s.iterations, s.evaluations, s.termination
        );
    }
    assert!(
        lml >= gpy_best - 0.1,
        "fitted lml {lml} below GPy's best {gpy_best}"
    );
}
