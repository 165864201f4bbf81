//! Gym's cart-pole with explicit Euler integration and a member-specific pole mass.

use crate::env::{Bounds, Env, RewardSpec, StateDim, Termination, uniform};
use crate::error::{EnvError, Result, check_action, check_state, require};
use gprl::OutputKind;
use serde::{Deserialize, Serialize};

/// Cart-pole (Barto et al. 1983, gym's `CartPole`) with explicit Euler steps.
///
/// State `(x, ẋ, θ, θ̇)`. With `F = 10·a`, `m_tot = 1 + m_p`, `ml = 0.5·m_p`:
///
/// ```text
/// temp = (F + ml·θ̇²·sin θ) / m_tot
/// θ̈    = (g sin θ − cos θ·temp) / (0.5·(4/3 − m_p cos²θ / m_tot))
/// ẍ    = temp − ml·θ̈·cos θ / m_tot
/// x += τẋ,  ẋ += τẍ,  θ += τθ̇,  θ̇ += τθ̈        (τ = 0.02, all from the old state)
/// ```
///
/// The pole mass enters every term (fwpi's deviation from the reference code, which changed
/// it after gym had computed `m_tot` and `ml`). Actions must be exactly −1 or +1. Terminal:
/// `|x| > 2.4` or `|θ| > 12°`; for planning those states are absorbing with value 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CartPole {
    /// Pole mass (kg; gym's default and the paper's target: 0.1). Must be finite and ≥ 0;
    /// [`Env::step`] reports an invalid mass as an error.
    pub pole_mass: f64,
}

impl Default for CartPole {
    fn default() -> Self {
        Self {
            pole_mass: Self::TARGET_POLE_MASS,
        }
    }
}

impl CartPole {
    /// Gravity (m/s²).
    pub const GRAVITY: f64 = 9.8;
    /// Cart mass (kg).
    pub const CART_MASS: f64 = 1.0;
    /// Half the pole length (m).
    pub const HALF_POLE_LENGTH: f64 = 0.5;
    /// Force magnitude (N): the force is `FORCE_MAG · a` for `a ∈ {−1, +1}`.
    pub const FORCE_MAG: f64 = 10.0;
    /// Integration step (s).
    pub const TAU: f64 = 0.02;
    /// The cart leaves the track beyond `|x| > X_THRESHOLD`.
    pub const X_THRESHOLD: f64 = 2.4;
    /// The pole has fallen beyond `|θ| > THETA_THRESHOLD` = 12° (gym's `12 * 2 * pi / 360`).
    pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
    /// The target's pole mass in the paper's fleet.
    pub const TARGET_POLE_MASS: f64 = 0.1;

    /// A cart-pole with the given pole mass; errors for a negative or non-finite mass.
    pub fn new(pole_mass: f64) -> Result<Self> {
        let env = Self { pole_mass };
        env.validate()?;
        Ok(env)
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<()> {
        require(
            self.pole_mass >= 0.0,
            "pole_mass",
            self.pole_mass,
            "must be finite and >= 0",
        )
    }
}

impl Env for CartPole {
    fn name(&self) -> &str {
        "cart-pole"
    }

    fn state_dims(&self) -> Vec<StateDim> {
        ["x", "x_dot", "theta", "theta_dot"]
            .iter()
            .map(|n| StateDim::new(n, true, OutputKind::Delta))
            .collect()
    }

    fn state_dim(&self) -> usize {
        4
    }

    fn action_dim(&self) -> usize {
        1
    }

    fn actions(&self) -> Vec<Vec<f64>> {
        vec![vec![-1.0], vec![1.0]]
    }

    /// The reference code's small box: x ∈ ±0.15, ẋ ∈ ±2, θ ∈ ±0.209, θ̇ ∈ ±2.
    fn sampling_bounds(&self) -> Bounds {
        vec![(-0.15, 0.15), (-2.0, 2.0), (-0.209, 0.209), (-2.0, 2.0)]
    }

    /// The paper's ranges, reaching the failure region: x ∈ ±4.8, ẋ ∈ ±2, θ ∈ ±0.42, θ̇ ∈ ±2.
    fn support_bounds(&self) -> Bounds {
        vec![(-4.8, 4.8), (-2.0, 2.0), (-0.42, 0.42), (-2.0, 2.0)]
    }

    /// Cart-pole does not clip its state.
    fn state_bounds(&self) -> Option<Bounds> {
        None
    }

    fn step(&self, state: &[f64], action: &[f64]) -> Result<Vec<f64>> {
        self.validate()?;
        check_state(self.name(), state, 4)?;
        check_action(self.name(), action, 1)?;
        let a = action[0];
        if a != -1.0 && a != 1.0 {
            return Err(EnvError::ActionNotInGrid {
                env: self.name().to_string(),
                action: action.to_vec(),
                allowed: "[-1] or [1]".to_string(),
            });
        }
        let force = Self::FORCE_MAG * a;
        let (x, x_dot, theta, theta_dot) = (state[0], state[1], state[2], state[3]);
        let total_mass = Self::CART_MASS + self.pole_mass;
        let polemass_length = self.pole_mass * Self::HALF_POLE_LENGTH;
        // Same operation order as gym's Python (`a * b**2 * c` is `(a * b²) * c`).
        let (sin, cos) = theta.sin_cos();
        let temp = (force + polemass_length * (theta_dot * theta_dot) * sin) / total_mass;
        let theta_acc = (Self::GRAVITY * sin - cos * temp)
            / (Self::HALF_POLE_LENGTH * (4.0 / 3.0 - self.pole_mass * (cos * cos) / total_mass));
        let x_acc = temp - polemass_length * theta_acc * cos / total_mass;
        Ok(vec![
            x + Self::TAU * x_dot,
            x_dot + Self::TAU * x_acc,
            theta + Self::TAU * theta_dot,
            theta_dot + Self::TAU * theta_acc,
        ])
    }

    /// `U(−0.05, 0.05)⁴`: four draws (see [`uniform`]) in state order.
    fn reset(&self, rng: &mut dyn rand::Rng) -> Vec<f64> {
        (0..4).map(|_| uniform(rng, -0.05, 0.05)).collect()
    }

    fn is_terminal(&self, state: &[f64]) -> bool {
        state.len() == 4
            && (state[0].abs() > Self::X_THRESHOLD || state[2].abs() > Self::THETA_THRESHOLD)
    }

    fn termination(&self) -> Termination {
        Termination::Absorbing { value: 0.0 }
    }

    /// x and θ, goal (0, 0), σ_R = 0.2 for both.
    fn reward(&self) -> RewardSpec {
        RewardSpec {
            dims: vec![0, 2],
            goal: vec![0.0, 0.0],
            sigma: vec![0.2, 0.2],
        }
    }

    fn max_steps(&self) -> usize {
        200
    }
}
