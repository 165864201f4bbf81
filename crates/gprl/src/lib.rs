//! # gprl: Gaussian-process policy iteration
//!
//! Rasmussen & Kuss's GPRL as "Fleet Control using Coregionalized Gaussian Process Policy
//! Iteration" uses it. The value function is a GP over a finite set of support states; with a
//! Gaussian transition model and a Gaussian reward, the support values of a policy solve a
//! linear system in closed form:
//!
//! ```text
//! v = r + γ P v   ⇒   v = (I − γP)⁻¹ r,     P_ij = W_j(μ_i, σ²_i)ᵀ K_inv,
//! W_j(μ, σ²) = E_{s'~N(μ,σ²)}[k_V(s', s_j)],    r_i = E[R(s')]
//! ```
//!
//! and the policy is improved greedily over a discrete action grid with the same expectations.
//! This crate knows nothing of fleets: it takes any [`TransitionModel`] (a Gaussian next state
//! for a batch of state–action pairs), a [`SupportSet`], an action grid and a [`Reward`].
//!
//! ## Example: a 1-D integrator
//!
//! ```
//! use gprl::{IndependentDims, OutputKind, PolicyIterationConfig, Problem, Reward, ScalarModel,
//!            SupportSet, policy_iteration};
//! use gp_core::{Prediction, faer::MatRef};
//! use rand::SeedableRng;
//!
//! // s' = s + 0.1 a, known exactly (zero variance): the model predicts the change 0.1 a.
//! struct Exact;
//! impl ScalarModel for Exact {
//!     fn predict_scalar(&self, x: MatRef<'_, f64>) -> gprl::Result<Prediction> {
//!         Ok(Prediction { mean: (0..x.nrows()).map(|i| 0.1 * x[(i, 1)]).collect(),
//!                         variance: vec![0.0; x.nrows()] })
//!     }
//! }
//! let model = IndependentDims::new(vec![Box::new(Exact)], vec![OutputKind::Delta], vec![0], 1)?;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let support = SupportSet::latin_hypercube(40, &[(-1.0, 1.0)], &mut rng)?;
//! let actions: Vec<Vec<f64>> = vec![vec![-1.0], vec![0.0], vec![1.0]];
//! let reward = Reward::new(vec![0], vec![0.0], vec![0.1])?;
//! let problem = Problem { model: &model, support: &support, actions: &actions, reward: &reward, absorbing: None };
//! let result = policy_iteration(&problem, &PolicyIterationConfig { gamma: 0.9, ..Default::default() }, &mut rng)?;
//! let policy = gprl::Policy::new(&result.value_gp, actions.clone(), reward.clone(), 0.9)?;
//! assert_eq!(policy.act(&model, &[0.5])?, &[-1.0]);   // push towards the goal at 0
//! assert_eq!(policy.act(&model, &[-0.5])?, &[1.0]);
//! # Ok::<(), gprl::GprlError>(())
//! ```
//!
//! ## Settings are checked once
//!
//! [`policy_iteration`] checks its [`PolicyIterationConfig`] against the [`Problem`] once
//! ([`PolicyIterationConfig::check`] → [`ValidPolicyIteration`], which includes the value GP's
//! [`ValueGpConfig::check`] → [`ValidValueGp`] for the support set); every value-GP fit of the
//! run then takes the checked settings as they are.
//!
//! ## Termination
//!
//! GPRL as published ignores termination. With [`Absorbing`] states (cart-pole's failure region:
//! value 0), those support states keep their value: zero rows of P, r = the value.
//!
//! ## Diagnostics
//!
//! P is not stochastic (GP weights have negative lobes) and ρ(γP) can exceed 1; each iteration
//! reports ‖γP‖_∞, the largest negative row mass, the spectral radius when asked, and the
//! smallest support value ([`IterationRecord`]).

#![warn(missing_docs)]

mod error;
mod iteration;
mod limit;
mod model;
mod period;
mod policy;
mod reward;
mod search;
mod support;
mod value;

pub use error::{GprlError, Result};
pub use iteration::{
    Absorbing, Convergence, IterationRecord, Operator, PolicyIterationConfig,
    PolicyIterationResult, Problem, SpectralRadius, TransitionTable, ValidPolicyIteration,
    evaluation_system, greedy_actions, policy_iteration, solve_evaluation, spectral_radius,
};
pub use limit::Limit;
pub use model::{
    GaussianStates, Increment, IndependentDims, ModelInputs, OutputKind, ScalarModel,
    TransitionModel,
};
pub use period::Period;
pub use policy::{Continuation, MAX_PLAN_DEPTH, Policy};
pub use reward::Reward;
pub use search::{ActionSearch, MAX_SEARCH_ROUNDS};
pub use support::{
    MAX_CANDIDATES, MAX_MAXIMIN_PAIRS, MAX_SUPPORT_POINTS, SupportDesign, SupportSet, check_maximin,
};
pub use value::{
    LengthScales, ValidValueGp, ValueFunction, ValueGp, ValueGpConfig, ValueHyperparameters,
    expected_kernel_row,
};
