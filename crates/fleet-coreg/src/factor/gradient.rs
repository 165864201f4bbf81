//! The gradient's pieces: the block sums T\[a,b\] = Σ_{i∈a, j∈b} Q_ij K_ij with
//! Q = ααᵀ − C⁻¹, the length-scale sums and tr Q, accumulated block by block from the blocks of
//! C⁻¹ each solver forms (the dense one: all of C⁻¹; the block one: the (t,t), (s,t) and (s,s)
//! blocks only, as G couples no two sources).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_upper_triangular_in_place;
use faer::{Accum, Mat, MatRef, Par};
use gp_core::internal::{dispatch_wide, packed_column, q_times_k, weighted_sq_dev};

use super::llt::{contiguous, inverse_scratch, llt_inverse, llt_inverse_lower};
use super::{BlockParts, BlockSums, CoregFactor, CoregMatrix, GradientParts, Inner, SourceBlock};
use crate::data::FleetData;
use crate::error::Result;

impl CoregFactor {
    /// The gradient pieces (needs the relevant blocks of C⁻¹: an O(N³)-per-block step; the
    /// dense solver's C⁻¹ is allocated fallibly, [`crate::FleetError::Gp`] with gp-core's allocation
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
                let s_inv = target_gradient(&self.data, t, p, at, g.diagonal()[t], stack, &mut acc);
                let mut scratch = GradientScratch::new();
                for sb in &p.sources {
                    let q = SourceQ {
                        alpha_s: &self.alpha[sb.member],
                        alpha_t: at,
                        s_inv: s_inv.as_ref(),
                        g_st: g.centre_row()[sb.member],
                        g_ss: g.diagonal()[sb.member],
                    };
                    source_gradient(&self.data, t, sb, &q, stack, &mut scratch, &mut acc);
                }
                Ok(acc.finish(self.kernel.lengthscales()))
            }
        }
    }
}

/// The target's block of the gradient; returns S⁻¹ (dense symmetric) for the sources' blocks.
pub(super) fn target_gradient(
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
pub(super) struct SourceQ<'a> {
    pub(super) alpha_s: &'a [f64],
    pub(super) alpha_t: &'a [f64],
    pub(super) s_inv: MatRef<'a, f64>,
    pub(super) g_st: f64,
    pub(super) g_ss: f64,
}

/// E_s, F_s and [C⁻¹]_ss of the last source size seen (reused while sizes repeat).
pub(super) struct GradientScratch {
    e: Mat<f64>,
    f: Mat<f64>,
    c_ss: Mat<f64>,
}

impl GradientScratch {
    pub(super) fn new() -> Self {
        Self {
            e: Mat::zeros(0, 0),
            f: Mat::zeros(0, 0),
            c_ss: Mat::zeros(0, 0),
        }
    }
}

/// One source's (s,t) and (s,s) gradient blocks.
pub(super) fn source_gradient(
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
    // Called per column in the innermost loop: its inputs are locals there, not a struct.
    #[allow(clippy::too_many_arguments)]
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
pub(super) struct Accumulator {
    block_sums: BlockSums,
    ls_sums: Vec<f64>,
    trace_q: f64,
    /// Scratch: one column of Q ∘ K, and the per-dimension sums of one block.
    qk: Vec<f64>,
    r_sum: Vec<f64>,
}

impl Accumulator {
    /// For blocks of at most `max_rows` rows.
    pub(super) fn new(block_sums: BlockSums, dims: usize, max_rows: usize) -> Self {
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
    // Called once per block with that block's pieces; bundling them would only rename them.
    #[allow(clippy::too_many_arguments)]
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
        dispatch_wide(
            #[inline(always)]
            || {
                for j in 0..nb {
                    let (start, c_col, k_col) = blk.column(j);
                    let ab = q.alpha_b[j];
                    let alpha_a = &q.alpha_a[start..];
                    let qk = &mut qk[start..];
                    let col = q_times_k(qk, alpha_a, ab, q.sign, c_col, k_col);
                    let mult = blk.count(col, qk[0], ab, c_col, alpha_a, &mut t_sum, trace_q);
                    for d in 0..dims {
                        let xcol = &contiguous(blk.xa.col(d))[start..];
                        let s = weighted_sq_dev(qk, xcol, blk.xb[(j, d)]);
                        r_sum[d] += mult * s;
                    }
                }
            },
        );
        t_sum
    }

    pub(super) fn finish(self, lengthscales: &[f64]) -> GradientParts {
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
