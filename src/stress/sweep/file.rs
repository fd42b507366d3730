//! The sweep file's shapes as serde reads them, before their checks ([`super::load`]
//! turns them into a [`super::Sweep`]).

use std::collections::BTreeMap;
use std::fmt;
use std::marker::PhantomData;
use std::path::PathBuf;

use serde::{Deserialize, Deserializer};

use super::Statistic;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SweepFile {
    pub(super) description: String,
    pub(super) seed: u64,
    #[serde(default)]
    pub(super) samples: Option<u64>,
    #[serde(default)]
    pub(super) common_draws: Option<bool>,
    #[serde(default)]
    pub(super) control_rate_hz: Option<f64>,
    #[serde(default)]
    pub(super) physics_rate_hz: Option<f64>,
    #[serde(default)]
    pub(super) path_follower: Option<String>,
    #[serde(default)]
    pub(super) cell_size_m: Option<f64>,
    pub(super) failure_rms_error_kmh: f64,
    #[serde(default)]
    pub(super) axes: BTreeMap<String, AxisFile>,
    #[serde(default)]
    pub(super) thresholds: Vec<ThresholdFile>,
    #[serde(default)]
    pub(super) plots: Option<PlotsFile>,
    #[serde(default)]
    pub(super) controller_config: BTreeMap<String, PathBuf>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ThresholdFile {
    #[serde(default)]
    pub(super) name: Option<String>,
    #[serde(default)]
    pub(super) controller: Option<String>,
    pub(super) metric: String,
    pub(super) statistic: Statistic,
    pub(super) max: f64,
    #[serde(default)]
    pub(super) per: Vec<String>,
    #[serde(default, rename = "where")]
    pub(super) filters: BTreeMap<String, FilterFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PlotsFile {
    #[serde(default)]
    pub(super) metric: Option<String>,
    #[serde(default)]
    pub(super) x: Option<String>,
    #[serde(default)]
    pub(super) heatmap: Option<Vec<String>>,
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
