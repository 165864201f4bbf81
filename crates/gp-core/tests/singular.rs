//! A matrix that is singular in exact arithmetic still factorises in floating point, with pivots
//! of rounding size; such a factor is refused (issue: `gp fit` on duplicated inputs at zero noise
//! printed a log likelihood of 5.76e17 with no jitter).

use gp_core::{ExactGp, JitterPolicy, SquaredExponential, matrix_from_rows};

#[test]
fn duplicated_inputs_at_zero_noise_need_jitter_or_fail() {
    let x = matrix_from_rows(&[vec![0.0], vec![0.0], vec![1.0], vec![1.0], vec![2.0]]).unwrap();
    let y = [1.0, 1.0, 2.0, 2.0, 0.5];
    for lengthscale in [0.15, 0.8, 3.0] {
        let kernel = SquaredExponential::new(1.46, vec![lengthscale]).unwrap();
        // Without jitter: a typed error, not a factor made of rounding errors.
        assert!(ExactGp::fit(x.as_ref(), &y, kernel.clone(), 0.0, &JitterPolicy::none()).is_err());
        // With the default policy: jitter is added and reported, and the likelihood is bounded
        // by that of the jittered matrix (log det ≥ n log jitter).
        let gp = ExactGp::fit(x.as_ref(), &y, kernel, 0.0, &JitterPolicy::default()).unwrap();
        assert!(gp.jitter() > 0.0, "lengthscale {lengthscale}");
        let bound = -0.5 * 5.0 * (2.0 * std::f64::consts::PI * gp.jitter()).ln();
        assert!(
            gp.log_marginal_likelihood() <= bound,
            "{}",
            gp.log_marginal_likelihood()
        );
        let mean = gp
            .predict(matrix_from_rows(&[vec![1.0]]).unwrap().as_ref())
            .unwrap()
            .mean;
        assert!((mean[0] - 2.0).abs() < 1e-3, "{mean:?}");
    }
}

#[test]
fn well_conditioned_matrices_are_unchanged() {
    let x = matrix_from_rows(&[vec![0.0], vec![0.5], vec![1.0]]).unwrap();
    let kernel = SquaredExponential::new(1.0, vec![1.0]).unwrap();
    let gp = ExactGp::fit(
        x.as_ref(),
        &[0.0, 0.4, 0.8],
        kernel,
        1e-8,
        &JitterPolicy::default(),
    )
    .unwrap();
    assert_eq!(gp.jitter(), 0.0);
}
