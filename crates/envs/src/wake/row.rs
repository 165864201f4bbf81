//! A row of turbines: rotor speeds `V` from the combined deficits of the turbines upstream,
//! then `Cp(V)`, `Ct(V)` and the power `P = ½ ρ π R² · Cp · cos(γ)^pP · η · V³`.

use super::deficit::Source;
use super::{GRID, POINTS, PowerCurve, WakeParams};
use crate::error::{EnvError, Result, check_finite, require};
use serde::{Deserialize, Serialize};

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
/// Velocity deficit after Bastankhah & Porté-Agel (2016), Gaussian wake deflection, sum-of-squares
/// combination of the deficits, rotors sampled on a 4×4 grid, as written out in fwpi's
/// `docs/wind-model.md`. The turbines are processed in order of their `x` (the wind blows along +x);
/// each sees the combined deficit of the turbines strictly upstream of it. A turbine's power is
/// fixed before its own wake is computed.
///
/// ## The model
///
/// Free stream `U(z) = U∞ (z/H)^shear`. Each rotor is sampled at lateral offsets and heights
/// `{−R, −R/3, R/3, R}` around `(y_i, H)`; the rotor speed `V` is the arithmetic mean of the 16
/// sample speeds `U(z_k) − W(x_i, y_k, z_k)`. Then `Cp = Cp(V)`, `Ct = Ct(V)` from the table
/// (piecewise-linear, linear extrapolation) and
///
/// ```text
/// P = ½ ρ π R² · Cp · cos(γ)^pP · η · V³
/// ```
///
/// The wake of a turbine at `(x_t, y_t)` with yaw `γ` (inside the wake formulas `γ_m = −γ`,
/// `c = cos γ_m`, `s1 = √(1 − Ct c)`, `s0 = √(1 − Ct)`, `k = k_a TI + k_b`, `U_l = U(z)`):
///
/// ```text
/// σz0 = (D/2) √(Ct c / (2 (1 − s1)(1 + s0))),   σy0 = σz0 c
/// x0  = x_t + D c (1 + s1) / (√2 (4 α TI + 2 β (1 − s0)))
/// far wake (x ≥ x0): σy = k (x − x0) + σy0,  σz = k (x − x0) + σz0
///   C0 = 1 − s0 U_l / U∞,  M0 = C0 (2 − C0),  E0 = C0² − 3 e^(1/12) C0 + 3 e^(1/3),  m = √M0
///   θ  = 0.6 γ_m (1 − s1) / c,  δ0 = tan(θ) (x0 − x_t),  r = √(σy σz / (σy0 σz0))
///   δ  = δ0 + (θ E0 / 5.2) √(σy0 σz0 / (k² M0)) ln((1.6 + m)(1.6 r − m) / ((1.6 − m)(1.6 r + m)))
/// near wake (x_R ≤ x < x0, x_R = x_t + (y − y_t) tan γ_m): σ blends linearly from
///   0.501 D √(Ct/2) at x_R to (σy0, σz0) at x0, δ from 0 to δ0; no deficit for x < x_R
/// W_t = U_l (1 − √(1 − Ct c / (8 σy σz / D²))) exp(−(y − y_t − δ)² / (2σy²) − (z − H)² / (2σz²))
/// W   = √(Σ_t W_t²)
/// ```
///
/// ## Beyond the published formulas (none of this changes the 6 m/s row)
/// - Table look-ups follow FLORIS' turbine: below the first knot `Cp = 0`, `Ct = 0.99`; a `Ct`
///   above 1 becomes 0.9999 and one ≤ 0 becomes 0.0001; a negative `Cp` becomes 0. Without this
///   `√(1 − Ct)` is NaN at low wind speeds (the NREL table has `Ct > 1` below about 3.7 m/s).
/// - Where `C0 < 0` (a tall rotor in strong shear with a small `Ct`), `M0 < 0` and the formula's
///   `√M0` is imaginary; the product `ln(…)/√M0` is nevertheless a real analytic function of
///   `M0`, `2 (atanh(a m) − atanh(b m)) / m` with `a = 1/1.6`, `b = 1/(1.6 r)`, and it is
///   evaluated as `2 (atan(a μ) − atan(b μ)) / μ`, `μ = √(−M0)`, there (and by its series near 0).
/// - The deficit uses the ambient turbulence intensity for every turbine (the wake-added
///   turbulence of FLORIS does not reach any power in a two-turbine row; for longer rows this is
///   a simplification).
///
/// ## Example
///
///
/// ```
/// use envs::{PowerCurve, Turbine, WakeParams, WakeRow};
/// let turbines = vec![
///     Turbine { x: 0.0, y: 0.0, efficiency: 1.0 },
///     Turbine { x: 500.0, y: 0.0, efficiency: 1.0 },
/// ];
/// let row = WakeRow::new(WakeParams::default(), PowerCurve::nrel_5mw(), turbines)?;
/// let total = row.total_power(&[0.0, 0.0])?;
/// assert!((total - 1027371.1775273052).abs() < 1e-6);
/// # Ok::<(), envs::EnvError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "WakeRowSpec", into = "WakeRowSpec")]
pub struct WakeRow {
    pub(super) params: WakeParams,
    curve: PowerCurve,
    turbines: Vec<Turbine>,
    /// Turbine indices in order of x (stable for equal x).
    order: Vec<usize>,
    /// For each turbine, whether any turbine lies strictly upstream of it.
    has_upstream: Vec<bool>,
    /// Lateral offsets and height offsets of the rotor grid, {−R, −R/3, R/3, R}.
    pub(super) offsets: [f64; GRID],
    /// Free-stream speed at the four sample heights.
    pub(super) free: [f64; GRID],
    /// `(z_k − H)²` at the four sample heights.
    pub(super) dz2: [f64; GRID],
    /// Operating point of a turbine with nothing upstream (its yaw changes only cos(γ)^pP).
    free_output: TurbineOutput,
    /// `½ ρ π R²`.
    power_constant: f64,
}

/// The serialised form of a [`WakeRow`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WakeRowSpec {
    /// Site and model constants.
    pub params: WakeParams,
    /// The turbines' power/thrust table.
    pub power_curve: PowerCurve,
    /// The turbines.
    pub turbines: Vec<Turbine>,
}

impl TryFrom<WakeRowSpec> for WakeRow {
    type Error = EnvError;
    fn try_from(s: WakeRowSpec) -> Result<Self> {
        WakeRow::new(s.params, s.power_curve, s.turbines)
    }
}

impl From<WakeRow> for WakeRowSpec {
    fn from(r: WakeRow) -> Self {
        WakeRowSpec {
            params: r.params,
            power_curve: r.curve,
            turbines: r.turbines,
        }
    }
}

impl WakeRow {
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

    /// Whether the row has no turbines (never: [`WakeRow::new`] requires one).
    pub fn is_empty(&self) -> bool {
        self.turbines.is_empty()
    }

    /// Every turbine's operating point for the yaws `yaws_deg` (degrees, one per turbine in
    /// the order of [`WakeRow::turbines`], each in (−90°, 90°)), written to `out` (same order),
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
