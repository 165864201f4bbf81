//! Training data of a fleet: inputs and one output dimension per member.

use crate::error::{FleetError, Result, ensure_finite};
use faer::{Mat, MatRef};

/// Validated training data of every member of a fleet (member index = position).
///
/// Every member's inputs have the same dimension. A member may have no samples (a source that
/// has not reported yet): it then contributes nothing to the likelihood, and its own parameters
/// have zero gradient. Whether the *target* may be empty is decided by the model (it may not).
#[derive(Debug, Clone)]
pub struct FleetData {
    x: Vec<Mat<f64>>,
    y: Vec<Vec<f64>>,
    dims: usize,
}

impl FleetData {
    /// Data from one (inputs, outputs) pair per member; inputs have one sample per row.
    pub fn new(members: Vec<(Mat<f64>, Vec<f64>)>) -> Result<Self> {
        if members.is_empty() {
            return Err(FleetError::NoMembers);
        }
        let dims = members
            .iter()
            .find(|(x, _)| x.nrows() > 0)
            .map(|(x, _)| x.ncols())
            .ok_or(FleetError::Gp(gp_core::GpError::EmptyTrainingSet {
                what: "every member of the fleet".into(),
            }))?;
        if dims == 0 {
            return Err(FleetError::DimensionMismatch {
                what: "input dimension (at least one)".into(),
                expected: 1,
                found: 0,
            });
        }
        let mut xs = Vec::with_capacity(members.len());
        let mut ys = Vec::with_capacity(members.len());
        for (m, (x, y)) in members.into_iter().enumerate() {
            if x.nrows() > 0 && x.ncols() != dims {
                return Err(FleetError::DimensionMismatch {
                    what: format!("input dimension of member {m}"),
                    expected: dims,
                    found: x.ncols(),
                });
            }
            if y.len() != x.nrows() {
                return Err(FleetError::DimensionMismatch {
                    what: format!("outputs against inputs of member {m}"),
                    expected: x.nrows(),
                    found: y.len(),
                });
            }
            for j in 0..x.ncols() {
                for i in 0..x.nrows() {
                    if !x[(i, j)].is_finite() {
                        return Err(FleetError::NonFinite {
                            what: format!("inputs of member {m} (sample {i}, dimension {j})"),
                            index: i * x.ncols() + j,
                            value: x[(i, j)],
                        });
                    }
                }
            }
            ensure_finite(&format!("outputs of member {m}"), &y)?;
            let x = if x.nrows() == 0 {
                Mat::zeros(0, dims)
            } else {
                x
            };
            xs.push(x);
            ys.push(y);
        }
        Ok(Self { x: xs, y: ys, dims })
    }

    /// Data from rows: one (input rows, outputs) pair per member.
    pub fn from_rows(members: &[(Vec<Vec<f64>>, Vec<f64>)]) -> Result<Self> {
        let mut out = Vec::with_capacity(members.len());
        for (m, (rows, y)) in members.iter().enumerate() {
            let width = rows.first().map_or(0, Vec::len);
            if let Some(bad) = rows.iter().position(|r| r.len() != width) {
                return Err(FleetError::DimensionMismatch {
                    what: format!("row {bad} of member {m}"),
                    expected: width,
                    found: rows[bad].len(),
                });
            }
            out.push((
                Mat::from_fn(rows.len(), width, |i, j| rows[i][j]),
                y.clone(),
            ));
        }
        Self::new(out)
    }

    /// Data from nalgebra: one (inputs, outputs) pair per member, inputs with one sample per row
    /// (cargo feature `nalgebra`).
    ///
    /// ```
    /// use fleet_coreg::FleetData;
    /// use nalgebra::{DMatrix, DVector};
    /// let target = (DMatrix::from_row_slice(2, 1, &[0.0, 1.0]), DVector::from_vec(vec![0.0, 0.8]));
    /// let source = (DMatrix::from_row_slice(3, 1, &[0.0, 0.5, 1.0]), DVector::from_vec(vec![0.0, 0.5, 0.9]));
    /// let data = FleetData::from_nalgebra(&[target, source])?;
    /// assert_eq!((data.members(), data.dims(), data.n_samples(1)), (2, 1, 3));
    /// # Ok::<(), fleet_coreg::FleetError>(())
    /// ```
    #[cfg(feature = "nalgebra")]
    pub fn from_nalgebra(
        members: &[(nalgebra::DMatrix<f64>, nalgebra::DVector<f64>)],
    ) -> Result<Self> {
        Self::new(
            members
                .iter()
                .map(|(x, y)| (gp_core::mat_from_nalgebra(x), y.as_slice().to_vec()))
                .collect(),
        )
    }

    /// Number of members M.
    pub fn members(&self) -> usize {
        self.x.len()
    }

    /// Input dimension.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Number of samples of member `m`.
    pub fn n_samples(&self, m: usize) -> usize {
        self.y[m].len()
    }

    /// Samples over all members.
    pub fn total_samples(&self) -> usize {
        self.y.iter().map(Vec::len).sum()
    }

    /// Inputs of member `m`.
    pub fn x(&self, m: usize) -> MatRef<'_, f64> {
        self.x[m].as_ref()
    }

    /// Outputs of member `m`.
    pub fn y(&self, m: usize) -> &[f64] {
        &self.y[m]
    }

    /// All members' samples stacked in member order (the *joint* baseline's training set).
    pub fn pooled(&self) -> (Mat<f64>, Vec<f64>) {
        let n = self.total_samples();
        let mut x = Mat::<f64>::zeros(n, self.dims);
        let mut y = Vec::with_capacity(n);
        let mut row = 0;
        for m in 0..self.members() {
            for i in 0..self.n_samples(m) {
                for d in 0..self.dims {
                    x[(row, d)] = self.x[m][(i, d)];
                }
                row += 1;
            }
            y.extend_from_slice(&self.y[m]);
        }
        (x, y)
    }
}

#[cfg(all(test, feature = "nalgebra"))]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn nalgebra_members_hold_the_same_data_as_faer_ones() {
        let xs = [
            DMatrix::from_fn(4, 2, |i, j| (i + 3 * j) as f64 * 0.25),
            DMatrix::from_fn(0, 2, |_, _| 0.0),
            DMatrix::from_fn(6, 2, |i, j| (i * j) as f64 - 1.0),
        ];
        let members: Vec<_> = xs
            .iter()
            .map(|x| {
                (
                    x.clone(),
                    DVector::from_fn(x.nrows(), |i, _| i as f64 * 0.5),
                )
            })
            .collect();
        let data = FleetData::from_nalgebra(&members).unwrap();
        let faer = FleetData::new(
            members
                .iter()
                .map(|(x, y)| {
                    (
                        Mat::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)]),
                        y.as_slice().to_vec(),
                    )
                })
                .collect(),
        )
        .unwrap();
        assert_eq!((data.members(), data.dims()), (3, 2));
        for m in 0..3 {
            assert_eq!(data.x(m), faer.x(m));
            assert_eq!(data.y(m), faer.y(m));
        }
        let mut bad = members;
        bad[2].1[1] = f64::NAN;
        assert!(matches!(
            FleetData::from_nalgebra(&bad),
            Err(FleetError::NonFinite { index: 1, .. })
        ));
    }
}
