//! Coregionalization matrices: the sparse fleet matrix of the paper and the full-rank ICM.
//!
//! Both multiply a unit-variance SE-ARD kernel over the inputs:
//! k([x, m], [x', m']) = k_SE(x, x') · G[m, m'].
//!
//! The fleet matrix for target t (paper, eq. "fleet kernel"):
//!
//! ```text
//! G = Σ_{s≠t} w_s w_sᵀ + diag(κ),   w_s non-zero only at t (w_{t,s}) and s (w_{s,s}),  κ = α²
//! G[t,t] = Σ_s w_{t,s}² + κ_t,  G[s,s] = w_{s,s}² + κ_s,  G[t,s] = w_{t,s} w_{s,s},  G[s,s'] = 0
//! ```
//!
//! 3M − 2 parameters: 2(M − 1) weights and M values κ. The ICM matrix is G = W Wᵀ + diag(κ) with
//! a full M × M matrix W (M² + M parameters).
//!
//! Gradients go through T[a, b] = Σ_{i∈a, j∈b} Q_ij K_ij with Q = ααᵀ − C⁻¹ (all ordered pairs of
//! member blocks): ∂ log p / ∂θ = ½ Σ_{a,b} T\[a,b\] ∂G\[a,b\]/∂θ.

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::error::{FleetError, Result, ensure_finite};
use crate::factor::{Arrowhead, BlockSums};

fn check_len(what: &str, expected: usize, found: usize) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(FleetError::DimensionMismatch {
            what: what.to_string(),
            expected,
            found,
        })
    }
}

fn check_kappa(kappa: &[f64]) -> Result<()> {
    ensure_finite("kappa", kappa)?;
    for (m, &k) in kappa.iter().enumerate() {
        if k < 0.0 {
            return Err(FleetError::InvalidParameter {
                name: format!("kappa[{m}]"),
                value: k,
                reason: "α² must be non-negative".into(),
            });
        }
    }
    Ok(())
}

fn check_lengthscales(ls: &[f64]) -> Result<()> {
    if ls.is_empty() {
        return Err(FleetError::DimensionMismatch {
            what: "length scales (at least one input dimension)".into(),
            expected: 1,
            found: 0,
        });
    }
    for (d, &l) in ls.iter().enumerate() {
        if !(l.is_finite() && l > 0.0) {
            return Err(FleetError::InvalidParameter {
                name: format!("lengthscale[{d}]"),
                value: l,
                reason: "must be finite and strictly positive".into(),
            });
        }
    }
    Ok(())
}

/// corr(G) = diag(G)^−½ G diag(G)^−½ (a member with zero variance gets a unit diagonal and zero
/// correlations).
pub fn correlation(g: MatRef<'_, f64>) -> Mat<f64> {
    let m = g.nrows();
    let s: Vec<f64> = (0..m)
        .map(|i| {
            let d = g[(i, i)];
            if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 }
        })
        .collect();
    Mat::from_fn(m, m, |i, j| {
        if i == j {
            1.0
        } else {
            (g[(i, j)] * (s[i] * s[j])).clamp(-1.0, 1.0)
        }
    })
}

/// ∂G/∂κ_i = e_i e_iᵀ for every member (the same for the fleet and the ICM matrix).
fn kappa_derivatives(m: usize) -> impl Iterator<Item = Mat<f64>> {
    (0..m).map(move |i| Mat::from_fn(m, m, |a, b| if a == i && b == i { 1.0 } else { 0.0 }))
}

/// The sparse fleet kernel of one target: weights, κ = α² and the shared SE length scales.
///
/// Read from a file it is checked as [`FleetKernel::from_kappa`] checks it (M from κ's length):
/// a kernel that deserialises is a valid one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "FleetKernelFields")]
pub struct FleetKernel {
    target: usize,
    w_target: Vec<f64>,
    w_source: Vec<f64>,
    kappa: Vec<f64>,
    lengthscales: Vec<f64>,
}

/// The fields of a [`FleetKernel`] as a file has them, before they are checked.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FleetKernelFields {
    target: usize,
    w_target: Vec<f64>,
    w_source: Vec<f64>,
    kappa: Vec<f64>,
    lengthscales: Vec<f64>,
}

impl TryFrom<FleetKernelFields> for FleetKernel {
    type Error = FleetError;

    fn try_from(f: FleetKernelFields) -> Result<Self> {
        Self::from_kappa(
            f.kappa.len(),
            f.target,
            f.w_target,
            f.w_source,
            f.kappa,
            f.lengthscales,
        )
    }
}

impl FleetKernel {
    /// A fleet kernel of `members` members with target `target`. `w_target[k]`, `w_source[k]`
    /// belong to the k-th source in member order (the target skipped); `alpha` has one entry per
    /// member and G's diagonal term is α².
    pub fn new(
        members: usize,
        target: usize,
        w_target: Vec<f64>,
        w_source: Vec<f64>,
        alpha: &[f64],
        lengthscales: Vec<f64>,
    ) -> Result<Self> {
        ensure_finite("alpha", alpha)?;
        let kappa = alpha.iter().map(|a| a * a).collect();
        Self::from_kappa(members, target, w_target, w_source, kappa, lengthscales)
    }

    /// The reference code's start of a fleet fit for `members` members (≥ 1) on `dims` inputs:
    /// w_target and w_source each ~ 0.5·N(0, 1)/√(M − 1), drawn in that order from `rng`,
    /// κ = 0.5, unit length scales. The exact and the sparse fleet fits both start here.
    pub fn reference_start<R: rand::Rng + ?Sized>(
        members: usize,
        target: usize,
        dims: usize,
        rng: &mut R,
    ) -> Result<Self> {
        let m = members;
        let scale = 0.5 / (m.saturating_sub(1).max(1) as f64).sqrt();
        let w_t = (0..m.saturating_sub(1))
            .map(|_| scale * gp_core::standard_normal(rng))
            .collect();
        let w_s = (0..m.saturating_sub(1))
            .map(|_| scale * gp_core::standard_normal(rng))
            .collect();
        Self::from_kappa(m, target, w_t, w_s, vec![0.5; m], vec![1.0; dims])
    }

    /// As [`FleetKernel::new`] with κ = α² given directly (κ ≥ 0).
    pub fn from_kappa(
        members: usize,
        target: usize,
        w_target: Vec<f64>,
        w_source: Vec<f64>,
        kappa: Vec<f64>,
        lengthscales: Vec<f64>,
    ) -> Result<Self> {
        if members == 0 {
            return Err(FleetError::NoMembers);
        }
        if target >= members {
            return Err(FleetError::TargetOutOfRange { target, members });
        }
        check_len("w_target (one per source)", members - 1, w_target.len())?;
        check_len("w_source (one per source)", members - 1, w_source.len())?;
        check_len("alpha / kappa (one per member)", members, kappa.len())?;
        ensure_finite("w_target", &w_target)?;
        ensure_finite("w_source", &w_source)?;
        check_kappa(&kappa)?;
        check_lengthscales(&lengthscales)?;
        Ok(Self {
            target,
            w_target,
            w_source,
            kappa,
            lengthscales,
        })
    }

    /// Number of members M.
    pub fn members(&self) -> usize {
        self.kappa.len()
    }

    /// The target index t.
    pub fn target(&self) -> usize {
        self.target
    }

    /// Member index of the k-th source.
    pub fn source_member(&self, k: usize) -> usize {
        if k < self.target { k } else { k + 1 }
    }

    /// Source number of a member (None for the target).
    pub fn source_index(&self, member: usize) -> Option<usize> {
        use std::cmp::Ordering::*;
        match member.cmp(&self.target) {
            Less => Some(member),
            Equal => None,
            Greater => Some(member - 1),
        }
    }

    /// w_{t,s} per source.
    pub fn w_target(&self) -> &[f64] {
        &self.w_target
    }

    /// w_{s,s} per source.
    pub fn w_source(&self) -> &[f64] {
        &self.w_source
    }

    /// κ = α² per member.
    pub fn kappa(&self) -> &[f64] {
        &self.kappa
    }

    /// α = √κ per member.
    pub fn alpha(&self) -> Vec<f64> {
        self.kappa.iter().map(|k| k.sqrt()).collect()
    }

    /// The shared SE length scales.
    pub fn lengthscales(&self) -> &[f64] {
        &self.lengthscales
    }

    /// Number of input dimensions.
    pub fn n_dims(&self) -> usize {
        self.lengthscales.len()
    }

    /// The coregionalization matrix G (M × M).
    pub fn g(&self) -> Mat<f64> {
        let m = self.members();
        let t = self.target;
        let mut g = Mat::<f64>::zeros(m, m);
        for (i, &k) in self.kappa.iter().enumerate() {
            g[(i, i)] = k;
        }
        for k in 0..m.saturating_sub(1) {
            let s = self.source_member(k);
            let (wt, ws) = (self.w_target[k], self.w_source[k]);
            g[(t, t)] += wt * wt;
            g[(s, s)] += ws * ws;
            g[(t, s)] = wt * ws;
            g[(s, t)] = wt * ws;
        }
        g
    }

    /// G as its diagonal and the target's row (the entries of [`FleetKernel::g`], O(M) numbers):
    /// what the block solver takes.
    pub fn arrowhead(&self) -> Arrowhead {
        let m = self.members();
        let t = self.target;
        let mut diagonal = self.kappa.clone();
        let mut row = vec![0.0; m];
        for k in 0..m.saturating_sub(1) {
            let s = self.source_member(k);
            let (wt, ws) = (self.w_target[k], self.w_source[k]);
            diagonal[t] += wt * wt;
            diagonal[s] += ws * ws;
            row[s] = wt * ws;
        }
        Arrowhead::new(t, diagonal, row).expect("a fleet kernel's target is one of its members")
    }

    /// corr(G).
    pub fn correlation(&self) -> Mat<f64> {
        correlation(self.g().as_ref())
    }

    /// The target's row of corr(G).
    pub fn target_correlation(&self) -> Vec<f64> {
        let c = self.correlation();
        (0..self.members()).map(|j| c[(self.target, j)]).collect()
    }

    /// Number of coregionalization parameters: 3M − 2.
    pub fn n_g_params(&self) -> usize {
        3 * self.members() - 2
    }

    /// The coregionalization parameters in the order (w_target, w_source, κ).
    pub fn g_params(&self) -> Vec<f64> {
        let mut p = self.w_target.clone();
        p.extend_from_slice(&self.w_source);
        p.extend_from_slice(&self.kappa);
        p
    }

    /// Names of [`FleetKernel::g_params`].
    pub fn g_param_names(&self) -> Vec<String> {
        let n = self.members() - 1;
        let mut v: Vec<String> = (0..n).map(|k| format!("w_target[{k}]")).collect();
        v.extend((0..n).map(|k| format!("w_source[{k}]")));
        v.extend((0..self.members()).map(|m| format!("kappa[{m}]")));
        v
    }

    /// A kernel with the same shape from (w_target, w_source, κ) and length scales.
    pub fn with_params(&self, g_params: &[f64], lengthscales: Vec<f64>) -> Result<Self> {
        let m = self.members();
        check_len("fleet parameters (3M − 2)", 3 * m - 2, g_params.len())?;
        let n = m - 1;
        Self::from_kappa(
            m,
            self.target,
            g_params[..n].to_vec(),
            g_params[n..2 * n].to_vec(),
            g_params[2 * n..].to_vec(),
            lengthscales,
        )
    }

    /// ∂G/∂θ for θ in the order of [`FleetKernel::g_params`] (explicit matrices, for tests and
    /// users; the likelihood gradient uses [`FleetKernel::g_gradient`]).
    pub fn g_derivatives(&self) -> Vec<Mat<f64>> {
        let m = self.members();
        let t = self.target;
        let mut out = Vec::with_capacity(self.n_g_params());
        for k in 0..m - 1 {
            let s = self.source_member(k);
            let mut d = Mat::<f64>::zeros(m, m);
            d[(t, t)] = 2.0 * self.w_target[k];
            d[(t, s)] = self.w_source[k];
            d[(s, t)] = self.w_source[k];
            out.push(d);
        }
        for k in 0..m - 1 {
            let s = self.source_member(k);
            let mut d = Mat::<f64>::zeros(m, m);
            d[(s, s)] = 2.0 * self.w_source[k];
            d[(t, s)] = self.w_target[k];
            d[(s, t)] = self.w_target[k];
            out.push(d);
        }
        out.extend(kappa_derivatives(m));
        out
    }

    /// ½ Σ_ab T\[a,b\] ∂G\[a,b\]/∂θ for every coregionalization parameter, from the symmetric block
    /// sums T (see the module docs).
    pub fn g_gradient(&self, t_sums: &BlockSums) -> Vec<f64> {
        let m = self.members();
        let t = self.target;
        let mut g = Vec::with_capacity(self.n_g_params());
        for k in 0..m - 1 {
            let s = self.source_member(k);
            g.push(t_sums.get(t, t) * self.w_target[k] + t_sums.get(t, s) * self.w_source[k]);
        }
        for k in 0..m - 1 {
            let s = self.source_member(k);
            g.push(t_sums.get(s, s) * self.w_source[k] + t_sums.get(t, s) * self.w_target[k]);
        }
        for i in 0..m {
            g.push(0.5 * t_sums.get(i, i));
        }
        g
    }
}

/// The intrinsic coregionalization model G = W Wᵀ + diag(κ), W of size M × r (supplement,
/// Appendix D, where r = M: the full rank).
///
/// Each column of W is a latent function shared by every member (member a sees
/// Σ_k W\[a,k\] u_k plus a latent of its own with variance κ_a), so any two members may be
/// correlated, sources among themselves too. A rank below M has fewer parameters (rM + M);
/// rank 1 is one latent shared by the fleet, with which many near-copies of one member can all
/// be correlated with the target at once (the fleet kernel's bound Σ_s ρ_s² ≤ 1 does not apply).
///
/// Read from a file it is checked as [`IcmKernel::new`] checks it (M from κ's length, r from
/// W's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "IcmKernelFields")]
pub struct IcmKernel {
    /// W, row-major (W[a][k] at a·r + k).
    w: Vec<f64>,
    kappa: Vec<f64>,
    lengthscales: Vec<f64>,
}

/// The fields of an [`IcmKernel`] as a file has them, before they are checked.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct IcmKernelFields {
    w: Vec<f64>,
    kappa: Vec<f64>,
    lengthscales: Vec<f64>,
}

impl TryFrom<IcmKernelFields> for IcmKernel {
    type Error = FleetError;

    fn try_from(f: IcmKernelFields) -> Result<Self> {
        Self::new(f.kappa.len(), f.w, f.kappa, f.lengthscales)
    }
}

impl IcmKernel {
    /// An ICM kernel from W (row-major, M × r: its length M·r with 1 ≤ r ≤ M gives the rank),
    /// κ (M) and length scales.
    pub fn new(
        members: usize,
        w: Vec<f64>,
        kappa: Vec<f64>,
        lengthscales: Vec<f64>,
    ) -> Result<Self> {
        if members == 0 {
            return Err(FleetError::NoMembers);
        }
        let rank = w.len() / members;
        if !w.len().is_multiple_of(members) || rank == 0 || rank > members {
            return Err(FleetError::DimensionMismatch {
                what: "ICM W (M × r entries, 1 ≤ r ≤ M)".into(),
                expected: members * members,
                found: w.len(),
            });
        }
        check_len("ICM kappa (one per member)", members, kappa.len())?;
        ensure_finite("ICM W", &w)?;
        check_kappa(&kappa)?;
        check_lengthscales(&lengthscales)?;
        Ok(Self {
            w,
            kappa,
            lengthscales,
        })
    }

    /// GPy's start of an ICM fit with W of rank `rank` for `members` members on `dims` inputs:
    /// every entry of W drawn as 0.5·N(0, 1)/√rank from `rng` (row-major), κ = 0.5, unit length
    /// scales. The exact and the sparse ICM fits both start here.
    pub fn gpy_start<R: rand::Rng + ?Sized>(
        members: usize,
        rank: usize,
        dims: usize,
        rng: &mut R,
    ) -> Result<Self> {
        if rank == 0 || rank > members {
            return Err(FleetError::InvalidParameter {
                name: "ICM rank".into(),
                value: rank as f64,
                reason: format!("must be between 1 and the number of members ({members})"),
            });
        }
        let scale = 0.5 / (rank as f64).sqrt();
        let w = (0..members * rank)
            .map(|_| scale * gp_core::standard_normal(rng))
            .collect();
        Self::new(members, w, vec![0.5; members], vec![1.0; dims])
    }

    /// Number of members M.
    pub fn members(&self) -> usize {
        self.kappa.len()
    }

    /// The rank r of W (the number of shared latents).
    pub fn rank(&self) -> usize {
        self.w.len() / self.members()
    }

    /// W row-major (M × r).
    pub fn w(&self) -> &[f64] {
        &self.w
    }

    /// κ per member.
    pub fn kappa(&self) -> &[f64] {
        &self.kappa
    }

    /// The shared SE length scales.
    pub fn lengthscales(&self) -> &[f64] {
        &self.lengthscales
    }

    /// Number of input dimensions.
    pub fn n_dims(&self) -> usize {
        self.lengthscales.len()
    }

    /// G = W Wᵀ + diag(κ).
    pub fn g(&self) -> Mat<f64> {
        let m = self.members();
        let r = self.rank();
        Mat::from_fn(m, m, |a, b| {
            let ww: f64 = (0..r).map(|k| self.w[a * r + k] * self.w[b * r + k]).sum();
            ww + if a == b { self.kappa[a] } else { 0.0 }
        })
    }

    /// corr(G).
    pub fn correlation(&self) -> Mat<f64> {
        correlation(self.g().as_ref())
    }

    /// Number of coregionalization parameters: rM + M.
    pub fn n_g_params(&self) -> usize {
        self.w.len() + self.members()
    }

    /// Parameters in the order (W row-major, κ).
    pub fn g_params(&self) -> Vec<f64> {
        let mut p = self.w.clone();
        p.extend_from_slice(&self.kappa);
        p
    }

    /// A kernel of the same size and rank from (W, κ) and length scales.
    pub fn with_params(&self, g_params: &[f64], lengthscales: Vec<f64>) -> Result<Self> {
        let m = self.members();
        let n_w = self.w.len();
        check_len("ICM parameters (rM + M)", n_w + m, g_params.len())?;
        Self::new(
            m,
            g_params[..n_w].to_vec(),
            g_params[n_w..].to_vec(),
            lengthscales,
        )
    }

    /// ∂G/∂θ for θ in the order of [`IcmKernel::g_params`].
    pub fn g_derivatives(&self) -> Vec<Mat<f64>> {
        let m = self.members();
        let r = self.rank();
        let mut out = Vec::with_capacity(self.n_g_params());
        for i in 0..m {
            for j in 0..r {
                // G[a,b] = Σ_k W[a,k] W[b,k]: ∂/∂W[i,j] = δ_ai W[b,j] + δ_bi W[a,j].
                let mut d = Mat::<f64>::zeros(m, m);
                for b in 0..m {
                    d[(i, b)] += self.w[b * r + j];
                    d[(b, i)] += self.w[b * r + j];
                }
                out.push(d);
            }
        }
        out.extend(kappa_derivatives(m));
        out
    }

    /// ½ Σ_ab T\[a,b\] ∂G\[a,b\]/∂θ: (T W)\[i,j\] for W and ½ T\[i,i\] for κ.
    pub fn g_gradient(&self, t_sums: &BlockSums) -> Vec<f64> {
        let m = self.members();
        let r = self.rank();
        let mut g = Vec::with_capacity(self.n_g_params());
        for i in 0..m {
            for j in 0..r {
                g.push((0..m).map(|b| t_sums.get(i, b) * self.w[b * r + j]).sum());
            }
        }
        for i in 0..m {
            g.push(0.5 * t_sums.get(i, i));
        }
        g
    }
}
