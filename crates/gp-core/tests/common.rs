//! Helpers shared by the integration tests.

use faer::Mat;
use gp_core::standard_normal;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn random_inputs(rng: &mut ChaCha8Rng, n: usize, d: usize, scale: f64) -> Mat<f64> {
    Mat::from_fn(n, d, |_, _| scale * (2.0 * rng.random::<f64>() - 1.0))
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Dense inverse by Gauss–Jordan with partial pivoting: an independent check of faer's path.
pub fn gauss_jordan_inverse(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let mut m = a.clone();
    let mut inv = Mat::<f64>::identity(n, n);
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| m[(i, c)].abs().total_cmp(&m[(j, c)].abs()))
            .unwrap();
        for k in 0..n {
            let t = m[(c, k)];
            m[(c, k)] = m[(p, k)];
            m[(p, k)] = t;
            let t = inv[(c, k)];
            inv[(c, k)] = inv[(p, k)];
            inv[(p, k)] = t;
        }
        let d = m[(c, c)];
        for k in 0..n {
            m[(c, k)] /= d;
            inv[(c, k)] /= d;
        }
        for r in 0..n {
            if r != c {
                let f = m[(r, c)];
                if f != 0.0 {
                    for k in 0..n {
                        m[(r, k)] -= f * m[(c, k)];
                        inv[(r, k)] -= f * inv[(c, k)];
                    }
                }
            }
        }
    }
    inv
}

/// Naive kernel evaluation straight from the formula.
pub fn se(x: &[f64], y: &[f64], s2: f64, ls: &[f64]) -> f64 {
    let q: f64 = x
        .iter()
        .zip(y)
        .zip(ls)
        .map(|((a, b), l)| ((a - b) / l).powi(2))
        .sum();
    s2 * (-0.5 * q).exp()
}

pub fn row(m: &Mat<f64>, i: usize) -> Vec<f64> {
    (0..m.ncols()).map(|j| m[(i, j)]).collect()
}

/// A draw of f ~ GP(0, k) at the rows of x (plus tiny jitter for the factorisation).
pub fn draw_gp(rng: &mut ChaCha8Rng, x: &Mat<f64>, s2: f64, ls: &[f64]) -> Vec<f64> {
    let n = x.nrows();
    let mut k = Mat::from_fn(n, n, |i, j| se(&row(x, i), &row(x, j), s2, ls));
    for i in 0..n {
        k[(i, i)] += 1e-8 * s2;
    }
    let l = k.llt(faer::Side::Lower).unwrap();
    let l = l.L();
    let z: Vec<f64> = (0..n).map(|_| standard_normal(rng)).collect();
    (0..n)
        .map(|i| (0..=i).map(|j| l[(i, j)] * z[j]).sum())
        .collect()
}
