//! What the paper and its reference code published, and where this reproduction departs from
//! them.

use crate::model::ModelKind;
use crate::{BenchmarkName, TargetType};

/// The wind farm's reference powers for the target row (downstream efficiency 1), from the wake
/// model (docs/experiments.md §5), in MW rounded to the watt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindReference {
    /// Current practice: both turbines facing the wind (yaws 0°).
    pub current_practice_mw: f64,
    /// The best whole-degree yaws.
    pub optimum_mw: f64,
    /// The upstream yaw of the optimum in degrees, as a magnitude (±: the row is symmetric).
    pub optimum_yaw_up_deg: f64,
    /// The downstream yaw of the optimum in degrees.
    pub optimum_yaw_down_deg: f64,
}

/// The paper's target row's [`WindReference`] (computed once; about 8,000 evaluations of the wake
/// model).
pub fn wind_reference() -> WindReference {
    static REFERENCE: std::sync::OnceLock<WindReference> = std::sync::OnceLock::new();
    *REFERENCE.get_or_init(|| {
        let row = envs::TurbineRow::new(1.0).expect("the paper's target row is valid");
        let mw = |w: f64| w.round() / 1e6;
        let best = row.integer_yaw_optimum();
        WindReference {
            current_practice_mw: mw(row.current_practice_power_w()),
            optimum_mw: mw(best.power_w),
            optimum_yaw_up_deg: best.yaw_up_deg.abs(),
            optimum_yaw_down_deg: best.yaw_down_deg,
        }
    })
}

/// The paper's success rates, joint / single / fleet (docs/experiments.md §13.1).
pub const PAPER_SUCCESS: [(BenchmarkName, [(TargetType, f64); 3]); 2] = [
    (
        BenchmarkName::MountainCar,
        [
            (TargetType::Learned(ModelKind::Joint), 0.64),
            (TargetType::Learned(ModelKind::Single), 0.80),
            (TargetType::Learned(ModelKind::Fleet), 0.86),
        ],
    ),
    (
        BenchmarkName::CartPole,
        [
            (TargetType::Learned(ModelKind::Joint), 0.38),
            (TargetType::Learned(ModelKind::Single), 0.74),
            (TargetType::Learned(ModelKind::Fleet), 0.86),
        ],
    ),
];

/// The paper's mean predictive variance over the value surface of the best mountain-car runs
/// (labelled "std" in the paper).
pub const PAPER_VALUE_VARIANCE: [(TargetType, f64); 3] = [
    (TargetType::Learned(ModelKind::Joint), 590.0),
    (TargetType::Learned(ModelKind::Single), 3906.0),
    (TargetType::Learned(ModelKind::Fleet), 115.0),
];

/// The fleet success rate the paper reports on mountain car and cart-pole.
pub const PAPER_FLEET_SUCCESS: f64 = 0.86;
/// What the reference implementation gives on this machine type (docs/experiments.md §13.3).
pub const REFERENCE_TABLE: &str = "\
| benchmark | target | median metric | success | median seconds (fit / policy iteration) |
|---|---|---|---|---|
| mountain car | single | 78.1 | 5/8 | 5.3 (0.10 / 4.1) |
| mountain car | joint | 210.4 | 0/8 | 6.5 (0.34 / 5.0) |
| mountain car | fleet | 89.7 | 4/8 | 7.8 (1.73 / 4.9) |
| cart-pole | single | 1105.8 | 0/8 | 8.4 (0.24 / 6.6) |
| cart-pole | joint | 1062.4 | 0/8 | 7.7 (0.33 / 5.8) |
| cart-pole | fleet | 1100.1 | 1/8 | 9.5 (1.38 / 6.5) |

Policy iteration converged in 1 of its 48 runs (the change in support values oscillates between
1e−6 and 1e6). Its fleet target rows of corr(G) on mountain car averaged [1, 0.90, −0.35]
(Δposition) and [1, 0.90, −0.27] (Δvelocity).
";

/// Every way this reproduction departs from the paper's text or its reference code.
pub const DEVIATIONS: &[&str] = &[
    "Mountain car rollouts start at x ~ U(−0.6, −0.4), v = 0 (gym's reset), seeded per run; the \
     paper states a fixed start (−0.5, 0).",
    "Cart-pole: the reference code set the pole mass after gym had computed the total mass and \
     the pole's mass-length, so only one term of the dynamics saw it; fwpi uses the physics as \
     written (the member's pole mass in every term).",
    "Cart-pole support points lie over the paper's wider ranges x ∈ ±4.8, ẋ ∈ ±2, θ ∈ ±0.42, \
     θ̇ ∈ ±2 (transition samples stay in the reference code's small box), so the planner sees the \
     failure region; the reference code used the small box for both.",
    "Wind farm: the two turbines are 500 m apart; the paper's text says 100 m, but its published \
     numbers come from 500 m (at 100 m the downstream rotor sits in the near wake and yaw \
     steering gains nothing).",
    "Cart-pole failure states (|x| > 2.4 or |θ| > 0.20944) are absorbing with value 0 in \
     planning; neither the paper nor its code does this. The study is reported with it \
     (`cart-pole`) and without it (`cart-pole-no-termination`).",
    "Policy improvement uses the raw support values, not standardised ones (docs/derivations.md §6.4); the \
     reference code's scale slip (standardised values in the improvement step) is not copied.",
    "The reward is the normalised Gaussian exp(−‖s − goal‖²/(2σ_R²)) as in the reference code, \
     not the paper's form with a 1/√(2πσ_R) prefactor.",
    "Transition GPs: one start from the reference initialisation (κ = 0.5, w = 0.5·N(0,1)/√(M−1), \
     l = 1, on the raw outputs), argmin's L-BFGS with a More–Thuente line search up to 1000 \
     iterations, where the reference makes one GPy optimize() call (scipy's L-BFGS-B). Fitting \
     on standardised outputs is an option (off): on 25 mountain-car seeds it left fleet at 19/25 \
     successes (18/25 without) but dropped single from 19/25 to 13/25.",
    "The L-BFGS first step is scaled by 1/‖g₀‖ as scipy's L-BFGS-B does (without it the value \
     GP fit jumped to the length-scale bound).",
    "Value-GP refits: every refit starts from c² = 1, λ = 1 as in the reference; fwpi's warm \
     start from the previous iteration's hyperparameters is an option, off by default (it kept \
     ARD length scales stuck at the bound the first fit ran to). Experiments that turn it on are \
     listed below.",
    "Seeds are our own, 0..N−1, with one ChaCha8 stream per run drawn in the order support \
     points, batches (member by member), model initialisations, rollout start; the paper's \
     seeds and numpy streams are not reproduced.",
];

/// The success rate the paper reports for target type `t` on `benchmark`, if it reports one.
pub fn paper_success(benchmark: BenchmarkName, t: TargetType) -> Option<f64> {
    PAPER_SUCCESS
        .iter()
        .find(|(name, _)| *name == benchmark)
        .and_then(|(_, rates)| rates.iter().find(|(k, _)| *k == t).map(|(_, r)| *r))
}
