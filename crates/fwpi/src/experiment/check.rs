//! Every setting of an experiment checked once, before any run.

use gprl::Problem;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::agent::reward_of;
use crate::error::{FwpiError, Result};
use crate::model::{StateLayout, TrueDynamics};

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
    /// and run, no target type twice; per case, the sample counts against the fleet, the support
    /// design, the metric against the state, an episode cap ≥ 1, a look-ahead of 1 to 3, the
    /// transition fits, and policy iteration with its value GP against the target's actions,
    /// reward and a support set drawn as a run would draw it.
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
        let env = fleet.target();
        b.metric.check(env.state_dim())?;
        if b.max_steps == 0 {
            return Err(FwpiError::Invalid("the episode cap must be ≥ 1".into()));
        }
        if !(1..=3).contains(&b.learn.lookahead) {
            return Err(FwpiError::Invalid(format!(
                "look-ahead {} (1 to 3)",
                b.learn.lookahead
            )));
        }
        b.learn.model.check(&StateLayout::of(env))?;
        // The support set as a run draws it (its first draws), so that the value GP's settings
        // are checked against the states they will see.
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let support = b.support.build(env, &mut rng)?;
        let model = TrueDynamics(fleet.members[0].clone());
        let actions = env.actions();
        let reward = reward_of(env)?;
        let problem = Problem {
            model: &model,
            support: &support,
            actions: &actions,
            reward: &reward,
            absorbing: None,
        };
        b.learn.policy_iteration.check(&problem)?;
        Ok(())
    }
}
