//! The M × M matrices of a fleet: the coregionalization matrix G and the gradient's block
//! sums T, each dense or as an arrowhead (the centre's row and the diagonal, O(M) numbers).

use faer::Mat;

use crate::error::{FleetError, Result};

/// A coregionalization matrix G (M × M, symmetric PSD) in the form a solver takes it.
#[derive(Debug, Clone, PartialEq)]
pub enum CoregMatrix {
    /// Every entry: any G.
    Dense(Mat<f64>),
    /// A G that couples the centre member to every other member and no two others to each
    /// other (the sparse fleet kernel's, centred on its target): O(M) numbers.
    Arrowhead(Arrowhead),
}

/// An arrowhead G: its diagonal and the centre's row, every other entry zero.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrowhead {
    centre: usize,
    diagonal: Vec<f64>,
    centre_row: Vec<f64>,
}

impl Arrowhead {
    /// G with diagonal `diagonal` and `G[c,b] = G[b,c] = centre_row[b]` for the centre c
    /// (`centre_row[c]` is ignored: `G[c,c]` is `diagonal[c]`).
    pub fn new(centre: usize, diagonal: Vec<f64>, mut centre_row: Vec<f64>) -> Result<Self> {
        let m = diagonal.len();
        if centre >= m {
            return Err(FleetError::TargetOutOfRange {
                target: centre,
                members: m,
            });
        }
        if centre_row.len() != m {
            return Err(FleetError::DimensionMismatch {
                what: "arrowhead centre row against its diagonal".into(),
                expected: m,
                found: centre_row.len(),
            });
        }
        centre_row[centre] = diagonal[centre];
        Ok(Self {
            centre,
            diagonal,
            centre_row,
        })
    }

    /// The centre member (the target of a fleet kernel).
    pub fn centre(&self) -> usize {
        self.centre
    }

    /// `G[a,a]` for every member.
    pub fn diagonal(&self) -> &[f64] {
        &self.diagonal
    }

    /// The centre's row of G.
    pub fn centre_row(&self) -> &[f64] {
        &self.centre_row
    }

    fn get(&self, a: usize, b: usize) -> f64 {
        if a == b {
            self.diagonal[a]
        } else if a == self.centre {
            self.centre_row[b]
        } else if b == self.centre {
            self.centre_row[a]
        } else {
            0.0
        }
    }
}

impl CoregMatrix {
    /// Number of members M.
    pub fn members(&self) -> usize {
        match self {
            Self::Dense(g) => g.nrows(),
            Self::Arrowhead(a) => a.diagonal.len(),
        }
    }

    /// `G[a,b]`.
    pub fn get(&self, a: usize, b: usize) -> f64 {
        match self {
            Self::Dense(g) => g[(a, b)],
            Self::Arrowhead(h) => h.get(a, b),
        }
    }

    /// G as an M × M matrix.
    pub fn to_dense(&self) -> Mat<f64> {
        match self {
            Self::Dense(g) => g.clone(),
            Self::Arrowhead(h) => {
                let m = h.diagonal.len();
                Mat::from_fn(m, m, |a, b| h.get(a, b))
            }
        }
    }

    pub(super) fn into_dense(self) -> Mat<f64> {
        match self {
            Self::Dense(g) => g,
            other => other.to_dense(),
        }
    }

    /// The arrowhead form centred on `target`, or why G is not one.
    pub(super) fn into_arrowhead(self, target: usize) -> Result<Arrowhead> {
        let g = match self {
            Self::Arrowhead(h) if h.centre == target => return Ok(h),
            other => other.into_dense(),
        };
        let m = g.nrows();
        for a in 0..m {
            for b in 0..m {
                if a != b && a != target && b != target && g[(a, b)] != 0.0 {
                    return Err(FleetError::NotArrowhead {
                        a,
                        b,
                        value: g[(a, b)],
                    });
                }
            }
        }
        Arrowhead::new(
            target,
            (0..m).map(|a| g[(a, a)]).collect(),
            (0..m).map(|b| g[(target, b)]).collect(),
        )
    }
}

impl From<Mat<f64>> for CoregMatrix {
    fn from(g: Mat<f64>) -> Self {
        Self::Dense(g)
    }
}

impl From<Arrowhead> for CoregMatrix {
    fn from(h: Arrowhead) -> Self {
        Self::Arrowhead(h)
    }
}

/// The block sums `T[a,b] = Σ_{i∈a, j∈b} Q_ij K_ij` of a gradient (symmetric in a, b).
#[derive(Debug, Clone, PartialEq)]
pub enum BlockSums {
    /// Every ordered pair of members (the dense solver).
    Dense(Mat<f64>),
    /// The block solver's: `T[a,a]` for every member and `T[c,s] = T[s,c]` between the centre
    /// (target) and every source. Entries between two sources are not computed and read as 0
    /// (∂G is zero there for a fleet kernel).
    Arrowhead {
        /// The target.
        centre: usize,
        /// `T[a,a]`.
        diagonal: Vec<f64>,
        /// `T[c,b]` (entry c unused: `T[c,c]` is in `diagonal`).
        centre_row: Vec<f64>,
    },
}

impl BlockSums {
    pub(super) fn dense(members: usize) -> Self {
        Self::Dense(Mat::zeros(members, members))
    }

    pub(super) fn arrowhead(centre: usize, members: usize) -> Self {
        Self::Arrowhead {
            centre,
            diagonal: vec![0.0; members],
            centre_row: vec![0.0; members],
        }
    }

    /// Number of members M.
    pub fn members(&self) -> usize {
        match self {
            Self::Dense(t) => t.nrows(),
            Self::Arrowhead { diagonal, .. } => diagonal.len(),
        }
    }

    /// `T[a,b]`.
    pub fn get(&self, a: usize, b: usize) -> f64 {
        match self {
            Self::Dense(t) => t[(a, b)],
            Self::Arrowhead {
                centre,
                diagonal,
                centre_row,
            } => {
                if a == b {
                    diagonal[a]
                } else if a == *centre {
                    centre_row[b]
                } else if b == *centre {
                    centre_row[a]
                } else {
                    0.0
                }
            }
        }
    }

    /// T as an M × M matrix.
    pub fn to_dense(&self) -> Mat<f64> {
        let m = self.members();
        Mat::from_fn(m, m, |a, b| self.get(a, b))
    }

    /// Adds `v` to T[a,b] and T[b,a].
    pub(super) fn add(&mut self, a: usize, b: usize, v: f64) {
        match self {
            Self::Dense(t) => {
                t[(a, b)] += v;
                if a != b {
                    t[(b, a)] += v;
                }
            }
            Self::Arrowhead {
                centre,
                diagonal,
                centre_row,
            } => {
                if a == b {
                    diagonal[a] += v;
                } else {
                    // One of the two is the centre (the block solver forms no other blocks).
                    let other = if a == *centre { b } else { a };
                    centre_row[other] += v;
                }
            }
        }
    }
}

impl From<Mat<f64>> for BlockSums {
    fn from(t: Mat<f64>) -> Self {
        Self::Dense(t)
    }
}
