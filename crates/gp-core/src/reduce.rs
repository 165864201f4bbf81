//! Sums that vectorise.
//!
//! Rust keeps floating-point addition in program order, so a plain `iter().sum()` over a slice
//! is one serial dependency chain and never uses SIMD. The likelihood gradients spend most of
//! their non-BLAS time in such sums (tr(Q ∂K/∂θ) over every Gram entry); splitting each sum
//! into [`LANES`] independent partial sums, added together at the end, lets LLVM keep them in
//! vector registers. The order of additions is fixed, so results stay deterministic; they
//! differ from the serial sum only by round-off. They are always inlined, so that they run with
//! the instruction set their caller dispatched to ([`crate::simd::dispatch`]).

/// Independent partial sums per reduction (one AVX-512 register of f64, two AVX2 registers).
pub const LANES: usize = 8;

#[inline(always)]
fn horizontal(acc: [f64; LANES]) -> f64 {
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

/// Σ_i w_i (x_i − c)²: one dimension's share of Σ_ij Q_ij K_ij (x_i − x_j)².
#[inline(always)]
pub fn weighted_sq_dev(w: &[f64], x: &[f64], c: f64) -> f64 {
    let n = w.len().min(x.len());
    let (w, x) = (&w[..n], &x[..n]);
    let mut acc = [0.0; LANES];
    let (wc, wr) = w.split_at(n - n % LANES);
    let (xc, xr) = x.split_at(n - n % LANES);
    for (wv, xv) in wc.chunks_exact(LANES).zip(xc.chunks_exact(LANES)) {
        for l in 0..LANES {
            let r = xv[l] - c;
            acc[l] += wv[l] * r * r;
        }
    }
    let mut tail = 0.0;
    for (wv, xv) in wr.iter().zip(xr) {
        let r = xv - c;
        tail += wv * r * r;
    }
    horizontal(acc) + tail
}

/// out_i = (a_i b − s c_i) k_i for every i, returning Σ_i out_i: a column of Q ∘ K with
/// Q = α_a α_bᵀ − s C⁻¹.
#[inline(always)]
pub fn q_times_k(out: &mut [f64], alpha: &[f64], b: f64, sign: f64, c: &[f64], k: &[f64]) -> f64 {
    let n = out.len().min(alpha.len()).min(c.len()).min(k.len());
    let (out, alpha, c, k) = (&mut out[..n], &alpha[..n], &c[..n], &k[..n]);
    let m = n - n % LANES;
    let mut acc = [0.0; LANES];
    let (oc, or) = out.split_at_mut(m);
    for (((o, a), cv), kv) in oc
        .chunks_exact_mut(LANES)
        .zip(alpha[..m].chunks_exact(LANES))
        .zip(c[..m].chunks_exact(LANES))
        .zip(k[..m].chunks_exact(LANES))
    {
        for l in 0..LANES {
            let v = (a[l] * b - sign * cv[l]) * kv[l];
            o[l] = v;
            acc[l] += v;
        }
    }
    let mut tail = 0.0;
    for (i, o) in or.iter_mut().enumerate() {
        let v = (alpha[m + i] * b - sign * c[m + i]) * k[m + i];
        *o = v;
        tail += v;
    }
    horizontal(acc) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize, seed: u64) -> Vec<f64> {
        // A small LCG: these tests need varied numbers, not statistical quality.
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn agree_with_serial_sums_for_every_length() {
        for n in 0..40 {
            let (a, b, c, k) = (data(n, 1), data(n, 2), data(n, 3), data(n, 4));
            let serial_dev: f64 = a.iter().zip(&b).map(|(w, x)| w * (x - 0.3).powi(2)).sum();
            assert!(
                (weighted_sq_dev(&a, &b, 0.3) - serial_dev).abs()
                    <= 1e-14 * (1.0 + serial_dev.abs())
            );
            let mut out = vec![0.0; n];
            let s = q_times_k(&mut out, &a, 0.7, -1.0, &c, &k);
            let mut serial = 0.0;
            for i in 0..n {
                let v = (a[i] * 0.7 + c[i]) * k[i];
                assert_eq!(out[i], v);
                serial += v;
            }
            assert!((s - serial).abs() <= 1e-14 * (1.0 + serial.abs()));
        }
    }
}
