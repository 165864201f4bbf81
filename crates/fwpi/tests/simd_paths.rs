//! The hot loops run AVX2 + FMA code where the CPU has it and plain code otherwise
//! (`gp_core::set_simd_enabled`). Both paths must give the same numbers to the last bit: a fused
//! multiply–add rounds once in hardware and in software, and nothing else differs. This test
//! runs the same small studies on both paths (its own test binary: the switch is process-wide).

use fwpi::study::RunRecord;
use fwpi::{Benchmark, Case, ModelKind, TargetType, run};

fn records() -> Vec<RunRecord> {
    let benchmarks = [
        Benchmark::mountain_car().smoke_test(),
        Benchmark::mountain_car().stable().smoke_test(),
        Benchmark::cart_pole().stable().smoke_test(),
    ];
    let mut out = Vec::new();
    for benchmark in benchmarks {
        let case = Case {
            benchmark,
            level: None,
        };
        for target in [
            TargetType::Learned(ModelKind::Fleet),
            TargetType::Learned(ModelKind::Single),
            TargetType::Learned(ModelKind::Icm),
        ] {
            let mut record = run("simd", &case, target, 3).expect("run").record;
            record.seconds = 0.0;
            record.fit_seconds = 0.0;
            record.policy_iteration_seconds = 0.0;
            out.push(record);
        }
    }
    out
}

#[test]
fn avx2_fma_and_plain_paths_give_identical_records() {
    gp_core::set_simd_enabled(true);
    let fast = records();
    gp_core::set_simd_enabled(false);
    let plain = records();
    gp_core::set_simd_enabled(true);
    // Compared as JSON so that every float is compared by its exact decimal form.
    for (a, b) in fast.iter().zip(&plain) {
        assert_eq!(
            serde_json::to_string(a).expect("json"),
            serde_json::to_string(b).expect("json"),
            "{} {:?}",
            a.benchmark,
            a.target
        );
    }
    assert_eq!(fast.len(), plain.len());
}
