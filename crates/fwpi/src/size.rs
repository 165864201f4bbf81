//! What a run will hold in memory, computed from its sizes before any work: a size that cannot
//! be allocated is refused with the size and the bytes, instead of aborting the process (or
//! panicking in an allocation) minutes later.

use crate::error::{FwpiError, Result};

/// The most bytes fwpi lets one run plan to hold in its largest arrays (16 GiB). The paper's
/// runs hold a few megabytes; beyond this a size is a typo, or needs another machine and a
/// deliberate change of this constant.
pub const MAX_RUN_BYTES: u64 = 16 << 30;

/// `bytes` for `what` (a description with the sizes), refused past [`MAX_RUN_BYTES`].
pub(crate) fn check_bytes(what: impl FnOnce() -> String, bytes: u128) -> Result<()> {
    if bytes > u128::from(MAX_RUN_BYTES) {
        return Err(FwpiError::TooLarge {
            what: what(),
            bytes: bytes as f64,
        });
    }
    Ok(())
}

/// The bytes of policy iteration's largest arrays: the value GP's N × N matrices (the kernel,
/// its factor and a work copy) and the transition table of N × A predictions, whose GP
/// predictions form an N·A × rows cross-covariance, plus their means and variances.
pub(crate) fn planning_bytes(
    support: usize,
    actions: usize,
    kernel_rows: usize,
    state_dim: usize,
) -> u128 {
    let (n, a, rows, d) = (
        support as u128,
        actions as u128,
        kernel_rows as u128,
        state_dim as u128,
    );
    8 * (3 * n * n + n * a * (rows + 4 * d))
}

/// Refuses a planning problem of these sizes whose arrays [`planning_bytes`] exceed the limit.
pub(crate) fn check_planning(
    support: usize,
    actions: usize,
    kernel_rows: usize,
    state_dim: usize,
) -> Result<()> {
    check_bytes(
        || {
            format!(
                "policy iteration on {support} support states × {actions} actions with \
                 transition models of {kernel_rows} kernel rows"
            )
        },
        planning_bytes(support, actions, kernel_rows, state_dim),
    )
}

/// Refuses simulated batches of `samples` transitions per member (`row` numbers each) whose
/// rows, in data units and as transitions, exceed the limit.
pub(crate) fn check_samples(samples: &[usize], row: usize) -> Result<()> {
    let total: u128 = samples.iter().map(|&s| s as u128).sum();
    // Twice: the transitions and their copy in data units (three vectors per row).
    let bytes = 2 * total * (8 * row as u128 + 3 * 24);
    check_bytes(
        || format!("{total} transitions (samples {samples:?})"),
        bytes,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_sizes_pass_and_absurd_ones_name_their_bytes() {
        // Mountain car: 200 support states, 21 actions, 220 transitions.
        check_planning(200, 21, 220, 2).unwrap();
        // A 1000 × 1000 grid.
        let err = check_planning(1_000_000, 21, 220, 2)
            .unwrap_err()
            .to_string();
        assert!(err.contains("1000000 support states"), "{err}");
        assert!(err.contains("bytes"), "{err}");
        // 500,000 grid actions.
        let err = check_planning(200, 500_000, 220, 2).unwrap_err();
        assert!(matches!(err, FwpiError::TooLarge { .. }));
        check_samples(&[20, 100, 100], 5).unwrap();
        assert!(check_samples(&[1_000_000_000_000, 1, 1], 5).is_err());
        assert!(check_samples(&[usize::MAX, 1, 1], 5).is_err());
    }
}
