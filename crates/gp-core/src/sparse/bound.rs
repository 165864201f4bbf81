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
//! Nothing of size N × N is formed: each member's data is visited in chunks of columns, twice
//! (bound, then gradient); memory is O(M²m² + m·chunk).

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Mat, MatRef, Par};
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
}

impl Chunk {
    fn new() -> Self {
        Self {
            k: Mat::new(),
            v: Mat::new(),
            q: Vec::new(),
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
        self.v = self.k.clone();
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

    // Pass 1: A_a, β_a and the scalars.
    let mut a_blocks: Vec<Mat<f64>> = Vec::with_capacity(mm);
    let mut beta = vec![0.0; mm * m];
    let (mut yy, mut log_lambda, mut n_total) = (0.0, 0.0, 0usize);
    let mut trace = vec![0.0; mm];
    let mut chunk = Chunk::new();
    for (a, mem) in p.members.iter().enumerate() {
        let mut aa = Mat::<f64>::zeros(m, m);
        let n = mem.x.nrows();
        n_total += n;
        let mut r0 = 0;
        while r0 < n {
            let c = CHUNK.min(n - r0);
            let xc = mem.x.subrows(r0, c);
            chunk.load(&kernel, p.z, xc, &l);
            let mut scaled = chunk.v.clone();
            for i in 0..c {
                let lam = lambda(p.method, mem.noise, g_diag[a], chunk.q[i]);
                if !(lam.is_finite() && lam > 0.0) {
                    return Err(GpError::InvalidHyperparameter {
                        name: format!("FITC variance of sample {} of member {a}", r0 + i),
                        value: lam,
                        reason: "must be finite and positive".into(),
                    });
                }
                let yi = mem.y[r0 + i];
                yy += yi * yi / lam;
                log_lambda += lam.ln();
                trace[a] += 1.0 - chunk.q[i];
                let s = 1.0 / lam.sqrt();
                let col = chunk.v.col_as_slice(i);
                for (k, &vk) in col.iter().enumerate() {
                    beta[a * m + k] += vk * yi / lam;
                }
                for v in scaled.col_as_slice_mut(i) {
                    *v *= s;
                }
            }
            matmul(
                aa.as_mut(),
                Accum::Add,
                scaled.as_ref(),
                scaled.transpose(),
                1.0,
                Par::Seq,
            );
            r0 += c;
        }
        symmetrise(&mut aa);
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
    let mut chunk = Chunk::new();
    let mut y_buf = Mat::<f64>::new();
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
        let n = mem.x.nrows();
        if p.method == SparseMethod::Vfe {
            vfe_data_pass(
                &mut VfePass {
                    kernel,
                    z: p.z,
                    l,
                    z_cols: &z_cols,
                    g_l: &mut g_l,
                    g_z: &mut g_z,
                    k_buf: &mut chunk.k,
                    y_buf: &mut y_buf,
                },
                mem,
                mu_a,
                pinv_aa,
                &a_blocks[a],
                g_diag[a],
                &mut d_noise[a],
            );
            continue;
        }
        let mut fitc_part = Mat::<f64>::zeros(m, m);
        let mut r0 = 0;
        while r0 < n {
            let c = CHUNK.min(n - r0);
            let xc = mem.x.subrows(r0, c);
            chunk.load(kernel, p.z, xc, l);
            if y_buf.nrows() != m || y_buf.ncols() != c {
                y_buf = Mat::zeros(m, c);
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
            let mut scaled_v = if p.method == SparseMethod::Fitc {
                Some(chunk.v.clone())
            } else {
                None
            };
            for i in 0..c {
                let q = chunk.q[i];
                let lam = lambda(p.method, mem.noise, g_diag[a], q);
                let vcol = chunk.v.col_as_slice(i);
                let pred: f64 = vcol.iter().zip(mu_a).map(|(v, u)| v * u).sum();
                let alpha = (mem.y[r0 + i] - pred) / lam;
                let s: f64 = vcol
                    .iter()
                    .zip(y_buf.col_as_slice(i))
                    .map(|(v, y)| v * y)
                    .sum();
                let w = 0.5 * (alpha * alpha - 1.0 / lam + s / (lam * lam));
                d_noise[a] += w;
                let extra = match p.method {
                    SparseMethod::Vfe => g_diag[a] / mem.noise,
                    SparseMethod::Fitc => {
                        d_g[(a, a)] += w * (1.0 - q);
                        -2.0 * g_diag[a] * w
                    }
                };
                if let Some(sv) = scaled_v.as_mut() {
                    for v in sv.col_as_slice_mut(i) {
                        *v *= extra;
                    }
                }
                let ycol = y_buf.col_as_slice_mut(i);
                for k in 0..m {
                    ycol[k] = mu_a[k] * alpha - ycol[k] / lam + extra * vcol[k];
                }
            }
            if let Some(sv) = scaled_v {
                matmul(
                    fitc_part.as_mut(),
                    Accum::Add,
                    sv.as_ref(),
                    chunk.v.transpose(),
                    1.0,
                    Par::Seq,
                );
            }
            // ∂F/∂K_{Z,X_c} = L⁻ᵀ ∂F/∂V, contracted with the kernel's derivatives.
            solve_upper_triangular_in_place(l.as_ref().transpose(), y_buf.as_mut(), Par::Seq);
            for i in 0..c {
                let (dk, kk) = (y_buf.col_as_slice(i), chunk.k.col_as_slice(i));
                contract_cross_derivative(dk, kk, xc.row(i), &z_cols, &mut g_l, &mut g_z);
            }
            r0 += c;
        }
        for j in 0..m {
            for i in 0..m {
                x_mat[(i, j)] += fitc_part[(i, j)];
            }
        }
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

/// The buffers and accumulators of the gradient's pass over one member's data.
struct VfePass<'a> {
    kernel: &'a SquaredExponential,
    z: MatRef<'a, f64>,
    l: &'a Mat<f64>,
    z_cols: &'a [Vec<f64>],
    g_l: &'a mut [f64],
    g_z: &'a mut Mat<f64>,
    k_buf: &'a mut Mat<f64>,
    y_buf: &'a mut Mat<f64>,
}

/// VFE's pass over member `mem`'s rows for the gradient. Its λ = σ_a² and the coefficient of
/// V in ∂F/∂V are the same for every row, so ∂F/∂K = L⁻ᵀ ∂F/∂V = w αᵀ + Q K with
/// w = L⁻ᵀ μ_a and Q = L⁻ᵀ ((G_aa/σ²) I − P/σ²) L⁻¹ (P the posterior covariance block of the
/// member's whitened inducing variables): one product with K per chunk, where forming V = L⁻¹K,
/// P V and L⁻ᵀ(·) took three. The rows' Σ vᵢᵀ P vᵢ is σ² tr(P A_a), with no pass at all.
#[allow(clippy::too_many_arguments)]
fn vfe_data_pass(
    pass: &mut VfePass<'_>,
    mem: &SparseMember<'_>,
    mu_a: &[f64],
    pinv_aa: &Mat<f64>,
    a_block: &Mat<f64>,
    g_aa: f64,
    d_noise: &mut f64,
) {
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
    *d_noise += 0.5 * (tr_pa - n as f64) / lam;
    let mut alpha = Vec::with_capacity(CHUNK);
    let mut r0 = 0;
    while r0 < n {
        let c = CHUNK.min(n - r0);
        let xc = mem.x.subrows(r0, c);
        pass.kernel.cross_into(pass.z, xc, pass.k_buf);
        alpha.clear();
        alpha.extend((0..c).map(|i| {
            let pred: f64 = pass
                .k_buf
                .col_as_slice(i)
                .iter()
                .zip(&w)
                .map(|(k, w)| k * w)
                .sum();
            (mem.y[r0 + i] - pred) / lam
        }));
        *d_noise += 0.5 * alpha.iter().map(|a| a * a).sum::<f64>();
        if pass.y_buf.nrows() != m || pass.y_buf.ncols() != c {
            *pass.y_buf = Mat::zeros(m, c);
        }
        matmul(
            pass.y_buf.as_mut(),
            Accum::Replace,
            q.as_ref(),
            pass.k_buf.as_ref(),
            1.0,
            Par::Seq,
        );
        for (i, &al) in alpha.iter().enumerate() {
            let (dk, kk) = (pass.y_buf.col_as_slice_mut(i), pass.k_buf.col_as_slice(i));
            for (d, wk) in dk.iter_mut().zip(&w) {
                *d += wk * al;
            }
            contract_cross_derivative(dk, kk, xc.row(i), pass.z_cols, pass.g_l, pass.g_z);
        }
        r0 += c;
    }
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
