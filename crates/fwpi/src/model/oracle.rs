//! The oracle target type: an environment's true dynamics as a transition model.

use std::sync::Arc;

use envs::Env;
use faer::{Mat, MatRef};

/// An environment's true dynamics as a zero-variance transition model (the oracle target type).
#[derive(Debug, Clone)]
pub struct TrueDynamics(pub Arc<dyn Env>);

impl gprl::TransitionModel for TrueDynamics {
    fn state_dim(&self) -> usize {
        self.0.state_dim()
    }

    fn action_dim(&self) -> usize {
        self.0.action_dim()
    }

    fn predict(
        &self,
        states: MatRef<'_, f64>,
        actions: MatRef<'_, f64>,
    ) -> gprl::Result<gprl::GaussianStates> {
        let (n, d) = (states.nrows(), states.ncols());
        let mut mean = Mat::<f64>::zeros(n, d);
        for i in 0..n {
            let s: Vec<f64> = (0..d).map(|j| states[(i, j)]).collect();
            let a: Vec<f64> = (0..actions.ncols()).map(|j| actions[(i, j)]).collect();
            let next = self
                .0
                .step(&s, &a)
                .map_err(|e| gprl::GprlError::Model(Box::new(e)))?;
            for j in 0..d {
                mean[(i, j)] = next[j];
            }
        }
        Ok(gprl::GaussianStates {
            mean,
            variance: Mat::zeros(n, d),
        })
    }
}
