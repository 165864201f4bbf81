//! The constants of the site and the wake model, and the yaw-dependent geometry of one wake.

use super::deficit::Source;
use crate::error::{Result, require};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Constants of the wake model and the site. The defaults are those of `docs/wind-model.md §1`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WakeParams {
    /// Free-stream wind speed at hub height, U∞ (m/s).
    pub wind_speed: f64,
    /// Hub height H (m).
    pub hub_height: f64,
    /// Shear exponent of the power-law profile `U(z) = U∞ (z/H)^shear`.
    pub shear: f64,
    /// Ambient turbulence intensity TI.
    pub turbulence_intensity: f64,
    /// Air density ρ (kg/m³).
    pub air_density: f64,
    /// Rotor diameter D (m).
    pub rotor_diameter: f64,
    /// Yaw cosine-loss exponent pP of the power.
    pub yaw_power_exponent: f64,
    /// Wake growth slope in TI, k_a.
    pub ka: f64,
    /// Wake growth offset, k_b.
    pub kb: f64,
    /// Near-wake length parameter α.
    pub alpha: f64,
    /// Near-wake length parameter β.
    pub beta: f64,
}

impl Default for WakeParams {
    fn default() -> Self {
        Self {
            wind_speed: 6.0,
            hub_height: 90.0,
            shear: 0.12,
            turbulence_intensity: 0.1,
            air_density: 1.225,
            rotor_diameter: 126.0,
            yaw_power_exponent: 1.88,
            ka: 0.3,
            kb: 0.004,
            alpha: 0.58,
            beta: 0.077,
        }
    }
}

/// The yaw-dependent geometry of one turbine's wake (see [`WakeParams::wake_geometry`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WakeGeometry {
    /// Length of the near wake, `x0 − x_t` (m).
    pub near_wake_length: f64,
    /// Initial lateral width σy0 (m).
    pub sigma_y0: f64,
    /// Initial vertical width σz0 (m).
    pub sigma_z0: f64,
    /// Initial skew angle θ (rad), in the model's sign convention (`γ_m = −γ`).
    pub skew_angle: f64,
    /// Deflection at the start of the far wake, δ0 (m).
    pub initial_deflection: f64,
}

impl WakeParams {
    /// Checks that the parameters describe a valid site and model.
    pub fn validate(&self) -> Result<()> {
        require(
            self.wind_speed > 0.0,
            "wind_speed",
            self.wind_speed,
            "must be finite and > 0",
        )?;
        require(
            self.rotor_diameter > 0.0,
            "rotor_diameter",
            self.rotor_diameter,
            "must be finite and > 0",
        )?;
        require(
            self.hub_height > self.rotor_diameter / 2.0,
            "hub_height",
            self.hub_height,
            "must be finite and exceed the rotor radius",
        )?;
        require(
            self.shear.is_finite(),
            "shear",
            self.shear,
            "must be finite",
        )?;
        require(
            self.turbulence_intensity >= 0.0,
            "turbulence_intensity",
            self.turbulence_intensity,
            "must be finite and >= 0",
        )?;
        require(
            self.air_density > 0.0,
            "air_density",
            self.air_density,
            "must be finite and > 0",
        )?;
        require(
            self.yaw_power_exponent.is_finite(),
            "yaw_power_exponent",
            self.yaw_power_exponent,
            "must be finite",
        )?;
        require(self.ka >= 0.0, "ka", self.ka, "must be finite and >= 0")?;
        require(self.kb >= 0.0, "kb", self.kb, "must be finite and >= 0")?;
        let k = self.wake_growth();
        require(k > 0.0, "ka*TI + kb", k, "the wake growth rate must be > 0")?;
        require(
            self.alpha >= 0.0,
            "alpha",
            self.alpha,
            "must be finite and >= 0",
        )?;
        require(self.beta > 0.0, "beta", self.beta, "must be finite and > 0")?;
        Ok(())
    }

    /// The wake growth rate `k = k_a TI + k_b` (0.034 by default).
    pub fn wake_growth(&self) -> f64 {
        self.ka * self.turbulence_intensity + self.kb
    }

    /// The free-stream speed `U(z) = U∞ (z/H)^shear`.
    pub fn free_stream(&self, z: f64) -> f64 {
        self.wind_speed * (z / self.hub_height).powf(self.shear)
    }

    /// The wake geometry of a turbine with thrust coefficient `ct` (as used in the wake, i.e.
    /// in (0, 1]) and yaw `yaw_deg` degrees.
    pub fn wake_geometry(&self, ct: f64, yaw_deg: f64) -> WakeGeometry {
        let s = Source::new(self, 0.0, 0.0, ct, yaw_deg);
        WakeGeometry {
            near_wake_length: s.x0,
            sigma_y0: s.sigma_y0,
            sigma_z0: s.sigma_z0,
            skew_angle: s.theta,
            initial_deflection: s.delta0,
        }
    }

    /// `½ ρ π R²`.
    pub(super) fn power_constant(&self) -> f64 {
        let r = self.rotor_diameter / 2.0;
        0.5 * self.air_density * PI * r * r
    }
}
