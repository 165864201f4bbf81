//! The report's SVG figures (plotters, pure-Rust SVG backend), one file per kind of figure:
//! `boxplot`, `heatmap`, `contour`, `lines`; their axes in `axes`, their colours in
//! `colours`.
//!
//! Every function here draws from plain data (no run records, no GP), so the report decides what
//! to plot and the tests can draw every figure from synthetic numbers:
//!
//! - [`box_plots`]: box plots of a metric, one box per target type per group, notes (success
//!   rate, fit seconds) above each box, optional dashed reference lines;
//! - [`sensitivity_plot`]: box plots per source-A power level above the success rate per level;
//! - [`correlation_heatmaps`]: corr(G) matrices, one panel per output dimension, cells annotated;
//! - [`value_contours`]: value functions on a grid as filled contours on one colour scale shared
//!   by the panels, with the support points, the rollout and the goal;
//! - [`line_charts`]: lines over a numeric x axis (log-scaled if asked), one per target type,
//!   solid or dashed (the sample-efficiency figure: success against target samples).
//!
//! Box plots follow Tukey: the box spans the quartiles (linear interpolation between order
//! statistics, [`fwpi::study::stats::quantile`]), the line is the median, the whiskers reach the most
//! extreme observation within 1.5 IQR of the box, and points beyond are drawn as outliers
//! (hollow circles). Boxes of at most 60 runs (every box of the default study) show every
//! observation as a small dot too, spread sideways in a fixed pattern so that equal values stay
//! visible.

use std::path::Path;

use fwpi::TargetType;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use fwpi::study::stats::box_stats;

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

const FONT: &str = "sans-serif";

/// Up to this many observations a box also shows every observation as a dot.
const FEW_RUNS: usize = 60;

mod axes;
mod boxplot;
mod colours;
mod contour;
mod heatmap;
mod lines;

pub use axes::{short_number, tick_formatter};
pub use boxplot::{box_plots, sensitivity_plot};
pub use colours::{diverging, target_colour, viridis};
pub use contour::value_contours;
pub use heatmap::correlation_heatmaps;
pub use lines::{Line, LinePanel, line_charts};

#[allow(unused_imports)] // Siblings share their helpers through this module.
use self::{axes::*, boxplot::*, colours::*, contour::*, heatmap::*, lines::*};

/// The values of one box.
#[derive(Debug, Clone)]
pub struct BoxSeries {
    /// Target type (colour and legend).
    pub target: TargetType,
    /// Observations (non-finite ones are ignored).
    pub values: Vec<f64>,
    /// Lines of text written above the box, top line first (e.g. the success rate).
    pub notes: Vec<String>,
}

/// A labelled position on the x axis with one box per series.
#[derive(Debug, Clone)]
pub struct BoxGroup {
    /// The x label.
    pub label: String,
    /// The boxes, left to right.
    pub series: Vec<BoxSeries>,
}

/// A dashed horizontal reference line.
#[derive(Debug, Clone)]
pub struct RefLine {
    /// Where it lies on the y axis.
    pub value: f64,
    /// Its legend entry.
    pub label: String,
}

/// Corner of the plotting area that holds the legend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// Upper right.
    UpperRight,
    /// Lower right.
    LowerRight,
}

impl Corner {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Corner::UpperRight => SeriesLabelPosition::UpperRight,
            Corner::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

/// One chart of box plots.
#[derive(Debug, Clone)]
pub struct BoxPanel {
    /// Chart title.
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// The groups along the x axis.
    pub groups: Vec<BoxGroup>,
    /// Dashed reference lines (with a legend entry each).
    pub ref_lines: Vec<RefLine>,
    /// Draw a legend of the target colours (useful when a group holds several boxes).
    pub target_legend: bool,
    /// Where the legend goes.
    pub legend: Corner,
}

/// Success rates (fractions) of one target type, one per box group (None where unknown).
#[derive(Debug, Clone)]
pub struct RateSeries {
    /// Target type.
    pub target: TargetType,
    /// Per group of the box panel: the rate in [0, 1].
    pub rates: Vec<Option<f64>>,
}

/// One panel of corr(G).
#[derive(Debug, Clone)]
pub struct Heatmap {
    /// Panel title (the output dimension).
    pub title: String,
    /// Member labels (T, SA, SB, …).
    pub labels: Vec<String>,
    /// The M × M matrix, row-major.
    pub values: Vec<Vec<f64>>,
}

/// A value function on a regular grid.
#[derive(Debug, Clone)]
pub struct ValuePanel {
    /// Panel title.
    pub title: String,
    /// x axis description.
    pub x_label: String,
    /// y axis description.
    pub y_label: String,
    /// Grid coordinates along x (ascending, n_x of them).
    pub x: Vec<f64>,
    /// Grid coordinates along y (ascending, n_y of them).
    pub y: Vec<f64>,
    /// Values, `values[iy * n_x + ix]` at `(x[ix], y[iy])`.
    pub values: Vec<f64>,
    /// Support points (drawn as dots).
    pub support: Vec<(f64, f64)>,
    /// The rollout's states (drawn as a line).
    pub trajectory: Vec<(f64, f64)>,
    /// The goal (drawn as a cross).
    pub goal: Option<(f64, f64)>,
}
