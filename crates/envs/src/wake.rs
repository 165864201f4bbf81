//! A FLORIS-style (2017) Gaussian wake model for a row of turbines.
//!
//! Velocity deficit after Bastankhah & Porté-Agel (2016), Gaussian wake deflection, sum-of-squares
//! combination of the deficits, rotors sampled on a 4×4 grid, as written out in fwpi's
//! `wind-model.md`. The turbines are processed in order of their `x` (the wind blows along +x);
//! each sees the combined deficit of the turbines strictly upstream of it. A turbine's power is
//! fixed before its own wake is computed.
//!
//! ## The model
//!
//! Free stream `U(z) = U∞ (z/H)^shear`. Each rotor is sampled at lateral offsets and heights
//! `{−R, −R/3, R/3, R}` around `(y_i, H)`; the rotor speed `V` is the arithmetic mean of the 16
//! sample speeds `U(z_k) − W(x_i, y_k, z_k)`. Then `Cp = Cp(V)`, `Ct = Ct(V)` from the table
//! (piecewise-linear, linear extrapolation) and
//!
//! ```text
//! P = ½ ρ π R² · Cp · cos(γ)^pP · η · V³
//! ```
//!
//! The wake of a turbine at `(x_t, y_t)` with yaw `γ` (inside the wake formulas `γ_m = −γ`,
//! `c = cos γ_m`, `s1 = √(1 − Ct c)`, `s0 = √(1 − Ct)`, `k = k_a TI + k_b`, `U_l = U(z)`):
//!
//! ```text
//! σz0 = (D/2) √(Ct c / (2 (1 − s1)(1 + s0))),   σy0 = σz0 c
//! x0  = x_t + D c (1 + s1) / (√2 (4 α TI + 2 β (1 − s0)))
//! far wake (x ≥ x0): σy = k (x − x0) + σy0,  σz = k (x − x0) + σz0
//!   C0 = 1 − s0 U_l / U∞,  M0 = C0 (2 − C0),  E0 = C0² − 3 e^(1/12) C0 + 3 e^(1/3),  m = √M0
//!   θ  = 0.6 γ_m (1 − s1) / c,  δ0 = tan(θ) (x0 − x_t),  r = √(σy σz / (σy0 σz0))
//!   δ  = δ0 + (θ E0 / 5.2) √(σy0 σz0 / (k² M0)) ln((1.6 + m)(1.6 r − m) / ((1.6 − m)(1.6 r + m)))
//! near wake (x_R ≤ x < x0, x_R = x_t + (y − y_t) tan γ_m): σ blends linearly from
//!   0.501 D √(Ct/2) at x_R to (σy0, σz0) at x0, δ from 0 to δ0; no deficit for x < x_R
//! W_t = U_l (1 − √(1 − Ct c / (8 σy σz / D²))) exp(−(y − y_t − δ)² / (2σy²) − (z − H)² / (2σz²))
//! W   = √(Σ_t W_t²)
//! ```
//!
//! ## Beyond the published formulas (none of this changes the 6 m/s row)
//! - Table look-ups follow FLORIS' turbine: below the first knot `Cp = 0`, `Ct = 0.99`; a `Ct`
//!   above 1 becomes 0.9999 and one ≤ 0 becomes 0.0001; a negative `Cp` becomes 0. Without this
//!   `√(1 − Ct)` is NaN at low wind speeds (the NREL table has `Ct > 1` below about 3.7 m/s).
//! - Where `C0 < 0` (a tall rotor in strong shear with a small `Ct`), `M0 < 0` and the formula's
//!   `√M0` is imaginary; the product `ln(…)/√M0` is nevertheless a real analytic function of
//!   `M0`, `2 (atanh(a m) − atanh(b m)) / m` with `a = 1/1.6`, `b = 1/(1.6 r)`, and it is
//!   evaluated as `2 (atan(a μ) − atan(b μ)) / μ`, `μ = √(−M0)`, there (and by its series near 0).
//! - The deficit uses the ambient turbulence intensity for every turbine (the wake-added
//!   turbulence of FLORIS does not reach any power in a two-turbine row; for longer rows this is
//!   a simplification).

use crate::error::{EnvError, Result, check_finite, require};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, SQRT_2};

/// The NREL 5-MW power/thrust table (`wind_speed_m_s,power_coefficient_cp,thrust_coefficient_ct`),
/// a copy of fwpi's `shared/data/nrel_5mw_power_thrust.csv`.
pub const NREL_5MW_CSV: &str = include_str!("../data/nrel_5mw_power_thrust.csv");

/// Number of sample points per rotor dimension (a 4×4 grid).
const GRID: usize = 4;
/// Number of sample points per rotor.
const POINTS: usize = GRID * GRID;

/// Constants of the wake model and the site. The defaults are those of `wind-model.md`.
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
    fn power_constant(&self) -> f64 {
        let r = self.rotor_diameter / 2.0;
        0.5 * self.air_density * PI * r * r
    }
}

/// A turbine's power and thrust coefficients against wind speed.
///
/// Piecewise-linear between knots and linearly extrapolated beyond them, evaluated like
/// scipy's `interp1d` (`slope · (v − v_lo) + y_lo` on the segment found by a left-sided
/// search). [`PowerCurve::cp`] and [`PowerCurve::ct`] then apply FLORIS' limits (see the
/// module docs); [`PowerCurve::interpolate_cp`] and [`PowerCurve::interpolate_ct`] do not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PowerCurveTable", into = "PowerCurveTable")]
pub struct PowerCurve {
    speeds: Vec<f64>,
    cp: Vec<f64>,
    ct: Vec<f64>,
    cp_slope: Vec<f64>,
    ct_slope: Vec<f64>,
}

/// The serialised form of a [`PowerCurve`]: its knots.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerCurveTable {
    /// Wind speeds (m/s), strictly increasing.
    pub wind_speed: Vec<f64>,
    /// Power coefficients at those speeds.
    pub cp: Vec<f64>,
    /// Thrust coefficients at those speeds.
    pub ct: Vec<f64>,
}

impl TryFrom<PowerCurveTable> for PowerCurve {
    type Error = EnvError;
    fn try_from(t: PowerCurveTable) -> Result<Self> {
        PowerCurve::new(t.wind_speed, t.cp, t.ct)
    }
}

impl From<PowerCurve> for PowerCurveTable {
    fn from(c: PowerCurve) -> Self {
        PowerCurveTable {
            wind_speed: c.speeds,
            cp: c.cp,
            ct: c.ct,
        }
    }
}

impl Default for PowerCurve {
    fn default() -> Self {
        Self::nrel_5mw()
    }
}

impl PowerCurve {
    /// A table from its knots: at least two, finite, speeds strictly increasing.
    pub fn new(speeds: Vec<f64>, cp: Vec<f64>, ct: Vec<f64>) -> Result<Self> {
        if speeds.len() < 2 || cp.len() != speeds.len() || ct.len() != speeds.len() {
            return Err(EnvError::InvalidPowerCurve(format!(
                "need at least two knots and equal lengths (got {} speeds, {} cp, {} ct)",
                speeds.len(),
                cp.len(),
                ct.len()
            )));
        }
        if speeds.iter().chain(&cp).chain(&ct).any(|v| !v.is_finite()) {
            return Err(EnvError::InvalidPowerCurve("non-finite entry".into()));
        }
        if speeds.windows(2).any(|w| w[1] <= w[0]) {
            return Err(EnvError::InvalidPowerCurve(
                "wind speeds must be strictly increasing".into(),
            ));
        }
        let slopes = |y: &[f64]| -> Vec<f64> {
            (1..speeds.len())
                .map(|i| (y[i] - y[i - 1]) / (speeds[i] - speeds[i - 1]))
                .collect()
        };
        let cp_slope = slopes(&cp);
        let ct_slope = slopes(&ct);
        Ok(Self {
            speeds,
            cp,
            ct,
            cp_slope,
            ct_slope,
        })
    }

    /// Parses a CSV table with a header line and columns `wind speed, Cp, Ct`.
    pub fn from_csv(text: &str) -> Result<Self> {
        let (mut speeds, mut cp, mut ct) = (Vec::new(), Vec::new(), Vec::new());
        for (n, line) in text.lines().enumerate().skip(1) {
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 3 {
                return Err(EnvError::InvalidPowerCurve(format!(
                    "line {}: expected 3 columns, got {}",
                    n + 1,
                    fields.len()
                )));
            }
            let parse = |s: &str| {
                s.parse::<f64>()
                    .map_err(|e| EnvError::InvalidPowerCurve(format!("line {}: {s:?}: {e}", n + 1)))
            };
            speeds.push(parse(fields[0])?);
            cp.push(parse(fields[1])?);
            ct.push(parse(fields[2])?);
        }
        Self::new(speeds, cp, ct)
    }

    /// The NREL 5-MW reference turbine's table ([`NREL_5MW_CSV`]).
    pub fn nrel_5mw() -> Self {
        Self::from_csv(NREL_5MW_CSV).expect("the embedded NREL 5-MW table is valid")
    }

    /// The knots `(wind speeds, Cp, Ct)`.
    pub fn knots(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.speeds, &self.cp, &self.ct)
    }

    /// Index of the segment `[speeds[i], speeds[i+1]]` used at `v`.
    fn segment(&self, v: f64) -> usize {
        // scipy: idx = searchsorted(x, v, side="left") clipped to [1, n-1]; segment idx-1.
        let idx = self.speeds.partition_point(|&s| s < v);
        idx.clamp(1, self.speeds.len() - 1) - 1
    }

    /// The raw interpolated (or extrapolated) power coefficient at `v`.
    pub fn interpolate_cp(&self, v: f64) -> f64 {
        let i = self.segment(v);
        self.cp_slope[i] * (v - self.speeds[i]) + self.cp[i]
    }

    /// The raw interpolated (or extrapolated) thrust coefficient at `v`.
    pub fn interpolate_ct(&self, v: f64) -> f64 {
        let i = self.segment(v);
        self.ct_slope[i] * (v - self.speeds[i]) + self.ct[i]
    }

    /// The power coefficient used for power: 0 below the first knot, never negative.
    pub fn cp(&self, v: f64) -> f64 {
        if v < self.speeds[0] {
            return 0.0;
        }
        self.interpolate_cp(v).max(0.0)
    }

    /// The thrust coefficient used in the wake: 0.99 below the first knot, 0.9999 where the
    /// table exceeds 1, 0.0001 where it is ≤ 0.
    pub fn ct(&self, v: f64) -> f64 {
        if v < self.speeds[0] {
            return 0.99;
        }
        let ct = self.interpolate_ct(v);
        if ct > 1.0 {
            0.9999
        } else if ct <= 0.0 {
            0.0001
        } else {
            ct
        }
    }
}

/// A turbine's position and generator efficiency.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Turbine {
    /// Downwind position (m); the wind blows along +x.
    pub x: f64,
    /// Crosswind position (m).
    pub y: f64,
    /// Generator efficiency η in (0, 1]; multiplies power only.
    pub efficiency: f64,
}

/// One turbine's operating point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TurbineOutput {
    /// Rotor speed V: mean of the 16 rotor sample speeds (m/s).
    pub rotor_speed: f64,
    /// Power coefficient at V.
    pub cp: f64,
    /// Thrust coefficient at V (as used in its wake).
    pub ct: f64,
    /// Power (W), efficiency and yaw loss included.
    pub power: f64,
}

/// A row of turbines with every yaw-independent quantity precomputed.
///
/// ```
/// use envs::wake::{PowerCurve, Row, Turbine, WakeParams};
/// let turbines = vec![
///     Turbine { x: 0.0, y: 0.0, efficiency: 1.0 },
///     Turbine { x: 500.0, y: 0.0, efficiency: 1.0 },
/// ];
/// let row = Row::new(WakeParams::default(), PowerCurve::nrel_5mw(), turbines)?;
/// let total = row.total_power(&[0.0, 0.0])?;
/// assert!((total - 1027371.1775273052).abs() < 1e-6);
/// # Ok::<(), envs::EnvError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RowSpec", into = "RowSpec")]
pub struct Row {
    params: WakeParams,
    curve: PowerCurve,
    turbines: Vec<Turbine>,
    /// Turbine indices in order of x (stable for equal x).
    order: Vec<usize>,
    /// For each turbine, whether any turbine lies strictly upstream of it.
    has_upstream: Vec<bool>,
    /// Lateral offsets and height offsets of the rotor grid, {−R, −R/3, R/3, R}.
    offsets: [f64; GRID],
    /// Free-stream speed at the four sample heights.
    free: [f64; GRID],
    /// `(z_k − H)²` at the four sample heights.
    dz2: [f64; GRID],
    /// Operating point of a turbine with nothing upstream (its yaw changes only cos(γ)^pP).
    free_output: TurbineOutput,
    /// `½ ρ π R²`.
    power_constant: f64,
}

/// The serialised form of a [`Row`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowSpec {
    /// Site and model constants.
    pub params: WakeParams,
    /// The turbines' power/thrust table.
    pub power_curve: PowerCurve,
    /// The turbines.
    pub turbines: Vec<Turbine>,
}

impl TryFrom<RowSpec> for Row {
    type Error = EnvError;
    fn try_from(s: RowSpec) -> Result<Self> {
        Row::new(s.params, s.power_curve, s.turbines)
    }
}

impl From<Row> for RowSpec {
    fn from(r: Row) -> Self {
        RowSpec {
            params: r.params,
            power_curve: r.curve,
            turbines: r.turbines,
        }
    }
}

impl Row {
    /// A row of `turbines` (any order; at least one) in the given site.
    ///
    /// Errors for invalid [`WakeParams`], a non-finite position or an efficiency outside (0, 1].
    pub fn new(params: WakeParams, curve: PowerCurve, turbines: Vec<Turbine>) -> Result<Self> {
        params.validate()?;
        if turbines.is_empty() {
            return Err(EnvError::InvalidParameter {
                name: "turbines".into(),
                value: 0.0,
                requirement: "a row needs at least one turbine",
            });
        }
        for (i, t) in turbines.iter().enumerate() {
            require(
                t.x.is_finite(),
                &format!("turbines[{i}].x"),
                t.x,
                "must be finite",
            )?;
            require(
                t.y.is_finite(),
                &format!("turbines[{i}].y"),
                t.y,
                "must be finite",
            )?;
            require(
                t.efficiency > 0.0 && t.efficiency <= 1.0,
                &format!("turbines[{i}].efficiency"),
                t.efficiency,
                "must be in (0, 1]",
            )?;
        }
        let mut order: Vec<usize> = (0..turbines.len()).collect();
        order.sort_by(|&a, &b| turbines[a].x.total_cmp(&turbines[b].x));
        let has_upstream = turbines
            .iter()
            .map(|t| turbines.iter().any(|u| u.x < t.x))
            .collect();
        let r = params.rotor_diameter / 2.0;
        let offsets = [-r, -r / 3.0, r / 3.0, r];
        let free = offsets.map(|o| params.free_stream(params.hub_height + o));
        let dz2 = offsets.map(|o| o * o);
        let mut sum = 0.0;
        for &u in &free {
            for _ in 0..GRID {
                sum += u;
            }
        }
        let v = sum / POINTS as f64;
        let free_output = TurbineOutput {
            rotor_speed: v,
            cp: curve.cp(v),
            ct: curve.ct(v),
            power: 0.0,
        };
        let power_constant = params.power_constant();
        Ok(Self {
            params,
            curve,
            turbines,
            order,
            has_upstream,
            offsets,
            free,
            dz2,
            free_output,
            power_constant,
        })
    }

    /// The site and model constants.
    pub fn params(&self) -> &WakeParams {
        &self.params
    }

    /// The power/thrust table.
    pub fn power_curve(&self) -> &PowerCurve {
        &self.curve
    }

    /// The turbines, in the order they were given.
    pub fn turbines(&self) -> &[Turbine] {
        &self.turbines
    }

    /// Number of turbines.
    pub fn len(&self) -> usize {
        self.turbines.len()
    }

    /// Whether the row has no turbines (never: [`Row::new`] requires one).
    pub fn is_empty(&self) -> bool {
        self.turbines.is_empty()
    }

    /// Every turbine's operating point for the yaws `yaws_deg` (degrees, one per turbine in
    /// the order of [`Row::turbines`], each in (−90°, 90°)), written to `out` (same order),
    /// without allocating. Returns the total power (W).
    ///
    /// Panics if `out.len()` differs from the number of turbines.
    pub fn evaluate_into(&self, yaws_deg: &[f64], out: &mut [TurbineOutput]) -> Result<f64> {
        let n = self.turbines.len();
        if yaws_deg.len() != n {
            return Err(EnvError::YawCount {
                expected: n,
                got: yaws_deg.len(),
            });
        }
        check_finite("yaw", yaws_deg)?;
        if let Some(i) = yaws_deg.iter().position(|y| y.abs() >= 90.0) {
            return Err(EnvError::InvalidParameter {
                name: format!("yaw[{i}]"),
                value: yaws_deg[i],
                requirement: "must be in (-90, 90) degrees",
            });
        }
        assert_eq!(
            out.len(),
            n,
            "output buffer length must equal the number of turbines"
        );
        let mut total = 0.0;
        for (pos, &i) in self.order.iter().enumerate() {
            let turbine = &self.turbines[i];
            let mut op = if self.has_upstream[i] {
                self.waked_output(turbine, &self.order[..pos], yaws_deg, out)
            } else {
                self.free_output
            };
            let cos_yaw = yaws_deg[i].to_radians().cos();
            op.power = self.power_constant
                * op.cp
                * cos_yaw.powf(self.params.yaw_power_exponent)
                * turbine.efficiency
                * op.rotor_speed.powi(3);
            out[i] = op;
            total += op.power;
        }
        Ok(total)
    }

    /// Every turbine's operating point for the yaws `yaws_deg` (degrees), in turbine order.
    pub fn evaluate(&self, yaws_deg: &[f64]) -> Result<Vec<TurbineOutput>> {
        let mut out = vec![TurbineOutput::default(); self.turbines.len()];
        self.evaluate_into(yaws_deg, &mut out)?;
        Ok(out)
    }

    /// Every turbine's power (W) for the yaws `yaws_deg` (degrees), in turbine order.
    pub fn powers(&self, yaws_deg: &[f64]) -> Result<Vec<f64>> {
        Ok(self.evaluate(yaws_deg)?.iter().map(|o| o.power).collect())
    }

    /// The row's total power (W) for the yaws `yaws_deg` (degrees).
    ///
    /// Allocation-free for rows of up to 8 turbines.
    pub fn total_power(&self, yaws_deg: &[f64]) -> Result<f64> {
        const INLINE: usize = 8;
        if self.turbines.len() <= INLINE {
            let mut buf = [TurbineOutput::default(); INLINE];
            self.evaluate_into(yaws_deg, &mut buf[..self.turbines.len()])
        } else {
            let mut out = vec![TurbineOutput::default(); self.turbines.len()];
            self.evaluate_into(yaws_deg, &mut out)
        }
    }

    /// Rotor speed, Cp and Ct of `turbine` in the wakes of the turbines `upstream` (indices,
    /// whose outputs are already in `out`); the power is filled in by the caller.
    fn waked_output(
        &self,
        turbine: &Turbine,
        upstream: &[usize],
        yaws_deg: &[f64],
        out: &[TurbineOutput],
    ) -> TurbineOutput {
        let mut w2 = [0.0f64; POINTS];
        for &j in upstream {
            let t = &self.turbines[j];
            if t.x >= turbine.x {
                continue;
            }
            let source = Source::new(&self.params, t.x, t.y, out[j].ct, yaws_deg[j]);
            source.add_squared_deficits(self, turbine, &mut w2);
        }
        let mut sum = 0.0;
        for (k, &u) in self.free.iter().enumerate() {
            for l in 0..GRID {
                sum += u - w2[k * GRID + l].sqrt();
            }
        }
        let v = sum / POINTS as f64;
        TurbineOutput {
            rotor_speed: v,
            cp: self.curve.cp(v),
            ct: self.curve.ct(v),
            power: 0.0,
        }
    }
}

/// The yaw- and thrust-dependent constants of one turbine's wake.
#[derive(Clone, Copy, Debug)]
struct Source {
    x: f64,
    y: f64,
    /// Ct·cos γ_m.
    ct_c: f64,
    tan_g: f64,
    s0: f64,
    sigma_y0: f64,
    sigma_z0: f64,
    /// Far-wake start (absolute x); relative to `x` in [`WakeGeometry`].
    x0: f64,
    theta: f64,
    delta0: f64,
    /// Initial near-wake width 0.501 D √(Ct/2).
    sigma_near: f64,
    /// Whether the turbine has a wake at all (Ct·c > 0).
    active: bool,
}

impl Source {
    fn new(p: &WakeParams, x: f64, y: f64, ct: f64, yaw_deg: f64) -> Self {
        let d = p.rotor_diameter;
        let ti = p.turbulence_intensity;
        let gamma_m = -yaw_deg.to_radians();
        let c = gamma_m.cos();
        let ct_c = ct * c;
        let s1 = (1.0 - ct_c).sqrt();
        let s0 = (1.0 - ct).sqrt();
        let sigma_z0 = d / 2.0 * (ct_c / (2.0 * (1.0 - s1) * (1.0 + s0))).sqrt();
        let sigma_y0 = sigma_z0 * c;
        let near = d * c * (1.0 + s1) / (SQRT_2 * (4.0 * p.alpha * ti + 2.0 * p.beta * (1.0 - s0)));
        let theta = 0.6 * gamma_m * (1.0 - s1) / c;
        let delta0 = theta.tan() * near;
        Self {
            x,
            y,
            ct_c,
            tan_g: gamma_m.tan(),
            s0,
            sigma_y0,
            sigma_z0,
            x0: x + near,
            theta,
            delta0,
            sigma_near: 0.501 * d * (ct / 2.0).sqrt(),
            active: ct_c > 0.0 && ct <= 1.0 && c > 0.0,
        }
    }

    /// Adds `W_t²` at the 16 rotor points of `target` to `w2` (index `height·4 + lateral`).
    fn add_squared_deficits(&self, row: &Row, target: &Turbine, w2: &mut [f64; POINTS]) {
        if !self.active {
            return;
        }
        let p = &row.params;
        let d2 = p.rotor_diameter * p.rotor_diameter;
        let x = target.x;
        if x >= self.x0 {
            let k = p.wake_growth();
            let grow = k * (x - self.x0);
            let sy = grow + self.sigma_y0;
            let sz = grow + self.sigma_z0;
            let amp = 1.0 - (1.0 - self.ct_c / (8.0 * sy * sz / d2)).max(0.0).sqrt();
            let r = (sy * sz / (self.sigma_y0 * self.sigma_z0)).sqrt();
            let inv_2sy2 = 1.0 / (2.0 * sy * sy);
            let inv_2sz2 = 1.0 / (2.0 * sz * sz);
            for (h, (&ul, &dz2)) in row.free.iter().zip(&row.dz2).enumerate() {
                let delta = self.delta0 + self.far_deflection(ul, p.wind_speed, k, r);
                let scale = ul * amp;
                let zterm = dz2 * inv_2sz2;
                for (l, &off) in row.offsets.iter().enumerate() {
                    let dy = target.y + off - self.y - delta;
                    let wt = scale * (-(dy * dy) * inv_2sy2 - zterm).exp();
                    w2[h * GRID + l] += wt * wt;
                }
            }
        } else {
            for (h, (&ul, &dz2)) in row.free.iter().zip(&row.dz2).enumerate() {
                for (l, &off) in row.offsets.iter().enumerate() {
                    let y = target.y + off;
                    let x_r = self.x + (y - self.y) * self.tan_g;
                    if x < x_r {
                        continue;
                    }
                    let span = self.x0 - x_r;
                    let up = (x - x_r) / span;
                    let down = (self.x0 - x) / span;
                    let sy = down * self.sigma_near + up * self.sigma_y0;
                    let sz = down * self.sigma_near + up * self.sigma_z0;
                    let delta = up * self.delta0;
                    let amp = 1.0 - (1.0 - self.ct_c / (8.0 * sy * sz / d2)).max(0.0).sqrt();
                    let dy = y - self.y - delta;
                    let wt =
                        ul * amp * (-(dy * dy) / (2.0 * sy * sy) - dz2 / (2.0 * sz * sz)).exp();
                    w2[h * GRID + l] += wt * wt;
                }
            }
        }
    }

    /// The far-wake deflection beyond δ0 at local free-stream speed `ul`.
    fn far_deflection(&self, ul: f64, u_inf: f64, k: f64, r: f64) -> f64 {
        let c0 = 1.0 - self.s0 * ul / u_inf;
        let m0 = c0 * (2.0 - c0);
        let e0 = c0 * c0 - 3.0 * (1.0f64 / 12.0).exp() * c0 + 3.0 * (1.0f64 / 3.0).exp();
        let s = self.sigma_y0 * self.sigma_z0;
        if m0 > 1e-8 {
            // As published.
            let m = m0.sqrt();
            (self.theta * e0 / 5.2)
                * (s / (k * k * m0)).sqrt()
                * ((1.6 + m) * (1.6 * r - m) / ((1.6 - m) * (1.6 * r + m))).ln()
        } else {
            // ln(…)/√M0 continued analytically through M0 = 0 (module docs).
            let a = 1.0 / 1.6;
            let b = 1.0 / (1.6 * r);
            let g = if m0 < -1e-8 {
                let mu = (-m0).sqrt();
                2.0 * ((a * mu).atan() - (b * mu).atan()) / mu
            } else {
                2.0 * (a - b) + 2.0 / 3.0 * (a * a * a - b * b * b) * m0
            };
            (self.theta * e0 / 5.2) * s.sqrt() / k * g
        }
    }
}
