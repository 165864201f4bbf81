//! Data units and model units: `u = (value − offset) / scale` per dimension.

use serde::{Deserialize, Serialize};

use crate::error::{FwpiError, Result};

/// How one dimension's data units map to the learner's model units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DimUnits {
    /// The dimension's name (a column of the data).
    pub name: String,
    /// Model units are `(value − offset) / scale`.
    pub scale: f64,
    /// See `scale`.
    pub offset: f64,
}

impl DimUnits {
    /// What is wrong with the units, if anything: the scale must be positive and finite and the
    /// offset finite.
    pub(crate) fn fault(&self) -> Option<String> {
        let ok = self.scale.is_finite() && self.scale > 0.0 && self.offset.is_finite();
        (!ok).then(|| {
            format!(
                "dimension {:?}: the scale must be positive and finite and the offset finite \
                 (scale {}, offset {})",
                self.name, self.scale, self.offset
            )
        })
    }

    /// `value` in model units.
    pub fn to_model(&self, value: f64) -> f64 {
        (value - self.offset) / self.scale
    }

    /// `value` (model units) in data units.
    pub fn to_data(&self, value: f64) -> f64 {
        value * self.scale + self.offset
    }

    /// Model units to data units for a number that must convert back exactly: the shortest
    /// decimal whose [`DimUnits::to_model`] is `value` bit for bit, if one lies within a few
    /// units in the last place of `value · scale + offset` (so that a built-in problem written in
    /// data units gives back the very numbers the built-in experiments use). Falls back to
    /// [`DimUnits::to_data`].
    pub(crate) fn to_data_exact(&self, value: f64) -> f64 {
        let approx = self.to_data(value);
        if !approx.is_finite() {
            return approx;
        }
        for digits in 1..=17 {
            if let Ok(v) = format!("{approx:.*e}", digits - 1).parse::<f64>()
                && self.to_model(v) == value
            {
                return v;
            }
        }
        let (mut up, mut down) = (approx, approx);
        for _ in 0..8 {
            up = up.next_up();
            down = down.next_down();
            for v in [up, down] {
                if self.to_model(v) == value {
                    return v;
                }
            }
        }
        approx
    }

    /// A width (a difference of values, such as a reward width) in model units.
    pub fn width_to_model(&self, width: f64) -> f64 {
        width / self.scale
    }
}

/// The units of every state and action dimension of a problem, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Units {
    /// State dimensions.
    pub state: Vec<DimUnits>,
    /// Action dimensions.
    pub action: Vec<DimUnits>,
}

impl Units {
    /// Identity units for `state_dim` and `action_dim` dimensions named `s0, s1, …, a0, …`.
    pub fn identity(state_dim: usize, action_dim: usize) -> Self {
        let dims = |prefix: &str, n: usize| {
            (0..n)
                .map(|d| DimUnits {
                    name: format!("{prefix}{d}"),
                    scale: 1.0,
                    offset: 0.0,
                })
                .collect()
        };
        Self {
            state: dims("s", state_dim),
            action: dims("a", action_dim),
        }
    }

    /// A state in data units, as model units (checking its length and finiteness).
    pub fn state_to_model(&self, state: &[f64]) -> Result<Vec<f64>> {
        convert(&self.state, state, "state", DimUnits::to_model)
    }

    /// An action in model units, as data units.
    pub fn action_to_data(&self, action: &[f64]) -> Result<Vec<f64>> {
        convert(&self.action, action, "action", DimUnits::to_data)
    }

    /// An action in data units, as model units.
    pub fn action_to_model(&self, action: &[f64]) -> Result<Vec<f64>> {
        convert(&self.action, action, "action", DimUnits::to_model)
    }

    /// Checks that every scale is positive and finite and every offset finite.
    pub fn check(&self) -> Result<()> {
        match self
            .state
            .iter()
            .chain(&self.action)
            .find_map(DimUnits::fault)
        {
            Some(fault) => Err(FwpiError::Invalid(fault)),
            None => Ok(()),
        }
    }
}

fn convert(
    dims: &[DimUnits],
    values: &[f64],
    what: &str,
    f: fn(&DimUnits, f64) -> f64,
) -> Result<Vec<f64>> {
    if values.len() != dims.len() {
        let names: Vec<&str> = dims.iter().map(|d| d.name.as_str()).collect();
        return Err(FwpiError::Invalid(format!(
            "the {what} has {} entries, expected {} ({})",
            values.len(),
            dims.len(),
            names.join(", ")
        )));
    }
    values
        .iter()
        .zip(dims)
        .map(|(&v, d)| {
            let u = f(d, v);
            if u.is_finite() {
                Ok(u)
            } else {
                Err(FwpiError::Invalid(format!(
                    "{what} entry {:?} is {v:e}, {u:e} in model units: every entry must be a \
                     finite number in both",
                    d.name
                )))
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_data_values_convert_back_bit_for_bit() {
        let v = DimUnits {
            name: "velocity".into(),
            scale: 0.07,
            offset: 0.0,
        };
        // 0.05 · 0.07 is not 0.0035, and 0.0035 / 0.07 is not 0.05.
        assert_ne!(v.to_model(0.0035), 0.05);
        let w = v.to_data_exact(0.05);
        assert_eq!(v.to_model(w), 0.05);
        for x in [-1.0, 1.0, 0.0, 0.975, -0.975, 0.3, 1e-5] {
            assert_eq!(v.to_model(v.to_data_exact(x)), x, "{x}");
        }
        let yaw = DimUnits {
            name: "yaw".into(),
            scale: 45.0,
            offset: 0.0,
        };
        assert_eq!(yaw.to_data_exact(0.975), 43.875);
    }

    #[test]
    fn conversions_check_length_and_finiteness() {
        let u = Units::identity(2, 1);
        assert!(u.state_to_model(&[1.0]).is_err());
        assert!(u.state_to_model(&[1.0, f64::NAN]).is_err());
        assert_eq!(u.state_to_model(&[1.0, -2.0]).unwrap(), vec![1.0, -2.0]);
        let huge = Units {
            state: vec![DimUnits {
                name: "x".into(),
                scale: 1e-300,
                offset: 0.0,
            }],
            action: vec![],
        };
        assert!(huge.state_to_model(&[1e300]).is_err());
    }
}
