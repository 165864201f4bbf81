//! Factorising the covariance of a coregionalized GP: dense, or arrowhead blocks.
//!
//! C[(a,i), (b,j)] = G\[a,b\] k_SE(x_ai, x_bj) + σ² δ. Both solvers give the log marginal
//! likelihood, the pieces of its gradient (block sums T, length-scale and noise derivatives) and
//! the target's predictive distribution.
//!
//! **Dense**: one Cholesky factorisation of the whole ΣN_m × ΣN_m matrix, O((ΣN_m)³).
//!
//! **Block** (supplement, Appendix A): with the target block first,
//!
//! ```text
//! C = [ A    Bᵀ ]   A = G_tt K_tt + σ²I,  B_s = G_ts K_st,  D = blockdiag(D_s),  D_s = G_ss K_ss + σ²I
//!     [ B    D  ]   S = A − Σ_s B_sᵀ D_s⁻¹ B_s                (Schur complement of D)
//! log|C| = log|S| + Σ_s log|D_s|
//! C⁻¹ = [ S⁻¹            −S⁻¹ Bᵀ D⁻¹            ]
//!       [ −D⁻¹ B S⁻¹     D⁻¹ + D⁻¹ B S⁻¹ Bᵀ D⁻¹ ]
//! ```
//!
//! Sources are uncoupled (G[s,s'] = 0), so only the (t,t), (s,t) and (s,s) blocks of C⁻¹ are
//! needed: cost O(Σ_s N_s³ + N_t Σ_s N_s² + N_t² Σ_s N_s + N_t³), linear in the fleet size. G
//! itself is then kept as its diagonal and the target's row ([`CoregMatrix::Arrowhead`]), and the
//! gradient's block sums likewise ([`BlockSums::Arrowhead`]): nothing of size M × M is formed.
//!
//! Jitter: both solvers run the same policy on the whole matrix (C + jI with j from
//! [`gp_core::JitterPolicy::candidates`] of mean(diag C)); the block solver adds the same j to A and
//! every D_s, which is exactly C + jI. So the two agree whenever they both succeed, and they
//! succeed together up to round-off.
//!
//! Repeated evaluations: an optimiser factorises C for hundreds of parameter vectors on the same
//! data. [`CoregFactor::refactor`] does that in the storage of the previous factor, so the block
//! solver allocates per evaluation only scratch of one block's size, and
//! [`CoregFactor::refactor_with_gradient`] also visits each source's blocks twice rather than
//! four times (a large fleet's blocks do not stay in cache between visits). The numbers are those
//! of [`CoregFactor::new`] and [`CoregFactor::gradient_parts`] bit for bit: the same faer routines
//! run on matrices of the same shapes, and every sum is formed in the same order.
//!
//! One file per operation: `member_matrices` (G and T as M × M matrices), `dense` and
//! `block` (the two factorisations), `gradient`, `predict`, and `llt` (in-place Cholesky
//! routines on single blocks).

use std::sync::Arc;

use faer::Mat;
use gp_core::internal::dot;
use gp_core::{CholeskyFactor, JitterPolicy, SquaredExponential};
use serde::{Deserialize, Serialize};

use crate::data::FleetData;
use crate::error::{FleetError, Result};

mod block;
mod dense;
mod gradient;
mod llt;
mod member_matrices;
mod predict;

pub use member_matrices::{Arrowhead, BlockSums, CoregMatrix};

/// Which factorisation to use. Written lowercase (`"dense"`, `"block"`) in files, on the
/// command line and in Python; files written before numerics version 4 spelled them `"Dense"`
/// and `"Block"`, which still read.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantArray,
    strum::VariantNames,
)]
#[serde(rename_all = "lowercase")]
#[strum(
    serialize_all = "lowercase",
    parse_err_ty = FleetError,
    parse_err_fn = unknown_solver
)]
pub enum SolverKind {
    /// One Cholesky factorisation of the whole matrix (any G).
    #[serde(alias = "Dense")]
    Dense,
    /// The arrowhead Schur-complement solver (G must not couple sources).
    #[default]
    #[serde(alias = "Block")]
    Block,
}

impl SolverKind {
    /// Both solvers.
    pub const ALL: &'static [SolverKind] = <SolverKind as strum::VariantArray>::VARIANTS;

    /// The lowercase name (what [`Display`](std::fmt::Display) writes and `FromStr` reads).
    pub fn name(&self) -> &'static str {
        self.into()
    }
}

fn unknown_solver(name: &str) -> FleetError {
    FleetError::UnknownName {
        what: "solver",
        name: name.to_string(),
        expected: <SolverKind as strum::VariantNames>::VARIANTS.join(", "),
    }
}

/// The gradient pieces of a factorised coregionalized GP.
#[derive(Debug, Clone, PartialEq)]
pub struct GradientParts {
    /// `T[a,b] = Σ_{i∈a, j∈b} Q_ij K_ij` for every ordered pair of members (the block solver
    /// computes only the pairs G can couple; see [`BlockSums`]).
    pub block_sums: BlockSums,
    /// ∂ log p / ∂l_d.
    pub lengthscales: Vec<f64>,
    /// ∂ log p / ∂σ².
    pub noise_variance: f64,
}

/// A factorised covariance with everything needed for the likelihood, gradient and predictions.
///
/// C[(a,i), (b,j)] = G\[a,b\] k_SE(x_ai, x_bj) + σ² δ. [`SolverKind::Dense`] factorises all of
/// it, O((ΣN_m)³). [`SolverKind::Block`] orders the target block first and uses the Schur
/// complement of the block-diagonal sources (supplement, Appendix A):
///
/// ```text
/// C = [ A    Bᵀ ]   A = G_tt K_tt + σ²I,  B_s = G_ts K_st,  D = blockdiag(D_s),  D_s = G_ss K_ss + σ²I
///     [ B    D  ]   S = A − Σ_s B_sᵀ D_s⁻¹ B_s
/// log|C| = log|S| + Σ_s log|D_s|
/// ```
///
/// at O(Σ_s N_s³ + N_t Σ_s N_s² + N_t² Σ_s N_s + N_t³), linear in the fleet size. Both solvers
/// run the same jitter policy on the whole matrix (C + jI, j from
/// [`JitterPolicy::candidates`] of mean(diag C)), so they agree whenever both succeed.
/// [`CoregFactor::refactor`] reuses the storage of a previous factor for an optimiser's
/// evaluations, with the same numbers bit for bit.
#[derive(Debug, Clone)]
pub struct CoregFactor {
    data: Arc<FleetData>,
    target: usize,
    g: CoregMatrix,
    kernel: SquaredExponential,
    noise: f64,
    jitter: f64,
    log_det: f64,
    /// α = C⁻¹y, split per member.
    alpha: Vec<Vec<f64>>,
    /// yᵀα, summed over the members in order.
    quad: f64,
    inner: Inner,
}

#[derive(Debug, Clone)]
enum Inner {
    Dense {
        offsets: Vec<usize>,
        stacked_x: Mat<f64>,
        k: Mat<f64>,
        factor: CholeskyFactor,
    },
    Block(Box<BlockParts>),
}

/// The block solver's matrices. Every one has its final shape from the start and is overwritten
/// in place by each factorisation, so [`CoregFactor::refactor`] reuses them.
///
/// Cholesky factors keep L in their lower triangle; the strictly upper part is scratch (faer's
/// factorisation writes there, and its solves and inverses read the lower triangle only). Gram
/// matrices of one member are packed lower triangles (gp-core's `packed_column`).
#[derive(Debug, Clone)]
struct BlockParts {
    /// Unit-variance SE Gram matrix of the target, K_tt (packed lower triangle).
    k_tt: Vec<f64>,
    /// Cholesky factor L_S of the Schur complement.
    schur: Mat<f64>,
    /// N_t × 1 right-hand side of the target's solve.
    rhs_t: Mat<f64>,
    /// The sources with samples, in member order.
    sources: Vec<SourceBlock>,
}

/// One source's blocks.
#[derive(Debug, Clone)]
struct SourceBlock {
    member: usize,
    /// K_st (N_s × N_t).
    k_st: Mat<f64>,
    /// K_ss (packed lower triangle).
    k_ss: Vec<f64>,
    /// Cholesky factor L_s of D_s.
    l: Mat<f64>,
    /// V_s = L_s⁻¹ B_s (N_s × N_t).
    v: Mat<f64>,
    /// N_s × 1: z_s = D_s⁻¹ y_s.
    z: Mat<f64>,
    /// N_s × 1: D_s⁻¹ B_s α_t.
    w: Mat<f64>,
    /// log |D_s| (taken while L_s is in cache).
    log_det: f64,
}

/// ln(2π) as `(2.0 * PI).ln()` rounds it (the logarithm of the rounded 2π): one ulp below the
/// correctly rounded `gp_core::internal::LN_2PI`. The fleet likelihoods have always used this
/// value, and the constant keeps their bits whatever the platform's `ln`.
const LN_2PI_OF_ROUNDED_2PI: f64 = f64::from_bits(0x3ffd_67f1_c864_beb4);

/// yᵀα = Σ_m y_mᵀ α_m in member order.
fn quadratic_form(data: &FleetData, alpha: &[Vec<f64>]) -> f64 {
    (0..data.members()).map(|m| dot(data.y(m), &alpha[m])).sum()
}

impl CoregFactor {
    /// Factorises C for `data` with coregionalization matrix `g` (M × M, symmetric PSD: a dense
    /// `Mat` or a [`CoregMatrix`]), unit SE length scales `lengthscales` and noise variance
    /// `noise`.
    pub fn new(
        data: Arc<FleetData>,
        target: usize,
        g: impl Into<CoregMatrix>,
        lengthscales: &[f64],
        noise: f64,
        solver: SolverKind,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        let spec = Spec::new(&data, target, g.into(), lengthscales, noise, solver)?;
        Ok(spec.build(data, jitter, None, false)?.0)
    }

    /// [`CoregFactor::new`] and [`CoregFactor::gradient_parts`] in one (the same numbers): the
    /// block solver then visits each source's blocks twice instead of four times, which matters
    /// once a large fleet's blocks outgrow the caches.
    pub fn new_with_gradient(
        data: Arc<FleetData>,
        target: usize,
        g: impl Into<CoregMatrix>,
        lengthscales: &[f64],
        noise: f64,
        solver: SolverKind,
        jitter: &JitterPolicy,
    ) -> Result<(Self, GradientParts)> {
        let spec = Spec::new(&data, target, g.into(), lengthscales, noise, solver)?;
        let (f, parts) = spec.build(data, jitter, None, true)?;
        Ok((
            f,
            parts.unwrap_or_else(|| unreachable!("asked for the gradient")),
        ))
    }

    /// Factorises C again on the same data, target and solver for another G, length scales and
    /// noise variance, in this factor's storage: the result of [`CoregFactor::new`] bit for bit,
    /// without allocating the block solver's matrices again (an optimiser's evaluations). On
    /// error the storage is dropped.
    pub fn refactor(
        self,
        g: impl Into<CoregMatrix>,
        lengthscales: &[f64],
        noise: f64,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        Ok(self
            .rebuild(g.into(), lengthscales, noise, jitter, false)?
            .0)
    }

    /// [`CoregFactor::refactor`] and [`CoregFactor::gradient_parts`] in one, as
    /// [`CoregFactor::new_with_gradient`]: what an optimiser's objective calls.
    pub fn refactor_with_gradient(
        self,
        g: impl Into<CoregMatrix>,
        lengthscales: &[f64],
        noise: f64,
        jitter: &JitterPolicy,
    ) -> Result<(Self, GradientParts)> {
        let (f, parts) = self.rebuild(g.into(), lengthscales, noise, jitter, true)?;
        Ok((
            f,
            parts.unwrap_or_else(|| unreachable!("asked for the gradient")),
        ))
    }

    fn rebuild(
        self,
        g: CoregMatrix,
        lengthscales: &[f64],
        noise: f64,
        jitter: &JitterPolicy,
        gradient: bool,
    ) -> Result<(Self, Option<GradientParts>)> {
        let spec = Spec::new(
            &self.data,
            self.target,
            g,
            lengthscales,
            noise,
            self.solver(),
        )?;
        let reuse = match self.inner {
            Inner::Block(parts) => Some((parts, self.alpha)),
            Inner::Dense { .. } => None,
        };
        spec.build(self.data, jitter, reuse, gradient)
    }

    /// The data the factor was built on.
    pub fn data(&self) -> &Arc<FleetData> {
        &self.data
    }

    /// The coregionalization matrix (arrowhead for the block solver, dense for the dense one).
    pub fn g(&self) -> &CoregMatrix {
        &self.g
    }

    /// The factorisation in use.
    pub fn solver(&self) -> SolverKind {
        match self.inner {
            Inner::Dense { .. } => SolverKind::Dense,
            Inner::Block(_) => SolverKind::Block,
        }
    }

    /// The noise variance σ² (without jitter).
    pub fn noise_variance(&self) -> f64 {
        self.noise
    }

    /// The absolute jitter added to the diagonal of C (0 when none was needed).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    /// α = C⁻¹ y, per member.
    pub fn alpha(&self) -> &[Vec<f64>] {
        &self.alpha
    }

    /// log p(y) = −½ yᵀα − ½ log|C| − (N/2) log 2π.
    pub fn log_marginal_likelihood(&self) -> f64 {
        let n = self.data.total_samples() as f64;
        -0.5 * self.quad - 0.5 * self.log_det - 0.5 * n * LN_2PI_OF_ROUNDED_2PI
    }
}

/// Validated inputs of a factorisation.
struct Spec {
    target: usize,
    g: CoregMatrix,
    kernel: SquaredExponential,
    noise: f64,
    solver: SolverKind,
}

impl Spec {
    fn new(
        data: &FleetData,
        target: usize,
        g: CoregMatrix,
        lengthscales: &[f64],
        noise: f64,
        solver: SolverKind,
    ) -> Result<Self> {
        let m = data.members();
        if target >= m {
            return Err(FleetError::TargetOutOfRange { target, members: m });
        }
        if data.n_samples(target) == 0 {
            return Err(FleetError::EmptyTarget { target });
        }
        let (g_rows, g_cols) = match &g {
            CoregMatrix::Dense(g) => (g.nrows(), g.ncols()),
            CoregMatrix::Arrowhead(h) => (h.diagonal().len(), h.centre_row().len()),
        };
        if g_rows != m || g_cols != m {
            return Err(FleetError::DimensionMismatch {
                what: "coregionalization matrix against members".into(),
                expected: m,
                found: g_rows,
            });
        }
        if lengthscales.len() != data.dims() {
            return Err(FleetError::DimensionMismatch {
                what: "length scales against input dimensions".into(),
                expected: data.dims(),
                found: lengthscales.len(),
            });
        }
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(FleetError::InvalidParameter {
                name: "noise variance".into(),
                value: noise,
                reason: "must be finite and non-negative".into(),
            });
        }
        let kernel = SquaredExponential::unit(lengthscales.to_vec())?;
        Ok(Self {
            target,
            g,
            kernel,
            noise,
            solver,
        })
    }

    fn build(
        self,
        data: Arc<FleetData>,
        jitter: &JitterPolicy,
        reuse: Option<(Box<BlockParts>, Vec<Vec<f64>>)>,
        gradient: bool,
    ) -> Result<(CoregFactor, Option<GradientParts>)> {
        let Self {
            target,
            g,
            kernel,
            noise,
            solver,
        } = self;
        match solver {
            SolverKind::Dense => {
                let f = CoregFactor::dense(data, target, g.into_dense(), kernel, noise, jitter)?;
                let parts = if gradient {
                    Some(f.gradient_parts()?)
                } else {
                    None
                };
                Ok((f, parts))
            }
            SolverKind::Block => {
                let g = g.into_arrowhead(target)?;
                CoregFactor::block(data, target, g, kernel, noise, jitter, reuse, gradient)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::SolverKind;

    #[test]
    fn solver_names_are_lowercase_and_old_files_still_read() {
        for &kind in SolverKind::ALL {
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("\"{}\"", kind.name()));
            assert_eq!(kind.name().parse::<SolverKind>().unwrap(), kind);
            assert_eq!(kind.to_string(), kind.name());
        }
        let old: Vec<SolverKind> = serde_json::from_str(r#"["Block", "Dense"]"#).unwrap();
        assert_eq!(old, [SolverKind::Block, SolverKind::Dense]);
        let err = "Block".parse::<SolverKind>().unwrap_err().to_string();
        assert_eq!(err, r#"unknown solver "Block" (one of dense, block)"#);
    }

    #[test]
    fn ln_2pi_keeps_the_bits_of_the_logarithm_of_the_rounded_2pi() {
        let computed = (2.0 * std::f64::consts::PI).ln();
        assert_eq!(super::LN_2PI_OF_ROUNDED_2PI.to_bits(), computed.to_bits());
        // And it is one ulp below gp-core's correctly rounded ln(2π).
        assert_eq!(
            super::LN_2PI_OF_ROUNDED_2PI.to_bits() + 1,
            gp_core::internal::LN_2PI.to_bits()
        );
    }
}
