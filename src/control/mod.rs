//! Longitudinal speed controllers behind one trait.
//!
//! A controller sees a [`Plan`] and the car's [`Measurements`] and nothing else: no
//! simulator type appears in [`Controller`]'s methods.
//!
//! | module | controller |
//! |---|---|
//! | [`ga_sdc`] | the paper's gradient-aware shrinking-domain controller |
//! | [`pid`] | the flat-tuned PID baseline, and the PID with slope feedforward |
//! | [`mpc`] | a linear MPC solved as a QP (Clarabel) every step |
//! | [`model`] | the controllers' shared model of the car: force <-> pedals |
//! | [`registry`] | controller names -> constructors, open to a user's controllers |

pub mod ga_sdc;
pub mod model;
pub mod mpc;
pub mod pid;
pub mod registry;

pub use registry::{ControllerError, ControllerRegistry, PreparedController, SettingsContext};

use crate::estimation::Measurements;
use crate::plan::Plan;
use crate::types::{Mode, PedalCommand};

/// A controller's output for one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Pedal commands.
    pub command: PedalCommand,
    /// Which actuator is in use.
    pub mode: Mode,
}

impl ControlOutput {
    /// Accelerator only.
    pub fn drive(pedal: f64) -> Self {
        Self {
            command: PedalCommand { pedal, brake: 0.0 },
            mode: Mode::Drive,
        }
    }

    /// Brake only.
    pub fn brake(brake: f64) -> Self {
        Self {
            command: PedalCommand { pedal: 0.0, brake },
            mode: Mode::Brake,
        }
    }

    /// Neither pedal.
    pub fn coast() -> Self {
        Self::default()
    }
}

/// A longitudinal speed controller.
///
/// A run calls [`reset`](Controller::reset) once before its first step, then
/// [`on_plan`](Controller::on_plan) whenever the planner publishes and
/// [`step`](Controller::step) at the control rate. A controller may publish signals of
/// its own (an estimate it keeps, a term of its law): they become trace columns
/// `ctrl_<name>` in the CSV and series `signals/ctrl_<name>` in the recording.
pub trait Controller {
    /// Short name, e.g. `ga-sdc`.
    fn name(&self) -> &str;
    /// Returns to the state of a controller just built: no plan, no memory of earlier
    /// runs.
    fn reset(&mut self);
    /// A new plan arrived (the planner publishes at its own rate).
    fn on_plan(&mut self, plan: &Plan, m: &Measurements);
    /// One control step, `dt_s` after the previous one.
    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput;
    /// Names of the signals this controller publishes (SI units in the names), fixed for
    /// the run; none by default.
    fn signal_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// Appends the current values of [`signal_names`](Controller::signal_names), in
    /// that order, to `out` (called at every trace row).
    fn signals(&self, _out: &mut Vec<f64>) {}
}
