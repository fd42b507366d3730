//! The PID baseline, in the force domain, and the PID with slope feedforward.
//!
//! `F = kp e + ki integral(e) - kd dU/dt (+ F_ff)`, with `e` the planner's reference
//! profile minus the measured speed; derivative on the measurement (no kick on a new
//! plan), low-passed; anti-windup by conditional integration and an integrator clamp
//! at the actuators' force range. The force goes through the same motor and brake-map
//! inversion as GA-SDC's, so the baselines differ from it only in the control law.
//!
//! `pid-ff` adds, as production stacks do (Autoware's pid_longitudinal_controller adds
//! a filtered `g sin(pitch)`; Apollo a slope offset), the feedforward
//! `F_ff = M g sin(theta_f) + mu_r M g cos(theta_f)` on a low-passed grade estimate.

pub mod tune;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::model::LongitudinalModel;
use super::{ControlOutput, Controller, ControllerError, ControllerRegistry, PreparedController};
use crate::config::{check, read_toml, Checker, ConfigError};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};

/// Below this speed (measured and targeted) the feedforward adds no rolling
/// resistance: at rest it is static and needs no force, m/s (GA-SDC's
/// `rest_speed_mps` plays the same part).
pub const FEEDFORWARD_REST_SPEED_MPS: f64 = 0.05;

/// PID gains and filters (`controllers/pid-<vehicle>.toml`, written by `gradbed tune`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PidParams {
    /// Proportional gain, N per m/s.
    pub kp_n_per_mps: f64,
    /// Integral gain, N per m.
    pub ki_n_per_m: f64,
    /// Derivative gain, N per m/s^2.
    pub kd_n_per_mps2: f64,
    /// Time constant of the derivative's low-pass, s.
    pub derivative_filter_s: f64,
    /// Time constant of the feedforward's grade low-pass (pid-ff), s.
    pub feedforward_filter_s: f64,
    /// |F| below this coasts, N.
    pub coast_band_n: f64,
}

impl PidParams {
    /// Loads and checks a gains file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p: Self = read_toml(path)?;
        p.check(&Checker::new(path))?;
        Ok(p)
    }

    /// Checks ranges.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, range, self.kp_n_per_mps, 0.0, 1e6, "N/(m/s)")?;
        check!(c, range, self.ki_n_per_m, 0.0, 1e6, "N/m")?;
        check!(c, range, self.kd_n_per_mps2, 0.0, 1e6, "N/(m/s^2)")?;
        check!(c, range_open_low, self.derivative_filter_s, 0.0, 10.0, "s")?;
        check!(c, range_open_low, self.feedforward_filter_s, 0.0, 10.0, "s")?;
        check!(c, range, self.coast_band_n, 0.0, 1000.0, "N")?;
        Ok(())
    }
}

/// The PID controller (with or without slope feedforward).
#[derive(Debug, Clone)]
pub struct Pid {
    params: PidParams,
    model: LongitudinalModel,
    feedforward: bool,
    clock: PlanClock,
    integral_m: f64,
    speed_filtered_mps: Option<f64>,
    speed_rate_mps2: f64,
    grade_filtered_rad: Option<f64>,
}

impl Pid {
    /// A PID; `feedforward` makes it `pid-ff`.
    pub fn new(params: PidParams, model: LongitudinalModel, feedforward: bool) -> Self {
        Self {
            params,
            model,
            feedforward,
            clock: PlanClock::default(),
            integral_m: 0.0,
            speed_filtered_mps: None,
            speed_rate_mps2: 0.0,
            grade_filtered_rad: None,
        }
    }
}

fn low_pass(prev: Option<f64>, x: f64, tau_s: f64, dt_s: f64) -> f64 {
    match prev {
        None => x,
        Some(p) => p + dt_s / (tau_s + dt_s) * (x - p),
    }
}

/// The PID gains file of a vehicle, `controllers/pid-<vehicle>.toml` under `data_dir`.
pub fn gains_path(data_dir: &Path, vehicle_name: &str) -> PathBuf {
    data_dir.join("controllers").join(gains_file_name(vehicle_name))
}

/// The PID gains file's name for a vehicle, `pid-<vehicle>.toml` (in `controllers/`, or
/// beside a vehicle file given by path).
pub fn gains_file_name(vehicle_name: &str) -> String {
    format!("pid-{vehicle_name}.toml")
}

/// Registers `pid` and `pid-ff`, with the gains tuned for the vehicle
/// ([`gains_path`]).
pub fn register(registry: &mut ControllerRegistry) {
    for (name, description, feedforward) in [
        ("pid", "the flat-tuned PID baseline", false),
        ("pid-ff", "the same PID with slope feedforward", true),
    ] {
        registry.register(name, description, move |ctx| {
            let path = ctx.vehicle_settings_file(&gains_file_name(ctx.vehicle_name));
            if !path.is_file() {
                return Err(ControllerError::Other {
                    name: name.to_owned(),
                    message: format!(
                        "no PID gains for vehicle `{}` (no {}): run `gradbed tune --vehicle {}` first",
                        ctx.vehicle_name,
                        match ctx.config {
                            Some(_) => path.display().to_string(),
                            None => ctx.looked_for(&gains_file_name(ctx.vehicle_name)),
                        },
                        ctx.vehicle_arg()
                    ),
                });
            }
            let params = PidParams::load(&path)?;
            Ok(PreparedController::new(vec![path], move |model| {
                Box::new(Pid::new(params.clone(), model, feedforward))
            }))
        });
    }
}

impl Controller for Pid {
    fn name(&self) -> &'static str {
        if self.feedforward {
            "pid-ff"
        } else {
            "pid"
        }
    }

    fn reset(&mut self) {
        *self = Self::new(self.params.clone(), self.model.clone(), self.feedforward);
    }

    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }

    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let Some((plan, elapsed_s)) = self.clock.tick(dt_s) else {
            return ControlOutput::coast();
        };
        // The setpoint is the planner's profile now, not the plan's end target.
        let target = plan.profile_mps(elapsed_s);
        let p = &self.params;
        let u = m.speed_mps;
        let error = target - u;
        let filtered = low_pass(self.speed_filtered_mps, u, p.derivative_filter_s, dt_s);
        if let Some(prev) = self.speed_filtered_mps {
            self.speed_rate_mps2 = (filtered - prev) / dt_s;
        }
        self.speed_filtered_mps = Some(filtered);
        let feedforward = if self.feedforward {
            let grade = low_pass(self.grade_filtered_rad, m.grade_rad, p.feedforward_filter_s, dt_s);
            self.grade_filtered_rad = Some(grade);
            let rolling = if u.abs() > FEEDFORWARD_REST_SPEED_MPS || target > FEEDFORWARD_REST_SPEED_MPS {
                self.model.rolling_force_n(grade)
            } else {
                0.0
            };
            self.model.grade_force_n(grade) + rolling
        } else {
            0.0
        };
        let f_max = self.model.max_drive_force_n(u);
        let f_min = -self.model.max_brake_force_n(u);
        let unsaturated = p.kp_n_per_mps * error + p.ki_n_per_m * self.integral_m
            - p.kd_n_per_mps2 * self.speed_rate_mps2
            + feedforward;
        // Conditional integration: no integrating further into a saturated actuator.
        let pushing_up = unsaturated >= f_max && error > 0.0;
        let pushing_down = unsaturated <= f_min && error < 0.0;
        if !(pushing_up || pushing_down) {
            self.integral_m += error * dt_s;
        }
        if p.ki_n_per_m > 0.0 {
            self.integral_m = self.integral_m.clamp(f_min / p.ki_n_per_m, f_max / p.ki_n_per_m);
        }
        let force = (p.kp_n_per_mps * error + p.ki_n_per_m * self.integral_m - p.kd_n_per_mps2 * self.speed_rate_mps2
            + feedforward)
            .clamp(f_min, f_max);
        self.model.output_for_force(force, u, p.coast_band_n)
    }
}
