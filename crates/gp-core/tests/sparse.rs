//! The sparse approximations against the exact GP (inducing inputs = training inputs), against a
//! direct dense evaluation of their formulas, and their gradients against finite differences.

use crate::common;

use common::{random_inputs, rng};
use faer::{Mat, MatRef};
use gp_core::{
    CholeskyFactor, ExactGp, GpError, JitterPolicy, SparseFitConfig, SparseGp, SparseMethod,
    SquaredExponential, fit_sparse, select_inducing, sparse_bound_and_gradient,
};
use proptest::prelude::*;

const METHODS: [SparseMethod; 2] = [SparseMethod::Vfe, SparseMethod::Fitc];

fn problem(seed: u64, n: usize, d: usize) -> (Mat<f64>, Vec<f64>) {
    let mut r = rng(seed);
    let x = random_inputs(&mut r, n, d, 2.0);
    let y = (0..n)
        .map(|i| {
            (0..d)
                .map(|k| (1.3 * x[(i, k)] + k as f64).sin())
                .sum::<f64>()
        })
        .collect();
    (x, y)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// log N(y | 0, Q + Λ) − [VFE] tr(K − Q)/(2σ²), with Q = K_nm K_mm⁻¹ K_mn formed densely.
fn dense_formula(
    x: MatRef<'_, f64>,
    y: &[f64],
    kernel: &SquaredExponential,
    noise: f64,
    z: MatRef<'_, f64>,
    method: SparseMethod,
) -> f64 {
    let n = x.nrows();
    let kmm = kernel.gram(z).unwrap();
    let kmn = kernel.cross(z, x).unwrap();
    let f = CholeskyFactor::new(kmm.as_ref(), &JitterPolicy::none()).unwrap();
    let mut sol = kmn.clone();
    f.solve_in_place(sol.as_mut());
    let q = kmn.transpose() * &sol;
    let mut sigma = q.clone();
    let mut trace = 0.0;
    for i in 0..n {
        let gap = kernel.variance() - q[(i, i)];
        trace += gap;
        sigma[(i, i)] += match method {
            SparseMethod::Vfe => noise,
            SparseMethod::Fitc => noise + gap,
        };
    }
    let c = CholeskyFactor::new(sigma.as_ref(), &JitterPolicy::none()).unwrap();
    let alpha = c.solve_vec(y);
    let quad: f64 = y.iter().zip(&alpha).map(|(a, b)| a * b).sum();
    let mut v =
        -0.5 * quad - 0.5 * c.log_det() - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    if method == SparseMethod::Vfe {
        v -= 0.5 * trace / noise;
    }
    v
}

#[test]
fn inducing_inputs_at_the_training_inputs_give_the_exact_gp() {
    // K(X, X) itself is factorised without noise: short length scales keep it well conditioned.
    for (seed, n, d, l) in [(1, 12, 1, 0.3), (2, 40, 3, 0.6)] {
        let (x, y) = problem(seed, n, d);
        let kernel = SquaredExponential::new(1.7, vec![l; d]).unwrap();
        let noise = 0.05;
        let exact =
            ExactGp::fit(x.as_ref(), &y, kernel.clone(), noise, &JitterPolicy::none()).unwrap();
        let (xt, _) = problem(seed + 10, 25, d);
        let pe = exact.predict(xt.as_ref()).unwrap();
        for method in METHODS {
            let gp = SparseGp::new(
                x.as_ref(),
                &y,
                kernel.clone(),
                noise,
                x.as_ref(),
                method,
                &JitterPolicy::none(),
            )
            .unwrap();
            let lml = exact.log_marginal_likelihood();
            assert!(
                rel(gp.bound(), lml) < 1e-8,
                "{method:?}: {} vs {lml}",
                gp.bound()
            );
            let ps = gp.predict(xt.as_ref()).unwrap();
            for j in 0..xt.nrows() {
                assert!((ps.mean[j] - pe.mean[j]).abs() < 1e-8 * (1.0 + pe.mean[j].abs()));
                assert!((ps.variance[j] - pe.variance[j]).abs() < 1e-8 * kernel.variance());
            }
        }
    }
}

#[test]
fn vfe_and_fitc_match_a_dense_evaluation_of_their_formulas() {
    for (seed, n, m, d) in [(3, 50, 8, 2), (4, 31, 12, 3), (5, 1500, 20, 2)] {
        let (x, y) = problem(seed, n, d);
        let z = select_inducing(x.as_ref(), m, &mut rng(seed)).unwrap();
        let kernel = SquaredExponential::new(0.9, vec![0.6, 1.4, 1.0][..d].to_vec()).unwrap();
        for method in METHODS {
            let noise = 0.02;
            let gp = SparseGp::new(
                x.as_ref(),
                &y,
                kernel.clone(),
                noise,
                z.as_ref(),
                method,
                &JitterPolicy::none(),
            )
            .unwrap();
            let want = dense_formula(x.as_ref(), &y, &kernel, noise, z.as_ref(), method);
            assert!(
                rel(gp.bound(), want) < 1e-9,
                "{method:?} n {n}: {} vs {want}",
                gp.bound()
            );
        }
        // VFE is a lower bound on the exact log likelihood.
        let exact =
            ExactGp::fit(x.as_ref(), &y, kernel.clone(), 0.02, &JitterPolicy::none()).unwrap();
        let vfe = SparseGp::new(
            x.as_ref(),
            &y,
            kernel,
            0.02,
            z.as_ref(),
            SparseMethod::Vfe,
            &JitterPolicy::none(),
        )
        .unwrap();
        assert!(vfe.bound() <= exact.log_marginal_likelihood());
    }
}

/// The predictive against its dense formula: mean k*ᵀ S K_mn Λ⁻¹ y, variance
/// s² − k*ᵀ K_mm⁻¹ k* + k*ᵀ S k*, S = (K_mm + K_mn Λ⁻¹ K_nm)⁻¹.
#[test]
fn predictions_match_the_dense_formula() {
    let (x, y) = problem(6, 80, 2);
    let z = select_inducing(x.as_ref(), 10, &mut rng(6)).unwrap();
    let (xt, _) = problem(7, 9, 2);
    let kernel = SquaredExponential::new(1.2, vec![0.7, 1.1]).unwrap();
    let noise = 0.03;
    for method in METHODS {
        let gp = SparseGp::new(
            x.as_ref(),
            &y,
            kernel.clone(),
            noise,
            z.as_ref(),
            method,
            &JitterPolicy::none(),
        )
        .unwrap();
        let kmm = kernel.gram(z.as_ref()).unwrap();
        let kmn = kernel.cross(z.as_ref(), x.as_ref()).unwrap();
        let fm = CholeskyFactor::new(kmm.as_ref(), &JitterPolicy::none()).unwrap();
        let mut sol = kmn.clone();
        fm.solve_in_place(sol.as_mut());
        let lam: Vec<f64> = (0..x.nrows())
            .map(|i| {
                let q: f64 = (0..z.nrows()).map(|k| kmn[(k, i)] * sol[(k, i)]).sum();
                match method {
                    SparseMethod::Vfe => noise,
                    SparseMethod::Fitc => noise + kernel.variance() - q,
                }
            })
            .collect();
        let scaled = Mat::from_fn(z.nrows(), x.nrows(), |k, i| kmn[(k, i)] / lam[i]);
        let a = &kmm + &scaled * kmn.transpose();
        let fa = CholeskyFactor::new(a.as_ref(), &JitterPolicy::none()).unwrap();
        let b: Vec<f64> = (0..z.nrows())
            .map(|k| (0..x.nrows()).map(|i| scaled[(k, i)] * y[i]).sum())
            .collect();
        let w = fa.solve_vec(&b);
        let ks = kernel.cross(z.as_ref(), xt.as_ref()).unwrap();
        let p = gp.predict(xt.as_ref()).unwrap();
        for j in 0..xt.nrows() {
            let kj: Vec<f64> = (0..z.nrows()).map(|k| ks[(k, j)]).collect();
            let mean: f64 = kj.iter().zip(&w).map(|(a, b)| a * b).sum();
            let (s1, s2) = (fm.solve_vec(&kj), fa.solve_vec(&kj));
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
            let var = kernel.variance() - dot(&kj, &s1) + dot(&kj, &s2);
            assert!(
                (p.mean[j] - mean).abs() < 1e-9 * (1.0 + mean.abs()),
                "{method:?}"
            );
            assert!(
                (p.variance[j] - var).abs() < 1e-9,
                "{method:?}: {} vs {var}",
                p.variance[j]
            );
        }
    }
}

fn flat(g: &gp_core::SparseGradient) -> Vec<f64> {
    let mut v = vec![g.variance];
    v.extend(&g.lengthscales);
    v.push(g.noise_variance);
    for k in 0..g.inducing.nrows() {
        for d in 0..g.inducing.ncols() {
            v.push(g.inducing[(k, d)]);
        }
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Every component of the analytic gradient (s², l, σ², Z) against central differences.
    #[test]
    fn gradients_match_finite_differences(
        seed in 0u64..1000,
        s2 in 0.3f64..3.0,
        l0 in 0.4f64..2.0,
        l1 in 0.4f64..2.0,
        noise in 0.01f64..0.5,
        fitc in any::<bool>(),
    ) {
        let method = if fitc { SparseMethod::Fitc } else { SparseMethod::Vfe };
        let (x, y) = problem(seed, 25, 2);
        let z = select_inducing(x.as_ref(), 6, &mut rng(seed + 1)).unwrap();
        let jitter = JitterPolicy::default();
        let eval = |p: &[f64]| {
            let kernel = SquaredExponential::new(p[0], vec![p[1], p[2]]).unwrap();
            let zp = Mat::from_fn(z.nrows(), 2, |k, d| p[4 + 2 * k + d]);
            sparse_bound_and_gradient(x.as_ref(), &y, &kernel, p[3], zp.as_ref(), method, &jitter)
                .unwrap()
        };
        let mut p0 = vec![s2, l0, l1, noise];
        for k in 0..z.nrows() {
            p0.extend([z[(k, 0)], z[(k, 1)]]);
        }
        let (_, g) = eval(&p0);
        let g = flat(&g);
        for i in 0..p0.len() {
            let h = 1e-5 * p0[i].abs().max(0.1);
            let (mut up, mut dn) = (p0.clone(), p0.clone());
            up[i] += h;
            dn[i] -= h;
            let fd = (eval(&up).0 - eval(&dn).0) / (2.0 * h);
            prop_assert!(
                (fd - g[i]).abs() <= 1e-5 * (1.0 + fd.abs()),
                "{method:?} parameter {i}: analytic {} vs finite difference {fd}", g[i]
            );
        }
    }
}

#[test]
fn inducing_selection_is_seeded_and_spreads_out() {
    let (x, _) = problem(8, 500, 2);
    let a = select_inducing(x.as_ref(), 30, &mut rng(1)).unwrap();
    let b = select_inducing(x.as_ref(), 30, &mut rng(1)).unwrap();
    let c = select_inducing(x.as_ref(), 30, &mut rng(2)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    // Distinct points: no two chosen rows coincide.
    for i in 0..30 {
        for j in 0..i {
            assert!((0..2).any(|d| a[(i, d)] != a[(j, d)]));
        }
    }
    // Duplicated data: fewer distinct points than asked for come back.
    let dup = Mat::from_fn(50, 1, |i, _| (i % 4) as f64);
    assert_eq!(
        select_inducing(dup.as_ref(), 10, &mut rng(0))
            .unwrap()
            .nrows(),
        4
    );
}

#[test]
fn a_singular_k_zz_gets_jitter_or_a_clear_error() {
    let (x, y) = problem(9, 40, 1);
    // Two identical inducing inputs: K_ZZ is singular.
    let z = Mat::from_fn(4, 1, |k, _| [0.1, 0.5, 0.5, -1.0][k]);
    let kernel = SquaredExponential::new(1.0, vec![1.0]).unwrap();
    let gp = SparseGp::new(
        x.as_ref(),
        &y,
        kernel.clone(),
        0.01,
        z.as_ref(),
        SparseMethod::Vfe,
        &JitterPolicy::default(),
    )
    .unwrap();
    assert!(gp.jitter() > 0.0);
    assert!(gp.bound().is_finite());
    let err = SparseGp::new(
        x.as_ref(),
        &y,
        kernel.clone(),
        0.01,
        z.as_ref(),
        SparseMethod::Vfe,
        &JitterPolicy::none(),
    )
    .unwrap_err();
    assert!(
        matches!(err, GpError::CholeskyFailed { size: 4, .. }),
        "{err:?}"
    );
    let err = SparseGp::new(
        x.as_ref(),
        &y,
        kernel,
        0.0,
        z.as_ref(),
        SparseMethod::Vfe,
        &JitterPolicy::default(),
    )
    .unwrap_err();
    assert!(
        matches!(err, GpError::InvalidHyperparameter { .. }),
        "{err:?}"
    );
}

#[test]
fn fitting_raises_the_bound_and_optimising_inducing_inputs_raises_it_further() {
    let (x, y) = problem(10, 400, 2);
    let mut config = SparseFitConfig {
        inducing: 12,
        ..Default::default()
    };
    config.gp.restarts = 1;
    let fixed = fit_sparse(x.as_ref(), &y, &config.check(2).unwrap(), &mut rng(0)).unwrap();
    let start = fixed.optimisation.starts[0].initial_value.unwrap();
    assert!(fixed.gp.bound() > start);
    let again = fit_sparse(x.as_ref(), &y, &config.check(2).unwrap(), &mut rng(0)).unwrap();
    assert_eq!(again.gp.bound().to_bits(), fixed.gp.bound().to_bits());
    config.optimise_inducing = true;
    let moved = fit_sparse(x.as_ref(), &y, &config.check(2).unwrap(), &mut rng(0)).unwrap();
    assert!(moved.gp.bound() >= fixed.gp.bound() - 1e-6 * fixed.gp.bound().abs());
    assert_ne!(moved.gp.inducing(), fixed.gp.inducing());
}

/// Data of several chunks (the passes visit 1,024 rows at a time, in parallel): the gradient
/// still matches finite differences, and the bound and gradient are bit for bit the same on
/// one thread and on three.
#[test]
fn chunked_passes_are_exact_and_independent_of_the_thread_count() {
    let (x, y) = problem(21, 2600, 2);
    let z = select_inducing(x.as_ref(), 10, &mut rng(22)).unwrap();
    let jitter = JitterPolicy::default();
    for method in METHODS {
        let eval = |p: &[f64]| {
            let kernel = SquaredExponential::new(p[0], vec![p[1], p[2]]).unwrap();
            let zp = Mat::from_fn(z.nrows(), 2, |k, d| p[4 + 2 * k + d]);
            sparse_bound_and_gradient(x.as_ref(), &y, &kernel, p[3], zp.as_ref(), method, &jitter)
                .unwrap()
        };
        let mut p0 = vec![1.2, 0.7, 1.1, 0.05];
        for k in 0..z.nrows() {
            p0.extend([z[(k, 0)], z[(k, 1)]]);
        }
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| eval(&p0))
        };
        let ((v1, g1), (v3, g3)) = (on(1), on(3));
        assert_eq!(v1.to_bits(), v3.to_bits(), "{method:?}");
        let (g1, g3) = (flat(&g1), flat(&g3));
        assert!(
            g1.iter().zip(&g3).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{method:?}: the gradient depends on the thread count"
        );
        // Every hyperparameter and two inducing coordinates.
        for i in [0, 1, 2, 3, 4, 9] {
            let h = 1e-5 * p0[i].abs().max(0.1);
            let (mut up, mut dn) = (p0.clone(), p0.clone());
            up[i] += h;
            dn[i] -= h;
            let fd = (eval(&up).0 - eval(&dn).0) / (2.0 * h);
            assert!(
                (fd - g1[i]).abs() <= 1e-5 * (1.0 + fd.abs()),
                "{method:?} parameter {i}: analytic {} vs finite difference {fd}",
                g1[i]
            );
        }
    }
}
