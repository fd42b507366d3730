//! The controller an FMU is: one instance per run (instantiated, its parameters set and
//! initialized at the run's reset, freed at its end), stepped at the control period
//! (the inputs set from the table's quantities, `fmi2DoStep`/`fmi3DoStep`, the outputs
//! read and turned into the command), and the gate that lets one instance at a time
//! exist of an FMU that can be instantiated only once per process.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, OnceLock};

use super::api::{self, Binary, Instance, ParamValue};
use super::description::UnitDef;
use crate::control::model::LongitudinalModel;
use crate::control::quantities::{Command, Quantity, Request, Sample};
use crate::control::{ControlOutput, Controller};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};

/// An FMU unpacked and read, with its mapping checked: what every run's controller
/// is built from.
pub(super) struct FmuModel {
    /// The controller's name (`fmu:PATH`).
    pub(super) name: String,
    /// The unpacked archive (deleted when the last controller built from it is).
    pub(super) unpacked: tempfile::TempDir,
    /// FMI 2.0's `guid` or FMI 3.0's `instantiationToken`.
    pub(super) token: String,
    /// The binary, loaded.
    pub(super) binary: Arc<Binary>,
    /// Inputs fed each step: value reference, quantity, (factor, offset) of the
    /// variable's unit.
    pub(super) inputs: Vec<(u32, Quantity, UnitDef)>,
    /// Outputs read each step.
    pub(super) outputs: Vec<(u32, Command, UnitDef, String)>,
    /// Parameters set before initialization.
    pub(super) parameters: Vec<(u32, String, ParamValue)>,
    /// Set for an FMU that can be instantiated only once per process.
    pub(super) gate: Option<Arc<Gate>>,
}

/// Lets one instance of an FMU exist at a time (`canBeInstantiatedOnlyOncePerProcess`).
#[derive(Default)]
pub(super) struct Gate {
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
pub(super) fn gate_for(path: &Path) -> Arc<Gate> {
    static GATES: OnceLock<Mutex<HashMap<PathBuf, Arc<Gate>>>> = OnceLock::new();
    let key = path.canonicalize().unwrap_or_else(|_| path.to_owned());
    let mut gates = GATES
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    gates.entry(key).or_default().clone()
}

/// A controller that is an FMU (see the [module](super)).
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
    pub(super) fn new(model: Arc<FmuModel>, car: LongitudinalModel) -> Self {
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
        let mut given = Vec::with_capacity(self.out_values.len());
        for ((_, role, unit, var), &raw) in self.model.outputs.iter().zip(&self.out_values) {
            let value = if unit.factor == 1.0 && unit.offset == 0.0 {
                raw
            } else {
                unit.factor * raw + unit.offset
            };
            if !value.is_finite() {
                return Err(format!("output `{var}` ({}) = {raw}: not a finite number", role.name()));
            }
            if !role.accepts(value) {
                return Err(format!(
                    "output `{var}` ({}) = {value}: out of range, must be {}",
                    role.name(),
                    role.allowed()
                ));
            }
            given.push((*role, value));
        }
        Ok(Request::from_commands(&given)?.output(&self.car, m))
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
            let si = q.value(&Sample { m, dt_s, plan: tick });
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
