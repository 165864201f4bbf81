//! The figure specifications of the report: which panels, series and reference lines each figure
//! of a study shows (drawn by [`crate::plot`]).

use std::path::Path;

use fwpi::study::paper::wind_reference;
use fwpi::study::{
    CaseSummary, ExperimentSummary, Summary, TARGET_ORDER, TargetStats, base_name, dim_name,
    experiment_metric_label, member_labels, num, opt_num, output_dim_names,
};
use fwpi::{BenchmarkName, Experiment, ExperimentName, Metric, ModelKind, Planner, TargetType};

use super::ReportOptions;
use crate::plot::{
    self, BoxGroup, BoxPanel, BoxSeries, Corner, Heatmap, RateSeries, RefLine, ValuePanel,
};

/// A figure written by the report.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Path relative to OUT (`figures/….svg`).
    pub file: String,
    /// One-line caption.
    pub caption: String,
    /// The experiment it belongs to (the paper planner's name for a figure of both planners).
    pub experiment: String,
    /// Whether it sets both planners side by side (shown with the experiment under both).
    pub both_planners: bool,
}

impl Figure {
    /// Whether the figure belongs in the section of experiment `name`.
    pub fn belongs_to(&self, name: &str) -> bool {
        self.experiment == name || (self.both_planners && self.experiment == base_name(name))
    }
}

fn box_series(t: TargetType, s: &TargetStats, notes: Vec<String>) -> BoxSeries {
    BoxSeries {
        target: t,
        values: s.metrics.clone(),
        notes,
    }
}

fn success_note(s: &TargetStats) -> String {
    match s.success_rate {
        Some(r) => format!("{:.0}% success", 100.0 * r),
        None => format!("median {}", opt_num(s.median)),
    }
}

pub(super) fn planner_title(planner: Planner) -> &'static str {
    match planner {
        Planner::Paper => "paper's planner",
        Planner::Stable => "stable planner",
    }
}

/// A value with its spread: (centre, low, high).
type Spread = (f64, f64, f64);

/// Writes every figure the data allow; returns them and the problems met.
pub fn write_figures(
    out: &Path,
    summary: &Summary,
    options: &ReportOptions,
) -> (Vec<Figure>, Vec<String>) {
    let reference = wind_reference();
    let (current_practice_mw, optimum_mw) = (reference.current_practice_mw, reference.optimum_mw);
    let mut figures_out = Vec::new();
    let mut warnings = Vec::new();
    let mut figure_errors = Vec::new();
    let dir = out.join("figures");
    if let Err(e) = std::fs::create_dir_all(&dir) {
        warnings.push(format!("creating {}: {e}", dir.display()));
        return (figures_out, warnings);
    }
    let mut emit = |result: anyhow::Result<()>,
                    file: String,
                    caption: String,
                    exp: &str,
                    both_planners: bool| match result {
        Ok(()) => figures_out.push(Figure {
            file,
            caption,
            experiment: exp.to_string(),
            both_planners,
        }),
        Err(e) => figure_errors.push(e.to_string()),
    };
    // The planners with runs of experiment `base`, and their experiments.
    let under_planners = |base: ExperimentName| -> Vec<(Planner, &ExperimentSummary)> {
        Planner::ALL
            .iter()
            .copied()
            .filter_map(|p| summary.experiment(&base.under(p)).map(|e| (p, e)))
            .collect()
    };

    // (a) Box plots of the flat benchmarks, one panel per planner.
    for (experiment, benchmark) in [
        (ExperimentName::MountainCar, BenchmarkName::MountainCar),
        (ExperimentName::CartPole, BenchmarkName::CartPole),
        (
            ExperimentName::CartPoleNoTermination,
            BenchmarkName::CartPole,
        ),
        (ExperimentName::WindFarm, BenchmarkName::WindFarm),
    ] {
        let name = experiment.name();
        let wind = benchmark == BenchmarkName::WindFarm;
        let panels: Vec<BoxPanel> = under_planners(experiment)
            .into_iter()
            .filter_map(|(planner, e)| {
                let case = e.flat()?;
                let groups = case
                    .targets
                    .iter()
                    .map(|(t, s)| BoxGroup {
                        label: t.name().to_string(),
                        series: vec![box_series(
                            *t,
                            s,
                            vec![success_note(s), format!("n = {}", s.runs)],
                        )],
                    })
                    .collect();
                Some(BoxPanel {
                    title: planner_title(planner).into(),
                    x_label: "target type".into(),
                    y_label: benchmark.metric_label().to_string(),
                    groups,
                    ref_lines: if wind {
                        vec![
                            RefLine {
                                value: current_practice_mw,
                                label: format!("current practice {current_practice_mw} MW"),
                            },
                            RefLine {
                                value: optimum_mw,
                                label: format!("optimum {optimum_mw} MW"),
                            },
                        ]
                    } else {
                        Vec::new()
                    },
                    target_legend: false,
                    legend: Corner::LowerRight,
                })
            })
            .collect();
        if panels.is_empty() {
            continue;
        }
        let file = format!("figures/{name}_boxplot.svg");
        let title = format!("{name}: metric per target type");
        let width = 800 * panels.len() as u32;
        emit(
            plot::box_plots(&out.join(&file), &title, &panels, (width, 560)),
            file,
            format!(
                "{name}: box plots of the metric per target type under each planner, success \
                 rate above each box, every run a dot"
            ),
            name,
            true,
        );
    }

    // (b) Mean corr(G) of the fleet target, per planner.
    for (base, benchmark) in [
        (ExperimentName::MountainCar, BenchmarkName::MountainCar),
        (ExperimentName::CartPole, BenchmarkName::CartPole),
        (ExperimentName::WindFarm, BenchmarkName::WindFarm),
    ] {
        for (planner, e) in under_planners(base) {
            let name = base.under(planner);
            let Some(c) = e
                .flat()
                .and_then(|c| c.target(TargetType::Learned(ModelKind::Fleet)))
                .and_then(|s| s.mean_correlation.clone())
            else {
                continue;
            };
            let dims = output_dim_names(benchmark);
            let maps: Vec<Heatmap> = c
                .iter()
                .enumerate()
                .map(|(d, m)| Heatmap {
                    title: dim_name(&dims, d),
                    labels: member_labels(m.len()),
                    values: m.clone(),
                })
                .collect();
            let runs = e
                .flat()
                .and_then(|c| c.target(TargetType::Learned(ModelKind::Fleet)))
                .map_or(0, |s| s.runs);
            let file = format!("figures/{name}_correlation.svg");
            let width = 60 + 400 * maps.len() as u32 + 110;
            emit(
                plot::correlation_heatmaps(
                    &out.join(&file),
                    &format!("{name}: mean corr(G) of the fleet target over {runs} runs"),
                    &maps,
                    (width, 470),
                ),
                file,
                format!(
                    "{name}: mean learned correlation matrices of the fleet target, one per \
                     output dimension"
                ),
                &name,
                false,
            );
        }
    }

    // (c) Value functions of the best mountain-car runs, per planner.
    if options.value_contours {
        for (planner, e) in under_planners(ExperimentName::MountainCar) {
            let Some(case) = e.flat() else { continue };
            let name = ExperimentName::MountainCar.under(planner);
            let (panels, mut notes) = value_panels(&name, case, options.value_grid.max(2));
            warnings.append(&mut notes);
            if panels.is_empty() {
                continue;
            }
            let file = format!("figures/{name}_value.svg");
            let width = 520 * panels.len() as u32;
            emit(
                plot::value_contours(
                    &out.join(&file),
                    &format!(
                        "{name}: value function of the best run per target type ({})",
                        planner_title(planner)
                    ),
                    &panels,
                    (width.max(600), 500),
                ),
                file,
                format!(
                    "{name}: value-function mean of the best run of each target type, one \
                     colour scale (support points black, rollout red, goal ×)"
                ),
                &name,
                false,
            );
        }
    }

    // (d) Sensitivity, per planner.
    for (planner, e) in under_planners(ExperimentName::Sensitivity) {
        let name = ExperimentName::Sensitivity.under(planner);
        let targets: Vec<TargetType> = TARGET_ORDER
            .iter()
            .copied()
            .filter(|t| e.cases.iter().any(|c| c.target(*t).is_some()))
            .collect();
        let groups: Vec<BoxGroup> = e
            .cases
            .iter()
            .map(|c| BoxGroup {
                label: c.key.clone().unwrap_or_default(),
                series: targets
                    .iter()
                    .map(|t| match c.target(*t) {
                        Some(s) => box_series(*t, s, Vec::new()),
                        None => BoxSeries {
                            target: *t,
                            values: Vec::new(),
                            notes: Vec::new(),
                        },
                    })
                    .collect(),
            })
            .collect();
        let rates: Vec<RateSeries> = targets
            .iter()
            .map(|t| RateSeries {
                target: *t,
                rates: e
                    .cases
                    .iter()
                    .map(|c| c.target(*t).and_then(|s| s.success_rate))
                    .collect(),
            })
            .collect();
        let panel = BoxPanel {
            title: "metric".into(),
            x_label: "source A power".into(),
            y_label: experiment_metric_label(ExperimentName::Sensitivity.name()),
            groups,
            ref_lines: Vec::new(),
            target_legend: true,
            legend: Corner::UpperRight,
        };
        let file = format!("figures/{name}_boxplot.svg");
        let width = (300 + 90 * e.cases.len() as u32).max(700);
        emit(
            plot::sensitivity_plot(
                &out.join(&file),
                &format!(
                    "{name}: mountain car, target power 1.5e-3, source B 1e-4 ({})",
                    planner_title(planner)
                ),
                &panel,
                &rates,
                (width, 820),
            ),
            file,
            format!("{name}: metric per source-A power level and target type, success rate below"),
            &name,
            false,
        );
    }

    // (e) ICM against fleet, per planner.
    for (planner, e) in under_planners(ExperimentName::Icm) {
        let name = ExperimentName::Icm.under(planner);
        let panels: Vec<BoxPanel> = e
            .cases
            .iter()
            .map(|c| BoxPanel {
                title: c.key.clone().unwrap_or(c.benchmark.to_string()),
                x_label: "target type".into(),
                y_label: c.benchmark.metric_label().to_string(),
                groups: c
                    .targets
                    .iter()
                    .map(|(t, s)| BoxGroup {
                        label: t.name().to_string(),
                        series: vec![box_series(
                            *t,
                            s,
                            vec![
                                success_note(s),
                                format!("fit {:.2} s", s.mean_fit_seconds),
                                format!("n = {}", s.runs),
                            ],
                        )],
                    })
                    .collect(),
                ref_lines: Vec::new(),
                target_legend: false,
                legend: Corner::UpperRight,
            })
            .collect();
        let file = format!("figures/{name}_boxplot.svg");
        let width = (560 * panels.len() as u32).max(600);
        emit(
            plot::box_plots(
                &out.join(&file),
                &format!(
                    "{name}: sparse fleet kernel against full-rank ICM ({})",
                    planner_title(planner)
                ),
                &panels,
                (width, 560),
            ),
            file,
            format!(
                "{name}: metric of fleet against icm per benchmark, success rate and mean fit \
                 seconds above each box"
            ),
            &name,
            false,
        );
    }

    // (f) Sample efficiency: success and median metric against the target's sample count.
    let efficiency = under_planners(ExperimentName::SampleEfficiency);
    for bench in [BenchmarkName::MountainCar, BenchmarkName::CartPole] {
        let mut success_lines = Vec::new();
        let mut median_lines = Vec::new();
        for (planner, e) in &efficiency {
            let cases: Vec<&CaseSummary> =
                e.cases.iter().filter(|c| c.benchmark == bench).collect();
            for t in TARGET_ORDER {
                if !cases.iter().any(|c| c.target(t).is_some()) {
                    continue;
                }
                let points = |f: &dyn Fn(&TargetStats) -> Option<f64>| -> Vec<(f64, Option<f64>)> {
                    cases
                        .iter()
                        .filter_map(|c| Some((c.level?, c.target(t).and_then(f))))
                        .collect()
                };
                let label = format!("{t}, {}", planner.name());
                let dashed = *planner == Planner::Paper;
                success_lines.push(plot::Line {
                    target: t,
                    label: label.clone(),
                    dashed,
                    points: points(&|s| s.success_rate.map(|r| 100.0 * r)),
                    spread: Vec::new(),
                });
                median_lines.push(plot::Line {
                    target: t,
                    label,
                    dashed,
                    points: points(&|s| s.median),
                    spread: Vec::new(),
                });
            }
        }
        if success_lines.is_empty() {
            continue;
        }
        let panels = [
            plot::LinePanel {
                title: "success".into(),
                x_label: "target samples".into(),
                y_label: "success (%)".into(),
                log_x: true,
                y_range: Some((-3.0, 103.0)),
                lines: success_lines,
                legend: Corner::LowerRight,
            },
            plot::LinePanel {
                title: "median metric".into(),
                x_label: "target samples".into(),
                y_label: bench.metric_label().to_string(),
                log_x: true,
                y_range: None,
                lines: median_lines,
                legend: Corner::UpperRight,
            },
        ];
        let file = format!("figures/sample-efficiency_{bench}.svg");
        emit(
            plot::line_charts(
                &out.join(&file),
                &format!(
                    "{bench}: success and median metric against the target's samples (solid: \
                     stable planner, dashed: paper's planner)"
                ),
                &panels,
                (1500, 560),
            ),
            file,
            format!(
                "{bench}: success rate and median metric against the target's sample count, per \
                 target type and planner"
            ),
            ExperimentName::SampleEfficiency.name(),
            true,
        );
    }
    // (g) Yaw rows: the fraction of the optimal gain and the run time against the row's length.
    for (planner, e) in under_planners(ExperimentName::WindFarmRows) {
        let name = ExperimentName::WindFarmRows.under(planner);
        let rows: Vec<(f64, &CaseSummary)> = e
            .cases
            .iter()
            .filter_map(|c| match c.benchmark {
                BenchmarkName::YawRow(n) => Some((n.turbines() as f64, c)),
                _ => None,
            })
            .collect();
        if rows.is_empty() {
            continue;
        }
        let lines = |f: &dyn Fn(&TargetStats) -> Option<Spread>| -> Vec<plot::Line> {
            TARGET_ORDER
                .into_iter()
                .filter(|t| rows.iter().any(|(_, c)| c.target(*t).is_some()))
                .map(|t| {
                    let at: Vec<(f64, Option<Spread>)> = rows
                        .iter()
                        .map(|(n, c)| (*n, c.target(t).and_then(f)))
                        .collect();
                    plot::Line {
                        target: t,
                        label: t.name().to_string(),
                        dashed: t == TargetType::Oracle,
                        points: at.iter().map(|(n, v)| (*n, v.map(|v| v.0))).collect(),
                        spread: at
                            .iter()
                            .filter_map(|(n, v)| v.map(|v| (*n, v.1, v.2)))
                            .collect(),
                    }
                })
                .collect()
        };
        let gain = plot::LinePanel {
            title: "median, quartiles as bars".into(),
            x_label: "turbines in the row (N − 1 yaws controlled)".into(),
            y_label: "fraction of the optimal gain (P − P₀)/(P* − P₀)".into(),
            log_x: false,
            y_range: None,
            lines: lines(&|s| Some((s.median?, s.q1?, s.q3?))),
            legend: Corner::LowerRight,
        };
        let file = format!("figures/{name}_gain.svg");
        emit(
            plot::line_charts(
                &out.join(&file),
                &format!(
                    "{name}: fraction of the target row's optimal gain reached ({})",
                    planner_title(planner)
                ),
                &[gain],
                (900, 560),
            ),
            file,
            format!(
                "{name}: median fraction of the optimal gain per target type against the number \
                 of turbines, quartiles as bars (oracle dashed)"
            ),
            &name,
            false,
        );
        let second_lines = lines(&|s| {
            let q = fwpi::study::stats::quartiles(&s.seconds)?;
            Some((s.mean_seconds, q.q1, q.q3))
        });
        // Room above the longest runs for the legend.
        let top = second_lines
            .iter()
            .flat_map(|l| {
                l.points
                    .iter()
                    .filter_map(|p| p.1)
                    .chain(l.spread.iter().map(|s| s.2))
            })
            .fold(0.0, f64::max);
        let seconds = plot::LinePanel {
            title: "mean seconds per run, quartiles as bars".into(),
            x_label: "turbines in the row (N − 1 yaws controlled)".into(),
            y_label: "seconds per run".into(),
            log_x: false,
            y_range: (top > 0.0).then(|| (-0.03 * top, 1.35 * top)),
            lines: second_lines,
            legend: Corner::UpperRight,
        };
        let file = format!("figures/{name}_seconds.svg");
        emit(
            plot::line_charts(
                &out.join(&file),
                &format!(
                    "{name}: run time against the row's length ({})",
                    planner_title(planner)
                ),
                &[seconds],
                (900, 560),
            ),
            file,
            format!(
                "{name}: mean wall seconds of a run per target type against the number of \
                 turbines, quartiles as bars"
            ),
            &name,
            false,
        );
    }
    warnings.append(&mut figure_errors);
    (figures_out, warnings)
}

/// Recomputes the best run of each target type of a mountain-car case of experiment `name` and
/// predicts its value mean on an n × n grid over the support box.
fn value_panels(name: &str, case: &CaseSummary, n: usize) -> (Vec<ValuePanel>, Vec<String>) {
    let Ok(exp) = Experiment::by_name(name) else {
        return (
            Vec::new(),
            vec![format!("{name} is not a known experiment")],
        );
    };
    let jobs: Vec<(TargetType, u64, f64)> = case
        .targets
        .iter()
        .filter_map(|(t, s)| Some((*t, s.best_seed?, s.best_metric?)))
        .collect();
    let results: Vec<anyhow::Result<(ValuePanel, Option<String>)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .map(|&(t, seed, metric)| {
                let exp = &exp;
                scope.spawn(move || value_panel(exp, t, seed, metric, n))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("value-function run panicked")))
            })
            .collect()
    });
    let mut panels = Vec::new();
    let mut notes = Vec::new();
    for ((t, seed, _), r) in jobs.iter().zip(results) {
        match r {
            Ok((p, note)) => {
                panels.push(p);
                notes.extend(note);
            }
            Err(e) => notes.push(format!("value function of {name} {t} seed {seed}: {e}")),
        }
    }
    (panels, notes)
}

fn value_panel(
    exp: &Experiment,
    target: TargetType,
    seed: u64,
    recorded_metric: f64,
    n: usize,
) -> anyhow::Result<(ValuePanel, Option<String>)> {
    let case = exp
        .cases
        .first()
        .ok_or_else(|| anyhow::anyhow!("the experiment has no case"))?;
    let run = fwpi::run(&exp.name, case, target, seed).map_err(anyhow::Error::from)?;
    let fleet = case.benchmark.fleet().map_err(anyhow::Error::from)?;
    let env = fleet.target();
    let bounds = case.benchmark.support.bounds_for(env);
    if bounds.len() < 2 {
        return Err(anyhow::anyhow!("fewer than two state dimensions"));
    }
    let grid = fwpi::value_grid(&bounds, n);
    let gp = run.agent.policy().value_gp().map_err(anyhow::Error::from)?;
    let prediction = gp.predict(grid.as_ref()).map_err(anyhow::Error::from)?;
    let support = gp.support();
    let episode = fwpi::rollout(
        &run.agent,
        env,
        run.record.start_state.clone(),
        case.benchmark.max_steps,
    )
    .map_err(anyhow::Error::from)?;
    let goal = match &case.benchmark.metric {
        Metric::SumSquaredDistance { dims, goal, .. } if dims[..] == [0, 1] => {
            Some((goal[0], goal[1]))
        }
        _ => None,
    };
    let same = (run.record.metric - recorded_metric).abs() <= 1e-9 * recorded_metric.abs().max(1.0);
    let note = (!same).then(|| {
        format!(
            "the recomputed {} {target} seed {seed} has metric {} against {} recorded: \
             fwpi changed since the run was recorded, or the study used another configuration \
             (the value-function figure shows the recomputed run)",
            exp.name,
            num(run.record.metric),
            num(recorded_metric)
        )
    });
    Ok((
        ValuePanel {
            title: format!(
                "{target}, seed {seed}: metric {}, mean var {}",
                num(run.record.metric),
                plot::short_number(run.record.value_mean_variance)
            ),
            x_label: "position".into(),
            y_label: "velocity / 0.07".into(),
            x: (0..n).map(|k| grid[(k, 0)]).collect(),
            y: (0..n).map(|k| grid[(k * n, 1)]).collect(),
            values: prediction.mean,
            support: (0..support.nrows())
                .map(|i| (support[(i, 0)], support[(i, 1)]))
                .collect(),
            trajectory: episode.states.iter().map(|s| (s[0], s[1])).collect(),
            goal,
        },
        note,
    ))
}
