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

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Conj, Mat, MatRef, Par};
use gp_core::kernel::packed_column;
use gp_core::{CholeskyFactor, JitterPolicy, Prediction, SquaredExponential};
use serde::{Deserialize, Serialize};

use crate::data::FleetData;
use crate::error::{FleetError, Result};

/// Which factorisation to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum SolverKind {
    /// One Cholesky factorisation of the whole matrix (any G).
    Dense,
    /// The arrowhead Schur-complement solver (G must not couple sources).
    #[default]
    Block,
}

/// A coregionalization matrix G (M × M, symmetric PSD) in the form a solver takes it.
#[derive(Debug, Clone, PartialEq)]
pub enum CoregMatrix {
    /// Every entry: any G.
    Dense(Mat<f64>),
    /// A G that couples the centre member to every other member and no two others to each
    /// other (the sparse fleet kernel's, centred on its target): O(M) numbers.
    Arrowhead(Arrowhead),
}

/// An arrowhead G: its diagonal and the centre's row, every other entry zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrowhead {
    centre: usize,
    diagonal: Vec<f64>,
    centre_row: Vec<f64>,
}

impl Arrowhead {
    /// G with diagonal `diagonal` and `G[c,b] = G[b,c] = centre_row[b]` for the centre c
    /// (`centre_row[c]` is ignored: `G[c,c]` is `diagonal[c]`).
    pub fn new(centre: usize, diagonal: Vec<f64>, mut centre_row: Vec<f64>) -> Result<Self> {
        let m = diagonal.len();
        if centre >= m {
            return Err(FleetError::TargetOutOfRange {
                target: centre,
                members: m,
            });
        }
        if centre_row.len() != m {
            return Err(FleetError::DimensionMismatch {
                what: "arrowhead centre row against its diagonal".into(),
                expected: m,
                found: centre_row.len(),
            });
        }
        centre_row[centre] = diagonal[centre];
        Ok(Self {
            centre,
            diagonal,
            centre_row,
        })
    }

    /// The centre member (the target of a fleet kernel).
    pub fn centre(&self) -> usize {
        self.centre
    }

    /// `G[a,a]` for every member.
    pub fn diagonal(&self) -> &[f64] {
        &self.diagonal
    }

    /// The centre's row of G.
    pub fn centre_row(&self) -> &[f64] {
        &self.centre_row
    }

    fn get(&self, a: usize, b: usize) -> f64 {
        if a == b {
            self.diagonal[a]
        } else if a == self.centre {
            self.centre_row[b]
        } else if b == self.centre {
            self.centre_row[a]
        } else {
            0.0
        }
    }
}

impl CoregMatrix {
    /// Number of members M.
    pub fn members(&self) -> usize {
        match self {
            Self::Dense(g) => g.nrows(),
            Self::Arrowhead(a) => a.diagonal.len(),
        }
    }

    /// `G[a,b]`.
    pub fn get(&self, a: usize, b: usize) -> f64 {
        match self {
            Self::Dense(g) => g[(a, b)],
            Self::Arrowhead(h) => h.get(a, b),
        }
    }

    /// G as an M × M matrix.
    pub fn to_dense(&self) -> Mat<f64> {
        match self {
            Self::Dense(g) => g.clone(),
            Self::Arrowhead(h) => {
                let m = h.diagonal.len();
                Mat::from_fn(m, m, |a, b| h.get(a, b))
            }
        }
    }

    fn into_dense(self) -> Mat<f64> {
        match self {
            Self::Dense(g) => g,
            other => other.to_dense(),
        }
    }

    /// The arrowhead form centred on `target`, or why G is not one.
    fn into_arrowhead(self, target: usize) -> Result<Arrowhead> {
        let g = match self {
            Self::Arrowhead(h) if h.centre == target => return Ok(h),
            other => other.into_dense(),
        };
        let m = g.nrows();
        for a in 0..m {
            for b in 0..m {
                if a != b && a != target && b != target && g[(a, b)] != 0.0 {
                    return Err(FleetError::NotArrowhead {
                        a,
                        b,
                        value: g[(a, b)],
                    });
                }
            }
        }
        Arrowhead::new(
            target,
            (0..m).map(|a| g[(a, a)]).collect(),
            (0..m).map(|b| g[(target, b)]).collect(),
        )
    }
}

impl From<Mat<f64>> for CoregMatrix {
    fn from(g: Mat<f64>) -> Self {
        Self::Dense(g)
    }
}

impl From<Arrowhead> for CoregMatrix {
    fn from(h: Arrowhead) -> Self {
        Self::Arrowhead(h)
    }
}

/// The block sums `T[a,b] = Σ_{i∈a, j∈b} Q_ij K_ij` of a gradient (symmetric in a, b).
#[derive(Debug, Clone, PartialEq)]
pub enum BlockSums {
    /// Every ordered pair of members (the dense solver).
    Dense(Mat<f64>),
    /// The block solver's: `T[a,a]` for every member and `T[c,s] = T[s,c]` between the centre
    /// (target) and every source. Entries between two sources are not computed and read as 0
    /// (∂G is zero there for a fleet kernel).
    Arrowhead {
        /// The target.
        centre: usize,
        /// `T[a,a]`.
        diagonal: Vec<f64>,
        /// `T[c,b]` (entry c unused: `T[c,c]` is in `diagonal`).
        centre_row: Vec<f64>,
    },
}

impl BlockSums {
    fn dense(members: usize) -> Self {
        Self::Dense(Mat::zeros(members, members))
    }

    fn arrowhead(centre: usize, members: usize) -> Self {
        Self::Arrowhead {
            centre,
            diagonal: vec![0.0; members],
            centre_row: vec![0.0; members],
        }
    }

    /// Number of members M.
    pub fn members(&self) -> usize {
        match self {
            Self::Dense(t) => t.nrows(),
            Self::Arrowhead { diagonal, .. } => diagonal.len(),
        }
    }

    /// `T[a,b]`.
    pub fn get(&self, a: usize, b: usize) -> f64 {
        match self {
            Self::Dense(t) => t[(a, b)],
            Self::Arrowhead {
                centre,
                diagonal,
                centre_row,
            } => {
                if a == b {
                    diagonal[a]
                } else if a == *centre {
                    centre_row[b]
                } else if b == *centre {
                    centre_row[a]
                } else {
                    0.0
                }
            }
        }
    }

    /// T as an M × M matrix.
    pub fn to_dense(&self) -> Mat<f64> {
        let m = self.members();
        Mat::from_fn(m, m, |a, b| self.get(a, b))
    }

    /// Adds `v` to T[a,b] and T[b,a].
    fn add(&mut self, a: usize, b: usize, v: f64) {
        match self {
            Self::Dense(t) => {
                t[(a, b)] += v;
                if a != b {
                    t[(b, a)] += v;
                }
            }
            Self::Arrowhead {
                centre,
                diagonal,
                centre_row,
            } => {
                if a == b {
                    diagonal[a] += v;
                } else {
                    // One of the two is the centre (the block solver forms no other blocks).
                    let other = if a == *centre { b } else { a };
                    centre_row[other] += v;
                }
            }
        }
    }
}

impl From<Mat<f64>> for BlockSums {
    fn from(t: Mat<f64>) -> Self {
        Self::Dense(t)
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

impl BlockParts {
    /// The block buffers, allocated fallibly: a fleet too large for memory gets gp-core's
    /// allocation error (naming the size) instead of an abort.
    fn new(data: &FleetData, target: usize) -> Result<Self> {
        let zeros = |rows: usize, cols: usize, what: &str| -> Result<Mat<f64>> {
            Ok(gp_core::alloc::try_zeros(rows, cols, what)?)
        };
        let nt = data.n_samples(target);
        let sources = (0..data.members())
            .filter(|&s| s != target && data.n_samples(s) > 0)
            .map(|member| {
                let ns = data.n_samples(member);
                Ok(SourceBlock {
                    member,
                    k_st: zeros(ns, nt, "a source-target kernel block")?,
                    k_ss: Vec::new(),
                    l: zeros(ns, ns, "a source block's factor")?,
                    v: zeros(ns, nt, "a source block's solve")?,
                    z: Mat::zeros(ns, 1),
                    w: Mat::zeros(ns, 1),
                    log_det: 0.0,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            k_tt: Vec::new(),
            schur: zeros(nt, nt, "the target's Schur complement")?,
            rhs_t: Mat::zeros(nt, 1),
            sources,
        })
    }

    /// The largest block dimension.
    fn max_dim(&self) -> usize {
        self.sources
            .iter()
            .map(|s| s.l.nrows())
            .fold(self.schur.nrows(), usize::max)
    }
}

fn ln_2pi() -> f64 {
    (2.0 * std::f64::consts::PI).ln()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// yᵀα = Σ_m y_mᵀ α_m in member order.
fn quadratic_form(data: &FleetData, alpha: &[Vec<f64>]) -> f64 {
    (0..data.members()).map(|m| dot(data.y(m), &alpha[m])).sum()
}

fn mean_diag(data: &FleetData, g_diag: impl Fn(usize) -> f64, noise: f64) -> f64 {
    let n = data.total_samples() as f64;
    (0..data.members())
        .map(|m| data.n_samples(m) as f64 * g_diag(m))
        .sum::<f64>()
        / n
        + noise
}

/// Cholesky factorisation in place of the matrix whose lower triangle `a` holds: what
/// [`CholeskyFactor::try_exact`] does (the same faer routine, so the same L), without copying.
/// On success `a`'s lower triangle holds L and true is returned; false when the matrix is not
/// numerically positive definite. The strictly upper part is neither read nor kept.
fn cholesky_in_place(a: &mut Mat<f64>, stack: &mut MemStack) -> bool {
    let ok = llt::factor::cholesky_in_place(
        a.as_mut(),
        Default::default(),
        Par::Seq,
        stack,
        Default::default(),
    )
    .is_ok();
    ok && factor_is_finite(a.as_ref())
}

fn cholesky_scratch(dim: usize) -> StackReq {
    llt::factor::cholesky_in_place_scratch::<f64>(dim, Par::Seq, Default::default())
}

/// Positive finite diagonal, finite lower triangle (the test of gp-core's factor), without early
/// exits so that the loop vectorises.
fn factor_is_finite(l: MatRef<'_, f64>) -> bool {
    let mut ok = true;
    for j in 0..l.ncols().min(l.nrows()) {
        let d = l[(j, j)];
        ok &= d.is_finite() && d > 0.0;
        for v in &contiguous(l.col(j))[j..] {
            ok &= v.is_finite();
        }
    }
    ok
}

/// log det(L Lᵀ) = 2 Σ log L_ii.
fn log_det(l: &Mat<f64>) -> f64 {
    2.0 * (0..l.nrows()).map(|i| l[(i, i)].ln()).sum::<f64>()
}

/// Solves (L Lᵀ) x = b in place for the N × 1 matrix `b` (as faer's Llt solve).
fn llt_solve(l: &Mat<f64>, b: &mut Mat<f64>) {
    llt::solve::solve_in_place_with_conj(
        l.as_ref(),
        Conj::No,
        b.as_mut(),
        Par::Seq,
        MemStack::new(&mut []),
    );
}

/// (L Lᵀ)⁻¹ into the lower triangle of `out` (its strictly upper part is left alone).
fn llt_inverse_lower(l: &Mat<f64>, out: &mut Mat<f64>, stack: &mut MemStack) {
    llt::inverse::inverse(out.as_mut(), l.as_ref(), Par::Seq, stack);
}

fn inverse_scratch(dim: usize) -> StackReq {
    llt::inverse::inverse_scratch::<f64>(dim, Par::Seq)
}

/// (L Lᵀ)⁻¹ as a dense symmetric matrix (as faer's Llt inverse).
fn llt_inverse(l: &Mat<f64>, stack: &mut MemStack) -> Mat<f64> {
    let n = l.nrows();
    let mut out = Mat::zeros(n, n);
    llt_inverse_lower(l, &mut out, stack);
    for j in 0..n {
        for i in 0..j {
            out[(i, j)] = out[(j, i)];
        }
    }
    out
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

    fn dense(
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

    /// The block solver. Pass 1 visits each source once per jitter attempt: its kernel blocks
    /// (first attempt only), D_s = L_s L_sᵀ, V_s, its share of S, z_s = D_s⁻¹ y_s and its share
    /// of the target's right-hand side. Pass 2, once α_t is known, visits each source again for
    /// α_s and, with `gradient`, its gradient blocks. The order of every accumulation (S, the
    /// right-hand side, the block sums) is the member order, whichever pass does it.
    fn block(
        data: Arc<FleetData>,
        target: usize,
        g: Arrowhead,
        kernel: SquaredExponential,
        noise: f64,
        jitter: &JitterPolicy,
        reuse: Option<(Box<BlockParts>, Vec<Vec<f64>>)>,
        gradient: bool,
    ) -> Result<(Self, Option<GradientParts>)> {
        let m = data.members();
        let t = target;
        let xt = data.x(t);
        let nt = xt.nrows();
        let (mut p, mut alpha) = match reuse {
            Some(r) => r,
            None => (
                Box::new(BlockParts::new(&data, t)?),
                (0..m).map(|a| vec![0.0; data.n_samples(a)]).collect(),
            ),
        };
        // Lower triangles only: the factorisations and the gradient read no more.
        kernel.gram_lower_packed_into(xt, &mut p.k_tt);
        let md = mean_diag(&data, |a| g.diagonal[a], noise);
        let g_tt = g.diagonal[t];
        let scratch = cholesky_scratch(p.max_dim()).or(inverse_scratch(p.max_dim()));
        let mut buffer = MemBuffer::new(scratch);
        let stack = MemStack::new(&mut buffer);
        // Sources whose kernel blocks are up to date (an attempt can stop early).
        let mut kernels_ready = 0;
        let mut last = 0.0;
        let mut found = None;
        'candidates: for j in jitter.candidates(md) {
            last = j;
            // A = g_tt K_tt + (σ² + j) I, then S = A − Σ_s V_sᵀ V_s.
            let shift = noise + j;
            scale_lower_into(&mut p.schur, &p.k_tt, g_tt, shift);
            // y_t − Σ_s B_sᵀ z_s.
            p.rhs_t.col_as_slice_mut(0).copy_from_slice(data.y(t));
            for (i, sb) in p.sources.iter_mut().enumerate() {
                let xs = data.x(sb.member);
                if i >= kernels_ready {
                    kernel.cross_into(xs, xt, &mut sb.k_st);
                    kernel.gram_lower_packed_into(xs, &mut sb.k_ss);
                    kernels_ready = i + 1;
                }
                let (gss, gts) = (g.diagonal[sb.member], g.centre_row[sb.member]);
                scale_lower_into(&mut sb.l, &sb.k_ss, gss, shift);
                if !cholesky_in_place(&mut sb.l, stack) {
                    continue 'candidates;
                }
                sb.log_det = log_det(&sb.l);
                for c in 0..nt {
                    let (src, dst) = (sb.k_st.col_as_slice(c), sb.v.col_as_slice_mut(c));
                    for (d, s) in dst.iter_mut().zip(src) {
                        *d = s * gts;
                    }
                }
                solve_lower_triangular_in_place(sb.l.as_ref(), sb.v.as_mut(), Par::Seq);
                matmul(
                    p.schur.as_mut(),
                    Accum::Add,
                    sb.v.transpose(),
                    sb.v.as_ref(),
                    -1.0,
                    Par::Seq,
                );
                sb.z.col_as_slice_mut(0).copy_from_slice(data.y(sb.member));
                llt_solve(&sb.l, &mut sb.z);
                subtract_cross_dots(
                    p.rhs_t.col_as_slice_mut(0),
                    &sb.k_st,
                    sb.z.col_as_slice(0),
                    gts,
                );
            }
            if !cholesky_in_place(&mut p.schur, stack) {
                continue;
            }
            found = Some(j);
            break;
        }
        let Some(j) = found else {
            return Err(jitter.failure(data.total_samples(), last).into());
        };

        // α_t = S⁻¹ (y_t − Σ B_sᵀ z_s), then per source α_s = z_s − D_s⁻¹ B_s α_t.
        llt_solve(&p.schur, &mut p.rhs_t);
        // α_t out of the list while the sources' entries are written (put back below).
        let mut alpha_t = std::mem::take(&mut alpha[t]);
        alpha_t.copy_from_slice(p.rhs_t.col_as_slice(0));
        let mut grad = gradient.then(|| {
            let mut acc = Accumulator::new(BlockSums::arrowhead(t, m), data.dims(), p.max_dim());
            let s_inv = target_gradient(&data, t, &p, &alpha_t, g_tt, stack, &mut acc);
            (acc, s_inv, GradientScratch::new())
        });
        // y_mᵀ α_m per member (−0 for one without samples, as an empty sum), each taken while
        // α_m is in cache; summed in member order below.
        let mut y_alpha = vec![-0.0; m];
        y_alpha[t] = dot(data.y(t), &alpha_t);
        for sb in &mut p.sources {
            let gts = g.centre_row[sb.member];
            source_alpha(sb, &alpha_t, gts, &mut alpha[sb.member]);
            y_alpha[sb.member] = dot(data.y(sb.member), &alpha[sb.member]);
            if let Some((acc, s_inv, scratch)) = &mut grad {
                let q = SourceQ {
                    alpha_s: &alpha[sb.member],
                    alpha_t: &alpha_t,
                    s_inv: s_inv.as_ref(),
                    g_st: gts,
                    g_ss: g.diagonal[sb.member],
                };
                source_gradient(&data, t, sb, &q, stack, scratch, acc);
            }
        }
        alpha[t] = alpha_t;
        let log_det = log_det(&p.schur) + p.sources.iter().map(|sb| sb.log_det).sum::<f64>();
        let quad = y_alpha.iter().sum::<f64>();
        let parts = grad.map(|(acc, _, _)| acc.finish(kernel.lengthscales()));
        let factor = Self {
            data,
            target,
            g: CoregMatrix::Arrowhead(g),
            kernel,
            noise,
            jitter: j,
            log_det,
            alpha,
            quad,
            inner: Inner::Block(p),
        };
        Ok((factor, parts))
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
        -0.5 * self.quad - 0.5 * self.log_det - 0.5 * n * ln_2pi()
    }

    /// The gradient pieces (needs the relevant blocks of C⁻¹: an O(N³)-per-block step; the
    /// dense solver's C⁻¹ is allocated fallibly, [`FleetError::Gp`] with gp-core's allocation
    /// error when it cannot be had).
    pub fn gradient_parts(&self) -> Result<GradientParts> {
        let dims = self.data.dims();
        match &self.inner {
            Inner::Dense {
                offsets,
                stacked_x,
                k,
                factor,
            } => {
                let m = self.data.members();
                let CoregMatrix::Dense(g) = &self.g else {
                    unreachable!("the dense solver keeps G dense")
                };
                let mut acc = Accumulator::new(BlockSums::dense(m), dims, stacked_x.nrows());
                let c_inv = factor.inverse()?;
                for a in 0..m {
                    for b in 0..=a {
                        let (ra, rb) = (offsets[a]..offsets[a + 1], offsets[b]..offsets[b + 1]);
                        if ra.is_empty() || rb.is_empty() {
                            continue;
                        }
                        let cb = c_inv
                            .as_ref()
                            .subrows(ra.start, ra.len())
                            .subcols(rb.start, rb.len());
                        let kb = k
                            .as_ref()
                            .subrows(ra.start, ra.len())
                            .subcols(rb.start, rb.len());
                        let xa = stacked_x.as_ref().subrows(ra.start, ra.len());
                        let xb = stacked_x.as_ref().subrows(rb.start, rb.len());
                        let q = QBlock {
                            alpha_a: &self.alpha[a],
                            alpha_b: &self.alpha[b],
                            c_inv: cb,
                            sign: 1.0,
                        };
                        acc.add_block(a, b, &q, KBlock::Full(kb), xa, xb, g[(a, b)]);
                    }
                }
                Ok(acc.finish(self.kernel.lengthscales()))
            }
            Inner::Block(p) => {
                let t = self.target;
                let CoregMatrix::Arrowhead(g) = &self.g else {
                    unreachable!("the block solver keeps G as an arrowhead")
                };
                let m = self.data.members();
                let mut acc = Accumulator::new(BlockSums::arrowhead(t, m), dims, p.max_dim());
                let mut buffer = MemBuffer::new(inverse_scratch(p.max_dim()));
                let stack = MemStack::new(&mut buffer);
                let at = &self.alpha[t];
                let s_inv = target_gradient(&self.data, t, p, at, g.diagonal[t], stack, &mut acc);
                let mut scratch = GradientScratch::new();
                for sb in &p.sources {
                    let q = SourceQ {
                        alpha_s: &self.alpha[sb.member],
                        alpha_t: at,
                        s_inv: s_inv.as_ref(),
                        g_st: g.centre_row[sb.member],
                        g_ss: g.diagonal[sb.member],
                    };
                    source_gradient(&self.data, t, sb, &q, stack, &mut scratch, &mut acc);
                }
                Ok(acc.finish(self.kernel.lengthscales()))
            }
        }
    }

    /// Latent predictive mean and variance of the target member at the rows of `x_star`.
    pub fn predict(&self, x_star: MatRef<'_, f64>) -> Result<Prediction> {
        if x_star.ncols() != self.data.dims() {
            return Err(FleetError::DimensionMismatch {
                what: "test input dimensions".into(),
                expected: self.data.dims(),
                found: x_star.ncols(),
            });
        }
        gp_core::error::ensure_finite_matrix("test inputs", x_star)?;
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
            CoregMatrix::Arrowhead(h) => (h.diagonal.len(), h.centre_row.len()),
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

/// rhs_b −= g_ts · K_st[:, b] · z for every target sample b.
fn subtract_cross_dots(rhs: &mut [f64], k_st: &Mat<f64>, z: &[f64], g_ts: f64) {
    // Each dot product is one serial sum (as `dot`); four side by side keep the adder busy
    // instead of waiting on one chain.
    let nt = rhs.len();
    let mut b = 0;
    while b + 4 <= nt {
        let cols = [0, 1, 2, 3].map(|o| k_st.col_as_slice(b + o));
        let mut acc = [-0.0f64; 4];
        for (i, &zi) in z.iter().enumerate() {
            for o in 0..4 {
                acc[o] += cols[o][i] * zi;
            }
        }
        for o in 0..4 {
            rhs[b + o] -= g_ts * acc[o];
        }
        b += 4;
    }
    for b in b..nt {
        rhs[b] -= g_ts * dot(k_st.col_as_slice(b), z);
    }
}

/// α_s = z_s − D_s⁻¹ B_s α_t, into `alpha_s` (B_s α_t built in `sb.w`).
fn source_alpha(sb: &mut SourceBlock, alpha_t: &[f64], g_ts: f64, alpha_s: &mut [f64]) {
    // Each row of B_s α_t is a sum over the target's samples in order (as an iterator sum,
    // from −0), accumulated column by column for contiguous reads.
    let w = sb.w.col_as_slice_mut(0);
    w.fill(-0.0);
    for (b, &ab) in alpha_t.iter().enumerate() {
        for (wa, &k) in w.iter_mut().zip(sb.k_st.col_as_slice(b)) {
            *wa += k * ab;
        }
    }
    for wa in w.iter_mut() {
        *wa *= g_ts;
    }
    llt_solve(&sb.l, &mut sb.w);
    for ((a, z), c) in alpha_s
        .iter_mut()
        .zip(sb.z.col_as_slice(0))
        .zip(sb.w.col_as_slice(0))
    {
        *a = z - c;
    }
}

/// The target's block of the gradient; returns S⁻¹ (dense symmetric) for the sources' blocks.
fn target_gradient(
    data: &FleetData,
    t: usize,
    p: &BlockParts,
    alpha_t: &[f64],
    g_tt: f64,
    stack: &mut MemStack,
    acc: &mut Accumulator,
) -> Mat<f64> {
    let s_inv = llt_inverse(&p.schur, stack);
    let q_tt = QBlock {
        alpha_a: alpha_t,
        alpha_b: alpha_t,
        c_inv: s_inv.as_ref(),
        sign: 1.0,
    };
    let xt = data.x(t);
    acc.add_block(t, t, &q_tt, KBlock::Lower(&p.k_tt), xt, xt, g_tt);
    s_inv
}

/// What one source's gradient blocks need besides its own matrices.
struct SourceQ<'a> {
    alpha_s: &'a [f64],
    alpha_t: &'a [f64],
    s_inv: MatRef<'a, f64>,
    g_st: f64,
    g_ss: f64,
}

/// E_s, F_s and [C⁻¹]_ss of the last source size seen (reused while sizes repeat).
struct GradientScratch {
    e: Mat<f64>,
    f: Mat<f64>,
    c_ss: Mat<f64>,
}

impl GradientScratch {
    fn new() -> Self {
        Self {
            e: Mat::zeros(0, 0),
            f: Mat::zeros(0, 0),
            c_ss: Mat::zeros(0, 0),
        }
    }
}

/// One source's (s,t) and (s,s) gradient blocks.
fn source_gradient(
    data: &FleetData,
    t: usize,
    sb: &SourceBlock,
    q: &SourceQ<'_>,
    stack: &mut MemStack,
    scratch: &mut GradientScratch,
    acc: &mut Accumulator,
) {
    let (ns, nt) = sb.k_st.shape();
    if scratch.c_ss.nrows() != ns || scratch.e.ncols() != nt {
        *scratch = GradientScratch {
            e: Mat::zeros(ns, nt),
            f: Mat::zeros(ns, nt),
            c_ss: Mat::zeros(ns, ns),
        };
    }
    let GradientScratch { e, f, c_ss } = scratch;
    // E_s = D_s⁻¹ B_s = L_s⁻ᵀ V_s; F_s = E_s S⁻¹ = −[C⁻¹]_st.
    e.copy_from(&sb.v);
    solve_upper_triangular_in_place(sb.l.transpose(), e.as_mut(), Par::Seq);
    matmul(
        f.as_mut(),
        Accum::Replace,
        e.as_ref(),
        q.s_inv,
        1.0,
        Par::Seq,
    );
    // [C⁻¹]_ss = D_s⁻¹ + F_s E_sᵀ; the gradient reads its lower triangle only, and the strictly
    // upper part of the buffer is scratch.
    llt_inverse_lower(&sb.l, c_ss, stack);
    matmul(
        c_ss.as_mut(),
        Accum::Add,
        f.as_ref(),
        e.transpose(),
        1.0,
        Par::Seq,
    );
    let (s, xs, xt) = (sb.member, data.x(sb.member), data.x(t));
    // [C⁻¹]_st = −F_s.
    let q_st = QBlock {
        alpha_a: q.alpha_s,
        alpha_b: q.alpha_t,
        c_inv: f.as_ref(),
        sign: -1.0,
    };
    acc.add_block(s, t, &q_st, KBlock::Full(sb.k_st.as_ref()), xs, xt, q.g_st);
    let q_ss = QBlock {
        alpha_a: q.alpha_s,
        alpha_b: q.alpha_s,
        c_inv: c_ss.as_ref(),
        sign: 1.0,
    };
    acc.add_block(s, s, &q_ss, KBlock::Lower(&sb.k_ss), xs, xs, q.g_ss);
}

/// The lower triangle of factor · K + shift · I into `dst`, for K a packed lower triangle (the
/// strictly upper part of `dst` is left alone).
fn scale_lower_into(dst: &mut Mat<f64>, packed: &[f64], factor: f64, shift: f64) {
    let n = dst.nrows();
    for j in 0..n {
        let (s, d) = (&packed[packed_column(n, j)], dst.col_as_slice_mut(j));
        for (dv, sv) in d[j..].iter_mut().zip(s) {
            *dv = sv * factor;
        }
        d[j] += shift;
    }
}

/// The unit SE block of a gradient block: a (view of a) full matrix, or a diagonal block's
/// packed lower triangle.
#[derive(Clone, Copy)]
enum KBlock<'a> {
    Full(MatRef<'a, f64>),
    Lower(&'a [f64]),
}

/// A block of Q = ααᵀ − C⁻¹, given by its α pieces and the block of C⁻¹ (times `sign`).
struct QBlock<'a> {
    alpha_a: &'a [f64],
    alpha_b: &'a [f64],
    c_inv: MatRef<'a, f64>,
    sign: f64,
}

/// A column of a column-major matrix (or column-major view) as a slice.
fn contiguous(c: faer::ColRef<'_, f64>) -> &[f64] {
    c.try_as_col_major()
        .expect("matrices of this crate are column-major")
        .as_slice()
}

/// One block of the gradient: Q, K and the two members' inputs.
struct BlockInputs<'a> {
    q: &'a QBlock<'a>,
    k: KBlock<'a>,
    xa: MatRef<'a, f64>,
    xb: MatRef<'a, f64>,
    diagonal: bool,
}

impl BlockInputs<'_> {
    /// Column j of C⁻¹ and of K from the first row read: diagonal blocks use their lower
    /// triangle (rows i ≥ j) only and count off-diagonal entries twice.
    #[inline(always)]
    fn column(&self, j: usize) -> (usize, &[f64], &[f64]) {
        let start = if self.diagonal { j } else { 0 };
        let c_col = &contiguous(self.q.c_inv.col(j))[start..];
        let k_col = match self.k {
            KBlock::Full(k) => &contiguous(k.col(j))[start..],
            // Column j of a packed triangle starts at row j (= start).
            KBlock::Lower(packed) => &packed[packed_column(self.xa.nrows(), j)],
        };
        (start, c_col, k_col)
    }

    /// Adds column j's share of T (its sum `col` of Q ∘ K, first entry `first`) and of tr Q,
    /// and returns the weight of the column's length-scale sums.
    #[inline(always)]
    fn count(
        &self,
        col: f64,
        first: f64,
        ab: f64,
        c_col: &[f64],
        alpha_a: &[f64],
        t_sum: &mut f64,
        trace_q: &mut f64,
    ) -> f64 {
        if self.diagonal {
            *t_sum += 2.0 * col - first;
            *trace_q += alpha_a[0] * ab - self.q.sign * c_col[0];
            2.0
        } else {
            *t_sum += col;
            1.0
        }
    }
}

/// Accumulates T[a,b] and the length-scale sums block by block.
struct Accumulator {
    block_sums: BlockSums,
    ls_sums: Vec<f64>,
    trace_q: f64,
    /// Scratch: one column of Q ∘ K, and the per-dimension sums of one block.
    qk: Vec<f64>,
    r_sum: Vec<f64>,
}

impl Accumulator {
    /// For blocks of at most `max_rows` rows.
    fn new(block_sums: BlockSums, dims: usize, max_rows: usize) -> Self {
        Self {
            block_sums,
            ls_sums: vec![0.0; dims],
            trace_q: 0.0,
            qk: vec![0.0; max_rows],
            r_sum: vec![0.0; dims],
        }
    }

    /// Adds the block (a, b) with a ≥ b (a == b: a symmetric diagonal block). `q`, `k` are the
    /// blocks of Q and the unit SE Gram matrix, `xa`, `xb` the inputs of the two members.
    fn add_block(
        &mut self,
        a: usize,
        b: usize,
        q: &QBlock<'_>,
        k: KBlock<'_>,
        xa: MatRef<'_, f64>,
        xb: MatRef<'_, f64>,
        g_ab: f64,
    ) {
        let diagonal = a == b;
        let block = BlockInputs {
            q,
            k,
            xa,
            xb,
            diagonal,
        };
        let t_sum = self.separate_columns(&block);
        self.block_sums.add(a, b, t_sum);
        let mult = if diagonal { 1.0 } else { 2.0 };
        for d in 0..self.ls_sums.len() {
            self.ls_sums[d] += mult * g_ab * self.r_sum[d];
        }
    }

    /// Column by column: T's share of the block (returned), the trace of Q (diagonal blocks) and
    /// the per-dimension sums into `r_sum` (a column of Q ∘ K, then one pass per dimension).
    fn separate_columns(&mut self, blk: &BlockInputs<'_>) -> f64 {
        let (na, nb, q) = (blk.xa.nrows(), blk.xb.nrows(), blk.q);
        let dims = self.ls_sums.len();
        let mut t_sum = 0.0;
        let r_sum = &mut self.r_sum[..];
        r_sum.fill(0.0);
        let qk = &mut self.qk[..na];
        let trace_q = &mut self.trace_q;
        gp_core::simd::dispatch_wide(
            #[inline(always)]
            || {
                for j in 0..nb {
                    let (start, c_col, k_col) = blk.column(j);
                    let ab = q.alpha_b[j];
                    let alpha_a = &q.alpha_a[start..];
                    let qk = &mut qk[start..];
                    let col = gp_core::reduce::q_times_k(qk, alpha_a, ab, q.sign, c_col, k_col);
                    let mult = blk.count(col, qk[0], ab, c_col, alpha_a, &mut t_sum, trace_q);
                    for d in 0..dims {
                        let xcol = &contiguous(blk.xa.col(d))[start..];
                        let s = gp_core::reduce::weighted_sq_dev(qk, xcol, blk.xb[(j, d)]);
                        r_sum[d] += mult * s;
                    }
                }
            },
        );
        t_sum
    }

    fn finish(self, lengthscales: &[f64]) -> GradientParts {
        GradientParts {
            block_sums: self.block_sums,
            lengthscales: self
                .ls_sums
                .iter()
                .zip(lengthscales)
                .map(|(s, l)| 0.5 * s / (l * l * l))
                .collect(),
            noise_variance: 0.5 * self.trace_q,
        }
    }
}
