//! Closed-loop runs: a scenario's planner, a controller and the car, through the one
//! run loop ([`crate::drive::run_observed`]).
//!
//! The controller is handed the [`Measurements`] only; the true state stays with the
//! loop, for the trace and the metrics.

use std::cell::Cell;
use std::time::Instant;

use crate::control::{Controller, Mode};
use crate::drive::{run_observed, RunPeriods, TRACE_PERIOD_S};
use crate::estimation::{Measurements, Perception};
use crate::metrics::MetricSample;
use crate::plan::{Plan, Scenario};
use crate::sim::{SimError, Simulation, VehicleState};

/// Default control rate, Hz.
pub const DEFAULT_CONTROL_RATE_HZ: f64 = 100.0;
/// Allowed control rates, Hz: at most the physics rate (a controller asked more often
/// than the car is stepped sees nothing new).
pub const CONTROL_RATE_RANGE_HZ: (f64, f64) = (1.0, 1000.0);

/// One trace row of a closed-loop run.
#[derive(Debug, Clone, Copy)]
pub struct ClosedLoopRow<'a> {
    /// True state.
    pub state: &'a VehicleState,
    /// What the controller knew.
    pub measurements: &'a Measurements,
    /// The planner's reference at this instant, m/s.
    pub v_ref_mps: f64,
    /// The plan in force.
    pub plan: Plan,
    /// The actuator in use.
    pub mode: Mode,
}

/// What a closed-loop run produced.
#[derive(Debug, Clone)]
pub struct ClosedLoopResult {
    /// The 10 ms rows the metrics use.
    pub samples: Vec<MetricSample>,
    /// Controller compute time per control step, ns.
    pub step_ns: Vec<f64>,
    /// The physics failure that ended the run early, if any.
    pub error: Option<SimError>,
    /// Simulated time reached, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
}

/// Runs `scenario` with `controller` at `control_rate_hz`, calling `on_row` every 10 ms.
pub fn run_scenario(
    sim: &mut Simulation,
    perception: &mut Perception,
    scenario: &Scenario,
    controller: &mut dyn Controller,
    control_rate_hz: f64,
    mut on_row: impl FnMut(&ClosedLoopRow),
) -> ClosedLoopResult {
    let control_dt = 1.0 / control_rate_hz;
    let planner_period = 1.0 / scenario.planner_rate_hz;
    let plan = Cell::new(scenario.plan_at(0.0));
    let mode = Cell::new(Mode::Coast);
    let mut next_plan_s = 0.0;
    let mut step_ns = Vec::with_capacity((scenario.duration_s() * control_rate_hz) as usize + 1);
    let mut samples = Vec::with_capacity((scenario.duration_s() / TRACE_PERIOD_S) as usize + 1);
    let mut last_t = 0.0;
    let periods = RunPeriods {
        control_period_s: control_dt,
        sample_period_s: TRACE_PERIOD_S,
    };
    let wall = Instant::now();
    let result = run_observed(
        sim,
        scenario.duration_s(),
        periods,
        perception,
        |state, m| {
            // The computer's clock is not ground truth about the car.
            let t = state.t_s;
            if t + 1e-9 >= next_plan_s {
                let p = scenario.plan_at(t);
                controller.on_plan(&p, m);
                plan.set(p);
                next_plan_s += planner_period;
            }
            let start = Instant::now();
            let out = controller.step(m, control_dt);
            step_ns.push(start.elapsed().as_nanos() as f64);
            mode.set(out.mode);
            out.command
        },
        |state, m| {
            let v_ref_mps = scenario.reference_mps(state.t_s);
            last_t = state.t_s;
            samples.push(MetricSample {
                t_s: state.t_s,
                v_mps: state.v_mps,
                v_ref_mps,
                a_mps2: state.a_mps2,
                motor_power_w: state.motor_torque_nm * state.motor_speed_radps,
                mode: mode.get(),
            });
            on_row(&ClosedLoopRow {
                state,
                measurements: m,
                v_ref_mps,
                plan: plan.get(),
                mode: mode.get(),
            });
        },
    );
    ClosedLoopResult {
        samples,
        step_ns,
        error: result.err(),
        sim_time_s: last_t,
        wall_time_s: wall.elapsed().as_secs_f64(),
    }
}
