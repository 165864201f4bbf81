//! The two planners: GP policy iteration as the paper has it, and fwpi's stable planner.
//!
//! Why the stable planner exists is on [`Planner`], what it changes on [`StablePlanner`].

use envs::TurbineRow;
use gprl::{
    Continuation, Convergence, LengthScales, PolicyIterationConfig, SpectralRadius, SupportDesign,
    ValueGpConfig, ValueHyperparameters,
};
use serde::{Deserialize, Serialize};

use crate::agent::GoalInPlanning;
use crate::error::FwpiError;
use crate::row_length::RowLength;
use crate::support::SupportSpec;

/// Which planner a benchmark's configuration is: a label carried into every run record.
///
/// The paper's planner (centred Latin-hypercube support, the value GP refitted by evidence
/// maximisation after every evaluation, an absolute convergence test) caps every result of the
/// study: with the true dynamics it solves mountain car in 80% of the runs and cart-pole in a
/// quarter (docs/results.md). The evidence of a value function is a poor guide to planning: the
/// sharp fits it often prefers have large negative lobes in P = W K_inv, γP stops being a
/// contraction, and the closed-form evaluation returns negative or exploding values.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Default,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantArray,
    strum::VariantNames,
)]
#[serde(rename_all = "lowercase")]
#[strum(
    serialize_all = "lowercase",
    parse_err_ty = FwpiError,
    parse_err_fn = unknown_planner
)]
pub enum Planner {
    /// GP policy iteration as the paper has it (centred LHS support, evidence refits of the
    /// value GP at every iteration, the absolute convergence test).
    #[default]
    Paper,
    /// fwpi's stable planner: a support design, held value-GP hyperparameters and convergence
    /// by an unchanged policy, chosen per benchmark by measurement (docs/results.md).
    Stable,
}

impl Planner {
    /// Both planners, paper first.
    pub const ALL: &'static [Planner] = <Planner as strum::VariantArray>::VARIANTS;

    /// The lowercase name used in files and reports (what [`Display`](std::fmt::Display)
    /// writes and `FromStr` reads).
    pub fn name(&self) -> &'static str {
        self.into()
    }

    /// The suffix of an experiment's name under this planner ("" or "-stable").
    pub fn suffix(&self) -> &'static str {
        match self {
            Planner::Paper => "",
            Planner::Stable => "-stable",
        }
    }

    /// An experiment's name split into its base and its planner, the suffix stripped once:
    /// `mountain-car-stable` → (`mountain-car`, stable), `mountain-car` → (`mountain-car`,
    /// paper). The one place a name's planner is read from it.
    ///
    /// ```
    /// use fwpi::Planner;
    /// assert_eq!(Planner::split_name("cart-pole-stable"), ("cart-pole", Planner::Stable));
    /// assert_eq!(Planner::split_name("a-stable-stable"), ("a-stable", Planner::Stable));
    /// assert_eq!(Planner::split_name("wind-farm"), ("wind-farm", Planner::Paper));
    /// ```
    pub fn split_name(name: &str) -> (&str, Planner) {
        match name.strip_suffix(Planner::Stable.suffix()) {
            Some(base) => (base, Planner::Stable),
            None => (name, Planner::Paper),
        }
    }
}

fn unknown_planner(name: &str) -> FwpiError {
    FwpiError::unknown_name("planner", name, <Planner as strum::VariantNames>::VARIANTS)
}

/// What the stable planner sets for one benchmark.
///
/// The stable planner keeps GPRL's maths (a GP value function on support states, closed-form
/// evaluation v = (I − γP)⁻¹ r, greedy improvement with the expected kernel rows) and changes
/// how it is set up, per benchmark:
///
/// | | mountain car | cart-pole | wind farm |
/// |---|---|---|---|
/// | support | grid 16 × 16 in the env's box | grid 6 × 5 × 6 × 5 in (±3, ±2, ±0.3, ±2) | grid 21 × 21 × 1 in the env's box |
/// | value GP c², λ (held) | 1, (0.6, 0.5) | 0.3, (0.8, 0.7, 0.07, 0.7) | 1, (Δ, Δ, 1000), Δ = the yaw spacing 1.95/21 |
/// | value-GP noise | 0.15 | 0.1 | 0.1 |
/// | action held for | 1 step | 3 steps | 5 steps |
/// | goal states | absorbing at R_max/(1 − γ) | (failure absorbing at 0, as the paper planner) | — |
/// | transition fits' L-BFGS iterations | at most 1,000 (GPy's) | at most 1,000 | at most 200 |
///
/// (the yaw rows have settings of their own: [`StablePlanner::yaw_row`])
/// and in every case convergence when the greedy policy is unchanged (relative value tolerance
/// 1e−6), at most 20 iterations, γ = 0.99 per step. Held hyperparameters make the run factorise
/// K_V once and iterate in β = C⁻¹v without forming W K_inv ([`gprl::ValueHyperparameters`]). The constants were
/// chosen on seeds 100–149, apart from the seeds 0–49 the study reports; the measurements behind
/// each choice are in docs/results.md.
///
/// Why each change: a regular grid of cell centres covers the box evenly, so one length scale
/// per dimension (about one to six grid spacings) fits the whole value function; held length
/// scales keep P close to a smoothing operator (row sums near 1, small negative lobes) so that
/// γP is a contraction; held actions let cart-pole's one-step look-ahead see the effect of a
/// push (at τ = 0.02 s one step moves x and θ by τẋ and τθ̇ only) and the wind farm's see a
/// 5° yaw change rather than a 1° one inside the model's error; absorbing goal states stop the
/// mountain car from parking beside the reward's peak (x ≥ 0.45 ends the episode, the reward
/// peaks at x = 0.45 with v = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct StablePlanner {
    /// The support states.
    pub support: SupportSpec,
    /// Policy iteration (value GP, convergence, held actions).
    pub policy_iteration: PolicyIterationConfig,
    /// How goal states enter planning.
    pub goal: GoalInPlanning,
    /// The learned policy's look-ahead when it acts: depth (1: GRPL's one step) and which
    /// actions it tries after the first ([`gprl::Continuation`]).
    pub lookahead: (usize, Continuation),
    /// How the transition fits run: GPy's settings but for the wind farm's iteration cap
    /// ([`WAKE_FIT_ITERATIONS`]) and the yaw rows' standardised outputs and restarts.
    pub fits: TransitionFits,
}

/// The settings of the transition fits that the stable planner chooses per benchmark (the rest
/// of [`crate::ModelConfig`] is the benchmark's, as under the paper's planner).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TransitionFits {
    /// L-BFGS iterations per start at most ([`crate::ModelConfig`]'s `optimiser.max_iters`).
    pub max_iterations: u64,
    /// Random restarts after the first start.
    pub restarts: usize,
    /// Fit every output divided by its standard deviation over the fitted data.
    pub standardise_outputs: bool,
}

/// GPRL's look-ahead: one step, every action of the grid.
const ONE_STEP: (usize, Continuation) = (1, Continuation::Every);

impl TransitionFits {
    /// GPy's: one start of at most 1,000 iterations (the cap of `optimize()`, which the
    /// reference code calls and the paper's planner keeps), outputs as they are.
    pub const GPY: TransitionFits = TransitionFits {
        max_iterations: 1000,
        restarts: 0,
        standardise_outputs: false,
    };
}

/// Random restarts of the yaw rows' transition fits after the first start (three starts).
///
/// Chosen on seeds 100–111 with commanded-yaw inputs and standardised outputs: the fleet
/// target's median fraction of the optimal gain at five and six turbines (50 target
/// transitions) was 0.86 and 0.72 with one start, 0.90 and 0.79 with three and 0.86 (five
/// turbines) with six.
pub const ROW_FIT_RESTARTS: usize = 2;

/// The stable planner's cap on the wind farm's transition fits' L-BFGS iterations per start.
///
/// The wind farm's fleet fits run to GPy's cap of 1,000 iterations and are 85% of a fleet run's
/// time. Measured on seeds 100–149 (docs/results.md, "The stable planner's transition fits"),
/// a cap of 200 keeps the wind-farm-stable experiment's median final power (1.0477 MW for the
/// fleet target; 42 of 50 fleet runs end at the same power to four digits, the others within
/// ±0.0006 MW) at a seventh of the fit time. On mountain car and cart-pole the same cap, a cap
/// of 100, and looser tolerances (gradient 1e−3, cost 1e−5) all lost successes where the
/// target has 2–10 transitions (the fleet and ICM fits of sample-efficiency-stable: e.g.
/// cart-pole fleet at 2 transitions 49 → 45 of 50, ICM 49 → 38), whose fits need their long
/// runs, so those benchmarks keep GPy's cap. So do the yaw rows: on seeds 100–111 the cap
/// raised the fleet target's median fraction of the optimal gain at 4 and 5 turbines (0.935 →
/// 0.984, 0.749 → 0.781) and lowered it at 6 (0.563 → 0.487).
pub const WAKE_FIT_ITERATIONS: u64 = 200;

pub(crate) fn stable_policy_iteration(
    signal_variance: f64,
    lengthscales: Vec<f64>,
    noise_variance: f64,
    action_repeat: usize,
) -> PolicyIterationConfig {
    PolicyIterationConfig {
        gamma: 0.99,
        convergence: Convergence::PolicyUnchanged {
            relative_tolerance: 1e-6,
        },
        max_iterations: 20,
        value_gp: ValueGpConfig {
            hyperparameters: ValueHyperparameters::Fixed {
                signal_variance,
                lengthscales: LengthScales::Absolute(lengthscales),
            },
            noise_variance,
            ..ValueGpConfig::default()
        },
        spectral_radius: SpectralRadius::Final,
        action_repeat,
        ..PolicyIterationConfig::default()
    }
}

impl StablePlanner {
    /// Mountain car: a 16 × 16 grid over x ∈ [−1.1, 0.55], v/0.07 ∈ [−1, 1]; c² = 1,
    /// λ = (0.6, 0.5), noise 0.15; goal states absorbing.
    pub fn mountain_car() -> Self {
        Self {
            support: SupportSpec {
                design: SupportDesign::Grid {
                    points_per_dim: vec![16, 16],
                },
                bounds: None,
            },
            policy_iteration: stable_policy_iteration(1.0, vec![0.6, 0.5], 0.15, 1),
            goal: GoalInPlanning::Absorbing,
            lookahead: ONE_STEP,
            fits: TransitionFits::GPY,
        }
    }

    /// Cart-pole: a 6 × 5 × 6 × 5 grid over x ∈ ±3, ẋ ∈ ±2, θ ∈ ±0.3, θ̇ ∈ ±2 (cell spacings
    /// 1, 0.8, 0.1, 0.8; 44% of the points alive), c² = 0.3, λ = (0.8, 0.7, 0.07, 0.7), noise
    /// 0.1; actions held for 3 steps.
    pub fn cart_pole() -> Self {
        Self {
            support: SupportSpec {
                design: SupportDesign::Grid {
                    points_per_dim: vec![6, 5, 6, 5],
                },
                bounds: Some(vec![(-3.0, 3.0), (-2.0, 2.0), (-0.3, 0.3), (-2.0, 2.0)]),
            },
            policy_iteration: stable_policy_iteration(0.3, vec![0.8, 0.7, 0.07, 0.7], 0.1, 3),
            goal: GoalInPlanning::Ignore,
            lookahead: ONE_STEP,
            fits: TransitionFits::GPY,
        }
    }

    /// Wind farm: a 21 × 21 grid over the normalised yaws ±0.975 (spacing Δ = 1.95/21, about
    /// 4.2°), the power entry at the box's centre; c² = 1, λ = (Δ, Δ, 1000): the value of a state
    /// depends on its yaws only (the next power is predicted from them), so the power entry's
    /// length scale is far beyond its range; noise 0.1; actions held for 5 steps (5° yaw moves).
    pub fn wind_farm() -> Self {
        let spacing = 2.0 * TurbineRow::SAMPLING_YAW / 21.0;
        Self {
            support: SupportSpec {
                design: SupportDesign::Grid {
                    points_per_dim: vec![21, 21, 1],
                },
                bounds: None,
            },
            policy_iteration: stable_policy_iteration(1.0, vec![spacing, spacing, 1000.0], 0.1, 5),
            goal: GoalInPlanning::Ignore,
            lookahead: ONE_STEP,
            fits: TransitionFits {
                max_iterations: WAKE_FIT_ITERATIONS,
                ..TransitionFits::GPY
            },
        }
    }

    /// A yaw row of N turbines (N − 1 controlled yaws; docs/experiments.md §17): a *flat* value
    /// GP (every length scale 1000, far beyond the box; c² = 1, noise 0.1) on a maximin Latin
    /// hypercube of 25 support states (the best of 20), actions held for 3 steps, and the agent
    /// looking 5 decisions ahead through plans that keep their first turn or stop
    /// ([`Continuation::KeepOrRest`], the rest action the zero turn).
    ///
    /// A flat value function makes the greedy action the one with the largest expected reward
    /// over the steps ahead: a hill climb on the model's predicted power, re-decided at every
    /// step. The look-ahead compares plans of 15 steps (a turn kept for 3, 6, …, 15 steps, then
    /// none): at zero yaw the power's slope is zero by symmetry, and in FLORIS (where the surface
    /// is flatter there than in our wake model) a one-decision look-ahead of 5 held steps often
    /// saw no gain and never left zero yaw; the plans see where 15° lead, and the 3-step hold
    /// stops within 3° of the peak (the one-decision hold of 5 stopped at 27° where the 2-turbine
    /// optimum is 28.8°). Measured on seeds 100–111 and FLORIS sites, docs/results.md, "Rows of N
    /// turbines". The flat value function was chosen on seeds 100–111 against the wind farm's
    /// settings carried
    /// over (a grid of 21 cell centres per yaw with length scales of one spacing for up to two
    /// yaws; a maximin Latin hypercube of 600 states with length scales of 1–30 times its
    /// spacing for more): with the true dynamics those reach a median 0.65 (N = 2), 0.97
    /// (N = 3), 0.16 and 0.57 (N = 4, 5; at most 0.68 with 3 to 30 spacings) of the optimal
    /// gain, with γP expanding and negative values on the hypercubes; the flat value function
    /// reaches 0.98–0.996 at every N, and the learned targets do better with it at N = 2 and 4
    /// and as well at N = 3 (docs/results.md, "Rows of N turbines"). The power
    /// rises along every path from zero yaw that the greedy steps take, so no value function is
    /// needed to find the optimum; the value GP's interpolation errors on a sparse design are
    /// larger than the differences between the yaws near it. The support states only pin that
    /// constant, so a small design keeps the transition table cheap (25 × 3^(N−1) pairs).
    ///
    /// The transition fits standardise their outputs and take three starts
    /// ([`ROW_FIT_RESTARTS`]): the rows' models see the commanded yaws (the row's turns increment
    /// its yaws, [`gprl::Increment`]), and with one start on outputs as they are the power's fit
    /// often ended in its flat optimum (every variation taken for noise), where the agent does
    /// not move (docs/results.md, "Rows of N turbines").
    ///
    /// The one place the yaw rows' planner is set: a planner built for 3–8 controlled dimensions
    /// replaces this function.
    pub fn yaw_row(length: RowLength) -> Self {
        const SUPPORT_POINTS: usize = 25;
        const CANDIDATES: usize = 20;
        const FLAT: f64 = 1000.0;
        const HELD_STEPS: usize = 3;
        const DEPTH: usize = 5;
        // The zero turn of every yaw: the middle of the 3^(N−1) tuples of {−1, 0, 1}, the first
        // turbine's step varying slowest.
        let rest = (3usize.pow(length.controlled() as u32) - 1) / 2;
        Self {
            support: SupportSpec {
                design: SupportDesign::MaximinLatinHypercube {
                    points: SUPPORT_POINTS,
                    candidates: CANDIDATES,
                },
                bounds: None,
            },
            policy_iteration: stable_policy_iteration(
                1.0,
                vec![FLAT; length.turbines()],
                0.1,
                HELD_STEPS,
            ),
            goal: GoalInPlanning::Ignore,
            lookahead: (DEPTH, Continuation::KeepOrRest { rest }),
            fits: TransitionFits {
                restarts: ROW_FIT_RESTARTS,
                standardise_outputs: true,
                ..TransitionFits::GPY
            },
        }
    }
}
