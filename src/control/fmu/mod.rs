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
//! *Build* makes a controller; each run's [`Controller::reset`](crate::control::Controller::reset) instantiates the FMU
//! (one instance per run, freed at the run's end), sets the parameters, initializes it
//! at t = 0 and each control step sets the inputs, calls `fmi2DoStep`/`fmi3DoStep`
//! over the control period and reads the outputs. A status other than OK or Warning, an
//! FMI 3.0 request to terminate, or an output that is NaN or (for pedals) outside
//! [0, 1] fails the run at that step ([`Controller::failure`](crate::control::Controller::failure): exit 1, the trace kept).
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
//! into pedals by the controllers' model of the car ([`LongitudinalModel`](crate::control::model::LongitudinalModel)): the force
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

//!
//! | file | what it holds |
//! |---|---|
//! | this file | the paths, and [`prepare`]: the steps in order |
//! | `package` | the archive unpacked, the co-simulation interface, the binary for this machine |
//! | `description` | `modelDescription.xml` read |
//! | `mapping` | the mapping file, resolved against the model description (causality, type, unit) |
//! | `instance` | [`FmuController`]: one instance per run, stepped at the control period; the once-per-process gate |
//! | `api` | the standard's C API, bound at run time |

use std::path::{Path, PathBuf};
use std::sync::Arc;

mod api;
mod description;
mod instance;
mod mapping;
mod package;

use instance::{gate_for, FmuModel};
use mapping::{ConfigFile, MappingFile, Resolved};
use package::{load_binary, no_co_simulation, unpack};

use super::prepared::{ControllerError, PreparedController, SettingsContext};
use crate::config::read_toml;

pub use super::prepared::FMU_PREFIX;
/// What gradbed can feed an FMU input: the read quantities of the one table
/// ([`super::quantities`]).
pub use super::quantities::Quantity;
pub use instance::FmuController;

/// The suffix of the mapping file beside an FMU: `NAME.fmu` -> `NAME.mapping.toml`.
pub const MAPPING_SUFFIX: &str = ".mapping.toml";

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

    let Resolved {
        inputs,
        outputs,
        parameters,
    } = mapping::resolve(&mapping, mapping_file.as_ref(), &md, &shown, &path, &fmu_err)?;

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
