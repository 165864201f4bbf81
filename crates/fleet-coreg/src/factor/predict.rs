//! The target's predictive distribution: mean k*ᵀ α and latent variance G_tt − k*ᵀ C⁻¹ k*.

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, MatRef, Par};
use gp_core::Prediction;
use gp_core::internal::{dot, ensure_finite_matrix};

use super::{CoregFactor, Inner};
use crate::error::{FleetError, Result};

impl CoregFactor {
    /// Latent predictive mean and variance of the target member at the rows of `x_star`.
    pub fn predict(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        if x_star.ncols() != self.data.dims() {
            return Err(FleetError::DimensionMismatch {
                what: "test input dimensions".into(),
                expected: self.data.dims(),
                found: x_star.ncols(),
            });
        }
        ensure_finite_matrix("test inputs", x_star)?;
        let t = self.target;
        let ms = x_star.nrows();
        let g_tt = self.g.get(t, t);
        let mut mean = vec![0.0; ms];
        let mut variance = vec![g_tt; ms];
        match &self.inner {
            Inner::Dense {
                offsets,
                stacked_x,
                factor,
                ..
            } => {
                let mut ks = self.kernel.cross_unchecked(stacked_x.as_ref(), x_star)?;
                for a in 0..self.data.members() {
                    let gta = self.g.get(t, a);
                    for j in 0..ms {
                        for v in &mut ks.col_as_slice_mut(j)[offsets[a]..offsets[a + 1]] {
                            *v *= gta;
                        }
                    }
                }
                let alpha = self.alpha.concat();
                for j in 0..ms {
                    mean[j] = dot(ks.col_as_slice(j), &alpha);
                }
                factor.solve_lower_in_place(ks.as_mut());
                for j in 0..ms {
                    let c = ks.col_as_slice(j);
                    variance[j] -= dot(c, c);
                }
            }
            Inner::Block(p) => {
                // k*ᵀ C⁻¹ k* = Σ_s ‖L_s⁻¹ k_s‖² + ‖L_S⁻¹ (k_t − Σ_s V_sᵀ L_s⁻¹ k_s)‖².
                let xt = self.data.x(t);
                let mut u = self.kernel.cross_unchecked(xt, x_star)?;
                for j in 0..ms {
                    for v in u.col_as_slice_mut(j) {
                        *v *= g_tt;
                    }
                    mean[j] = dot(u.col_as_slice(j), &self.alpha[t]);
                }
                let mut ks = Mat::zeros(0, 0);
                for sb in &p.sources {
                    let s = sb.member;
                    let gts = self.g.get(t, s);
                    self.kernel.cross_into(self.data.x(s), x_star, &mut ks);
                    for j in 0..ms {
                        for v in ks.col_as_slice_mut(j) {
                            *v *= gts;
                        }
                        mean[j] += dot(ks.col_as_slice(j), &self.alpha[s]);
                    }
                    solve_lower_triangular_in_place(sb.l.as_ref(), ks.as_mut(), Par::Seq);
                    for j in 0..ms {
                        let c = ks.col_as_slice(j);
                        variance[j] -= dot(c, c);
                    }
                    matmul(
                        u.as_mut(),
                        Accum::Add,
                        sb.v.transpose(),
                        ks.as_ref(),
                        -1.0,
                        Par::Seq,
                    );
                }
                solve_lower_triangular_in_place(p.schur.as_ref(), u.as_mut(), Par::Seq);
                for j in 0..ms {
                    let c = u.col_as_slice(j);
                    variance[j] -= dot(c, c);
                }
            }
        }
        for v in &mut variance {
            // The exact value is ≥ 0; round-off can push it a hair below.
            *v = v.max(0.0);
        }
        Ok(Prediction { mean, variance })
    }
}
