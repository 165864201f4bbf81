//! A turbine's power and thrust coefficients against wind speed, `Cp(V)` and `Ct(V)`.

use crate::error::{EnvError, Result};
use serde::{Deserialize, Serialize};

/// The NREL 5-MW power/thrust table (`wind_speed_m_s,power_coefficient_cp,thrust_coefficient_ct`),
/// `crates/envs/data/nrel_5mw_power_thrust.csv` embedded at compile time.
pub const NREL_5MW_CSV: &str = include_str!("../../data/nrel_5mw_power_thrust.csv");

/// A turbine's power and thrust coefficients against wind speed.
///
/// Piecewise-linear between knots and linearly extrapolated beyond them, evaluated like
/// scipy's `interp1d` (`slope · (v − v_lo) + y_lo` on the segment found by a left-sided
/// search). [`PowerCurve::cp`] and [`PowerCurve::ct`] then apply FLORIS' limits (see
/// [`WakeRow`](crate::WakeRow)); [`PowerCurve::interpolate_cp`] and [`PowerCurve::interpolate_ct`] do not.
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
                    .map_err(|source| EnvError::PowerCurveNumber {
                        line: n + 1,
                        field: s.to_string(),
                        source,
                    })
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
