//! Support states: where the value GP is pinned.

use faer::Mat;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::error::{GprlError, Result};
use crate::period::{Period, check_periods};

/// How support states are placed in their box.
///
/// Three designs over a box of bounds (lo_d, hi_d):
/// - the **centred Latin hypercube** of the paper: for each dimension an independent random
///   permutation π of 0..N−1, point i at lo + (π(i) + 0.5)/N · (hi − lo);
/// - a **maximin Latin hypercube**: the centred Latin hypercube, drawn `candidates` times, of
///   which the one with the largest smallest distance between two points (in coordinates scaled
///   to the unit box) is kept: the same stratification, fewer near-duplicate points;
/// - a **regular grid** of cell centres, n_d points in dimension d at
///   lo + (k + 0.5)/n_d · (hi − lo), k = 0..n_d − 1 (one point is the box's centre), the first
///   dimension varying fastest. It draws nothing.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SupportDesign {
    /// The paper's centred Latin hypercube of `points` states.
    LatinHypercube {
        /// Number of states.
        points: usize,
    },
    /// The most spread of `candidates` centred Latin hypercubes of `points` states.
    MaximinLatinHypercube {
        /// Number of states.
        points: usize,
        /// Latin hypercubes drawn to choose from (≥ 1).
        candidates: usize,
    },
    /// A regular grid of cell centres, `points_per_dim[d]` states along dimension d.
    Grid {
        /// States per dimension (each ≥ 1).
        points_per_dim: Vec<usize>,
    },
}

impl SupportDesign {
    /// The number of support states the design places.
    pub fn points(&self) -> usize {
        match self {
            SupportDesign::LatinHypercube { points }
            | SupportDesign::MaximinLatinHypercube { points, .. } => *points,
            // Saturating: a product beyond usize is refused by the size check, not wrapped.
            SupportDesign::Grid { points_per_dim } => points_per_dim
                .iter()
                .try_fold(1usize, |a, &n| a.checked_mul(n))
                .unwrap_or(usize::MAX),
        }
    }

    /// A short description for reports ("LHS 200", "maximin LHS 800 (of 20)", "grid 16×16").
    pub fn label(&self) -> String {
        match self {
            SupportDesign::LatinHypercube { points } => format!("LHS {points}"),
            SupportDesign::MaximinLatinHypercube { points, candidates } => {
                format!("maximin LHS {points} (best of {candidates})")
            }
            SupportDesign::Grid { points_per_dim } => {
                let dims: Vec<String> = points_per_dim.iter().map(|n| n.to_string()).collect();
                format!("grid {}", dims.join("×"))
            }
        }
    }
}

fn check_bounds(bounds: &[(f64, f64)]) -> Result<()> {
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
    Ok(())
}

/// The smallest distance between two of `points`, in coordinates divided by the box's widths.
fn min_scaled_distance(points: &[Vec<f64>], bounds: &[(f64, f64)]) -> f64 {
    let inv: Vec<f64> = bounds.iter().map(|&(lo, hi)| 1.0 / (hi - lo)).collect();
    let mut best = f64::INFINITY;
    for i in 0..points.len() {
        for j in 0..i {
            let d2: f64 = (0..bounds.len())
                .map(|d| ((points[i][d] - points[j][d]) * inv[d]).powi(2))
                .sum();
            best = best.min(d2);
        }
    }
    best.sqrt()
}

/// N support states in D dimensions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SupportSet {
    /// One state per row (stored row-major for serialisation).
    points: Vec<Vec<f64>>,
    bounds: Vec<(f64, f64)>,
    /// Each dimension's period (empty: none is periodic).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    periods: Vec<Option<Period>>,
}

/// More support states than this are refused before anything is allocated: the planner forms
/// N × N matrices, which at a million states would need 8 TB (and the states themselves, at
/// absurd sizes, could not be allocated at all).
pub const MAX_SUPPORT_POINTS: usize = 1_000_000;

/// More maximin candidates than this are refused: each costs N² distances, and a typo such as
/// 10⁹ would make a study hang instead of fail.
pub const MAX_CANDIDATES: usize = 10_000;

/// More point pairs than this over a maximin design's candidates are refused: the search
/// compares every pair of every candidate (about 3 × 10⁸ pairs a second), and a design of a
/// million points would not finish.
pub const MAX_MAXIMIN_PAIRS: u128 = 4_000_000_000;

/// Refuses a maximin Latin hypercube of `points` states and `candidates` candidates whose
/// search would not end in seconds (or has no candidate).
pub fn check_maximin(points: usize, candidates: usize) -> Result<()> {
    if candidates == 0 || candidates > MAX_CANDIDATES {
        return Err(GprlError::InvalidConfig(format!(
            "a maximin Latin hypercube needs 1 to {MAX_CANDIDATES} candidates, got {candidates}"
        )));
    }
    let n = points as u128;
    let pairs = candidates as u128 * n * n.saturating_sub(1) / 2;
    if candidates > 1 && pairs > MAX_MAXIMIN_PAIRS {
        return Err(GprlError::InvalidConfig(format!(
            "a maximin Latin hypercube of {points} points and {candidates} candidates compares \
             {:.3e} pairs of points (at most {:.0e}): use fewer candidates or a plain Latin \
             hypercube",
            pairs as f64, MAX_MAXIMIN_PAIRS as f64
        )));
    }
    Ok(())
}

fn check_size(n: usize) -> Result<()> {
    if n > MAX_SUPPORT_POINTS {
        return Err(GprlError::InvalidConfig(format!(
            "a support set of {n} states is refused (at most {MAX_SUPPORT_POINTS}): the planner's \
             N × N matrices would need {:.3e} bytes",
            (n as f64) * (n as f64) * 8.0
        )));
    }
    Ok(())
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
        check_bounds(bounds)?;
        check_size(n)?;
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
            periods: Vec::new(),
        })
    }

    /// The states of `design` in `bounds`. Only the Latin hypercubes draw from `rng` (each
    /// candidate as [`SupportSet::latin_hypercube`] draws it, candidates one after the other).
    pub fn from_design<R: Rng + ?Sized>(
        design: &SupportDesign,
        bounds: &[(f64, f64)],
        rng: &mut R,
    ) -> Result<Self> {
        match design {
            SupportDesign::LatinHypercube { points } => Self::latin_hypercube(*points, bounds, rng),
            SupportDesign::MaximinLatinHypercube { points, candidates } => {
                Self::maximin_latin_hypercube(*points, *candidates, bounds, rng)
            }
            SupportDesign::Grid { points_per_dim } => Self::grid(points_per_dim, bounds),
        }
    }

    /// The most spread of `candidates` centred Latin hypercubes: the one whose smallest distance
    /// between two points, in coordinates scaled to the unit box, is largest (the first of equal
    /// ones).
    pub fn maximin_latin_hypercube<R: Rng + ?Sized>(
        n: usize,
        candidates: usize,
        bounds: &[(f64, f64)],
        rng: &mut R,
    ) -> Result<Self> {
        check_maximin(n, candidates)?;
        let mut best = Self::latin_hypercube(n, bounds, rng)?;
        let mut best_distance = min_scaled_distance(&best.points, bounds);
        for _ in 1..candidates {
            let candidate = Self::latin_hypercube(n, bounds, rng)?;
            let distance = min_scaled_distance(&candidate.points, bounds);
            if distance > best_distance {
                (best, best_distance) = (candidate, distance);
            }
        }
        Ok(best)
    }

    /// A regular grid of cell centres: `points_per_dim[d]` states along dimension d at
    /// lo + (k + 0.5)/n · (hi − lo), the first dimension varying fastest.
    pub fn grid(points_per_dim: &[usize], bounds: &[(f64, f64)]) -> Result<Self> {
        check_bounds(bounds)?;
        if points_per_dim.len() != bounds.len() {
            return Err(GprlError::DimensionMismatch {
                what: "grid points per dimension against support bounds".into(),
                expected: bounds.len(),
                found: points_per_dim.len(),
            });
        }
        if points_per_dim.contains(&0) {
            return Err(GprlError::InvalidConfig(format!(
                "a grid needs at least one point per dimension, got {points_per_dim:?}"
            )));
        }
        let total = SupportDesign::Grid {
            points_per_dim: points_per_dim.to_vec(),
        }
        .points();
        check_size(total)?;
        let points = (0..total)
            .map(|mut index| {
                points_per_dim
                    .iter()
                    .zip(bounds)
                    .map(|(&n, &(lo, hi))| {
                        let k = index % n;
                        index /= n;
                        lo + (k as f64 + 0.5) / n as f64 * (hi - lo)
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            points,
            bounds: bounds.to_vec(),
            periods: Vec::new(),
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
        Ok(Self {
            points,
            bounds,
            periods: Vec::new(),
        })
    }

    /// The same states in a space whose dimensions have these periods (one per dimension; empty:
    /// none is periodic). A periodic dimension's states must lie in its canonical interval
    /// [low, low + P]: the value GP's kernel then sums over one period either side.
    pub fn with_periods(mut self, periods: Vec<Option<Period>>) -> Result<Self> {
        check_periods(&periods, self.dims())?;
        for (d, p) in periods.iter().enumerate() {
            let Some(p) = p else { continue };
            let (lo, hi) = self.bounds[d];
            if lo < p.low || hi > p.low + p.period {
                return Err(GprlError::InvalidConfig(format!(
                    "support dimension {d} spans [{lo}, {hi}], outside its period [{}, {}]",
                    p.low,
                    p.low + p.period
                )));
            }
        }
        self.periods = if periods.iter().all(Option::is_none) {
            Vec::new()
        } else {
            periods
        };
        Ok(self)
    }

    /// Each dimension's period (empty: none is periodic).
    pub fn periods(&self) -> &[Option<Period>] {
        &self.periods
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
