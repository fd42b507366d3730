//! A controller packaged as an FMU: `fmu:PATH.fmu`, an FMI 2.0 or 3.0 co-simulation
//! FMU. Its model description is read by `description`, its binary bound at run time
//! through the standard's C API as `api` declares it (no bindings are generated at
//! build time).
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
//! `m/s2`, `rad`, ...). A variable without a unit is not checked.
//!
//! **Once per process.** An FMU with `canBeInstantiatedOnlyOncePerProcess` has at most
//! one instance at a time in gradbed's process: runs of it in a parallel sweep wait for
//! each other (they are serialized, not refused).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, OnceLock};

use serde::Deserialize;

mod api;
mod description;

use api::{Binary, Instance, ParamValue};
use description::{Dims, ModelDescription, UnitDef, VarType, Variable, DIMLESS};

use super::model::LongitudinalModel;
use super::prepared::{ControllerError, PreparedController, SettingsContext};
use super::{ControlOutput, Controller};
use crate::config::{read_toml, Checker};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};
use crate::types::PedalCommand;

pub use super::prepared::FMU_PREFIX;

/// The suffix of the mapping file beside an FMU: `NAME.fmu` -> `NAME.mapping.toml`.
pub const MAPPING_SUFFIX: &str = ".mapping.toml";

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

/// An FMU unpacked and read, with its mapping checked: what every run's controller
/// is built from.
struct FmuModel {
    /// The controller's name (`fmu:PATH`).
    name: String,
    /// The unpacked archive (deleted when the last controller built from it is).
    unpacked: tempfile::TempDir,
    /// FMI 2.0's `guid` or FMI 3.0's `instantiationToken`.
    token: String,
    /// The binary, loaded.
    binary: Arc<Binary>,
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

    let (unpacked, md) = unpack(&path).map_err(fmu_err)?;
    let version = md.version;
    let cs = md
        .co_simulation
        .as_ref()
        .ok_or_else(|| fmu_err(no_co_simulation(&md.interfaces)))?;
    let binary = load_binary(unpacked.path(), &cs.model_identifier, version).map_err(fmu_err)?;
    let once = cs.once_per_process;
    let variables = &md.variables;

    let checker = mapping_file.as_ref().map(|(p, _)| Checker::new(p));
    let prefix = mapping_file.as_ref().map_or("", |(_, p)| *p);
    let resolver = Resolver {
        fmu: &shown,
        version,
        variables,
        units: &md.units,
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
        if var.is_array {
            return Err(bad_p(format!(
                "variable `{var_name}` of {shown} is an array (it has <Dimension>): gradbed sets scalar parameters"
            )));
        }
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
        unpacked,
        token: md.token.clone(),
        binary: Arc::new(binary),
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
    units: &'a HashMap<String, UnitDef>,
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
        if var.is_array {
            return Err(format!(
                "variable `{name}` of {} is an array (it has <Dimension>): gradbed maps scalar variables",
                self.fmu
            ));
        }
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
        if let Some(def) = self.units.get(unit) {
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
fn unpack(path: &Path) -> Result<(tempfile::TempDir, ModelDescription), String> {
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
    let md = ModelDescription::parse(&xml)?;
    Ok((dir, md))
}

/// Why an FMU without a `<CoSimulation>` element is refused (FMI 2.0 and 3.0 alike),
/// naming the interfaces it does declare (`interfaces`, the elements' names).
fn no_co_simulation(interfaces: &[&str]) -> String {
    let offered: Vec<&str> = interfaces
        .iter()
        .map(|i| match *i {
            "ModelExchange" => "model exchange",
            "ScheduledExecution" => "scheduled execution",
            other => other,
        })
        .collect();
    let what = match offered.as_slice() {
        [] => "declares no interface (no <ModelExchange>, <CoSimulation> or <ScheduledExecution>)".to_owned(),
        [one] => format!("offers {one} only (no <CoSimulation> in modelDescription.xml)"),
        many => format!(
            "offers {} only (no <CoSimulation> in modelDescription.xml)",
            many.join(" and ")
        ),
    };
    format!("{what}: gradbed steps co-simulation FMUs")
}

/// The platform folder under `binaries/` for this machine in FMI `version`
/// (FMI 2.0: `linux64`, `win64`, `darwin64`, ...; FMI 3.0: `x86_64-linux`, ...).
fn platform_folder(version: u8) -> Option<String> {
    use std::env::consts::{ARCH, OS};
    if version == 2 {
        let folder = match (OS, ARCH) {
            ("linux", "x86_64") => "linux64",
            ("linux", "x86") => "linux32",
            ("windows", "x86_64") => "win64",
            ("windows", "x86") => "win32",
            ("macos", "x86_64" | "aarch64") => "darwin64",
            _ => return None,
        };
        return Some(folder.to_owned());
    }
    let arch = match ARCH {
        "x86_64" | "aarch64" | "x86" => ARCH,
        "arm" => "aarch32",
        _ => return None,
    };
    let os = match OS {
        "linux" | "windows" => OS,
        "macos" => "darwin",
        _ => return None,
    };
    Some(format!("{arch}-{os}"))
}

/// Checks the FMU carries a binary for this machine, and loads it.
fn load_binary(root: &Path, identifier: &str, version: u8) -> Result<Binary, String> {
    let folder = platform_folder(version).ok_or_else(|| {
        format!(
            "no FMI {version}.0 platform folder for this machine ({}-{})",
            std::env::consts::ARCH,
            std::env::consts::OS
        )
    })?;
    let relative = Path::new("binaries")
        .join(folder)
        .join(format!("{identifier}.{}", std::env::consts::DLL_EXTENSION));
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
    Binary::open(&root.join(&relative), version).map_err(|e| format!("cannot load {}: {e}", relative.display()))
}

// ---------------------------------------------------------------------------------
// The controller.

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
        let model = &self.model;
        let start = api::Start {
            instance_name: "gradbed",
            token: &model.token,
            resources: &model.unpacked.path().join("resources"),
            parameters: &model.parameters,
        };
        match Instance::start(&model.binary, &start) {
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

    /// An FMU without co-simulation is refused naming what it does offer: scheduled
    /// execution alone (FMI 3.0) is not called model exchange.
    #[test]
    fn a_refusal_names_the_interfaces_offered() {
        let read = |body: &str| {
            let xml = format!(
                "<fmiModelDescription fmiVersion=\"3.0\" instantiationToken=\"t\">{body}</fmiModelDescription>"
            );
            let md = ModelDescription::parse(&xml).unwrap();
            assert!(md.co_simulation.is_none());
            no_co_simulation(&md.interfaces)
        };
        assert!(read("<ScheduledExecution modelIdentifier=\"m\"/>")
            .starts_with("offers scheduled execution only (no <CoSimulation>"));
        assert!(
            read("<ModelExchange modelIdentifier=\"m\"/>").starts_with("offers model exchange only (no <CoSimulation>")
        );
        assert!(
            read("<ModelExchange modelIdentifier=\"m\"/><ScheduledExecution modelIdentifier=\"m\"/>")
                .starts_with("offers model exchange and scheduled execution only")
        );
        assert!(read("").starts_with("declares no interface"));
    }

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
}
