//! Where the support states of policy iteration lie: a design in a box.
//!
//! A leaf of the crate's module graph: the planners, the problem specs and the benchmarks all
//! name a [`SupportSpec`], and it names none of them.

use envs::{Bounds, Env};
use gprl::SupportDesign;
use serde::{Deserialize, Serialize};

/// Where a benchmark's support states lie: a design in a box (None: the environment's support
/// bounds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportSpec {
    /// How the states are placed.
    pub design: SupportDesign,
    /// The box (None: [`Env::support_bounds`]).
    #[serde(default)]
    pub bounds: Option<Bounds>,
}

impl SupportSpec {
    /// The paper's design: a centred Latin hypercube of `points` states in the env's box.
    pub fn latin_hypercube(points: usize) -> Self {
        Self {
            design: SupportDesign::LatinHypercube { points },
            bounds: None,
        }
    }

    /// The box for `env`.
    pub fn bounds_for(&self, env: &dyn Env) -> Bounds {
        self.bounds.clone().unwrap_or_else(|| env.support_bounds())
    }
}
