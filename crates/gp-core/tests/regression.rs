use crate::common;

use common::*;
use faer::Mat;
use gp_core::{
    ExactGp, GpError, JitterPolicy, SquaredExponential, log_marginal_likelihood_and_gradient,
};
use proptest::prelude::*;

fn lml_of(x: &Mat<f64>, y: &[f64], p: &[f64]) -> f64 {
    let d = x.ncols();
    let k = SquaredExponential::new(p[0], p[1..=d].to_vec()).unwrap();
    ExactGp::fit(x.as_ref(), y, k, p[d + 1], &JitterPolicy::none())
        .unwrap()
        .log_marginal_likelihood()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The analytic gradient against central finite differences on well-conditioned problems.
    #[test]
    fn gradient_matches_finite_differences(
        seed in 0u64..10_000,
        n in 2usize..25,
        d in 1usize..4,
        s2 in 0.2f64..5.0,
        noise in 0.05f64..1.0,
        ls in proptest::collection::vec(0.3f64..3.0, 3),
    ) {
        let mut r = rng(seed);
        let x = random_inputs(&mut r, n, d, 2.0);
        let y: Vec<f64> = (0..n).map(|_| gp_core::standard_normal(&mut r)).collect();
        let mut p = vec![s2];
        p.extend_from_slice(&ls[..d]);
        p.push(noise);
        let kernel = SquaredExponential::new(s2, ls[..d].to_vec()).unwrap();
        let (_, g) = log_marginal_likelihood_and_gradient(x.as_ref(), &y, &kernel, noise, &JitterPolicy::none()).unwrap();
        let mut analytic = vec![g.variance];
        analytic.extend(g.lengthscales);
        analytic.push(g.noise_variance);
        for k in 0..p.len() {
            let h = 1e-5 * p[k];
            let mut up = p.clone();
            up[k] += h;
            let mut dn = p.clone();
            dn[k] -= h;
            let fd = (lml_of(&x, &y, &up) - lml_of(&x, &y, &dn)) / (2.0 * h);
            let scale = fd.abs().max(analytic[k].abs()).max(1e-3);
            prop_assert!((fd - analytic[k]).abs() / scale < 1e-5,
                "param {k}: analytic {} finite difference {fd}", analytic[k]);
        }
    }
}

#[test]
fn posterior_matches_dense_computation() {
    let mut r = rng(3);
    for (n, d) in [(1, 1), (5, 2), (30, 3)] {
        let x = random_inputs(&mut r, n, d, 1.5);
        let xs = random_inputs(&mut r, 7, d, 2.0);
        let y: Vec<f64> = (0..n).map(|_| gp_core::standard_normal(&mut r)).collect();
        let (s2, ls, noise) = (1.7, vec![0.8, 1.3, 0.6][..d].to_vec(), 0.03);
        let gp = ExactGp::fit(
            x.as_ref(),
            &y,
            SquaredExponential::new(s2, ls.clone()).unwrap(),
            noise,
            &JitterPolicy::none(),
        )
        .unwrap();
        let p = gp.predict(xs.as_ref()).unwrap();
        let pn = gp.predict_noisy(xs.as_ref()).unwrap();

        let c = Mat::from_fn(n, n, |i, j| {
            se(&row(&x, i), &row(&x, j), s2, &ls) + if i == j { noise } else { 0.0 }
        });
        let c_inv = gauss_jordan_inverse(&c);
        for t in 0..xs.nrows() {
            let k: Vec<f64> = (0..n)
                .map(|i| se(&row(&xs, t), &row(&x, i), s2, &ls))
                .collect();
            let ci_k: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| c_inv[(i, j)] * k[j]).sum())
                .collect();
            let ci_y: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| c_inv[(i, j)] * y[j]).sum())
                .collect();
            let mean: f64 = k.iter().zip(&ci_y).map(|(a, b)| a * b).sum();
            let var = s2 - k.iter().zip(&ci_k).map(|(a, b)| a * b).sum::<f64>();
            assert!(
                (p.mean[t] - mean).abs() < 1e-10 * (1.0 + mean.abs()),
                "mean {} vs {mean}",
                p.mean[t]
            );
            assert!(
                (p.variance[t] - var).abs() < 1e-10 * (1.0 + var.abs()),
                "var {} vs {var}",
                p.variance[t]
            );
            assert!(p.variance[t] >= 0.0);
            assert!((pn.variance[t] - var - noise).abs() < 1e-10);
        }
        // The log marginal likelihood from the same dense quantities.
        let quad: f64 = (0..n)
            .map(|i| y[i] * (0..n).map(|j| c_inv[(i, j)] * y[j]).sum::<f64>())
            .sum();
        let l = c.llt(faer::Side::Lower).unwrap();
        let logdet: f64 = (0..n).map(|i| 2.0 * l.L()[(i, i)].ln()).sum();
        let lml = -0.5 * quad - 0.5 * logdet - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
        assert!((gp.log_marginal_likelihood() - lml).abs() < 1e-9 * (1.0 + lml.abs()));
    }
}

#[test]
fn mean_interpolates_training_targets_with_tiny_noise() {
    let mut r = rng(11);
    let x = random_inputs(&mut r, 12, 2, 3.0);
    let y: Vec<f64> = (0..12).map(|i| (i as f64).sin()).collect();
    let gp = ExactGp::fit(
        x.as_ref(),
        &y,
        SquaredExponential::new(1.0, vec![1.0, 1.0]).unwrap(),
        1e-10,
        &JitterPolicy::default(),
    )
    .unwrap();
    let p = gp.predict(x.as_ref()).unwrap();
    for i in 0..12 {
        assert!((p.mean[i] - y[i]).abs() < 1e-5, "{} vs {}", p.mean[i], y[i]);
        assert!(p.variance[i] < 1e-5 && p.variance[i] >= 0.0);
    }
}

#[test]
fn variance_is_never_negative_on_near_singular_problems() {
    // Duplicated inputs and zero noise: the jitter path, then predictions at and near the data.
    let mut r = rng(5);
    let base = random_inputs(&mut r, 20, 2, 1.0);
    let x = Mat::from_fn(40, 2, |i, j| base[(i % 20, j)]);
    let y: Vec<f64> = (0..40).map(|i| ((i % 20) as f64).cos()).collect();
    let gp = ExactGp::fit(
        x.as_ref(),
        &y,
        SquaredExponential::new(2.0, vec![3.0, 3.0]).unwrap(),
        0.0,
        &JitterPolicy::default(),
    )
    .unwrap();
    assert!(
        gp.jitter() > 0.0,
        "duplicated inputs without noise need jitter"
    );
    let xs = random_inputs(&mut r, 200, 2, 1.2);
    for v in gp
        .predict(xs.as_ref())
        .unwrap()
        .variance
        .iter()
        .chain(gp.predict(x.as_ref()).unwrap().variance.iter())
    {
        assert!(*v >= 0.0 && v.is_finite());
    }
}

#[test]
fn jitter_policy_reports_and_bounds() {
    // A rank-one matrix needs jitter; the reported jitter is a power-of-ten multiple of mean(diag).
    let a = Mat::from_fn(5, 5, |_, _| 2.0);
    let f = gp_core::CholeskyFactor::new(a.as_ref(), &JitterPolicy::default()).unwrap();
    let rel = f.jitter() / 2.0;
    assert!((1e-10..=1e-4).contains(&rel), "relative jitter {rel}");
    assert!((rel.log10() - rel.log10().round()).abs() < 1e-9);
    // An indefinite matrix cannot be rescued: the error names the size and the last jitter.
    let b = Mat::from_fn(3, 3, |i, j| {
        if i == j {
            if i == 0 { -1.0 } else { 1.0 }
        } else {
            0.0
        }
    });
    match gp_core::CholeskyFactor::new(b.as_ref(), &JitterPolicy::default()) {
        Err(GpError::CholeskyFailed {
            size,
            last_jitter,
            max_relative,
        }) => {
            assert_eq!(size, 3);
            assert_eq!(max_relative, 1e-4);
            assert!((last_jitter - 1e-4 / 3.0).abs() < 1e-12);
        }
        other => panic!("expected CholeskyFailed, got {other:?}"),
    }
    // No jitter allowed: a positive definite matrix factorises with jitter 0.
    let c = Mat::<f64>::identity(4, 4);
    assert_eq!(
        gp_core::CholeskyFactor::new(c.as_ref(), &JitterPolicy::none())
            .unwrap()
            .jitter(),
        0.0
    );
    // A NaN never sneaks through.
    let mut d = Mat::<f64>::identity(3, 3);
    d[(1, 0)] = f64::NAN;
    d[(0, 1)] = f64::NAN;
    assert!(matches!(
        gp_core::CholeskyFactor::new(d.as_ref(), &JitterPolicy::default()),
        Err(GpError::CholeskyFailed { .. })
    ));
}

#[test]
fn kernel_derivative_matrices_match_finite_differences() {
    let mut r = rng(2);
    let x = random_inputs(&mut r, 6, 2, 1.0);
    let k = SquaredExponential::new(1.3, vec![0.7, 1.9]).unwrap();
    let ders = k.gram_derivatives(x.as_ref()).unwrap();
    let p = [1.3, 0.7, 1.9];
    for (idx, der) in ders.iter().enumerate() {
        let h = 1e-6;
        let mut up = p;
        up[idx] += h;
        let mut dn = p;
        dn[idx] -= h;
        let ku = SquaredExponential::new(up[0], up[1..].to_vec())
            .unwrap()
            .gram(x.as_ref())
            .unwrap();
        let kd = SquaredExponential::new(dn[0], dn[1..].to_vec())
            .unwrap()
            .gram(x.as_ref())
            .unwrap();
        for i in 0..6 {
            for j in 0..6 {
                let fd = (ku[(i, j)] - kd[(i, j)]) / (2.0 * h);
                assert!(
                    (fd - der[(i, j)]).abs() < 1e-7,
                    "param {idx} ({i},{j}): {fd} vs {}",
                    der[(i, j)]
                );
            }
        }
    }
}
