//! `cargo xtask report` from synthetic run records: quantiles, the nesting of summary.json,
//! merging shard files, the claims, and every figure.

use std::path::{Path, PathBuf};

use fwpi::study::{self, RunRecord, Verdict, paper, stats};
use fwpi::{ModelKind, Planner, TargetType};
use serde_json::Value;

use xtask::plot;
use xtask::report::{self, ReportOptions};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fwpi-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn corr(a: f64, b: f64) -> Vec<Vec<f64>> {
    vec![vec![1.0, a, b], vec![a, 1.0, 0.1], vec![b, 0.1, 1.0]]
}

fn record(
    experiment: &str,
    benchmark: &str,
    target: TargetType,
    seed: u64,
    level: Option<f64>,
    metric: f64,
    success: Option<bool>,
) -> RunRecord {
    let coregionalized = matches!(
        target,
        TargetType::Learned(ModelKind::Fleet) | TargetType::Learned(ModelKind::Icm)
    );
    RunRecord {
        experiment: experiment.into(),
        case: 0,
        benchmark: benchmark.parse().unwrap(),
        planner: if experiment.ends_with("-stable") {
            Planner::Stable
        } else {
            Planner::Paper
        },
        target,
        seed,
        level,
        metric,
        success,
        steps: 100,
        iterations: 5,
        converged: seed.is_multiple_of(2),
        diverged: false,
        contraction_violated: seed.is_multiple_of(3),
        negative_values: false,
        spectral_radius: Some(0.9),
        max_norm_bound: 1.1,
        min_support_value: 0.0,
        max_support_value: 10.0,
        seconds: 2.0 + seed as f64,
        fit_seconds: if target == TargetType::Learned(ModelKind::Icm) {
            1.0
        } else {
            0.25
        },
        policy_iteration_seconds: 1.5,
        correlation: coregionalized.then(|| {
            vec![
                corr(0.8 + 0.01 * seed as f64, 0.1),
                corr(0.7, -0.2 + 0.01 * seed as f64),
            ]
        }),
        value_mean_variance: 100.0 + seed as f64,
        model_jitter: vec![0.0, 0.0],
        absorbing_support_points: 0,
        start_state: vec![-0.5, 0.0],
        final_state: vec![0.45, 0.0],
        config: String::new(),
        computation: String::new(),
        computed_by: None,
    }
}

/// Runs of the three baselines with medians and success rates that rank fleet < single < joint
/// (lower is better), or reversed with `higher`.
fn baselines(
    experiment: &str,
    benchmark: &str,
    level: Option<f64>,
    n: u64,
    out: &mut Vec<RunRecord>,
) {
    let wind = benchmark == "wind-farm";
    for (t, base, succ) in [
        (TargetType::Learned(ModelKind::Joint), 200.0, 3),
        (TargetType::Learned(ModelKind::Single), 100.0, 6),
        (TargetType::Learned(ModelKind::Fleet), 50.0, 9),
    ] {
        for seed in 0..n {
            let (metric, success) = if wind {
                let power = match t {
                    TargetType::Learned(ModelKind::Joint) => 1.028,
                    TargetType::Learned(ModelKind::Single) => 1.035,
                    _ => 1.046,
                };
                (power + 0.0001 * seed as f64, None)
            } else {
                (base + seed as f64, Some(seed % 10 < succ))
            };
            out.push(record(
                experiment, benchmark, t, seed, level, metric, success,
            ));
        }
    }
}

/// Removes a test directory unless FWPI_REPORT_KEEP is set (to look at the figures).
fn clean(dir: &Path) {
    if std::env::var_os("FWPI_REPORT_KEEP").is_some() {
        eprintln!("kept {}", dir.display());
    } else {
        let _ = std::fs::remove_dir_all(dir);
    }
}

fn write_jsonl(path: &Path, records: &[RunRecord]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let text: String = records
        .iter()
        .map(|r| serde_json::to_string(r).unwrap() + "\n")
        .collect();
    std::fs::write(path, text).unwrap();
}

/// A synthetic study in which every claim of the paper holds.
fn study() -> Vec<RunRecord> {
    let mut r = Vec::new();
    baselines("mountain-car", "mountain-car", None, 10, &mut r);
    baselines("cart-pole", "cart-pole", None, 10, &mut r);
    baselines("cart-pole-no-termination", "cart-pole", None, 4, &mut r);
    baselines("wind-farm", "wind-farm", None, 5, &mut r);
    for i in [0, 5, 10] {
        let level = (5 + i) as f64 * 1e-4;
        let mut level_runs = Vec::new();
        baselines(
            "sensitivity",
            "mountain-car",
            Some(level),
            10,
            &mut level_runs,
        );
        if i == 0 {
            // Fleet ≈ single at low power: give single fleet's numbers.
            for rec in &mut level_runs {
                if rec.target == TargetType::Learned(ModelKind::Single) {
                    rec.metric -= 50.0;
                    rec.success = Some(rec.seed % 10 < 9);
                }
            }
        }
        r.extend(level_runs);
    }
    for bench in ["mountain-car", "cart-pole"] {
        for seed in 0..10 {
            for t in [
                TargetType::Learned(ModelKind::Fleet),
                TargetType::Learned(ModelKind::Icm),
            ] {
                r.push(record(
                    "icm",
                    bench,
                    t,
                    seed,
                    None,
                    50.0 + seed as f64,
                    Some(seed < 9),
                ));
            }
        }
    }
    r
}

fn no_recompute() -> ReportOptions {
    ReportOptions {
        value_contours: false,
        ..ReportOptions::default()
    }
}

#[test]
fn quantiles_interpolate_linearly_between_order_statistics() {
    // numpy.quantile(x, [0.25, 0.5, 0.75]) for these x.
    let q = stats::quartiles(&[40.0, 7.0, 39.0, 15.0, 41.0, 36.0]).unwrap();
    assert_eq!((q.q1, q.median, q.q3), (20.25, 37.5, 39.75));
    let q = stats::quartiles(&[1.0, 2.0, 3.0, 4.0]).unwrap();
    assert_eq!((q.q1, q.median, q.q3), (1.75, 2.5, 3.25));
    let q = stats::quartiles(&[3.0]).unwrap();
    assert_eq!((q.q1, q.median, q.q3), (3.0, 3.0, 3.0));
    assert!(stats::quartiles(&[f64::NAN]).is_none());
    assert_eq!(stats::quantile(&[0.0, 10.0], 0.3), Some(3.0));
    assert_eq!(stats::quantile(&[0.0, 10.0], 1.0), Some(10.0));

    let b = stats::box_stats(&[1.0, 2.0, 3.0, 4.0, 5.0, 100.0, -50.0]).unwrap();
    // q1 = 1.5, q3 = 4.5: fences −3 and 9.
    assert_eq!((b.q1, b.median, b.q3), (1.5, 3.0, 4.5));
    assert_eq!((b.whisker_low, b.whisker_high), (1.0, 5.0));
    assert_eq!(b.outliers, vec![-50.0, 100.0]);
}

#[test]
fn level_labels_are_stable() {
    let labels: Vec<String> = (0..=10)
        .map(|i| study::level_label((5 + i) as f64 * 1e-4))
        .collect();
    assert_eq!(
        labels,
        [
            "5e-4", "6e-4", "7e-4", "8e-4", "9e-4", "1e-3", "1.1e-3", "1.2e-3", "1.3e-3", "1.4e-3",
            "1.5e-3"
        ]
    );
}

#[test]
fn summary_nests_sensitivity_by_level_and_icm_by_benchmark() {
    let records = study();
    let summary = study::summarise(&records, None);
    let json = summary.to_json();
    let e = &json["experiments"];

    let mc = &e["mountain-car"]["fleet"];
    assert_eq!(mc["runs"], 10);
    assert_eq!(mc["median"], 54.5);
    assert_eq!(mc["q1"], 52.25);
    assert_eq!(mc["q3"], 56.75);
    assert_eq!(mc["success_rate"], 0.9);
    // Element-wise mean over seeds 0..9 of 0.8 + 0.01·seed.
    let c01 = mc["mean_correlation"][0][0][1].as_f64().unwrap();
    assert!((c01 - 0.845).abs() < 1e-12);
    let c11 = mc["mean_correlation"][1][0][1].as_f64().unwrap();
    assert!((c11 - 0.7).abs() < 1e-12);
    assert!(e["mountain-car"]["single"]["mean_correlation"].is_null());
    assert!(e["mountain-car"]["joint"]["mean_correlation"].is_null());
    assert!(e["wind-farm"]["fleet"]["success_rate"].is_null());

    let levels: Vec<&String> = e["sensitivity"].as_object().unwrap().keys().collect();
    assert_eq!(levels.len(), 3);
    for l in ["5e-4", "1e-3", "1.5e-3"] {
        assert_eq!(e["sensitivity"][l]["fleet"]["runs"], 10, "level {l}");
        assert_eq!(e["sensitivity"][l]["joint"]["runs"], 10, "level {l}");
    }
    for b in ["mountain-car", "cart-pole"] {
        assert_eq!(e["icm"][b]["fleet"]["runs"], 10);
        assert_eq!(e["icm"][b]["icm"]["runs"], 10);
        assert_eq!(e["icm"][b]["icm"]["mean_fit_seconds"], 1.0);
        assert!(e["icm"][b]["icm"]["mean_correlation"].is_array());
    }
    assert!(json["wall_seconds"].is_null());
    assert!(json["threads"].is_null());

    // Sensitivity cases come out in ascending power.
    let s = summary.experiment("sensitivity").unwrap();
    let keys: Vec<_> = s.cases.iter().map(|c| c.key.clone().unwrap()).collect();
    assert_eq!(keys, ["5e-4", "1e-3", "1.5e-3"]);
}

#[test]
fn the_summary_does_not_depend_on_the_order_of_the_records() {
    // Metrics whose float sum depends on the order of addition, and a tie for the best run.
    let mut records: Vec<RunRecord> = (0..12)
        .map(|seed| {
            let metric = [0.1, 1e16, 0.3, -1e16, 7.0, 0.2][seed as usize % 6] + 1e-3 * seed as f64;
            record(
                "mountain-car",
                "mountain-car",
                TargetType::Learned(ModelKind::Fleet),
                seed,
                None,
                metric,
                None,
            )
        })
        .collect();
    for seed in [12, 13] {
        records.push(record(
            "mountain-car",
            "mountain-car",
            TargetType::Learned(ModelKind::Single),
            seed,
            None,
            5.0,
            None,
        ));
    }
    let want = study::summarise(&records, None).to_json();
    assert_eq!(
        want["experiments"]["mountain-car"]["single"]["best_seed"],
        12
    );
    // Reading order as runs finish in parallel, or as shard files are merged.
    for order in [
        (0..records.len()).rev().collect::<Vec<_>>(),
        (0..records.len())
            .step_by(2)
            .chain((1..records.len()).step_by(2))
            .collect(),
    ] {
        let shuffled: Vec<RunRecord> = order.iter().map(|&i| records[i].clone()).collect();
        assert_eq!(study::summarise(&shuffled, None).to_json(), want);
    }
}

#[test]
fn shard_files_merge_and_the_first_record_of_a_key_wins() {
    let out = temp_dir("shards");
    let mc = |seed, metric| {
        record(
            "mountain-car",
            "mountain-car",
            TargetType::Learned(ModelKind::Fleet),
            seed,
            None,
            metric,
            Some(true),
        )
    };
    write_jsonl(
        &out.join("mountain-car/runs.jsonl"),
        &[mc(0, 10.0), mc(1, 11.0)],
    );
    write_jsonl(
        &out.join("mountain-car/runs.shard-0-of-2.jsonl"),
        &[mc(1, 99.0), mc(2, 12.0)],
    );
    write_jsonl(
        &out.join("mountain-car/runs.shard-1-of-2.jsonl"),
        &[mc(2, 98.0), mc(3, 13.0)],
    );
    // A line cut short by an interruption.
    let mut text =
        std::fs::read_to_string(out.join("mountain-car/runs.shard-1-of-2.jsonl")).unwrap();
    text.push_str("{\"experiment\": \"mountain-car\", \"bench");
    std::fs::write(out.join("mountain-car/runs.shard-1-of-2.jsonl"), text).unwrap();
    // The same seed at another sensitivity level is another run.
    let level = |l: f64| {
        record(
            "sensitivity",
            "mountain-car",
            TargetType::Learned(ModelKind::Fleet),
            0,
            Some(l),
            1.0,
            Some(true),
        )
    };
    write_jsonl(
        &out.join("sensitivity/runs.jsonl"),
        &[level(5e-4), level(6e-4), level(5e-4)],
    );

    let loaded = study::load_records(&out).unwrap();
    assert_eq!(loaded.records.len(), 6);
    assert_eq!(loaded.duplicates, 3);
    assert_eq!(loaded.skipped_lines.len(), 1);
    let metric = |seed| {
        loaded
            .records
            .iter()
            .find(|r| r.experiment == "mountain-car" && r.seed == seed)
            .unwrap()
            .metric
    };
    assert_eq!(
        (metric(0), metric(1), metric(2), metric(3)),
        (10.0, 11.0, 12.0, 13.0)
    );

    let summary = report::report_with(&out, &no_recompute()).unwrap();
    assert_eq!(summary.records, 6);
    assert_eq!(summary.duplicates, 3);
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(&summary.summary).unwrap()).unwrap();
    assert_eq!(json["experiments"]["mountain-car"]["fleet"]["runs"], 4);
    assert_eq!(json["experiments"]["mountain-car"]["fleet"]["median"], 11.5);
    clean(&out);
}

#[test]
fn claims_hold_on_data_shaped_like_the_paper() {
    let summary = study::summarise(&study(), None);
    let claims = study::evaluate_claims(&summary, Planner::Paper);
    assert_eq!(claims.len(), 6);
    for c in &claims {
        assert_eq!(c.verdict, Verdict::Yes, "claim {}: {:?}", c.id, c.evidence);
        assert!(c.disagreement.is_none());
    }
}

#[test]
fn claims_that_fail_say_so() {
    let mut records = study();
    for r in &mut records {
        // Fleet becomes the worst on mountain car; icm fits get cheap; correlations flip.
        if r.experiment == "mountain-car" && r.target == TargetType::Learned(ModelKind::Fleet) {
            r.metric += 500.0;
            r.success = Some(false);
            r.correlation = Some(vec![corr(0.1, 0.9), corr(0.1, 0.9)]);
        }
        if r.experiment == "icm" && r.target == TargetType::Learned(ModelKind::Icm) {
            r.fit_seconds = 0.01;
        }
        if r.experiment == "wind-farm" && r.target == TargetType::Learned(ModelKind::Joint) {
            r.metric = 1.047;
        }
    }
    let claims = study::evaluate_claims(&study::summarise(&records, None), Planner::Paper);
    let verdict = |id: &str| claims.iter().find(|c| c.id == id).unwrap();
    for id in ["i", "ii", "iii", "iv", "vi"] {
        let c = verdict(id);
        assert_eq!(c.verdict, Verdict::No, "claim {id}");
        assert!(
            c.disagreement
                .as_ref()
                .is_some_and(|d| d.starts_with("Our result disagrees with the paper")),
            "claim {id}"
        );
    }
    assert_eq!(verdict("v").verdict, Verdict::Yes);
    assert!(verdict("ii").evidence[0].contains("0%"));
}

#[test]
fn the_report_and_every_figure_come_from_a_synthetic_study() {
    let out = temp_dir("full");
    let records = study();
    for name in [
        "mountain-car",
        "cart-pole",
        "cart-pole-no-termination",
        "wind-farm",
        "sensitivity",
        "icm",
    ] {
        let of: Vec<RunRecord> = records
            .iter()
            .filter(|r| r.experiment == name)
            .cloned()
            .collect();
        // Half in the main file, half in a shard.
        let (a, b) = of.split_at(of.len() / 2);
        write_jsonl(&out.join(name).join("runs.jsonl"), a);
        write_jsonl(&out.join(name).join("runs.shard-1-of-2.jsonl"), b);
    }
    std::fs::write(
        out.join("study.json"),
        r#"{"invocations": [{"wall_seconds": 3600.5, "threads": 8, "experiments": ["mountain-car"],
            "runs_done": 10, "quick": false},
           {"wall_seconds": 60.0, "threads": 2, "experiments": [], "runs_done": 0, "quick": false}]}"#,
    )
    .unwrap();

    // The stable planner's experiments and both sample-efficiency studies, in one file each.
    let mut extra = stable_study();
    // Joint's values dip below zero on cart-pole, by 5% of their largest value.
    for r in &mut extra {
        if r.experiment == "cart-pole-stable" && r.target == TargetType::Learned(ModelKind::Joint) {
            (r.negative_values, r.min_support_value, r.max_support_value) = (true, -0.5, 10.0);
        }
    }
    extra.extend(efficiency_study("sample-efficiency"));
    extra.extend(efficiency_study("sample-efficiency-stable"));
    for r in &extra {
        let path = out.join(&r.experiment).join("runs.jsonl");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .unwrap();
        use std::io::Write;
        writeln!(f, "{}", serde_json::to_string(r).unwrap()).unwrap();
    }

    let summary = report::report_with(&out, &no_recompute()).unwrap();
    assert_eq!(summary.records, records.len() + extra.len());
    assert_eq!(summary.duplicates, 0);

    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(&summary.summary).unwrap()).unwrap();
    assert_eq!(json["wall_seconds"], 3660.5);
    assert_eq!(json["threads"], 8);
    for name in [
        "mountain-car",
        "cart-pole",
        "cart-pole-no-termination",
        "wind-farm",
        "sensitivity",
        "icm",
    ] {
        assert!(json["experiments"][name].is_object(), "{name}");
    }
    let claims = json["claims"].as_array().unwrap();
    assert_eq!(claims.len(), 12);
    assert_eq!(claims[0]["planner"], "paper");
    assert_eq!(claims[11]["planner"], "stable");

    let md = std::fs::read_to_string(&summary.report).unwrap();
    for needle in [
        "## Against the paper",
        "## Qualitative claims",
        "### Under the paper's planner",
        "### Under the stable planner",
        "## The stable planner",
        "| mountain-car | grid 16×16 in the env's box | c² = 1, λ = (0.6, 0.5) | 0.15 | 1 step |",
        "| wind-farm | grid 21×21×1 in the env's box | c² = 1, λ = (0.0929, 0.0929, 1000) |",
        // Seeds 0–9 of each type: even seeds converge, multiples of 3 break the contraction.
        "| mountain-car-stable | 30 | 50% | 60% | 100% | 30% | — |",
        "| cart-pole-stable | 30 | 50% | 60% | 67% | 20% | 5.0% |",
        "| cart-pole | 5 | 40% (94.50) | 20% (94.50) | 90% (94.50) |",
        "## Deviations",
        "## Timing",
        "**(i) YES**",
        "**(vi) YES**",
        "| mountain-car | fleet | 86% | 90% (median 54.50) | 90% (median 54.50) |",
        "| 115 |",
        "1.027371 MW",
        "| mountain car | fleet | 89.7 | 4/8 | 7.8 (1.73 / 4.9) |",
        "1 h 01 min",
        "threads: 8",
        "figures/mountain-car_boxplot.svg",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle:?}");
    }
    for d in paper::DEVIATIONS {
        assert!(md.contains(d));
    }
    assert!(paper::DEVIATIONS.len() >= 11);

    for file in [
        "mountain-car_boxplot.svg",
        "cart-pole_boxplot.svg",
        "cart-pole-no-termination_boxplot.svg",
        "wind-farm_boxplot.svg",
        "mountain-car_correlation.svg",
        "cart-pole_correlation.svg",
        "mountain-car-stable_correlation.svg",
        "sensitivity_boxplot.svg",
        "sensitivity-stable_boxplot.svg",
        "icm_boxplot.svg",
        "icm-stable_boxplot.svg",
        "sample-efficiency_mountain-car.svg",
        "sample-efficiency_cart-pole.svg",
    ] {
        let path = out.join("figures").join(file);
        let svg = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("{file} missing"));
        assert!(svg.starts_with("<svg"), "{file}");
        assert!(summary.figures.contains(&path), "{file} not listed");
        assert!(md.contains(&format!("figures/{file}")), "{file} not linked");
    }
    let wind = std::fs::read_to_string(out.join("figures/wind-farm_boxplot.svg")).unwrap();
    assert!(wind.contains("current practice 1.027371 MW") && wind.contains("optimum 1.047888 MW"));
    let mc = std::fs::read_to_string(out.join("figures/mountain-car_boxplot.svg")).unwrap();
    assert!(mc.contains("90% success"));
    assert!(mc.contains("paper&apos;s planner") && mc.contains("stable planner"));
    let efficiency =
        std::fs::read_to_string(out.join("figures/sample-efficiency_cart-pole.svg")).unwrap();
    for label in [
        "fleet, stable",
        "joint, paper",
        "target samples",
        "success (%)",
    ] {
        assert!(
            efficiency.contains(label),
            "sample-efficiency figure lacks {label}"
        );
    }
    let heat = std::fs::read_to_string(out.join("figures/mountain-car_correlation.svg")).unwrap();
    for label in ["Δposition", "Δvelocity", "SA", "SB", "1.00"] {
        assert!(heat.contains(label), "heatmap lacks {label}");
    }
    clean(&out);
}

#[test]
fn the_value_function_figure_draws_a_grid() {
    let out = temp_dir("value");
    let n = 30;
    let x: Vec<f64> = (0..n)
        .map(|k| -1.1 + 1.65 * k as f64 / (n - 1) as f64)
        .collect();
    let y: Vec<f64> = (0..n)
        .map(|k| -1.0 + 2.0 * k as f64 / (n - 1) as f64)
        .collect();
    let values: Vec<f64> = (0..n * n)
        .map(|r| {
            let (px, py) = (x[r % n], y[r / n]);
            (-((px - 0.45).powi(2) + py * py) / 0.5).exp() * 100.0
        })
        .collect();
    let panel = |title: &str| plot::ValuePanel {
        title: title.into(),
        x_label: "position".into(),
        y_label: "velocity / 0.07".into(),
        x: x.clone(),
        y: y.clone(),
        values: values.clone(),
        support: vec![(-0.5, 0.0), (0.2, 0.5)],
        trajectory: vec![(-0.5, 0.0), (-0.6, -0.3), (0.0, 0.8), (0.45, 0.1)],
        goal: Some((0.45, 0.0)),
    };
    let path = out.join("value.svg");
    plot::value_contours(
        &path,
        "value",
        &[panel("joint"), panel("single"), panel("fleet")],
        (1500, 500),
    )
    .unwrap();
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(svg.contains("goal") && svg.contains("fleet") && svg.contains("velocity / 0.07"));
    // The filled contours merge runs of equal band: far fewer rectangles than cells.
    assert!(svg.matches("<rect").count() < 3 * n * n);
    clean(&out);
}

#[test]
fn missing_experiments_and_tiny_studies_are_skipped_without_error() {
    let out = temp_dir("missing");
    // Nothing at all.
    let s = report::report_with(&out, &no_recompute()).unwrap();
    assert_eq!(s.records, 0);
    assert!(s.figures.is_empty());
    let md = std::fs::read_to_string(&s.report).unwrap();
    assert!(md.contains("No runs recorded: skipped"));
    assert!(md.contains("NOT EVALUATED"));

    // One wind-farm run of one target type, one icm run.
    write_jsonl(
        &out.join("wind-farm/runs.jsonl"),
        &[record(
            "wind-farm",
            "wind-farm",
            TargetType::Learned(ModelKind::Fleet),
            0,
            None,
            1.04,
            None,
        )],
    );
    write_jsonl(
        &out.join("icm/runs.jsonl"),
        &[record(
            "icm",
            "cart-pole",
            TargetType::Learned(ModelKind::Icm),
            0,
            None,
            1000.0,
            Some(false),
        )],
    );
    let s = report::report_with(&out, &ReportOptions::default()).unwrap();
    assert_eq!(s.records, 2);
    assert!(out.join("figures/wind-farm_boxplot.svg").exists());
    assert!(out.join("figures/icm_boxplot.svg").exists());
    assert!(!out.join("figures/mountain-car_boxplot.svg").exists());
    assert!(!out.join("figures/mountain-car_value.svg").exists());
    for c in &s.claims {
        assert_eq!(c.verdict, Verdict::NotEvaluated, "claim {}", c.id);
    }
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&s.summary).unwrap()).unwrap();
    assert_eq!(json["experiments"]["icm"]["cart-pole"]["icm"]["runs"], 1);
    assert!(json["experiments"].get("mountain-car").is_none());
    assert!(report::report(&out.join("does-not-exist")).is_err());
    clean(&out);
}

/// The synthetic study under the stable planner's names (`mountain-car-stable`, …).
fn stable_study() -> Vec<RunRecord> {
    study()
        .into_iter()
        .filter(|r| r.experiment != "cart-pole-no-termination")
        .map(|mut r| {
            r.experiment.push_str("-stable");
            r.planner = Planner::Stable;
            r
        })
        .collect()
}

/// A sample-efficiency study: success grows with the target's samples, fastest for fleet.
fn efficiency_study(experiment: &str) -> Vec<RunRecord> {
    let mut out = Vec::new();
    for (bench, counts) in [("mountain-car", [3, 5, 10]), ("cart-pole", [2, 5, 10])] {
        for (k, n) in counts.into_iter().enumerate() {
            for (t, start) in [
                (TargetType::Learned(ModelKind::Joint), 2),
                (TargetType::Learned(ModelKind::Single), 0),
                (TargetType::Learned(ModelKind::Fleet), 7),
            ] {
                for seed in 0..10 {
                    let succeeded = seed < (start + 2 * k as u64).min(10);
                    out.push(record(
                        experiment,
                        bench,
                        t,
                        seed,
                        Some(n as f64),
                        100.0 - 10.0 * k as f64 + seed as f64,
                        Some(succeeded),
                    ));
                }
            }
        }
    }
    out
}

#[test]
fn claims_are_checked_under_each_planner_on_its_own_experiments() {
    let records = stable_study();
    let summary = study::summarise(&records, None);
    let stable = study::evaluate_claims(&summary, Planner::Stable);
    assert_eq!(stable.len(), 6);
    for c in &stable {
        assert_eq!(c.planner, Planner::Stable);
        assert_eq!(c.verdict, Verdict::Yes, "claim {}: {:?}", c.id, c.evidence);
        assert!(
            c.evidence.iter().any(|e| e.contains("-stable")),
            "{:?}",
            c.evidence
        );
    }
    for c in study::evaluate_claims(&summary, Planner::Paper) {
        assert_eq!(
            c.verdict,
            Verdict::NotEvaluated,
            "no paper-planner runs: claim {}",
            c.id
        );
    }
    // Both planners' claims when both have runs; the paper planner's alone otherwise.
    let mut both = study();
    both.extend(stable_study());
    let all = study::evaluate_all_claims(&study::summarise(&both, None));
    assert_eq!(all.len(), 12);
    assert_eq!(
        all.iter().filter(|c| c.planner == Planner::Stable).count(),
        6
    );
    let paper_only = study::evaluate_all_claims(&study::summarise(&study(), None));
    assert!(paper_only.len() == 6 && paper_only.iter().all(|c| c.planner == Planner::Paper));
}

#[test]
fn the_sample_efficiency_study_nests_by_benchmark_and_sample_count() {
    let records = efficiency_study("sample-efficiency");
    let summary = study::summarise(&records, None);
    let e = summary.experiment("sample-efficiency").unwrap();
    let keys: Vec<String> = e.cases.iter().map(|c| c.key.clone().unwrap()).collect();
    assert_eq!(
        keys,
        [
            "mountain-car 3",
            "mountain-car 5",
            "mountain-car 10",
            "cart-pole 2",
            "cart-pole 5",
            "cart-pole 10"
        ]
    );
    let json = summary.to_json();
    let cell = &json["experiments"]["sample-efficiency"]["cart-pole 10"];
    assert_eq!(cell["fleet"]["success_rate"], 1.0);
    assert_eq!(cell["single"]["success_rate"], 0.4);
    assert_eq!(cell["joint"]["runs"], 10);
    assert_eq!(study::level_label(40.0), "40");
}

/// The whole report, value-function recomputation included, of a real study:
/// `FWPI_REPORT_DIR=results cargo test -p xtask --test integration report -- --ignored`.
#[test]
#[ignore = "needs a study directory in FWPI_REPORT_DIR"]
fn report_of_a_real_study() {
    let dir = PathBuf::from(std::env::var_os("FWPI_REPORT_DIR").expect("FWPI_REPORT_DIR"));
    let summary = report::report(&dir).unwrap();
    eprintln!("{summary}");
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
}
