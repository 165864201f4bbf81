//! The collapsed sparse bound (VFE, Titsias 2009) and FITC (Snelson & Ghahramani 2006) of a
//! coregionalized SE GP, with its analytic gradient: the engine of [`crate::SparseGp`] (one
//! output, G = [s²]) and of fleet-coreg's sparse fleet model (G the fleet matrix).
//!
//! Member a's latent function has covariance G_ab k(x, x') with the unit SE kernel k. The
//! inducing inputs Z (m of them) are shared by every member; u_a = f_a(Z), whitened as
//! v_a = L⁻¹ u_a with K_ZZ = L Lᵀ, has the prior v ~ N(0, G ⊗ I_m). With V_a = L⁻¹ K_{Z,X_a}:
//!
//! ```text
//! Σ   = Vᵀ (G ⊗ I) V + Λ,           V = blockdiag(V_a),  Λ = diag(λ)
//! λ_ai = σ_a²                        (VFE)    or σ_a² + G_aa (1 − q_ai)   (FITC),  q_ai = ‖V_a e_i‖²
//! 𝒫   = G⁻¹ ⊗ I + blockdiag(A_a),   A_a = V_a Λ_a⁻¹ V_aᵀ,   β_a = V_a Λ_a⁻¹ y_a,  μ = 𝒫⁻¹ β
//! log|Σ| = Σ log λ + m log|G| + log|𝒫|,   yᵀΣ⁻¹y = yᵀΛ⁻¹y − βᵀμ
//! F = −½ yᵀΣ⁻¹y − ½ log|Σ| − (N/2) log 2π  [− Σ_a G_aa/(2σ_a²) Σ_i (1 − q_ai)  for VFE]
//! ```
//!
//! Gradient (docs/derivations.md §10): with α = Σ⁻¹y, W = ααᵀ − Σ⁻¹ and ν = (G⁻¹ ⊗ I) μ,
//! ∂F₀/∂V_a = μ_a α_aᵀ − [𝒫⁻¹]_aa V_a Λ_a⁻¹, ∂F₀/∂G_ab = ½ (ν_a·ν_b − m G⁻¹_ab + (G⁻¹ τ G⁻¹)_ab)
//! with τ_cd = tr [𝒫⁻¹]_cd, and ∂F₀/∂λ_ai = ½ W_ii. V reaches K through V = L⁻¹K:
//! ∂F/∂K_{Z,X_a} = L⁻ᵀ ∂F/∂V_a, ∂F/∂K_ZZ = −½ L⁻ᵀ (Σ_a ∂F/∂V_a V_aᵀ) L⁻¹.
//!
//! Nothing of size N × N is formed: each member's data is visited in chunks of 1,024 columns,
//! twice (bound, then gradient). The chunks of a pass run in parallel (rayon) and their shares
//! are summed in chunk order, so the numbers are the same on any number of threads; memory is
//! O(M²m² + w·m·(m + chunk)) with w = 16 chunks in flight. Per row, VFE's passes cost m²
//! multiply-adds for V = L⁻¹K and m² for the lower half of V Vᵀ (the bound), and 2m² for Q K
//! (the gradient); FITC's cost 8m².

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Mat, MatRef, Par};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cholesky::{CholeskyFactor, JitterPolicy};
use crate::error::{GpError, Result, ensure_finite, ensure_finite_matrix};
use crate::kernel::SquaredExponential;
use crate::regression::LN_2PI;

/// Which sparse approximation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SparseMethod {
    /// The collapsed variational bound of Titsias (2009) ("SGPR"): a lower bound on the exact
    /// log marginal likelihood.
    #[default]
    Vfe,
    /// Fully independent training conditional (Snelson & Ghahramani 2006): the exact likelihood
    /// of a model whose prior keeps the diagonal of K.
    Fitc,
}

/// Data columns per chunk: small beside the m × m matrices, wide enough for faer's
/// triangular solves and products to run at matrix-multiply speed.
const CHUNK: usize = 1024;

/// One member's data and noise.
#[derive(Debug, Clone, Copy)]
pub struct SparseMember<'a> {
    /// Inputs, one sample per row (may have no rows).
    pub x: MatRef<'a, f64>,
    /// Outputs.
    pub y: &'a [f64],
    /// Noise variance σ_a² (> 0).
    pub noise: f64,
}

/// What a coregionalized sparse bound is computed from.
#[derive(Debug, Clone, Copy)]
pub struct SparseProblem<'a> {
    /// Length scales of the unit-variance SE kernel.
    pub lengthscales: &'a [f64],
    /// Inducing inputs Z (m × D), shared by every member.
    pub z: MatRef<'a, f64>,
    /// The coregionalization matrix G (M × M, symmetric positive definite).
    pub g: MatRef<'a, f64>,
    /// Every member's data.
    pub members: &'a [SparseMember<'a>],
    /// VFE or FITC.
    pub method: SparseMethod,
    /// Jitter policy for K_ZZ.
    pub jitter: &'a JitterPolicy,
}

/// Gradient of a coregionalized sparse bound with respect to natural parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CoregSparseGradient {
    /// ∂F/∂l_d.
    pub lengthscales: Vec<f64>,
    /// ∂F/∂G_ab with the M² entries of G independent (symmetric).
    pub g: Mat<f64>,
    /// ∂F/∂σ_a² per member.
    pub noise: Vec<f64>,
    /// ∂F/∂Z (m × D).
    pub inducing: Mat<f64>,
}

/// A coregionalized sparse bound evaluated: its value, optionally its gradient, and what the
/// predictive distribution of any member needs.
#[derive(Debug, Clone)]
pub struct CoregSparseBound {
    /// The bound (VFE) or the FITC log likelihood.
    pub value: f64,
    /// The absolute jitter K_ZZ needed.
    pub jitter: f64,
    /// The gradient, when asked for.
    pub gradient: Option<CoregSparseGradient>,
    l: Mat<f64>,
    mu: Vec<f64>,
    g_diag: Vec<f64>,
    r: Mat<f64>,
    b_factor: CholeskyFactor,
}

fn fail(what: &str, expected: usize, found: usize) -> GpError {
    GpError::DimensionMismatch {
        what: what.to_string(),
        expected,
        found,
    }
}

fn check(p: &SparseProblem<'_>) -> Result<()> {
    let dims = p.lengthscales.len();
    SquaredExponential::unit(p.lengthscales.to_vec())?;
    let mm = p.members.len();
    if mm == 0 {
        return Err(GpError::InvalidConfig("a sparse GP needs a member".into()));
    }
    if p.g.nrows() != mm || p.g.ncols() != mm {
        return Err(fail("rows of G against members", mm, p.g.nrows()));
    }
    ensure_finite_matrix("G", p.g)?;
    if p.z.nrows() == 0 {
        return Err(GpError::EmptyTrainingSet {
            what: "the inducing inputs".into(),
        });
    }
    if p.z.ncols() != dims {
        return Err(fail(
            "inducing input dimensions against length scales",
            dims,
            p.z.ncols(),
        ));
    }
    ensure_finite_matrix("inducing inputs", p.z)?;
    for (a, mem) in p.members.iter().enumerate() {
        if mem.x.nrows() > 0 && mem.x.ncols() != dims {
            return Err(fail(
                &format!("input dimensions of member {a}"),
                dims,
                mem.x.ncols(),
            ));
        }
        if mem.y.len() != mem.x.nrows() {
            return Err(fail(
                &format!("outputs against inputs of member {a}"),
                mem.x.nrows(),
                mem.y.len(),
            ));
        }
        ensure_finite_matrix("training inputs", mem.x)?;
        ensure_finite("training targets", mem.y)?;
        if !(mem.noise.is_finite() && mem.noise > 0.0) {
            return Err(GpError::InvalidHyperparameter {
                name: format!("noise variance of member {a}"),
                value: mem.noise,
                reason: "a sparse approximation needs a strictly positive noise variance".into(),
            });
        }
    }
    p.jitter.validate()
}

/// The chunk of rows `r0..r0 + c` of `x`, transposed into the working buffers: K = k(Z, X_c)
/// in `k`, V = L⁻¹K in `v`, and q_i = ‖V e_i‖².
struct Chunk {
    k: Mat<f64>,
    v: Mat<f64>,
    q: Vec<f64>,
    /// The gradient pass's product with K or V.
    y: Mat<f64>,
}

impl Chunk {
    fn new() -> Self {
        Self {
            k: Mat::new(),
            v: Mat::new(),
            q: Vec::new(),
            y: Mat::new(),
        }
    }

    fn load(
        &mut self,
        kernel: &SquaredExponential,
        z: MatRef<'_, f64>,
        x: MatRef<'_, f64>,
        l: &Mat<f64>,
    ) {
        kernel.cross_into(z, x, &mut self.k);
        if self.v.nrows() == self.k.nrows() && self.v.ncols() == self.k.ncols() {
            self.v.copy_from(&self.k);
        } else {
            self.v = self.k.clone();
        }
        solve_lower_triangular_in_place(l.as_ref(), self.v.as_mut(), Par::Seq);
        self.q.clear();
        self.q.extend((0..x.nrows()).map(|i| {
            let c = self.v.col_as_slice(i);
            c.iter().map(|v| v * v).sum::<f64>()
        }));
    }
}

fn lambda(method: SparseMethod, noise: f64, g_aa: f64, q: f64) -> f64 {
    match method {
        SparseMethod::Vfe => noise,
        SparseMethod::Fitc => noise + g_aa * (1.0 - q),
    }
}

/// L⁻ᵀ X L⁻¹ for a symmetric X.
fn sandwich(l: &Mat<f64>, x: &Mat<f64>) -> Mat<f64> {
    let mut y = x.clone();
    solve_upper_triangular_in_place(l.as_ref().transpose(), y.as_mut(), Par::Seq);
    let mut yt = y.transpose().to_owned();
    solve_upper_triangular_in_place(l.as_ref().transpose(), yt.as_mut(), Par::Seq);
    let mut out = yt.transpose().to_owned();
    symmetrise(&mut out);
    out
}

fn symmetrise(x: &mut Mat<f64>) {
    for j in 0..x.ncols() {
        for i in 0..j {
            let v = 0.5 * (x[(i, j)] + x[(j, i)]);
            x[(i, j)] = v;
            x[(j, i)] = v;
        }
    }
}

/// Copies the lower triangle of a square matrix into its upper one.
fn fill_upper(x: &mut Mat<f64>) {
    for j in 0..x.ncols() {
        for i in 0..j {
            x[(i, j)] = x[(j, i)];
        }
    }
}

/// Chunks computed at once by [`over_chunks`]: bounds the partial results held in memory.
const WAVE: usize = 16;

/// Runs `part` on every chunk of `n` rows (`part(buffers, first row, rows)`), in parallel, and
/// hands the results to `fold` in chunk order: the sums are the same whatever the thread count.
fn over_chunks<P: Send>(
    n: usize,
    part: impl Fn(&mut Chunk, usize, usize) -> Result<P> + Sync,
    mut fold: impl FnMut(P),
) -> Result<()> {
    let starts: Vec<usize> = (0..n).step_by(CHUNK).collect();
    for wave in starts.chunks(WAVE) {
        let parts: Vec<Result<P>> = wave
            .par_iter()
            .map_init(Chunk::new, |chunk, &r0| part(chunk, r0, CHUNK.min(n - r0)))
            .collect();
        for part in parts {
            fold(part?);
        }
    }
    Ok(())
}

/// One chunk's share of pass 1: the lower triangle of its A_a, its β_a and scalars.
struct DataPart {
    a: Mat<f64>,
    beta: Vec<f64>,
    yy: f64,
    log_lambda: f64,
    trace: f64,
}

/// Rows `r0..r0 + c` of member `a`'s share of pass 1.
#[allow(clippy::too_many_arguments)]
fn data_part(
    p: &SparseProblem<'_>,
    kernel: &SquaredExponential,
    l: &Mat<f64>,
    a: usize,
    g_aa: f64,
    chunk: &mut Chunk,
    r0: usize,
    c: usize,
) -> Result<DataPart> {
    let mem = &p.members[a];
    let m = p.z.nrows();
    chunk.load(kernel, p.z, mem.x.subrows(r0, c), l);
    let mut part = DataPart {
        a: Mat::zeros(m, m),
        beta: vec![0.0; m],
        yy: 0.0,
        log_lambda: 0.0,
        trace: 0.0,
    };
    // VFE's λ is the member's noise for every row: A = V Vᵀ/σ² straight from V. FITC's λ
    // varies by row, so its columns are scaled by λ^(−1/2) first.
    let mut scaled = (p.method == SparseMethod::Fitc).then(|| chunk.v.clone());
    for i in 0..c {
        let lam = lambda(p.method, mem.noise, g_aa, chunk.q[i]);
        if !(lam.is_finite() && lam > 0.0) {
            return Err(GpError::InvalidHyperparameter {
                name: format!("FITC variance of sample {} of member {a}", r0 + i),
                value: lam,
                reason: "must be finite and positive".into(),
            });
        }
        let yi = mem.y[r0 + i];
        part.yy += yi * yi / lam;
        part.log_lambda += lam.ln();
        part.trace += 1.0 - chunk.q[i];
        for (b, &vk) in part.beta.iter_mut().zip(chunk.v.col_as_slice(i)) {
            *b += vk * yi / lam;
        }
        if let Some(sc) = scaled.as_mut() {
            let s = 1.0 / lam.sqrt();
            for v in sc.col_as_slice_mut(i) {
                *v *= s;
            }
        }
    }
    let (v, alpha) = match &scaled {
        Some(sc) => (sc.as_ref(), 1.0),
        None => (chunk.v.as_ref(), 1.0 / mem.noise),
    };
    triangular::matmul(
        part.a.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Replace,
        v,
        BlockStructure::Rectangular,
        v.transpose(),
        BlockStructure::Rectangular,
        alpha,
        Par::Seq,
    );
    Ok(part)
}

/// Evaluates the sparse bound of `p`, with its gradient when `gradient`.
pub fn coreg_sparse_bound(p: &SparseProblem<'_>, gradient: bool) -> Result<CoregSparseBound> {
    check(p)?;
    let kernel = SquaredExponential::unit(p.lengthscales.to_vec())?;
    let (m, mm) = (p.z.nrows(), p.members.len());
    let kzz = kernel.gram_unchecked(p.z)?;
    let kzz_factor = CholeskyFactor::new(kzz.as_ref(), p.jitter)?;
    let l = kzz_factor.l().to_owned();

    // G = R Rᵀ (M × M): the inducing variables are whitened through R as well, so that the
    // matrix factorised below is I + (Rᵀ ⊗ I) 𝒜 (R ⊗ I) ≥ I and G⁻¹ is never formed.
    let r = CholeskyFactor::new(p.g, &JitterPolicy::none())?
        .l()
        .to_owned();
    let g_diag: Vec<f64> = (0..mm).map(|a| p.g[(a, a)]).collect();

    // Pass 1: A_a, β_a and the scalars, chunk by chunk in parallel, summed in chunk order.
    let mut a_blocks: Vec<Mat<f64>> = Vec::with_capacity(mm);
    let mut beta = vec![0.0; mm * m];
    let (mut yy, mut log_lambda, mut n_total) = (0.0, 0.0, 0usize);
    let mut trace = vec![0.0; mm];
    for (a, mem) in p.members.iter().enumerate() {
        let mut aa = Mat::<f64>::zeros(m, m);
        n_total += mem.x.nrows();
        let beta_a = &mut beta[a * m..(a + 1) * m];
        over_chunks(
            mem.x.nrows(),
            |chunk, r0, c| data_part(p, &kernel, &l, a, g_diag[a], chunk, r0, c),
            |part| {
                for j in 0..m {
                    for i in j..m {
                        aa[(i, j)] += part.a[(i, j)];
                    }
                }
                for (b, v) in beta_a.iter_mut().zip(&part.beta) {
                    *b += v;
                }
                yy += part.yy;
                log_lambda += part.log_lambda;
                trace[a] += part.trace;
            },
        )?;
        fill_upper(&mut aa);
        a_blocks.push(aa);
    }

    // 𝓑 = I + (Rᵀ ⊗ I) 𝒜 (R ⊗ I): block (c, e) = δ_ce I + Σ_a R_ac R_ae A_a.
    let big = mm * m;
    let mut bm = Mat::<f64>::identity(big, big);
    for c in 0..mm {
        for e in 0..=c {
            for a in c.max(e)..mm {
                let w = r[(a, c)] * r[(a, e)];
                if w == 0.0 {
                    continue;
                }
                for j in 0..m {
                    for i in 0..m {
                        bm[(c * m + i, e * m + j)] += w * a_blocks[a][(i, j)];
                    }
                }
            }
        }
    }
    // 𝓑 ≥ I in exact arithmetic, but at small noise variances its entries grow like 1/σ² and
    // rounding can make its factorisation fail the pivot rule: the K_ZZ jitter policy retries
    // with jitter there too (a factorisation that succeeds without it is unchanged).
    let b_factor = CholeskyFactor::new(bm.as_ref(), p.jitter)?;
    drop(bm);
    let mut beta_w = vec![0.0; big];
    for c in 0..mm {
        for a in c..mm {
            for k in 0..m {
                beta_w[c * m + k] += r[(a, c)] * beta[a * m + k];
            }
        }
    }
    let mu_w = b_factor.solve_vec(&beta_w);
    let beta_mu: f64 = beta_w.iter().zip(&mu_w).map(|(b, u)| b * u).sum();
    // μ_a = Σ_c R_ac μ̃_c: the posterior mean of the whitened inducing variables v_a.
    let mut mu = vec![0.0; big];
    for a in 0..mm {
        for c in 0..=a {
            for k in 0..m {
                mu[a * m + k] += r[(a, c)] * mu_w[c * m + k];
            }
        }
    }
    let log_det = log_lambda + b_factor.log_det();
    let mut value = -0.5 * (yy - beta_mu) - 0.5 * log_det - 0.5 * n_total as f64 * LN_2PI;
    if p.method == SparseMethod::Vfe {
        for (a, mem) in p.members.iter().enumerate() {
            value -= 0.5 * g_diag[a] * trace[a] / mem.noise;
        }
    }
    if !value.is_finite() {
        return Err(GpError::NumericallySingular {
            size: big,
            quadratic_form: yy - beta_mu,
        });
    }

    let gradient = if gradient {
        Some(bound_gradient(
            p, &kernel, &kzz, &l, &r, &g_diag, &b_factor, &mu, &beta, &a_blocks, &trace,
        )?)
    } else {
        None
    };
    Ok(CoregSparseBound {
        value,
        jitter: kzz_factor.jitter(),
        gradient,
        l,
        mu,
        g_diag,
        r,
        b_factor,
    })
}

#[allow(clippy::too_many_arguments)]
fn bound_gradient(
    p: &SparseProblem<'_>,
    kernel: &SquaredExponential,
    kzz: &Mat<f64>,
    l: &Mat<f64>,
    r: &Mat<f64>,
    g_diag: &[f64],
    b_factor: &CholeskyFactor,
    mu: &[f64],
    beta: &[f64],
    a_blocks: &[Mat<f64>],
    trace: &[f64],
) -> Result<CoregSparseGradient> {
    let (m, mm, dims) = (p.z.nrows(), p.members.len(), p.lengthscales.len());
    let b_inv = b_factor.inverse()?;
    // [𝒫⁻¹]_ab = Σ_{c,e} R_ac R_be [𝓑⁻¹]_ce: the posterior covariance of (v_a, v_b).
    let cov_block = |a: usize, b: usize| {
        let mut out = Mat::<f64>::zeros(m, m);
        for c in 0..=a {
            for e in 0..=b {
                let w = r[(a, c)] * r[(b, e)];
                if w == 0.0 {
                    continue;
                }
                let blk = b_inv.as_ref().submatrix(c * m, e * m, m, m);
                for j in 0..m {
                    for i in 0..m {
                        out[(i, j)] += w * blk[(i, j)];
                    }
                }
            }
        }
        out
    };
    // ν_a = V_a α_a = β_a − A_a μ_a.
    let mut nu = beta.to_vec();
    for a in 0..mm {
        let mu_a = &mu[a * m..(a + 1) * m];
        for j in 0..m {
            for i in 0..m {
                nu[a * m + i] -= a_blocks[a][(i, j)] * mu_a[j];
            }
        }
    }
    // ∂F₀/∂G_ab = ½ T_ab, T_ab = ν_a·ν_b − δ_ab tr A_a + tr(A_a [𝒫⁻¹]_ab A_b).
    let mut cov_aa: Vec<Mat<f64>> = Vec::with_capacity(mm);
    let mut d_g = Mat::<f64>::zeros(mm, mm);
    let mut prod = Mat::<f64>::zeros(m, m);
    for a in 0..mm {
        for b in 0..=a {
            let cab = cov_block(a, b);
            matmul(
                prod.as_mut(),
                Accum::Replace,
                a_blocks[a].as_ref(),
                cab.as_ref(),
                1.0,
                Par::Seq,
            );
            // tr(A_a C_ab A_b) = Σ_ij (A_a C_ab)_ij (A_b)_ji, A_b symmetric.
            let mut t: f64 = 0.0;
            for j in 0..m {
                for i in 0..m {
                    t += prod[(i, j)] * a_blocks[b][(i, j)];
                }
            }
            let nn: f64 = (0..m).map(|k| nu[a * m + k] * nu[b * m + k]).sum();
            t += nn;
            if a == b {
                t -= (0..m).map(|k| a_blocks[a][(k, k)]).sum::<f64>();
                cov_aa.push(cab);
            }
            d_g[(a, b)] = 0.5 * t;
            d_g[(b, a)] = 0.5 * t;
        }
    }

    // X = Σ_a ∂F/∂V_a V_aᵀ, its parts that need no pass over the data.
    let mut x_mat = Mat::<f64>::zeros(m, m);
    let mut d_noise = vec![0.0; mm];
    let mut g_l = vec![0.0; dims];
    let mut g_z = Mat::<f64>::zeros(m, dims);
    let z_cols: Vec<Vec<f64>> = (0..dims)
        .map(|d| (0..m).map(|k| p.z[(k, d)]).collect())
        .collect();
    for (a, mem) in p.members.iter().enumerate() {
        let mu_a = &mu[a * m..(a + 1) * m];
        let nu_a = &nu[a * m..(a + 1) * m];
        let pinv_aa = &cov_aa[a];
        for j in 0..m {
            for i in 0..m {
                x_mat[(i, j)] += mu_a[i] * nu_a[j];
            }
        }
        let mut pa = Mat::<f64>::zeros(m, m);
        matmul(
            pa.as_mut(),
            Accum::Replace,
            pinv_aa.as_ref(),
            a_blocks[a].as_ref(),
            1.0,
            Par::Seq,
        );
        for j in 0..m {
            for i in 0..m {
                x_mat[(i, j)] -= pa[(i, j)];
                if p.method == SparseMethod::Vfe {
                    x_mat[(i, j)] += g_diag[a] * a_blocks[a][(i, j)];
                }
            }
        }
        if p.method == SparseMethod::Vfe {
            d_g[(a, a)] -= 0.5 * trace[a] / mem.noise;
            d_noise[a] += 0.5 * g_diag[a] * trace[a] / (mem.noise * mem.noise);
        }
        let fold = |part: GradientPart| {
            d_noise[a] += part.noise;
            d_g[(a, a)] += part.g_aa;
            for (g, v) in g_l.iter_mut().zip(&part.lengthscales) {
                *g += v;
            }
            for d in 0..dims {
                for (g, v) in g_z
                    .col_as_slice_mut(d)
                    .iter_mut()
                    .zip(part.inducing.col_as_slice(d))
                {
                    *g += v;
                }
            }
            if let Some(f) = &part.fitc {
                for j in 0..m {
                    for i in 0..m {
                        x_mat[(i, j)] += f[(i, j)];
                    }
                }
            }
        };
        let rows_noise = match p.method {
            SparseMethod::Vfe => vfe_data_pass(
                &VfePass {
                    kernel,
                    z: p.z,
                    l,
                    z_cols: &z_cols,
                },
                mem,
                mu_a,
                pinv_aa,
                &a_blocks[a],
                g_diag[a],
                fold,
            )?,
            SparseMethod::Fitc => {
                over_chunks(
                    mem.x.nrows(),
                    |chunk, r0, c| {
                        Ok(fitc_gradient_part(
                            p, kernel, l, &z_cols, a, g_diag[a], mu_a, pinv_aa, chunk, r0, c,
                        ))
                    },
                    fold,
                )?;
                0.0
            }
        };
        d_noise[a] += rows_noise;
    }
    symmetrise(&mut x_mat);
    // ∂F/∂K_ZZ = −½ L⁻ᵀ X L⁻¹ (jitter is a constant).
    let mut d_kzz = sandwich(l, &x_mat);
    for j in 0..m {
        for i in 0..m {
            d_kzz[(i, j)] *= -0.5;
        }
    }
    for j in 0..m {
        for i in 0..m {
            let gk = d_kzz[(i, j)] * kzz[(i, j)];
            for d in 0..dims {
                let r = z_cols[d][j] - z_cols[d][i];
                g_l[d] += gk * r * r;
                g_z[(i, d)] += gk * r;
                g_z[(j, d)] -= gk * r;
            }
        }
    }
    let ls = p.lengthscales;
    for d in 0..dims {
        g_l[d] /= ls[d] * ls[d] * ls[d];
        for k in 0..m {
            g_z[(k, d)] /= ls[d] * ls[d];
        }
    }
    Ok(CoregSparseGradient {
        lengthscales: g_l,
        g: d_g,
        noise: d_noise,
        inducing: g_z,
    })
}

/// ∂F/∂K_{Z,x} (`dk`) contracted with the kernel's derivatives at one input `x` (`kk` the
/// kernel's column k(Z, x)): the length scales' sums Σ_k ∂F/∂K_k K_k (x_d − z_kd)² into `g_l`
/// (divided by l_d³ at the end) and the inducing inputs' Σ ∂F/∂K_k K_k (x_d − z_kd) into `g_z`
/// (divided by l_d²).
fn contract_cross_derivative(
    dk: &[f64],
    kk: &[f64],
    x: faer::RowRef<'_, f64>,
    z_cols: &[Vec<f64>],
    g_l: &mut [f64],
    g_z: &mut Mat<f64>,
) {
    for (d, zd) in z_cols.iter().enumerate() {
        let xd = x[d];
        let gz = g_z.col_as_slice_mut(d);
        let mut s2 = 0.0;
        for k in 0..zd.len() {
            let gk = dk[k] * kk[k];
            let r = xd - zd[k];
            s2 += gk * r * r;
            gz[k] += gk * r;
        }
        g_l[d] += s2;
    }
}

/// One chunk's share of the gradient's pass over a member's data.
struct GradientPart {
    /// Its share of ∂F/∂σ_a².
    noise: f64,
    /// Its share of ∂F/∂G_aa (FITC's λ depends on G_aa).
    g_aa: f64,
    /// The length scales' sums (divided by l_d³ at the end).
    lengthscales: Vec<f64>,
    /// The inducing inputs' sums (m × D, divided by l_d² at the end).
    inducing: Mat<f64>,
    /// FITC's share of X = Σ_a ∂F/∂V_a V_aᵀ.
    fitc: Option<Mat<f64>>,
}

impl GradientPart {
    fn zeros(m: usize, dims: usize) -> Self {
        Self {
            noise: 0.0,
            g_aa: 0.0,
            lengthscales: vec![0.0; dims],
            inducing: Mat::zeros(m, dims),
            fitc: None,
        }
    }
}

/// FITC's gradient share of rows `r0..r0 + c` of member `a`: its λ varies by row, so ∂F/∂V is
/// built column by column from V = L⁻¹K.
#[allow(clippy::too_many_arguments)]
fn fitc_gradient_part(
    p: &SparseProblem<'_>,
    kernel: &SquaredExponential,
    l: &Mat<f64>,
    z_cols: &[Vec<f64>],
    a: usize,
    g_aa: f64,
    mu_a: &[f64],
    pinv_aa: &Mat<f64>,
    chunk: &mut Chunk,
    r0: usize,
    c: usize,
) -> GradientPart {
    let (mem, m) = (&p.members[a], p.z.nrows());
    let xc = mem.x.subrows(r0, c);
    chunk.load(kernel, p.z, xc, l);
    let mut part = GradientPart::zeros(m, z_cols.len());
    let y_buf = &mut chunk.y;
    if y_buf.nrows() != m || y_buf.ncols() != c {
        *y_buf = Mat::zeros(m, c);
    }
    matmul(
        y_buf.as_mut(),
        Accum::Replace,
        pinv_aa.as_ref(),
        chunk.v.as_ref(),
        1.0,
        Par::Seq,
    );
    // ∂F/∂V_a for these columns, built in y_buf.
    let mut scaled_v = chunk.v.clone();
    for i in 0..c {
        let q = chunk.q[i];
        let lam = lambda(p.method, mem.noise, g_aa, q);
        let vcol = chunk.v.col_as_slice(i);
        let pred: f64 = vcol.iter().zip(mu_a).map(|(v, u)| v * u).sum();
        let alpha = (mem.y[r0 + i] - pred) / lam;
        let s: f64 = vcol
            .iter()
            .zip(y_buf.col_as_slice(i))
            .map(|(v, y)| v * y)
            .sum();
        let w = 0.5 * (alpha * alpha - 1.0 / lam + s / (lam * lam));
        part.noise += w;
        part.g_aa += w * (1.0 - q);
        let extra = -2.0 * g_aa * w;
        for v in scaled_v.col_as_slice_mut(i) {
            *v *= extra;
        }
        let ycol = y_buf.col_as_slice_mut(i);
        for k in 0..m {
            ycol[k] = mu_a[k] * alpha - ycol[k] / lam + extra * vcol[k];
        }
    }
    let mut fitc = Mat::<f64>::zeros(m, m);
    matmul(
        fitc.as_mut(),
        Accum::Replace,
        scaled_v.as_ref(),
        chunk.v.transpose(),
        1.0,
        Par::Seq,
    );
    part.fitc = Some(fitc);
    // ∂F/∂K_{Z,X_c} = L⁻ᵀ ∂F/∂V, contracted with the kernel's derivatives.
    solve_upper_triangular_in_place(l.as_ref().transpose(), y_buf.as_mut(), Par::Seq);
    for i in 0..c {
        let (dk, kk) = (y_buf.col_as_slice(i), chunk.k.col_as_slice(i));
        contract_cross_derivative(
            dk,
            kk,
            xc.row(i),
            z_cols,
            &mut part.lengthscales,
            &mut part.inducing,
        );
    }
    part
}

/// What the gradient's pass over one member's data reads.
struct VfePass<'a> {
    kernel: &'a SquaredExponential,
    z: MatRef<'a, f64>,
    l: &'a Mat<f64>,
    z_cols: &'a [Vec<f64>],
}

/// VFE's pass over member `mem`'s rows for the gradient, its chunks' shares handed to `fold`.
/// Its λ = σ_a² and the coefficient of V in ∂F/∂V are the same for every row, so
/// ∂F/∂K = L⁻ᵀ ∂F/∂V = w αᵀ + Q K with w = L⁻ᵀ μ_a and Q = L⁻ᵀ ((G_aa/σ²) I − P/σ²) L⁻¹ (P the
/// posterior covariance block of the member's whitened inducing variables): one product with
/// K per chunk, where forming V = L⁻¹K, P V and L⁻ᵀ(·) took three. The rows' Σ vᵢᵀ P vᵢ is
/// σ² tr(P A_a), with no pass at all: returned, ½ (tr(P A_a) − n)/σ², the share of ∂F/∂σ_a²
/// that needs no rows.
#[allow(clippy::too_many_arguments)]
fn vfe_data_pass(
    pass: &VfePass<'_>,
    mem: &SparseMember<'_>,
    mu_a: &[f64],
    pinv_aa: &Mat<f64>,
    a_block: &Mat<f64>,
    g_aa: f64,
    fold: impl FnMut(GradientPart),
) -> Result<f64> {
    let m = pass.z.nrows();
    let lam = mem.noise;
    let mut w = Mat::from_fn(m, 1, |k, _| mu_a[k]);
    solve_upper_triangular_in_place(pass.l.as_ref().transpose(), w.as_mut(), Par::Seq);
    let w: Vec<f64> = (0..m).map(|k| w[(k, 0)]).collect();
    let inner = Mat::from_fn(m, m, |i, j| {
        let diag = if i == j { g_aa / lam } else { 0.0 };
        diag - pinv_aa[(i, j)] / lam
    });
    let q = sandwich(pass.l, &inner);
    let mut tr_pa = 0.0;
    for j in 0..m {
        for i in 0..m {
            tr_pa += pinv_aa[(i, j)] * a_block[(i, j)];
        }
    }
    let n = mem.x.nrows();
    over_chunks(
        n,
        |chunk, r0, c| {
            let xc = mem.x.subrows(r0, c);
            pass.kernel.cross_into(pass.z, xc, &mut chunk.k);
            let mut part = GradientPart::zeros(m, pass.z_cols.len());
            let alpha: Vec<f64> = (0..c)
                .map(|i| {
                    let pred: f64 = chunk
                        .k
                        .col_as_slice(i)
                        .iter()
                        .zip(&w)
                        .map(|(k, w)| k * w)
                        .sum();
                    (mem.y[r0 + i] - pred) / lam
                })
                .collect();
            part.noise = 0.5 * alpha.iter().map(|a| a * a).sum::<f64>();
            if chunk.y.nrows() != m || chunk.y.ncols() != c {
                chunk.y = Mat::zeros(m, c);
            }
            matmul(
                chunk.y.as_mut(),
                Accum::Replace,
                q.as_ref(),
                chunk.k.as_ref(),
                1.0,
                Par::Seq,
            );
            for (i, &al) in alpha.iter().enumerate() {
                let (dk, kk) = (chunk.y.col_as_slice_mut(i), chunk.k.col_as_slice(i));
                for (d, wk) in dk.iter_mut().zip(&w) {
                    *d += wk * al;
                }
                contract_cross_derivative(
                    dk,
                    kk,
                    xc.row(i),
                    pass.z_cols,
                    &mut part.lengthscales,
                    &mut part.inducing,
                );
            }
            Ok(part)
        },
        fold,
    )?;
    Ok(0.5 * (tr_pa - n as f64) / lam)
}

impl CoregSparseBound {
    /// The predictive of member `member`: weights w = L⁻ᵀ μ_a and Ξ = L⁻ᵀ (G_aa I − [𝒫⁻¹]_aa) L⁻¹,
    /// so that mean(x*) = k*ᵀw and var(x*) = G_aa − k*ᵀ Ξ k* (k* the unit kernel's row).
    pub fn predictive_parts(&self, member: usize) -> Result<(Vec<f64>, Mat<f64>, f64)> {
        let m = self.l.nrows();
        let mm = self.g_diag.len();
        if member >= mm {
            return Err(fail("member index (members)", mm, member));
        }
        let mut w = Mat::from_fn(m, 1, |k, _| self.mu[member * m + k]);
        solve_upper_triangular_in_place(self.l.as_ref().transpose(), w.as_mut(), Par::Seq);
        // [𝒫⁻¹]_aa = Σ_c R_ac X_c with 𝓑 X = (Rᵀ ⊗ I) E_a (block c of the right side: R_ac I).
        let mut e = Mat::<f64>::zeros(mm * m, m);
        for c in 0..=member {
            for k in 0..m {
                e[(c * m + k, k)] = self.r[(member, c)];
            }
        }
        self.b_factor.solve_in_place(e.as_mut());
        let mut cov = Mat::<f64>::zeros(m, m);
        for c in 0..=member {
            for j in 0..m {
                for i in 0..m {
                    cov[(i, j)] += self.r[(member, c)] * e[(c * m + i, j)];
                }
            }
        }
        let ga = self.g_diag[member];
        let mut inner = Mat::from_fn(m, m, |i, j| (if i == j { ga } else { 0.0 }) - cov[(i, j)]);
        symmetrise(&mut inner);
        let xi = sandwich(&self.l, &inner);
        Ok((w.col_as_slice(0).to_vec(), xi, ga))
    }
}
