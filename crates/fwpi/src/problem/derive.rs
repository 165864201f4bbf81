//! The stable planner's settings derived from the problem and its data, for a system nobody
//! tuned a planner for.
//!
//! The built-in benchmarks' stable-planner constants were chosen by sweeps on each benchmark
//! (docs/results.md). A user's own system gets none of that, so [`DerivationRule`] turns what
//! the problem says about itself into the same settings:
//!
//! - **the support box**: the state box, widened on every dimension a failure region bounds
//!   (an absorbing region *outside* some bounds) out to those bounds, so that the planner sees
//!   the states up to failure (cart-pole's data are drawn near upright; it fails at |x| = 2.4);
//! - **the design**: the value dimensions are the model's state inputs (a dimension computed
//!   from the others, such as a row's power, is not one: it gets one support point and a flat
//!   length scale). With d of them and a budget of B support states, a grid of
//!   max(⌊B^(1/d)⌋, [`MIN_GRID_POINTS`]) cell centres per dimension while it has at most
//!   [`MAX_DERIVED_GRID_SUPPORT`] states, else a maximin Latin hypercube of B states: its
//!   spacing along a dimension is the range over B^(1/d);
//! - **held length scales**: `lengthscale_spacings` spacings per value dimension (the spacing
//!   of the design along it; one, as the wind farm's tuned value GP has), held as the stable
//!   planner holds them (docs/results.md, "The stable planner");
//! - **the action hold**: the *reach* of a dimension is the median distance one step moves it
//!   over the fleet's transitions (the short way round on a periodic one). An action is held
//!   for h steps, the smallest h with h · max_d(reach_d / spacing_d) ≥ `hold_spacings`: a
//!   decision then moves the state by about that many spacings along its fastest dimension, so
//!   the look-ahead compares next states the value GP tells apart;
//! - **the value GP**: signal variance 1 and noise `value_noise` (0.1; only their ratio moves
//!   the value GP's mean), convergence when the greedy policy is unchanged, at most 20
//!   iterations;
//! - **goals**: goal states absorbing at the reward's peak value, as the stable planner does on
//!   mountain car.
//!
//! [`ValidProblem::with_derived_settings`] applies the rule to a checked problem and its
//! fleet's transitions and returns the problem with the settings written into its spec, beside
//! a [`DerivedSettings`] that says what was measured and chosen.

use envs::Transition;
use gprl::SupportDesign;
use serde::{Deserialize, Serialize};

use crate::agent::GoalInPlanning;
use crate::error::{FwpiError, Result};
use crate::planner::{Planner, stable_policy_iteration};
use crate::support::SupportSpec;

use super::check::ValidProblem;
use super::spec::{DerivationRule, ProblemSpec, Region, TerminationSpec};

/// The fewest grid points per value dimension of a derived grid (more than the budget gives
/// where the dimension is high: cart-pole's four dimensions get 5⁴ = 625 states from a budget of
/// 400, which on seeds 100–149 kept the pole up with a median sum of squared distances of 0.16
/// against 21.0 on 4⁴).
pub const MIN_GRID_POINTS: usize = 5;

/// The most states of a derived grid; a design that would need more is a maximin Latin
/// hypercube of the budget (five dimensions and more at the minimum of 5 per dimension).
pub const MAX_DERIVED_GRID_SUPPORT: usize = 1024;

/// The length scale of a dimension that is not a value dimension: far beyond any box, so that
/// the value does not depend on it.
const FLAT_LENGTHSCALE: f64 = 1000.0;

/// The longest hold the rule chooses.
pub const MAX_DERIVED_HOLD: usize = 8;

/// Maximin candidates of a derived hypercube.
const MAXIMIN_CANDIDATES: usize = 20;

/// What [`ValidProblem::with_derived_settings`] measured and chose, per state dimension where a
/// list (model units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DerivedSettings {
    /// The rule applied.
    pub rule: DerivationRule,
    /// Which state dimensions are value dimensions (the model's state inputs).
    pub value_dims: Vec<bool>,
    /// The support box (model units).
    pub support_box: Vec<(f64, f64)>,
    /// The design chosen.
    pub design: SupportDesign,
    /// The design's spacing per dimension (the range on a non-value dimension).
    pub spacing: Vec<f64>,
    /// The median distance one step moves each dimension over the fleet's transitions.
    pub reach: Vec<f64>,
    /// The value GP's held length scales.
    pub lengthscales: Vec<f64>,
    /// Steps each action is held.
    pub hold: usize,
}

impl DerivedSettings {
    /// One line per choice, for a terminal or a log.
    pub fn summary(&self) -> String {
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "derived planner settings (model units): support {} in {}; spacing ({}); reach per \
             step ({}); value-GP length scales ({}); actions held {} step{}",
            self.design.label(),
            self.support_box
                .iter()
                .map(|(l, h)| format!("[{l:.4}, {h:.4}]"))
                .collect::<Vec<_>>()
                .join(" × "),
            list(&self.spacing),
            list(&self.reach),
            list(&self.lengthscales),
            self.hold,
            if self.hold == 1 { "" } else { "s" },
        )
    }
}

/// The median of `v` (0 for none).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// What the rule gives before any data: the value dimensions, the support box and design, the
/// spacing and the length scales.
struct Design {
    value_dims: Vec<bool>,
    data_box: Vec<(f64, f64)>,
    support_box: Vec<(f64, f64)>,
    design: SupportDesign,
    spacing: Vec<f64>,
    lengthscales: Vec<f64>,
    value_noise: f64,
}

impl ProblemSpec {
    /// The part of `rule` that needs no data (module docs). Expects the spec's boxes and scales
    /// checked.
    fn derived_design(&self, rule: DerivationRule) -> Result<Design> {
        rule.check()?;
        let value_dims: Vec<bool> = self.state.iter().map(|d| d.model_input).collect();
        let value_count = value_dims.iter().filter(|v| **v).count();
        if value_count == 0 {
            return Err(FwpiError::Invalid(
                "planner settings cannot be derived: no state dimension is a model input".into(),
            ));
        }
        // The state box widened out to a failure region's bounds, in data units (written into
        // the spec as given, so that a periodic dimension's box stays its period exactly).
        let mut data_box: Vec<(f64, f64)> = self.state.iter().map(|d| (d.low, d.high)).collect();
        if let TerminationSpec::Absorbing {
            region: Region::Outside(bounds),
            ..
        } = &self.termination
        {
            for b in bounds {
                let Some(d) = self.state.iter().position(|s| s.name == b.dim) else {
                    continue;
                };
                if self.state[d].periodic {
                    continue;
                }
                let (lo, hi) = &mut data_box[d];
                if let Some(low) = b.low.filter(|v| v.is_finite()) {
                    *lo = lo.min(low);
                }
                if let Some(high) = b.high.filter(|v| v.is_finite()) {
                    *hi = hi.max(high);
                }
            }
        }
        let support_box: Vec<(f64, f64)> = data_box
            .iter()
            .zip(&self.state)
            .map(|(&(lo, hi), d)| ((lo - d.offset) / d.scale, (hi - d.offset) / d.scale))
            .collect();
        let budget = rule.support_points as f64;
        let side = budget.powf(1.0 / value_count as f64);
        let per_dim = ((side + 1e-9).floor() as usize).max(MIN_GRID_POINTS);
        let grid_states = u32::try_from(value_count)
            .ok()
            .and_then(|d| per_dim.checked_pow(d))
            .filter(|&n| n <= MAX_DERIVED_GRID_SUPPORT.max(rule.support_points));
        let (design, points_along) = if grid_states.is_some() {
            let points_per_dim = value_dims
                .iter()
                .map(|&v| if v { per_dim } else { 1 })
                .collect();
            (SupportDesign::Grid { points_per_dim }, per_dim as f64)
        } else {
            let design = SupportDesign::MaximinLatinHypercube {
                points: rule.support_points,
                candidates: MAXIMIN_CANDIDATES,
            };
            (design, side)
        };
        let range = |d: usize| support_box[d].1 - support_box[d].0;
        let spacing: Vec<f64> = (0..value_dims.len())
            .map(|d| {
                if value_dims[d] {
                    range(d) / points_along
                } else {
                    range(d)
                }
            })
            .collect();
        let lengthscales = (0..value_dims.len())
            .map(|d| {
                if value_dims[d] {
                    rule.lengthscale_spacings * spacing[d]
                } else {
                    FLAT_LENGTHSCALE
                }
            })
            .collect();
        Ok(Design {
            value_dims,
            data_box,
            support_box,
            design,
            spacing,
            lengthscales,
            value_noise: rule.value_noise,
        })
    }

    /// The spec with `design`'s settings and a hold of `hold` steps written in: the stable
    /// planner's support and policy iteration (γ kept), goal states absorbing where the
    /// termination is a goal; model fitting and the look-ahead as they were.
    fn with_design(&self, design: &Design, hold: usize) -> ProblemSpec {
        let mut spec = self.clone();
        spec.planner = Planner::Stable;
        spec.derive = None;
        spec.support = Some(SupportSpec {
            design: design.design.clone(),
            bounds: Some(design.data_box.clone()),
        });
        let gamma = self.learn.policy_iteration.gamma;
        spec.learn.policy_iteration =
            stable_policy_iteration(1.0, design.lengthscales.clone(), design.value_noise, hold);
        spec.learn.policy_iteration.gamma = gamma;
        spec.learn.goal = match self.termination {
            TerminationSpec::Goal { .. } => GoalInPlanning::Absorbing,
            _ => GoalInPlanning::Ignore,
        };
        spec
    }

    /// The spec [`ProblemSpec::check`] checks in place of one whose settings are still to be
    /// derived: the rule's design with a hold of one step (the hold needs data).
    pub(super) fn pending_stand_in(&self, rule: DerivationRule) -> Result<ProblemSpec> {
        Ok(self.with_design(&self.derived_design(rule)?, 1))
    }
}

impl ValidProblem {
    /// The median distance one step moves each state dimension (model units) over `batches`
    /// (the short way round on a periodic dimension).
    pub fn reach(&self, batches: &[Vec<Transition>]) -> Vec<f64> {
        let periods = &self.layout().periods;
        (0..self.state_dim())
            .map(|d| {
                let period = periods.get(d).copied().flatten();
                median(
                    batches
                        .iter()
                        .flatten()
                        .map(|t| {
                            let step = t.next_state[d] - t.state[d];
                            period.map_or(step, |p| p.difference(step)).abs()
                        })
                        .collect(),
                )
            })
            .collect()
    }

    /// The problem with the stable planner's settings derived by `rule` from the problem and the
    /// fleet's transitions `batches` (model units): support design and box, held value-GP
    /// length scales and noise, action hold, goal handling (module docs). The spec's
    /// model-fitting settings, γ and look-ahead are kept; its planner becomes the stable
    /// planner, and the returned problem has nothing left to derive.
    pub fn with_derived_settings(
        &self,
        batches: &[Vec<Transition>],
        rule: DerivationRule,
    ) -> Result<(ValidProblem, DerivedSettings)> {
        let spec = self.spec();
        let design = spec.derived_design(rule)?;
        let reach = self.reach(batches);
        let fastest = (0..self.state_dim())
            .filter(|&d| design.value_dims[d])
            .map(|d| reach[d] / design.spacing[d])
            .fold(0.0, f64::max);
        let hold = if fastest > 0.0 {
            ((rule.hold_spacings / fastest).ceil() as usize).clamp(1, MAX_DERIVED_HOLD)
        } else {
            MAX_DERIVED_HOLD
        };
        let problem = spec.with_design(&design, hold).check()?;
        let Design {
            value_dims,
            support_box,
            design,
            spacing,
            lengthscales,
            ..
        } = design;
        Ok((
            problem,
            DerivedSettings {
                rule,
                value_dims,
                support_box,
                design,
                spacing,
                reach,
                lengthscales,
                hold,
            },
        ))
    }

    /// The rule by which the planner's settings are still to be derived from the data (a spec
    /// without `support`), or None.
    pub fn pending_derivation(&self) -> Option<DerivationRule> {
        self.pending
    }

    /// The problem ready to plan on `batches`: with its settings derived first where they are
    /// still to be derived.
    pub fn ready_for(
        &self,
        batches: &[Vec<Transition>],
    ) -> Result<(std::borrow::Cow<'_, ValidProblem>, Option<DerivedSettings>)> {
        Ok(match self.pending {
            None => (std::borrow::Cow::Borrowed(self), None),
            Some(rule) => {
                let (problem, derived) = self.with_derived_settings(batches, rule)?;
                (std::borrow::Cow::Owned(problem), Some(derived))
            }
        })
    }
}
