//! Gym's continuous mountain car, in the observation `(x, v/0.07)`.

use crate::env::{Bounds, Env, RewardSpec, StateDim, Termination, clip, uniform};
use crate::error::{Result, check_action, check_state, require};
use gprl::OutputKind;
use serde::{Deserialize, Serialize};

/// Gym's `Continuous_MountainCar` with a member-specific engine power.
///
/// State (observation): `(x, v / 0.07)`. One step, with `v` recovered as `0.07 · s[1]`:
///
/// ```text
/// force = clip(a, −1, 1)
/// v ← clip(v + force·power − 0.0025·cos(3x), −0.07, 0.07)
/// x ← clip(x + v, −1.2, 0.6);   if x = −1.2 and v < 0 then v ← 0
/// ```
///
/// Any finite action is accepted and clipped to [−1, 1], as in gym; the planner's grid is
/// `linspace(−1, 1, 21)`. A state is terminal when `x ≥ 0.45` and `v ≥ 0`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MountainCar {
    /// Engine power (gym's default and the paper's target: 1.5e−3). Must be finite and ≥ 0;
    /// [`Env::step`] reports an invalid power as an error.
    pub power: f64,
}

impl Default for MountainCar {
    fn default() -> Self {
        Self {
            power: Self::TARGET_POWER,
        }
    }
}

impl MountainCar {
    /// The speed limit; the observation's second entry is `v / MAX_SPEED`.
    pub const MAX_SPEED: f64 = 0.07;
    /// The left wall.
    pub const MIN_POSITION: f64 = -1.2;
    /// The right end of the track.
    pub const MAX_POSITION: f64 = 0.6;
    /// The goal position (terminal when reached with non-negative velocity).
    pub const GOAL_POSITION: f64 = 0.45;
    /// The target's power in the paper's fleet.
    pub const TARGET_POWER: f64 = 1.5e-3;

    /// A mountain car with the given power; errors for a negative or non-finite power.
    pub fn new(power: f64) -> Result<Self> {
        let car = Self { power };
        car.validate()?;
        Ok(car)
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<()> {
        require(
            self.power >= 0.0,
            "power",
            self.power,
            "must be finite and >= 0",
        )
    }
}

impl Env for MountainCar {
    fn name(&self) -> &str {
        "mountain-car"
    }

    fn state_dims(&self) -> Vec<StateDim> {
        vec![
            StateDim::new("position", true, OutputKind::Delta),
            StateDim::new("velocity", true, OutputKind::Delta),
        ]
    }

    fn state_dim(&self) -> usize {
        2
    }

    fn action_dim(&self) -> usize {
        1
    }

    /// Any force: [`Env::step`] clips it to [−1, 1].
    fn continuous_actions(&self) -> bool {
        true
    }

    /// `linspace(−1, 1, 21)` computed as numpy does: `i·0.1 + (−1)` for i = 0..20, the last
    /// entry exactly 1 (so the middle entry is exactly 0).
    fn actions(&self) -> Vec<Vec<f64>> {
        (0..=20)
            .map(|i| vec![if i == 20 { 1.0 } else { i as f64 * 0.1 + -1.0 }])
            .collect()
    }

    fn sampling_bounds(&self) -> Bounds {
        vec![(-1.1, 0.55), (-1.0, 1.0)]
    }

    fn support_bounds(&self) -> Bounds {
        self.sampling_bounds()
    }

    fn state_bounds(&self) -> Option<Bounds> {
        Some(vec![(Self::MIN_POSITION, Self::MAX_POSITION), (-1.0, 1.0)])
    }

    fn step(&self, state: &[f64], action: &[f64]) -> Result<Vec<f64>> {
        self.validate()?;
        check_state(self.name(), state, 2)?;
        check_action(self.name(), action, 1)?;
        let force = clip(action[0], -1.0, 1.0);
        let mut x = state[0];
        let mut v = state[1] * Self::MAX_SPEED;
        v += force * self.power - 0.0025 * (3.0 * x).cos();
        v = clip(v, -Self::MAX_SPEED, Self::MAX_SPEED);
        x += v;
        x = clip(x, Self::MIN_POSITION, Self::MAX_POSITION);
        if x == Self::MIN_POSITION && v < 0.0 {
            v = 0.0;
        }
        Ok(vec![x, v / Self::MAX_SPEED])
    }

    /// `x ~ U(−0.6, −0.4)` (one draw, see [`uniform`]), `v = 0`.
    fn reset(&self, rng: &mut dyn rand::Rng) -> Vec<f64> {
        vec![uniform(rng, -0.6, -0.4), 0.0]
    }

    fn is_terminal(&self, state: &[f64]) -> bool {
        state.len() == 2 && state[0] >= Self::GOAL_POSITION && state[1] >= 0.0
    }

    fn termination(&self) -> Termination {
        Termination::Goal
    }

    fn reward(&self) -> RewardSpec {
        RewardSpec {
            dims: vec![0, 1],
            goal: vec![Self::GOAL_POSITION, 0.0],
            sigma: vec![0.05, 0.05],
        }
    }

    fn max_steps(&self) -> usize {
        200
    }
}
