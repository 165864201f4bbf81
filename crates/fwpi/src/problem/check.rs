//! A problem spec checked once into model units: [`ProblemSpec::check`] → [`ValidProblem`].

use envs::Termination;
use gprl::{Period, Reward, SupportDesign, SupportSet};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::agent::GoalInPlanning;
use crate::agent::LearnConfig;
use crate::error::{FwpiError, Result};
use crate::model::{StateLayout, ValidModelConfig};
use crate::planner::Planner;
use crate::support::SupportSpec;

use super::spec::{DerivationRule, DimBound, ProblemSpec, Region, TerminationSpec, next_column};
use super::units::{DimUnits, Units};

/// A [`ProblemSpec`] whose every setting was checked, in the learner's model units.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidProblem {
    spec: ProblemSpec,
    units: Units,
    layout: StateLayout,
    actions: Vec<Vec<f64>>,
    reward: Reward,
    termination: Termination,
    region: Option<TerminalRegion>,
    support_design: SupportDesign,
    /// The support box (model units): the spec's, or the state box.
    support_bounds: Vec<(f64, f64)>,
    /// The rule by which the planner's settings are still to be derived from data (a spec
    /// without `support`): the design and settings above are then the rule's stand-in.
    pub(super) pending: Option<DerivationRule>,
    /// The search of the action box when acting (model units), if any.
    search: Option<gprl::ActionSearch>,
    /// `learn.model`, checked for the layout's model inputs.
    model: ValidModelConfig,
}

/// Terminal states in model units: inside or outside a box given on some dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalRegion {
    inside: bool,
    /// (dimension, low, high), bounds inclusive and ±∞ where absent.
    bounds: Vec<(usize, f64, f64)>,
}

impl TerminalRegion {
    /// Whether `state` (model units) is terminal. A state of the wrong length is not.
    pub fn contains(&self, state: &[f64]) -> bool {
        if self.bounds.iter().any(|&(d, _, _)| d >= state.len()) {
            return false;
        }
        let within = self
            .bounds
            .iter()
            .all(|&(d, lo, hi)| lo <= state[d] && state[d] <= hi);
        within == self.inside
    }
}

impl ValidProblem {
    /// The spec as written.
    pub fn spec(&self) -> &ProblemSpec {
        &self.spec
    }

    /// Data units ↔ model units.
    pub fn units(&self) -> &Units {
        &self.units
    }

    /// Which state dimensions feed the models, and what each output predicts.
    pub fn layout(&self) -> &StateLayout {
        &self.layout
    }

    /// The planning grid (model units).
    pub fn actions(&self) -> &[Vec<f64>] {
        &self.actions
    }

    /// The reward (model units).
    pub fn reward(&self) -> &Reward {
        &self.reward
    }

    /// What terminal states mean for planning.
    pub fn termination(&self) -> Termination {
        self.termination
    }

    /// Whether a state (model units) is terminal.
    pub fn is_terminal(&self, state: &[f64]) -> bool {
        self.region.as_ref().is_some_and(|r| r.contains(state))
    }

    /// The support box (model units).
    pub fn support_bounds(&self) -> &[(f64, f64)] {
        &self.support_bounds
    }

    /// The support states (drawing from `rng` for the Latin hypercubes).
    pub fn support_set<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Result<SupportSet> {
        Ok(
            SupportSet::from_design(&self.support_design, &self.support_bounds, rng)?
                .with_periods(self.layout.periods.clone())?,
        )
    }

    /// Model fitting and policy iteration.
    pub fn learn(&self) -> &LearnConfig {
        &self.spec.learn
    }

    /// The settings policy iteration runs with: `learn.policy_iteration`, with the action search
    /// where `action.search.planning` asks for it.
    pub fn policy_iteration(&self) -> gprl::PolicyIterationConfig {
        let mut config = self.spec.learn.policy_iteration.clone();
        if self.spec.action.search.is_some_and(|s| s.planning) {
            config.search = self.search.clone();
        }
        config
    }

    /// `learn.model`, checked: what the transition fits take.
    pub fn model_config(&self) -> &ValidModelConfig {
        &self.model
    }

    /// The state dimension.
    pub fn state_dim(&self) -> usize {
        self.layout.kinds.len()
    }

    /// The action dimension.
    pub fn action_dim(&self) -> usize {
        self.layout.action_dim
    }

    /// The search of the action box the agent acts with (model units), if any: the spec's
    /// `action.search`, or continuous actions (no grid).
    pub fn action_search(&self) -> Option<&gprl::ActionSearch> {
        self.search.as_ref()
    }

    /// The planner label.
    pub fn planner(&self) -> Planner {
        self.spec.planner
    }
}

/// The most actions a derived grid enumerates as all combinations of each dimension's low,
/// middle and high value (3⁵); beyond, the middle and one dimension at a time at its low or high.
pub const MAX_DERIVED_GRID: usize = 243;

/// Rounds of the action search when the spec declares continuous actions (no grid) and no
/// `search`.
const DEFAULT_SEARCH_ROUNDS: usize = 12;

/// The grid of continuous actions in their box (data units): every combination of each
/// dimension's low, middle and high value while there are at most [`MAX_DERIVED_GRID`], else
/// the middle and each dimension at its low and its high with the others at their middle (2d + 1
/// actions), the middle first.
fn box_grid(dims: &[super::spec::ActionDimSpec]) -> Vec<Vec<f64>> {
    let levels: Vec<[f64; 3]> = dims
        .iter()
        .map(|d| [d.low, 0.5 * (d.low + d.high), d.high])
        .collect();
    let middle: Vec<f64> = levels.iter().map(|l| l[1]).collect();
    let all = u32::try_from(dims.len())
        .ok()
        .and_then(|n| 3usize.checked_pow(n))
        .filter(|&n| n <= MAX_DERIVED_GRID);
    match all {
        Some(n) => (0..n)
            .map(|k| {
                // The first dimension varies slowest; index 1 of each is its middle.
                let mut rest = k;
                let mut a = vec![0.0; dims.len()];
                for d in (0..dims.len()).rev() {
                    a[d] = levels[d][rest % 3];
                    rest /= 3;
                }
                a
            })
            .collect(),
        None => {
            let mut grid = vec![middle.clone()];
            for d in 0..dims.len() {
                for end in [0, 2] {
                    let mut a = middle.clone();
                    a[d] = levels[d][end];
                    grid.push(a);
                }
            }
            grid
        }
    }
}

fn check_box(path: &str, kind: &str, name: &str, low: f64, high: f64) -> Result<()> {
    if !(low.is_finite() && high.is_finite() && low < high) {
        return Err(FwpiError::setting(
            path,
            format!("{kind} {name:?}: low {low} and high {high} must be finite with low < high"),
        ));
    }
    Ok(())
}

fn check_name(path: &str, kind: &str, name: &str, taken: &mut Vec<String>) -> Result<()> {
    // Names are CSV column names: no separators, quotes or surrounding spaces.
    let plain = |c: char| c.is_alphanumeric() || matches!(c, '_' | '-' | '.');
    if name.is_empty() || !name.chars().all(plain) || name == "member" {
        return Err(FwpiError::setting(
            path,
            format!(
                "{kind} name {name:?} must be a plain column name (letters, digits, '_', '-', \
                 '.'), not \"member\""
            ),
        ));
    }
    if taken.iter().any(|t| t == name) {
        return Err(FwpiError::setting(
            path,
            format!("the name {name:?} is used twice"),
        ));
    }
    taken.push(name.to_string());
    taken.push(next_column(name));
    Ok(())
}

/// The model's view of a spec's action grid: its actions in model units and the action search.
struct CheckedActions {
    actions: Vec<Vec<f64>>,
    search: Option<gprl::ActionSearch>,
}

impl ProblemSpec {
    /// Checks every setting once, before any data are read, section by section (each refusal
    /// names the field at fault, [`FwpiError::Setting`]): names (plain and unique, so that
    /// every column of the data has one meaning), finite bounds with low < high, positive
    /// scales, a non-empty action grid inside the action box, reward and terminal dimensions
    /// that exist, positive reward widths, a support design and box, the transition fits'
    /// settings, and policy iteration (γ ∈ [0, 1), its value GP, …) against a support set drawn
    /// as a run draws it. Returns the problem in model units.
    pub fn check(&self) -> Result<ValidProblem> {
        let support = match (&self.support, self.derive) {
            (Some(_), Some(_)) => {
                return Err(FwpiError::setting(
                    "derive",
                    "give `support` or `derive`, not both (`derive` sets the support)",
                ));
            }
            (Some(support), None) => support,
            (None, rule) => return self.check_pending(rule.unwrap_or_default()),
        };
        let units = self.check_dimensions()?;
        let layout = self.state_layout(&units)?;
        let CheckedActions { actions, search } = self.check_actions(&units)?;
        let reward = self.check_reward(&units, &layout)?;
        let (termination, region) = self.check_termination(&units)?;
        let support_bounds = self.check_support_box(support, &units)?;
        let model = self.check_learning(&layout, actions.len())?;
        let problem = ValidProblem {
            spec: self.clone(),
            units,
            layout,
            actions,
            reward,
            termination,
            region,
            support_design: support.design.clone(),
            support_bounds,
            pending: None,
            search,
            model,
        };
        problem.check_planning(support)?;
        Ok(problem)
    }

    /// `state[…]` and `action.dims[…]`: at least one of each, plain unique names, finite boxes,
    /// positive finite scales. Returns the units.
    fn check_dimensions(&self) -> Result<Units> {
        if self.state.is_empty() {
            return Err(FwpiError::setting(
                "state",
                "it needs at least one state dimension",
            ));
        }
        if self.action.dims.is_empty() {
            return Err(FwpiError::setting(
                "action.dims",
                "it needs at least one action dimension",
            ));
        }
        let mut names = Vec::new();
        // Each dimension's name, box and units, named by its path in the spec.
        let mut checked =
            |path: String, kind: &str, name: &str, low: f64, high: f64, scale, offset| {
                check_name(&format!("{path}.name"), kind, name, &mut names)?;
                check_box(&path, kind, name, low, high)?;
                let units = DimUnits {
                    name: name.to_string(),
                    scale,
                    offset,
                };
                match units.fault() {
                    Some(fault) => Err(FwpiError::setting(format!("{path}.scale"), fault)),
                    None => Ok(units),
                }
            };
        let state = (self.state.iter().enumerate())
            .map(|(k, d)| {
                checked(
                    format!("state[{k}]"),
                    "state",
                    &d.name,
                    d.low,
                    d.high,
                    d.scale,
                    d.offset,
                )
            })
            .collect::<Result<_>>()?;
        let action = (self.action.dims.iter().enumerate())
            .map(|(k, d)| {
                checked(
                    format!("action.dims[{k}]"),
                    "action",
                    &d.name,
                    d.low,
                    d.high,
                    d.scale,
                    d.offset,
                )
            })
            .collect::<Result<_>>()?;
        Ok(Units { state, action })
    }

    /// The index of the state dimension `name`, named by the field at `path`.
    fn state_index(&self, path: &str, what: &str, name: &str) -> Result<usize> {
        self.state
            .iter()
            .position(|d| d.name == name)
            .ok_or_else(|| {
                FwpiError::setting(
                    path,
                    format!("{what} names the state dimension {name:?}, which does not exist"),
                )
            })
    }

    /// The model's view of the state (`state[…].model_input`, `output`, `periodic`, `limit`
    /// and `action.dims[…].increments`), in model units.
    fn state_layout(&self, units: &Units) -> Result<StateLayout> {
        let layout = StateLayout {
            limits: self.limits(units)?,
            input_dims: (self.state.iter().enumerate())
                .filter(|(_, d)| d.model_input)
                .map(|(i, _)| i)
                .collect(),
            kinds: self.state.iter().map(|d| d.output).collect(),
            action_dim: self.action.dims.len(),
            periods: self.periods(units)?,
            increments: self.increments()?,
        };
        layout
            .model_inputs()
            .map_err(|e| FwpiError::setting("action.dims", format!("action increments: {e}")))?;
        Ok(layout)
    }

    /// `state[…].periodic`: a periodic dimension's box is one period, [low, high) in data units.
    fn periods(&self, units: &Units) -> Result<Vec<Option<Period>>> {
        if !self.state.iter().any(|d| d.periodic) {
            return Ok(Vec::new());
        }
        (self.state.iter().zip(&units.state).enumerate())
            .map(|(k, (d, u))| {
                d.periodic
                    .then(|| Period::new(u.to_model(d.low), (d.high - d.low) / u.scale))
                    .transpose()
                    .map_err(|e| {
                        FwpiError::setting(
                            format!("state[{k}].periodic"),
                            format!("state {:?}: {e}", d.name),
                        )
                    })
            })
            .collect()
    }

    /// `action.dims[…].increments`: an action that is its state dimension's change in data
    /// units, s' = s + a, is in model units s'_m = s_m + (scale_a · a_m + offset_a) / scale_s.
    fn increments(&self) -> Result<Vec<gprl::Increment>> {
        let mut increments = Vec::new();
        for (k, d) in self.action.dims.iter().enumerate() {
            if let Some(name) = &d.increments {
                let s = self
                    .state
                    .iter()
                    .position(|x| &x.name == name)
                    .ok_or_else(|| {
                        FwpiError::setting(
                            format!("action.dims[{k}].increments"),
                            format!(
                                "action {:?} increments {name:?}, which is not a state dimension",
                                d.name
                            ),
                        )
                    })?;
                increments.push(gprl::Increment {
                    state: s,
                    action: k,
                    factor: d.scale / self.state[s].scale,
                    offset: d.offset / self.state[s].scale,
                });
            }
        }
        Ok(increments)
    }

    /// `state[…].limit`: the system's declared limits in model units.
    fn limits(&self, units: &Units) -> Result<Vec<gprl::Limit>> {
        let mut limits = Vec::new();
        for (d, spec) in self.state.iter().enumerate() {
            let Some(limit) = &spec.limit else { continue };
            let path = format!("state[{d}].limit");
            if spec.periodic {
                return Err(FwpiError::setting(
                    path,
                    format!("state {:?}: a periodic dimension has no limit", spec.name),
                ));
            }
            let what = format!("the limit of {:?}", spec.name);
            let stops = (limit.stops.iter().enumerate())
                .map(|(i, name)| self.state_index(&format!("{path}.stops[{i}]"), &what, name))
                .collect::<Result<Vec<_>>>()?;
            let u = &units.state[d];
            let limit = gprl::Limit {
                dim: d,
                low: limit.low.map(|v| u.to_model(v)),
                high: limit.high.map(|v| u.to_model(v)),
                stops,
            };
            limit
                .check(self.state.len())
                .map_err(|e| FwpiError::setting(&path, format!("state {:?}: {e}", spec.name)))?;
            limits.push(limit);
        }
        Ok(limits)
    }

    /// `action.grid` (absent: continuous actions, the grid derived from the box and the search
    /// on), `action.search`, and the look-ahead a search allows.
    fn check_actions(&self, units: &Units) -> Result<CheckedActions> {
        let derived_grid;
        let grid = if self.action.grid.is_empty() {
            derived_grid = box_grid(&self.action.dims);
            &derived_grid
        } else {
            &self.action.grid
        };
        let mut actions = Vec::with_capacity(grid.len());
        for (k, a) in grid.iter().enumerate() {
            let path = format!("action.grid[{k}]");
            if a.len() != self.action.dims.len() {
                return Err(FwpiError::setting(
                    path,
                    format!(
                        "action grid entry {k} has {} values, expected {}",
                        a.len(),
                        self.action.dims.len()
                    ),
                ));
            }
            for (v, d) in a.iter().zip(&self.action.dims) {
                if !(v.is_finite() && d.low <= *v && *v <= d.high) {
                    return Err(FwpiError::setting(
                        path,
                        format!(
                            "action grid entry {k}: {:?} = {v} is outside [{}, {}]",
                            d.name, d.low, d.high
                        ),
                    ));
                }
            }
            actions.push(
                (a.iter().zip(&units.action))
                    .map(|(v, u)| u.to_model(*v))
                    .collect(),
            );
        }
        let rounds = match (self.action.search, self.action.grid.is_empty()) {
            (Some(s), _) => Some(s.rounds),
            (None, true) => Some(DEFAULT_SEARCH_ROUNDS),
            (None, false) => None,
        };
        let search = rounds
            .map(|rounds| {
                let bounds = (self.action.dims.iter().zip(&units.action))
                    .map(|(d, u)| (u.to_model(d.low), u.to_model(d.high)))
                    .collect();
                gprl::ActionSearch::from_grid(&actions, bounds, rounds)
                    .map_err(|e| FwpiError::setting("action.search", e.to_string()))
            })
            .transpose()?;
        if search.is_some() {
            gprl::ActionSearch::check_lookahead(self.learn.lookahead).map_err(|e| {
                FwpiError::setting(
                    "learn.lookahead",
                    format!("{e} (set it to 1, or give a grid without `search`)"),
                )
            })?;
        }
        Ok(CheckedActions { actions, search })
    }

    /// `reward[…]`: at least one term, each on a state dimension, a finite goal and a positive
    /// finite width.
    fn check_reward(&self, units: &Units, layout: &StateLayout) -> Result<Reward> {
        if self.reward.is_empty() {
            return Err(FwpiError::setting(
                "reward",
                "the reward needs at least one term",
            ));
        }
        let (mut dims, mut goal, mut sigma) = (Vec::new(), Vec::new(), Vec::new());
        for (k, t) in self.reward.iter().enumerate() {
            let d = self.state_index(&format!("reward[{k}].dim"), "the reward", &t.dim)?;
            if !(t.goal.is_finite() && t.width.is_finite() && t.width > 0.0) {
                return Err(FwpiError::setting(
                    format!("reward[{k}]"),
                    format!(
                        "reward term {:?}: the goal must be finite and the width positive and \
                         finite (goal {}, width {})",
                        t.dim, t.goal, t.width
                    ),
                ));
            }
            dims.push(d);
            goal.push(units.state[d].to_model(t.goal));
            sigma.push(units.state[d].width_to_model(t.width));
        }
        Reward::new(dims, goal, sigma)
            .and_then(|r| r.with_periods(&layout.periods))
            .map_err(|e| FwpiError::setting("reward", e.to_string()))
    }

    /// `termination`, and `learn.goal`, which only a goal region lets take effect.
    fn check_termination(&self, units: &Units) -> Result<(Termination, Option<TerminalRegion>)> {
        let region_of = |region: &Region| -> Result<TerminalRegion> {
            let (inside, list) = match region {
                Region::Inside(l) => (true, l),
                Region::Outside(l) => (false, l),
            };
            if list.is_empty() {
                return Err(FwpiError::setting(
                    "termination.region",
                    "a terminal region needs at least one bound",
                ));
            }
            let bounds = (list.iter().enumerate())
                .map(|(k, DimBound { dim, low, high })| {
                    let path = format!("termination.region[{k}]");
                    let d = self.state_index(&path, "the terminal region", dim)?;
                    let u = &units.state[d];
                    let lo = low.map_or(f64::NEG_INFINITY, |v| u.to_model(v));
                    let hi = high.map_or(f64::INFINITY, |v| u.to_model(v));
                    if low.is_some_and(|v| !v.is_finite())
                        || high.is_some_and(|v| !v.is_finite())
                        || (low.is_none() && high.is_none())
                        || lo > hi
                    {
                        return Err(FwpiError::setting(
                            path,
                            format!(
                                "terminal bound on {dim:?}: give a finite low, high or both, \
                                 low ≤ high"
                            ),
                        ));
                    }
                    Ok((d, lo, hi))
                })
                .collect::<Result<Vec<_>>>()?;
            Ok(TerminalRegion { inside, bounds })
        };
        let checked = match &self.termination {
            TerminationSpec::Never => (Termination::Never, None),
            TerminationSpec::Goal { region } => (Termination::Goal, Some(region_of(region)?)),
            TerminationSpec::Absorbing { value, region } => {
                if !value.is_finite() {
                    return Err(FwpiError::setting(
                        "termination.value",
                        format!("the absorbing value {value} must be finite"),
                    ));
                }
                (
                    Termination::Absorbing { value: *value },
                    Some(region_of(region)?),
                )
            }
        };
        // A setting that cannot take effect is refused, not ignored.
        if self.learn.goal == GoalInPlanning::Absorbing
            && !matches!(self.termination, TerminationSpec::Goal { .. })
        {
            return Err(FwpiError::setting(
                "learn.goal",
                "learn.goal \"absorbing\" makes the goal region's states absorbing, and the \
                 spec has no goal region (termination is not \"goal\"): declare the goal \
                 region, or leave learn.goal out",
            ));
        }
        Ok(checked)
    }

    /// `support.bounds` (absent: the state box), in model units.
    fn check_support_box(&self, support: &SupportSpec, units: &Units) -> Result<Vec<(f64, f64)>> {
        let to_box = |b: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
            (units.state.iter().zip(b))
                .map(|(u, (lo, hi))| (u.to_model(lo), u.to_model(hi)))
                .collect()
        };
        let Some(b) = &support.bounds else {
            return Ok(to_box(self.state.iter().map(|d| (d.low, d.high)).collect()));
        };
        if b.len() != self.state.len() {
            return Err(FwpiError::setting(
                "support.bounds",
                format!(
                    "the support box has {} dimensions, the state {}",
                    b.len(),
                    self.state.len()
                ),
            ));
        }
        for (k, (&(lo, hi), d)) in b.iter().zip(&self.state).enumerate() {
            let path = format!("support.bounds[{k}]");
            check_box(&path, "support box of", &d.name, lo, hi)?;
            if d.periodic && (lo < d.low || hi > d.high) {
                return Err(FwpiError::setting(
                    path,
                    format!(
                        "the support box of the periodic dimension {:?}, [{lo}, {hi}], leaves \
                         its period [{}, {})",
                        d.name, d.low, d.high
                    ),
                ));
            }
        }
        Ok(to_box(b.clone()))
    }

    /// `learn.lookahead`, `learn.continuation` and `learn.model` against the layout and the
    /// number of actions.
    fn check_learning(&self, layout: &StateLayout, actions: usize) -> Result<ValidModelConfig> {
        let learn = &self.learn;
        let deepest = learn.continuation.max_depth();
        if !(1..=deepest).contains(&learn.lookahead) {
            return Err(FwpiError::setting(
                "learn.lookahead",
                format!(
                    "look-ahead {} (1 to {deepest} with learn.continuation {:?})",
                    learn.lookahead, learn.continuation
                ),
            ));
        }
        if let gprl::Continuation::KeepOrRest { rest } = learn.continuation
            && rest >= actions
        {
            return Err(FwpiError::setting(
                "learn.continuation",
                format!(
                    "learn.continuation's rest action {rest} is not in the grid of {actions} \
                     actions"
                ),
            ));
        }
        learn
            .model
            .check(layout)
            .map_err(|e| FwpiError::setting("learn.model", e.to_string()))
    }

    /// A spec without `support`: checked as the spec with `rule`'s settings written in (a hold
    /// of one step standing in for the hold the data decide), kept as written, its settings
    /// derived when the data are known ([`ValidProblem::ready_for`]).
    fn check_pending(&self, rule: DerivationRule) -> Result<ValidProblem> {
        if self.planner != Planner::Stable {
            return Err(FwpiError::setting(
                "planner",
                format!(
                    "a spec without `support` has the stable planner's settings derived from \
                     its data: set `planner` to \"stable\", or give the support (planner {:?})",
                    self.planner.name()
                ),
            ));
        }
        let mut problem = self.pending_stand_in(rule)?.check()?;
        problem.spec = self.clone();
        problem.pending = Some(rule);
        Ok(problem)
    }
}

impl ValidProblem {
    /// `support.design` and `learn.policy_iteration`: the sizes before the draw (a support set
    /// or an action grid too large for memory is refused by its bytes, not found out by an
    /// allocation), then policy iteration's settings against the support set as a run draws it
    /// (its first draws), so that the value GP's settings are checked against the states they
    /// will see. A maximin design's first candidate stands in for it: the same box and size,
    /// without the O(candidates × N²) search.
    fn check_planning(&self, support: &SupportSpec) -> Result<()> {
        crate::size::check_planning(
            support.design.points(),
            self.actions.len(),
            0,
            self.state_dim(),
        )?;
        let check_design = match &support.design {
            SupportDesign::MaximinLatinHypercube { points, candidates } => {
                gprl::check_maximin(*points, *candidates).map_err(|e| {
                    FwpiError::setting("support.design", format!("the support: {e}"))
                })?;
                SupportDesign::LatinHypercube { points: *points }
            }
            other => other.clone(),
        };
        let support_set = SupportSet::from_design(
            &check_design,
            &self.support_bounds,
            &mut ChaCha8Rng::seed_from_u64(0),
        )
        .and_then(|s| s.with_periods(self.layout.periods.clone()))
        .map_err(|e| FwpiError::setting("support.design", format!("the support: {e}")))?;
        self.policy_iteration()
            .check_against(
                self.state_dim(),
                self.action_dim(),
                &support_set,
                &self.actions,
                &self.reward,
            )
            .map(|_| ())
            .map_err(|e| FwpiError::setting("learn.policy_iteration", e.to_string()))
    }
}
