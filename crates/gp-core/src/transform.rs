//! Maps between natural hyperparameters and the unconstrained vector an optimiser moves.
//!
//! Each natural parameter has a [`Transform`]. The optimiser sees only the non-fixed parameters,
//! as real numbers u; the natural value is x = T(u) and the chain rule ∂f/∂u = ∂f/∂x · T'(u) is
//! applied by [`ParameterSpace::gradient_to_unconstrained`].

use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result};

/// How one natural parameter is reached from an unconstrained real.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Transform {
    /// x = u (e.g. coregionalization weights, which may have either sign).
    Identity,
    /// x = softplus(u) = ln(1 + eᵘ) > 0. Grows linearly, so large steps cannot overflow.
    Softplus,
    /// x = eᵘ > 0.
    Exp,
    /// x = exp(ln lo + (ln hi − ln lo)·σ(u)) ∈ (lo, hi): a logistic map in log space, so every
    /// order of magnitude of the range gets the same share of u (for length scales; 0 < lo < hi).
    LogLogistic {
        /// Lower bound (> 0).
        lo: f64,
        /// Upper bound (> lo).
        hi: f64,
    },
    /// x = lo + (hi − lo)·σ(u) ∈ (lo, hi): the plain logistic map.
    Logistic {
        /// Lower bound.
        lo: f64,
        /// Upper bound (> lo).
        hi: f64,
    },
    /// The parameter is held at this value and not optimised.
    Fixed(f64),
}

fn sigmoid(u: f64) -> f64 {
    if u >= 0.0 {
        1.0 / (1.0 + (-u).exp())
    } else {
        let e = u.exp();
        e / (1.0 + e)
    }
}

fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
}

impl Transform {
    /// Checks the transform's own constants.
    pub fn validate(&self) -> Result<()> {
        let ok = match *self {
            Transform::Identity | Transform::Softplus | Transform::Exp => true,
            Transform::LogLogistic { lo, hi } => {
                lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi
            }
            Transform::Logistic { lo, hi } => lo.is_finite() && hi.is_finite() && lo < hi,
            Transform::Fixed(v) => v.is_finite(),
        };
        if ok {
            Ok(())
        } else {
            Err(GpError::InvalidConfig(format!(
                "invalid transform {self:?}"
            )))
        }
    }

    /// Whether the parameter is optimised.
    pub fn is_free(&self) -> bool {
        !matches!(self, Transform::Fixed(_))
    }

    /// x = T(u).
    pub fn forward(&self, u: f64) -> f64 {
        match *self {
            Transform::Identity => u,
            Transform::Softplus => {
                if u > 35.0 {
                    u
                } else {
                    u.exp().ln_1p()
                }
            }
            Transform::Exp => u.exp(),
            Transform::LogLogistic { lo, hi } => {
                let (a, b) = (lo.ln(), hi.ln());
                (a + (b - a) * sigmoid(u)).exp()
            }
            Transform::Logistic { lo, hi } => lo + (hi - lo) * sigmoid(u),
            Transform::Fixed(v) => v,
        }
    }

    /// dx/du at u.
    pub fn derivative(&self, u: f64) -> f64 {
        match *self {
            Transform::Identity => 1.0,
            Transform::Softplus => sigmoid(u),
            Transform::Exp => u.exp(),
            Transform::LogLogistic { lo, hi } => {
                let s = sigmoid(u);
                self.forward(u) * (hi.ln() - lo.ln()) * s * (1.0 - s)
            }
            Transform::Logistic { lo, hi } => {
                let s = sigmoid(u);
                (hi - lo) * s * (1.0 - s)
            }
            Transform::Fixed(_) => 0.0,
        }
    }

    /// u = T⁻¹(x); an error if x is outside the transform's range.
    pub fn inverse(&self, name: &str, x: f64) -> Result<f64> {
        let bad = |reason: String| GpError::InvalidHyperparameter {
            name: name.to_string(),
            value: x,
            reason,
        };
        if !x.is_finite() {
            return Err(bad("must be finite".into()));
        }
        Ok(match *self {
            Transform::Identity => x,
            Transform::Softplus => {
                if x <= 0.0 {
                    return Err(bad("must be strictly positive".into()));
                }
                if x > 35.0 { x } else { x.exp_m1().ln() }
            }
            Transform::Exp => {
                if x <= 0.0 {
                    return Err(bad("must be strictly positive".into()));
                }
                x.ln()
            }
            Transform::LogLogistic { lo, hi } => {
                if !(lo < x && x < hi) {
                    return Err(bad(format!("must lie strictly inside ({lo:e}, {hi:e})")));
                }
                logit((x.ln() - lo.ln()) / (hi.ln() - lo.ln()))
            }
            Transform::Logistic { lo, hi } => {
                if !(lo < x && x < hi) {
                    return Err(bad(format!("must lie strictly inside ({lo:e}, {hi:e})")));
                }
                logit((x - lo) / (hi - lo))
            }
            Transform::Fixed(_) => 0.0,
        })
    }
}

/// A named vector of natural parameters, each with its transform.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterSpace {
    names: Vec<String>,
    transforms: Vec<Transform>,
}

impl ParameterSpace {
    /// A space from (name, transform) pairs, validating every transform.
    pub fn new(params: Vec<(String, Transform)>) -> Result<Self> {
        for (_, t) in &params {
            t.validate()?;
        }
        let (names, transforms) = params.into_iter().unzip();
        Ok(Self { names, transforms })
    }

    /// Number of natural parameters (fixed ones included).
    pub fn len(&self) -> usize {
        self.transforms.len()
    }

    /// Whether there are no parameters at all.
    pub fn is_empty(&self) -> bool {
        self.transforms.is_empty()
    }

    /// Number of free (optimised) parameters.
    pub fn free_len(&self) -> usize {
        self.transforms.iter().filter(|t| t.is_free()).count()
    }

    /// Parameter names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Transforms, in order.
    pub fn transforms(&self) -> &[Transform] {
        &self.transforms
    }

    /// Natural parameters from the unconstrained vector (fixed values filled in).
    pub fn to_natural(&self, u: &[f64]) -> Vec<f64> {
        let mut it = u.iter();
        self.transforms
            .iter()
            .map(|t| match t {
                Transform::Fixed(v) => *v,
                t => t.forward(*it.next().expect("u has one entry per free parameter")),
            })
            .collect()
    }

    /// The unconstrained vector of the free parameters of `x`. Fixed entries of `x` are ignored.
    pub fn to_unconstrained(&self, x: &[f64]) -> Result<Vec<f64>> {
        if x.len() != self.len() {
            return Err(GpError::DimensionMismatch {
                what: "natural parameter vector".into(),
                expected: self.len(),
                found: x.len(),
            });
        }
        self.transforms
            .iter()
            .zip(&self.names)
            .zip(x)
            .filter(|((t, _), _)| t.is_free())
            .map(|((t, name), &v)| t.inverse(name, v))
            .collect()
    }

    /// ∂f/∂u from ∂f/∂x (full natural gradient, fixed entries dropped).
    pub fn gradient_to_unconstrained(&self, u: &[f64], grad_x: &[f64]) -> Vec<f64> {
        let mut it = u.iter();
        self.transforms
            .iter()
            .zip(grad_x)
            .filter(|(t, _)| t.is_free())
            .map(|(t, g)| g * t.derivative(*it.next().expect("one u per free parameter")))
            .collect()
    }

    /// Replaces the fixed entries of `x` by their fixed values.
    pub fn with_fixed(&self, x: &[f64]) -> Vec<f64> {
        self.transforms
            .iter()
            .zip(x)
            .map(|(t, &v)| if let Transform::Fixed(f) = t { *f } else { v })
            .collect()
    }
}
