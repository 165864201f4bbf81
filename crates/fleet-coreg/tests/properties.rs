use std::sync::Arc;

use fleet_coreg::{CoregFitConfig, FleetData, FleetGp, FleetKernel, IcmGp, IcmKernel, SolverKind};
use gp_core::faer::{Mat, Side};
use gp_core::{JitterPolicy, ParamSetting};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_fleet(rng: &mut ChaCha8Rng, sizes: &[usize], dims: usize) -> FleetData {
    let members = sizes
        .iter()
        .enumerate()
        .map(|(m, &n)| {
            let x = Mat::from_fn(n, dims, |_, _| rng.random::<f64>() * 3.0 - 1.5);
            let y = (0..n)
                .map(|i| {
                    (1.0 + 0.3 * m as f64) * x[(i, 0)].sin() + 0.2 * gp_core::standard_normal(rng)
                })
                .collect();
            (x, y)
        })
        .collect();
    FleetData::new(members).unwrap()
}

fn random_kernel(rng: &mut ChaCha8Rng, m: usize, target: usize, dims: usize) -> FleetKernel {
    let w = |rng: &mut ChaCha8Rng| (0..m - 1).map(|_| gp_core::standard_normal(rng)).collect();
    let (wt, ws) = (w(rng), w(rng));
    let alpha: Vec<f64> = (0..m).map(|_| 0.2 + rng.random::<f64>()).collect();
    let ls = (0..dims).map(|_| 0.4 + 1.5 * rng.random::<f64>()).collect();
    FleetKernel::new(m, target, wt, ws, &alpha, ls).unwrap()
}

fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// G is symmetric PSD for any parameters, fleet size and target; corr(G) is a correlation matrix.
    #[test]
    fn g_is_psd_and_corr_is_a_correlation(
        m in 1usize..=12,
        target_pick in 0usize..12,
        seed in any::<u64>(),
        scale in 0.01f64..100.0,
        zero_alpha in any::<bool>(),
    ) {
        let target = target_pick % m;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let w = |rng: &mut ChaCha8Rng| (0..m - 1).map(|_| scale * gp_core::standard_normal(rng)).collect::<Vec<_>>();
        let (wt, ws) = (w(&mut rng), w(&mut rng));
        let alpha: Vec<f64> = (0..m).map(|i| if zero_alpha && i % 2 == 0 { 0.0 } else { scale * gp_core::standard_normal(&mut rng) }).collect();
        let k = FleetKernel::new(m, target, wt, ws, &alpha, vec![1.0]).unwrap();
        let g = k.g();
        let trace: f64 = (0..m).map(|i| g[(i, i)]).sum();
        for a in 0..m {
            for b in 0..m {
                prop_assert_eq!(g[(a, b)], g[(b, a)]);
                if a != b && a != target && b != target {
                    prop_assert_eq!(g[(a, b)], 0.0, "sources must be uncoupled");
                }
            }
        }
        let eig = g.self_adjoint_eigenvalues(Side::Lower).unwrap();
        let min = eig.iter().cloned().fold(f64::INFINITY, f64::min);
        prop_assert!(min >= -1e-10 * trace, "smallest eigenvalue {min}, trace {trace}");
        let c = k.correlation();
        for a in 0..m {
            prop_assert_eq!(c[(a, a)], 1.0);
            for b in 0..m {
                prop_assert!((-1.0..=1.0).contains(&c[(a, b)]));
                prop_assert_eq!(c[(a, b)], c[(b, a)]);
            }
        }
        prop_assert_eq!(k.n_g_params(), 3 * m - 2);
    }

    /// The block and dense solvers agree on random fleets with uneven (possibly empty) sources.
    #[test]
    fn block_and_dense_agree(
        seed in any::<u64>(),
        m in 1usize..=5,
        target_pick in 0usize..5,
        sizes in proptest::collection::vec(0usize..25, 5),
        nt in 1usize..15,
        dims in 1usize..=3,
        noise in prop_oneof![Just(1e-2), Just(0.3), Just(1e-6)],
    ) {
        let target = target_pick % m;
        let mut sizes: Vec<usize> = sizes[..m].to_vec();
        sizes[target] = nt;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let data = Arc::new(random_fleet(&mut rng, &sizes, dims));
        let kernel = random_kernel(&mut rng, m, target, dims);
        let jitter = JitterPolicy::default();
        let block = FleetGp::new(data.clone(), target, kernel.clone(), noise, SolverKind::Block, &jitter).unwrap();
        let dense = FleetGp::new(data.clone(), target, kernel, noise, SolverKind::Dense, &jitter).unwrap();
        prop_assert_eq!(block.jitter() > 0.0, dense.jitter() > 0.0);
        let tol = if block.jitter() > 0.0 || noise < 1e-3 { 1e-5 } else { 1e-9 };
        let (lb, ld) = (block.log_marginal_likelihood(), dense.log_marginal_likelihood());
        prop_assert!(rel_close(lb, ld, tol), "lml block {lb} dense {ld}");
        let (gb, gd) = (block.gradient().unwrap(), dense.gradient().unwrap());
        let grad_tol = if tol > 1e-9 { 1e-3 } else { 1e-7 };
        for (a, b) in gb.lengthscales.iter().chain(&gb.g_params).chain([&gb.noise_variance])
            .zip(gd.lengthscales.iter().chain(&gd.g_params).chain([&gd.noise_variance]))
        {
            prop_assert!(rel_close(*a, *b, grad_tol), "gradient block {a} dense {b}");
        }
        let xs = Mat::from_fn(9, dims, |_, _| rng.random::<f64>() * 4.0 - 2.0);
        let (pb, pd) = (block.predict(xs.as_ref()).unwrap(), dense.predict(xs.as_ref()).unwrap());
        let scale = kernel_scale(&block);
        for i in 0..9 {
            prop_assert!((pb.mean[i] - pd.mean[i]).abs() <= tol.sqrt().min(1e-6) * (1.0 + pd.mean[i].abs()) * scale,
                "mean block {} dense {}", pb.mean[i], pd.mean[i]);
            prop_assert!((pb.variance[i] - pd.variance[i]).abs() <= tol.sqrt().min(1e-6) * scale,
                "variance block {} dense {}", pb.variance[i], pd.variance[i]);
            prop_assert!(pb.variance[i] >= 0.0);
        }
    }
}

fn kernel_scale(gp: &FleetGp) -> f64 {
    let g = gp.g();
    let t = gp.target();
    1.0 + g[(t, t)]
}

fn fd_check(name: &str, analytic: &[f64], x0: &[f64], f: impl Fn(&[f64]) -> f64) {
    for k in 0..x0.len() {
        let h = 1e-5 * x0[k].abs().max(0.1);
        let mut up = x0.to_vec();
        up[k] += h;
        let mut dn = x0.to_vec();
        dn[k] -= h;
        let fd = (f(&up) - f(&dn)) / (2.0 * h);
        let scale = fd.abs().max(analytic[k].abs()).max(1e-2);
        assert!(
            (fd - analytic[k]).abs() / scale < 1e-5,
            "{name}[{k}]: analytic {} finite difference {fd}",
            analytic[k]
        );
    }
}

#[test]
fn fleet_gradient_matches_finite_differences_for_every_parameter_kind() {
    for (m, target) in [(3, 0), (4, 2), (1, 0)] {
        let mut rng = ChaCha8Rng::seed_from_u64(10 + m as u64);
        let sizes: Vec<usize> = (0..m)
            .map(|i| if i == target { 6 } else { 9 + i })
            .collect();
        let data = Arc::new(random_fleet(&mut rng, &sizes, 2));
        let kernel = random_kernel(&mut rng, m, target, 2);
        let noise = 0.05;
        for solver in [SolverKind::Block, SolverKind::Dense] {
            let lml = |ls: &[f64], g: &[f64], noise: f64| {
                let k = kernel.with_params(g, ls.to_vec()).unwrap();
                FleetGp::new(
                    data.clone(),
                    target,
                    k,
                    noise,
                    solver,
                    &JitterPolicy::none(),
                )
                .unwrap()
                .log_marginal_likelihood()
            };
            let gp = FleetGp::new(
                data.clone(),
                target,
                kernel.clone(),
                noise,
                solver,
                &JitterPolicy::none(),
            )
            .unwrap();
            let grad = gp.fleet_gradient().unwrap();
            let (ls, gp0) = (kernel.lengthscales().to_vec(), kernel.g_params());
            fd_check("lengthscales", &grad.lengthscales, &ls, |x| {
                lml(x, &gp0, noise)
            });
            let n = m - 1;
            let with = |range: std::ops::Range<usize>, x: &[f64]| {
                let mut g = gp0.clone();
                g[range].copy_from_slice(x);
                g
            };
            fd_check("w_target", &grad.w_target, &gp0[..n], |x| {
                lml(&ls, &with(0..n, x), noise)
            });
            fd_check("w_source", &grad.w_source, &gp0[n..2 * n], |x| {
                lml(&ls, &with(n..2 * n, x), noise)
            });
            fd_check("kappa", &grad.kappa, &gp0[2 * n..], |x| {
                lml(&ls, &with(2 * n..3 * n + 1, x), noise)
            });
            let alpha = kernel.alpha();
            fd_check("alpha", &grad.alpha, &alpha, |a| {
                let kappa: Vec<f64> = a.iter().map(|v| v * v).collect();
                lml(&ls, &with(2 * n..3 * n + 1, &kappa), noise)
            });
            fd_check("noise", &[grad.noise_variance], &[noise], |x| {
                lml(&ls, &gp0, x[0])
            });
        }
    }
}

#[test]
fn icm_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let data = Arc::new(random_fleet(&mut rng, &[5, 8, 7], 2));
    // Every rank of W: one latent shared by the fleet (1), two, the full rank (3).
    for rank in 1..=3 {
        let w: Vec<f64> = (0..3 * rank)
            .map(|_| gp_core::standard_normal(&mut rng) * 0.7)
            .collect();
        let kernel = IcmKernel::new(3, w, vec![0.2, 0.5, 0.3], vec![0.9, 1.4]).unwrap();
        assert_eq!((kernel.rank(), kernel.n_g_params()), (rank, 3 * rank + 3));
        let noise = 0.05;
        let lml = |ls: &[f64], g: &[f64]| {
            let k = kernel.with_params(g, ls.to_vec()).unwrap();
            IcmGp::new(
                data.clone(),
                1,
                k,
                noise,
                SolverKind::Dense,
                &JitterPolicy::none(),
            )
            .unwrap()
            .log_marginal_likelihood()
        };
        let gp = IcmGp::new(
            data.clone(),
            1,
            kernel.clone(),
            noise,
            SolverKind::Dense,
            &JitterPolicy::none(),
        )
        .unwrap();
        let grad = gp.gradient().unwrap();
        let (ls, g0) = (kernel.lengthscales().to_vec(), kernel.g_params());
        fd_check("icm lengthscales", &grad.lengthscales, &ls, |x| lml(x, &g0));
        fd_check("icm W and kappa", &grad.g_params, &g0, |x| lml(&ls, x));
        // ICM refuses the block solver (its G couples sources).
        assert!(
            IcmGp::new(
                data.clone(),
                1,
                kernel,
                noise,
                SolverKind::Block,
                &JitterPolicy::none()
            )
            .is_err()
        );
    }
    // W's length must be M·r with 1 ≤ r ≤ M.
    for len in [0, 4, 12] {
        assert!(IcmKernel::new(3, vec![0.1; len], vec![0.2; 3], vec![1.0]).is_err());
    }
}

#[test]
fn a_rank_one_icm_correlates_many_copies_of_one_member_with_the_target() {
    // Four members with the same function (a target and three copies of its source, each with
    // its own noisy samples): a rank-1 ICM puts all three at a correlation near one with the
    // target, which the fleet kernel's Σ_s ρ_s² ≤ 1 forbids.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let f = |x: f64| (2.0 * x).sin() + 0.5 * x;
    let members: Vec<(Vec<Vec<f64>>, Vec<f64>)> = (0..4)
        .map(|m| {
            let n = if m == 0 { 6 } else { 25 };
            let x: Vec<f64> = (0..n).map(|_| 4.0 * rng.random::<f64>() - 2.0).collect();
            let y = x
                .iter()
                .map(|&v| f(v) + 0.01 * gp_core::standard_normal(&mut rng))
                .collect();
            (x.into_iter().map(|v| vec![v]).collect(), y)
        })
        .collect();
    let data = Arc::new(FleetData::from_rows(&members).unwrap());
    let config = CoregFitConfig {
        noise_variance: ParamSetting::Fixed(1e-4),
        restarts: 2,
        solver: SolverKind::Dense,
        ..Default::default()
    }
    .check(1)
    .unwrap();
    let icm = IcmGp::fit_rank(data.clone(), 0, 1, &config, &mut rng).unwrap();
    assert_eq!(icm.kernel().rank(), 1);
    let corr = icm.kernel().correlation();
    for s in 1..4 {
        assert!(
            corr[(0, s)].abs() > 0.95,
            "rank 1: ρ_{s} = {}",
            corr[(0, s)]
        );
    }
    let fleet = FleetGp::fit(data.clone(), 0, &config, &mut rng).unwrap();
    let rho: Vec<f64> = fleet.kernel().target_correlation();
    let sum_sq: f64 = rho.iter().skip(1).map(|r| r * r).sum();
    assert!(sum_sq <= 1.0 + 1e-9, "fleet: Σρ² = {sum_sq}");
    assert!(IcmGp::fit_rank(data.clone(), 0, 0, &config, &mut rng).is_err());
    assert!(IcmGp::fit_rank(data, 0, 5, &config, &mut rng).is_err());
}

/// Central differences of G (M × M) against `derivatives`, one per parameter of `p0`.
fn assert_g_derivatives(p0: &[f64], derivatives: &[Mat<f64>], g_at: impl Fn(&[f64]) -> Mat<f64>) {
    assert_eq!(derivatives.len(), p0.len());
    for (k, d) in derivatives.iter().enumerate() {
        let h = 1e-6;
        let mut up = p0.to_vec();
        up[k] += h;
        let mut dn = p0.to_vec();
        dn[k] -= h;
        let (gu, gd) = (g_at(&up), g_at(&dn));
        for a in 0..d.nrows() {
            for b in 0..d.ncols() {
                assert!(((gu[(a, b)] - gd[(a, b)]) / (2.0 * h) - d[(a, b)]).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn g_derivatives_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let fleet = random_kernel(&mut rng, 4, 1, 1);
    assert_g_derivatives(&fleet.g_params(), &fleet.g_derivatives(), |p| {
        fleet.with_params(p, vec![1.0]).unwrap().g()
    });
    for rank in 1..=3 {
        let w: Vec<f64> = (0..3 * rank).map(|i| 0.1 * i as f64 - 0.3).collect();
        let icm = IcmKernel::new(3, w, vec![0.1, 0.2, 0.3], vec![1.0]).unwrap();
        assert_g_derivatives(&icm.g_params(), &icm.g_derivatives(), |p| {
            icm.with_params(p, vec![1.0]).unwrap().g()
        });
    }
}

#[test]
fn a_single_member_fleet_is_a_plain_gp() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let data = random_fleet(&mut rng, &[12], 2);
    let kernel = FleetKernel::new(1, 0, vec![], vec![], &[1.3], vec![0.8, 1.1]).unwrap();
    let xs = Mat::from_fn(4, 2, |i, j| 0.3 * i as f64 - 0.2 * j as f64);
    let fleet = FleetGp::new(
        data.clone(),
        0,
        kernel,
        0.02,
        SolverKind::Block,
        &JitterPolicy::none(),
    )
    .unwrap();
    let plain = gp_core::ExactGp::fit(
        data.x(0),
        data.y(0),
        gp_core::SquaredExponential::new(1.3 * 1.3, vec![0.8, 1.1]).unwrap(),
        0.02,
        &JitterPolicy::none(),
    )
    .unwrap();
    assert!(rel_close(
        fleet.log_marginal_likelihood(),
        plain.log_marginal_likelihood(),
        1e-12
    ));
    let (a, b) = (
        fleet.predict(xs.as_ref()).unwrap(),
        plain.predict(xs.as_ref()).unwrap(),
    );
    for i in 0..4 {
        assert!(
            rel_close(a.mean[i], b.mean[i], 1e-10)
                && rel_close(a.variance[i], b.variance[i], 1e-10)
        );
    }
}
