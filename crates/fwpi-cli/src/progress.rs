//! Progress of long fits: a spinner on a terminal, plain lines elsewhere.
//!
//! The optimiser reports every evaluation of the objective through the spec's
//! `learn.model.optimiser.progress` hook ([`fwpi::gp_core::FitProgress`]). On a terminal the
//! hook updates an indicatif spinner; in a log file (a batch job, `2> log`) it prints one
//! self-contained line per interval instead, the first once a fit has run that long, so that
//! short fits print nothing. `FWPI_PROGRESS_SECONDS` sets the interval (10 s by default; 0 prints
//! every evaluation, which the tests use).

use std::io::IsTerminal;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use fwpi::gp_core::{FitProgress, FitStep};
use indicatif::{ProgressBar, ProgressStyle};

const DEFAULT_INTERVAL: Duration = Duration::from_secs(10);

/// What the display knows between evaluations.
struct State {
    label: String,
    began: Instant,
    last_line: Option<Instant>,
    /// The outputs' names, where one call fits several ([`FitDisplay::outputs`]).
    outputs: Vec<String>,
    /// The output of the last step seen.
    current: Option<usize>,
}

struct Inner {
    bar: Option<ProgressBar>,
    interval: Duration,
    state: Mutex<State>,
}

/// The progress display of one command's fits; cheap to clone, shared with the hook.
#[derive(Clone)]
pub struct FitDisplay(Arc<Inner>);

impl FitDisplay {
    /// A spinner when standard error is a terminal, lines otherwise.
    pub fn new() -> Self {
        let interval = std::env::var("FWPI_PROGRESS_SECONDS")
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map_or(DEFAULT_INTERVAL, Duration::from_secs_f64);
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new_spinner();
            bar.set_style(
                ProgressStyle::with_template("{spinner} {msg} [{elapsed}]")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar.enable_steady_tick(Duration::from_millis(200));
            bar
        });
        Self(Arc::new(Inner {
            bar,
            interval,
            state: Mutex::new(State {
                label: "fitting".into(),
                began: Instant::now(),
                last_line: None,
                outputs: Vec::new(),
                current: None,
            }),
        }))
    }

    /// The hook for the spec's optimiser settings.
    pub fn hook(&self) -> FitProgress {
        let display = self.clone();
        FitProgress::new(move |step| display.step(step))
    }

    /// Names what is fitted next ("fitting Δvelocity (2 of 2)") and restarts its clock.
    pub fn begin(&self, label: impl Into<String>) {
        let mut state = self.0.state.lock().unwrap_or_else(PoisonError::into_inner);
        state.label = label.into();
        state.began = Instant::now();
        state.last_line = None;
        if let Some(bar) = &self.0.bar {
            bar.set_message(state.label.clone());
            bar.reset_elapsed();
        }
    }

    /// Names the outputs of fits that run inside one call (`fwpi learn`): a step of output k
    /// then starts the label "fitting NAME (k + 1 of n)" and its clock, as [`FitDisplay::begin`]
    /// would.
    pub fn outputs(&self, names: Vec<String>) {
        let mut state = self.0.state.lock().unwrap_or_else(PoisonError::into_inner);
        state.outputs = names;
        state.current = None;
    }

    /// A line on standard error above the spinner (or alone without one).
    pub fn println(&self, line: impl AsRef<str>) {
        match &self.0.bar {
            Some(bar) => bar.println(line.as_ref()),
            None => note!("{}", line.as_ref()),
        }
    }

    /// Removes the spinner (lines stay as printed).
    pub fn finish(&self) {
        if let Some(bar) = &self.0.bar {
            bar.finish_and_clear();
        }
    }

    fn step(&self, step: &FitStep) {
        let mut state = self.0.state.lock().unwrap_or_else(PoisonError::into_inner);
        if step.output != state.current {
            state.current = step.output;
            if let Some(k) = step.output
                && let Some(name) = state.outputs.get(k)
            {
                state.label = format!("fitting {name} ({} of {})", k + 1, state.outputs.len());
                state.began = Instant::now();
                state.last_line = None;
                if let Some(bar) = &self.0.bar {
                    bar.reset_elapsed();
                }
            }
        }
        let message = line(&state.label, step);
        if let Some(bar) = &self.0.bar {
            bar.set_message(message);
            return;
        }
        let now = Instant::now();
        let since = state.last_line.unwrap_or(state.began);
        if now.duration_since(since) >= self.0.interval {
            state.last_line = Some(now);
            let elapsed = now.duration_since(state.began).as_secs_f64();
            note!("{message}, {elapsed:.0} s");
        }
    }
}

/// "fitting Δvelocity (2 of 2): evaluation 120 of start 1/1, log likelihood 12121.598 (best so far)".
fn line(label: &str, step: &FitStep) -> String {
    format!(
        "{label}: evaluation {} of start {}/{}, objective {:.3} (best so far)",
        step.evaluation,
        step.start + 1,
        step.starts,
        step.best
    )
}
