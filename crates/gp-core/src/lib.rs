//! # gp-core: exact Gaussian-process regression for fwpi
//!
//! The foundation of fwpi: a squared-exponential ARD kernel, exact GP regression through a
//! Cholesky factorisation (faer), the log marginal likelihood with its analytic gradient, and
//! robust hyperparameter fitting by evidence maximisation (argmin's L-BFGS with a More–Thuente
//! line search, seeded multi-start, a Cholesky jitter policy). The optimiser is generic
//! ([`Objective`], [`ParameterSpace`], [`maximise`]) so that the fleet kernel of `fleet-coreg`
//! fits its own parameters with the same machinery.
//!
//! ## The maths in brief
//!
//! ```text
//! k(x, x')     = s² exp(−½ Σ_d (x_d − x'_d)² / l_d²)
//! C            = K(X, X) + σ² I = L Lᵀ,      α = C⁻¹ y
//! mean(x*)     = k(x*, X) α
//! var(x*)      = s² − k(x*, X) C⁻¹ k(X, x*)        (latent; + σ² for a noisy y*)
//! log p(y)     = −½ yᵀα − Σ_i log L_ii − (N/2) log 2π
//! ∂log p/∂θ    = ½ tr((ααᵀ − C⁻¹) ∂C/∂θ)
//! ```
//!
//! When C is numerically singular (tiny noise on deterministic data), the [`JitterPolicy`] adds
//! ε·mean(diag C) to the diagonal, ε = 1e-10, 1e-9, … up to a bound, and reports what it used;
//! beyond the bound you get [`GpError::CholeskyFailed`], never a panic or a silent NaN.
//!
//! ## Example
//!
//! ```
//! use gp_core::{GpFitConfig, ParamSetting, fit_hyperparameters, matrix_from_rows};
//! use rand::SeedableRng;
//! use rand_chacha::ChaCha8Rng;
//!
//! // Noise-free samples of sin(x) on [0, 5].
//! let xs: Vec<Vec<f64>> = (0..15).map(|i| vec![i as f64 / 3.0]).collect();
//! let ys: Vec<f64> = xs.iter().map(|x| x[0].sin()).collect();
//! let x = matrix_from_rows(&xs)?;
//!
//! // A configuration is checked once for the input dimension, then used for any number of fits.
//! let config = GpFitConfig { noise_variance: ParamSetting::Fixed(1e-8), ..Default::default() };
//! let config = config.check(x.ncols())?;
//! let mut rng = ChaCha8Rng::seed_from_u64(0);
//! let fitted = fit_hyperparameters(x.as_ref(), &ys, &config, &mut rng)?;
//!
//! let test = matrix_from_rows(&[vec![2.5]])?;
//! let p = fitted.gp.predict(test.as_ref())?;
//! assert!((p.mean[0] - 2.5f64.sin()).abs() < 1e-3);
//! assert!(p.variance[0] >= 0.0);
//! # Ok::<(), gp_core::GpError>(())
//! ```
//!
//! ## Sparse GPs for long logs
//!
//! An exact GP is cubic in N. [`SparseGp`] replaces it by m inducing inputs Z: the collapsed
//! variational bound of Titsias (2009) ([`SparseMethod::Vfe`]) or FITC ([`SparseMethod::Fitc`]),
//! O(N m²) time, no N × N matrix, with analytic gradients in s², l, σ² and Z
//! ([`sparse_bound_and_gradient`]); [`select_inducing`] picks Z by seeded k-means++ and
//! [`fit_sparse`] fits everything as [`fit_hyperparameters`] does. The fitted model keeps only
//! its [`SparsePosterior`] (Z and O(m²) numbers), O(m²) per prediction.
//!
//! ```
//! use gp_core::{SparseFitConfig, fit_sparse, matrix_from_rows};
//! use rand::SeedableRng;
//!
//! let xs: Vec<Vec<f64>> = (0..2000).map(|i| vec![i as f64 / 200.0]).collect();
//! let ys: Vec<f64> = xs.iter().map(|x| x[0].sin()).collect();
//! let x = matrix_from_rows(&xs)?;
//! let config = SparseFitConfig { inducing: 30, ..Default::default() }.check(1)?;
//! let fitted = fit_sparse(x.as_ref(), &ys, &config, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0))?;
//! let p = fitted.gp.predict(matrix_from_rows(&[vec![7.3]])?.as_ref())?;
//! assert!((p.mean[0] - 7.3f64.sin()).abs() < 1e-2);
//! assert_eq!(fitted.gp.inducing().nrows(), 30);
//! # Ok::<(), gp_core::GpError>(())
//! ```
//!
//! ## Conventions
//! - Configurations are validated once into a checked type ([`GpFitConfig::check`] →
//!   [`ValidGpFit`]), which the fitting functions take.
//! - Inputs are `faer` matrices with one sample per row and one input dimension per column.
//! - Every random draw comes from a generator the caller passes in (`rand_chacha` in fwpi).
//! - faer is built without its rayon feature: results never depend on the thread count. The
//!   sparse bound's passes over the data run their chunks in parallel (rayon) and add the
//!   chunks' shares in chunk order, so they do not depend on it either.
//! - Memory: an exact GP holds one N × N matrix (its Cholesky factor, 800 MB at N = 10,000); the
//!   gradient adds an N × 256 block. A matrix that cannot be allocated is refused with
//!   [`GpError::Allocation`], naming its shape and size, never an abort.
//! - The hot loops run with AVX2 + FMA (or AVX-512) where the CPU has them, with the same bits
//!   as the baseline code; [`set_simd_enabled`] switches that off for comparisons.
//! - Cargo feature `nalgebra`: `mat_ref_from_nalgebra`, `mat_from_nalgebra` and
//!   `vec_from_nalgebra` take inputs from nalgebra matrices and vectors.

#![warn(missing_docs)]

mod alloc;
mod bytes;
mod cholesky;
mod error;
mod fastmath;
mod fit;
#[cfg(feature = "nalgebra")]
mod from_nalgebra;
mod kernel;
mod optimise;
mod progress;
mod reduce;
mod regression;
mod simd;
mod sparse;
mod transform;

pub use cholesky::{CholeskyFactor, JitterPolicy};
pub use error::{ExternalError, GpError, Result};
pub use fit::{FittedGp, GpFitConfig, ParamSetting, ValidGpFit, fit_hyperparameters};
#[cfg(feature = "nalgebra")]
pub use from_nalgebra::{mat_from_nalgebra, mat_ref_from_nalgebra, vec_from_nalgebra};
pub use kernel::{SquaredExponential, matrix_from_rows};
pub use optimise::{
    Objective, OptimisationResult, OptimiserConfig, Stall, StartOutcome, log_uniform, maximise,
    standard_normal,
};
pub use progress::{FitProgress, FitStep};
pub use regression::{ExactGp, LmlGradient, Prediction, log_marginal_likelihood_and_gradient};
pub use simd::set_enabled as set_simd_enabled;
pub use sparse::{
    FittedSparseGp, SparseFitConfig, SparseGp, SparseGradient, SparseMethod, SparsePosterior,
    ValidSparseFit, fit_sparse, select_inducing, sparse_bound_and_gradient,
};
pub use transform::{ParameterSpace, Transform};

/// Re-export of faer, whose matrices are the inputs of every function here.
pub use faer;

/// What the crates of the fwpi workspace share below the API: **not part of the public API**,
/// hidden from the documentation, and free to change in any release.
///
/// The kernel loops of `fleet-coreg` and `gprl` run with the same vectorised exponential, lane-split
/// sums and instruction-set dispatch as gp-core's, so that all of them give the same bits on every
/// CPU; they allocate their large matrices through the same fallible allocator and validate
/// inputs with the same checks.
#[doc(hidden)]
pub mod internal {
    pub use crate::alloc::try_zeros;
    pub use crate::cholesky::pivots_are_sound;
    pub use crate::error::{ensure_finite, ensure_finite_matrix};
    pub use crate::fastmath::exp;
    pub use crate::fit::{clamp_inside, column_scales, lengthscale_transforms};
    pub use crate::kernel::packed_column;
    pub use crate::reduce::{q_times_k, weighted_sq_dev};
    pub use crate::regression::{LN_2PI, dot};
    pub use crate::simd::{dispatch, dispatch_wide};
    pub use crate::sparse::{
        CoregSparseBound, CoregSparseGradient, SparseMember, SparseProblem, coreg_sparse_bound,
    };
}
