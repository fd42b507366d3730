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

use std::collections::{BTreeMap, HashSet};
use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer};

pub use super::axes::{AxisKind, AxisName, AxisSpec, Names, RoadKind, AXES};
use crate::config::{read_toml, Checker, ConfigError};
use crate::control::KnownControllers;
use crate::metrics::MetricName;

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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    description: String,
    seed: u64,
    #[serde(default)]
    samples: Option<u64>,
    #[serde(default)]
    common_draws: Option<bool>,
    #[serde(default)]
    control_rate_hz: Option<f64>,
    #[serde(default)]
    physics_rate_hz: Option<f64>,
    #[serde(default)]
    path_follower: Option<String>,
    #[serde(default)]
    cell_size_m: Option<f64>,
    failure_rms_error_kmh: f64,
    #[serde(default)]
    axes: BTreeMap<String, AxisFile>,
    #[serde(default)]
    thresholds: Vec<ThresholdFile>,
    #[serde(default)]
    plots: Option<PlotsFile>,
    #[serde(default)]
    controller_config: BTreeMap<String, PathBuf>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdFile {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    controller: Option<String>,
    metric: String,
    statistic: Statistic,
    max: f64,
    #[serde(default)]
    per: Vec<String>,
    #[serde(default, rename = "where")]
    filters: BTreeMap<String, FilterFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlotsFile {
    #[serde(default)]
    metric: Option<String>,
    #[serde(default)]
    x: Option<String>,
    #[serde(default)]
    heatmap: Option<Vec<String>>,
}

/// A number or a name, as written in a sweep file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Scalar {
    /// A number (TOML integers too).
    Number(f64),
    /// A name.
    Name(String),
}

impl fmt::Display for Scalar {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Number(x) => write!(f, "{x}"),
            Self::Name(s) => write!(f, "\"{s}\""),
        }
    }
}

/// `T` read from a table only. serde also reads a struct from an array of its fields,
/// which would make `[[1, 2]]` a `{ uniform = [1, 2] }`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table<T>(pub T);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Table<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> serde::de::Visitor<'de> for Visitor<T> {
            type Value = Table<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Table<T>, A::Error> {
                T::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(Table)
            }
        }
        d.deserialize_map(Visitor(PhantomData))
    }
}

/// `{ from, to, step }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRange {
    /// First value.
    pub from: f64,
    /// Last value (when a whole number of steps from `from`).
    pub to: f64,
    /// Step.
    pub step: f64,
}

/// `{ from, to, count }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountRange {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values, evenly spaced (read as a number, so that `2.5` is refused by
    /// the checks with the key named).
    pub count: f64,
}

/// `{ uniform = [lo, hi] }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UniformFile {
    /// `[lo, hi]`.
    pub uniform: (f64, f64),
}

/// `{ normal = [mean, std] }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalFile {
    /// `[mean, std]`.
    pub normal: (f64, f64),
}

/// An axis's value as written in a sweep file, before its checks.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum AxisFile {
    /// One value.
    One(Scalar),
    /// A list of values.
    List(Vec<Scalar>),
    /// `{ from, to, step }`.
    Step(Table<StepRange>),
    /// `{ from, to, count }`.
    Count(Table<CountRange>),
    /// `{ uniform = [lo, hi] }`.
    Uniform(Table<UniformFile>),
    /// `{ normal = [mean, std] }`.
    Normal(Table<NormalFile>),
    /// None of these: refused by the checks, which say what is wrong where.
    Other(toml::Value),
}

impl fmt::Display for AxisFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::One(s) => write!(f, "{s}"),
            Self::List(v) => {
                let items: Vec<String> = v.iter().map(Scalar::to_string).collect();
                write!(f, "[{}]", items.join(", "))
            }
            Self::Step(Table(r)) => write!(f, "{{ from = {}, to = {}, step = {} }}", r.from, r.to, r.step),
            Self::Count(Table(r)) => write!(f, "{{ from = {}, to = {}, count = {} }}", r.from, r.to, r.count),
            Self::Uniform(Table(u)) => write!(f, "{{ uniform = [{}, {}] }}", u.uniform.0, u.uniform.1),
            Self::Normal(Table(n)) => write!(f, "{{ normal = [{}, {}] }}", n.normal.0, n.normal.1),
            Self::Other(v) => write!(f, "{v}"),
        }
    }
}

/// `{ min, max }`, either end optional.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeFile {
    /// Lowest value included.
    #[serde(default)]
    pub min: Option<f64>,
    /// Highest value included.
    #[serde(default)]
    pub max: Option<f64>,
}

/// A threshold's `where` rule for one axis, as written, before its checks.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum FilterFile {
    /// One name.
    Name(String),
    /// Names.
    Names(Vec<String>),
    /// A numeric range.
    Range(Table<RangeFile>),
    /// None of these: refused by the checks.
    Other(toml::Value),
}

impl fmt::Display for FilterFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Name(s) => write!(f, "\"{s}\""),
            Self::Names(v) => {
                let items: Vec<String> = v.iter().map(|s| format!("\"{s}\"")).collect();
                write!(f, "[{}]", items.join(", "))
            }
            Self::Range(Table(r)) => {
                let ends: Vec<String> = [("min", r.min), ("max", r.max)]
                    .iter()
                    .filter_map(|(k, v)| v.map(|v| format!("{k} = {v}")))
                    .collect();
                write!(f, "{{ {} }}", ends.join(", "))
            }
            Self::Other(v) => write!(f, "{v}"),
        }
    }
}

/// Default heightfield cell size of generated roads, m (as `terrains/undulating.toml`:
/// fine enough that the chord grade stays within 0.07 degree of the road's).
pub const GENERATED_ROAD_CELL_SIZE_M: f64 = 0.25;

impl Sweep {
    /// Loads and checks a sweep file. `controllers` are the controller names the caller
    /// can run: the `controller` axis and the thresholds may name only these, and an
    /// absent `controller` axis runs all of them, in this order. Names of data files
    /// (vehicles, scenarios) are checked by the caller, which loads them.
    pub fn load<S: AsRef<str>>(path: &Path, controllers: &[S]) -> Result<Self, ConfigError> {
        Self::load_known(path, &KnownControllers::with_builtin_schemes(controllers))
    }

    /// [`Sweep::load`] against a registry's names and schemes
    /// ([`crate::control::ControllerRegistry::known`]): the `controller` axis may name
    /// any controller the registry can make.
    pub fn load_known(path: &Path, controllers: &KnownControllers) -> Result<Self, ConfigError> {
        let file: SweepFile = read_toml(path)?;
        let c = Checker::new(path);
        let samples = file.samples.unwrap_or(1);
        if samples == 0 {
            return Err(c.error("samples", 0, "must be at least 1"));
        }
        let (rate_lo, rate_hi) = crate::closed_loop::CONTROL_RATE_RANGE_HZ;
        let control_rate_hz = c.range(
            "control_rate_hz",
            file.control_rate_hz
                .unwrap_or(crate::closed_loop::DEFAULT_CONTROL_RATE_HZ),
            rate_lo,
            rate_hi,
            "Hz",
        )?;
        let (physics_lo, physics_hi) = crate::experiment::PHYSICS_RATE_RANGE_HZ;
        let physics_rate_hz = c.range(
            "physics_rate_hz",
            file.physics_rate_hz.unwrap_or(crate::sim::DEFAULT_PHYSICS_RATE_HZ),
            physics_lo,
            physics_hi,
            "Hz",
        )?;
        let path_follower = match &file.path_follower {
            None => crate::control::lateral::PathFollowerKind::None,
            Some(name) => name.parse().map_err(|e: String| c.error("path_follower", name, &e))?,
        };
        let (cell_lo, cell_hi) = crate::terrain::CELL_SIZE_RANGE_M;
        let cell_size_m = c.range(
            "cell_size_m",
            file.cell_size_m.unwrap_or(GENERATED_ROAD_CELL_SIZE_M),
            cell_lo,
            cell_hi,
            "m",
        )?;
        let failure_rms_error_kmh =
            c.range_open_low("failure_rms_error_kmh", file.failure_rms_error_kmh, 0.0, 1e3, "km/h")?;
        for key in file.axes.keys() {
            if AxisName::from_key(key).is_none() {
                return Err(c.error(
                    &format!("axes.{key}"),
                    "(an axis)",
                    format!("unknown axis; known: {}", axis_keys()),
                ));
            }
        }
        let mut axes = Vec::with_capacity(AXES.len());
        for name in AxisName::all() {
            let values = match file.axes.get(name.key()) {
                Some(v) => parse_axis(&c, name, v, controllers)?,
                None => default_values(&c, name, controllers)?,
            };
            axes.push(Axis { name, values });
        }
        let has_draws = axes.iter().any(|a| matches!(a.values, AxisValues::Distribution(_)));
        if has_draws && file.samples.is_none() {
            return Err(c.error("samples", "(absent)", "must be given when an axis is a distribution"));
        }
        let cells = cells(&axes);
        if cells * samples as u128 > MAX_RUNS as u128 {
            return Err(c.error(
                "axes",
                format!("{cells} cells x {samples} samples"),
                format!("a sweep may define at most {MAX_RUNS} runs"),
            ));
        }
        let thresholds = file
            .thresholds
            .iter()
            .enumerate()
            .map(|(i, t)| parse_threshold(&c, i, t, controllers))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, t) in thresholds.iter().enumerate() {
            check_threshold_names(&c, i, t, &axes)?;
        }
        let plots = parse_plots(&c, file.plots.as_ref(), &axes)?;
        let swept = match &axes[AxisName::CONTROLLER.index()].values {
            AxisValues::Text(names) => names.clone(),
            _ => Vec::new(),
        };
        if let Some(name) = file.controller_config.keys().find(|n| !swept.contains(n)) {
            return Err(c.error(
                &format!("controller_config.{name}"),
                format!("\"{}\"", file.controller_config[name].display()),
                format!("names no controller on the controller axis ({})", swept.join(", ")),
            ));
        }
        Ok(Self {
            path: path.to_owned(),
            description: file.description,
            seed: file.seed,
            samples,
            common_draws: file.common_draws.unwrap_or(true),
            control_rate_hz,
            physics_rate_hz,
            path_follower,
            overrides: SweepOverrides::default(),
            cell_size_m,
            failure_rms_error_kmh,
            axes,
            thresholds,
            plots,
            controller_config: file.controller_config,
        })
    }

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

fn axis_keys() -> String {
    AxisName::all().map(AxisName::key).collect::<Vec<_>>().join(", ")
}

/// The names a text axis accepts (`None`: any, checked by the caller).
fn allowed_names(names: Names, controllers: &KnownControllers) -> Option<Vec<String>> {
    match names {
        Names::Files | Names::Roads => None,
        Names::Fixed(n) => Some(n.iter().map(|s| s.to_string()).collect()),
        Names::Controllers => Some(controllers.names().to_vec()),
    }
}

/// The values of an absent axis.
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

fn default_values(c: &Checker, name: AxisName, controllers: &KnownControllers) -> Result<AxisValues, ConfigError> {
    Ok(match *name.kind() {
        AxisKind::Text {
            default: Some(names), ..
        } => AxisValues::Text(names.iter().map(|s| s.to_string()).collect()),
        AxisKind::Text {
            default: None, names, ..
        } => {
            let all = allowed_names(names, controllers).unwrap_or_default();
            if all.is_empty() {
                return Err(c.error(
                    &format!("axes.{}", name.key()),
                    "(absent)",
                    "must be given: there are no names to default to",
                ));
            }
            AxisValues::Text(all)
        }
        AxisKind::Number { default: Some(x), .. } => AxisValues::Numbers(vec![x]),
        AxisKind::Number { default: None, .. } => AxisValues::ScenarioDefault,
    })
}

/// The error for an array that serde could not read as a list because an element is
/// not of the kind `ok` accepts: names the first such element.
fn bad_element(c: &Checker, key: &str, a: &[toml::Value], ok: fn(&toml::Value) -> bool, allowed: &str) -> ConfigError {
    match a.iter().position(|v| !ok(v)) {
        Some(i) => c.error(&format!("{key}[{i}]"), &a[i], allowed),
        None => c.error(key, toml::Value::Array(a.to_vec()), allowed),
    }
}

fn is_number(v: &toml::Value) -> bool {
    matches!(v, toml::Value::Float(_) | toml::Value::Integer(_))
}

const AXIS_SHAPES: &str = "{ from, to, step }, { from, to, count }, { uniform = [lo, hi] } or { normal = [mean, std] }";

/// The error for a table that is none of the axis shapes.
fn bad_table(c: &Checker, key: &str, t: &toml::Table) -> ConfigError {
    let keys: Vec<&str> = t.keys().map(String::as_str).collect();
    if let ["uniform" | "normal"] = keys.as_slice() {
        let k = format!("{key}.{}", keys[0]);
        return c.error(&k, &t[keys[0]], "must be two numbers, [a, b]");
    }
    if let Some((k, v)) = t
        .iter()
        .find(|(k, v)| ["from", "to", "step", "count"].contains(&k.as_str()) && !is_number(v))
    {
        return c.error(&format!("{key}.{k}"), v, "must be a number");
    }
    if keys.iter().all(|k| ["from", "to", "step", "count"].contains(k)) {
        if let Some(k) = ["from", "to"].into_iter().find(|k| !t.contains_key(*k)) {
            return c.error(&format!("{key}.{k}"), "(absent)", "is required");
        }
    }
    c.error(
        key,
        format!("{{ {} }}", keys.join(", ")),
        format!("a table axis must be {AXIS_SHAPES}"),
    )
}

fn parse_axis(
    c: &Checker,
    name: AxisName,
    v: &AxisFile,
    controllers: &KnownControllers,
) -> Result<AxisValues, ConfigError> {
    let key = format!("axes.{}", name.key());
    match *name.kind() {
        AxisKind::Text { names, .. } => {
            let list: Vec<String> = match v {
                AxisFile::One(Scalar::Name(s)) => vec![s.clone()],
                AxisFile::List(items) => items
                    .iter()
                    .enumerate()
                    .map(|(i, item)| match item {
                        Scalar::Name(s) => Ok(s.clone()),
                        other => Err(c.error(&format!("{key}[{i}]"), other, "must be a name (a string)")),
                    })
                    .collect::<Result<_, _>>()?,
                AxisFile::Other(toml::Value::Array(a)) => {
                    return Err(bad_element(
                        c,
                        &key,
                        a,
                        toml::Value::is_str,
                        "must be a name (a string)",
                    ))
                }
                other => return Err(c.error(&key, other, "must be a list of names")),
            };
            let known = matches!(names, Names::Controllers).then_some(controllers);
            let list = if matches!(names, Names::Files | Names::Roads) {
                expand_globs(c, &key, list)?
            } else {
                list
            };
            text_values(c, &key, &list, allowed_names(names, controllers), known)
        }
        AxisKind::Number { lo, hi, unit, .. } => {
            let values = match v {
                AxisFile::One(Scalar::Number(x)) => vec![c.range(&key, *x, lo, hi, unit)?],
                AxisFile::List(items) => {
                    let mut out = Vec::with_capacity(items.len());
                    for (i, item) in items.iter().enumerate() {
                        let k = format!("{key}[{i}]");
                        match item {
                            Scalar::Number(x) => out.push(c.range(&k, *x, lo, hi, unit)?),
                            other => return Err(c.error(&k, other, "must be a number")),
                        }
                    }
                    out
                }
                AxisFile::Step(Table(r)) => {
                    check_from_to(c, &key, r.from, r.to, lo, hi, unit)?;
                    step_values(c, &key, r)?
                }
                AxisFile::Count(Table(r)) => {
                    check_from_to(c, &key, r.from, r.to, lo, hi, unit)?;
                    count_values(c, &key, r)?
                }
                AxisFile::Uniform(Table(UniformFile { uniform: (a, b) })) => {
                    let k = format!("{key}.uniform");
                    c.range(&k, *a, lo, hi, unit)?;
                    c.range(&k, *b, lo, hi, unit)?;
                    if b <= a {
                        return Err(c.error(
                            &k,
                            format!("[{a}, {b}]"),
                            "is inverted or empty: the low end must be below the high end",
                        ));
                    }
                    return Ok(AxisValues::Distribution(Distribution::Uniform { lo: *a, hi: *b }));
                }
                AxisFile::Normal(Table(NormalFile { normal: (mean, std) })) => {
                    let k = format!("{key}.normal");
                    c.range(&k, *mean, lo, hi, unit)?;
                    if !(std.is_finite() && *std > 0.0 && *std <= hi - lo) {
                        return Err(c.error(
                            &k,
                            format!("[{mean}, {std}]"),
                            format!("the standard deviation must be in (0, {}]", hi - lo),
                        ));
                    }
                    return Ok(AxisValues::Distribution(Distribution::Normal {
                        mean: *mean,
                        std: *std,
                    }));
                }
                AxisFile::Other(toml::Value::Table(t)) => return Err(bad_table(c, &key, t)),
                AxisFile::Other(toml::Value::Array(a)) => {
                    return Err(bad_element(c, &key, a, is_number, "must be a number"))
                }
                other => return Err(c.error(&key, other, format!("must be a number, a list, {AXIS_SHAPES}"))),
            };
            if values.is_empty() {
                return Err(c.error(&key, "[]", "must list at least one value"));
            }
            // A set of the values seen, so a long list is checked in linear time (the
            // values are finite; `+ 0.0` makes -0 and 0 one value, as `==` has them).
            let mut seen = HashSet::with_capacity(values.len());
            for (i, w) in values.iter().enumerate() {
                if !seen.insert((w + 0.0).to_bits()) {
                    return Err(c.error(&format!("{key}[{i}]"), w, "is listed twice"));
                }
            }
            Ok(AxisValues::Numbers(values))
        }
    }
}

/// File names with a glob pattern (`*`, `?`, `[`: e.g. `terrains/survey/*.toml`)
/// replaced by the paths they match, sorted; the others as they are.
fn expand_globs(c: &Checker, key: &str, list: Vec<String>) -> Result<Vec<String>, ConfigError> {
    let mut out = Vec::with_capacity(list.len());
    for (i, name) in list.into_iter().enumerate() {
        if !name.contains(['*', '?', '[']) {
            out.push(name);
            continue;
        }
        let k = format!("{key}[{i}]");
        let paths =
            glob::glob(&name).map_err(|e| c.error(&k, format!("\"{name}\""), format!("is not a glob pattern: {e}")))?;
        let mut matched: Vec<String> = Vec::new();
        for p in paths {
            let p = p.map_err(|e| c.error(&k, format!("\"{name}\""), format!("cannot be listed: {e}")))?;
            if p.is_file() {
                matched.push(p.to_string_lossy().into_owned());
            }
        }
        if matched.is_empty() {
            return Err(c.error(&k, format!("\"{name}\""), "matches no file"));
        }
        matched.sort();
        out.extend(matched);
    }
    Ok(out)
}

/// A range's ends: each in the axis's range, and not inverted.
fn check_from_to(c: &Checker, key: &str, from: f64, to: f64, lo: f64, hi: f64, unit: &str) -> Result<(), ConfigError> {
    c.range(&format!("{key}.from"), from, lo, hi, unit)?;
    c.range(&format!("{key}.to"), to, lo, hi, unit)?;
    if to < from {
        return Err(c.error(
            key,
            format!("from {from} to {to}"),
            "is an inverted range: `to` must not be below `from`",
        ));
    }
    Ok(())
}

fn step_values(c: &Checker, key: &str, r: &StepRange) -> Result<Vec<f64>, ConfigError> {
    let StepRange { from, to, step } = *r;
    if !(step.is_finite() && step > 0.0) {
        return Err(c.error(&format!("{key}.step"), step, "must be a positive number"));
    }
    let intervals = ((to - from) / step + 1e-9).floor();
    if intervals.is_nan() || intervals >= MAX_RUNS as f64 {
        return Err(c.error(
            &format!("{key}.step"),
            crate::config::Number(step),
            format!("makes more than {MAX_RUNS} values"),
        ));
    }
    let n = intervals as u64 + 1;
    // Values a rounding error past `to` (0.1 * 3) are `to` itself.
    let snap = |x: f64| {
        if (x - to).abs() <= 1e-9 * to.abs().max(1.0) {
            to
        } else {
            x
        }
    };
    Ok((0..n).map(|k| snap(from + k as f64 * step)).collect())
}

fn count_values(c: &Checker, key: &str, r: &CountRange) -> Result<Vec<f64>, ConfigError> {
    let CountRange { from, to, count } = *r;
    if !(count >= 1.0 && count.fract() == 0.0 && count <= MAX_RUNS as f64) || (count == 1.0 && to > from) {
        return Err(c.error(
            &format!("{key}.count"),
            count,
            "must be a whole number >= 2 (1 only when from = to)",
        ));
    }
    let n = count as u64;
    Ok((0..n)
        .map(|k| {
            if n == 1 {
                from
            } else {
                from + (to - from) * k as f64 / (n - 1) as f64
            }
        })
        .collect())
}

fn text_values(
    c: &Checker,
    key: &str,
    names: &[String],
    allowed: Option<Vec<String>>,
    controllers: Option<&KnownControllers>,
) -> Result<AxisValues, ConfigError> {
    if names.is_empty() {
        return Err(c.error(key, "[]", "must list at least one name"));
    }
    let mut seen = HashSet::with_capacity(names.len());
    for (i, n) in names.iter().enumerate() {
        if let Some(allowed) = &allowed {
            let ok = match controllers {
                Some(known) => known.knows(n),
                None => allowed.contains(n),
            };
            if !ok {
                let one_of = match controllers {
                    Some(known) => known.describe(),
                    None => allowed.join(", "),
                };
                return Err(c.error(
                    &format!("{key}[{i}]"),
                    format!("\"{n}\""),
                    format!("must be one of {one_of}"),
                ));
            }
        }
        if !seen.insert(n.as_str()) {
            return Err(c.error(&format!("{key}[{i}]"), format!("\"{n}\""), "is listed twice"));
        }
    }
    Ok(AxisValues::Text(names.to_vec()))
}

fn axis_key(c: &Checker, key: &str, name: &str) -> Result<AxisName, ConfigError> {
    AxisName::from_key(name)
        .ok_or_else(|| c.error(key, format!("\"{name}\""), format!("must be an axis: {}", axis_keys())))
}

fn metric_name(c: &Checker, key: &str, metric: &str) -> Result<MetricName, ConfigError> {
    MetricName::from_name(metric).ok_or_else(|| {
        let names: Vec<&str> = MetricName::ALL.iter().map(|m| m.name()).collect();
        c.error(
            key,
            format!("\"{metric}\""),
            format!("must be one of {}", names.join(", ")),
        )
    })
}

fn parse_filter(c: &Checker, k: &str, name: AxisName, rule: &FilterFile) -> Result<Filter, ConfigError> {
    Ok(match (name.is_numeric(), rule) {
        (false, FilterFile::Names(v)) if v.is_empty() => {
            return Err(c.error(k, "[]", "must list at least one name"));
        }
        (false, FilterFile::Names(v)) => Filter::Names(v.clone()),
        (false, FilterFile::Name(s)) => Filter::Names(vec![s.clone()]),
        (false, FilterFile::Other(toml::Value::Array(a))) => {
            return Err(bad_element(c, k, a, toml::Value::is_str, "must list names"));
        }
        (false, other) => return Err(c.error(k, other, "must be a name or a list of names")),
        (true, FilterFile::Range(Table(RangeFile { min, max }))) => {
            for (b, v) in [("min", min), ("max", max)] {
                if v.is_some_and(|x| !x.is_finite()) {
                    return Err(c.error(&format!("{k}.{b}"), v.unwrap_or_default(), "must be a finite number"));
                }
            }
            if let (Some(lo), Some(hi)) = (min, max) {
                if hi < lo {
                    return Err(c.error(k, format!("min {lo} max {hi}"), "is an inverted range"));
                }
            }
            Filter::Range { min: *min, max: *max }
        }
        (true, FilterFile::Other(toml::Value::Table(r))) => {
            if let Some(extra) = r.keys().find(|b| *b != "min" && *b != "max") {
                return Err(c.error(
                    &format!("{k}.{extra}"),
                    "(a key)",
                    "unknown: a range filter has `min` and `max`",
                ));
            }
            match r.iter().find(|(_, v)| !is_number(v)) {
                Some((b, v)) => return Err(c.error(&format!("{k}.{b}"), v, "must be a number")),
                None => return Err(c.error(k, r, "must be { min = .., max = .. }")),
            }
        }
        (true, other) => return Err(c.error(k, other, "must be { min = .., max = .. }")),
    })
}

fn parse_threshold(
    c: &Checker,
    i: usize,
    t: &ThresholdFile,
    controllers: &KnownControllers,
) -> Result<Threshold, ConfigError> {
    let key = |k: &str| format!("thresholds[{i}].{k}");
    if let Some(ctrl) = &t.controller {
        if !controllers.knows(ctrl) {
            return Err(c.error(
                &key("controller"),
                format!("\"{ctrl}\""),
                format!("must be one of {}", controllers.names().join(", ")),
            ));
        }
    }
    let metric = metric_name(c, &key("metric"), &t.metric)?;
    let max = c.range(&key("max"), t.max, 0.0, 1e9, "")?;
    let per = t
        .per
        .iter()
        .enumerate()
        .map(|(j, p)| axis_key(c, &format!("{}[{j}]", key("per")), p))
        .collect::<Result<Vec<_>, _>>()?;
    let mut filters = Vec::new();
    for (axis, rule) in &t.filters {
        let k = format!("{}.{axis}", key("where"));
        let name = axis_key(c, &k, axis)?;
        filters.push((name, parse_filter(c, &k, name, rule)?));
    }
    let name = t.name.clone().unwrap_or_else(|| {
        format!(
            "{} {} {} <= {}",
            t.controller.as_deref().unwrap_or("every controller"),
            metric,
            t.statistic.name(),
            max
        )
    });
    Ok(Threshold {
        name,
        controller: t.controller.clone(),
        metric,
        statistic: t.statistic,
        max,
        per,
        filters,
    })
}

/// A threshold may only name controllers and text values the sweep runs, so a typo is
/// bad input, not a threshold that matches nothing.
fn check_threshold_names(c: &Checker, i: usize, t: &Threshold, axes: &[Axis]) -> Result<(), ConfigError> {
    let values = |name: AxisName| -> Vec<String> {
        match &axes[name.index()].values {
            AxisValues::Text(v) => v.clone(),
            _ => Vec::new(),
        }
    };
    if let Some(ctrl) = &t.controller {
        let swept = values(AxisName::CONTROLLER);
        if !swept.contains(ctrl) {
            return Err(c.error(
                &format!("thresholds[{i}].controller"),
                format!("\"{ctrl}\""),
                format!("is not in the sweep's controllers ({})", swept.join(", ")),
            ));
        }
    }
    for (axis, filter) in &t.filters {
        if let Filter::Names(names) = filter {
            let swept = values(*axis);
            if let Some(bad) = names.iter().find(|n| !swept.contains(n)) {
                return Err(c.error(
                    &format!("thresholds[{i}].where.{}", axis.key()),
                    format!("\"{bad}\""),
                    format!("is not a value the sweep runs ({})", swept.join(", ")),
                ));
            }
        }
    }
    Ok(())
}

fn parse_plots(c: &Checker, p: Option<&PlotsFile>, axes: &[Axis]) -> Result<PlotSpec, ConfigError> {
    let metric = match p.and_then(|p| p.metric.as_deref()) {
        Some(m) => metric_name(c, "plots.metric", m)?,
        None => MetricName::RmsErrorKmh,
    };
    let x = match p.and_then(|p| p.x.as_deref()) {
        Some(x) => {
            let a = axis_key(c, "plots.x", x)?;
            if !a.is_numeric() {
                return Err(c.error(
                    "plots.x",
                    format!("\"{x}\""),
                    "must be a numeric axis (the plot's x axis)",
                ));
            }
            a
        }
        None => AxisName::GRADE_AMPLITUDE_PCT,
    };
    let swept_numeric: Vec<AxisName> = axes
        .iter()
        .filter(|a| a.is_swept() && a.name.is_numeric())
        .map(|a| a.name)
        .collect();
    let heatmap = match p.and_then(|p| p.heatmap.as_ref()) {
        Some(h) if h.len() == 2 => {
            let a = axis_key(c, "plots.heatmap[0]", &h[0])?;
            let b = axis_key(c, "plots.heatmap[1]", &h[1])?;
            if a == b {
                return Err(c.error("plots.heatmap", format!("{h:?}"), "must name two different axes"));
            }
            Some((a, b))
        }
        Some(h) => return Err(c.error("plots.heatmap", format!("{h:?}"), "must name exactly two axes")),
        None => (swept_numeric.len() >= 2).then(|| (swept_numeric[0], swept_numeric[1])),
    };
    Ok(PlotSpec { metric, x, heatmap })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    const HEAD: &str = "description = \"t\"\nseed = 1\nsamples = 2\nfailure_rms_error_kmh = 1.0\n";

    fn load(text: &str, controllers: &[&str]) -> Result<Sweep, String> {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(format!("{HEAD}{text}").as_bytes()).unwrap();
        Sweep::load(f.path(), controllers).map_err(|e| e.to_string())
    }

    fn values(axes: &str, key: &str) -> AxisValues {
        let s = load(&format!("[axes]\n{axes}\n"), &["ga-sdc", "pid"]).unwrap();
        s.axis(AxisName::from_key(key).unwrap()).values.clone()
    }

    fn err(text: &str) -> String {
        load(text, &["ga-sdc", "pid"]).unwrap_err()
    }

    /// The duplicate check (a hash set, linear in the list) names the first value that
    /// repeats an earlier one, takes -0 and 0 for one value as `==` does, and works the
    /// same for names; distinct values, however many, pass.
    #[test]
    fn duplicates_are_found_at_their_first_repeat() {
        let e = err("[axes]\ngrade_amplitude_pct = [1.0, 2.0, 3.0, 2.0, 1.0]\n");
        assert!(
            e.contains("key `axes.grade_amplitude_pct[3]`") && e.contains("listed twice"),
            "{e}"
        );
        let e = err("[axes]\nmass_error_pct = [5.0, 0.0, -0.0]\n");
        assert!(
            e.contains("key `axes.mass_error_pct[2]`") && e.contains("listed twice"),
            "{e}"
        );
        let e = err("[axes]\ncontroller = [\"pid\", \"ga-sdc\", \"pid\"]\n");
        assert!(
            e.contains("key `axes.controller[2]`") && e.contains("listed twice"),
            "{e}"
        );
        let many: Vec<String> = (0..10_000).map(|k| format!("{:.3}", k as f64 * 1e-3)).collect();
        let v = values(
            &format!("grade_amplitude_pct = [{}]", many.join(", ")),
            "grade_amplitude_pct",
        );
        assert!(matches!(v, AxisValues::Numbers(ref n) if n.len() == 10_000));
    }

    /// serde reads every shape an axis can take (integers as numbers).
    #[test]
    fn every_axis_shape_parses() {
        let n = |v: &[f64]| AxisValues::Numbers(v.to_vec());
        assert_eq!(values("wavelength_m = 50", "wavelength_m"), n(&[50.0]));
        assert_eq!(values("wavelength_m = [50, 60.5]", "wavelength_m"), n(&[50.0, 60.5]));
        assert_eq!(
            values("wavelength_m = { from = 20, to = 40, step = 10 }", "wavelength_m"),
            n(&[20.0, 30.0, 40.0])
        );
        assert_eq!(
            values("wavelength_m = { count = 3, from = 20, to = 40 }", "wavelength_m"),
            n(&[20.0, 30.0, 40.0])
        );
        assert_eq!(
            values("wavelength_m = { uniform = [20, 40] }", "wavelength_m"),
            AxisValues::Distribution(Distribution::Uniform { lo: 20.0, hi: 40.0 })
        );
        assert_eq!(
            values("wavelength_m = { normal = [100, 5] }", "wavelength_m"),
            AxisValues::Distribution(Distribution::Normal { mean: 100.0, std: 5.0 })
        );
        let t = |v: &[&str]| AxisValues::Text(v.iter().map(|s| s.to_string()).collect());
        assert_eq!(values("road = \"fractal\"", "road"), t(&["fractal"]));
        assert_eq!(
            values("road = [\"fractal\", \"sine\"]", "road"),
            t(&["fractal", "sine"])
        );
        assert_eq!(values("", "planner_rate_hz"), AxisValues::ScenarioDefault);
        assert_eq!(values("planner_rate_hz = 5", "planner_rate_hz"), n(&[5.0]));
        assert_eq!(values("", "controller"), t(&["ga-sdc", "pid"]));
    }

    /// What serde cannot read as a shape is refused naming the key and what is allowed.
    #[test]
    fn malformed_axes_name_the_key() {
        for (axes, key, allowed) in [
            (
                "mass_error_pct = [[-20, 20]]",
                "axes.mass_error_pct[0]",
                "must be a number",
            ),
            (
                "mass_error_pct = [1, \"a\"]",
                "axes.mass_error_pct[1]",
                "must be a number",
            ),
            (
                "mass_error_pct = [1, true]",
                "axes.mass_error_pct[1]",
                "must be a number",
            ),
            (
                "mass_error_pct = \"a\"",
                "axes.mass_error_pct",
                "must be a number, a list, { from, to, step }",
            ),
            (
                "mass_error_pct = { from = 0, to = 1, step = 1, count = 2 }",
                "axes.mass_error_pct",
                "a table axis must be { from, to, step }",
            ),
            (
                "mass_error_pct = { from = 0, step = 1 }",
                "axes.mass_error_pct.to",
                "is required",
            ),
            (
                "mass_error_pct = { from = 0, to = 1 }",
                "axes.mass_error_pct",
                "a table axis must be",
            ),
            (
                "mass_error_pct = { from = \"a\", to = 1, step = 1 }",
                "axes.mass_error_pct.from",
                "must be a number",
            ),
            (
                "mass_error_pct = { uniform = [1, 2, 3] }",
                "axes.mass_error_pct.uniform",
                "two numbers",
            ),
            (
                "mass_error_pct = { normal = [0, 0] }",
                "axes.mass_error_pct.normal",
                "standard deviation",
            ),
            (
                "mass_error_pct = { uniform = [-90, 0] }",
                "axes.mass_error_pct.uniform",
                "[-50, 100] %",
            ),
            (
                "mass_error_pct = { from = 0, to = 1, count = 2.5 }",
                "axes.mass_error_pct.count",
                "whole number",
            ),
            ("mass_error_pct = [1, 1]", "axes.mass_error_pct[1]", "twice"),
            ("road = 3", "axes.road", "must be a list of names"),
            ("road = [\"sine\", 3]", "axes.road[1]", "must be a name"),
            ("road = [\"sine\", true]", "axes.road[1]", "must be a name"),
            // A road that is neither generated nor a terrain file is refused when the
            // sweep's files are loaded (`PreparedSweep::load`: tests/user_worlds.rs).
            ("road = []", "axes.road", "at least one name"),
            (
                "controller = [\"pid-ff\"]",
                "axes.controller[0]",
                "must be one of ga-sdc, pid",
            ),
            ("slope = 3", "axes.slope", "unknown axis; known: vehicle, scenario"),
        ] {
            let e = err(&format!("[axes]\n{axes}\n"));
            assert!(
                e.contains(&format!("key `{key}`")) && e.contains(allowed),
                "{axes}: {e}"
            );
        }
    }

    /// The controller names come from the caller: the axis, its default and the
    /// thresholds accept exactly those.
    #[test]
    fn controllers_come_from_the_caller() {
        let s = load("[axes]\ncontroller = [\"bang-bang\"]\n", &["bang-bang"]).unwrap();
        assert_eq!(s.names(AxisName::CONTROLLER), ["bang-bang"]);
        let threshold =
            "[[thresholds]]\ncontroller = \"mpc\"\nmetric = \"rms_error_kmh\"\nstatistic = \"max\"\nmax = 1\n";
        let e = err(threshold);
        assert!(
            e.contains("key `thresholds[0].controller`") && e.contains("must be one of ga-sdc, pid"),
            "{e}"
        );
        assert!(load(threshold, &["mpc"]).is_ok());
        let e = load("", &[] as &[&str]).unwrap_err();
        assert!(
            e.contains("key `axes.controller`") && e.contains("must be given"),
            "{e}"
        );
    }

    /// Threshold filters: names on text axes, `{ min, max }` on numeric ones.
    #[test]
    fn threshold_filters_parse_and_are_checked() {
        let t = |rule: &str| {
            format!(
                "[axes]\nroad = [\"sine\", \"fractal\"]\n[[thresholds]]\nmetric = \"energy_wh\"\nstatistic = \"p50\"\nmax = 1\nwhere = {{ {rule} }}\n"
            )
        };
        let s = load(&t("road = \"sine\", wavelength_m = { min = 10 }"), &["pid"]).unwrap();
        assert_eq!(s.thresholds[0].metric, MetricName::EnergyWh);
        assert_eq!(s.thresholds[0].name, "every controller energy_wh p50 <= 1");
        assert_eq!(
            s.thresholds[0].filters,
            [
                (AxisName::ROAD, Filter::Names(vec!["sine".into()])),
                (
                    AxisName::from_key("wavelength_m").unwrap(),
                    Filter::Range {
                        min: Some(10.0),
                        max: None
                    }
                ),
            ]
        );
        for (rule, key, allowed) in [
            ("road = []", "thresholds[0].where.road", "at least one name"),
            ("road = [\"sine\", 1]", "thresholds[0].where.road[1]", "must list names"),
            (
                "road = { min = 1 }",
                "thresholds[0].where.road",
                "a name or a list of names",
            ),
            (
                "road = [\"gravel\"]",
                "thresholds[0].where.road",
                "not a value the sweep runs",
            ),
            (
                "wavelength_m = [10, 20]",
                "thresholds[0].where.wavelength_m",
                "{ min = .., max = .. }",
            ),
            (
                "wavelength_m = { min = 20, max = 10 }",
                "thresholds[0].where.wavelength_m",
                "inverted",
            ),
            (
                "wavelength_m = { min = \"a\" }",
                "thresholds[0].where.wavelength_m.min",
                "must be a number",
            ),
            (
                "wavelength_m = { least = 1 }",
                "thresholds[0].where.wavelength_m.least",
                "`min` and `max`",
            ),
            (
                "wavelength_m = { max = inf }",
                "thresholds[0].where.wavelength_m.max",
                "finite",
            ),
            ("slope = 1", "thresholds[0].where.slope", "must be an axis"),
        ] {
            let e = load(&t(rule), &["pid"]).unwrap_err();
            assert!(
                e.contains(&format!("key `{key}`")) && e.contains(allowed),
                "{rule}: {e}"
            );
        }
    }
}
