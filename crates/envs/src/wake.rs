//! A FLORIS-style (2017) Gaussian wake model for a row of turbines
//! (the maths are on [`WakeRow`]).

mod deficit;
mod params;
mod power_curve;
mod row;

pub use params::{WakeGeometry, WakeParams};
pub use power_curve::{NREL_5MW_CSV, PowerCurve, PowerCurveTable};
pub use row::{Turbine, TurbineOutput, WakeRow, WakeRowSpec};

/// Number of sample points per rotor dimension (a 4×4 grid).
const GRID: usize = 4;
/// Number of sample points per rotor.
const POINTS: usize = GRID * GRID;
