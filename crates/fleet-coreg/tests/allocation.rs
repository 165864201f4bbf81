//! A fleet too large for memory gets gp-core's typed allocation error through `FleetError::Gp`,
//! from both solvers, before anything large is allocated.

use std::sync::Arc;

use fleet_coreg::{CoregFactor, FleetData, FleetError, SolverKind};
use gp_core::faer::Mat;
use gp_core::{GpError, JitterPolicy};

#[test]
fn an_impossible_fleet_is_refused_with_the_allocation_error() {
    // 10⁷ target samples: an N × N matrix of 800 TB, more than a Linux process can address, so
    // the allocator refuses it even where the system overcommits memory.
    let n_target = 10_000_000;
    let target = (
        Mat::from_fn(n_target, 1, |i, _| i as f64 * 1e-6),
        vec![0.0; n_target],
    );
    let source = (Mat::from_fn(5, 1, |i, _| i as f64), vec![1.0; 5]);
    let data = Arc::new(FleetData::new(vec![target, source]).unwrap());
    let g = Mat::from_fn(2, 2, |a, b| if a == b { 1.0 } else { 0.5 });
    for solver in [SolverKind::Dense, SolverKind::Block] {
        let started = std::time::Instant::now();
        let err = CoregFactor::new(
            data.clone(),
            0,
            g.clone(),
            &[1.0],
            0.1,
            solver,
            &JitterPolicy::default(),
        )
        .unwrap_err();
        // gp-core's error is kept whole inside the fleet error: same value, same message.
        let FleetError::Gp(inner) = &err else {
            panic!("{solver:?}: expected gp-core's error, got {err:?}");
        };
        let GpError::Allocation { rows, bytes, .. } = inner else {
            panic!("{solver:?}: expected an allocation error, got {inner:?}");
        };
        assert!(*rows >= n_target, "{solver:?}: {err}");
        assert!(*bytes >= 800_000_000_000_000, "{solver:?}: {err}");
        assert_eq!(err.to_string(), inner.to_string());
        assert!(err.to_string().contains("800.0 TB"), "{err}");
        assert!(started.elapsed().as_secs() < 10);
    }
}
