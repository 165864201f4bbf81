//! Factorising the covariance of a coregionalized GP: dense, or arrowhead blocks.
//!
//! C[(a,i), (b,j)] = G[a,b] k_SE(x_ai, x_bj) + σ² δ. Both solvers give the log marginal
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
//! needed: cost O(Σ_s N_s³ + N_t Σ_s N_s² + N_t² Σ_s N_s + N_t³), linear in the fleet size.
//!
//! Jitter: both solvers run the same policy on the whole matrix (C + jI with j from
//! [`gp_core::JitterPolicy::candidates`] of mean(diag C)); the block solver adds the same j to A and
//! every D_s, which is exactly C + jI. So the two agree whenever they both succeed, and they
//! succeed together up to round-off.

use std::sync::Arc;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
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

/// The gradient pieces of a factorised coregionalized GP.
#[derive(Debug, Clone, PartialEq)]
pub struct GradientParts {
    /// T[a,b] = Σ_{i∈a, j∈b} Q_ij K_ij for every ordered pair of members (symmetric; entries
    /// between uncoupled sources are left at 0 by the block solver, where ∂G is 0 too).
    pub block_sums: Mat<f64>,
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
    g: Mat<f64>,
    kernel: SquaredExponential,
    noise: f64,
    jitter: f64,
    log_det: f64,
    /// α = C⁻¹y, split per member.
    alpha: Vec<Vec<f64>>,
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

#[derive(Debug, Clone)]
struct BlockParts {
    /// Unit-variance SE blocks: K_tt, and per member K_st (N_s × N_t), K_ss. K_tt and K_ss hold
    /// their lower triangles only (strictly upper part zero).
    k_tt: Mat<f64>,
    k_st: Vec<Option<Mat<f64>>>,
    k_ss: Vec<Option<Mat<f64>>>,
    /// Per source: Cholesky of D_s and V_s = L_s⁻¹ B_s.
    d: Vec<Option<CholeskyFactor>>,
    v: Vec<Option<Mat<f64>>>,
    /// Cholesky of the Schur complement S.
    schur: CholeskyFactor,
}

fn ln_2pi() -> f64 {
    (2.0 * std::f64::consts::PI).ln()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn mean_diag(data: &FleetData, g: MatRef<'_, f64>, noise: f64) -> f64 {
    let n = data.total_samples() as f64;
    (0..data.members())
        .map(|m| data.n_samples(m) as f64 * g[(m, m)])
        .sum::<f64>()
        / n
        + noise
}

impl CoregFactor {
    /// Factorises C for `data` with coregionalization matrix `g` (M × M, symmetric PSD), unit
    /// SE length scales `lengthscales` and noise variance `noise`.
    pub fn new(
        data: Arc<FleetData>,
        target: usize,
        g: Mat<f64>,
        lengthscales: &[f64],
        noise: f64,
        solver: SolverKind,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        let m = data.members();
        if target >= m {
            return Err(FleetError::TargetOutOfRange { target, members: m });
        }
        if data.n_samples(target) == 0 {
            return Err(FleetError::EmptyTarget { target });
        }
        if g.nrows() != m || g.ncols() != m {
            return Err(FleetError::DimensionMismatch {
                what: "coregionalization matrix against members".into(),
                expected: m,
                found: g.nrows(),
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
        match solver {
            SolverKind::Dense => Self::dense(data, target, g, kernel, noise, jitter),
            SolverKind::Block => {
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
                Self::block(data, target, g, kernel, noise, jitter)
            }
        }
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
        let alpha = (0..m)
            .map(|a| alpha_all[offsets[a]..offsets[a + 1]].to_vec())
            .collect();
        Ok(Self {
            log_det: factor.log_det(),
            jitter: factor.jitter(),
            data,
            target,
            g,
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

    fn block(
        data: Arc<FleetData>,
        target: usize,
        g: Mat<f64>,
        kernel: SquaredExponential,
        noise: f64,
        jitter: &JitterPolicy,
    ) -> Result<Self> {
        let m = data.members();
        let t = target;
        let xt = data.x(t);
        let nt = xt.nrows();
        // Lower triangles only: the factorisations and the gradient read no more.
        let k_tt = kernel.gram_lower_unchecked(xt)?;
        let mut k_st = vec![None; m];
        let mut k_ss = vec![None; m];
        for s in (0..m).filter(|&s| s != t && data.n_samples(s) > 0) {
            k_st[s] = Some(kernel.cross_unchecked(data.x(s), xt)?);
            k_ss[s] = Some(kernel.gram_lower_unchecked(data.x(s))?);
        }

        let md = mean_diag(&data, g.as_ref(), noise);
        let mut last = 0.0;
        let mut found = None;
        'candidates: for j in jitter.candidates(md) {
            last = j;
            let mut d = vec![None; m];
            let mut v = vec![None; m];
            let mut schur = k_tt.clone();
            scale_in_place(&mut schur, g[(t, t)]);
            add_to_diagonal(&mut schur, noise + j);
            for s in 0..m {
                let (Some(kst), Some(kss)) = (&k_st[s], &k_ss[s]) else {
                    continue;
                };
                let (gss, gts) = (g[(s, s)], g[(t, s)]);
                let mut ds = kss.clone();
                scale_in_place(&mut ds, gss);
                add_to_diagonal(&mut ds, noise + j);
                let Some(fs) = CholeskyFactor::try_exact(ds.as_ref()) else {
                    continue 'candidates;
                };
                let mut vs = kst.clone();
                scale_in_place(&mut vs, gts);
                fs.solve_lower_in_place(vs.as_mut());
                matmul(
                    schur.as_mut(),
                    Accum::Add,
                    vs.transpose(),
                    vs.as_ref(),
                    -1.0,
                    Par::Seq,
                );
                d[s] = Some(fs);
                v[s] = Some(vs);
            }
            let Some(fs) = CholeskyFactor::try_exact(schur.as_ref()) else {
                continue;
            };
            found = Some((d, v, fs.with_jitter(j), j));
            break;
        }
        let Some((d, v, schur, j)) = found else {
            return Err(jitter.failure(data.total_samples(), last).into());
        };

        // α = C⁻¹ y by block elimination: z_s = D_s⁻¹ y_s, α_t = S⁻¹ (y_t − Σ B_sᵀ z_s),
        // α_s = z_s − D_s⁻¹ B_s α_t.
        let mut rhs_t = data.y(t).to_vec();
        let mut z = vec![Vec::new(); m];
        for s in 0..m {
            if let (Some(ds), Some(kst)) = (&d[s], &k_st[s]) {
                let zs = ds.solve_vec(data.y(s));
                let gts = g[(t, s)];
                for b in 0..nt {
                    rhs_t[b] -= gts * dot(kst.col_as_slice(b), &zs);
                }
                z[s] = zs;
            }
        }
        let alpha_t = schur.solve_vec(&rhs_t);
        let mut alpha = vec![Vec::new(); m];
        for s in 0..m {
            if let (Some(ds), Some(kst)) = (&d[s], &k_st[s]) {
                let gts = g[(t, s)];
                let b_alpha: Vec<f64> = (0..kst.nrows())
                    .map(|a| gts * (0..nt).map(|b| kst[(a, b)] * alpha_t[b]).sum::<f64>())
                    .collect();
                let corr = ds.solve_vec(&b_alpha);
                alpha[s] = z[s].iter().zip(&corr).map(|(a, b)| a - b).collect();
            }
        }
        alpha[t] = alpha_t;
        let log_det =
            schur.log_det() + d.iter().flatten().map(CholeskyFactor::log_det).sum::<f64>();
        Ok(Self {
            data,
            target,
            g,
            kernel,
            noise,
            jitter: j,
            log_det,
            alpha,
            inner: Inner::Block(Box::new(BlockParts {
                k_tt,
                k_st,
                k_ss,
                d,
                v,
                schur,
            })),
        })
    }

    /// The data the factor was built on.
    pub fn data(&self) -> &Arc<FleetData> {
        &self.data
    }

    /// The coregionalization matrix.
    pub fn g(&self) -> MatRef<'_, f64> {
        self.g.as_ref()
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
        let quad: f64 = (0..self.data.members())
            .map(|m| dot(self.data.y(m), &self.alpha[m]))
            .sum();
        let n = self.data.total_samples() as f64;
        -0.5 * quad - 0.5 * self.log_det - 0.5 * n * ln_2pi()
    }

    /// The gradient pieces (needs the relevant blocks of C⁻¹: an O(N³)-per-block step).
    pub fn gradient_parts(&self) -> GradientParts {
        let m = self.data.members();
        let dims = self.data.dims();
        let mut acc = Accumulator::new(m, dims);
        match &self.inner {
            Inner::Dense {
                offsets,
                stacked_x,
                k,
                factor,
            } => {
                let c_inv = factor.inverse();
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
                        acc.add_block(a, b, &q, kb, xa, xb, self.g[(a, b)]);
                    }
                }
            }
            Inner::Block(p) => self.block_gradient(p, &mut acc),
        }
        acc.finish(self.kernel.lengthscales())
    }

    fn block_gradient(&self, p: &BlockParts, acc: &mut Accumulator) {
        let m = self.data.members();
        let t = self.target;
        let nt = self.data.n_samples(t);
        let s_inv = p.schur.inverse();
        let at = &self.alpha[t];
        let xt = self.data.x(t);
        let q_tt = QBlock {
            alpha_a: at,
            alpha_b: at,
            c_inv: s_inv.as_ref(),
            sign: 1.0,
        };
        acc.add_block(t, t, &q_tt, p.k_tt.as_ref(), xt, xt, self.g[(t, t)]);
        for s in 0..m {
            let (Some(ds), Some(vs), Some(kst), Some(kss)) =
                (&p.d[s], &p.v[s], &p.k_st[s], &p.k_ss[s])
            else {
                continue;
            };
            let ns = kss.nrows();
            // E_s = D_s⁻¹ B_s = L_s⁻ᵀ V_s; F_s = E_s S⁻¹ = −[C⁻¹]_st.
            let mut e = vs.clone();
            ds.solve_lower_transpose_in_place(e.as_mut());
            let mut f = Mat::<f64>::zeros(ns, nt);
            matmul(
                f.as_mut(),
                Accum::Replace,
                e.as_ref(),
                s_inv.as_ref(),
                1.0,
                Par::Seq,
            );
            // [C⁻¹]_ss = D_s⁻¹ + F_s E_sᵀ.
            let mut c_ss = ds.inverse();
            matmul(
                c_ss.as_mut(),
                Accum::Add,
                f.as_ref(),
                e.transpose(),
                1.0,
                Par::Seq,
            );
            let a_s = &self.alpha[s];
            let xs = self.data.x(s);
            // [C⁻¹]_st = −F_s.
            let q_st = QBlock {
                alpha_a: a_s,
                alpha_b: at,
                c_inv: f.as_ref(),
                sign: -1.0,
            };
            acc.add_block(s, t, &q_st, kst.as_ref(), xs, xt, self.g[(s, t)]);
            let q_ss = QBlock {
                alpha_a: a_s,
                alpha_b: a_s,
                c_inv: c_ss.as_ref(),
                sign: 1.0,
            };
            acc.add_block(s, s, &q_ss, kss.as_ref(), xs, xs, self.g[(s, s)]);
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
        let g_tt = self.g[(t, t)];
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
                    let gta = self.g[(t, a)];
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
                for s in 0..self.data.members() {
                    let (Some(ds), Some(vs)) = (&p.d[s], &p.v[s]) else {
                        continue;
                    };
                    let gts = self.g[(t, s)];
                    let mut ks = self.kernel.cross_unchecked(self.data.x(s), x_star)?;
                    for j in 0..ms {
                        for v in ks.col_as_slice_mut(j) {
                            *v *= gts;
                        }
                        mean[j] += dot(ks.col_as_slice(j), &self.alpha[s]);
                    }
                    ds.solve_lower_in_place(ks.as_mut());
                    for j in 0..ms {
                        let c = ks.col_as_slice(j);
                        variance[j] -= dot(c, c);
                    }
                    matmul(
                        u.as_mut(),
                        Accum::Add,
                        vs.transpose(),
                        ks.as_ref(),
                        -1.0,
                        Par::Seq,
                    );
                }
                p.schur.solve_lower_in_place(u.as_mut());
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

fn scale_in_place(m: &mut Mat<f64>, factor: f64) {
    for j in 0..m.ncols() {
        for v in m.col_as_slice_mut(j) {
            *v *= factor;
        }
    }
}

fn add_to_diagonal(m: &mut Mat<f64>, value: f64) {
    for i in 0..m.nrows().min(m.ncols()) {
        m[(i, i)] += value;
    }
}

/// Accumulates T[a,b] and the length-scale sums block by block.
struct Accumulator {
    block_sums: Mat<f64>,
    ls_sums: Vec<f64>,
    trace_q: f64,
}

impl Accumulator {
    fn new(members: usize, dims: usize) -> Self {
        Self {
            block_sums: Mat::zeros(members, members),
            ls_sums: vec![0.0; dims],
            trace_q: 0.0,
        }
    }

    /// Adds the block (a, b) with a ≥ b (a == b: a symmetric diagonal block). `q`, `k` are the
    /// blocks of Q and the unit SE Gram matrix, `xa`, `xb` the inputs of the two members.
    fn add_block(
        &mut self,
        a: usize,
        b: usize,
        q: &QBlock<'_>,
        k: MatRef<'_, f64>,
        xa: MatRef<'_, f64>,
        xb: MatRef<'_, f64>,
        g_ab: f64,
    ) {
        let (na, nb) = (k.nrows(), k.ncols());
        let dims = self.ls_sums.len();
        let diagonal = a == b;
        let mut t_sum = 0.0;
        let mut r_sum = vec![0.0; dims];
        let xa_cols: Vec<Vec<f64>> = (0..dims)
            .map(|d| (0..na).map(|i| xa[(i, d)]).collect())
            .collect();
        let mut qk = vec![0.0; na];
        let sign = q.sign;
        gp_core::simd::dispatch(
            #[inline(always)]
            || {
                for j in 0..nb {
                    // Diagonal blocks: the lower triangle (i ≥ j) only, off-diagonal entries count twice.
                    let start = if diagonal { j } else { 0 };
                    let ab = q.alpha_b[j];
                    let c_col = &contiguous(q.c_inv.col(j))[start..];
                    let k_col = &contiguous(k.col(j))[start..];
                    let alpha_a = &q.alpha_a[start..];
                    let qk = &mut qk[start..];
                    let col = gp_core::reduce::q_times_k(qk, alpha_a, ab, sign, c_col, k_col);
                    let mult = if diagonal {
                        t_sum += 2.0 * col - qk[0];
                        self.trace_q += alpha_a[0] * ab - sign * c_col[0];
                        2.0
                    } else {
                        t_sum += col;
                        1.0
                    };
                    for (d, xcol) in xa_cols.iter().enumerate() {
                        let xj = xb[(j, d)];
                        let s = gp_core::reduce::weighted_sq_dev(qk, &xcol[start..], xj);
                        r_sum[d] += mult * s;
                    }
                }
            },
        );
        if diagonal {
            self.block_sums[(a, a)] += t_sum;
            for d in 0..dims {
                self.ls_sums[d] += g_ab * r_sum[d];
            }
        } else {
            self.block_sums[(a, b)] += t_sum;
            self.block_sums[(b, a)] += t_sum;
            for d in 0..dims {
                self.ls_sums[d] += 2.0 * g_ab * r_sum[d];
            }
        }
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
