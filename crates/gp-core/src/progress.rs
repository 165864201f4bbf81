//! Progress of evidence maximisation: a hook that sees every evaluation of the objective.
//!
//! A fit of a few thousand rows takes minutes, and the optimiser is the only part that knows
//! how far it has come. [`FitProgress`] travels inside [`crate::OptimiserConfig`], so it
//! reaches every fit built from one configuration (the GPs of each output dimension, the fleet
//! fits, the sparse fits) without another argument; it is skipped by serde and ignored by
//! equality, so a configuration's files and hashes are the same with or without it. The hook
//! runs on the thread of the fit and must be cheap: a display throttles what it prints.

use std::sync::Arc;

/// One evaluation of the objective, as the optimiser reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitStep {
    /// Index of the start (0 is the first; restarts follow).
    pub start: usize,
    /// Starts of the run.
    pub starts: usize,
    /// Evaluations of this start so far (this one included).
    pub evaluation: usize,
    /// The objective at this evaluation (a log likelihood or a bound).
    pub value: f64,
    /// The best objective of this start so far.
    pub best: f64,
    /// Which of several fits made from one configuration this is, where the caller says
    /// ([`FitProgress::for_output`]: fwpi's output dimension); None otherwise.
    pub output: Option<usize>,
}

type Hook = Arc<dyn Fn(&FitStep) + Send + Sync>;

/// A hook called after every successful evaluation of a fit's objective (none by default).
#[derive(Clone, Default)]
pub struct FitProgress(Option<Hook>);

impl FitProgress {
    /// A hook that sees every evaluation.
    pub fn new(hook: impl Fn(&FitStep) + Send + Sync + 'static) -> Self {
        Self(Some(Arc::new(hook)))
    }

    /// No hook.
    pub fn none() -> Self {
        Self(None)
    }

    /// Whether a hook is set.
    pub fn is_set(&self) -> bool {
        self.0.is_some()
    }

    /// The same hook, seeing every step with `output` set to `k` (the fits of one output of
    /// several); no hook stays no hook.
    pub fn for_output(&self, k: usize) -> Self {
        match &self.0 {
            None => Self(None),
            Some(hook) => {
                let hook = hook.clone();
                Self::new(move |step| {
                    hook(&FitStep {
                        output: Some(k),
                        ..*step
                    })
                })
            }
        }
    }

    pub(crate) fn report(&self, step: &FitStep) {
        if let Some(hook) = &self.0 {
            hook(step);
        }
    }
}

impl std::fmt::Debug for FitProgress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.is_set() {
            "FitProgress(hook)"
        } else {
            "FitProgress(none)"
        })
    }
}

/// Every hook is equal: a display does not make two configurations different.
impl PartialEq for FitProgress {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}
