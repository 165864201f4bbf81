//! The value GP's basis: the conditioned GP on the support states, with the SE kernel (gp-core's
//! exact GP, the paper's) or the SE kernel summed over the images of periodic dimensions.

use std::sync::Arc;

use faer::{Mat, MatRef};
use gp_core::internal::dot;
use gp_core::{CholeskyFactor, ExactGp, JitterPolicy, Prediction, SquaredExponential};

use crate::error::Result;
use crate::period::{Period, period_of};

/// A GP conditioned on the support values.
#[derive(Debug, Clone)]
pub(crate) enum Basis {
    /// The SE kernel.
    Plain(ExactGp),
    /// The SE kernel summed over the images of the periodic dimensions.
    Periodic(PeriodicGp),
}

/// An exact GP whose SE kernel is summed over the images of its periodic dimensions
/// (crate::period): c² Π_d f_d(x_d − x'_d) with f_d = exp(−½ δ²/λ_d²) on a plain dimension and
/// [`Period::factor`] on a periodic one.
#[derive(Debug, Clone)]
pub(crate) struct PeriodicGp {
    x: Arc<Mat<f64>>,
    signal_variance: f64,
    lengthscales: Vec<f64>,
    periods: Vec<Option<Period>>,
    factor: Arc<CholeskyFactor>,
    alpha: Vec<f64>,
}

/// The kernel of [`PeriodicGp`] between two states.
pub(crate) fn periodic_kernel(
    a: &[f64],
    b: &[f64],
    signal_variance: f64,
    lengthscales: &[f64],
    periods: &[Option<Period>],
) -> f64 {
    let mut k = signal_variance;
    for (d, &l) in lengthscales.iter().enumerate() {
        let r = a[d] - b[d];
        let precision = 1.0 / (l * l);
        k *= match period_of(periods, d) {
            Some(p) => p.factor(r, precision),
            None => (-0.5 * r * r * precision).exp(),
        };
    }
    k
}

impl PeriodicGp {
    fn kernel(&self, a: &[f64], b: &[f64]) -> f64 {
        periodic_kernel(
            a,
            b,
            self.signal_variance,
            &self.lengthscales,
            &self.periods,
        )
    }

    fn row(x: MatRef<'_, f64>, i: usize) -> Vec<f64> {
        (0..x.ncols()).map(|d| x[(i, d)]).collect()
    }
}

/// Writes the lower triangle of K(X, X) + `noise` I for the periodic kernel into `c`.
fn periodic_gram_into(
    x: MatRef<'_, f64>,
    kernel: &SquaredExponential,
    periods: &[Option<Period>],
    mut c: faer::MatMut<'_, f64>,
    noise: f64,
) {
    let n = x.nrows();
    let rows: Vec<Vec<f64>> = (0..n).map(|i| PeriodicGp::row(x, i)).collect();
    for j in 0..n {
        for i in j..n {
            c[(i, j)] = periodic_kernel(
                &rows[i],
                &rows[j],
                kernel.variance(),
                kernel.lengthscales(),
                periods,
            );
        }
        c[(j, j)] += noise;
    }
}

impl Basis {
    /// Conditions the GP on `values` at the support states `x`.
    pub(crate) fn fit(
        x: Mat<f64>,
        values: &[f64],
        kernel: SquaredExponential,
        periods: &[Option<Period>],
        noise_variance: f64,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        if periods.iter().all(Option::is_none) {
            return Ok(Basis::Plain(ExactGp::fit(
                x.as_ref(),
                values,
                kernel,
                noise_variance,
                jitter,
            )?));
        }
        let n = x.nrows();
        let factor = CholeskyFactor::factor_with(n, jitter, |c| {
            periodic_gram_into(x.as_ref(), &kernel, periods, c, noise_variance)
        })?;
        let alpha = factor.solve_vec(values);
        Ok(Basis::Periodic(PeriodicGp {
            x: Arc::new(x),
            signal_variance: kernel.variance(),
            lengthscales: kernel.lengthscales().to_vec(),
            periods: periods.to_vec(),
            factor: Arc::new(factor),
            alpha,
        }))
    }

    /// The same GP conditioned on other values (two triangular solves).
    pub(crate) fn with_targets(&self, values: &[f64]) -> Result<Self> {
        Ok(match self {
            Basis::Plain(gp) => Basis::Plain(gp.with_targets(values)?),
            Basis::Periodic(gp) => Basis::Periodic(PeriodicGp {
                alpha: gp.factor.solve_vec(values),
                ..gp.clone()
            }),
        })
    }

    /// β = C⁻¹ v.
    pub(crate) fn alpha(&self) -> &[f64] {
        match self {
            Basis::Plain(gp) => gp.alpha(),
            Basis::Periodic(gp) => &gp.alpha,
        }
    }

    /// The Cholesky factor of C.
    pub(crate) fn factor(&self) -> &CholeskyFactor {
        match self {
            Basis::Plain(gp) => gp.factor(),
            Basis::Periodic(gp) => &gp.factor,
        }
    }

    /// The jitter the factorisation needed.
    pub(crate) fn jitter(&self) -> f64 {
        self.factor().jitter()
    }

    /// The kernel matrix K(S, S) (without noise or jitter).
    pub(crate) fn gram(&self, support: MatRef<'_, f64>) -> Result<Mat<f64>> {
        match self {
            Basis::Plain(gp) => Ok(gp.kernel().gram(support)?),
            Basis::Periodic(gp) => {
                let n = gp.x.nrows();
                let mut c = Mat::<f64>::zeros(n, n);
                let kernel = SquaredExponential::new(gp.signal_variance, gp.lengthscales.clone())?;
                periodic_gram_into(support, &kernel, &gp.periods, c.as_mut(), 0.0);
                for j in 0..n {
                    for i in 0..j {
                        c[(i, j)] = c[(j, i)];
                    }
                }
                Ok(c)
            }
        }
    }

    /// Latent predictive mean and variance at the rows of `states`.
    pub(crate) fn predict(&self, states: MatRef<'_, f64>) -> Result<Prediction> {
        match self {
            Basis::Plain(gp) => Ok(gp.predict(states)?),
            Basis::Periodic(gp) => {
                let n = gp.x.nrows();
                let m = states.nrows();
                let support: Vec<Vec<f64>> = (0..n)
                    .map(|i| PeriodicGp::row(Mat::as_ref(&gp.x), i))
                    .collect();
                let mut k_star = Mat::<f64>::zeros(n, m);
                let mut prior = Vec::with_capacity(m);
                for j in 0..m {
                    let s = PeriodicGp::row(states, j);
                    for (i, x) in support.iter().enumerate() {
                        k_star[(i, j)] = gp.kernel(x, &s);
                    }
                    prior.push(gp.kernel(&s, &s));
                }
                let mean = (0..m)
                    .map(|j| dot(k_star.col_as_slice(j), &gp.alpha))
                    .collect();
                gp.factor.solve_lower_in_place(k_star.as_mut());
                let variance = (0..m)
                    .map(|j| {
                        let c = k_star.col_as_slice(j);
                        (prior[j] - dot(c, c)).max(0.0)
                    })
                    .collect();
                Ok(Prediction { mean, variance })
            }
        }
    }
}
