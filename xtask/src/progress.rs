//! Progress of `cargo xtask reproduce`: a bar on a terminal, plain lines elsewhere.
//!
//! A batch job (Slurm, nohup, CI) has no terminal; indicatif then draws nothing at all, and a
//! study of an hour would be silent until its end. So when standard error is not a terminal,
//! a ticker thread prints one self-contained line at a steady interval instead: runs done and
//! left, failures, elapsed time and an estimate of the time left. Lines rather than a redrawn bar
//! because log files keep every byte written.

use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Nothing (`--quiet`).
    Hidden,
    /// indicatif's bar (standard error is a terminal).
    Bar,
    /// A plain line every interval (standard error is a file or a pipe).
    Lines,
}

/// The mode for `--quiet` and whether standard error is a terminal.
pub fn mode(quiet: bool, stderr_is_terminal: bool) -> Mode {
    match (quiet, stderr_is_terminal) {
        (true, _) => Mode::Hidden,
        (false, true) => Mode::Bar,
        (false, false) => Mode::Lines,
    }
}

/// "1 h 02 min", "3 min 05 s", "42 s": short enough for a log line, exact to the second.
pub fn duration(d: Duration) -> String {
    let s = d.as_secs();
    let (h, m, s) = (s / 3600, (s / 60) % 60, s % 60);
    if h > 0 {
        format!("{h} h {m:02} min")
    } else if m > 0 {
        format!("{m} min {s:02} s")
    } else {
        format!("{s} s")
    }
}

/// One progress line: `done` of `total` runs finished (`failed` of them in an error) after
/// `elapsed`. The estimate assumes the runs left take as long on average as the runs done; it
/// is rough (runs take from a twentieth of a second to ten seconds) and absent before the first
/// run has finished.
pub fn line(done: usize, total: usize, failed: usize, elapsed: Duration) -> String {
    let left = total.saturating_sub(done);
    let percent = if total == 0 {
        100.0
    } else {
        100.0 * done as f64 / total as f64
    };
    let eta = if left == 0 {
        String::new()
    } else if done == 0 {
        ", time left unknown".to_string()
    } else {
        let d = elapsed.mul_f64(left as f64 / done as f64);
        format!(", about {} left", duration(d))
    };
    format!(
        "progress: {done}/{total} runs done ({percent:.0}%), {left} left, {failed} failed, \
         {} elapsed{eta}",
        duration(elapsed)
    )
}

/// The progress display of one invocation; `inc` and `println` may be called from any thread.
pub struct Progress {
    mode: Mode,
    bar: ProgressBar,
    total: usize,
    done: AtomicUsize,
    failed: AtomicUsize,
    started: Instant,
}

impl Progress {
    /// A display for `total` runs in `mode`.
    pub fn new(mode: Mode, total: usize) -> Self {
        let bar = match mode {
            Mode::Bar => {
                let bar = ProgressBar::new(total as u64);
                bar.set_style(
                    ProgressStyle::with_template(
                        "{elapsed_precise} [{bar:40}] {pos}/{len} runs, {eta} left  {msg}",
                    )
                    .expect("valid template")
                    .progress_chars("=> "),
                );
                bar
            }
            Mode::Hidden | Mode::Lines => ProgressBar::hidden(),
        };
        Progress {
            mode,
            bar,
            total,
            done: AtomicUsize::new(0),
            failed: AtomicUsize::new(0),
            started: Instant::now(),
        }
    }

    /// A message above the bar, or a line of its own; nothing when hidden.
    pub fn println(&self, msg: impl AsRef<str>) {
        match self.mode {
            Mode::Hidden => {}
            Mode::Bar => self.bar.println(msg.as_ref()),
            Mode::Lines => crate::note!("{}", msg.as_ref()),
        }
    }

    /// A run finished (`ok`: with a record), `what` names it for the bar.
    pub fn inc(&self, ok: bool, what: impl FnOnce() -> String) {
        self.done.fetch_add(1, Ordering::Relaxed);
        if !ok {
            self.failed.fetch_add(1, Ordering::Relaxed);
        }
        if self.mode == Mode::Bar {
            self.bar.set_message(what());
            self.bar.inc(1);
        }
    }

    /// The current line (see [`line()`]).
    pub fn line(&self) -> String {
        line(
            self.done.load(Ordering::Relaxed),
            self.total,
            self.failed.load(Ordering::Relaxed),
            self.started.elapsed(),
        )
    }

    /// Runs `work`; in [`Mode::Lines`] a ticker prints [`Progress::line`] every `interval`
    /// meanwhile, and once more at the end (so even a short invocation leaves its count behind).
    pub fn run<T: Send>(&self, interval: Duration, work: impl FnOnce() -> T + Send) -> T {
        if self.mode != Mode::Lines {
            let out = work();
            self.bar.finish_and_clear();
            return out;
        }
        let (stop, stopped) = mpsc::channel::<()>();
        let out = std::thread::scope(|scope| {
            scope.spawn(move || {
                // A timeout is a tick; the sender dropping (work done) ends the ticker.
                while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(interval) {
                    let mut err = std::io::stderr().lock();
                    let _ = writeln!(err, "{}", self.line());
                }
            });
            let out = work();
            drop(stop);
            out
        });
        crate::note!("{}", self.line());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_lines_without_a_terminal() {
        assert_eq!(mode(false, false), Mode::Lines);
        assert_eq!(mode(false, true), Mode::Bar);
        assert_eq!(mode(true, false), Mode::Hidden);
        assert_eq!(mode(true, true), Mode::Hidden);
    }

    #[test]
    fn durations() {
        assert_eq!(duration(Duration::from_millis(42_900)), "42 s");
        assert_eq!(duration(Duration::from_secs(185)), "3 min 05 s");
        assert_eq!(duration(Duration::from_secs(3720)), "1 h 02 min");
    }

    #[test]
    fn progress_lines() {
        assert_eq!(
            line(0, 40, 0, Duration::from_secs(3)),
            "progress: 0/40 runs done (0%), 40 left, 0 failed, 3 s elapsed, time left unknown"
        );
        // 10 runs in 60 s: 30 more take about 180 s.
        assert_eq!(
            line(10, 40, 1, Duration::from_secs(60)),
            "progress: 10/40 runs done (25%), 30 left, 1 failed, 1 min 00 s elapsed, \
             about 3 min 00 s left"
        );
        assert_eq!(
            line(40, 40, 0, Duration::from_secs(7300)),
            "progress: 40/40 runs done (100%), 0 left, 0 failed, 2 h 01 min elapsed"
        );
        assert_eq!(
            line(0, 0, 0, Duration::ZERO),
            "progress: 0/0 runs done (100%), 0 left, 0 failed, 0 s elapsed"
        );
    }
}
