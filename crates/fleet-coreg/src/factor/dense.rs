//! The dense solver: one Cholesky factorisation of the whole ΣN_m × ΣN_m covariance,
//! C[(a,i), (b,j)] = G\[a,b\] k_SE(x_ai, x_bj) + σ² δ, for any G.

use std::sync::Arc;

use faer::Mat;
use gp_core::{CholeskyFactor, JitterPolicy, SquaredExponential};

use super::{CoregFactor, CoregMatrix, Inner, quadratic_form};
use crate::data::FleetData;
use crate::error::Result;

impl CoregFactor {
    pub(super) fn dense(
        data: Arc<FleetData>,
        target: usize,
        g: Mat<f64>,
        kernel: SquaredExponential,
        noise: f64,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        let m = data.members();
        let mut offsets = vec![0; m + 1];
        for a in 0..m {
            offsets[a + 1] = offsets[a] + data.n_samples(a);
        }
        let (stacked_x, y) = data.pooled();
        let n = y.len();
        let member_of: Vec<usize> = (0..m)
            .flat_map(|a| std::iter::repeat_n(a, data.n_samples(a)))
            .collect();
        // Both N × N matrices (K, and C factorised in place) are allocated fallibly: a fleet
        // too large for memory gets gp-core's allocation error, not an abort.
        let k = kernel.gram_unchecked(stacked_x.as_ref())?;
        let factor = CholeskyFactor::factor_with(n, jitter, |mut c| {
            for j in 0..n {
                for i in j..n {
                    c[(i, j)] = g[(member_of[i], member_of[j])] * k[(i, j)]
                        + if i == j { noise } else { 0.0 };
                }
            }
        })?;
        let alpha_all = factor.solve_vec(&y);
        let alpha: Vec<Vec<f64>> = (0..m)
            .map(|a| alpha_all[offsets[a]..offsets[a + 1]].to_vec())
            .collect();
        Ok(Self {
            log_det: factor.log_det(),
            jitter: factor.jitter(),
            quad: quadratic_form(&data, &alpha),
            data,
            target,
            g: CoregMatrix::Dense(g),
            kernel,
            noise,
            alpha,
            inner: Inner::Dense {
                offsets,
                stacked_x,
                k,
                factor,
            },
        })
    }
}
