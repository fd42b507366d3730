//! `autoware-pid`: a re-implementation of Autoware's `pid_longitudinal_controller`
//! (autoware.universe 0.43.0, `control/autoware_pid_longitudinal_controller`), the
//! longitudinal controller of the most used open-source driving stack.
//!
//! Per control step, as upstream: the car's travel over the actuator delay is
//! predicted (from the raw acceleration commands of the last delay, or from the
//! measured acceleration when there are none) and the target point moved that far
//! along the plan; the control state (DRIVE, STOPPING, STOPPED, EMERGENCY) is updated
//! from the distance to the stop point and whether the car stands; the state's raw
//! acceleration (DRIVE: the plan's acceleration, scaled by current over target speed,
//! plus a PID on the low-passed speed error with per-term limits; STOPPING: the smooth
//! stop; both clamped and jerk-limited; EMERGENCY: a ramp to `emergency_acc` at
//! `emergency_jerk`) gets the acceleration feedback and the slope compensation
//! `g sin(pitch)` (the pitch low-passed, clamped to +-0.1 rad); STOPPED holds
//! `stopped_acc` with none of these. Every state's output is rate-limited.
//! The acceleration becomes pedals through the vehicle's accel/brake map
//! ([`map`], calibrated by `gradbed calibrate` from constant-pedal runs on flat ground,
//! as Autoware's maps are).
//!
//! What gradbed's plans change (docs/controllers.md): the trajectory is the plan's
//! speed profile over time, and the nearest point is the plan's present (upstream's
//! later "temporal" reference mode), the target point the travel over the delay further
//! along it; the stop point is where it reaches zero (no stop point ahead: no stop
//! distance, so DRIVE), and once the reference is at rest the distance the car travels
//! is its overshoot; there is no steering, so the steer has always converged; filter
//! gains, which upstream are per 30 ms cycle (`ctrl_period`), keep their time constants
//! at gradbed's control period; the step is the control period (upstream clamps its
//! measured cycle time to 0.5-2 `ctrl_period`); the time under autonomous control is
//! the run's.
//!
//! Settings: `controllers/autoware-pid.toml` (the package's parameter file, with its
//! names); the maps: `controllers/autoware-pid/<vehicle>.accel_map.csv` and
//! `.brake_map.csv`.

pub mod map;
mod params;
pub mod smooth_stop;

pub use params::{AutowarePidParams, SlopeSource};

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use self::map::AccelBrakeMap;
use self::smooth_stop::SmoothStop;
use super::{ControlOutput, Controller, ControllerError, ControllerRegistry, PreparedController, SettingsContext};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};

/// The controller's state, Autoware's `ControlState`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlState {
    /// Following the plan.
    Drive,
    /// Closing the last distance to the stop point (smooth stop).
    Stopping,
    /// Standing, held by the brake.
    Stopped,
    /// Past the stop point: braking hard.
    Emergency,
}

impl ControlState {
    /// Autoware's numbering (DRIVE 0 ... EMERGENCY 3), the `state` signal.
    pub fn code(self) -> f64 {
        match self {
            Self::Drive => 0.0,
            Self::Stopping => 1.0,
            Self::Stopped => 2.0,
            Self::Emergency => 3.0,
        }
    }
}

/// Autoware's PID: per-term limits, the integral clamped in its state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pid {
    integral: f64,
    prev_error: f64,
    first: bool,
}

impl Default for Pid {
    fn default() -> Self {
        Self {
            integral: 0.0,
            prev_error: 0.0,
            first: true,
        }
    }
}

impl Pid {
    fn calculate(&mut self, p: &AutowarePidParams, error: f64, dt_s: f64, integrate: bool) -> f64 {
        let term_p = (p.kp * error).clamp(p.min_p_effort, p.max_p_effort);
        if integrate {
            self.integral += error * dt_s;
            // Upstream bounds the state by the term's limits over ki (none with ki = 0,
            // when the term is zero anyway).
            if p.ki > 0.0 {
                self.integral = self.integral.clamp(p.min_i_effort / p.ki, p.max_i_effort / p.ki);
            }
        }
        let term_i = p.ki * self.integral;
        let term_d = if self.first {
            0.0
        } else {
            (p.kd * (error - self.prev_error) / dt_s).clamp(p.min_d_effort, p.max_d_effort)
        };
        self.prev_error = error;
        self.first = false;
        (term_p + term_i + term_d).clamp(p.min_out, p.max_out)
    }
}

/// Gravity as Autoware's slope compensation takes it, m/s^2.
const AUTOWARE_GRAVITY_MPS2: f64 = 9.81;
/// A speed below this is zero on the plan (Autoware's zero-velocity search), m/s.
const ZERO_SPEED_MPS: f64 = 1e-3;
/// The feedforward's scale (current over target speed) is clamped to this range, as
/// upstream 0.43.0 hard-codes it (later versions: `ff_scale_min`, `ff_scale_max`).
const FF_SCALE_RANGE: (f64, f64) = (0.5, 2.0);
/// The target speed below which the feedforward's scale divides by this instead, m/s.
const FF_SCALE_MIN_TARGET_MPS: f64 = 0.1;
/// A predicted travel over the delay shorter than this leaves the target point at the
/// nearest point, m (upstream's threshold).
const MIN_DELAY_TRAVEL_M: f64 = 0.01;
/// Largest stop distance the `stop_dist_m` signal shows (none ahead), m.
const NO_STOP_SIGNAL_M: f64 = 1000.0;

/// The plan as a trajectory: speed and acceleration `distance_m` ahead of the car
/// along the profile from `elapsed_s` on (the trajectory ends where it stops).
fn point_at_distance(plan: &Plan, elapsed_s: f64, distance_m: f64) -> (f64, f64) {
    let v0 = plan.profile_mps(elapsed_s);
    let remaining_s = plan.horizon_s - elapsed_s;
    if remaining_s > 0.0 {
        let k = (plan.target_mps - plan.reference_mps) / plan.horizon_s;
        let ramp_m = v0 * remaining_s + 0.5 * k * remaining_s * remaining_s;
        if distance_m <= ramp_m {
            let t = if k.abs() < 1e-12 {
                distance_m / v0
            } else {
                (-v0 + (v0 * v0 + 2.0 * k * distance_m).max(0.0).sqrt()) / k
            };
            return (v0 + k * t, k);
        }
    }
    (plan.target_mps, 0.0)
}

/// The plan's acceleration at `elapsed_s`, m/s^2.
fn accel_at(plan: &Plan, elapsed_s: f64) -> f64 {
    if elapsed_s < plan.horizon_s {
        (plan.target_mps - plan.reference_mps) / plan.horizon_s
    } else {
        0.0
    }
}

/// Autoware's first-order low-pass, `x <- g x + (1 - g) u`.
fn lowpass(state: &mut f64, input: f64, gain: f64) -> f64 {
    *state = gain * *state + (1.0 - gain) * input;
    *state
}

/// Moves `value` from `prev` by at most `max_rate` up and `min_rate` down per second.
fn rate_limit(value: f64, prev: f64, dt_s: f64, max_rate: f64, min_rate: f64) -> f64 {
    prev + ((value - prev) / dt_s).clamp(min_rate, max_rate) * dt_s
}

/// The `autoware-pid` controller.
#[derive(Debug, Clone)]
pub struct AutowarePid {
    p: AutowarePidParams,
    map: Arc<AccelBrakeMap>,
    clock: PlanClock,
    state: ControlState,
    now_s: f64,
    last_running_s: f64,
    pid: Pid,
    lpf_vel_error: f64,
    lpf_acc_error: f64,
    lpf_pitch: f64,
    prev_raw_acc: f64,
    prev_out_acc: f64,
    /// Raw acceleration commands while in DRIVE (time s, m/s^2): the delay's history.
    acc_history: VecDeque<(f64, f64)>,
    /// Measured speeds of the last delay (time s, m/s), for the smooth stop.
    vel_history: VecDeque<(f64, f64)>,
    smooth_stop: SmoothStop,
    prev_keep_stopped: Option<bool>,
    /// Distance travelled since the plan came to rest, m (the overshoot).
    past_stop_m: f64,
    stop_dist_m: f64,
    slope_rad: f64,
}

impl AutowarePid {
    /// The controller with these parameters and this vehicle's map; it starts STOPPED,
    /// as upstream.
    pub fn new(p: AutowarePidParams, map: Arc<AccelBrakeMap>) -> Self {
        Self {
            p,
            map,
            clock: PlanClock::default(),
            state: ControlState::Stopped,
            now_s: 0.0,
            last_running_s: 0.0,
            pid: Pid::default(),
            lpf_vel_error: 0.0,
            lpf_acc_error: 0.0,
            lpf_pitch: 0.0,
            prev_raw_acc: 0.0,
            prev_out_acc: 0.0,
            acc_history: VecDeque::new(),
            vel_history: VecDeque::new(),
            smooth_stop: SmoothStop::default(),
            prev_keep_stopped: None,
            past_stop_m: 0.0,
            stop_dist_m: 0.0,
            slope_rad: 0.0,
        }
    }

    /// The control state.
    pub fn state(&self) -> ControlState {
        self.state
    }

    /// A per-cycle filter gain of Autoware's at this step's length (same time constant).
    fn gain(&self, per_cycle: f64, dt_s: f64) -> f64 {
        per_cycle.powf(dt_s / self.p.ctrl_period)
    }

    /// The speed (m/s) and the distance travelled (m) after the delay: from the raw
    /// commands of the last delay if there are any, else from the measured
    /// acceleration held.
    fn predict_after_delay(&self, v: f64, a: f64) -> (f64, f64) {
        let delay = self.p.delay_compensation_time;
        if self.acc_history.is_empty() {
            let t_stop = if a != 0.0 { -v / a } else { f64::INFINITY };
            let t = if t_stop > 0.0 && t_stop < delay { t_stop } else { delay };
            return (v + a * t, (v * t + 0.5 * a * t * t).abs());
        }
        let (mut pred_v, mut dist) = (v, 0.0);
        for (i, &(stamp, acc)) in self.acc_history.iter().enumerate() {
            if self.now_s - stamp > delay {
                continue;
            }
            let end = self.acc_history.get(i + 1).map_or(self.now_s, |next| next.0);
            let d = (end - stamp).min(delay);
            dist += (pred_v.abs() * d + 0.5 * acc * d * d).abs();
            pred_v += if pred_v >= 0.0 { acc * d } else { -acc * d };
            // As upstream: a sign flip (or, from rest, any negative prediction) stops it.
            if pred_v / v < 0.0 {
                pred_v = 0.0;
                break;
            }
        }
        (pred_v, dist)
    }

    /// The stop distance along the plan, m: positive ahead, negative once past it;
    /// infinite when the plan does not stop.
    fn stop_distance(&mut self, plan: &Plan, elapsed_s: f64, v: f64, dt_s: f64) -> f64 {
        let v_now = plan.profile_mps(elapsed_s);
        if v_now < ZERO_SPEED_MPS {
            self.past_stop_m += v * dt_s;
            return -self.past_stop_m;
        }
        self.past_stop_m = 0.0;
        if plan.target_mps < ZERO_SPEED_MPS {
            let remaining_s = (plan.horizon_s - elapsed_s).max(0.0);
            return 0.5 * (v_now + plan.target_mps) * remaining_s;
        }
        f64::INFINITY
    }

    fn update_state(&mut self, stop_dist: f64, v: f64, v_nearest: f64, pred_v: f64) {
        let p = &self.p;
        let departure_from_stopping = stop_dist > p.drive_state_stop_dist + p.drive_state_offset_stop_dist;
        let departure_from_stopped = stop_dist > p.drive_state_stop_dist;
        let stopping_condition = stop_dist < p.stopping_state_stop_dist;
        // Forward only: a car rolling back counts as not running.
        let not_running = v.abs() < p.stopped_state_entry_vel || v < 0.0;
        if !not_running {
            self.last_running_s = self.now_s;
        }
        let stopped_condition = self.now_s - self.last_running_s > p.stopped_state_entry_duration_time;
        let emergency_condition = p.enable_overshoot_emergency
            && stop_dist < -p.emergency_state_overshoot_stop_dist
            && v_nearest < ZERO_SPEED_MPS;
        if self.state != ControlState::Stopped {
            self.prev_keep_stopped = None;
        }
        let delay = p.delay_compensation_time;
        match self.state {
            ControlState::Drive => {
                if emergency_condition {
                    self.state = ControlState::Emergency;
                } else if p.enable_smooth_stop {
                    if stopping_condition {
                        let pred_stop_dist = stop_dist - 0.5 * (pred_v + v) * delay;
                        self.smooth_stop.init(p, pred_v, pred_stop_dist, self.now_s);
                        self.state = ControlState::Stopping;
                    }
                } else if stopped_condition && !departure_from_stopped {
                    self.state = ControlState::Stopped;
                }
            }
            ControlState::Stopping => {
                if emergency_condition {
                    self.state = ControlState::Emergency;
                } else if stopped_condition {
                    self.state = ControlState::Stopped;
                } else if departure_from_stopping {
                    self.pid = Pid::default();
                    self.lpf_vel_error = 0.0;
                    // Upstream 0.43.0 restarts the published command from the raw one.
                    self.prev_out_acc = self.prev_raw_acc.max(0.0);
                    self.state = ControlState::Drive;
                }
            }
            ControlState::Stopped => {
                if departure_from_stopped {
                    // No steering here: the steer has always converged, so only the
                    // first departing cycle keeps the car stopped, as upstream.
                    let current_keep = false;
                    let keep = self.prev_keep_stopped.is_none_or(|k| k) || current_keep;
                    self.prev_keep_stopped = Some(current_keep);
                    if !(p.enable_keep_stopped_until_steer_convergence && keep) {
                        self.pid = Pid::default();
                        self.lpf_vel_error = 0.0;
                        self.lpf_acc_error = 0.0;
                        self.state = ControlState::Drive;
                    }
                }
            }
            ControlState::Emergency => {
                // Under autonomous control an emergency ends only in a stop.
                if stopped_condition {
                    self.state = ControlState::Stopped;
                }
            }
        }
    }

    /// The raw acceleration of DRIVE: feedforward plus PID, brake keeping.
    fn drive_acc(&mut self, plan: &Plan, elapsed_s: f64, v: f64, target: (f64, f64), dt_s: f64) -> f64 {
        let p = &self.p;
        let (v_target, a_target) = target;
        let gain = self.gain(p.lpf_vel_error_gain, dt_s);
        let error = lowpass(&mut self.lpf_vel_error, v_target - v, gain);
        let moving = v.abs() > p.current_vel_threshold_pid_integration;
        let stuck = !moving && self.now_s > p.time_threshold_before_pid_integration;
        let integrate = moving || (p.enable_integration_at_low_speed && stuck);
        let pid = self.pid.calculate(p, error, dt_s, integrate);
        let ff_scale =
            (v.abs() / v_target.abs().max(FF_SCALE_MIN_TARGET_MPS)).clamp(FF_SCALE_RANGE.0, FF_SCALE_RANGE.1);
        let mut acc = a_target * ff_scale + pid;
        if p.enable_brake_keeping_before_stop && plan.target_mps < ZERO_SPEED_MPS && elapsed_s < plan.horizon_s {
            // The plan's deceleration before its stop is its ramp's.
            let limit = p.brake_keeping_acc.max(accel_at(plan, elapsed_s));
            acc = acc.min(limit);
        }
        acc
    }

    fn pedals(&self, acc_mps2: f64, v: f64) -> ControlOutput {
        let pedals = self.map.pedals_for(acc_mps2, v);
        if pedals.accel > 0.0 {
            ControlOutput::drive(pedals.accel)
        } else if pedals.brake > 0.0 {
            ControlOutput::brake(pedals.brake)
        } else {
            ControlOutput::coast()
        }
    }
}

/// The map files of `vehicle` under `data_dir`: accelerator, brake.
pub fn map_paths(data_dir: &Path, vehicle: &str) -> (PathBuf, PathBuf) {
    map_paths_in(&data_dir.join("controllers").join("autoware-pid"), vehicle)
}

/// The accel and brake maps of `vehicle` in folder `dir`.
pub fn map_paths_in(dir: &Path, vehicle: &str) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("{vehicle}.accel_map.csv")),
        dir.join(format!("{vehicle}.brake_map.csv")),
    )
}

/// The maps a controller for `ctx`'s vehicle reads: beside a vehicle file given by path
/// if both are there, else [`map_paths`].
pub fn map_paths_for(ctx: &SettingsContext<'_>) -> (PathBuf, PathBuf) {
    if let Some(dir) = ctx.vehicle_dir {
        let (accel, brake) = map_paths_in(dir, ctx.vehicle_name);
        if accel.is_file() && brake.is_file() {
            return (accel, brake);
        }
    }
    map_paths(ctx.data_dir, ctx.vehicle_name)
}

/// Registers `autoware-pid`: parameters from `controllers/autoware-pid.toml`, the
/// vehicle's accel/brake map from `controllers/autoware-pid/`.
pub fn register(registry: &mut ControllerRegistry) {
    registry.register(
        "autoware-pid",
        "Autoware's pid_longitudinal_controller (0.43.0), with the vehicle's accel/brake map",
        |ctx| {
            let path = ctx.settings_file("autoware-pid.toml");
            let params = AutowarePidParams::load(&path)?;
            let (accel, brake) = map_paths_for(ctx);
            for file in [&accel, &brake] {
                if !file.is_file() {
                    return Err(ControllerError::Other {
                        name: "autoware-pid".into(),
                        message: format!(
                            "no accel/brake map for vehicle `{}` ({} is missing): run `gradbed calibrate --vehicle {}` first",
                            ctx.vehicle_name,
                            file.display(),
                            ctx.vehicle_arg()
                        ),
                    });
                }
            }
            let map = Arc::new(AccelBrakeMap::load(&accel, &brake)?);
            Ok(PreparedController::new(vec![path, accel, brake], move |_model| {
                Box::new(AutowarePid::new(params.clone(), map.clone()))
            }))
        },
    );
}

impl Controller for AutowarePid {
    fn name(&self) -> &str {
        "autoware-pid"
    }

    fn reset(&mut self) {
        *self = Self::new(self.p.clone(), self.map.clone());
    }

    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }

    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        self.now_s += dt_s;
        let (v, a) = (m.speed_mps, m.accel_mps2);
        let delay = self.p.delay_compensation_time;
        let pitch_gain = self.gain(self.p.lpf_pitch_gain, dt_s);
        lowpass(&mut self.lpf_pitch, m.pitch_rad, pitch_gain);
        // Before the first plan: a plan at rest.
        let (plan, elapsed_s) = self.clock.tick(dt_s).unwrap_or((
            Plan {
                target_mps: 0.0,
                horizon_s: 1.0,
                issued_s: 0.0,
                reference_mps: 0.0,
            },
            0.0,
        ));
        let (pred_v, travel_m) = self.predict_after_delay(v, a);
        let target = if travel_m > MIN_DELAY_TRAVEL_M {
            point_at_distance(&plan, elapsed_s, travel_m)
        } else {
            (plan.profile_mps(elapsed_s), accel_at(&plan, elapsed_s))
        };
        let stop_dist = self.stop_distance(&plan, elapsed_s, v, dt_s);
        self.stop_dist_m = stop_dist;
        self.update_state(stop_dist, v, plan.profile_mps(elapsed_s), pred_v);

        let p = self.p.clone();
        let acc_cmd = match self.state {
            ControlState::Stopped => {
                self.prev_raw_acc = 0.0;
                p.stopped_acc
            }
            state => {
                let raw = match state {
                    ControlState::Emergency => rate_limit(
                        p.emergency_acc.clamp(p.min_acc, p.max_acc),
                        self.prev_raw_acc,
                        dt_s,
                        p.emergency_jerk.abs(),
                        -p.emergency_jerk.abs(),
                    ),
                    _ => {
                        let acc = if state == ControlState::Drive {
                            self.drive_acc(&plan, elapsed_s, v, target, dt_s)
                        } else {
                            self.smooth_stop
                                .calculate(&p, stop_dist, v, a, &self.vel_history, self.now_s)
                        };
                        rate_limit(
                            acc.clamp(p.min_acc, p.max_acc),
                            self.prev_raw_acc,
                            dt_s,
                            p.max_jerk,
                            p.min_jerk,
                        )
                    }
                };
                self.prev_raw_acc = raw;
                let acc_gain = self.gain(p.lpf_acc_error_gain, dt_s);
                let acc_error = lowpass(&mut self.lpf_acc_error, a - raw, acc_gain);
                let mut acc = raw - p.acc_feedback_gain * acc_error;
                if p.enable_slope_compensation {
                    let SlopeSource::RawPitch = p.slope_source;
                    self.slope_rad = self.lpf_pitch.clamp(p.min_pitch_rad, p.max_pitch_rad);
                    acc += AUTOWARE_GRAVITY_MPS2 * self.slope_rad.sin();
                }
                acc
            }
        };
        // The delay's history of raw commands: kept while in DRIVE.
        if self.state == ControlState::Drive {
            self.acc_history.push_back((self.now_s, self.prev_raw_acc));
            if self.acc_history.len() > 2 && self.now_s - self.acc_history[1].0 > delay {
                self.acc_history.pop_front();
            }
        } else {
            self.acc_history.clear();
        }
        let out = rate_limit(
            acc_cmd,
            self.prev_out_acc,
            dt_s,
            p.max_acc_cmd_diff,
            -p.max_acc_cmd_diff,
        );
        self.prev_out_acc = out;
        self.vel_history.push_back((self.now_s, v));
        while self.vel_history.front().is_some_and(|&(t, _)| self.now_s - t > delay) {
            self.vel_history.pop_front();
        }
        self.pedals(out, v)
    }

    fn signal_names(&self) -> Vec<String> {
        ["state", "acc_cmd_mps2", "slope_rad", "stop_dist_m"]
            .map(String::from)
            .to_vec()
    }

    fn signals(&self, out: &mut Vec<f64>) {
        out.extend([
            self.state.code(),
            self.prev_out_acc,
            self.slope_rad,
            self.stop_dist_m.clamp(-NO_STOP_SIGNAL_M, NO_STOP_SIGNAL_M),
        ]);
    }
}

#[cfg(test)]
mod tests;
