//! The optimal yaws of a [`YawRow`]: serial refine (FLORIS's algorithm) and exhaustive search.

use crate::error::{EnvError, Result};
use crate::yaw_row::YawRow;
use serde::{Deserialize, Serialize};

/// The best controlled yaws an optimiser found, with the row's power there and at zero yaw.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct YawOptimum {
    /// The controlled turbines' yaws (degrees, upstream first).
    pub yaws_deg: Vec<f64>,
    /// The row's total power at those yaws (W).
    pub power_w: f64,
    /// The row's total power with every yaw 0 (W).
    pub zero_yaw_power_w: f64,
    /// Evaluations of the wake model the search made.
    pub evaluations: usize,
}

impl YawOptimum {
    /// The gain over zero yaw (W).
    pub fn gain_w(&self) -> f64 {
        self.power_w - self.zero_yaw_power_w
    }

    /// The fraction of the optimal gain that `power_w` reaches:
    /// (P − P_zero) / (P_opt − P_zero); 1 at the optimum, 0 at zero yaw, negative below it.
    pub fn gain_fraction(&self, power_w: f64) -> f64 {
        (power_w - self.zero_yaw_power_w) / self.gain_w()
    }
}

/// Serial refine, FLORIS's yaw optimiser: the controlled turbines are swept from upstream to
/// downstream, each trying a set of yaws while the others are held, keeping the best; the first
/// pass tries evenly spaced yaws over the whole range, each later pass a finer set around the
/// yaw kept, and the passes repeat as a cycle until a cycle gains nothing.
///
/// With the defaults: a first pass at every degree of ±45° (91 yaws), then three passes of
/// ±10 steps of 0.1°, 0.01° and 0.001° around the best (each covering the previous spacing),
/// at most 5 cycles: a resolution of 0.001°.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SerialRefine {
    /// Yaws of the first pass, evenly spaced over ±45° (≥ 2).
    pub coarse_yaws: usize,
    /// Passes after the first, each at a tenth of the previous spacing.
    pub refinements: usize,
    /// Steps tried on each side of the yaw kept in a refinement pass (≥ 1).
    pub refine_steps: usize,
    /// Cycles (first pass and refinements) at most; the search stops earlier when a cycle
    /// improves the power by no more than 1 µW.
    pub max_cycles: usize,
}

impl Default for SerialRefine {
    fn default() -> Self {
        Self {
            coarse_yaws: 91,
            refinements: 3,
            refine_steps: 10,
            max_cycles: 5,
        }
    }
}

/// More grid points than this are refused by [`YawRow::exhaustive_search`].
pub const MAX_EXHAUSTIVE_POINTS: usize = 100_000_000;

/// The search's state: the yaws kept, their power, the evaluations so far.
struct Search<'a> {
    row: &'a YawRow,
    yaws: Vec<f64>,
    power: f64,
    evaluations: usize,
}

impl Search<'_> {
    fn power_at(&mut self, yaws: &[f64]) -> f64 {
        self.evaluations += 1;
        self.row
            .total_power_w(yaws)
            .expect("yaws within ±45° are valid")
    }

    /// Turbine `i` tries `candidates` with the others held; the first of the best is kept if it
    /// beats the current power.
    fn sweep(&mut self, i: usize, candidates: impl Iterator<Item = f64>) {
        let mut trial = self.yaws.clone();
        for c in candidates {
            trial[i] = c;
            let p = self.power_at(&trial);
            if p > self.power {
                self.power = p;
                self.yaws[i] = c;
            }
        }
    }
}

impl YawRow {
    /// The optimal controlled yaws by serial refine with the default settings
    /// ([`SerialRefine::default`]).
    pub fn optimum(&self) -> YawOptimum {
        self.serial_refine(&SerialRefine::default())
            .expect("the default serial refine is valid")
    }

    /// The controlled yaws by serial refine ([`SerialRefine`]), from zero yaw. Errors for fewer
    /// than 2 coarse yaws or no refine step.
    pub fn serial_refine(&self, config: &SerialRefine) -> Result<YawOptimum> {
        if config.coarse_yaws < 2 || config.refine_steps == 0 {
            return Err(EnvError::InvalidParameter {
                name: "serial refine".into(),
                value: config.coarse_yaws.min(config.refine_steps) as f64,
                requirement: "needs at least 2 coarse yaws and 1 refine step",
            });
        }
        let limit = Self::MAX_YAW_DEG;
        let k = self.controlled();
        let zero = self.zero_yaw_power_w();
        let mut search = Search {
            row: self,
            yaws: vec![0.0; k],
            power: zero,
            evaluations: 0,
        };
        let coarse = 2.0 * limit / (config.coarse_yaws - 1) as f64;
        for _ in 0..config.max_cycles.max(1) {
            let before = search.power;
            for i in 0..k {
                search.sweep(
                    i,
                    (0..config.coarse_yaws).map(|j| -limit + j as f64 * coarse),
                );
            }
            let mut spacing = coarse;
            for _ in 0..config.refinements {
                spacing /= 10.0;
                let m = config.refine_steps as i64;
                for i in 0..k {
                    let centre = search.yaws[i];
                    search.sweep(
                        i,
                        (-m..=m)
                            .filter(|&j| j != 0)
                            .map(|j| centre + j as f64 * spacing)
                            .filter(|y| y.abs() <= limit),
                    );
                }
            }
            if search.power <= before + 1e-6 {
                break;
            }
        }
        Ok(YawOptimum {
            yaws_deg: search.yaws,
            power_w: search.power,
            zero_yaw_power_w: zero,
            evaluations: search.evaluations,
        })
    }

    /// The best controlled yaws on the grid of every multiple of `step_deg` in ±45° in every
    /// controlled dimension (the first of equal powers in odometer order, the last turbine
    /// fastest). Feasible for few controlled turbines: (90/step + 1)^(N−1) evaluations; errors
    /// for a step that is not positive and finite or a grid above [`MAX_EXHAUSTIVE_POINTS`].
    pub fn exhaustive_search(&self, step_deg: f64) -> Result<YawOptimum> {
        if !(step_deg.is_finite() && step_deg > 0.0) {
            return Err(EnvError::InvalidParameter {
                name: "step_deg".into(),
                value: step_deg,
                requirement: "must be finite and > 0",
            });
        }
        let limit = Self::MAX_YAW_DEG;
        let per_dim = (limit / step_deg + 1e-9).floor() as usize;
        let values: Vec<f64> = (-(per_dim as i64)..=per_dim as i64)
            .map(|j| j as f64 * step_deg)
            .collect();
        let k = self.controlled();
        let points = (0..k).try_fold(1usize, |a, _| a.checked_mul(values.len()));
        if points.is_none_or(|p| p > MAX_EXHAUSTIVE_POINTS) {
            return Err(EnvError::InvalidParameter {
                name: "exhaustive yaw grid points".into(),
                value: (values.len() as f64).powi(k as i32),
                requirement: "at most 10^8: use serial refine for long rows",
            });
        }
        let zero = self.zero_yaw_power_w();
        let mut best = YawOptimum {
            yaws_deg: vec![0.0; k],
            power_w: f64::NEG_INFINITY,
            zero_yaw_power_w: zero,
            evaluations: 0,
        };
        let mut index = vec![0usize; k];
        let mut yaws = vec![values[0]; k];
        loop {
            let p = self.total_power_w(&yaws)?;
            best.evaluations += 1;
            if p > best.power_w {
                best.power_w = p;
                best.yaws_deg.copy_from_slice(&yaws);
            }
            // Odometer: the last controlled turbine fastest.
            let mut d = k;
            loop {
                if d == 0 {
                    return Ok(best);
                }
                d -= 1;
                index[d] += 1;
                if index[d] < values.len() {
                    yaws[d] = values[index[d]];
                    break;
                }
                index[d] = 0;
                yaws[d] = values[0];
            }
        }
    }
}
