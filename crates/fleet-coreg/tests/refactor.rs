//! Refactorising in a previous factor's storage, the arrowhead form of G and the arrowhead block
//! sums give the numbers of a fresh factorisation from the dense G, bit for bit.

use std::sync::Arc;

use fleet_coreg::{
    Arrowhead, BlockSums, CoregFactor, CoregMatrix, FleetData, FleetError, FleetKernel, SolverKind,
};
use gp_core::JitterPolicy;
use gp_core::faer::Mat;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn fleet(rng: &mut ChaCha8Rng, sizes: &[usize], dims: usize) -> Arc<FleetData> {
    let members = sizes
        .iter()
        .enumerate()
        .map(|(m, &n)| {
            let mut x = Mat::from_fn(n, dims, |_, _| rng.random::<f64>() * 2.0 - 1.0);
            if n > 2 {
                // A repeated input: with zero noise only jitter makes C positive definite.
                for d in 0..dims {
                    x[(n - 1, d)] = x[(0, d)];
                }
            }
            let y = (0..n)
                .map(|i| (1.0 + 0.2 * m as f64) * (2.0 * x[(i, 0)]).sin())
                .collect();
            (x, y)
        })
        .collect();
    Arc::new(FleetData::new(members).unwrap())
}

fn kernel(rng: &mut ChaCha8Rng, m: usize, target: usize, dims: usize) -> FleetKernel {
    let w = |rng: &mut ChaCha8Rng| {
        (0..m - 1)
            .map(|_| rng.random::<f64>() * 2.0 - 1.0)
            .collect()
    };
    let (wt, ws) = (w(rng), w(rng));
    let alpha: Vec<f64> = (0..m).map(|_| 0.2 + rng.random::<f64>()).collect();
    let ls = (0..dims).map(|_| 0.3 + rng.random::<f64>()).collect();
    FleetKernel::new(m, target, wt, ws, &alpha, ls).unwrap()
}

/// Every number a factor gives, as bits.
fn bits(f: &CoregFactor, k: &FleetKernel) -> Vec<u64> {
    let mut out = vec![f.log_marginal_likelihood().to_bits(), f.jitter().to_bits()];
    out.extend(f.alpha().iter().flatten().map(|v| v.to_bits()));
    let parts = f.gradient_parts().unwrap();
    let m = k.members();
    out.extend(
        (0..m)
            .flat_map(|a| (0..m).map(move |b| (a, b)))
            .map(|(a, b)| {
                // Between sources the block solver leaves T at 0 (and ∂G is 0 there).
                let coupled = a == b || a == k.target() || b == k.target();
                if coupled {
                    parts.block_sums.get(a, b)
                } else {
                    0.0
                }
                .to_bits()
            }),
    );
    out.extend(parts.lengthscales.iter().map(|v| v.to_bits()));
    out.push(parts.noise_variance.to_bits());
    out.extend(k.g_gradient(&parts.block_sums).iter().map(|v| v.to_bits()));
    let xs = Mat::from_fn(5, f.data().dims(), |i, d| {
        -0.8 + 0.4 * i as f64 + 0.1 * d as f64
    });
    let p = f.predict(xs.as_ref()).unwrap();
    out.extend(p.mean.iter().chain(&p.variance).map(|v| v.to_bits()));
    out
}

#[test]
fn refactor_and_arrowhead_give_the_bits_of_a_fresh_dense_g_factorisation() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let jitter = JitterPolicy::default();
    let cases: [(&[usize], usize, usize, f64); 5] = [
        (&[12, 30, 25], 0, 3, 1e-2),
        (&[7, 0, 19, 11, 3], 2, 2, 1e-4),
        (&[20, 40], 1, 1, 0.0),
        (&[9], 0, 2, 1e-3),
        (&[1, 1, 4], 0, 1, 0.3),
    ];
    for (sizes, target, dims, noise) in cases {
        let data = fleet(&mut rng, sizes, dims);
        let m = sizes.len();
        let (k1, k2, k3) = (
            kernel(&mut rng, m, target, dims),
            kernel(&mut rng, m, target, dims),
            kernel(&mut rng, m, target, dims),
        );
        for solver in [SolverKind::Block, SolverKind::Dense] {
            let fresh = |k: &FleetKernel, g: CoregMatrix| {
                CoregFactor::new(
                    data.clone(),
                    target,
                    g,
                    k.lengthscales(),
                    noise,
                    solver,
                    &jitter,
                )
                .unwrap()
            };
            let want = bits(&fresh(&k3, CoregMatrix::Dense(k3.g())), &k3);
            let from_arrowhead = fresh(&k3, k3.arrowhead().into());
            assert_eq!(
                bits(&from_arrowhead, &k3),
                want,
                "{sizes:?} {solver:?} arrowhead"
            );
            // Two other parameter vectors first, then the wanted one, in the same storage.
            let f = fresh(&k1, k1.arrowhead().into());
            let f = f
                .refactor(k2.g(), k2.lengthscales(), 2.0 * noise + 1e-3, &jitter)
                .unwrap();
            let _ = f.gradient_parts().unwrap();
            let f = f
                .refactor(k3.arrowhead(), k3.lengthscales(), noise, &jitter)
                .unwrap();
            assert_eq!(f.solver(), solver);
            assert_eq!(bits(&f, &k3), want, "{sizes:?} {solver:?} refactor");
            // The fused paths (gradient from the factorisation's own passes) give the gradient
            // of `gradient_parts` bit for bit.
            let (f, parts) = f
                .refactor_with_gradient(k1.g(), k1.lengthscales(), noise, &jitter)
                .unwrap();
            assert_eq!(
                parts,
                f.gradient_parts().unwrap(),
                "{sizes:?} {solver:?} refactor_with_gradient"
            );
            let (fresh, parts) = CoregFactor::new_with_gradient(
                data.clone(),
                target,
                k1.arrowhead(),
                k1.lengthscales(),
                noise,
                solver,
                &jitter,
            )
            .unwrap();
            assert_eq!(
                parts,
                fresh.gradient_parts().unwrap(),
                "{sizes:?} {solver:?} new_with_gradient"
            );
            assert_eq!(
                bits(&fresh, &k1),
                bits(&f, &k1),
                "{sizes:?} {solver:?} fused"
            );
        }
    }
}

#[test]
fn arrowhead_is_the_fleet_kernels_g() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (m, target) in [(1, 0), (2, 1), (5, 0), (6, 3)] {
        let k = kernel(&mut rng, m, target, 1);
        let (g, h) = (k.g(), CoregMatrix::from(k.arrowhead()));
        assert_eq!(h.members(), m);
        let dense = h.to_dense();
        for a in 0..m {
            for b in 0..m {
                assert_eq!(h.get(a, b).to_bits(), g[(a, b)].to_bits());
                assert_eq!(dense[(a, b)].to_bits(), g[(a, b)].to_bits());
            }
        }
    }
}

#[test]
fn block_sums_read_the_same_in_both_forms() {
    let t = 1;
    let sums = BlockSums::Arrowhead {
        centre: t,
        diagonal: vec![1.0, 2.0, 3.0],
        centre_row: vec![4.0, 9.0, 5.0],
    };
    let dense = sums.to_dense();
    let want = [[1.0, 4.0, 0.0], [4.0, 2.0, 5.0], [0.0, 5.0, 3.0]];
    for a in 0..3 {
        for b in 0..3 {
            assert_eq!(sums.get(a, b), want[a][b]);
            assert_eq!(dense[(a, b)], want[a][b]);
        }
    }
    assert_eq!(BlockSums::from(dense.clone()).get(2, 1), 5.0);
}

#[test]
fn the_block_solver_checks_the_arrowhead_shape() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let data = fleet(&mut rng, &[4, 5, 6], 1);
    let jitter = JitterPolicy::default();
    let new = |g: CoregMatrix, target| {
        CoregFactor::new(
            data.clone(),
            target,
            g,
            &[1.0],
            1e-2,
            SolverKind::Block,
            &jitter,
        )
    };
    // Centred on member 0 but the target is member 1: sources 0 and 2 are coupled.
    let h = Arrowhead::new(0, vec![1.0; 3], vec![1.0, 0.5, 0.25]).unwrap();
    assert!(matches!(
        new(h.clone().into(), 1),
        Err(FleetError::NotArrowhead { a: 0, b: 2, .. })
    ));
    assert!(new(h.into(), 0).is_ok());
    // Wrong sizes.
    let h = Arrowhead::new(0, vec![1.0; 2], vec![1.0, 0.5]).unwrap();
    assert!(matches!(
        new(h.into(), 0),
        Err(FleetError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        Arrowhead::new(0, vec![1.0; 3], vec![1.0]),
        Err(FleetError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        Arrowhead::new(3, vec![1.0; 3], vec![1.0; 3]),
        Err(FleetError::TargetOutOfRange { .. })
    ));
    // A dense G that couples two sources.
    let mut g = Mat::<f64>::identity(3, 3);
    g[(1, 2)] = 0.1;
    g[(2, 1)] = 0.1;
    assert!(matches!(
        new(g.into(), 0),
        Err(FleetError::NotArrowhead { a: 1, b: 2, .. })
    ));
}
