//! The value GP over support states and the expectations GPRL needs from it.

use std::sync::{Arc, OnceLock};

use faer::{Mat, MatRef};
use gp_core::internal::exp;
use gp_core::{GpFitConfig, JitterPolicy, OptimiserConfig, ParamSetting, SquaredExponential};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result, check_finite};
use crate::period::{Period, period_of};
use crate::support::SupportSet;

mod basis;

use basis::Basis;

/// Length scales of a value GP whose hyperparameters are held fixed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum LengthScales {
    /// In state units, one per state dimension.
    Absolute(Vec<f64>),
    /// As fractions of the support box's width, one per state dimension.
    BoxFraction(Vec<f64>),
}

impl LengthScales {
    /// The length scales in state units for a support box.
    pub fn resolve(&self, bounds: &[(f64, f64)]) -> Result<Vec<f64>> {
        let (values, absolute) = match self {
            LengthScales::Absolute(v) => (v, true),
            LengthScales::BoxFraction(v) => (v, false),
        };
        if values.len() != bounds.len() {
            return Err(GprlError::DimensionMismatch {
                what: "fixed value-GP length scales against state dimensions".into(),
                expected: bounds.len(),
                found: values.len(),
            });
        }
        values
            .iter()
            .zip(bounds)
            .map(|(&l, &(lo, hi))| {
                let l = if absolute { l } else { l * (hi - lo) };
                if l.is_finite() && l > 0.0 {
                    Ok(l)
                } else {
                    Err(GprlError::InvalidConfig(format!(
                        "a value-GP length scale must be positive and finite, got {l}"
                    )))
                }
            })
            .collect()
    }
}

/// How the value GP's hyperparameters (c², λ) are chosen at each fit.
///
/// The paper refits (c², λ) by evidence maximisation after every evaluation
/// ([`ValueHyperparameters::Evidence`]). The evidence of a value function is a poor guide to a
/// good planner: sharp fits have large negative lobes in P = W K_inv, γP stops being a
/// contraction, and the closed form returns negative or exploding values (docs/results.md).
/// [`ValueHyperparameters::Fixed`] holds them at given values (length scales in state units or
/// as fractions of the support box), and [`ValueHyperparameters::FrozenAfter`] fits the first
/// few times and then holds the last fit. Held hyperparameters keep C = K_V + σ²_V I, its factor
/// and K_inv for the whole run: a refit to new values is one O(N²) solve.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ValueHyperparameters {
    /// Evidence maximisation at every fit (the paper).
    #[default]
    Evidence,
    /// Held at these values (standardised-value units for c²).
    Fixed {
        /// c².
        signal_variance: f64,
        /// λ.
        lengthscales: LengthScales,
    },
    /// Evidence maximisation at the first `fits` fits (the first is the fit to the immediate
    /// reward), then held at the last of them.
    FrozenAfter {
        /// Evidence fits before the hyperparameters are held (≥ 1).
        fits: usize,
    },
}

/// How the value GP is fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValueGpConfig {
    /// How c² and λ are chosen (the paper: evidence maximisation at every fit).
    #[serde(default)]
    pub hyperparameters: ValueHyperparameters,
    /// Noise variance in standardised units (the paper: 0.1).
    pub noise_variance: f64,
    /// Random restarts after the first start.
    pub restarts: usize,
    /// Start each refit from the previous fit's hyperparameters instead of from c² = 1, λ = 1
    /// as the reference code does (the first fit always starts there). Off by default: the
    /// first fit is to the immediate reward, which does not depend on the dimensions the reward
    /// ignores (cart-pole's velocities, the turbine row's yaws), so ARD sends their length scales
    /// to the upper bound, where the logistic map's gradient vanishes; warm-started refits then
    /// never bring them back, and the policy cannot tell actions apart. Measured on the turbine
    /// row: warm-started value GPs kept yaw length scales of ~7·10⁴, cold ones fitted ~1.
    pub warm_start: bool,
    /// Bounds of the length scales.
    pub lengthscale_bounds: (f64, f64),
    /// Caps each length scale at this multiple of the support box's width in its dimension (None:
    /// only `lengthscale_bounds`). Without a cap ARD can switch a dimension off entirely, as it
    /// does for cart-pole's velocities, which the reward does not mention (see docs/results.md).
    #[serde(default)]
    pub lengthscale_cap: Option<f64>,
    /// L-BFGS settings.
    pub optimiser: OptimiserConfig,
    /// Cholesky jitter policy.
    pub jitter: JitterPolicy,
}

impl ValueGpConfig {
    /// Checks the settings once for value GPs on `support`, before any fit: a noise variance
    /// finite and ≥ 0, a fixed signal variance positive and finite, fixed length scales
    /// positive and finite in state units (resolved here against the support box), at least
    /// one evidence fit before freezing. The per-dimension length-scale bounds of the
    /// evidence fits (`lengthscale_bounds`, capped by `lengthscale_cap`) are computed here too,
    /// once for the whole run.
    pub fn check<'s>(&self, support: &'s SupportSet) -> Result<ValidValueGp<'s>> {
        if !(self.noise_variance.is_finite() && self.noise_variance >= 0.0) {
            return Err(GprlError::InvalidConfig(format!(
                "the value GP's noise variance must be finite and ≥ 0, got {}",
                self.noise_variance
            )));
        }
        if support.periods().iter().any(Option::is_some)
            && !matches!(self.hyperparameters, ValueHyperparameters::Fixed { .. })
        {
            return Err(GprlError::InvalidConfig(
                "a support set with periodic dimensions needs held value-GP hyperparameters \
                 (ValueHyperparameters::Fixed, the stable planner): evidence fits of the \
                 periodic kernel are not implemented"
                    .into(),
            ));
        }
        let fixed = match &self.hyperparameters {
            ValueHyperparameters::Evidence => None,
            ValueHyperparameters::Fixed {
                signal_variance, ..
            } if !(signal_variance.is_finite() && *signal_variance > 0.0) => {
                return Err(GprlError::InvalidConfig(format!(
                    "a fixed value GP's signal variance must be positive and finite, got \
                     {signal_variance}"
                )));
            }
            ValueHyperparameters::Fixed {
                signal_variance,
                lengthscales,
            } => Some((*signal_variance, lengthscales.resolve(support.bounds())?)),
            ValueHyperparameters::FrozenAfter { fits: 0 } => {
                return Err(GprlError::InvalidConfig(
                    "a frozen value GP needs at least one evidence fit".into(),
                ));
            }
            ValueHyperparameters::FrozenAfter { .. } => None,
        };
        let lengthscale_bounds_per_dim = self.lengthscale_cap.map(|cap| {
            let (lo, hi) = self.lengthscale_bounds;
            support
                .bounds()
                .iter()
                .map(|&(a, b)| (lo, hi.min(cap * (b - a)).max(lo * 2.0)))
                .collect()
        });
        Ok(ValidValueGp {
            support,
            config: self.clone(),
            fixed,
            lengthscale_bounds_per_dim,
        })
    }
}

/// Value-GP settings checked for one support set by [`ValueGpConfig::check`]; every fit of a
/// run takes them as valid ([`ValueGp::fit`]).
#[derive(Debug, Clone)]
pub struct ValidValueGp<'s> {
    support: &'s SupportSet,
    config: ValueGpConfig,
    /// (c², λ in state units) of [`ValueHyperparameters::Fixed`].
    fixed: Option<(f64, Vec<f64>)>,
    /// The evidence fits' length-scale bounds per dimension when `lengthscale_cap` is set.
    lengthscale_bounds_per_dim: Option<Vec<(f64, f64)>>,
}

impl<'s> ValidValueGp<'s> {
    /// The support set the settings were checked for.
    pub fn support(&self) -> &'s SupportSet {
        self.support
    }

    /// The settings.
    pub fn config(&self) -> &ValueGpConfig {
        &self.config
    }

    /// Whether the fit after `gp` keeps `gp`'s hyperparameters (and so its factorisation).
    pub fn holds(&self, gp: &ValueGp) -> bool {
        match self.config.hyperparameters {
            ValueHyperparameters::Evidence => false,
            ValueHyperparameters::Fixed { .. } => true,
            ValueHyperparameters::FrozenAfter { fits } => gp.evidence_fits >= fits,
        }
    }
}

impl Default for ValueGpConfig {
    fn default() -> Self {
        Self {
            hyperparameters: ValueHyperparameters::Evidence,
            noise_variance: 0.1,
            restarts: 0,
            warm_start: false,
            lengthscale_bounds: (1e-5, 1e5),
            lengthscale_cap: None,
            optimiser: OptimiserConfig::default(),
            jitter: JitterPolicy::default(),
        }
    }
}

/// The serialisable part of a value GP: enough to evaluate V(s) and rebuild the rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValueFunction {
    /// Support states, one per row.
    pub support: Vec<Vec<f64>>,
    /// Raw support values v.
    pub values: Vec<f64>,
    /// c² of the standardised fit.
    pub signal_variance: f64,
    /// λ of the standardised fit.
    pub lengthscales: Vec<f64>,
    /// Noise variance of the standardised fit.
    pub noise_variance: f64,
    /// Mean of the support values used for standardising.
    pub value_mean: f64,
    /// Standard deviation (population) used for standardising (1 when the values are constant).
    pub value_scale: f64,
    /// β = K_inv v (raw values).
    pub beta: Vec<f64>,
    /// Each state dimension's period (empty: none is periodic; the kernel sums over a periodic
    /// dimension's images, crate::period).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub periods: Vec<Option<Period>>,
}

/// A fitted value GP.
///
/// Value GPs with the same hyperparameters on the same support share their factorisation and
/// K_inv ([`ValueGp::shares_basis`]): policy iteration uses that to keep work that depends on
/// K_inv alone across iterations.
///
/// An SE-ARD GP with signal variance c² and length scales λ is fitted by evidence maximisation to
/// the *standardised* support values (v − mean)/sd with a fixed noise variance (0.1 in those
/// units). With K_V = k_V(S, S) and K_inv = (K_V + 0.1 I)⁻¹ of that fit, the value model used by
/// policy iteration is the zero-mean GP on *raw* values, V(s) = k_V(s, S) K_inv v (docs/derivations.md §6.1):
/// every variance of the standardised fit scaled by var(v), so P = W K_inv is scale-free.
///
/// Expected kernel row under s' ~ N(μ, diag σ²):
/// W_j(μ, σ²) = c² Π_d λ_d / √(Π_d (λ_d² + σ_d²)) · exp(−½ Σ_d (μ_d − s_jd)² / (λ_d² + σ_d²)).
#[derive(Debug, Clone)]
pub struct ValueGp {
    function: ValueFunction,
    support: Arc<Mat<f64>>,
    basis: Basis,
    /// K_inv, formed the first time it is asked for (the held-hyperparameter planner never
    /// needs it but for its final diagnostics); shared by the fits of one basis.
    k_inv: Arc<OnceLock<Mat<f64>>>,
    /// Evidence fits behind the current hyperparameters (the frozen policy counts them).
    evidence_fits: usize,
}

fn standardise(values: &[f64]) -> (f64, f64, Vec<f64>) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let sd = var.sqrt();
    let sd = if sd > 0.0 && sd.is_finite() { sd } else { 1.0 };
    (mean, sd, values.iter().map(|v| (v - mean) / sd).collect())
}

impl ValueGp {
    /// Fits the value GP to raw values at the support states `config` was checked for
    /// (standardised inside) as its hyperparameter policy says. `previous` is the previous fit
    /// of the same run: the first start of the evidence fit when `warm_start` is set, and the
    /// GP whose factorisation held hyperparameters reuse (it must be on the same support).
    pub fn fit<R: Rng + ?Sized>(
        config: &ValidValueGp<'_>,
        values: &[f64],
        previous: Option<&ValueGp>,
        rng: &mut R,
    ) -> Result<Self> {
        let support = config.support;
        if values.len() != support.len() {
            return Err(GprlError::DimensionMismatch {
                what: "support values against support points".into(),
                expected: support.len(),
                found: values.len(),
            });
        }
        check_finite("support values", values)?;
        let (mean, sd, z) = standardise(values);
        if let Some(p) = previous.filter(|p| config.holds(p)) {
            if p.support.nrows() != support.len() {
                return Err(GprlError::DimensionMismatch {
                    what: "support of the previous value GP".into(),
                    expected: support.len(),
                    found: p.support.nrows(),
                });
            }
            return p.with_values(values, (mean, sd));
        }
        let settings = &config.config;
        if let Some((signal_variance, lengthscales)) = &config.fixed {
            return Self::from_hyperparameters(
                support,
                values,
                *signal_variance,
                lengthscales.clone(),
                settings.noise_variance,
                &settings.jitter,
                (mean, sd),
            );
        }
        let x = support.matrix();
        let (c2, ls) = match previous {
            Some(p) if settings.warm_start => (
                p.function.signal_variance,
                Some(p.function.lengthscales.clone()),
            ),
            _ => (1.0, None),
        };
        let fit_config = GpFitConfig {
            signal_variance: ParamSetting::Free { initial: c2 },
            noise_variance: ParamSetting::Fixed(settings.noise_variance),
            lengthscale_bounds: settings.lengthscale_bounds,
            lengthscale_bounds_per_dim: config.lengthscale_bounds_per_dim.clone(),
            initial_lengthscales: ls,
            restarts: settings.restarts,
            optimiser: settings.optimiser.clone(),
            jitter: settings.jitter,
        };
        let fitted =
            gp_core::fit_hyperparameters(x.as_ref(), &z, &fit_config.check(x.ncols())?, rng)?;
        let mut gp = Self::from_hyperparameters(
            support,
            values,
            fitted.gp.kernel().variance(),
            fitted.gp.kernel().lengthscales().to_vec(),
            settings.noise_variance,
            &settings.jitter,
            (mean, sd),
        )?;
        gp.evidence_fits = previous.map_or(0, |p| p.evidence_fits) + 1;
        Ok(gp)
    }

    /// The same value GP (support, hyperparameters, factorisation) on other support values:
    /// one O(N²) solve.
    fn with_values(&self, values: &[f64], standardisation: (f64, f64)) -> Result<Self> {
        let basis = self.basis.with_targets(values)?;
        Ok(Self {
            function: ValueFunction {
                values: values.to_vec(),
                value_mean: standardisation.0,
                value_scale: standardisation.1,
                beta: basis.alpha().to_vec(),
                ..self.function.clone()
            },
            support: self.support.clone(),
            basis,
            k_inv: self.k_inv.clone(),
            evidence_fits: self.evidence_fits,
        })
    }

    /// Whether `other` has the same factorisation (and so the same K_inv): true for the fits
    /// of one run under held hyperparameters.
    pub fn shares_basis(&self, other: &ValueGp) -> bool {
        Arc::ptr_eq(&self.k_inv, &other.k_inv)
    }

    /// A value GP at given (standardised-fit) hyperparameters.
    pub fn from_hyperparameters(
        support: &SupportSet,
        values: &[f64],
        signal_variance: f64,
        lengthscales: Vec<f64>,
        noise_variance: f64,
        jitter: &JitterPolicy,
        standardisation: (f64, f64),
    ) -> Result<Self> {
        let x = support.matrix();
        let kernel = SquaredExponential::new(signal_variance, lengthscales.clone())?;
        let periods = support.periods().to_vec();
        let basis = Basis::fit(x.clone(), values, kernel, &periods, noise_variance, jitter)?;
        let beta = basis.alpha().to_vec();
        Ok(Self {
            function: ValueFunction {
                support: support.points().to_vec(),
                values: values.to_vec(),
                signal_variance,
                lengthscales,
                noise_variance,
                value_mean: standardisation.0,
                value_scale: standardisation.1,
                beta,
                periods,
            },
            support: Arc::new(x),
            basis,
            k_inv: Arc::new(OnceLock::new()),
            evidence_fits: 0,
        })
    }

    /// Rebuilds the full value GP from its serialisable part.
    pub fn from_function(function: &ValueFunction, jitter: &JitterPolicy) -> Result<Self> {
        let support = SupportSet::from_points(function.support.clone())?;
        let support = if function.periods.is_empty() {
            support
        } else {
            support.with_periods(function.periods.clone())?
        };
        Self::from_hyperparameters(
            &support,
            &function.values,
            function.signal_variance,
            function.lengthscales.clone(),
            function.noise_variance,
            jitter,
            (function.value_mean, function.value_scale),
        )
    }

    /// The serialisable part.
    pub fn function(&self) -> &ValueFunction {
        &self.function
    }

    /// c².
    pub fn signal_variance(&self) -> f64 {
        self.function.signal_variance
    }

    /// λ.
    pub fn lengthscales(&self) -> &[f64] {
        &self.function.lengthscales
    }

    /// K_inv = (K_V + σ²_V I)⁻¹ of the standardised fit (formed from the Cholesky factor on
    /// first use, then shared by every fit of the same basis).
    pub fn k_inv(&self) -> Result<MatRef<'_, f64>> {
        if self.k_inv.get().is_none() {
            let inverse = self.basis.factor().inverse()?;
            // Another thread may have set it meanwhile: both computed the same matrix.
            let _ = self.k_inv.set(inverse);
        }
        Ok(self
            .k_inv
            .get()
            .expect("set just above when it was empty")
            .as_ref())
    }

    /// C = K_V + (σ²_V + jitter) I of the standardised fit: the matrix K_inv inverts, with the
    /// jitter its factorisation needed.
    pub fn covariance(&self) -> Result<Mat<f64>> {
        let mut c = self.basis.gram(Mat::as_ref(&self.support))?;
        let diagonal = self.function.noise_variance + self.basis.jitter();
        for i in 0..c.nrows() {
            c[(i, i)] += diagonal;
        }
        Ok(c)
    }

    /// β = K_inv v for the raw support values.
    pub fn beta(&self) -> &[f64] {
        &self.function.beta
    }

    /// The support states as a matrix.
    pub fn support(&self) -> MatRef<'_, f64> {
        Mat::as_ref(&self.support)
    }

    /// The jitter the factorisation needed.
    pub fn jitter(&self) -> f64 {
        self.basis.jitter()
    }

    /// V(s) = k_V(s, S) β and its predictive variance in raw units, var(v)·(c² − k K_inv kᵀ).
    pub fn predict(&self, states: MatRef<'_, f64>) -> Result<gp_core::Prediction> {
        let mut p = self.basis.predict(states)?;
        let scale2 = self.function.value_scale * self.function.value_scale;
        for v in &mut p.variance {
            *v *= scale2;
        }
        Ok(p)
    }

    /// The mean of [`ValueGp::predict`]'s variance over the n × n grid of the first two
    /// dimensions of `bounds` that `fwpi::value_grid` lays out (the other dimensions at their
    /// centre; n = 1 is the box's centre), without predicting at the n² points.
    ///
    /// The SE kernel factorises over dimensions, so at grid point (a, b) the kernel vector is
    /// `k_j = c² e1[a, j] e2[b, j] e3[j]`, and the mean of c² − kᵀ K_inv k over the grid is
    ///
    /// ```text
    /// c² − (c⁴ / n²) Σ_{j,l} K_inv[j,l] e3_j e3_l A[j,l] B[j,l],   A = E1ᵀE1, B = E2ᵀE2
    /// ```
    ///
    /// (scaled by var(v) as the prediction is): O(n N² + N³) for N support states instead of
    /// the O(n² N²) of predicting at every grid point. It equals the mean of the predicted
    /// variances up to rounding (and to their clamping at 0, which only round-off triggers).
    pub fn mean_variance_on_grid(&self, bounds: &[(f64, f64)], n: usize) -> Result<f64> {
        let dims = self.function.lengthscales.len();
        if bounds.len() != dims {
            return Err(GprlError::DimensionMismatch {
                what: "grid box against the value function's state dimension".into(),
                expected: dims,
                found: bounds.len(),
            });
        }
        if n == 0 {
            return Ok(f64::NAN);
        }
        let support = Mat::as_ref(&self.support);
        let points = support.nrows();
        let lengthscales = &self.function.lengthscales;
        let coordinate = |d: usize, k: usize| {
            let (lo, hi) = bounds[d];
            if n == 1 {
                0.5 * (lo + hi)
            } else {
                lo + (hi - lo) * k as f64 / (n - 1) as f64
            }
        };
        // E_d[k, j] = exp(−(g_k − s_jd)² / (2λ_d²)) for the two grid dimensions (a single grid
        // dimension when the state has one), and the other dimensions' product at the centre.
        let periods = &self.function.periods;
        let kernel_factor = |d: usize, x: f64, s: f64| {
            let precision = 1.0 / (lengthscales[d] * lengthscales[d]);
            match period_of(periods, d) {
                Some(p) => p.factor(x - s, precision),
                None => {
                    let r = (x - s) / lengthscales[d];
                    (-0.5 * r * r).exp()
                }
            }
        };
        // A grid support repeats each coordinate: the Gram matrix E_dᵀE_d is formed over the
        // distinct coordinates of dimension d (6 instead of 900 columns on cart-pole's grid) and
        // read through each support point's index into them.
        let gram = |d: usize| {
            let (distinct, index) = distinct_coordinates(support.col(d));
            let e = Mat::from_fn(n, distinct.len(), |k, u| {
                kernel_factor(d, coordinate(d, k), distinct[u])
            });
            let mut g = Mat::<f64>::zeros(distinct.len(), distinct.len());
            faer::linalg::matmul::matmul(
                g.as_mut(),
                faer::Accum::Replace,
                e.transpose(),
                e.as_ref(),
                1.0,
                faer::Par::Seq,
            );
            (g, index)
        };
        let (a, a_index) = gram(0);
        let b = (dims > 1).then(|| gram(1));
        let rest: Vec<f64> = (0..points)
            .map(|j| {
                (2..dims)
                    .map(|d| {
                        let (lo, hi) = bounds[d];
                        kernel_factor(d, 0.5 * (lo + hi), support[(j, d)])
                    })
                    .product()
            })
            .collect();
        let k_inv = self.k_inv()?;
        let mut total = 0.0;
        for l in 0..points {
            let mut column = 0.0;
            for j in 0..points {
                let a_jl = a[(a_index[j], a_index[l])];
                let ab = match &b {
                    Some((b, b_index)) => a_jl * b[(b_index[j], b_index[l])],
                    None => a_jl * n as f64,
                };
                column += k_inv[(j, l)] * rest[j] * ab;
            }
            total += column * rest[l];
        }
        let c2 = self.function.signal_variance;
        // k(x, x): c², times the images' share on each periodic dimension.
        let prior = (0..dims)
            .filter(|&d| period_of(periods, d).is_some())
            .fold(c2, |k, d| k * kernel_factor(d, 0.0, 0.0));
        let scale2 = self.function.value_scale * self.function.value_scale;
        Ok(scale2 * (prior - c2 * c2 * total / (n * n) as f64))
    }

    /// Writes W_j(μ, σ²) for every support point j into `out` (length N).
    pub fn expected_kernel_row(&self, mean: &[f64], variance: &[f64], out: &mut [f64]) {
        expected_kernel_row(
            Mat::as_ref(&self.support),
            self.function.signal_variance,
            &self.function.lengthscales,
            &self.function.periods,
            mean,
            variance,
            out,
        );
    }
}

/// The distinct values of `column` (in order of first appearance) and each entry's index into
/// them; values are distinct when their bits differ.
fn distinct_coordinates(column: faer::ColRef<'_, f64>) -> (Vec<f64>, Vec<usize>) {
    let mut seen = std::collections::HashMap::new();
    let mut distinct = Vec::new();
    let index = (0..column.nrows())
        .map(|j| {
            let x = column[j];
            *seen.entry(x.to_bits()).or_insert_with(|| {
                distinct.push(x);
                distinct.len() - 1
            })
        })
        .collect();
    (distinct, index)
}

/// W_j(μ, σ²) = c² Π_d λ_d / √(Π_d (λ_d² + σ_d²)) · exp(−½ Σ_d (μ_d − s_jd)² / (λ_d² + σ_d²)),
/// a periodic dimension's Gaussian factor summed over its images (`periods`, one per state
/// dimension; empty: none is periodic).
pub fn expected_kernel_row(
    support: MatRef<'_, f64>,
    signal_variance: f64,
    lengthscales: &[f64],
    periods: &[Option<Period>],
    mean: &[f64],
    variance: &[f64],
    out: &mut [f64],
) {
    let mut prefactor = signal_variance;
    for (d, &l) in lengthscales.iter().enumerate() {
        let l2 = l * l;
        prefactor *= (l2 / (l2 + variance[d])).sqrt();
    }
    out.fill(0.0);
    gp_core::internal::dispatch(
        #[inline(always)]
        || {
            for (d, &l) in lengthscales.iter().enumerate() {
                if period_of(periods, d).is_some() {
                    continue;
                }
                let inv = 1.0 / (l * l + variance[d]);
                let mu = mean[d];
                let col = support.col(d);
                let col = col
                    .try_as_col_major()
                    .expect("support matrices are column-major")
                    .as_slice();
                for (o, &s) in out.iter_mut().zip(col) {
                    let r = mu - s;
                    *o += r * r * inv;
                }
            }
            for o in out.iter_mut() {
                *o = prefactor * exp(-0.5 * *o);
            }
        },
    );
    for (d, &l) in lengthscales.iter().enumerate() {
        let Some(p) = period_of(periods, d) else {
            continue;
        };
        let precision = 1.0 / (l * l + variance[d]);
        for (j, o) in out.iter_mut().enumerate() {
            *o *= p.factor(mean[d] - support[(j, d)], precision);
        }
    }
}
