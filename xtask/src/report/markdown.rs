//! `report.md`: the tables beside the paper's numbers, the claims, the deviations, the timings.

use std::fmt::Write as _;

use fwpi::study::paper::{
    DEVIATIONS, PAPER_VALUE_VARIANCE, REFERENCE_TABLE, paper_success, wind_reference,
};
use fwpi::study::{
    CLEAR_CORRELATION, CLEAR_MEDIAN, CLEAR_SUCCESS, SIMILAR_MEDIAN, SIMILAR_SUCCESS,
};
use fwpi::study::{
    Claim, ExperimentSummary, Loaded, Nesting, Study, Summary, TARGET_ORDER, TargetStats, dim_name,
    experiment_metric_label, fixed2, level_label, num, opt_num, output_dim_names, pct, plain,
    stats::quartiles,
};
use fwpi::{
    BenchmarkName, Experiment, ExperimentName, ModelKind, Planner, StablePlanner, TargetType, envs,
};

use super::figures::{Figure, planner_title};
use crate::plot;

fn duration(seconds: f64) -> String {
    if seconds >= 3600.0 {
        format!(
            "{:.0} h {:02.0} min",
            (seconds / 3600.0).floor(),
            (seconds % 3600.0) / 60.0
        )
    } else if seconds >= 60.0 {
        format!("{:.1} min", seconds / 60.0)
    } else {
        format!("{seconds:.1} s")
    }
}

fn correlation_cell(s: &TargetStats, dims: &[String]) -> String {
    match s.target_row() {
        None => "—".into(),
        Some(rows) => rows
            .iter()
            .enumerate()
            .map(|(d, row)| {
                let values: Vec<String> = row.iter().map(|v| fixed2(*v)).collect();
                format!("{} [{}]", dim_name(dims, d), values.join(", "))
            })
            .collect::<Vec<_>>()
            .join("<br>"),
    }
}

fn runs_cell(s: &TargetStats) -> String {
    match s.expected_runs {
        Some(e) if e != s.runs => format!("{} of {e}", s.runs),
        _ => s.runs.to_string(),
    }
}

fn metric_cell(s: &TargetStats) -> String {
    match (s.median, s.q1, s.q3) {
        (Some(m), Some(a), Some(b)) => format!("{} [{}, {}]", num(m), num(a), num(b)),
        _ => "—".into(),
    }
}

fn success_cell(s: &TargetStats) -> String {
    match (s.success_rate, s.successes) {
        (Some(r), Some(k)) => format!("{:.0}% ({k}/{})", 100.0 * r, s.runs),
        _ => "—".into(),
    }
}

/// The table of one experiment: a row per case and target type.
fn targets_table(md: &mut String, e: &ExperimentSummary) {
    let key_header = match e.nesting {
        Nesting::Flat => None,
        Nesting::Level => Some("source A power"),
        Nesting::Benchmark => Some("benchmark"),
        Nesting::BenchmarkLevel => Some("benchmark, target samples"),
    };
    let show_paper = e.cases.iter().any(|c| {
        c.targets
            .iter()
            .any(|(t, _)| paper_success(c.benchmark, *t).is_some())
    }) && e.nesting == Nesting::Flat;
    let mut header = Vec::new();
    if let Some(k) = key_header {
        header.push(k.to_string());
    }
    header.extend(["target", "runs", "median metric [q1, q3]", "success"].map(String::from));
    if show_paper {
        header.push("paper success".into());
    }
    header.extend(
        [
            "mean corr(G) row of T",
            "mean seconds (fit / PI)",
            "PI converged",
            "ρ(γP) ≥ 1",
            "negative values",
            "diverged",
        ]
        .map(String::from),
    );
    let _ = writeln!(md, "| {} |", header.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for c in &e.cases {
        let dims = output_dim_names(c.benchmark);
        for (t, s) in &c.targets {
            let mut row = Vec::new();
            if key_header.is_some() {
                row.push(match (e.nesting, c.level) {
                    // Source A's power as a fraction of the target's (1.5e-3).
                    (Nesting::Level, Some(l)) => format!(
                        "{} (A/T {:.2})",
                        c.key.clone().unwrap_or_default(),
                        l / envs::MountainCar::default().power
                    ),
                    _ => c.key.clone().unwrap_or_default(),
                });
            }
            row.push(t.name().to_string());
            row.push(runs_cell(s));
            row.push(metric_cell(s));
            row.push(success_cell(s));
            if show_paper {
                row.push(pct(paper_success(c.benchmark, *t)));
            }
            row.push(correlation_cell(s, &dims));
            row.push(format!(
                "{:.1} ({:.2} / {:.1})",
                s.mean_seconds, s.mean_fit_seconds, s.mean_policy_iteration_seconds
            ));
            row.push(format!("{:.0}%", 100.0 * s.converged_rate));
            row.push(format!("{:.0}%", 100.0 * s.contraction_violated_rate));
            row.push(format!("{:.0}%", 100.0 * s.negative_values_rate));
            row.push(format!("{:.0}%", 100.0 * s.diverged_rate));
            let _ = writeln!(md, "| {} |", row.join(" | "));
        }
    }
    md.push('\n');
}

/// Success per target type (columns) against the target's sample count (rows), per benchmark.
fn efficiency_table(md: &mut String, e: &ExperimentSummary) {
    let targets: Vec<TargetType> = TARGET_ORDER
        .into_iter()
        .filter(|t| e.cases.iter().any(|c| c.target(*t).is_some()))
        .collect();
    let _ = writeln!(
        md,
        "Success (median metric) against the target's samples:\n\n| benchmark | target samples | {} |\n|---|---|{}",
        targets
            .iter()
            .map(|t| t.name())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(targets.len())
    );
    for c in &e.cases {
        let cells: Vec<String> = targets
            .iter()
            .map(|t| {
                c.target(*t).map_or("—".into(), |s| {
                    format!("{} ({})", pct(s.success_rate), opt_num(s.median))
                })
            })
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            c.benchmark,
            c.level.map_or("—".into(), level_label),
            cells.join(" | ")
        );
    }
    md.push('\n');
}

/// What the stable planner sets per benchmark, and how the planners' iterations ended.
/// The yaw rows: the median fraction of the optimal gain per row length and target type, and
/// the run times.
fn rows_tables(md: &mut String, e: &ExperimentSummary) {
    let rows: Vec<(fwpi::RowLength, &fwpi::study::CaseSummary)> = e
        .cases
        .iter()
        .filter_map(|c| match c.benchmark {
            BenchmarkName::YawRow(n) => Some((n, c)),
            _ => None,
        })
        .collect();
    let targets: Vec<TargetType> = TARGET_ORDER
        .into_iter()
        .filter(|t| rows.iter().any(|(_, c)| c.target(*t).is_some()))
        .collect();
    if rows.is_empty() || targets.is_empty() {
        return;
    }
    let names: Vec<String> = targets.iter().map(|t| t.name().to_string()).collect();
    let _ = writeln!(
        md,
        "Fraction of the target row's optimal gain reached, (P_T − P₀)/(P* − P₀), with P₀ the \
         power at zero yaw and P* the optimum of the controlled yaws by serial refine on the \
         true wake model: median [q1, q3] per row length and target type.\n"
    );
    let _ = writeln!(
        md,
        "| turbines | P₀ (MW) | P* (MW) | gain | {} |\n|---|---|---|---|{}",
        names.join(" | "),
        "---|".repeat(names.len())
    );
    for (n, c) in &rows {
        let optimum = fwpi::yaw_row_optimum(*n);
        let cells: Vec<String> = targets
            .iter()
            .map(|t| {
                c.target(*t)
                    .map_or("—".into(), |s| match (s.median, s.q1, s.q3) {
                        (Some(m), Some(a), Some(b)) => format!("{m:.3} [{a:.3}, {b:.3}]"),
                        _ => "—".into(),
                    })
            })
            .collect();
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:+.1}% | {} |",
            n.turbines(),
            optimum.zero_yaw_power_w / 1e6,
            optimum.power_w / 1e6,
            100.0 * optimum.gain_w() / optimum.zero_yaw_power_w,
            cells.join(" | ")
        );
    }
    let _ = writeln!(
        md,
        "\nMean wall seconds of a run (fit / policy iteration) per row length and target type:\n"
    );
    let _ = writeln!(
        md,
        "| turbines | {} |\n|---|{}",
        names.join(" | "),
        "---|".repeat(names.len())
    );
    for (n, c) in &rows {
        let cells: Vec<String> = targets
            .iter()
            .map(|t| {
                c.target(*t).map_or("—".into(), |s| {
                    format!(
                        "{:.1} ({:.1} / {:.1})",
                        s.mean_seconds, s.mean_fit_seconds, s.mean_policy_iteration_seconds
                    )
                })
            })
            .collect();
        let _ = writeln!(md, "| {} | {} |", n.turbines(), cells.join(" | "));
    }
    md.push('\n');
}

fn stable_planner_section(md: &mut String, summary: &Summary) {
    let _ = writeln!(md, "## The stable planner\n");
    let _ = writeln!(
        md,
        "fwpi's own planner, beside the paper's: the same GP value function, closed-form \
         evaluation and greedy improvement, set up so that γP stays a contraction. Its constants \
         were chosen on seeds 100–149; the study reports seeds 0–49. A grid draws nothing where \
         the Latin hypercube draws its permutations, so under the two planners a seed gives \
         different transition batches (drawn the same way): the planners are compared on \
         independent draws.\n"
    );
    let _ = writeln!(
        md,
        "| benchmark | support | value GP (held) | noise | action held | goal states | iterations |\n|---|---|---|---|---|---|---|"
    );
    for (bench, plan) in [
        (BenchmarkName::MountainCar, StablePlanner::mountain_car()),
        (BenchmarkName::CartPole, StablePlanner::cart_pole()),
        (BenchmarkName::WindFarm, StablePlanner::wind_farm()),
    ] {
        let pi = &plan.policy_iteration;
        let gp = match &pi.value_gp.hyperparameters {
            fwpi::gprl::ValueHyperparameters::Fixed {
                signal_variance,
                lengthscales,
            } => {
                let ls = match lengthscales {
                    fwpi::gprl::LengthScales::Absolute(l) => l.clone(),
                    fwpi::gprl::LengthScales::BoxFraction(l) => l.clone(),
                };
                format!(
                    "c² = {signal_variance}, λ = ({})",
                    ls.iter().map(|&l| plain(l)).collect::<Vec<_>>().join(", ")
                )
            }
            other => format!("{other:?}"),
        };
        let bounds = plan
            .support
            .bounds
            .as_ref()
            .map_or(" in the env's box".into(), |b| {
                format!(
                    " in ({})",
                    b.iter()
                        .map(|(lo, hi)| format!("{lo}…{hi}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            });
        let _ = writeln!(
            md,
            "| {bench} | {}{bounds} | {gp} | {} | {} | {} | ≤ {}, until the policy is unchanged |",
            plan.support.design.label(),
            pi.value_gp.noise_variance,
            match pi.action_repeat {
                1 => "1 step".to_string(),
                k => format!("{k} steps"),
            },
            match plan.goal {
                fwpi::GoalInPlanning::Absorbing => "absorbing at R_max/(1 − γ)",
                fwpi::GoalInPlanning::Ignore => "as the paper planner",
            },
            pi.max_iterations
        );
    }
    let _ = writeln!(
        md,
        "\nHow policy iteration ended, per experiment (all target types): converged before the \
         cap, ρ(γP) < 1 at the last iteration, no negative support value (every reward is ≥ 0), \
         and all three; for the runs with a negative value, how deep it goes: the median over \
         those runs of −(smallest support value)/(largest).\n"
    );
    let _ = writeln!(
        md,
        "| experiment | runs | converged | ρ(γP) < 1 | no negative values | all three | depth of the negative values |\n|---|---|---|---|---|---|---|"
    );
    for e in &summary.experiments {
        let stats: Vec<&TargetStats> = e
            .cases
            .iter()
            .flat_map(|c| c.targets.iter().map(|(_, s)| s))
            .collect();
        let runs: usize = stats.iter().map(|s| s.runs).sum();
        if runs == 0 {
            continue;
        }
        let share = |f: fn(&TargetStats) -> f64| {
            stats.iter().map(|s| f(s) * s.runs as f64).sum::<f64>() / runs as f64
        };
        let depths: Vec<f64> = stats
            .iter()
            .flat_map(|s| s.negative_depths.iter().copied())
            .collect();
        let _ = writeln!(
            md,
            "| {} | {runs} | {:.0}% | {:.0}% | {:.0}% | {:.0}% | {} |",
            e.name,
            100.0 * share(|s| s.converged_rate),
            100.0 * (1.0 - share(|s| s.contraction_violated_rate)),
            100.0 * (1.0 - share(|s| s.negative_values_rate)),
            100.0 * share(|s| s.healthy_rate),
            quartiles(&depths).map_or("—".into(), |q| format!("{:.1}%", 100.0 * q.median))
        );
    }
    md.push('\n');
}

pub(super) fn render(
    summary: &Summary,
    claims: &[Claim],
    loaded: &Loaded,
    study: Option<&Study>,
    figures: &[Figure],
    warnings: &[String],
) -> String {
    let reference = wind_reference();
    let (current_practice_mw, optimum_mw) = (reference.current_practice_mw, reference.optimum_mw);
    let mut md = String::new();
    let _ = writeln!(md, "# fwpi: reproduction report\n");
    let _ = writeln!(
        md,
        "Fleet Control using Coregionalized Gaussian Process Policy Iteration, reimplemented in \
         Rust. Generated by `cargo xtask report` from {} run records in {} files ({} duplicate \
         records dropped, {} unreadable lines skipped).\n",
        summary.records,
        loaded.files.len(),
        loaded.duplicates,
        loaded.skipped_lines.len()
    );
    match study {
        Some(s) if !s.invocations.is_empty() => {
            let _ = writeln!(
                md,
                "Wall time {} over {} invocation(s) of `cargo xtask reproduce` (summed; shards \
                 run elsewhere add up too), threads: {}.{}\n",
                duration(s.wall_seconds().unwrap_or(0.0)),
                s.invocations.len(),
                s.threads().map_or("unknown".into(), |t| t.to_string()),
                if s.quick() {
                    " **Quick study** (two seeds per case): the numbers are a first look, not the \
                     study."
                } else {
                    ""
                }
            );
        }
        _ => {
            let _ = writeln!(md, "Wall time and threads: unknown (no `study.json`).\n");
        }
    }
    if !loaded.failures.is_empty() {
        let _ = writeln!(
            md,
            "{} run(s) failed and never produced a record:\n",
            loaded.failures.len()
        );
        for (k, e) in &loaded.failures {
            let _ = writeln!(md, "- `{k}`: {e}");
        }
        md.push('\n');
    }

    // Against the paper.
    let _ = writeln!(md, "## Against the paper\n");
    let _ = writeln!(
        md,
        "fwpi runs every experiment under two planners: the **paper's planner** (GP policy \
         iteration as the paper has it: Latin-hypercube support, the value GP refitted by evidence \
         maximisation after every evaluation) and fwpi's **stable planner** (grid support, held \
         value-GP hyperparameters, convergence by an unchanged policy, held actions; its \
         constants were chosen on seeds 100–149, the study reports seeds 0–49; see \"The stable \
         planner\" below). The transition models are fitted the same way under both.\n"
    );
    let _ = writeln!(
        md,
        "### Success rates: the paper, and fwpi under each planner\n"
    );
    let _ = writeln!(
        md,
        "| experiment | target | the paper | paper's planner | stable planner |\n|---|---|---|---|---|"
    );
    let success_of = |name: &str, t: TargetType| {
        summary.flat_target(name, t).map_or("—".into(), |s| {
            format!("{} (median {})", pct(s.success_rate), opt_num(s.median))
        })
    };
    for (experiment, benchmark) in [
        (ExperimentName::MountainCar, BenchmarkName::MountainCar),
        (ExperimentName::CartPole, BenchmarkName::CartPole),
        (
            ExperimentName::CartPoleNoTermination,
            BenchmarkName::CartPole,
        ),
    ] {
        let name = experiment.name();
        for t in [
            TargetType::Learned(ModelKind::Joint),
            TargetType::Learned(ModelKind::Single),
            TargetType::Learned(ModelKind::Fleet),
        ] {
            let stable = if experiment == ExperimentName::CartPoleNoTermination {
                "— (no such variant)".to_string()
            } else {
                success_of(&experiment.under(Planner::Stable), t)
            };
            let _ = writeln!(
                md,
                "| {name} | {t} | {} | {} | {stable} |",
                pct(paper_success(benchmark, t)),
                success_of(name, t),
            );
        }
    }
    let _ = writeln!(
        md,
        "\nThe paper's cart-pole is GPRL without absorbing failure states; both of our variants \
         are set beside it.\n"
    );
    let _ = writeln!(md, "### Wind farm: median final power (MW)\n");
    let _ = writeln!(
        md,
        "Current practice {current_practice_mw} MW, optimum {optimum_mw} MW; the paper: fleet \
         close to the optimum, joint close to current practice.\n"
    );
    let _ = writeln!(
        md,
        "| target | paper's planner | stable planner |\n|---|---|---|"
    );
    let power_of = |name: &str, t: TargetType| {
        summary
            .flat_target(name, t)
            .and_then(|s| s.median)
            .map_or("—".into(), |m| format!("{m:.5}"))
    };
    for t in [
        TargetType::Learned(ModelKind::Joint),
        TargetType::Learned(ModelKind::Single),
        TargetType::Learned(ModelKind::Fleet),
        TargetType::Oracle,
    ] {
        let (paper, stable) = if t == TargetType::Oracle {
            let oracle = |p: Planner| {
                summary
                    .experiment(&ExperimentName::Oracle.under(p))
                    .and_then(|e| e.case(BenchmarkName::WindFarm.name()))
                    .and_then(|c| c.target(t))
                    .and_then(|s| s.median)
                    .map_or("—".into(), |m| format!("{m:.5}"))
            };
            (oracle(Planner::Paper), oracle(Planner::Stable))
        } else {
            (
                power_of(&ExperimentName::WindFarm.under(Planner::Paper), t),
                power_of(&ExperimentName::WindFarm.under(Planner::Stable), t),
            )
        };
        let _ = writeln!(md, "| {t} | {paper} | {stable} |");
    }
    md.push('\n');
    let _ = writeln!(
        md,
        "### Mean predictive variance of the value GP (mountain car)\n"
    );
    let _ = writeln!(
        md,
        "Over a 100 × 100 grid of the support box. The paper reports it for its best runs \
         (labelled \"std\"); ours: the best run (lowest metric) of each target type, and the \
         mean over all runs.\n"
    );
    let _ = writeln!(
        md,
        "| target | paper \"std\" | paper's planner: best run (seed, metric) | mean over runs | stable planner: best run (seed, metric) | mean over runs |\n|---|---|---|---|---|---|"
    );
    for (t, paper) in PAPER_VALUE_VARIANCE {
        let cells: Vec<String> = Planner::ALL
            .iter()
            .copied()
            .flat_map(|p| {
                let s = summary.flat_target(&ExperimentName::MountainCar.under(p), t);
                [
                    s.and_then(|s| {
                        Some(format!(
                            "{} (seed {}, {})",
                            plot::short_number(s.best_value_mean_variance?),
                            s.best_seed?,
                            num(s.best_metric?)
                        ))
                    })
                    .unwrap_or("—".into()),
                    s.and_then(|s| s.mean_value_mean_variance)
                        .map_or("—".into(), plot::short_number),
                ]
            })
            .collect();
        let _ = writeln!(md, "| {t} | {paper:.0} | {} |", cells.join(" | "));
    }
    md.push('\n');
    let _ = writeln!(
        md,
        "### The reference implementation (Python, GPy 1.15, numpy 2) on this machine type, seeds 1–8\n"
    );
    let _ = writeln!(md, "For context (docs/experiments.md §13.3):\n");
    md.push_str(REFERENCE_TABLE);
    md.push('\n');

    // Claims.
    let _ = writeln!(md, "## Qualitative claims\n");
    let _ = writeln!(
        md,
        "Each claim is checked from our data; thresholds: \"similar\" = success rates within {:.0} \
         points and medians within {:.0}% of the larger; \"clearly above\" (correlations) = by at \
         least {CLEAR_CORRELATION}; \"clearly best\" = best median, success ≥ the others', and \
         ahead by ≥ {:.0} success points or ≥ {:.0}% in median.\n",
        100.0 * SIMILAR_SUCCESS,
        100.0 * SIMILAR_MEDIAN,
        100.0 * CLEAR_SUCCESS,
        100.0 * CLEAR_MEDIAN
    );
    for &planner in Planner::ALL {
        let of: Vec<&Claim> = claims.iter().filter(|c| c.planner == planner).collect();
        if of.is_empty() {
            continue;
        }
        let _ = writeln!(
            md,
            "### Under the {} (experiments {})\n",
            planner_title(planner),
            [
                ExperimentName::MountainCar,
                ExperimentName::CartPole,
                ExperimentName::WindFarm,
                ExperimentName::Sensitivity,
                ExperimentName::Icm,
            ]
            .map(|b| format!("`{}`", b.under(planner)))
            .join(", ")
        );
        for c in of {
            let _ = writeln!(
                md,
                "- **({}) {}** — {}",
                c.id,
                c.verdict.word(),
                c.statement
            );
            for line in &c.evidence {
                let _ = writeln!(md, "  - {line}");
            }
            if let Some(d) = &c.disagreement {
                let _ = writeln!(md, "  - {d}");
            }
        }
        md.push('\n');
    }

    // The stable planner.
    stable_planner_section(&mut md, summary);

    // Experiments.
    let _ = writeln!(md, "## Experiments\n");
    for def in Experiment::all() {
        if summary.experiment(&def.name).is_none() {
            let _ = writeln!(
                md,
                "### {}\n\n{}. No runs recorded: skipped.\n",
                def.name, def.description
            );
        }
    }
    for e in &summary.experiments {
        let _ = writeln!(md, "### {}\n", e.name);
        if let Some(d) = &e.description {
            let _ = writeln!(md, "{d}. ");
        }
        let one_label = e
            .cases
            .windows(2)
            .all(|w| w[0].benchmark.metric_label() == w[1].benchmark.metric_label());
        let metric = if e.nesting == Nesting::Benchmark && one_label {
            e.cases[0].benchmark.metric_label().to_string()
        } else if e.nesting == Nesting::Benchmark {
            e.cases
                .iter()
                .map(|c| format!("{} {}", c.benchmark, c.benchmark.metric_label()))
                .collect::<Vec<_>>()
                .join("; ")
        } else {
            experiment_metric_label(&e.name)
        };
        let _ = writeln!(md, "{} runs; metric: {metric}.\n", e.runs);
        targets_table(&mut md, e);
        let kind = ExperimentName::of(&e.name).map(|(kind, _)| kind);
        if kind == Some(ExperimentName::SampleEfficiency) {
            efficiency_table(&mut md, e);
        }
        if kind == Some(ExperimentName::WindFarm)
            && let Some(c) = e.flat()
        {
            let _ = writeln!(
                md,
                "Median final power against current practice ({current_practice_mw} MW, both yaws \
                 0) and the optimum ({optimum_mw} MW at (±{}°, {}°)):\n",
                reference.optimum_yaw_up_deg, reference.optimum_yaw_down_deg
            );
            let _ = writeln!(
                md,
                "| target | median (MW) | gain over current practice | share of the attainable gain | gap to optimum |\n|---|---|---|---|---|"
            );
            for (t, s) in &c.targets {
                if let Some(m) = s.median {
                    let _ = writeln!(
                        md,
                        "| {t} | {m:.4} | {:+.4} MW ({:+.2}%) | {:.0}% | {:.4} MW |",
                        m - current_practice_mw,
                        100.0 * (m - current_practice_mw) / current_practice_mw,
                        100.0 * (m - current_practice_mw) / (optimum_mw - current_practice_mw),
                        optimum_mw - m
                    );
                }
            }
            md.push('\n');
        }
        if kind == Some(ExperimentName::WindFarmRows) {
            rows_tables(&mut md, e);
        }
        for f in figures.iter().filter(|f| f.belongs_to(&e.name)) {
            let _ = writeln!(md, "![{}]({})\n", f.caption, f.file);
        }
    }

    // Deviations.
    let _ = writeln!(md, "## Deviations\n");
    for d in DEVIATIONS {
        let _ = writeln!(md, "- {d}");
    }
    let warm: Vec<String> = Experiment::all()
        .into_iter()
        .filter(|e| {
            e.cases
                .iter()
                .any(|c| c.benchmark.learn.policy_iteration.value_gp.warm_start)
        })
        .map(|e| e.name)
        .collect();
    if !warm.is_empty() {
        let _ = writeln!(
            md,
            "- Value-GP refits start from the previous iteration's hyperparameters (the first \
             from c² = 1, λ = 1 as the reference) in: {}.",
            warm.join(", ")
        );
    }
    md.push('\n');

    // Timing.
    let _ = writeln!(md, "## Timing\n");
    let _ = writeln!(
        md,
        "| experiment | target | runs | mean seconds | total seconds | mean fit seconds | mean PI seconds |\n|---|---|---|---|---|---|---|"
    );
    for e in &summary.experiments {
        for t in TARGET_ORDER {
            let stats: Vec<&TargetStats> = e.cases.iter().filter_map(|c| c.target(t)).collect();
            let runs: usize = stats.iter().map(|s| s.runs).sum();
            if runs == 0 {
                continue;
            }
            let weighted = |f: fn(&TargetStats) -> f64| {
                stats.iter().map(|s| f(s) * s.runs as f64).sum::<f64>() / runs as f64
            };
            let total: f64 = stats.iter().map(|s| s.total_seconds).sum();
            let _ = writeln!(
                md,
                "| {} | {t} | {runs} | {:.1} | {:.0} | {:.2} | {:.1} |",
                e.name,
                total / runs as f64,
                total,
                weighted(|s| s.mean_fit_seconds),
                weighted(|s| s.mean_policy_iteration_seconds)
            );
        }
    }
    let all_stats = || {
        summary
            .experiments
            .iter()
            .flat_map(|e| e.cases.iter().flat_map(|c| c.targets.iter()))
            .map(|(_, s)| s)
    };
    let total: f64 = all_stats().map(|s| s.computed_seconds).sum();
    let shared: usize = all_stats().map(|s| s.shared_runs).sum();
    let records: usize = all_stats().map(|s| s.runs).sum();
    let _ = writeln!(
        md,
        "\nSum of the runs' wall seconds: {total:.0} s ({}).\n",
        duration(total)
    );
    if shared > 0 {
        let _ = writeln!(
            md,
            "{shared} of the {records} records are shared with another experiment's run of the \
             same computation (the same benchmark, target type and seed: `computation` in the \
             record) and were computed once, for the experiment named in their `computed_by`; \
             the sum above counts each computation once, the table's totals each experiment's \
             records.\n"
        );
    }
    if let Some(s) = study
        && !s.invocations.is_empty()
    {
        let _ = writeln!(
            md,
            "| invocation | wall time | threads | runs done | failed | quick | shard | experiments |\n|---|---|---|---|---|---|---|---|"
        );
        for (k, i) in s.invocations.iter().enumerate() {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                k + 1,
                duration(i.wall_seconds),
                i.threads,
                i.runs_done,
                i.runs_failed,
                if i.quick { "yes" } else { "no" },
                i.shard.map_or("—".into(), |s| s.to_string()),
                i.experiments.join(", ")
            );
        }
        md.push('\n');
    }

    // Figures.
    let _ = writeln!(md, "## Figures\n");
    if figures.is_empty() {
        let _ = writeln!(md, "None written.\n");
    }
    for f in figures {
        let _ = writeln!(md, "- [{}]({}): {}", f.file, f.file, f.caption);
    }
    if !warnings.is_empty() || !loaded.skipped_lines.is_empty() {
        let _ = writeln!(md, "\n## Notes\n");
        for w in warnings {
            let _ = writeln!(md, "- {w}");
        }
        for l in &loaded.skipped_lines {
            let _ = writeln!(md, "- unreadable line skipped: {l}");
        }
    }
    md
}
