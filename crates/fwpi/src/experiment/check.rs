//! Every setting of an experiment checked once, before any run.

use crate::error::{FwpiError, Result};
use crate::problem::ProblemSpec;

use super::{Case, Experiment};

/// An [`Experiment`] whose every setting was checked ([`Experiment::check`]) before any run.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidExperiment(Experiment);

impl ValidExperiment {
    /// The experiment.
    pub fn experiment(&self) -> &Experiment {
        &self.0
    }

    /// The experiment, to change it (and check it again).
    pub fn into_inner(self) -> Experiment {
        self.0
    }
}

impl std::ops::Deref for ValidExperiment {
    type Target = Experiment;

    fn deref(&self) -> &Experiment {
        &self.0
    }
}

impl Experiment {
    /// Checks every setting once, before any run, so that a study with a bad configuration stops
    /// before it starts instead of failing run by run: a name that is a plain directory name
    /// (letters, digits, `-`, `_`, `.`, not starting with `.`), at least one case, target type
    /// and run, no target type twice; per case, the sample counts against the fleet, the metric
    /// against the state, an episode cap ≥ 1, and the whole problem as its runs see it
    /// ([`crate::ProblemSpec::check`]: the support design, the look-ahead, the transition fits,
    /// policy iteration with its value GP against the target's actions, reward and a support set
    /// drawn as a run would draw it).
    pub fn check(&self) -> Result<ValidExperiment> {
        let invalid =
            |what: String| FwpiError::Invalid(format!("experiment {:?}: {what}", self.name));
        let plain = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
        if self.name.is_empty() || self.name.starts_with('.') || !self.name.chars().all(plain) {
            return Err(invalid(
                "the name must be a plain directory name (letters, digits, '-', '_', '.', not starting with '.')".into(),
            ));
        }
        if self.cases.is_empty() || self.targets.is_empty() || self.runs == 0 {
            return Err(invalid(
                "it needs at least one case, one target type and one run".into(),
            ));
        }
        for (k, t) in self.targets.iter().enumerate() {
            if self.targets[..k].contains(t) {
                return Err(invalid(format!("target type {t} listed twice")));
            }
        }
        for (k, case) in self.cases.iter().enumerate() {
            case.check()
                .map_err(|e| invalid(format!("case {k} ({}): {e}", case.benchmark.name)))?;
        }
        Ok(ValidExperiment(self.clone()))
    }
}

impl Case {
    fn check(&self) -> Result<()> {
        let b = &self.benchmark;
        let fleet = b.fleet()?;
        b.metric.check(fleet.target().state_dim())?;
        if b.max_steps == 0 {
            return Err(FwpiError::Invalid("the episode cap must be ≥ 1".into()));
        }
        if b.action_search.is_some() && !fleet.target().continuous_actions() {
            return Err(FwpiError::Invalid(format!(
                "`action_search`: the {} environment takes its grid's actions only",
                b.name
            )));
        }
        // Everything learning uses: the problem as its runs see it.
        ProblemSpec::of(b)?.check()?;
        Ok(())
    }
}
