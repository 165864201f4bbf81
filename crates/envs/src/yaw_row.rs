//! A row of N turbines along the wind whose first N − 1 yaws are controlled, on the Gaussian
//! wake model ([`WakeRow`]).

use crate::env::{Bounds, Env, RewardSpec, StateDim, Termination, clip, uniform};
use crate::error::{EnvError, Result, check_action, check_state, require};
use crate::wake::{PowerCurve, Turbine, WakeParams, WakeRow};
use gprl::OutputKind;
use serde::{Deserialize, Serialize};

/// Parameters of a [`YawRow`]: the turbines' generator efficiencies (their number is the row's
/// length), the spacing, the site and the yaw steps of the action grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawRowConfig {
    /// Generator efficiency of each turbine, upstream first, each in (0, 1]; the row has
    /// `efficiencies.len()` turbines, from [`YawRow::MIN_TURBINES`] to [`YawRow::MAX_TURBINES`].
    pub efficiencies: Vec<f64>,
    /// Distance between neighbouring turbines along the wind (m), > 0.
    #[serde(default = "default_spacing")]
    pub spacing: f64,
    /// Site and wake constants: wind speed, turbulence intensity, shear, …
    #[serde(default)]
    pub wake: WakeParams,
    /// The turbines' power/thrust table (NREL 5-MW by default).
    #[serde(default = "PowerCurve::nrel_5mw")]
    pub power_curve: PowerCurve,
    /// The yaw changes (degrees) one controlled turbine may make in a step; the action grid is
    /// their (N − 1)-fold product. Distinct, finite, within ±[`YawRow::MAX_YAW_DEG`].
    #[serde(default = "default_yaw_steps")]
    pub yaw_steps: Vec<f64>,
}

fn default_spacing() -> f64 {
    500.0
}

fn default_yaw_steps() -> Vec<f64> {
    vec![-1.0, 0.0, 1.0]
}

impl YawRowConfig {
    /// A row of `turbines` turbines with efficiency 1 on the paper's site (500 m spacing,
    /// 6 m/s, TI 0.1, shear 0.12, NREL 5-MW) and yaw steps {−1, 0, 1}°.
    pub fn new(turbines: usize) -> Self {
        Self::with_efficiencies(vec![1.0; turbines])
    }

    /// The paper's site with the given efficiencies (upstream first).
    pub fn with_efficiencies(efficiencies: Vec<f64>) -> Self {
        Self {
            efficiencies,
            spacing: default_spacing(),
            wake: WakeParams::default(),
            power_curve: PowerCurve::nrel_5mw(),
            yaw_steps: default_yaw_steps(),
        }
    }
}

/// N turbines on a line parallel to the wind, turbine i (1 upstream) at x = (i − 1) · spacing,
/// y = 0, whose first N − 1 yaws are controlled; the last turbine faces the wind (yaw 0), which is optimal for it:
/// its wake reaches no rotor, so turning it only costs its own power.
///
/// State `(yaw_1/45°, …, yaw_{N−1}/45°, (P − P_zero) / (N · 5 kW))`, turbine 1 upstream: the
/// controlled yaws, and the row's total power P measured from its power at zero yaw, P_zero
/// ("current practice"), in units of 5 kW per turbine. An action is one yaw change (degrees)
/// per controlled turbine from [`YawRowConfig::yaw_steps`] ({−1, 0, 1} by default), added to the
/// yaws in degrees, which are then clipped to ±45°; the next power is the wake model's total
/// power at the new yaws. The input power entry does not enter the dynamics (it is not a model
/// input; the model predicts the next power itself). No state is terminal.
///
/// The power entry is measured from P_zero because the transition GPs have a zero prior mean:
/// a total power of 60–140 units would be an offset the power model must carry in its signal
/// variance (measured on the 4- and 5-turbine rows, seeds 100–107: the fleet target's median
/// share of the optimal gain 0.81 and 0.45 with the total power, 0.99 and 0.70 with the power
/// above P_zero; `docs/wind-model.md §8`). The unit grows with the row so that the entry stays
/// O(1–30) whatever N: the optimal gain is 2.1 units at N = 2 and 27 at N = 8. In data units
/// ([`YawRow::power_offset_w`]) it is the total power in watts.
///
/// The reward is a Gaussian on the power entry whose goal is the row's *unwaked* power P_free
/// (every turbine in the free stream at zero yaw: Σ_i η_i · 705 kW, a strict upper bound of any
/// power the row can make) and whose width is the wake loss at zero yaw, P_free − P_zero: more
/// power is always more reward, the reward at zero yaw is e^(−1/2) of its peak, every power
/// above P_zero lies within one width of the goal (so that a model's uncertainty lowers the
/// expected reward rather than raising it), and neither depends on knowing the optimum.
///
/// With two turbines this is the two-turbine row of [`crate::TurbineRow`] with its downstream
/// yaw held at 0 (its power unit too, 10 kW), apart from the power's origin and the reward.
///
/// ```
/// use envs::{Env, YawRow, YawRowConfig};
/// let row = YawRow::new(YawRowConfig::new(3))?;
/// assert_eq!((row.turbines(), row.state_dim(), row.actions().len()), (3, 3, 9));
/// let start = row.zero_yaw_state();                 // what `reset` returns: it draws nothing
/// let next = row.step(&start, &[1.0, -1.0])?;     // turbine 1 to 1°, turbine 2 to −1°
/// assert_eq!(&next[..2], &[1.0 / 45.0, -1.0 / 45.0]);
/// let watts = next[2] * row.power_unit_w() + row.power_offset_w();
/// assert!((watts - row.total_power_w(&[1.0, -1.0])?).abs() < 1e-6);
/// assert_eq!(start[2], 0.0); // the power at zero yaw is the origin
/// # Ok::<(), envs::EnvError>(())
/// ```
#[derive(Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "YawRowConfig", into = "YawRowConfig")]
pub struct YawRow {
    config: YawRowConfig,
    row: WakeRow,
    /// Power at zero yaw (W): the origin of the state's power entry.
    zero_power_w: f64,
    /// The unwaked power Σ_i η_i P_single in state units.
    free_power: f64,
}

impl std::fmt::Debug for YawRow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("YawRow")
            .field("efficiencies", &self.config.efficiencies)
            .field("spacing", &self.config.spacing)
            .field("wind_speed", &self.config.wake.wind_speed)
            .field(
                "turbulence_intensity",
                &self.config.wake.turbulence_intensity,
            )
            .field("shear", &self.config.wake.shear)
            .field("yaw_steps", &self.config.yaw_steps)
            .finish_non_exhaustive()
    }
}

impl TryFrom<YawRowConfig> for YawRow {
    type Error = EnvError;
    fn try_from(c: YawRowConfig) -> Result<Self> {
        YawRow::new(c)
    }
}

impl From<YawRow> for YawRowConfig {
    fn from(r: YawRow) -> Self {
        r.config
    }
}

impl YawRow {
    /// Fewest turbines in a row.
    pub const MIN_TURBINES: usize = 2;
    /// Most turbines in a row.
    pub const MAX_TURBINES: usize = 8;
    /// Yaw limit (degrees); the state's yaws are `yaw / MAX_YAW_DEG`.
    pub const MAX_YAW_DEG: f64 = 45.0;
    /// The power unit per turbine (W): the state's power is in units of N × 5 kW.
    pub const POWER_UNIT_PER_TURBINE_W: f64 = 5e3;
    /// Half-width of the sampling box of the normalised yaws (as [`crate::TurbineRow`]'s).
    pub const SAMPLING_YAW: f64 = 0.975;
    /// The low end of the power entry's sampling box, as a share of the power at zero yaw below
    /// it (its high end is the unwaked power).
    pub const POWER_BOX_LOW: f64 = 0.5;

    /// A row from its parameters. Errors for a number of turbines outside 2…8, an efficiency
    /// outside (0, 1], a spacing ≤ 0, yaw steps that are empty, repeated, not finite or beyond
    /// ±45°, or invalid [`WakeParams`].
    pub fn new(config: YawRowConfig) -> Result<Self> {
        let n = config.efficiencies.len();
        if !(Self::MIN_TURBINES..=Self::MAX_TURBINES).contains(&n) {
            return Err(EnvError::InvalidParameter {
                name: "number of turbines (efficiencies)".into(),
                value: n as f64,
                requirement: "a yaw row has 2 to 8 turbines",
            });
        }
        for (i, &eta) in config.efficiencies.iter().enumerate() {
            require(
                eta > 0.0 && eta <= 1.0,
                &format!("efficiencies[{i}]"),
                eta,
                "must be in (0, 1]",
            )?;
        }
        require(
            config.spacing > 0.0,
            "spacing",
            config.spacing,
            "must be finite and > 0",
        )?;
        if config.yaw_steps.is_empty() {
            return Err(EnvError::InvalidParameter {
                name: "yaw_steps".into(),
                value: 0.0,
                requirement: "needs at least one yaw step",
            });
        }
        for (i, &s) in config.yaw_steps.iter().enumerate() {
            require(
                s.abs() <= Self::MAX_YAW_DEG,
                &format!("yaw_steps[{i}]"),
                s,
                "must be finite and within ±45 degrees",
            )?;
            if config.yaw_steps[..i].contains(&s) {
                return Err(EnvError::InvalidParameter {
                    name: format!("yaw_steps[{i}]"),
                    value: s,
                    requirement: "the yaw steps must be distinct",
                });
            }
        }
        let turbines = config
            .efficiencies
            .iter()
            .enumerate()
            .map(|(i, &efficiency)| Turbine {
                x: i as f64 * config.spacing,
                y: 0.0,
                efficiency,
            })
            .collect();
        let row = WakeRow::new(config.wake, config.power_curve.clone(), turbines)?;
        let unit = n as f64 * Self::POWER_UNIT_PER_TURBINE_W;
        let zero = row.powers(&vec![0.0; n])?;
        let zero_power_w = row.total_power(&vec![0.0; n])?;
        // The first turbine is unwaked: its power per unit efficiency is every turbine's in the
        // free stream.
        let single = zero[0] / config.efficiencies[0];
        let free_w: f64 = config.efficiencies.iter().map(|eta| eta * single).sum();
        Ok(Self {
            config,
            row,
            zero_power_w,
            free_power: (free_w - zero_power_w) / unit,
        })
    }

    /// The parameters.
    pub fn config(&self) -> &YawRowConfig {
        &self.config
    }

    /// The wake model of the row.
    pub fn row(&self) -> &WakeRow {
        &self.row
    }

    /// Number of turbines N.
    pub fn turbines(&self) -> usize {
        self.config.efficiencies.len()
    }

    /// Number of controlled yaws, N − 1.
    pub fn controlled(&self) -> usize {
        self.turbines() - 1
    }

    /// The unit of the state's power entry (W): N × 5 kW.
    pub fn power_unit_w(&self) -> f64 {
        self.turbines() as f64 * Self::POWER_UNIT_PER_TURBINE_W
    }

    /// The row's total power (W) with the controlled turbines at `yaws_deg` (degrees, one per
    /// controlled turbine, upstream first, each in (−90°, 90°)) and the last turbine at 0°.
    pub fn total_power_w(&self, yaws_deg: &[f64]) -> Result<f64> {
        let k = self.controlled();
        if yaws_deg.len() != k {
            return Err(EnvError::YawCount {
                expected: k,
                got: yaws_deg.len(),
            });
        }
        let mut all = [0.0; Self::MAX_TURBINES];
        all[..k].copy_from_slice(yaws_deg);
        self.row.total_power(&all[..=k])
    }

    /// "Current practice": the total power (W) with every turbine facing the wind, the start
    /// state of every rollout and the origin of the state's power entry.
    pub fn zero_yaw_power_w(&self) -> f64 {
        self.zero_power_w
    }

    /// The offset of the state's power entry (W): the state holds (P − offset) / unit, the
    /// offset being the power at zero yaw.
    pub fn power_offset_w(&self) -> f64 {
        self.zero_power_w
    }

    /// A total power (W) as the state's power entry, (P − P_zero) / unit.
    pub fn power_entry(&self, power_w: f64) -> f64 {
        (power_w - self.zero_power_w) / self.power_unit_w()
    }

    /// The state with every yaw 0 (its power entry 0): the start of every rollout.
    pub fn zero_yaw_state(&self) -> Vec<f64> {
        vec![0.0; self.turbines()]
    }

    /// The row's unwaked power (W): every turbine in the free stream at zero yaw, Σ_i η_i ·
    /// P_single; no yaws reach it.
    pub fn unwaked_power_w(&self) -> f64 {
        self.free_power * self.power_unit_w() + self.zero_power_w
    }

    /// The state at controlled yaws in degrees: the normalised yaws and the power.
    pub fn state_at(&self, yaws_deg: &[f64]) -> Result<Vec<f64>> {
        let p = self.total_power_w(yaws_deg)?;
        let mut state: Vec<f64> = yaws_deg.iter().map(|y| y / Self::MAX_YAW_DEG).collect();
        state.push(self.power_entry(p));
        Ok(state)
    }

    fn in_grid(&self, action: &[f64]) -> bool {
        action.iter().all(|a| self.config.yaw_steps.contains(a))
    }
}

impl Env for YawRow {
    fn name(&self) -> &str {
        "yaw-row"
    }

    /// `yaw_1` … `yaw_{N−1}` (model inputs, predicted as changes), then `power` (not an input,
    /// predicted as its next value).
    fn state_dims(&self) -> Vec<StateDim> {
        let mut dims: Vec<StateDim> = (1..=self.controlled())
            .map(|i| StateDim::new(&format!("yaw_{i}"), true, OutputKind::Delta))
            .collect();
        dims.push(StateDim::new("power", false, OutputKind::Absolute));
        dims
    }

    fn state_dim(&self) -> usize {
        self.turbines()
    }

    /// Turn i moves yaw i by its degrees: yaw_i + turn_i / [`YawRow::MAX_YAW_DEG`] before the
    /// ±45° clip. The row's power is a function of the yaws the turns command, so its model
    /// takes the N − 1 commanded yaws instead of 2(N − 1) yaws and turns.
    fn increments(&self) -> Vec<gprl::Increment> {
        (0..self.controlled())
            .map(|i| gprl::Increment {
                state: i,
                action: i,
                factor: 1.0 / Self::MAX_YAW_DEG,
                offset: 0.0,
            })
            .collect()
    }

    fn action_dim(&self) -> usize {
        self.controlled()
    }

    /// Every (N − 1)-tuple of yaw steps in row-major order, the first turbine's step varying
    /// slowest: for {−1, 0, 1} and N = 3, (−1,−1), (−1,0), (−1,1), (0,−1), …, (1,1).
    fn actions(&self) -> Vec<Vec<f64>> {
        let steps = &self.config.yaw_steps;
        let mut grid: Vec<Vec<f64>> = vec![Vec::new()];
        for _ in 0..self.controlled() {
            grid = grid
                .into_iter()
                .flat_map(|prefix| {
                    steps.iter().map(move |&s| {
                        let mut a = prefix.clone();
                        a.push(s);
                        a
                    })
                })
                .collect();
        }
        grid
    }

    /// Yaws in ±0.975 (normalised); the power entry from half the power at zero yaw below it
    /// to the unwaked power (not drawn but computed, see [`Env::sample_state`]).
    fn sampling_bounds(&self) -> Bounds {
        let mut b = vec![(-Self::SAMPLING_YAW, Self::SAMPLING_YAW); self.controlled()];
        b.push((
            -Self::POWER_BOX_LOW * self.zero_power_w / self.power_unit_w(),
            self.free_power,
        ));
        b
    }

    /// The sampling box.
    fn support_bounds(&self) -> Bounds {
        self.sampling_bounds()
    }

    /// Yaws in ±1 (±45°); the power entry at least −P_zero / unit (a total power ≥ 0).
    fn state_bounds(&self) -> Option<Bounds> {
        let mut b = vec![(-1.0, 1.0); self.controlled()];
        b.push((self.power_entry(0.0), f64::INFINITY));
        Some(b)
    }

    fn step(&self, state: &[f64], action: &[f64]) -> Result<Vec<f64>> {
        let k = self.controlled();
        check_state(self.name(), state, k + 1)?;
        check_action(self.name(), action, k)?;
        if !self.in_grid(action) {
            return Err(EnvError::ActionNotInGrid {
                env: self.name().to_string(),
                action: action.to_vec(),
                allowed: format!(
                    "{k} yaw steps (degrees), each one of {:?}",
                    self.config.yaw_steps
                ),
            });
        }
        let yaws: Vec<f64> = state[..k]
            .iter()
            .zip(action)
            .map(|(s, a)| {
                clip(
                    s * Self::MAX_YAW_DEG + a,
                    -Self::MAX_YAW_DEG,
                    Self::MAX_YAW_DEG,
                )
            })
            .collect();
        self.state_at(&yaws)
    }

    /// Every yaw 0 with its power ([`YawRow::zero_yaw_state`]); draws nothing.
    fn reset(&self, _rng: &mut dyn rand::Rng) -> Vec<f64> {
        self.zero_yaw_state()
    }

    fn is_terminal(&self, _state: &[f64]) -> bool {
        false
    }

    fn termination(&self) -> Termination {
        Termination::Never
    }

    /// Power, goal the unwaked power, width the wake loss at zero yaw (state units; both
    /// (P_free − P_zero) / unit).
    fn reward(&self) -> RewardSpec {
        RewardSpec {
            dims: vec![self.controlled()],
            goal: vec![self.free_power],
            sigma: vec![self.free_power],
        }
    }

    fn max_steps(&self) -> usize {
        50
    }

    /// N − 1 draws (see [`uniform`]): the normalised yaws upstream first, each uniform in
    /// ±0.975; the power entry is the wake model's power at those yaws.
    fn sample_state(&self, rng: &mut dyn rand::Rng) -> Vec<f64> {
        let yaws: Vec<f64> = (0..self.controlled())
            .map(|_| uniform(rng, -Self::SAMPLING_YAW, Self::SAMPLING_YAW))
            .collect();
        let degrees: Vec<f64> = yaws.iter().map(|y| y * Self::MAX_YAW_DEG).collect();
        let p = self
            .total_power_w(&degrees)
            .expect("yaws within ±45° are valid");
        let mut s = yaws;
        s.push(self.power_entry(p));
        s
    }
}
