//! The sweep file (`stress/*.toml`): axes, sampling, failure rule, thresholds, plots.
//!
//! Every axis is a list, a range (`{ from, to, step }` or `{ from, to, count }`) or, for
//! numeric axes, a distribution (`{ uniform = [lo, hi] }`, `{ normal = [mean, std] }`).
//! Lists and ranges make the grid; distributions are drawn afresh for each of the
//! `samples` draws. A sweep runs every grid cell for every draw, so a pure grid has no
//! distributions, a pure Monte Carlo sample has only single-valued lists, and both mix.
//!
//! The axes themselves (keys, ranges, defaults) are the rows of [`super::axes::AXES`].
//! serde reads each axis's value into one of those shapes ([`AxisFile`]); the checks
//! here then turn it into values, naming the file, the key and what is allowed.
//!
//! The file's shapes as serde reads them are in `file`, the loading and the axes'
//! checks in `load`, the thresholds' and plots' checks in `rules` (private modules;
//! their public items are re-exported here).

mod checks;
mod file;
mod load;
mod rules;

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

pub use super::axes::{AxisKind, AxisName, AxisSpec, Names, RoadKind, AXES};
use crate::metrics::MetricName;
pub use file::{AxisFile, CountRange, FilterFile, NormalFile, RangeFile, Scalar, StepRange, Table, UniformFile};

/// Most runs a sweep may define.
pub const MAX_RUNS: u64 = 1_000_000;

/// A numeric distribution, drawn once per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Uniform on `[lo, hi)`.
    Uniform {
        /// Low end.
        lo: f64,
        /// High end.
        hi: f64,
    },
    /// Normal, redrawn until inside the axis's allowed range.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        std: f64,
    },
}

/// An axis's values.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisValues {
    /// Grid values of a text axis.
    Text(Vec<String>),
    /// Grid values of a numeric axis.
    Numbers(Vec<f64>),
    /// Drawn per sample.
    Distribution(Distribution),
    /// An absent axis without a default value: the planner rate's (each scenario's own
    /// rate), the generated road's shape's (none: straight, unbanked, smooth).
    ScenarioDefault,
}

impl AxisValues {
    /// Number of grid values (1 for a distribution or a default).
    pub fn grid_len(&self) -> usize {
        match self {
            Self::Text(v) => v.len(),
            Self::Numbers(v) => v.len(),
            Self::Distribution(_) | Self::ScenarioDefault => 1,
        }
    }
}

/// One axis of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Which.
    pub name: AxisName,
    /// Its values.
    pub values: AxisValues,
}

impl Axis {
    /// Whether the sweep varies this axis (more than one grid value, or drawn).
    pub fn is_swept(&self) -> bool {
        matches!(self.values, AxisValues::Distribution(_)) || self.values.grid_len() > 1
    }
}

/// A statistic over a cell's runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Statistic {
    /// Median.
    P50,
    /// 95th percentile.
    P95,
    /// Largest.
    Max,
    /// Mean.
    Mean,
}

impl Statistic {
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Self::P50 => "p50",
            Self::P95 => "p95",
            Self::Max => "max",
            Self::Mean => "mean",
        }
    }
}

/// Which values of an axis a threshold looks at.
#[derive(Debug, Clone, PartialEq)]
pub enum Filter {
    /// Numbers in `[min, max]` (either end open when absent).
    Range {
        /// Lowest value included.
        min: Option<f64>,
        /// Highest value included.
        max: Option<f64>,
    },
    /// Exactly these names.
    Names(Vec<String>),
}

/// A pass/fail rule on the results: in every cell, `statistic(metric) <= max`.
#[derive(Debug, Clone, PartialEq)]
pub struct Threshold {
    /// What the rule says, for messages.
    pub name: String,
    /// The controller it applies to (`None`: each controller, separately).
    pub controller: Option<String>,
    /// The metric.
    pub metric: MetricName,
    /// The statistic over the cell's runs.
    pub statistic: Statistic,
    /// The limit, in the metric's unit.
    pub max: f64,
    /// Axes whose values split the runs into cells (besides the controller).
    pub per: Vec<AxisName>,
    /// Which runs count.
    pub filters: Vec<(AxisName, Filter)>,
}

/// What to plot.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotSpec {
    /// The metric plotted.
    pub metric: MetricName,
    /// The x axis of the metric-against-axis plot.
    pub x: AxisName,
    /// The two axes of the heatmaps, or `None` to skip them.
    pub heatmap: Option<(AxisName, AxisName)>,
}

/// Values a command line sets over a sweep file's (`stress --seed --control-rate
/// --physics-rate`; the same flags of `run --sweep` replay one of its runs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SweepOverrides {
    /// The sweep seed, over the file's `seed`.
    pub seed: Option<u64>,
    /// Control rate, Hz, over the file's `control_rate_hz`.
    pub control_rate_hz: Option<f64>,
    /// Physics rate, Hz, over the file's `physics_rate_hz`.
    pub physics_rate_hz: Option<f64>,
}

impl SweepOverrides {
    /// The flags that set these values (` --seed 3 --control-rate 50`), empty when none.
    pub fn flags(&self) -> String {
        let mut flags = String::new();
        if let Some(seed) = self.seed {
            flags.push_str(&format!(" --seed {seed}"));
        }
        if let Some(rate) = self.control_rate_hz {
            flags.push_str(&format!(" --control-rate {rate}"));
        }
        if let Some(rate) = self.physics_rate_hz {
            flags.push_str(&format!(" --physics-rate {rate}"));
        }
        flags
    }
}

/// A loaded, checked sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The file it came from.
    pub path: PathBuf,
    /// What the sweep is for.
    pub description: String,
    /// The sweep seed: every run's seed and draws derive from it and the run's sample.
    pub seed: u64,
    /// Draws per grid cell.
    pub samples: u64,
    /// `true` (default): draw k is the same in every grid cell (seed and drawn values
    /// come from the draw number: common random numbers, so controllers and cells are
    /// compared on the same roads and noise). `false`: every run has its own, from its
    /// run index.
    pub common_draws: bool,
    /// Control rate of every run, Hz.
    pub control_rate_hz: f64,
    /// Physics rate of every run, Hz (the file's `physics_rate_hz`; default
    /// [`crate::sim::DEFAULT_PHYSICS_RATE_HZ`]).
    pub physics_rate_hz: f64,
    /// The path follower that steers every run (the file's `path_follower`: `none`,
    /// the default, `pure-pursuit` or `stanley`; a sweep over curved roads needs one).
    pub path_follower: crate::control::lateral::PathFollowerKind,
    /// What the command line set over the file's values (`stress --seed`, ...): the
    /// flags a replay of one of its runs needs.
    pub overrides: SweepOverrides,
    /// Heightfield cell size of the generated roads, m.
    pub cell_size_m: f64,
    /// A run is a failure when its RMS error exceeds this, km/h (or the physics failed).
    pub failure_rms_error_kmh: f64,
    /// Every axis, in canonical order.
    pub axes: Vec<Axis>,
    /// Pass/fail rules.
    pub thresholds: Vec<Threshold>,
    /// Plots.
    pub plots: PlotSpec,
    /// A controller's settings file instead of its own in `controllers/`, by controller
    /// name (the file's `[controller_config]` table; paths as the axes' are).
    pub controller_config: BTreeMap<String, PathBuf>,
}

/// Default heightfield cell size of generated roads, m (as `terrains/undulating.toml`:
/// fine enough that the chord grade stays within 0.07 degree of the road's).
pub const GENERATED_ROAD_CELL_SIZE_M: f64 = 0.25;
impl Sweep {
    /// Sets the command line's values over the file's (each within the range the
    /// file's key has: the flags' parsers check it) and remembers them for replays.
    pub fn apply(&mut self, overrides: SweepOverrides) {
        if let Some(seed) = overrides.seed {
            self.seed = seed;
        }
        if let Some(rate) = overrides.control_rate_hz {
            self.control_rate_hz = rate;
        }
        if let Some(rate) = overrides.physics_rate_hz {
            self.physics_rate_hz = rate;
        }
        self.overrides = overrides;
    }

    /// The axis `name`.
    pub fn axis(&self, name: AxisName) -> &Axis {
        &self.axes[name.index()]
    }

    /// Grid cells: the product of the grid axes' lengths, the road with the generated
    /// road's grade and wavelength counting as [`Sweep::road_cells`].
    pub fn cells(&self) -> u64 {
        cells(&self.axes) as u64
    }

    /// Total runs: cells x samples.
    pub fn runs(&self) -> u64 {
        self.cells() * self.samples
    }

    /// How the drawn axes are sampled, a sentence for the report; `None` without one.
    pub fn sampling_rule(&self) -> Option<String> {
        let drawn: Vec<&str> = self
            .axes
            .iter()
            .filter(|a| matches!(a.values, AxisValues::Distribution(_)))
            .map(|a| a.name.key())
            .collect();
        if drawn.is_empty() {
            return None;
        }
        let (axes, n) = (drawn.join(", "), self.samples);
        Some(if self.common_draws {
            format!(
                "{axes} drawn {n} times, the same {n} draws in every cell (common_draws = true: draw k meets the same \
                 values, noise and road in each cell); common_draws = false draws anew for every run"
            )
        } else {
            format!("{axes} drawn anew for every run, {n} per cell (common_draws = false)")
        })
    }

    /// The names listed on a text axis.
    pub fn names(&self, name: AxisName) -> Vec<String> {
        match &self.axis(name).values {
            AxisValues::Text(v) => v.clone(),
            _ => Vec::new(),
        }
    }
}

/// [`Sweep::road_cells`] of these axes (in canonical order).
pub(super) fn road_cells(axes: &[Axis]) -> u64 {
    let len = |name: AxisName| axes[name.index()].values.grid_len() as u64;
    let per_generated: u64 = AxisName::GENERATED_ROAD_AXES.into_iter().map(len).product();
    match &axes[AxisName::ROAD.index()].values {
        AxisValues::Text(roads) => roads
            .iter()
            .map(|r| {
                if RoadKind::from_name(r).is_some() {
                    per_generated
                } else {
                    1
                }
            })
            .sum(),
        _ => per_generated,
    }
}

/// [`Sweep::cells`] of these axes (in canonical order), unbounded.
fn cells(axes: &[Axis]) -> u128 {
    axes.iter()
        .filter(|a| a.name != AxisName::ROAD && !a.name.is_generated_road_axis())
        .map(|a| a.values.grid_len() as u128)
        .product::<u128>()
        * road_cells(axes) as u128
}

/// The values an absent axis with a default takes (the controller axis, whose default
/// is every known controller, reads as an empty list).
pub(super) fn absent_values(name: AxisName) -> AxisValues {
    match *name.kind() {
        AxisKind::Text { default, .. } => {
            AxisValues::Text(default.unwrap_or_default().iter().map(|s| s.to_string()).collect())
        }
        AxisKind::Number { default: Some(x), .. } => AxisValues::Numbers(vec![x]),
        AxisKind::Number { default: None, .. } => AxisValues::ScenarioDefault,
    }
}
