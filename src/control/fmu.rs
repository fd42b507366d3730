//! A controller packaged as an FMU: `fmu:PATH.fmu`, an FMI 2.0 or 3.0 co-simulation
//! FMU imported with the `fmi` crate.
//!
//! *Prepare* (once per name, before any run; every problem here is bad input, exit 2):
//! the archive is unpacked into a temporary folder (kept while any controller built from
//! it lives), `modelDescription.xml` is read, the FMU must offer co-simulation and carry
//! a binary for this machine (`binaries/linux64/ID.so` in FMI 2.0,
//! `binaries/x86_64-linux/ID.so` in FMI 3.0), which is loaded once to check it; then the
//! mapping is checked against the model description: every variable named exists, has
//! the causality and type its role needs (inputs are `input` Real/Float64 variables,
//! outputs `output` ones, parameters `parameter` ones that are not constants), and its
//! unit, where the model description declares one, is the quantity's.
//!
//! *Build* makes a controller; each run's [`Controller::reset`] instantiates the FMU
//! (one instance per run, freed at the run's end), sets the parameters, initializes it
//! at t = 0 and each control step sets the inputs, calls `fmi2DoStep`/`fmi3DoStep`
//! over the control period and reads the outputs. A status other than OK or Warning, an
//! FMI 3.0 request to terminate, or an output that is NaN or (for pedals) outside
//! [0, 1] fails the run at that step ([`Controller::failure`]: exit 1, the trace kept).
//!
//! **The mapping.** `NAME.mapping.toml` beside `NAME.fmu`, or the `[fmu]` section of a
//! `--controller-config` file:
//! ```toml
//! [inputs]            # FMU input variable = gradbed quantity
//! v = "speed_mps"
//! v_ref = "reference_mps"
//! [outputs]           # gradbed output = FMU output variable
//! pedal = "u_pedal"   # and brake = "u_brake"; or accel_mps2 = ".."; or force_n = ".."
//! [parameters]        # FMU parameter = value (Real, Integer or Boolean)
//! kp = 0.5
//! ```
//! The quantities are [`Quantity::ALL`]. A requested acceleration or force is turned
//! into pedals by the controllers' model of the car ([`LongitudinalModel`]): the force
//! is `(m + m_spin) a` plus the grade, rolling and drag forces at the measured grade
//! and speed. Without a mapping (or without its `[inputs]`/`[outputs]`), variables are
//! matched by name: every FMU input named like a quantity (the names of the exec
//! protocol's step fields: `speed_mps`, `accel_mps2`, `grade_rad`, `pitch_rad`,
//! `plan_target_mps`, `plan_horizon_s`, `reference_mps`, `t_s`, ...) is fed, and the
//! outputs `pedal` and `brake` are read.
//!
//! **Units.** A variable's unit is its own `unit` attribute or its declared type's. A
//! unit the model description defines (`<UnitDefinitions>`) must have the quantity's SI
//! dimensions; its `factor` and `offset` convert (so an input in km/h is fed km/h). A
//! unit it does not define must be one of the quantity's usual spellings (`m/s`,
//! `m/s2`, `rad`, ...). A variable without a unit is not checked. (The `fmi` 0.8 reader
//! rejects `unit`, `displayUnit`, `quantity`, `nominal`, `relativeQuantity` and
//! `unbounded` on FMI 3.0 Float variables, which the standard allows: gradbed reads
//! those itself and hands the reader the description without them.)
//!
//! **Once per process.** An FMU with `canBeInstantiatedOnlyOncePerProcess` has at most
//! one instance at a time in gradbed's process: runs of it in a parallel sweep wait for
//! each other (they are serialized, not refused).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, OnceLock};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi3::import::Fmi3Import;
use fmi::traits::FmiImport;
use serde::Deserialize;

use super::model::LongitudinalModel;
use super::registry::{ControllerError, PreparedController, SettingsContext};
use super::{ControlOutput, Controller};
use crate::config::{read_toml, Checker};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};
use crate::types::PedalCommand;

pub use super::registry::FMU_PREFIX;

/// The suffix of the mapping file beside an FMU: `NAME.fmu` -> `NAME.mapping.toml`.
pub const MAPPING_SUFFIX: &str = ".mapping.toml";

/// SI dimensions: exponents of kg, m, s, A, K, mol, cd, rad (FMI's `BaseUnit` order).
type Dims = [i32; 8];

const DIMLESS: Dims = [0; 8];
const SECOND: Dims = [0, 0, 1, 0, 0, 0, 0, 0];
const SPEED: Dims = [0, 1, -1, 0, 0, 0, 0, 0];
const ACCEL: Dims = [0, 1, -2, 0, 0, 0, 0, 0];
const ANGLE: Dims = [0, 0, 0, 0, 0, 0, 0, 1];
const ANGULAR_SPEED: Dims = [0, 0, -1, 0, 0, 0, 0, 1];
const FORCE: Dims = [1, 1, -2, 0, 0, 0, 0, 0];

/// What gradbed can feed an FMU input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// The measurements' time, s.
    TimeS,
    /// The control period, s.
    DtS,
    /// Measured speed, m/s.
    SpeedMps,
    /// Measured acceleration, m/s^2.
    AccelMps2,
    /// Grade estimate, rad.
    GradeRad,
    /// Pitch, rad.
    PitchRad,
    /// Encoder speed of wheel `i` (fl, fr, rl, rr), rad/s.
    WheelSpeedRadps(usize),
    /// Slip estimate of wheel `i`.
    Slip(usize),
    /// The plan's target speed, m/s.
    PlanTargetMps,
    /// The plan's horizon, s.
    PlanHorizonS,
    /// The plan's profile now (the reference), m/s.
    ReferenceMps,
    /// Time since the plan arrived, s.
    PlanElapsedS,
}

impl Quantity {
    /// Every quantity, in the order their names are listed.
    pub const ALL: [Quantity; 18] = [
        Quantity::TimeS,
        Quantity::DtS,
        Quantity::SpeedMps,
        Quantity::AccelMps2,
        Quantity::GradeRad,
        Quantity::PitchRad,
        Quantity::WheelSpeedRadps(0),
        Quantity::WheelSpeedRadps(1),
        Quantity::WheelSpeedRadps(2),
        Quantity::WheelSpeedRadps(3),
        Quantity::Slip(0),
        Quantity::Slip(1),
        Quantity::Slip(2),
        Quantity::Slip(3),
        Quantity::PlanTargetMps,
        Quantity::PlanHorizonS,
        Quantity::ReferenceMps,
        Quantity::PlanElapsedS,
    ];

    /// The name in a mapping file (and the FMU input name matched without one).
    pub fn name(self) -> String {
        let wheel = |i: usize| crate::types::WHEEL_NAMES[i];
        match self {
            Quantity::TimeS => "t_s".into(),
            Quantity::DtS => "dt_s".into(),
            Quantity::SpeedMps => "speed_mps".into(),
            Quantity::AccelMps2 => "accel_mps2".into(),
            Quantity::GradeRad => "grade_rad".into(),
            Quantity::PitchRad => "pitch_rad".into(),
            Quantity::WheelSpeedRadps(i) => format!("wheel_speed_{}_radps", wheel(i)),
            Quantity::Slip(i) => format!("slip_{}", wheel(i)),
            Quantity::PlanTargetMps => "plan_target_mps".into(),
            Quantity::PlanHorizonS => "plan_horizon_s".into(),
            Quantity::ReferenceMps => "reference_mps".into(),
            Quantity::PlanElapsedS => "plan_elapsed_s".into(),
        }
    }

    /// The quantity named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|q| q.name() == name)
    }

    fn dims(self) -> Dims {
        match self {
            Quantity::TimeS | Quantity::DtS | Quantity::PlanHorizonS | Quantity::PlanElapsedS => SECOND,
            Quantity::SpeedMps | Quantity::PlanTargetMps | Quantity::ReferenceMps => SPEED,
            Quantity::AccelMps2 => ACCEL,
            Quantity::GradeRad | Quantity::PitchRad => ANGLE,
            Quantity::WheelSpeedRadps(_) => ANGULAR_SPEED,
            Quantity::Slip(_) => DIMLESS,
        }
    }

    /// The value now.
    fn value(self, m: &Measurements, dt_s: f64, plan: Option<(Plan, f64)>) -> f64 {
        // Before the first plan (never in gradbed's runs: the planner publishes at
        // t = 0, before the first step) the plan holds the measured speed.
        let (target, horizon, reference, elapsed) = match plan {
            Some((p, elapsed_s)) => (p.target_mps, p.horizon_s, p.profile_mps(elapsed_s), elapsed_s),
            None => (m.speed_mps, 0.0, m.speed_mps, 0.0),
        };
        match self {
            Quantity::TimeS => m.t_s,
            Quantity::DtS => dt_s,
            Quantity::SpeedMps => m.speed_mps,
            Quantity::AccelMps2 => m.accel_mps2,
            Quantity::GradeRad => m.grade_rad,
            Quantity::PitchRad => m.pitch_rad,
            Quantity::WheelSpeedRadps(i) => m.wheel_speeds_radps[i],
            Quantity::Slip(i) => m.slip[i],
            Quantity::PlanTargetMps => target,
            Quantity::PlanHorizonS => horizon,
            Quantity::ReferenceMps => reference,
            Quantity::PlanElapsedS => elapsed,
        }
    }
}

/// The unit spellings accepted without a `<UnitDefinitions>` entry, per dimension.
fn usual_spellings(dims: Dims) -> &'static [&'static str] {
    match dims {
        SECOND => &["s"],
        SPEED => &["m/s", "m.s-1", "m s-1"],
        ACCEL => &["m/s2", "m/s^2", "m.s-2", "m s-2"],
        ANGLE => &["rad", "1", ""],
        ANGULAR_SPEED => &["rad/s", "1/s", "rad.s-1", "s-1"],
        FORCE => &["N", "kg.m/s2", "kg.m.s-2"],
        _ => &["1", "", "-"],
    }
}

/// What gradbed reads from an FMU output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OutputRole {
    Pedal,
    Brake,
    AccelMps2,
    ForceN,
}

impl OutputRole {
    const ALL: [OutputRole; 4] = [
        OutputRole::Pedal,
        OutputRole::Brake,
        OutputRole::AccelMps2,
        OutputRole::ForceN,
    ];

    fn name(self) -> &'static str {
        match self {
            OutputRole::Pedal => "pedal",
            OutputRole::Brake => "brake",
            OutputRole::AccelMps2 => "accel_mps2",
            OutputRole::ForceN => "force_n",
        }
    }

    fn dims(self) -> Dims {
        match self {
            OutputRole::Pedal | OutputRole::Brake => DIMLESS,
            OutputRole::AccelMps2 => ACCEL,
            OutputRole::ForceN => FORCE,
        }
    }
}

/// A mapping (the file, or the `[fmu]` section of a controller config).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct MappingFile {
    /// FMU input variable -> quantity name.
    inputs: Option<BTreeMap<String, String>>,
    /// Output role -> FMU output variable.
    outputs: Option<BTreeMap<String, String>>,
    /// FMU parameter -> value.
    #[serde(default)]
    parameters: BTreeMap<String, toml::Value>,
}

/// A `--controller-config` for an FMU.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    fmu: MappingFile,
}

// ---------------------------------------------------------------------------------
// The model description, as gradbed needs it.

/// A variable's type, as gradbed distinguishes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum VarType {
    /// FMI 2.0 Real, FMI 3.0 Float64.
    Real,
    /// FMI 2.0 Integer, FMI 3.0 Int32.
    Integer,
    /// Boolean.
    Boolean,
    /// Anything else (named in messages).
    Other(&'static str),
}

impl VarType {
    fn show(self, version: u8) -> &'static str {
        match (self, version) {
            (VarType::Real, 2) => "Real",
            (VarType::Real, _) => "Float64",
            (VarType::Integer, 2) => "Integer",
            (VarType::Integer, _) => "Int32",
            (VarType::Boolean, _) => "Boolean",
            (VarType::Other(name), _) => name,
        }
    }
}

#[derive(Debug, Clone)]
struct Variable {
    name: String,
    vr: u32,
    /// As written in the model description (`input`, `output`, `parameter`, ...).
    causality: String,
    /// As written (`constant`, `fixed`, `tunable`, `discrete`, `continuous`).
    variability: String,
    kind: VarType,
    /// The unit (its own or its declared type's), if declared.
    unit: Option<String>,
}

/// A unit definition: SI value = factor * value + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
struct UnitDef {
    dims: Dims,
    factor: f64,
    offset: f64,
}

/// What gradbed reads from `modelDescription.xml` itself: the version, the units, and
/// the description as the `fmi` crate's reader accepts it.
#[derive(Debug, Default)]
struct XmlFacts {
    fmi_version: String,
    /// Variable name -> (own unit, declared type).
    var_units: HashMap<String, (Option<String>, Option<String>)>,
    /// Type name -> unit.
    type_units: HashMap<String, String>,
    units: HashMap<String, UnitDef>,
    /// The description without the FMI 3.0 Float attributes the reader rejects.
    readable_xml: String,
}

/// The FMI 3.0 Float variable attributes `fmi` 0.8 does not know (and rejects).
const FMI3_UNREAD_FLOAT_ATTRS: [&str; 6] = [
    "unit",
    "displayUnit",
    "quantity",
    "nominal",
    "relativeQuantity",
    "unbounded",
];

fn unescape(s: &str) -> String {
    if !s.contains('&') {
        return s.to_owned();
    }
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Reads the facts from `xml` (see [`XmlFacts`]).
fn read_xml_facts(xml: &str) -> Result<XmlFacts, String> {
    let mut facts = XmlFacts::default();
    // Element names open, and the attributes of the element being read.
    let mut stack: Vec<String> = Vec::new();
    let mut current: Option<(String, Vec<(String, String)>)> = None;
    // (name, unit, declared type) of the ScalarVariable / SimpleType / Unit open now.
    let mut owner: Option<(String, String)> = None;
    let mut strip: Vec<std::ops::Range<usize>> = Vec::new();
    let mut current_strip: Vec<std::ops::Range<usize>> = Vec::new();
    for token in xmlparser::Tokenizer::from(xml) {
        let token = token.map_err(|e| format!("modelDescription.xml is not well-formed XML: {e}"))?;
        match token {
            xmlparser::Token::ElementStart { local, .. } => {
                current = Some((local.as_str().to_owned(), Vec::new()));
                current_strip.clear();
            }
            xmlparser::Token::Attribute { local, value, span, .. } => {
                if let Some((element, attrs)) = current.as_mut() {
                    let key = local.as_str();
                    let is_float_var = matches!(element.as_str(), "Float64" | "Float32")
                        && stack.last().is_some_and(|p| p == "ModelVariables");
                    if is_float_var && FMI3_UNREAD_FLOAT_ATTRS.contains(&key) {
                        current_strip.push(span.range());
                    }
                    attrs.push((key.to_owned(), unescape(value.as_str())));
                }
            }
            xmlparser::Token::ElementEnd { end, .. } => {
                if let Some((element, attrs)) = current.take() {
                    let attr = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.clone());
                    let parent = stack.last().map(String::as_str).unwrap_or("");
                    match (element.as_str(), parent) {
                        ("fmiModelDescription", _) => facts.fmi_version = attr("fmiVersion").unwrap_or_default(),
                        ("ScalarVariable", _) => {
                            owner = attr("name").map(|n| ("var".to_owned(), n));
                        }
                        ("SimpleType", _) => {
                            owner = attr("name").map(|n| ("type".to_owned(), n));
                        }
                        // A unit without a <BaseUnit> stays undefined (checked by its name).
                        ("Unit", _) => {
                            owner = attr("name").map(|n| ("unit".to_owned(), n));
                        }
                        ("BaseUnit", "Unit") => {
                            if let Some((_, unit)) = owner.as_ref() {
                                let keys = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];
                                let mut dims = DIMLESS;
                                for (d, k) in dims.iter_mut().zip(keys) {
                                    if let Some(v) = attr(k) {
                                        *d = v.trim().parse().map_err(|_| {
                                            format!("unit `{unit}`: BaseUnit {k}=\"{v}\" is not an integer")
                                        })?;
                                    }
                                }
                                let number = |k: &str, default: f64| -> Result<f64, String> {
                                    match attr(k) {
                                        None => Ok(default),
                                        Some(v) => {
                                            v.trim().parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                                                format!("unit `{unit}`: BaseUnit {k}=\"{v}\" is not a number")
                                            })
                                        }
                                    }
                                };
                                let def = UnitDef {
                                    dims,
                                    factor: number("factor", 1.0)?,
                                    offset: number("offset", 0.0)?,
                                };
                                facts.units.insert(unit.clone(), def);
                            }
                        }
                        ("Real", "ScalarVariable") => {
                            if let Some((_, var)) = owner.as_ref() {
                                facts
                                    .var_units
                                    .insert(var.clone(), (attr("unit"), attr("declaredType")));
                            }
                        }
                        ("Real", "SimpleType") => {
                            if let (Some((_, ty)), Some(unit)) = (owner.as_ref(), attr("unit")) {
                                facts.type_units.insert(ty.clone(), unit);
                            }
                        }
                        ("Float64" | "Float32", "ModelVariables") => {
                            if let Some(name) = attr("name") {
                                facts.var_units.insert(name, (attr("unit"), attr("declaredType")));
                            }
                            strip.append(&mut current_strip);
                        }
                        ("Float64Type" | "Float32Type", _) => {
                            if let (Some(ty), Some(unit)) = (attr("name"), attr("unit")) {
                                facts.type_units.insert(ty, unit);
                            }
                        }
                        _ => {}
                    }
                    if matches!(end, xmlparser::ElementEnd::Open) {
                        stack.push(element);
                    }
                } else if let xmlparser::ElementEnd::Close(_, local) = end {
                    if stack.last().is_some_and(|e| e == local.as_str()) {
                        stack.pop();
                    }
                    if matches!(local.as_str(), "ScalarVariable" | "SimpleType" | "Unit") {
                        owner = None;
                    }
                }
            }
            _ => {}
        }
    }
    let mut readable = String::with_capacity(xml.len());
    let mut at = 0;
    for range in &strip {
        readable.push_str(&xml[at..range.start]);
        at = range.end;
    }
    readable.push_str(&xml[at..]);
    facts.readable_xml = readable;
    Ok(facts)
}

/// The imported FMU, either version.
enum Import {
    V2(Box<Fmi2Import>),
    V3(Box<Fmi3Import>),
}

/// An FMU unpacked and read, with its mapping checked: what every run's controller
/// is built from.
struct FmuModel {
    /// The controller's name (`fmu:PATH`).
    name: String,
    import: Import,
    /// Inputs fed each step: value reference, quantity, (factor, offset) of the
    /// variable's unit.
    inputs: Vec<(u32, Quantity, UnitDef)>,
    /// Outputs read each step.
    outputs: Vec<(u32, OutputRole, UnitDef, String)>,
    /// Parameters set before initialization.
    parameters: Vec<(u32, String, ParamValue)>,
    /// Set for an FMU that can be instantiated only once per process.
    gate: Option<Arc<Gate>>,
}

#[derive(Debug, Clone, Copy)]
enum ParamValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

/// Lets one instance of an FMU exist at a time (`canBeInstantiatedOnlyOncePerProcess`).
#[derive(Default)]
struct Gate {
    busy: Mutex<bool>,
    freed: Condvar,
}

/// Holds a [`Gate`] until dropped.
struct GatePass(Arc<Gate>);

impl Gate {
    fn enter(self: &Arc<Self>) -> GatePass {
        let mut busy = self.busy.lock().unwrap_or_else(|e| e.into_inner());
        while *busy {
            busy = self.freed.wait(busy).unwrap_or_else(|e| e.into_inner());
        }
        *busy = true;
        GatePass(self.clone())
    }
}

impl Drop for GatePass {
    fn drop(&mut self) {
        *self.0.busy.lock().unwrap_or_else(|e| e.into_inner()) = false;
        self.0.freed.notify_one();
    }
}

/// The process's gates, one per FMU file.
fn gate_for(path: &Path) -> Arc<Gate> {
    static GATES: OnceLock<Mutex<HashMap<PathBuf, Arc<Gate>>>> = OnceLock::new();
    let key = path.canonicalize().unwrap_or_else(|_| path.to_owned());
    let mut gates = GATES
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    gates.entry(key).or_default().clone()
}

/// The FMU file of controller `name` (`fmu:PATH`).
pub fn fmu_path(name: &str) -> Option<PathBuf> {
    name.strip_prefix(FMU_PREFIX).map(PathBuf::from)
}

/// The mapping file beside `fmu`: `NAME.mapping.toml` for `NAME.fmu`.
pub fn mapping_path(fmu: &Path) -> PathBuf {
    let stem = fmu
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    fmu.with_file_name(format!("{stem}{MAPPING_SUFFIX}"))
}

/// The prepared form of controller `name` (`fmu:PATH.fmu`): unpacked, read and checked
/// (see the [module](self)); the settings files are the FMU and its mapping, if any.
pub fn prepare(name: &str, ctx: &SettingsContext) -> Result<PreparedController, ControllerError> {
    let other = |message: String| ControllerError::Other {
        name: name.to_owned(),
        message,
    };
    let path = fmu_path(name).ok_or_else(|| other(format!("does not start with `{FMU_PREFIX}`")))?;
    if path.as_os_str().is_empty() {
        return Err(other(format!("no FMU file after `{FMU_PREFIX}`")));
    }
    let shown = path.display().to_string();
    let fmu_err = |message: String| other(format!("FMU {shown}: {message}"));
    if !path.is_file() {
        return Err(fmu_err("no such file".into()));
    }
    // The mapping: the user's config's [fmu] section, else the file beside the FMU.
    let (mapping, mapping_file) = match ctx.config {
        Some(config) => {
            let file: ConfigFile = read_toml(config)?;
            (file.fmu, Some((config.to_owned(), "fmu.")))
        }
        None => {
            let beside = mapping_path(&path);
            if beside.is_file() {
                (read_toml::<MappingFile>(&beside)?, Some((beside, "")))
            } else {
                (MappingFile::default(), None)
            }
        }
    };

    let (import, facts) = unpack(&path).map_err(fmu_err)?;
    let version = if matches!(import, Import::V2(_)) { 2 } else { 3 };
    let (variables, identifier, once) = describe(&import, &facts).map_err(fmu_err)?;
    check_binary(&import, &identifier, version).map_err(fmu_err)?;

    let checker = mapping_file.as_ref().map(|(p, _)| Checker::new(p));
    let prefix = mapping_file.as_ref().map_or("", |(_, p)| *p);
    let resolver = Resolver {
        fmu: &shown,
        version,
        variables: &variables,
        facts: &facts,
    };
    let bad = |key: &str, value: &str, allowed: String| -> ControllerError {
        match &checker {
            Some(c) => c
                .error(&format!("{prefix}{key}"), format!("\"{value}\""), allowed)
                .into(),
            None => fmu_err(allowed),
        }
    };

    // Inputs.
    let mut inputs = Vec::new();
    match &mapping.inputs {
        Some(map) => {
            for (var_name, quantity) in map {
                let key = format!("inputs.{}", toml_key(var_name));
                let q = Quantity::from_name(quantity).ok_or_else(|| {
                    let names: Vec<String> = Quantity::ALL.iter().map(|q| q.name()).collect();
                    bad(&key, quantity, format!("must be one of {}", names.join(", ")))
                })?;
                let var = resolver
                    .variable(var_name, "input", VarType::Real)
                    .map_err(|m| bad(&key, quantity, m))?;
                let unit = resolver.unit(var, q.dims()).map_err(|m| bad(&key, quantity, m))?;
                inputs.push((var.vr, q, unit));
            }
        }
        None => {
            for q in Quantity::ALL {
                let Some(var) = variables.iter().find(|v| v.name == q.name()) else {
                    continue;
                };
                if var.causality != "input" {
                    continue;
                }
                resolver.variable(&var.name, "input", VarType::Real).map_err(fmu_err)?;
                let unit = resolver.unit(var, q.dims()).map_err(fmu_err)?;
                inputs.push((var.vr, q, unit));
            }
        }
    }

    // Outputs.
    let mut outputs = Vec::new();
    match &mapping.outputs {
        Some(map) => {
            for (role_name, var_name) in map {
                let key = format!("outputs.{}", toml_key(role_name));
                let role = OutputRole::ALL
                    .into_iter()
                    .find(|r| r.name() == role_name)
                    .ok_or_else(|| {
                        bad(
                            &key,
                            var_name,
                            format!(
                                "unknown output `{role_name}`: the outputs are pedal and brake, or accel_mps2, or force_n"
                            ),
                        )
                    })?;
                let var = resolver
                    .variable(var_name, "output", VarType::Real)
                    .map_err(|m| bad(&key, var_name, m))?;
                let unit = resolver.unit(var, role.dims()).map_err(|m| bad(&key, var_name, m))?;
                outputs.push((var.vr, role, unit, var.name.clone()));
            }
            let has = |r: OutputRole| outputs.iter().any(|o| o.1 == r);
            let pedals = has(OutputRole::Pedal) || has(OutputRole::Brake);
            let count =
                usize::from(pedals) + usize::from(has(OutputRole::AccelMps2)) + usize::from(has(OutputRole::ForceN));
            if count != 1 {
                let keys: Vec<&str> = map.keys().map(String::as_str).collect();
                return Err(bad(
                    "outputs",
                    &keys.join(", "),
                    "must map either pedal (and brake), or accel_mps2, or force_n: exactly one of the three".into(),
                ));
            }
        }
        None => {
            for role in [OutputRole::Pedal, OutputRole::Brake] {
                let var = resolver.variable(role.name(), "output", VarType::Real).map_err(|m| {
                    fmu_err(format!(
                        "{m} (with no mapping, the outputs `pedal` and `brake` are read; map others in {})",
                        mapping_path(&path).display()
                    ))
                })?;
                let unit = resolver.unit(var, role.dims()).map_err(fmu_err)?;
                outputs.push((var.vr, role, unit, var.name.clone()));
            }
        }
    }

    // Parameters.
    let mut parameters = Vec::new();
    for (var_name, value) in &mapping.parameters {
        let key = format!("parameters.{}", toml_key(var_name));
        let shown_value = value.to_string();
        let bad_p = |m: String| -> ControllerError {
            match &checker {
                Some(c) => c.error(&format!("{prefix}{key}"), &shown_value, m).into(),
                None => fmu_err(m),
            }
        };
        let var = variables
            .iter()
            .find(|v| &v.name == var_name)
            .ok_or_else(|| bad_p(resolver.missing(var_name, "parameter")))?;
        if var.causality != "parameter" || var.variability == "constant" {
            return Err(bad_p(format!(
                "variable `{var_name}` of {} has causality {} (variability {}): a parameter set from the file must have causality parameter",
                shown, var.causality, var.variability
            )));
        }
        let pv = match (var.kind, value) {
            (VarType::Real, toml::Value::Float(x)) if x.is_finite() => ParamValue::Real(*x),
            (VarType::Real, toml::Value::Integer(i)) => ParamValue::Real(*i as f64),
            (VarType::Integer, toml::Value::Integer(i)) => {
                ParamValue::Integer(i32::try_from(*i).map_err(|_| bad_p("must be a 32-bit integer".into()))?)
            }
            (VarType::Boolean, toml::Value::Boolean(b)) => ParamValue::Boolean(*b),
            (VarType::Real, _) => {
                return Err(bad_p(format!(
                    "`{var_name}` is {}: must be a finite number",
                    var.kind.show(version)
                )))
            }
            (VarType::Integer, _) => {
                return Err(bad_p(format!(
                    "`{var_name}` is {}: must be an integer",
                    var.kind.show(version)
                )))
            }
            (VarType::Boolean, _) => return Err(bad_p(format!("`{var_name}` is Boolean: must be true or false"))),
            (VarType::Other(t), _) => {
                return Err(bad_p(format!(
                    "`{var_name}` is {t}: gradbed sets Real, Integer and Boolean parameters"
                )))
            }
        };
        parameters.push((var.vr, var_name.clone(), pv));
    }

    let model = Arc::new(FmuModel {
        name: name.to_owned(),
        import,
        inputs,
        outputs,
        parameters,
        gate: once.then(|| gate_for(&path)),
    });
    let mut files = vec![path.clone()];
    if let Some((file, _)) = mapping_file {
        files.push(file);
    }
    Ok(PreparedController::new(files, move |car| {
        Box::new(FmuController::new(model.clone(), car))
    }))
}

/// A TOML key as written (quoted when it needs quotes).
fn toml_key(key: &str) -> String {
    if !key.is_empty() && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        key.to_owned()
    } else {
        format!("\"{key}\"")
    }
}

/// Looks variables up for messages naming the FMU.
struct Resolver<'a> {
    fmu: &'a str,
    version: u8,
    variables: &'a [Variable],
    facts: &'a XmlFacts,
}

impl Resolver<'_> {
    fn missing(&self, name: &str, causality: &str) -> String {
        let mut of: Vec<&str> = self
            .variables
            .iter()
            .filter(|v| v.causality == causality)
            .map(|v| v.name.as_str())
            .collect();
        of.truncate(20);
        format!(
            "{} has no variable `{name}` (its {causality}s: {})",
            self.fmu,
            if of.is_empty() {
                "none".to_owned()
            } else {
                of.join(", ")
            }
        )
    }

    /// The variable `name`, which must have `causality` and type `kind`.
    fn variable(&self, name: &str, causality: &str, kind: VarType) -> Result<&Variable, String> {
        let var = self
            .variables
            .iter()
            .find(|v| v.name == name)
            .ok_or_else(|| self.missing(name, causality))?;
        if var.kind != kind {
            return Err(format!(
                "variable `{name}` of {} is {}: must be {}",
                self.fmu,
                var.kind.show(self.version),
                kind.show(self.version)
            ));
        }
        if var.causality != causality {
            return Err(format!(
                "variable `{name}` of {} has causality {}: must be {causality}",
                self.fmu, var.causality
            ));
        }
        Ok(var)
    }

    /// The conversion of `var`'s unit to SI, checked against `dims`.
    fn unit(&self, var: &Variable, dims: Dims) -> Result<UnitDef, String> {
        let identity = UnitDef {
            dims,
            factor: 1.0,
            offset: 0.0,
        };
        let Some(unit) = &var.unit else {
            return Ok(identity);
        };
        let si = si_name(dims);
        if let Some(def) = self.facts.units.get(unit) {
            // rad is dimensionless: a unit that leaves it out still fits an angle.
            let same = def
                .dims
                .iter()
                .zip(dims)
                .enumerate()
                .all(|(k, (&a, b))| a == b || (k == 7 && a == 0));
            if !same {
                return Err(format!(
                    "variable `{}` of {} is in {unit}, whose <BaseUnit> is not {si}",
                    var.name, self.fmu
                ));
            }
            if def.factor == 0.0 {
                return Err(format!("unit `{unit}` of {}: BaseUnit factor 0", self.fmu));
            }
            return Ok(UnitDef { dims, ..*def });
        }
        if usual_spellings(dims).contains(&unit.as_str()) {
            return Ok(identity);
        }
        Err(format!(
            "variable `{}` of {} is in `{unit}`, which is not {si} (accepted: {}; or define `{unit}` in <UnitDefinitions> with a <BaseUnit> and factor)",
            var.name,
            self.fmu,
            usual_spellings(dims)
                .iter()
                .filter(|s| !s.is_empty())
                .copied()
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }
}

fn si_name(dims: Dims) -> &'static str {
    match dims {
        SECOND => "s",
        SPEED => "m/s",
        ACCEL => "m/s2",
        ANGLE => "rad",
        ANGULAR_SPEED => "rad/s",
        FORCE => "N",
        _ => "1 (dimensionless)",
    }
}

/// Unpacks `path` into a temporary folder and reads its model description.
fn unpack(path: &Path) -> Result<(Import, XmlFacts), String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let mut archive = zip::ZipArchive::new(file).map_err(|e| format!("not an FMU (a zip archive): {e}"))?;
    let dir = tempfile::Builder::new()
        .prefix("gradbed-fmu")
        .tempdir()
        .map_err(|e| format!("cannot make a folder to unpack it into: {e}"))?;
    archive
        .extract(dir.path())
        .map_err(|e| format!("cannot unpack into {}: {e}", dir.path().display()))?;
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml"))
        .map_err(|e| format!("no readable modelDescription.xml at the archive's root: {e}"))?;
    let facts = read_xml_facts(&xml)?;
    let import = if facts.fmi_version.starts_with("2.") {
        Import::V2(Box::new(
            Fmi2Import::new(dir, &xml).map_err(|e| format!("modelDescription.xml (FMI 2.0): {e}"))?,
        ))
    } else if facts.fmi_version.starts_with("3.") {
        Import::V3(Box::new(
            Fmi3Import::new(dir, &facts.readable_xml).map_err(|e| format!("modelDescription.xml (FMI 3.0): {e}"))?,
        ))
    } else {
        return Err(format!(
            "fmiVersion \"{}\": gradbed imports FMI 2.0 and 3.0",
            facts.fmi_version
        ));
    };
    Ok((import, facts))
}

/// Why an FMU without a `<CoSimulation>` element is refused (FMI 2.0 and 3.0 alike).
const MODEL_EXCHANGE_ONLY: &str =
    "offers model exchange only (no <CoSimulation> in modelDescription.xml): gradbed steps co-simulation FMUs";

/// The variables, the co-simulation model identifier and whether the FMU can be
/// instantiated only once per process.
fn describe(import: &Import, facts: &XmlFacts) -> Result<(Vec<Variable>, String, bool), String> {
    let unit_of = |name: &str| -> Option<String> {
        let (own, declared) = facts.var_units.get(name)?;
        own.clone()
            .or_else(|| declared.as_ref().and_then(|t| facts.type_units.get(t).cloned()))
    };
    match import {
        Import::V2(import) => {
            let md = import.model_description();
            let cs = md
                .co_simulation
                .as_ref()
                .ok_or_else(|| MODEL_EXCHANGE_ONLY.to_owned())?;
            use fmi::fmi2::schema::ScalarVariableElement as E;
            let vars = md
                .model_variables
                .variables
                .iter()
                .map(|v| Variable {
                    name: v.name.clone(),
                    vr: v.value_reference,
                    causality: v.causality.to_string(),
                    variability: v.variability.unwrap_or_default().to_string(),
                    kind: match v.elem {
                        E::Real(_) => VarType::Real,
                        E::Integer(_) => VarType::Integer,
                        E::Boolean(_) => VarType::Boolean,
                        E::String => VarType::Other("String"),
                        E::Enumeration => VarType::Other("Enumeration"),
                    },
                    unit: unit_of(&v.name),
                })
                .collect();
            Ok((
                vars,
                cs.model_identifier.clone(),
                cs.can_be_instantiated_only_once_per_process == Some(true),
            ))
        }
        Import::V3(import) => {
            use fmi::fmi3::schema::{AbstractVariableTrait, Causality, Variability, Variable as V};
            use fmi::schema::traits::FmiInterfaceType;
            let md = import.model_description();
            let cs = md
                .co_simulation
                .as_ref()
                .ok_or_else(|| MODEL_EXCHANGE_ONLY.to_owned())?;
            let vars = md
                .model_variables
                .variables
                .iter()
                .map(|v| {
                    let a: &dyn AbstractVariableTrait = match v {
                        V::Int8(x) => x,
                        V::UInt8(x) => x,
                        V::Int16(x) => x,
                        V::UInt16(x) => x,
                        V::Int32(x) => x,
                        V::UInt32(x) => x,
                        V::Int64(x) => x,
                        V::UInt64(x) => x,
                        V::Float32(x) => x,
                        V::Float64(x) => x,
                        V::Boolean(x) => x,
                        V::String(x) => x,
                        V::Binary(x) => x,
                        V::Clock(x) => x,
                    };
                    let kind = match v {
                        V::Float64(_) => VarType::Real,
                        V::Int32(_) => VarType::Integer,
                        V::Boolean(_) => VarType::Boolean,
                        V::Float32(_) => VarType::Other("Float32"),
                        V::Int8(_) => VarType::Other("Int8"),
                        V::UInt8(_) => VarType::Other("UInt8"),
                        V::Int16(_) => VarType::Other("Int16"),
                        V::UInt16(_) => VarType::Other("UInt16"),
                        V::UInt32(_) => VarType::Other("UInt32"),
                        V::Int64(_) => VarType::Other("Int64"),
                        V::UInt64(_) => VarType::Other("UInt64"),
                        V::String(_) => VarType::Other("String"),
                        V::Binary(_) => VarType::Other("Binary"),
                        V::Clock(_) => VarType::Other("Clock"),
                    };
                    let causality = match a.causality() {
                        Causality::Parameter => "parameter",
                        Causality::CalculatedParameter => "calculatedParameter",
                        Causality::Input => "input",
                        Causality::Output => "output",
                        Causality::Local => "local",
                        Causality::Independent => "independent",
                        _ => "structuralParameter or dependent",
                    };
                    let variability = match a.variability() {
                        Variability::Constant => "constant",
                        Variability::Fixed => "fixed",
                        Variability::Tunable => "tunable",
                        Variability::Discrete => "discrete",
                        Variability::Continuous => "continuous",
                    };
                    Variable {
                        name: a.name().to_owned(),
                        vr: a.value_reference(),
                        causality: causality.to_owned(),
                        variability: variability.to_owned(),
                        kind,
                        unit: unit_of(a.name()),
                    }
                })
                .collect();
            Ok((
                vars,
                cs.model_identifier().to_owned(),
                cs.can_be_instantiated_only_once_per_process() == Some(true),
            ))
        }
    }
}

/// Checks the FMU carries a binary for this machine, and loads it once.
fn check_binary(import: &Import, identifier: &str, version: u8) -> Result<(), String> {
    let (root, relative) = match import {
        Import::V2(i) => (i.archive_path(), i.shared_lib_path(identifier)),
        Import::V3(i) => (i.archive_path(), i.shared_lib_path(identifier)),
    };
    let relative = relative.map_err(|e| format!("no FMI {version}.0 platform folder for this machine: {e}"))?;
    if !root.join(&relative).is_file() {
        let mut present: Vec<String> = std::fs::read_dir(root.join("binaries"))
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        present.sort();
        let sources = root.join("sources").is_dir();
        return Err(format!(
            "has no binary for this machine ({}-{}): {} is missing from the archive (its binaries: {}{})",
            std::env::consts::ARCH,
            std::env::consts::OS,
            relative.display(),
            if present.is_empty() {
                "none".to_owned()
            } else {
                present.join(", ")
            },
            if sources {
                "; it has sources/: build it for this platform"
            } else {
                ""
            }
        ));
    }
    let loaded = match import {
        Import::V2(i) => i.binding(identifier).map(drop),
        Import::V3(i) => i.binding(identifier).map(drop),
    };
    loaded.map_err(|e| format!("cannot load {}: {e}", relative.display()))
}

// ---------------------------------------------------------------------------------
// The controller.

/// A running instance, either version.
enum Instance {
    V2(Box<fmi::fmi2::instance::InstanceCS>),
    V3(Box<fmi::fmi3::instance::InstanceCS>),
}

/// A status other than OK or Warning, named as the FMI function returned it.
fn fmi2_status(function: &str, e: fmi::fmi2::Fmi2Error) -> String {
    let status = match e {
        fmi::fmi2::Fmi2Error::Discard => "fmi2Discard".to_owned(),
        fmi::fmi2::Fmi2Error::Error => "fmi2Error".to_owned(),
        fmi::fmi2::Fmi2Error::Fatal => "fmi2Fatal".to_owned(),
        other => other.to_string(),
    };
    format!("{function} returned {status}")
}

fn fmi3_status(function: &str, e: fmi::fmi3::Fmi3Error) -> String {
    let status = match e {
        fmi::fmi3::Fmi3Error::Discard => "fmi3Discard",
        fmi::fmi3::Fmi3Error::Error => "fmi3Error",
        fmi::fmi3::Fmi3Error::Fatal => "fmi3Fatal",
    };
    format!("{function} returned {status}")
}

impl Instance {
    /// Instantiates the FMU, sets its parameters and initializes it at t = 0.
    fn start(model: &FmuModel) -> Result<Self, String> {
        use fmi::traits::FmiInstance;
        match &model.import {
            Import::V2(import) => {
                use fmi::fmi2::instance::Common;
                let mut i = import
                    .instantiate_cs("gradbed", false, false)
                    .map_err(|e| format!("fmi2Instantiate failed: {e}"))?;
                for (vr, name, value) in &model.parameters {
                    let r = match *value {
                        ParamValue::Real(x) => i.set_real(&[*vr], &[x]),
                        ParamValue::Integer(n) => i.set_integer(&[*vr], &[n]),
                        ParamValue::Boolean(b) => i.set_boolean(&[*vr], &[i32::from(b)]),
                    };
                    r.map_err(|e| format!("setting parameter `{name}`: {}", fmi2_status("fmi2Set", e)))?;
                }
                FmiInstance::enter_initialization_mode(&mut i, None, 0.0, None)
                    .map_err(|e| fmi2_status("fmi2SetupExperiment/fmi2EnterInitializationMode", e))?;
                FmiInstance::exit_initialization_mode(&mut i)
                    .map_err(|e| fmi2_status("fmi2ExitInitializationMode", e))?;
                Ok(Instance::V2(Box::new(i)))
            }
            Import::V3(import) => {
                use fmi::fmi3::{Fmi3Model, GetSet};
                let mut i = import
                    .instantiate_cs("gradbed", false, false, false, false, &[])
                    .map_err(|e| format!("fmi3InstantiateCoSimulation failed: {e}"))?;
                for (vr, name, value) in &model.parameters {
                    let r = match *value {
                        ParamValue::Real(x) => i.set_float64(&[*vr], &[x]),
                        ParamValue::Integer(n) => i.set_int32(&[*vr], &[n]),
                        ParamValue::Boolean(b) => i.set_boolean(&[*vr], &[b]),
                    };
                    r.map_err(|e| format!("setting parameter `{name}`: {}", fmi3_status("fmi3Set", e)))?;
                }
                FmiInstance::enter_initialization_mode(&mut i, None, 0.0, None)
                    .map_err(|e| fmi3_status("fmi3EnterInitializationMode", e))?;
                FmiInstance::exit_initialization_mode(&mut i)
                    .map_err(|e| fmi3_status("fmi3ExitInitializationMode", e))?;
                Ok(Instance::V3(Box::new(i)))
            }
        }
    }

    /// Sets the inputs, steps from `t_s` over `dt_s`, reads the outputs.
    fn step(
        &mut self,
        in_vrs: &[u32],
        inputs: &[f64],
        t_s: f64,
        dt_s: f64,
        out_vrs: &[u32],
        outputs: &mut [f64],
    ) -> Result<(), String> {
        match self {
            Instance::V2(i) => {
                use fmi::fmi2::instance::{CoSimulation, Common};
                if !in_vrs.is_empty() {
                    i.set_real(in_vrs, inputs).map_err(|e| fmi2_status("fmi2SetReal", e))?;
                }
                i.do_step(t_s, dt_s, true).map_err(|e| fmi2_status("fmi2DoStep", e))?;
                i.get_real(out_vrs, outputs)
                    .map_err(|e| fmi2_status("fmi2GetReal", e))?;
            }
            Instance::V3(i) => {
                use fmi::fmi3::{CoSimulation, GetSet};
                if !in_vrs.is_empty() {
                    i.set_float64(in_vrs, inputs)
                        .map_err(|e| fmi3_status("fmi3SetFloat64", e))?;
                }
                let (mut event, mut terminate, mut early, mut last_s) = (false, false, false, t_s);
                i.do_step(t_s, dt_s, true, &mut event, &mut terminate, &mut early, &mut last_s)
                    .map_err(|e| fmi3_status("fmi3DoStep", e))?;
                if terminate {
                    return Err(format!(
                        "fmi3DoStep asked to terminate the simulation (last successful time {last_s} s)"
                    ));
                }
                i.get_float64(out_vrs, outputs)
                    .map_err(|e| fmi3_status("fmi3GetFloat64", e))?;
            }
        }
        Ok(())
    }

    /// Terminates a healthy instance (it is freed when dropped).
    fn terminate(&mut self) {
        use fmi::traits::FmiInstance;
        match self {
            Instance::V2(i) => {
                let _ = FmiInstance::terminate(&mut **i);
            }
            Instance::V3(i) => {
                let _ = FmiInstance::terminate(&mut **i);
            }
        }
    }
}

/// A controller that is an FMU (see the [module](self)).
pub struct FmuController {
    model: Arc<FmuModel>,
    car: LongitudinalModel,
    instance: Option<Instance>,
    pass: Option<GatePass>,
    failure: Option<String>,
    clock: PlanClock,
    step_index: u64,
    /// The FMU's time: the communication point of the next step, s.
    fmu_t_s: f64,
    in_vrs: Vec<u32>,
    in_values: Vec<f64>,
    out_vrs: Vec<u32>,
    out_values: Vec<f64>,
}

impl FmuController {
    fn new(model: Arc<FmuModel>, car: LongitudinalModel) -> Self {
        let in_vrs = model.inputs.iter().map(|i| i.0).collect::<Vec<_>>();
        let out_vrs = model.outputs.iter().map(|o| o.0).collect::<Vec<_>>();
        Self {
            in_values: vec![0.0; in_vrs.len()],
            out_values: vec![0.0; out_vrs.len()],
            in_vrs,
            out_vrs,
            model,
            car,
            instance: None,
            pass: None,
            failure: None,
            clock: PlanClock::default(),
            step_index: 0,
            fmu_t_s: 0.0,
        }
    }

    /// Frees the instance (terminating it first if it is healthy) and lets another in.
    fn stop(&mut self, healthy: bool) {
        if let Some(mut i) = self.instance.take() {
            if healthy {
                i.terminate();
            }
        }
        self.pass = None;
    }

    fn fail(&mut self, at: &str, what: String) {
        self.failure = Some(format!("`{}` at {at}: {what}", self.model.name));
        self.stop(false);
    }

    /// The command from the outputs just read.
    fn command(&self, m: &Measurements) -> Result<ControlOutput, String> {
        let mut pedals = PedalCommand::pedals(0.0, 0.0);
        for ((_, role, unit, var), &raw) in self.model.outputs.iter().zip(&self.out_values) {
            let value = if unit.factor == 1.0 && unit.offset == 0.0 {
                raw
            } else {
                unit.factor * raw + unit.offset
            };
            if !value.is_finite() {
                return Err(format!("output `{var}` ({}) = {raw}: not a finite number", role.name()));
            }
            match role {
                OutputRole::Pedal | OutputRole::Brake => {
                    if !(0.0..=1.0).contains(&value) {
                        return Err(format!(
                            "output `{var}` ({}) = {value}: out of range, must be in [0, 1]",
                            role.name()
                        ));
                    }
                    if *role == OutputRole::Pedal {
                        pedals.pedal = value;
                    } else {
                        pedals.brake = value;
                    }
                }
                OutputRole::AccelMps2 => {
                    let force_n = (self.car.mass_kg + self.car.spin_mass_kg) * value + self.road_load_n(m);
                    return Ok(self.car.output_for_force(force_n, m.speed_mps, 0.0));
                }
                OutputRole::ForceN => return Ok(self.car.output_for_force(value, m.speed_mps, 0.0)),
            }
        }
        Ok(ControlOutput::from_command(pedals))
    }

    /// The grade, rolling and drag forces at the measured grade and speed, N.
    fn road_load_n(&self, m: &Measurements) -> f64 {
        self.car.grade_force_n(m.grade_rad) + self.car.rolling_force_n(m.grade_rad) + self.car.drag_force_n(m.speed_mps)
    }
}

impl Drop for FmuController {
    fn drop(&mut self) {
        self.stop(self.failure.is_none());
    }
}

impl Controller for FmuController {
    fn name(&self) -> &str {
        &self.model.name
    }

    /// Frees an earlier run's instance, if any, and instantiates and initializes a new
    /// one (waiting for another run's instance to be freed first if the FMU can be
    /// instantiated only once per process).
    fn reset(&mut self) {
        self.stop(self.failure.is_none());
        self.failure = None;
        self.clock = PlanClock::default();
        self.step_index = 0;
        self.fmu_t_s = 0.0;
        self.pass = self.model.gate.as_ref().map(|g| g.enter());
        match Instance::start(&self.model) {
            Ok(i) => self.instance = Some(i),
            Err(what) => self.fail("instantiation (t = 0 s)", what),
        }
    }

    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }

    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let tick = self.clock.tick(dt_s);
        let k = self.step_index;
        self.step_index += 1;
        let Some(instance) = self.instance.as_mut() else {
            return ControlOutput::coast();
        };
        for (slot, (_, q, unit)) in self.in_values.iter_mut().zip(&self.model.inputs) {
            let si = q.value(m, dt_s, tick);
            *slot = if unit.factor == 1.0 && unit.offset == 0.0 {
                si
            } else {
                (si - unit.offset) / unit.factor
            };
        }
        let t_s = self.fmu_t_s;
        let result = instance.step(
            &self.in_vrs,
            &self.in_values,
            t_s,
            dt_s,
            &self.out_vrs,
            &mut self.out_values,
        );
        self.fmu_t_s += dt_s;
        let at = format!("step {k} (t = {:.3} s)", m.t_s);
        match result.and_then(|()| self.command(m)) {
            Ok(out) => out,
            Err(what) => {
                self.fail(&at, what);
                ControlOutput::coast()
            }
        }
    }

    fn end_run(&mut self) {
        self.stop(self.failure.is_none());
    }

    fn failure(&self) -> Option<String> {
        self.failure.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantities_round_trip_their_names() {
        for q in Quantity::ALL {
            assert_eq!(Quantity::from_name(&q.name()), Some(q));
        }
        assert_eq!(
            Quantity::from_name("wheel_speed_rr_radps"),
            Some(Quantity::WheelSpeedRadps(3))
        );
        assert_eq!(Quantity::from_name("speed"), None);
    }

    #[test]
    fn units_and_fmi3_float_attributes_are_read_from_the_xml() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="x">
  <UnitDefinitions>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions><Float64Type name="Speed" unit="m/s"/></TypeDefinitions>
  <ModelVariables>
    <Float64 name="v" valueReference="1" causality="input" unit="km/h" nominal="10" start="0"/>
    <Float64 name="w" valueReference="2" causality="input" declaredType="Speed" start="0"/>
  </ModelVariables>
</fmiModelDescription>"#;
        let f = read_xml_facts(xml).unwrap();
        assert_eq!(f.fmi_version, "3.0");
        assert_eq!(f.var_units["v"], (Some("km/h".into()), None));
        assert_eq!(f.var_units["w"], (None, Some("Speed".into())));
        assert_eq!(f.type_units["Speed"], "m/s");
        assert_eq!(f.units["km/h"].dims, SPEED);
        assert_eq!(f.units["km/h"].factor, 0.2777777777777778);
        assert!(!f.readable_xml.contains("unit=\"km/h\"") && !f.readable_xml.contains("nominal"));
        // The Float64Type keeps its unit (the reader knows it there).
        assert!(f.readable_xml.contains(r#"<Float64Type name="Speed" unit="m/s"/>"#));
        assert!(f
            .readable_xml
            .contains(r#"<Float64 name="v" valueReference="1" causality="input"   start="0"/>"#));
    }

    #[test]
    fn fmi2_units_come_from_the_variable_or_its_type() {
        let xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">
  <TypeDefinitions><SimpleType name="A"><Real unit="m/s2"/></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="a" valueReference="1" causality="input"><Real declaredType="A" start="0"/></ScalarVariable>
    <ScalarVariable name="g" valueReference="2" causality="input"><Real unit="deg" start="0"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;
        let f = read_xml_facts(xml).unwrap();
        assert_eq!(f.var_units["a"], (None, Some("A".into())));
        assert_eq!(f.type_units["A"], "m/s2");
        assert_eq!(f.var_units["g"], (Some("deg".into()), None));
        assert_eq!(f.readable_xml, xml);
    }
}
