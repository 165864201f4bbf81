//! Support states: a centred Latin hypercube over given bounds (maths.md §4).

use faer::Mat;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result};

/// N support states in D dimensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SupportSet {
    /// One state per row (stored row-major for serialisation).
    points: Vec<Vec<f64>>,
    bounds: Vec<(f64, f64)>,
}

impl SupportSet {
    /// A centred Latin hypercube: for each dimension (in order) an independent random
    /// permutation π of 0..N−1 (Fisher–Yates, drawn from `rng`), and point i gets coordinate
    /// lo + (π(i) + 0.5)/N · (hi − lo).
    pub fn latin_hypercube<R: Rng + ?Sized>(
        n: usize,
        bounds: &[(f64, f64)],
        rng: &mut R,
    ) -> Result<Self> {
        if n == 0 {
            return Err(GprlError::InvalidConfig(
                "a support set needs at least one point".into(),
            ));
        }
        if bounds.is_empty() {
            return Err(GprlError::InvalidConfig(
                "support bounds need at least one dimension".into(),
            ));
        }
        for (d, &(lo, hi)) in bounds.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(GprlError::InvalidConfig(format!(
                    "support bounds of dimension {d}: ({lo}, {hi})"
                )));
            }
        }
        let mut points = vec![vec![0.0; bounds.len()]; n];
        for (d, &(lo, hi)) in bounds.iter().enumerate() {
            let mut perm: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                let j = rng.random_range(0..=i);
                perm.swap(i, j);
            }
            for (i, p) in perm.iter().enumerate() {
                points[i][d] = lo + (*p as f64 + 0.5) / n as f64 * (hi - lo);
            }
        }
        Ok(Self {
            points,
            bounds: bounds.to_vec(),
        })
    }

    /// Support states given directly (one per row).
    pub fn from_points(points: Vec<Vec<f64>>) -> Result<Self> {
        let d = points.first().map_or(0, Vec::len);
        if points.is_empty() || d == 0 {
            return Err(GprlError::InvalidConfig(
                "a support set needs at least one point".into(),
            ));
        }
        let mut bounds = vec![(f64::INFINITY, f64::NEG_INFINITY); d];
        for (i, p) in points.iter().enumerate() {
            if p.len() != d {
                return Err(GprlError::DimensionMismatch {
                    what: format!("support point {i}"),
                    expected: d,
                    found: p.len(),
                });
            }
            for (k, &v) in p.iter().enumerate() {
                crate::error::check_finite("support point", &[v])?;
                bounds[k] = (bounds[k].0.min(v), bounds[k].1.max(v));
            }
        }
        Ok(Self { points, bounds })
    }

    /// Number of points N.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no points (never true for a constructed set).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// State dimension D.
    pub fn dims(&self) -> usize {
        self.bounds.len()
    }

    /// The bounds the set was drawn in (or the bounding box of given points).
    pub fn bounds(&self) -> &[(f64, f64)] {
        &self.bounds
    }

    /// The points, one per row.
    pub fn points(&self) -> &[Vec<f64>] {
        &self.points
    }

    /// The points as an N × D matrix.
    pub fn matrix(&self) -> Mat<f64> {
        Mat::from_fn(self.len(), self.dims(), |i, j| self.points[i][j])
    }
}
