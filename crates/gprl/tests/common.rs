//! Helpers shared by the integration tests.

use gp_core::Prediction;
use gp_core::faer::MatRef;
use gprl::{IndependentDims, OutputKind, ScalarModel};

/// A known linear-Gaussian output: mean = Σ_k c_k x_k, constant variance.
pub struct Linear {
    pub coefficients: Vec<f64>,
    pub variance: f64,
}

impl ScalarModel for Linear {
    fn predict_scalar(&self, x: MatRef<'_, f64>) -> gprl::Result<Prediction> {
        Ok(Prediction {
            mean: (0..x.nrows())
                .map(|i| {
                    self.coefficients
                        .iter()
                        .enumerate()
                        .map(|(k, c)| c * x[(i, k)])
                        .sum()
                })
                .collect(),
            variance: vec![self.variance; x.nrows()],
        })
    }
}

/// s' = s + step·a, exactly (zero variance) unless `variance` > 0.
pub fn integrator(step: f64, variance: f64) -> IndependentDims {
    IndependentDims::new(
        vec![Box::new(Linear {
            coefficients: vec![0.0, step],
            variance,
        })],
        vec![OutputKind::Delta],
        vec![0],
        1,
    )
    .unwrap()
}
