//! `autoware-pid`'s settings: the package's parameter file (`controllers/autoware-pid.toml`,
//! with upstream's names), read and checked.

use std::path::Path;

use serde::Deserialize;

use crate::config::{check, read_toml, Checker, ConfigError};

/// Where the slope compensation takes its angle from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlopeSource {
    /// The vehicle's pitch (gradbed: the estimator's, the AHRS pitch when the IMU has
    /// one, else its complementary filter), low-passed.
    RawPitch,
}

/// Autoware's parameters (`controllers/autoware-pid.toml`), with its names and units:
/// s, m, m/s, m/s^2, m/s^3, rad.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct AutowarePidParams {
    /// The cycle Autoware's per-cycle filter gains refer to, s (its node's `ctrl_period`).
    pub ctrl_period: f64,
    pub delay_compensation_time: f64,
    pub enable_smooth_stop: bool,
    pub enable_overshoot_emergency: bool,
    pub enable_slope_compensation: bool,
    pub enable_keep_stopped_until_steer_convergence: bool,
    pub drive_state_stop_dist: f64,
    pub drive_state_offset_stop_dist: f64,
    pub stopping_state_stop_dist: f64,
    pub stopped_state_entry_duration_time: f64,
    pub stopped_state_entry_vel: f64,
    pub emergency_state_overshoot_stop_dist: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub max_out: f64,
    pub min_out: f64,
    pub max_p_effort: f64,
    pub min_p_effort: f64,
    pub max_i_effort: f64,
    pub min_i_effort: f64,
    pub max_d_effort: f64,
    pub min_d_effort: f64,
    pub lpf_vel_error_gain: f64,
    pub enable_integration_at_low_speed: bool,
    pub current_vel_threshold_pid_integration: f64,
    pub time_threshold_before_pid_integration: f64,
    pub enable_brake_keeping_before_stop: bool,
    pub brake_keeping_acc: f64,
    pub smooth_stop_max_strong_acc: f64,
    pub smooth_stop_min_strong_acc: f64,
    pub smooth_stop_weak_acc: f64,
    pub smooth_stop_weak_stop_acc: f64,
    pub smooth_stop_strong_stop_acc: f64,
    pub smooth_stop_max_fast_vel: f64,
    pub smooth_stop_min_running_vel: f64,
    pub smooth_stop_min_running_acc: f64,
    pub smooth_stop_weak_stop_time: f64,
    pub smooth_stop_weak_stop_dist: f64,
    pub smooth_stop_strong_stop_dist: f64,
    pub stopped_vel: f64,
    pub stopped_acc: f64,
    pub emergency_vel: f64,
    pub emergency_acc: f64,
    pub emergency_jerk: f64,
    pub lpf_acc_error_gain: f64,
    pub acc_feedback_gain: f64,
    pub max_acc: f64,
    pub min_acc: f64,
    pub max_jerk: f64,
    pub min_jerk: f64,
    pub max_acc_cmd_diff: f64,
    pub lpf_pitch_gain: f64,
    pub slope_source: SlopeSource,
    pub max_pitch_rad: f64,
    pub min_pitch_rad: f64,
}

impl AutowarePidParams {
    /// Loads and checks a parameter file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p: Self = read_toml(path)?;
        let c = Checker::new(path);
        check!(c, range_open_low, p.ctrl_period, 0.0, 1.0, "s")?;
        check!(c, range, p.delay_compensation_time, 0.0, 2.0, "s")?;
        for (key, v) in [
            ("drive_state_stop_dist", p.drive_state_stop_dist),
            ("drive_state_offset_stop_dist", p.drive_state_offset_stop_dist),
            ("stopping_state_stop_dist", p.stopping_state_stop_dist),
            (
                "emergency_state_overshoot_stop_dist",
                p.emergency_state_overshoot_stop_dist,
            ),
        ] {
            c.range(key, v, 0.0, 100.0, "m")?;
        }
        check!(c, range, p.stopped_state_entry_duration_time, 0.0, 10.0, "s")?;
        check!(c, range_open_low, p.stopped_state_entry_vel, 0.0, 5.0, "m/s")?;
        check!(c, range, p.kp, 0.0, 100.0, "(m/s^2)/(m/s)")?;
        check!(
            c,
            range_open_low,
            p.ki,
            0.0,
            100.0,
            "1/s (the integral's limits divide by it)"
        )?;
        check!(c, range, p.kd, 0.0, 100.0, "s")?;
        for (lo_key, lo, hi_key, hi) in [
            ("min_out", p.min_out, "max_out", p.max_out),
            ("min_p_effort", p.min_p_effort, "max_p_effort", p.max_p_effort),
            ("min_i_effort", p.min_i_effort, "max_i_effort", p.max_i_effort),
            ("min_d_effort", p.min_d_effort, "max_d_effort", p.max_d_effort),
            ("min_acc", p.min_acc, "max_acc", p.max_acc),
            ("min_jerk", p.min_jerk, "max_jerk", p.max_jerk),
            ("min_pitch_rad", p.min_pitch_rad, "max_pitch_rad", p.max_pitch_rad),
        ] {
            c.range(lo_key, lo, -100.0, 0.0, "(at most 0)")?;
            c.range(hi_key, hi, 0.0, 100.0, "(at least 0)")?;
        }
        for (key, v) in [
            ("lpf_vel_error_gain", p.lpf_vel_error_gain),
            ("lpf_acc_error_gain", p.lpf_acc_error_gain),
            ("lpf_pitch_gain", p.lpf_pitch_gain),
        ] {
            c.range(key, v, 0.0, 0.9999, "(the previous value's weight per cycle)")?;
        }
        check!(c, range, p.current_vel_threshold_pid_integration, 0.0, 10.0, "m/s")?;
        check!(c, range, p.time_threshold_before_pid_integration, 0.0, 100.0, "s")?;
        check!(c, range, p.brake_keeping_acc, -10.0, 0.0, "m/s^2")?;
        check!(c, range, p.smooth_stop_min_strong_acc, -10.0, 0.0, "m/s^2")?;
        c.range(
            "smooth_stop_max_strong_acc",
            p.smooth_stop_max_strong_acc,
            p.smooth_stop_min_strong_acc,
            0.0,
            "m/s^2 (from smooth_stop_min_strong_acc to 0)",
        )?;
        for (key, v) in [
            ("smooth_stop_weak_acc", p.smooth_stop_weak_acc),
            ("smooth_stop_weak_stop_acc", p.smooth_stop_weak_stop_acc),
            ("smooth_stop_strong_stop_acc", p.smooth_stop_strong_stop_acc),
            ("stopped_acc", p.stopped_acc),
            ("emergency_acc", p.emergency_acc),
        ] {
            c.range(key, v, -20.0, 0.0, "m/s^2")?;
        }
        check!(c, range, p.smooth_stop_max_fast_vel, 0.0, 10.0, "m/s")?;
        check!(c, range, p.smooth_stop_min_running_vel, 0.0, 10.0, "m/s")?;
        check!(c, range, p.smooth_stop_min_running_acc, 0.0, 10.0, "m/s^2")?;
        check!(c, range, p.smooth_stop_weak_stop_time, 0.0, 10.0, "s")?;
        check!(c, range, p.smooth_stop_weak_stop_dist, -10.0, 0.0, "m")?;
        check!(c, range, p.smooth_stop_strong_stop_dist, -10.0, 0.0, "m")?;
        check!(c, range, p.stopped_vel, 0.0, 0.0, "m/s (gradbed's car does not creep)")?;
        check!(c, range, p.emergency_vel, 0.0, 0.0, "m/s")?;
        check!(c, range, p.emergency_jerk, -100.0, 100.0, "m/s^3")?;
        check!(c, range, p.acc_feedback_gain, 0.0, 10.0, "")?;
        check!(c, range_open_low, p.max_acc_cmd_diff, 0.0, 1000.0, "m/s^3")?;
        Ok(p)
    }
}
