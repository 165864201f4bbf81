//! # fleet-coreg: the fleet kernel of fleet-wide policy iteration
//!
//! A multi-output GP library for fleets of near-identical machines. Member m's output at input x
//! is modelled jointly with every other member's through
//!
//! ```text
//! k([x, m], [x', m']) = k_SE(x, x') · G[m, m']
//! G = Σ_{s≠t} w_s w_sᵀ + diag(α²),   w_s non-zero only at the target t and the source s
//! ```
//!
//! so the target borrows from each source exactly as much as the fitted correlation
//! corr(G)[t, s] says, with only 3M − 2 parameters. Because G never couples two sources, the
//! covariance is an *arrowhead* of blocks and the [`SolverKind::Block`] factorisation (Schur
//! complement over the target block) costs O(Σ N_m³) instead of O((Σ N_m)³): linear in the
//! number of members. The price is a bound: the target's correlations with the sources obey
//! Σ_s ρ_s² ≤ 1, so among many similar sources no one can be trusted much. [`IcmGp`] is the
//! intrinsic coregionalization baseline, G = W Wᵀ + diag(κ) with W of full rank
//! ([`IcmGp::fit`]) or of a chosen rank ([`IcmGp::fit_rank`]): no such bound, and no arrowhead
//! structure either (a dense factorisation).
//!
//! ## Example
//!
//! ```
//! use fleet_coreg::{CoregFitConfig, FleetData, FleetGp};
//! use gp_core::faer::Mat;
//! use rand::SeedableRng;
//!
//! // Target: few samples of sin(3x); source A: a scaled copy with many samples; source B: unrelated.
//! let grid = |n: usize| Mat::from_fn(n, 1, |i, _| -1.0 + 2.0 * i as f64 / (n - 1) as f64);
//! let f = |x: &Mat<f64>, g: &dyn Fn(f64) -> f64| (0..x.nrows()).map(|i| g(x[(i, 0)])).collect::<Vec<_>>();
//! let (xt, xa, xb) = (grid(5), grid(40), grid(40));
//! let data = FleetData::new(vec![
//!     (xt.clone(), f(&xt, &|x| (3.0 * x).sin())),
//!     (xa.clone(), f(&xa, &|x| 1.5 * (3.0 * x).sin())),
//!     (xb.clone(), f(&xb, &|x| (7.0 * x).cos())),
//! ])?;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let config = CoregFitConfig::default().check(data.dims())?;
//! let gp = FleetGp::fit(data, 0, &config, &mut rng)?;
//! let corr = gp.target_correlation();
//! assert!(corr[1].abs() > corr[2].abs());
//! let p = gp.predict(Mat::from_fn(1, 1, |_, _| 0.3).as_ref())?;
//! assert!((p.mean[0] - 0.9f64.sin()).abs() < 0.05);
//! # Ok::<(), fleet_coreg::FleetError>(())
//! ```
//!
//! ## Sparse fleets
//!
//! For sources with long logs, [`SparseFleetGp`] shares m inducing inputs between the members
//! (inducing variables f_m(Z) with covariance G ⊗ K_ZZ): the exact fleet model with k_SE replaced
//! by its Nyström approximation, VFE or FITC, O(N m²) over all members' N samples, one noise
//! variance per member, analytic gradients in every parameter and the inducing inputs, and the
//! target's predictive kept as a `gp_core::SparsePosterior`. [`SparseIcmGp`] is the same for
//! the ICM kernel.
//!
//! ```
//! use fleet_coreg::{FleetData, SparseCoregFitConfig, SparseFleetGp};
//! use gp_core::faer::Mat;
//! use rand::SeedableRng;
//!
//! let grid = |n: usize| Mat::from_fn(n, 1, |i, _| -1.0 + 2.0 * i as f64 / (n - 1) as f64);
//! let f = |x: &Mat<f64>, s: f64| (0..x.nrows()).map(|i| s * (3.0 * x[(i, 0)]).sin()).collect::<Vec<_>>();
//! let (xt, xs) = (grid(6), grid(2000));
//! let data = FleetData::new(vec![(xt.clone(), f(&xt, 1.0)), (xs.clone(), f(&xs, 1.5))])?;
//! let mut config = SparseCoregFitConfig { inducing: 40, ..Default::default() };
//! config.coreg.noise_variance = gp_core::ParamSetting::Fixed(1e-4);
//! let config = config.check(1)?;
//! let gp = SparseFleetGp::fit(data, 0, &config, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0))?;
//! let p = gp.predict(Mat::from_fn(1, 1, |_, _| 0.3).as_ref())?;
//! assert!((p.mean[0] - 0.9f64.sin()).abs() < 0.05);
//! # Ok::<(), fleet_coreg::FleetError>(())
//! ```
//!
//! ## Conventions
//! - Member index = position in [`FleetData`]; any member may be the target.
//! - `w_target[k]`, `w_source[k]` belong to the k-th source in member order, the target skipped.
//! - Sources may have no samples; the target must have at least one. With M = 1 the fleet GP is
//!   a plain GP with signal variance α² (what the reference code uses for its baselines).
//! - The noise variance is fixed (1e-8) by default: the paper's dynamics are deterministic, the
//!   covariance is then nearly singular, and the jitter policy of gp-core is applied to the
//!   whole matrix by both solvers alike.

#![warn(missing_docs)]

mod data;
mod error;
mod factor;
mod kernel;
mod model;
mod sparse;

pub use data::FleetData;
pub use error::{FleetError, Result};
pub use factor::{Arrowhead, BlockSums, CoregFactor, CoregMatrix, GradientParts, SolverKind};
pub use kernel::{FleetKernel, IcmKernel, correlation};
pub use model::{
    CoregFitConfig, CoregGp, CoregGradient, CoregKernel, FleetGp, FleetGradient, IcmGp,
    ValidCoregFit,
};
pub use sparse::{
    SparseCoregFitConfig, SparseCoregGp, SparseCoregGradient, SparseFleetGp, SparseIcmGp,
    ValidSparseCoregFit,
};
