//! Seeded choice of inducing inputs: k-means++ seeding (Arthur & Vassilvitskii 2007) on the
//! inputs scaled by each dimension's standard deviation.
//!
//! The first inducing input is a training input drawn uniformly; each next one is a training
//! input drawn with probability proportional to its squared distance to the nearest one chosen
//! so far. The inputs chosen are training inputs (no k-means iterations), so they lie where the
//! data are, spread out; O(N m D) time, O(N) memory. The draws come from the generator passed
//! in: the same seed gives the same inducing inputs.

use faer::{Mat, MatRef};
use rand::{Rng, RngExt};

use crate::error::{GpError, Result, ensure_finite_matrix};
use crate::fit::column_scales;

/// `m` inducing inputs chosen from the rows of `x` by k-means++ seeding with draws from `rng`.
/// With m ≥ N every row is taken, in order. Fewer than m rows come back when the data have
/// fewer distinct points than m (a repeated point would make K_ZZ singular).
///
/// ```
/// use gp_core::{matrix_from_rows, select_inducing};
/// use rand::SeedableRng;
/// let x = matrix_from_rows(&(0..100).map(|i| vec![i as f64]).collect::<Vec<_>>())?;
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
/// let z = select_inducing(x.as_ref(), 10, &mut rng)?;
/// assert_eq!((z.nrows(), z.ncols()), (10, 1));
/// # Ok::<(), gp_core::GpError>(())
/// ```
pub fn select_inducing<R: Rng + ?Sized>(
    x: MatRef<'_, f64>,
    m: usize,
    rng: &mut R,
) -> Result<Mat<f64>> {
    let n = x.nrows();
    if n == 0 {
        return Err(GpError::EmptyTrainingSet {
            what: "the inputs to choose inducing inputs from".into(),
        });
    }
    if m == 0 {
        return Err(GpError::InvalidConfig(
            "at least one inducing input is needed".into(),
        ));
    }
    ensure_finite_matrix("inputs", x)?;
    if m >= n {
        return Ok(x.to_owned());
    }
    let dims = x.ncols();
    let scales = column_scales(x);
    let cols: Vec<Vec<f64>> = (0..dims)
        .map(|d| (0..n).map(|i| x[(i, d)] / scales[d]).collect())
        .collect();
    let mut chosen = Vec::with_capacity(m);
    let mut d2 = vec![f64::INFINITY; n];
    let mut next = rng.random_range(0..n);
    loop {
        chosen.push(next);
        if chosen.len() == m {
            break;
        }
        let mut total = 0.0;
        for i in 0..n {
            let mut s = 0.0;
            for col in &cols {
                let r = col[i] - col[next];
                s += r * r;
            }
            if s < d2[i] {
                d2[i] = s;
            }
            total += d2[i];
        }
        if total.is_nan() || total <= 0.0 {
            break;
        }
        // The point whose cumulative weight first passes u·total.
        let target = rng.random::<f64>() * total;
        let mut acc = 0.0;
        next = n - 1;
        for (i, &w) in d2.iter().enumerate() {
            acc += w;
            if acc > target && w > 0.0 {
                next = i;
                break;
            }
        }
        if d2[next] == 0.0 {
            // Round-off at the end of the sum: the last point with positive weight.
            match d2.iter().rposition(|&w| w > 0.0) {
                Some(i) => next = i,
                None => break,
            }
        }
    }
    Ok(Mat::from_fn(chosen.len(), dims, |k, d| x[(chosen[k], d)]))
}
