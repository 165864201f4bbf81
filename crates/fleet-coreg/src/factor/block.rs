//! The arrowhead block solver: with the target block first, C = [A Bᵀ; B D] with D block
//! diagonal (one block per source), factorised through the Schur complement S = A − Bᵀ D⁻¹ B.
//! Cost O(Σ_s N_s³ + N_t Σ_s N_s² + N_t³): linear in the number of sources.

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, Par};
use gp_core::internal::{dot, packed_column};
use gp_core::{JitterPolicy, SquaredExponential};

use super::gradient::{Accumulator, GradientScratch, SourceQ, source_gradient, target_gradient};
use super::llt::{cholesky_in_place, cholesky_scratch, inverse_scratch, llt_solve, log_det};
use super::{
    Arrowhead, BlockParts, BlockSums, CoregFactor, CoregMatrix, GradientParts, Inner, SourceBlock,
};
use crate::data::FleetData;
use crate::error::Result;

impl BlockParts {
    /// The block buffers, allocated fallibly: a fleet too large for memory gets gp-core's
    /// allocation error (naming the size) instead of an abort.
    pub(super) fn new(data: &FleetData, target: usize) -> Result<Self> {
        let zeros = |rows: usize, cols: usize, what: &str| -> Result<Mat<f64>> {
            Ok(gp_core::internal::try_zeros(rows, cols, what)?)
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
    pub(super) fn max_dim(&self) -> usize {
        self.sources
            .iter()
            .map(|s| s.l.nrows())
            .fold(self.schur.nrows(), usize::max)
    }
}

fn mean_diag(data: &FleetData, g_diag: impl Fn(usize) -> f64, noise: f64) -> f64 {
    let n = data.total_samples() as f64;
    (0..data.members())
        .map(|m| data.n_samples(m) as f64 * g_diag(m))
        .sum::<f64>()
        / n
        + noise
}

impl CoregFactor {
    /// The block solver. Pass 1 visits each source once per jitter attempt: its kernel blocks
    /// (first attempt only), D_s = L_s L_sᵀ, V_s, its share of S, z_s = D_s⁻¹ y_s and its share
    /// of the target's right-hand side. Pass 2, once α_t is known, visits each source again for
    /// α_s and, with `gradient`, its gradient blocks. The order of every accumulation (S, the
    /// right-hand side, the block sums) is the member order, whichever pass does it.
    // The solver's constructor, parallel to `dense`: what the caller holds, passed as it is.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn block(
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
        let (mut p, mut alpha) = match reuse {
            Some(r) => r,
            None => (
                Box::new(BlockParts::new(&data, t)?),
                (0..m).map(|a| vec![0.0; data.n_samples(a)]).collect(),
            ),
        };
        // Lower triangles only: the factorisations and the gradient read no more.
        kernel.gram_lower_packed_into(xt, &mut p.k_tt);
        let g_tt = g.diagonal()[t];
        let scratch = cholesky_scratch(p.max_dim()).or(inverse_scratch(p.max_dim()));
        let mut buffer = MemBuffer::new(scratch);
        let stack = MemStack::new(&mut buffer);
        let pass = Pass1 {
            data: &data,
            t,
            g: &g,
            kernel: &kernel,
        };
        let j = factor_with_jitter(&mut p, pass, noise, jitter, stack)?;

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
            let gts = g.centre_row()[sb.member];
            source_alpha(sb, &alpha_t, gts, &mut alpha[sb.member]);
            y_alpha[sb.member] = dot(data.y(sb.member), &alpha[sb.member]);
            if let Some((acc, s_inv, scratch)) = &mut grad {
                let q = SourceQ {
                    alpha_s: &alpha[sb.member],
                    alpha_t: &alpha_t,
                    s_inv: s_inv.as_ref(),
                    g_st: gts,
                    g_ss: g.diagonal()[sb.member],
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
}

/// What pass 1 factorises: the fleet's data with target `t`, G and the unit SE kernel.
#[derive(Clone, Copy)]
struct Pass1<'a> {
    data: &'a FleetData,
    t: usize,
    g: &'a Arrowhead,
    kernel: &'a SquaredExponential,
}

/// Pass 1 under the jitter policy: the jitters j of [`JitterPolicy::candidates`] of mean(diag C)
/// in turn until [`factor_blocks`] succeeds with C + jI; returns that j, or the policy's failure
/// (sized by the whole matrix, as the dense solver reports it).
fn factor_with_jitter(
    p: &mut BlockParts,
    pass: Pass1<'_>,
    noise: f64,
    jitter: &JitterPolicy,
    stack: &mut MemStack,
) -> Result<f64> {
    let Pass1 { data, g, .. } = pass;
    let md = mean_diag(data, |a| g.diagonal()[a], noise);
    // Sources whose kernel blocks are up to date (an attempt can stop early).
    let mut kernels_ready = 0;
    let mut last = 0.0;
    for j in jitter.candidates(md) {
        last = j;
        if factor_blocks(p, pass, noise + j, &mut kernels_ready, stack) {
            return Ok(j);
        }
    }
    Err(jitter.failure(data.total_samples(), last).into())
}

/// One attempt of pass 1 with `shift` = σ² + j on the diagonal: per source its kernel blocks
/// (the sources from `kernels_ready` on, which it advances), D_s = L_s L_sᵀ, V_s = L_s⁻¹ B_s,
/// its share −V_sᵀ V_s of S, z_s = D_s⁻¹ y_s and its share of the target's right-hand side
/// y_t − Σ_s B_sᵀ z_s; then S = L_S L_Sᵀ. False at the first block that is not numerically
/// positive definite.
fn factor_blocks(
    p: &mut BlockParts,
    pass: Pass1<'_>,
    shift: f64,
    kernels_ready: &mut usize,
    stack: &mut MemStack,
) -> bool {
    let Pass1 { data, t, g, kernel } = pass;
    let xt = data.x(t);
    let nt = xt.nrows();
    // A = g_tt K_tt + (σ² + j) I, then S = A − Σ_s V_sᵀ V_s.
    scale_lower_into(&mut p.schur, &p.k_tt, g.diagonal()[t], shift);
    // y_t − Σ_s B_sᵀ z_s.
    p.rhs_t.col_as_slice_mut(0).copy_from_slice(data.y(t));
    for (i, sb) in p.sources.iter_mut().enumerate() {
        let xs = data.x(sb.member);
        if i >= *kernels_ready {
            kernel.cross_into(xs, xt, &mut sb.k_st);
            kernel.gram_lower_packed_into(xs, &mut sb.k_ss);
            *kernels_ready = i + 1;
        }
        let (gss, gts) = (g.diagonal()[sb.member], g.centre_row()[sb.member]);
        scale_lower_into(&mut sb.l, &sb.k_ss, gss, shift);
        if !cholesky_in_place(&mut sb.l, stack) {
            return false;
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
    cholesky_in_place(&mut p.schur, stack)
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
