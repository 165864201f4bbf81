//! A row of two turbines whose yaws are controlled, on the Gaussian wake model ([`WakeRow`]).

use crate::env::{Bounds, Env, RewardSpec, StateDim, Termination, clip, uniform};
use crate::error::{EnvError, Result, check_action, check_state, require};
use crate::wake::{PowerCurve, Turbine, TurbineOutput, WakeParams, WakeRow};
use gprl::OutputKind;
use serde::{Deserialize, Serialize};

/// A pair of yaws of a [`TurbineRow`] with the row's total power there.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct YawSetting {
    /// Upstream yaw (degrees).
    pub yaw_up_deg: f64,
    /// Downstream yaw (degrees).
    pub yaw_down_deg: f64,
    /// Total power of the row at these yaws (W).
    pub power_w: f64,
}

/// Parameters of a [`TurbineRow`]. The defaults are the paper's target row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TurbineRowConfig {
    /// Generator efficiency of the downstream turbine, in (0, 1].
    pub downstream_efficiency: f64,
    /// Generator efficiency of the upstream turbine, in (0, 1] (1 in every row of the paper).
    pub upstream_efficiency: f64,
    /// Distance between the turbines along the wind (m), > 0.
    pub spacing: f64,
    /// Site and wake constants: wind speed, turbulence intensity, shear, …
    pub wake: WakeParams,
    /// The turbines' power/thrust table (NREL 5-MW by default).
    pub power_curve: PowerCurve,
}

impl Default for TurbineRowConfig {
    fn default() -> Self {
        Self {
            downstream_efficiency: 1.0,
            upstream_efficiency: 1.0,
            spacing: 500.0,
            wake: WakeParams::default(),
            power_curve: PowerCurve::nrel_5mw(),
        }
    }
}

/// Two turbines on a line parallel to the wind, the upstream one at x = 0, the downstream one
/// at x = `spacing`, both at y = 0.
///
/// State `(yaw_up/45°, yaw_down/45°, total power / 10 kW)`. An action `(Δ_up, Δ_down)` in
/// degrees, from the grid {−1, 0, 1}², is added to the yaws in degrees, which are then clipped
/// to ±45°; the next power is the wake model's total power at the new yaws. The input power
/// entry does not enter the dynamics (it is not a model input; the model predicts the next
/// power itself). No state is terminal.
///
/// Build one with [`TurbineRow::new`] (defaults but the downstream efficiency) or
/// [`TurbineRow::from_config`]; the yaw-independent parts of the wake model are precomputed.
/// Serialises as its [`TurbineRowConfig`]; its `Debug` output lists the main parameters only
/// (not the power/thrust table).
#[derive(Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TurbineRowConfig", into = "TurbineRowConfig")]
pub struct TurbineRow {
    config: TurbineRowConfig,
    row: WakeRow,
    /// Power at yaws (0, 0) in state units.
    reset_power: f64,
}

impl std::fmt::Debug for TurbineRow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TurbineRow")
            .field("downstream_efficiency", &self.config.downstream_efficiency)
            .field("upstream_efficiency", &self.config.upstream_efficiency)
            .field("spacing", &self.config.spacing)
            .field("wind_speed", &self.config.wake.wind_speed)
            .field(
                "turbulence_intensity",
                &self.config.wake.turbulence_intensity,
            )
            .field("shear", &self.config.wake.shear)
            .finish_non_exhaustive()
    }
}

impl TryFrom<TurbineRowConfig> for TurbineRow {
    type Error = EnvError;
    fn try_from(c: TurbineRowConfig) -> Result<Self> {
        TurbineRow::from_config(c)
    }
}

impl From<TurbineRow> for TurbineRowConfig {
    fn from(t: TurbineRow) -> Self {
        t.config
    }
}

impl Default for TurbineRow {
    fn default() -> Self {
        Self::from_config(TurbineRowConfig::default()).expect("the default row is valid")
    }
}

impl TurbineRow {
    /// Yaw limit (degrees); the state's yaws are `yaw / MAX_YAW_DEG`.
    pub const MAX_YAW_DEG: f64 = 45.0;
    /// Unit of the state's power entry (W): 10 kW.
    pub const POWER_UNIT_W: f64 = 1e4;
    /// Half-width of the sampling box of the normalised yaws.
    pub const SAMPLING_YAW: f64 = 0.975;

    /// The paper's row (500 m, 6 m/s, TI 0.1, shear 0.12, NREL 5-MW) with the given
    /// downstream efficiency.
    pub fn new(downstream_efficiency: f64) -> Result<Self> {
        Self::from_config(TurbineRowConfig {
            downstream_efficiency,
            ..Default::default()
        })
    }

    /// A row from its parameters. Errors for an efficiency outside (0, 1], a spacing ≤ 0 or
    /// invalid [`WakeParams`].
    pub fn from_config(config: TurbineRowConfig) -> Result<Self> {
        for (name, eta) in [
            ("downstream_efficiency", config.downstream_efficiency),
            ("upstream_efficiency", config.upstream_efficiency),
        ] {
            require(eta > 0.0 && eta <= 1.0, name, eta, "must be in (0, 1]")?;
        }
        require(
            config.spacing > 0.0,
            "spacing",
            config.spacing,
            "must be finite and > 0",
        )?;
        let turbines = vec![
            Turbine {
                x: 0.0,
                y: 0.0,
                efficiency: config.upstream_efficiency,
            },
            Turbine {
                x: config.spacing,
                y: 0.0,
                efficiency: config.downstream_efficiency,
            },
        ];
        let row = WakeRow::new(config.wake, config.power_curve.clone(), turbines)?;
        let reset_power = row.total_power(&[0.0, 0.0])? / Self::POWER_UNIT_W;
        Ok(Self {
            config,
            row,
            reset_power,
        })
    }

    /// The parameters.
    pub fn config(&self) -> &TurbineRowConfig {
        &self.config
    }

    /// The wake model of the row.
    pub fn row(&self) -> &WakeRow {
        &self.row
    }

    /// Generator efficiency of the downstream turbine.
    pub fn downstream_efficiency(&self) -> f64 {
        self.config.downstream_efficiency
    }

    /// Generator efficiency of the upstream turbine.
    pub fn upstream_efficiency(&self) -> f64 {
        self.config.upstream_efficiency
    }

    /// Turbine spacing (m).
    pub fn spacing(&self) -> f64 {
        self.config.spacing
    }

    /// Free-stream wind speed at hub height (m/s).
    pub fn wind_speed(&self) -> f64 {
        self.config.wake.wind_speed
    }

    /// Ambient turbulence intensity.
    pub fn turbulence_intensity(&self) -> f64 {
        self.config.wake.turbulence_intensity
    }

    /// Shear exponent.
    pub fn shear(&self) -> f64 {
        self.config.wake.shear
    }

    /// Total power (W) at yaws `(up, down)` in degrees.
    pub fn total_power_w(&self, yaw_up_deg: f64, yaw_down_deg: f64) -> Result<f64> {
        self.row.total_power(&[yaw_up_deg, yaw_down_deg])
    }

    /// Both turbines' operating points at yaws `(up, down)` in degrees.
    pub fn operating_points(
        &self,
        yaw_up_deg: f64,
        yaw_down_deg: f64,
    ) -> Result<[TurbineOutput; 2]> {
        let mut out = [TurbineOutput::default(); 2];
        self.row
            .evaluate_into(&[yaw_up_deg, yaw_down_deg], &mut out)?;
        Ok(out)
    }

    /// The state `(up/45, down/45, power/1e4)` at yaws in degrees.
    pub fn state_at(&self, yaw_up_deg: f64, yaw_down_deg: f64) -> Result<Vec<f64>> {
        let p = self.total_power_w(yaw_up_deg, yaw_down_deg)?;
        Ok(vec![
            yaw_up_deg / Self::MAX_YAW_DEG,
            yaw_down_deg / Self::MAX_YAW_DEG,
            p / Self::POWER_UNIT_W,
        ])
    }

    /// "Current practice": the row's total power (W) with both turbines facing the wind (yaws
    /// 0°, 0°), the start state of every rollout. 1 027 371.18 W for the paper's target row
    /// ([`TurbineRow::new`]`(1.0)`).
    pub fn current_practice_power_w(&self) -> f64 {
        self.total_power_w(0.0, 0.0).expect("yaws of 0° are valid")
    }

    /// The best yaws on the integer-degree grid [−45°, 45°]² (the yaws a rollout of ±1° steps
    /// from (0°, 0°) can reach) and the row's total power there (W).
    ///
    /// Scans the upstream yaw, then the downstream yaw, from −45° up; a setting replaces the
    /// best so far only if its power exceeds it by more than 1 µW, so of settings equal up to
    /// rounding (a row on the wind's axis is symmetric in each yaw) the first is returned. The
    /// paper's target row gives (−29°, 0°) and 1 047 887.98 W; (29°, 0°) has the same power.
    pub fn integer_yaw_optimum(&self) -> YawSetting {
        let limit = Self::MAX_YAW_DEG as i32;
        let mut best = YawSetting {
            yaw_up_deg: 0.0,
            yaw_down_deg: 0.0,
            power_w: f64::NEG_INFINITY,
        };
        for up in -limit..=limit {
            for down in -limit..=limit {
                let (up, down) = (f64::from(up), f64::from(down));
                let power_w = self
                    .total_power_w(up, down)
                    .expect("yaws within ±45° are valid");
                if power_w > best.power_w + 1e-6 {
                    best = YawSetting {
                        yaw_up_deg: up,
                        yaw_down_deg: down,
                        power_w,
                    };
                }
            }
        }
        best
    }

    fn in_grid(action: &[f64]) -> bool {
        action.iter().all(|&a| a == -1.0 || a == 0.0 || a == 1.0)
    }
}

impl Env for TurbineRow {
    fn name(&self) -> &str {
        "wind-farm"
    }

    fn state_dims(&self) -> Vec<StateDim> {
        vec![
            StateDim::new("yaw_up", true, OutputKind::Delta),
            StateDim::new("yaw_down", true, OutputKind::Delta),
            StateDim::new("power", false, OutputKind::Absolute),
        ]
    }

    fn state_dim(&self) -> usize {
        3
    }

    fn action_dim(&self) -> usize {
        2
    }

    /// The 9 pairs of {−1, 0, 1}² degrees in row-major order: (−1,−1), (−1,0), (−1,1),
    /// (0,−1), …, (1,1).
    fn actions(&self) -> Vec<Vec<f64>> {
        let steps = [-1.0, 0.0, 1.0];
        steps
            .iter()
            .flat_map(|&u| steps.iter().map(move |&d| vec![u, d]))
            .collect()
    }

    /// Yaws in ±0.975 (normalised); the power entry [50, 105] is not drawn but computed
    /// (see [`Env::sample_state`]).
    fn sampling_bounds(&self) -> Bounds {
        vec![
            (-Self::SAMPLING_YAW, Self::SAMPLING_YAW),
            (-Self::SAMPLING_YAW, Self::SAMPLING_YAW),
            (50.0, 105.0),
        ]
    }

    /// [−0.975, 0.975]² × [50, 105].
    fn support_bounds(&self) -> Bounds {
        self.sampling_bounds()
    }

    /// Yaws in ±1 (±45°); power in [0, ∞).
    fn state_bounds(&self) -> Option<Bounds> {
        Some(vec![(-1.0, 1.0), (-1.0, 1.0), (0.0, f64::INFINITY)])
    }

    fn step(&self, state: &[f64], action: &[f64]) -> Result<Vec<f64>> {
        check_state(self.name(), state, 3)?;
        check_action(self.name(), action, 2)?;
        if !Self::in_grid(action) {
            return Err(EnvError::ActionNotInGrid {
                env: self.name().to_string(),
                action: action.to_vec(),
                allowed: "pairs of -1, 0, 1 (degrees)".to_string(),
            });
        }
        let up = clip(
            state[0] * Self::MAX_YAW_DEG + action[0],
            -Self::MAX_YAW_DEG,
            Self::MAX_YAW_DEG,
        );
        let down = clip(
            state[1] * Self::MAX_YAW_DEG + action[1],
            -Self::MAX_YAW_DEG,
            Self::MAX_YAW_DEG,
        );
        self.state_at(up, down)
    }

    /// Yaws (0, 0) with their power; draws nothing.
    fn reset(&self, _rng: &mut dyn rand::Rng) -> Vec<f64> {
        vec![0.0, 0.0, self.reset_power]
    }

    fn is_terminal(&self, _state: &[f64]) -> bool {
        false
    }

    fn termination(&self) -> Termination {
        Termination::Never
    }

    /// Power, goal 107 (1.07 MW), σ_R = 5.
    fn reward(&self) -> RewardSpec {
        RewardSpec {
            dims: vec![2],
            goal: vec![107.0],
            sigma: vec![5.0],
        }
    }

    fn max_steps(&self) -> usize {
        50
    }

    /// Two draws (see [`uniform`]): the normalised upstream yaw, then the downstream yaw, each
    /// uniform in ±0.975; the power entry is the wake model's power at those yaws.
    fn sample_state(&self, rng: &mut dyn rand::Rng) -> Vec<f64> {
        let up = uniform(rng, -Self::SAMPLING_YAW, Self::SAMPLING_YAW);
        let down = uniform(rng, -Self::SAMPLING_YAW, Self::SAMPLING_YAW);
        let p = self
            .total_power_w(up * Self::MAX_YAW_DEG, down * Self::MAX_YAW_DEG)
            .expect("yaws within ±45° are valid");
        vec![up, down, p / Self::POWER_UNIT_W]
    }
}
