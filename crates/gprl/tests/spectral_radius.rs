//! The spectral radius of γP: exact deflation of zero rows, and the matrix on which the full
//! eigenvalue computation never returned.

use std::sync::mpsc;
use std::time::Duration;

use gp_core::faer::Mat;
use gprl::spectral_radius;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// ρ of a small matrix by its characteristic polynomial: for 2 × 2 blocks, the larger root.
fn rho_2x2(a: f64, b: f64, c: f64, d: f64) -> f64 {
    let (tr, det) = (a + d, a * d - b * c);
    let disc = tr * tr - 4.0 * det;
    if disc >= 0.0 {
        ((tr.abs() + disc.sqrt()) / 2.0).abs()
    } else {
        det.sqrt()
    }
}

#[test]
fn zero_rows_are_deflated_exactly() {
    // [[a, b, x], [c, d, y], [0, 0, 0]]: eigenvalues those of [[a, b], [c, d]] and 0, whatever the
    // third column holds.
    for (a, b, c, d) in [
        (0.5, 0.2, -0.1, 0.3),
        (0.1, -0.9, 0.9, 0.1),
        (2.0, 0.0, 0.0, -3.0),
    ] {
        let m = Mat::from_fn(3, 3, |i, j| match (i, j) {
            (0, 0) => a,
            (0, 1) => b,
            (1, 0) => c,
            (1, 1) => d,
            (2, _) => 0.0,
            _ => 7.0,
        });
        let rho = spectral_radius(m.as_ref()).unwrap();
        let want = rho_2x2(a, b, c, d);
        assert!((rho - want).abs() < 1e-12 * want, "{rho} against {want}");
    }
    // A row that becomes zero once another row and column are gone: deflation repeats.
    let m = Mat::from_fn(3, 3, |i, j| match (i, j) {
        (0, 0) => 0.4,
        (1, 2) => 5.0,
        _ => 0.0,
    });
    assert!((spectral_radius(m.as_ref()).unwrap() - 0.4).abs() < 1e-15);
    assert_eq!(
        spectral_radius(Mat::<f64>::zeros(4, 4).as_ref()).unwrap(),
        0.0
    );
    assert!(spectral_radius(Mat::<f64>::zeros(2, 3).as_ref()).is_err());
}

#[test]
fn deflation_agrees_with_the_full_eigenvalues_on_random_matrices() {
    let mut r = ChaCha8Rng::seed_from_u64(3);
    for n in [5, 12, 30] {
        let zero: Vec<bool> = (0..n).map(|i| i % 3 == 1).collect();
        let m = Mat::from_fn(n, n, |i, _| {
            if zero[i] {
                0.0
            } else {
                gp_core::standard_normal(&mut r) / n as f64
            }
        });
        let full = m.eigenvalues().unwrap();
        let want = full.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let got = spectral_radius(m.as_ref()).unwrap();
        assert!(
            (got - want).abs() <= 1e-12 * want.max(1e-300),
            "n {n}: {got} against {want}"
        );
    }
}

/// γP of one paper-planner cart-pole run (sample-efficiency, 2 target samples, icm, seed 12):
/// 300 support states, 228 of them absorbing (zero rows). Stored as n, the count k of non-zero
/// rows, their indices, then those rows (little-endian u32 and f64).
fn stored_matrix() -> Mat<f64> {
    let bytes = include_bytes!("data/gamma_p_zero_rows.bin");
    let u32_at =
        |k: usize| u32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap()) as usize;
    let (n, k) = (u32_at(0), u32_at(1));
    let rows: Vec<usize> = (0..k).map(|i| u32_at(2 + i)).collect();
    let values = &bytes[4 * (2 + k)..];
    assert_eq!(values.len(), 8 * k * n);
    let mut m = Mat::<f64>::zeros(n, n);
    for (r, &i) in rows.iter().enumerate() {
        for j in 0..n {
            let at = 8 * (r * n + j);
            m[(i, j)] = f64::from_le_bytes(values[at..at + 8].try_into().unwrap());
        }
    }
    m
}

#[test]
fn the_matrix_whose_full_eigenvalue_computation_never_returned() {
    let m = stored_matrix();
    // In a thread, so that a regression fails the test instead of hanging it.
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(spectral_radius(m.as_ref()));
    });
    let rho = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the spectral radius must return")
        .unwrap();
    // numpy.linalg.eigvals on the same matrix: 0.2380037841074813.
    assert!((rho - 0.238_003_784_107_481_3).abs() < 1e-12, "ρ = {rho}");
}
