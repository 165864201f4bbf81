//! Support designs too large to allocate (or to wait for) are refused with their size, not
//! aborted on (a fuzzing finding: a 16 × 11,111,111,116 grid aborted the process allocating
//! 4 TB).

use gprl::{MAX_CANDIDATES, MAX_SUPPORT_POINTS, SupportDesign, SupportSet};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn huge_designs_are_refused_with_their_size() {
    let bounds = [(-1.0, 1.0), (-1.0, 1.0)];
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for design in [
        SupportDesign::Grid {
            points_per_dim: vec![16, 11_111_111_116],
        },
        SupportDesign::Grid {
            points_per_dim: vec![usize::MAX, 3],
        },
        SupportDesign::LatinHypercube {
            points: MAX_SUPPORT_POINTS + 1,
        },
        SupportDesign::MaximinLatinHypercube {
            points: 10,
            candidates: MAX_CANDIDATES + 1,
        },
    ] {
        let err = SupportSet::from_design(&design, &bounds, &mut rng)
            .expect_err("refused")
            .to_string();
        assert!(
            err.contains("refused") || err.contains("candidates"),
            "{err}"
        );
    }
    // The largest allowed grid of small dimension still builds.
    let ok = SupportSet::from_design(
        &SupportDesign::Grid {
            points_per_dim: vec![1000, 1000],
        },
        &bounds,
        &mut rng,
    )
    .unwrap();
    assert_eq!(ok.len(), MAX_SUPPORT_POINTS);
}
