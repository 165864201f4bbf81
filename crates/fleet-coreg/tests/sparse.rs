//! The sparse fleet GP against the exact fleet GP (inducing inputs = all members' inputs),
//! against a dense evaluation of its formula, and its gradient against finite differences.

use faer::{Mat, MatRef};
use fleet_coreg::{
    CoregGp, FleetData, FleetKernel, IcmKernel, SolverKind, SparseCoregFitConfig, SparseCoregGp,
    SparseFleetGp,
};
use gp_core::{CholeskyFactor, JitterPolicy, SparseMethod, SquaredExponential};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const METHODS: [SparseMethod; 2] = [SparseMethod::Vfe, SparseMethod::Fitc];

fn fleet(seed: u64, sizes: &[usize], d: usize) -> FleetData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let members = sizes
        .iter()
        .enumerate()
        .map(|(a, &n)| {
            let x = Mat::from_fn(n, d, |_, _| 4.0 * rng.random::<f64>() - 2.0);
            let y = (0..n)
                .map(|i| {
                    (0..d)
                        .map(|k| (1.0 + 0.1 * a as f64) * (1.2 * x[(i, k)] + k as f64).sin())
                        .sum()
                })
                .collect();
            (x, y)
        })
        .collect();
    FleetData::new(members).unwrap()
}

fn fleet_kernel(d: usize, l: f64) -> FleetKernel {
    FleetKernel::from_kappa(
        3,
        0,
        vec![0.9, -0.4],
        vec![1.1, 0.7],
        vec![0.3, 0.2, 0.4],
        vec![l; d],
    )
    .unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn inducing_inputs_at_every_members_inputs_give_the_exact_fleet_gp() {
    let data = fleet(1, &[6, 14, 10], 2);
    let z = data.pooled().0;
    let (xt, _) = (
        Mat::from_fn(7, 2, |i, k| -1.5 + 0.4 * i as f64 + 0.3 * k as f64),
        (),
    );
    let noise = 0.02;
    let icm = IcmKernel::new(
        3,
        vec![0.8, 0.1, -0.3, 0.5, 0.9, 0.2, -0.1, 0.4, 0.7],
        vec![0.2, 0.3, 0.1],
        vec![0.5, 0.5],
    )
    .unwrap();
    for method in METHODS {
        let kernel = fleet_kernel(2, 0.5);
        let exact = CoregGp::new(
            data.clone(),
            0,
            kernel.clone(),
            noise,
            SolverKind::Block,
            &JitterPolicy::none(),
        )
        .unwrap();
        let sparse = SparseFleetGp::new(
            &data,
            0,
            kernel,
            vec![noise; 3],
            z.as_ref(),
            method,
            &JitterPolicy::none(),
        )
        .unwrap();
        let lml = exact.log_marginal_likelihood();
        assert!(
            rel(sparse.bound(), lml) < 1e-8,
            "{method:?}: {} vs {lml}",
            sparse.bound()
        );
        let (pe, ps) = (
            exact.predict(xt.as_ref()).unwrap(),
            sparse.predict(xt.as_ref()).unwrap(),
        );
        for j in 0..xt.nrows() {
            assert!((pe.mean[j] - ps.mean[j]).abs() < 1e-8 * (1.0 + pe.mean[j].abs()));
            assert!((pe.variance[j] - ps.variance[j]).abs() < 1e-8);
        }
        // The ICM kernel alike, any member predicted.
        let exact = CoregGp::new(
            data.clone(),
            2,
            icm.clone(),
            noise,
            SolverKind::Dense,
            &JitterPolicy::none(),
        )
        .unwrap();
        let sparse = SparseCoregGp::new(
            &data,
            2,
            icm.clone(),
            vec![noise; 3],
            z.as_ref(),
            method,
            &JitterPolicy::none(),
        )
        .unwrap();
        let lml = exact.log_marginal_likelihood();
        assert!(
            rel(sparse.bound(), lml) < 1e-8,
            "ICM {method:?}: {} vs {lml}",
            sparse.bound()
        );
        let (pe, ps) = (
            exact.predict(xt.as_ref()).unwrap(),
            sparse.predict(xt.as_ref()).unwrap(),
        );
        for j in 0..xt.nrows() {
            assert!((pe.mean[j] - ps.mean[j]).abs() < 1e-8 * (1.0 + pe.mean[j].abs()));
            assert!((pe.variance[j] - ps.variance[j]).abs() < 1e-8);
        }
    }
}

/// log N(y | 0, Q + Λ) − [VFE] Σ_a G_aa tr(1 − q_a)/(2σ_a²), Q_ab = G_ab K_aZ K_ZZ⁻¹ K_Zb, dense.
fn dense_formula(
    data: &FleetData,
    g: MatRef<'_, f64>,
    l: &[f64],
    noise: &[f64],
    z: MatRef<'_, f64>,
    method: SparseMethod,
) -> f64 {
    let k = SquaredExponential::unit(l.to_vec()).unwrap();
    let kzz = k.gram(z).unwrap();
    let fz = CholeskyFactor::new(kzz.as_ref(), &JitterPolicy::none()).unwrap();
    let (xall, yall) = data.pooled();
    let member: Vec<usize> = (0..data.members())
        .flat_map(|a| std::iter::repeat_n(a, data.n_samples(a)))
        .collect();
    let kzx = k.cross(z, xall.as_ref()).unwrap();
    let mut sol = kzx.clone();
    fz.solve_in_place(sol.as_mut());
    let n = yall.len();
    let q = kzx.transpose() * &sol;
    let mut sigma = Mat::from_fn(n, n, |i, j| g[(member[i], member[j])] * q[(i, j)]);
    let mut trace = 0.0;
    for i in 0..n {
        let a = member[i];
        let gap = g[(a, a)] * (1.0 - q[(i, i)]);
        trace += gap / noise[a];
        sigma[(i, i)] += match method {
            SparseMethod::Vfe => noise[a],
            SparseMethod::Fitc => noise[a] + gap,
        };
    }
    let c = CholeskyFactor::new(sigma.as_ref(), &JitterPolicy::none()).unwrap();
    let alpha = c.solve_vec(&yall);
    let quad: f64 = yall.iter().zip(&alpha).map(|(a, b)| a * b).sum();
    let mut v =
        -0.5 * quad - 0.5 * c.log_det() - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    if method == SparseMethod::Vfe {
        v -= 0.5 * trace;
    }
    v
}

#[test]
fn the_sparse_fleet_bound_matches_a_dense_evaluation_of_its_formula() {
    let data = fleet(2, &[9, 40, 25], 3);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let z = gp_core::select_inducing(data.pooled().0.as_ref(), 11, &mut rng).unwrap();
    let kernel = fleet_kernel(3, 0.9);
    let noise = vec![0.01, 0.05, 0.02];
    for method in METHODS {
        let gp = SparseFleetGp::new(
            &data,
            0,
            kernel.clone(),
            noise.clone(),
            z.as_ref(),
            method,
            &JitterPolicy::none(),
        )
        .unwrap();
        let want = dense_formula(
            &data,
            kernel.g().as_ref(),
            kernel.lengthscales(),
            &noise,
            z.as_ref(),
            method,
        );
        assert!(
            rel(gp.bound(), want) < 1e-9,
            "{method:?}: {} vs {want}",
            gp.bound()
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// Length scales, G's parameters, every member's noise and the inducing inputs against
    /// central differences.
    #[test]
    fn gradients_match_finite_differences(
        seed in 0u64..1000,
        l0 in 0.5f64..2.0,
        l1 in 0.5f64..2.0,
        w in proptest::collection::vec(-1.2f64..1.2, 4),
        kappa in proptest::collection::vec(0.05f64..1.0, 3),
        noise in proptest::collection::vec(0.01f64..0.3, 3),
        fitc in any::<bool>(),
    ) {
        let method = if fitc { SparseMethod::Fitc } else { SparseMethod::Vfe };
        let data = fleet(seed, &[5, 12, 9], 2);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 7);
        let z = gp_core::select_inducing(data.pooled().0.as_ref(), 6, &mut rng).unwrap();
        let base = FleetKernel::from_kappa(3, 0, w[..2].to_vec(), w[2..].to_vec(), kappa.clone(), vec![l0, l1]).unwrap();
        let n_g = 7;
        let jitter = JitterPolicy::default();
        let eval = |p: &[f64]| {
            let kernel = base.with_params(&p[2..2 + n_g], p[..2].to_vec()).unwrap();
            let zp = Mat::from_fn(6, 2, |k, d| p[2 + n_g + 3 + 2 * k + d]);
            SparseFleetGp::bound_and_gradient(&data, &kernel, &p[2 + n_g..2 + n_g + 3], zp.as_ref(), method, &jitter).unwrap()
        };
        let mut p0 = vec![l0, l1];
        p0.extend(base.g_params());
        p0.extend(&noise);
        for k in 0..6 {
            p0.extend([z[(k, 0)], z[(k, 1)]]);
        }
        let (_, g) = eval(&p0);
        let mut flat = g.lengthscales.clone();
        flat.extend(&g.g_params);
        flat.extend(&g.noise);
        for k in 0..6 {
            flat.extend([g.inducing[(k, 0)], g.inducing[(k, 1)]]);
        }
        for i in 0..p0.len() {
            let h = 1e-5 * p0[i].abs().max(0.1);
            let (mut up, mut dn) = (p0.clone(), p0.clone());
            up[i] += h;
            dn[i] -= h;
            let fd = (eval(&up).0 - eval(&dn).0) / (2.0 * h);
            prop_assert!(
                (fd - flat[i]).abs() <= 1e-5 * (1.0 + fd.abs()),
                "{method:?} parameter {i}: analytic {} vs finite difference {fd}", flat[i]
            );
        }
    }
}

#[test]
fn a_sparse_fleet_fit_learns_the_correlated_source() {
    // Target sin(1.2x) from 8 samples, a scaled copy from 400, an unrelated source from 300,
    // all observed with noise of standard deviation 0.02.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let fs: [fn(f64) -> f64; 3] = [
        |x| (1.2 * x).sin(),
        |x| 1.5 * (1.2 * x).sin(),
        |x| (3.0 * x).cos(),
    ];
    let data = FleetData::new(
        [8, 400, 300]
            .iter()
            .zip(fs)
            .map(|(&n, f)| {
                let x = Mat::from_fn(n, 1, |_, _| 4.0 * rng.random::<f64>() - 2.0);
                let y = (0..n)
                    .map(|i| f(x[(i, 0)]) + 0.02 * gp_core::standard_normal(&mut rng))
                    .collect();
                (x, y)
            })
            .collect(),
    )
    .unwrap();
    let config = SparseCoregFitConfig {
        inducing: 20,
        ..Default::default()
    }
    .check(1)
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let gp = SparseFleetGp::fit(data.clone(), 0, &config, &mut rng).unwrap();
    let opt = gp.optimisation().unwrap();
    assert!(gp.bound() > opt.starts[0].initial_value.unwrap());
    let corr = gp.target_correlation();
    assert!(
        corr[1].abs() > 0.9 && corr[1].abs() > corr[2].abs(),
        "{corr:?}"
    );
    let x = Mat::from_fn(5, 1, |i, _| -1.5 + 0.7 * i as f64);
    let p = gp.predict(x.as_ref()).unwrap();
    for i in 0..5 {
        assert!(
            (p.mean[i] - (1.2 * x[(i, 0)]).sin()).abs() < 0.05,
            "{i}: {}",
            p.mean[i]
        );
    }
}
