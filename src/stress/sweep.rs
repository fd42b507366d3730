//! The sweep file (`stress/*.toml`): axes, sampling, failure rule, thresholds, plots.
//!
//! Every axis is a list, a range (`{ from, to, step }` or `{ from, to, count }`) or, for
//! numeric axes, a distribution (`{ uniform = [lo, hi] }`, `{ normal = [mean, std] }`).
//! Lists and ranges make the grid; distributions are drawn afresh for each of the
//! `samples` draws. A sweep runs every grid cell for every draw, so a pure grid has no
//! distributions, a pure Monte Carlo sample has only single-valued lists, and both mix.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::config::{read_toml, Checker, ConfigError};

/// The axes a sweep can vary, in the canonical order used to number runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AxisName {
    /// Vehicle file NAME (text).
    Vehicle,
    /// Scenario file NAME (text).
    Scenario,
    /// Controller name (text).
    Controller,
    /// Generated road: `sine` or `fractal` (text).
    Road,
    /// Peak grade of the generated road, %.
    GradeAmplitudePct,
    /// Wavelength of the sine road, or the longest wavelength of the fractal road, m.
    WavelengthM,
    /// Controller model's mass error against the plant, % (+10: the model is 10 % heavy).
    MassErrorPct,
    /// Controller model's rolling-resistance coefficient error against the plant, %.
    RollingResistanceErrorPct,
    /// Road surface friction scale (1 dry asphalt, about 0.6 wet).
    FrictionScale,
    /// Multiplies every sensor noise, bias and fault rate (0: ideal sensors).
    NoiseScale,
    /// Dead time added to both pedal actuators of the plant, s.
    ActuatorDelayS,
    /// Planner publish rate, Hz (the scenario's own when the axis is absent).
    PlannerRateHz,
}

/// What an axis takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisKind {
    /// Names.
    Text,
    /// Numbers in `[lo, hi]`, in `unit`.
    Number {
        /// Smallest allowed value.
        lo: f64,
        /// Largest allowed value.
        hi: f64,
        /// Unit, for messages.
        unit: &'static str,
    },
}

impl AxisName {
    /// Every axis, in canonical order.
    pub const ALL: [AxisName; 12] = [
        AxisName::Vehicle,
        AxisName::Scenario,
        AxisName::Controller,
        AxisName::Road,
        AxisName::GradeAmplitudePct,
        AxisName::WavelengthM,
        AxisName::MassErrorPct,
        AxisName::RollingResistanceErrorPct,
        AxisName::FrictionScale,
        AxisName::NoiseScale,
        AxisName::ActuatorDelayS,
        AxisName::PlannerRateHz,
    ];

    /// The key in the sweep file and in result records.
    pub fn key(self) -> &'static str {
        match self {
            Self::Vehicle => "vehicle",
            Self::Scenario => "scenario",
            Self::Controller => "controller",
            Self::Road => "road",
            Self::GradeAmplitudePct => "grade_amplitude_pct",
            Self::WavelengthM => "wavelength_m",
            Self::MassErrorPct => "mass_error_pct",
            Self::RollingResistanceErrorPct => "rolling_resistance_error_pct",
            Self::FrictionScale => "friction_scale",
            Self::NoiseScale => "noise_scale",
            Self::ActuatorDelayS => "actuator_delay_s",
            Self::PlannerRateHz => "planner_rate_hz",
        }
    }

    /// The axis with this key.
    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.key() == key)
    }

    /// Text or number, and the allowed range.
    pub fn kind(self) -> AxisKind {
        let number = |lo, hi, unit| AxisKind::Number { lo, hi, unit };
        match self {
            Self::Vehicle | Self::Scenario | Self::Controller | Self::Road => AxisKind::Text,
            Self::GradeAmplitudePct => number(0.0, 30.0, "%"),
            Self::WavelengthM => number(10.0, 5000.0, "m"),
            Self::MassErrorPct => number(-50.0, 100.0, "%"),
            Self::RollingResistanceErrorPct => number(-100.0, 300.0, "%"),
            Self::FrictionScale => number(0.05, 2.0, ""),
            Self::NoiseScale => number(0.0, 10.0, ""),
            Self::ActuatorDelayS => number(0.0, crate::vehicle::actuator::MAX_DEAD_TIME_S, "s"),
            Self::PlannerRateHz => number(0.5, 100.0, "Hz"),
        }
    }

    /// The value an absent axis takes (`None` for the planner rate: the scenario's own).
    fn default_values(self) -> AxisValues {
        let text = |v: &[&str]| AxisValues::Text(v.iter().map(|s| s.to_string()).collect());
        match self {
            Self::Vehicle => text(&["e2o"]),
            Self::Scenario => text(&["set-point"]),
            Self::Controller => text(&CONTROLLERS),
            Self::Road => text(&["sine"]),
            Self::GradeAmplitudePct => AxisValues::Numbers(vec![8.0]),
            Self::WavelengthM => AxisValues::Numbers(vec![110.0]),
            Self::MassErrorPct | Self::RollingResistanceErrorPct | Self::ActuatorDelayS => {
                AxisValues::Numbers(vec![0.0])
            }
            Self::FrictionScale | Self::NoiseScale => AxisValues::Numbers(vec![1.0]),
            Self::PlannerRateHz => AxisValues::ScenarioDefault,
        }
    }
}

/// The controller names a sweep accepts.
pub const CONTROLLERS: [&str; 4] = ["ga-sdc", "pid", "pid-ff", "mpc"];
/// The generated roads a sweep accepts.
pub const ROADS: [&str; 2] = ["sine", "fractal"];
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
    /// The planner-rate axis, absent: each scenario's own rate.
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
    /// A metric of [`crate::metrics::Metrics::BY_NAME`].
    pub metric: String,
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
    pub metric: String,
    /// The x axis of the metric-against-axis plot.
    pub x: AxisName,
    /// The two axes of the heatmaps, or `None` to skip them.
    pub heatmap: Option<(AxisName, AxisName)>,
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
    cell_size_m: Option<f64>,
    failure_rms_error_kmh: f64,
    #[serde(default)]
    axes: toml::Table,
    #[serde(default)]
    thresholds: Vec<ThresholdFile>,
    #[serde(default)]
    plots: Option<PlotsFile>,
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
    filters: toml::Table,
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

/// Default heightfield cell size of generated roads, m (as `terrains/undulating.toml`:
/// fine enough that the chord grade stays within 0.07 degree of the road's).
pub const GENERATED_ROAD_CELL_SIZE_M: f64 = 0.25;

impl Sweep {
    /// Loads and checks a sweep file. Names (vehicles, scenarios) are checked against
    /// the data directory by the caller, which loads them.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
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
                let known: Vec<&str> = AxisName::ALL.iter().map(|a| a.key()).collect();
                return Err(c.error(
                    &format!("axes.{key}"),
                    "(an axis)",
                    format!("unknown axis; known: {}", known.join(", ")),
                ));
            }
        }
        let mut axes = Vec::with_capacity(AxisName::ALL.len());
        for name in AxisName::ALL {
            let values = match file.axes.get(name.key()) {
                Some(v) => parse_axis(&c, name, v)?,
                None => name.default_values(),
            };
            axes.push(Axis { name, values });
        }
        let has_draws = axes.iter().any(|a| matches!(a.values, AxisValues::Distribution(_)));
        if has_draws && file.samples.is_none() {
            return Err(c.error("samples", "(absent)", "must be given when an axis is a distribution"));
        }
        let cells: u128 = axes.iter().map(|a| a.values.grid_len() as u128).product();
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
            .map(|(i, t)| parse_threshold(&c, i, t))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, t) in thresholds.iter().enumerate() {
            check_threshold_names(&c, i, t, &axes)?;
        }
        let plots = parse_plots(&c, file.plots.as_ref(), &axes)?;
        Ok(Self {
            path: path.to_owned(),
            description: file.description,
            seed: file.seed,
            samples,
            common_draws: file.common_draws.unwrap_or(true),
            control_rate_hz,
            cell_size_m,
            failure_rms_error_kmh,
            axes,
            thresholds,
            plots,
        })
    }

    /// The axis `name`.
    pub fn axis(&self, name: AxisName) -> &Axis {
        &self.axes[AxisName::ALL.iter().position(|&a| a == name).unwrap_or(0)]
    }

    /// Grid cells (the product of the grid axes' lengths).
    pub fn cells(&self) -> u64 {
        self.axes.iter().map(|a| a.values.grid_len() as u64).product()
    }

    /// Total runs: cells x samples.
    pub fn runs(&self) -> u64 {
        self.cells() * self.samples
    }

    /// The names listed on a text axis.
    pub fn names(&self, name: AxisName) -> Vec<String> {
        match &self.axis(name).values {
            AxisValues::Text(v) => v.clone(),
            _ => Vec::new(),
        }
    }
}

fn value_text(v: &toml::Value) -> String {
    v.to_string()
}

fn as_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn parse_axis(c: &Checker, name: AxisName, v: &toml::Value) -> Result<AxisValues, ConfigError> {
    let key = format!("axes.{}", name.key());
    match name.kind() {
        AxisKind::Text => {
            let list = match v {
                toml::Value::Array(a) => a,
                toml::Value::String(s) => return text_values(c, &key, name, std::slice::from_ref(s)),
                other => return Err(c.error(&key, value_text(other), "must be a list of names")),
            };
            let mut names = Vec::with_capacity(list.len());
            for (i, item) in list.iter().enumerate() {
                match item {
                    toml::Value::String(s) => names.push(s.clone()),
                    other => {
                        return Err(c.error(&format!("{key}[{i}]"), value_text(other), "must be a name (a string)"))
                    }
                }
            }
            text_values(c, &key, name, &names)
        }
        AxisKind::Number { lo, hi, unit } => {
            let values = match v {
                toml::Value::Array(a) => {
                    let mut out = Vec::with_capacity(a.len());
                    for (i, item) in a.iter().enumerate() {
                        let k = format!("{key}[{i}]");
                        let x = as_number(item).ok_or_else(|| c.error(&k, value_text(item), "must be a number"))?;
                        out.push(c.range(&k, x, lo, hi, unit)?);
                    }
                    out
                }
                toml::Value::Table(t) => match parse_table_axis(c, &key, t, lo, hi, unit)? {
                    AxisValues::Numbers(v) => v,
                    other => return Ok(other),
                },
                other => match as_number(other) {
                    Some(x) => vec![c.range(&key, x, lo, hi, unit)?],
                    None => {
                        return Err(c.error(
                            &key,
                            value_text(other),
                            "must be a number, a list, { from, to, step }, { from, to, count }, { uniform = [lo, hi] } or { normal = [mean, std] }",
                        ))
                    }
                },
            };
            if values.is_empty() {
                return Err(c.error(&key, "[]", "must list at least one value"));
            }
            for (i, w) in values.iter().enumerate() {
                if values[..i].contains(w) {
                    return Err(c.error(&format!("{key}[{i}]"), w, "is listed twice"));
                }
            }
            Ok(AxisValues::Numbers(values))
        }
    }
}

fn text_values(c: &Checker, key: &str, name: AxisName, names: &[String]) -> Result<AxisValues, ConfigError> {
    if names.is_empty() {
        return Err(c.error(key, "[]", "must list at least one name"));
    }
    let allowed: Option<&[&str]> = match name {
        AxisName::Controller => Some(&CONTROLLERS),
        AxisName::Road => Some(&ROADS),
        _ => None,
    };
    for (i, n) in names.iter().enumerate() {
        if let Some(allowed) = allowed {
            if !allowed.contains(&n.as_str()) {
                return Err(c.error(
                    &format!("{key}[{i}]"),
                    format!("\"{n}\""),
                    format!("must be one of {}", allowed.join(", ")),
                ));
            }
        }
        if names[..i].contains(n) {
            return Err(c.error(&format!("{key}[{i}]"), format!("\"{n}\""), "is listed twice"));
        }
    }
    Ok(AxisValues::Text(names.to_vec()))
}

fn pair(c: &Checker, key: &str, v: &toml::Value) -> Result<(f64, f64), ConfigError> {
    match v {
        toml::Value::Array(a) if a.len() == 2 => match (as_number(&a[0]), as_number(&a[1])) {
            (Some(x), Some(y)) => Ok((x, y)),
            _ => Err(c.error(key, value_text(v), "must be two numbers")),
        },
        other => Err(c.error(key, value_text(other), "must be two numbers, [a, b]")),
    }
}

fn parse_table_axis(
    c: &Checker,
    key: &str,
    t: &toml::Table,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<AxisValues, ConfigError> {
    let keys: Vec<&str> = t.keys().map(String::as_str).collect();
    let num = |k: &str| -> Result<f64, ConfigError> {
        let full = format!("{key}.{k}");
        let v = t.get(k).ok_or_else(|| c.error(&full, "(absent)", "is required"))?;
        as_number(v).ok_or_else(|| c.error(&full, value_text(v), "must be a number"))
    };
    match keys.as_slice() {
        ["uniform"] => {
            let k = format!("{key}.uniform");
            let (a, b) = pair(c, &k, &t["uniform"])?;
            c.range(&k, a, lo, hi, unit)?;
            c.range(&k, b, lo, hi, unit)?;
            if b <= a {
                return Err(c.error(
                    &k,
                    format!("[{a}, {b}]"),
                    "is inverted or empty: the low end must be below the high end",
                ));
            }
            Ok(AxisValues::Distribution(Distribution::Uniform { lo: a, hi: b }))
        }
        ["normal"] => {
            let k = format!("{key}.normal");
            let (mean, std) = pair(c, &k, &t["normal"])?;
            c.range(&k, mean, lo, hi, unit)?;
            if !(std.is_finite() && std > 0.0 && std <= hi - lo) {
                return Err(c.error(
                    &k,
                    format!("[{mean}, {std}]"),
                    format!("the standard deviation must be in (0, {}]", hi - lo),
                ));
            }
            Ok(AxisValues::Distribution(Distribution::Normal { mean, std }))
        }
        _ => {
            let mut sorted = keys.clone();
            sorted.sort_unstable();
            let (from, to) = (num("from")?, num("to")?);
            c.range(&format!("{key}.from"), from, lo, hi, unit)?;
            c.range(&format!("{key}.to"), to, lo, hi, unit)?;
            if to < from {
                return Err(c.error(
                    key,
                    format!("from {from} to {to}"),
                    "is an inverted range: `to` must not be below `from`",
                ));
            }
            let values = match sorted.as_slice() {
                ["from", "step", "to"] => {
                    let step = num("step")?;
                    if !(step.is_finite() && step > 0.0) {
                        return Err(c.error(&format!("{key}.step"), step, "must be a positive number"));
                    }
                    let intervals = ((to - from) / step + 1e-9).floor();
                    if intervals.is_nan() || intervals >= MAX_RUNS as f64 {
                        return Err(c.error(
                            &format!("{key}.step"),
                            step,
                            format!("makes more than {MAX_RUNS} values"),
                        ));
                    }
                    let n = intervals as u64 + 1;
                    // Values a rounding error past `to` (0.1 * 3) are `to` itself.
                    let snap = |x: f64| if (x - to).abs() <= 1e-9 * to.abs().max(1.0) { to } else { x };
                    (0..n).map(|k| snap(from + k as f64 * step)).collect()
                }
                ["count", "from", "to"] => {
                    let count = num("count")?;
                    if !(count >= 1.0 && count.fract() == 0.0 && count <= MAX_RUNS as f64) || (count == 1.0 && to > from) {
                        return Err(c.error(&format!("{key}.count"), count, "must be a whole number >= 2 (1 only when from = to)"));
                    }
                    let n = count as u64;
                    (0..n)
                        .map(|k| if n == 1 { from } else { from + (to - from) * k as f64 / (n - 1) as f64 })
                        .collect()
                }
                _ => {
                    return Err(c.error(
                        key,
                        format!("{{ {} }}", keys.join(", ")),
                        "a table axis must be { from, to, step }, { from, to, count }, { uniform = [lo, hi] } or { normal = [mean, std] }",
                    ))
                }
            };
            Ok(AxisValues::Numbers(values))
        }
    }
}

fn axis_key(c: &Checker, key: &str, name: &str) -> Result<AxisName, ConfigError> {
    AxisName::from_key(name).ok_or_else(|| {
        let known: Vec<&str> = AxisName::ALL.iter().map(|a| a.key()).collect();
        c.error(
            key,
            format!("\"{name}\""),
            format!("must be an axis: {}", known.join(", ")),
        )
    })
}

fn metric_name(c: &Checker, key: &str, metric: &str) -> Result<String, ConfigError> {
    let names: Vec<&str> = crate::metrics::Metrics::BY_NAME.iter().map(|(n, _)| *n).collect();
    if names.contains(&metric) {
        Ok(metric.to_owned())
    } else {
        Err(c.error(
            key,
            format!("\"{metric}\""),
            format!("must be one of {}", names.join(", ")),
        ))
    }
}

fn parse_threshold(c: &Checker, i: usize, t: &ThresholdFile) -> Result<Threshold, ConfigError> {
    let key = |k: &str| format!("thresholds[{i}].{k}");
    if let Some(ctrl) = &t.controller {
        if !CONTROLLERS.contains(&ctrl.as_str()) {
            return Err(c.error(
                &key("controller"),
                format!("\"{ctrl}\""),
                format!("must be one of {}", CONTROLLERS.join(", ")),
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
        let filter = match (name.kind(), rule) {
            (AxisKind::Text, toml::Value::Array(a)) if a.is_empty() => {
                return Err(c.error(&k, "[]", "must list at least one name"));
            }
            (AxisKind::Text, toml::Value::Array(a)) => Filter::Names(
                a.iter()
                    .map(|v| {
                        v.as_str()
                            .map(str::to_owned)
                            .ok_or_else(|| c.error(&k, value_text(v), "must list names"))
                    })
                    .collect::<Result<_, _>>()?,
            ),
            (AxisKind::Text, toml::Value::String(s)) => Filter::Names(vec![s.clone()]),
            (AxisKind::Number { .. }, toml::Value::Table(r)) => {
                let bound = |b: &str| -> Result<Option<f64>, ConfigError> {
                    r.get(b)
                        .map(|v| {
                            as_number(v).ok_or_else(|| c.error(&format!("{k}.{b}"), value_text(v), "must be a number"))
                        })
                        .transpose()
                };
                if let Some(extra) = r.keys().find(|b| *b != "min" && *b != "max") {
                    return Err(c.error(
                        &format!("{k}.{extra}"),
                        "(a key)",
                        "unknown: a range filter has `min` and `max`",
                    ));
                }
                let (min, max) = (bound("min")?, bound("max")?);
                for (b, v) in [("min", min), ("max", max)] {
                    if v.is_some_and(|x| !x.is_finite()) {
                        return Err(c.error(&format!("{k}.{b}"), v.unwrap_or_default(), "must be a finite number"));
                    }
                }
                if let (Some(lo), Some(hi)) = (min, max) {
                    if hi < lo {
                        return Err(c.error(&k, format!("min {lo} max {hi}"), "is an inverted range"));
                    }
                }
                Filter::Range { min, max }
            }
            (AxisKind::Number { .. }, other) => {
                return Err(c.error(&k, value_text(other), "must be { min = .., max = .. }"));
            }
            (AxisKind::Text, other) => return Err(c.error(&k, value_text(other), "must be a name or a list of names")),
        };
        filters.push((name, filter));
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
        axes.iter()
            .find(|a| a.name == name)
            .and_then(|a| match &a.values {
                AxisValues::Text(v) => Some(v.clone()),
                _ => None,
            })
            .unwrap_or_default()
    };
    if let Some(ctrl) = &t.controller {
        let swept = values(AxisName::Controller);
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
        None => "rms_error_kmh".to_owned(),
    };
    let x = match p.and_then(|p| p.x.as_deref()) {
        Some(x) => {
            let a = axis_key(c, "plots.x", x)?;
            if a.kind() == AxisKind::Text {
                return Err(c.error(
                    "plots.x",
                    format!("\"{x}\""),
                    "must be a numeric axis (the plot's x axis)",
                ));
            }
            a
        }
        None => AxisName::GradeAmplitudePct,
    };
    let swept_numeric: Vec<AxisName> = axes
        .iter()
        .filter(|a| a.is_swept() && matches!(a.name.kind(), AxisKind::Number { .. }))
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
