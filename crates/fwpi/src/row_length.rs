//! How many turbines a row of the yaw-row family has: a checked number (a leaf of the crate's
//! module graph, named by the benchmark names and the planners alike).

use crate::error::FwpiError;

/// The number of turbines of a row of the yaw-row family ([`crate::BenchmarkName::YawRow`]), from
/// [`envs::YawRow::MIN_TURBINES`] to [`envs::YawRow::MAX_TURBINES`] (2…8): a checked number,
/// so that every benchmark name has a row to stand for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RowLength(u8);

impl RowLength {
    /// Every row length, shortest first.
    pub const ALL: [RowLength; 7] = [
        RowLength(2),
        RowLength(3),
        RowLength(4),
        RowLength(5),
        RowLength(6),
        RowLength(7),
        RowLength(8),
    ];

    /// `turbines` as a row length; an error outside 2…8.
    pub fn new(turbines: usize) -> Result<Self, FwpiError> {
        Self::ALL
            .into_iter()
            .find(|r| r.turbines() == turbines)
            .ok_or_else(|| {
                FwpiError::Invalid(format!(
                    "a yaw row has {} to {} turbines, not {turbines}",
                    envs::YawRow::MIN_TURBINES,
                    envs::YawRow::MAX_TURBINES
                ))
            })
    }

    /// The number of turbines N.
    pub fn turbines(self) -> usize {
        usize::from(self.0)
    }

    /// The number of controlled yaws, N − 1.
    pub fn controlled(self) -> usize {
        self.turbines() - 1
    }
}
