//! Autoware's smooth stop (`smooth_stop.cpp`): the braking while the car closes the
//! last half metre to its stop point. A strong deceleration set once, at the start, to
//! stop in the predicted distance; a weak one once the car is about to stop (its
//! speed's trend, fitted over the last delay's samples, says it stops within
//! `weak_stop_time` plus the delay); a hard hold once it stands, or when it is past
//! the stop point.

use std::collections::VecDeque;

use super::AutowarePidParams;

/// The smooth stop's state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SmoothStop {
    strong_acc_mps2: f64,
    weak_acc_time_s: f64,
}

/// How long the weak deceleration is held once the car stands (Autoware's constant), s.
const WEAK_HOLD_AFTER_STOP_S: f64 = 0.5;

impl SmoothStop {
    /// Starts a stop at `now_s`: the car will be at `pred_vel_mps`, `pred_stop_dist_m`
    /// before its stop point, after the delay.
    pub fn init(&mut self, p: &AutowarePidParams, pred_vel_mps: f64, pred_stop_dist_m: f64, now_s: f64) {
        self.weak_acc_time_s = now_s;
        self.strong_acc_mps2 = if pred_stop_dist_m < f64::EPSILON {
            p.smooth_stop_min_strong_acc
        } else {
            (-pred_vel_mps * pred_vel_mps / (2.0 * pred_stop_dist_m))
                .clamp(p.smooth_stop_min_strong_acc, p.smooth_stop_max_strong_acc)
        };
    }

    /// The strong deceleration this stop chose, m/s^2.
    pub fn strong_acc_mps2(&self) -> f64 {
        self.strong_acc_mps2
    }

    /// When the speed's least-squares line over `history` (time s, speed m/s) reaches
    /// zero, s from `now_s`; `None` if it never does ahead.
    pub fn time_to_stop_s(history: &VecDeque<(f64, f64)>, now_s: f64) -> Option<f64> {
        let n = history.len() as f64;
        if history.is_empty() {
            return None;
        }
        let (mut st, mut sv, mut stt, mut stv) = (0.0, 0.0, 0.0, 0.0);
        for &(t, v) in history {
            let t = t - now_s;
            st += t;
            sv += v;
            stt += t * t;
            stv += t * v;
        }
        let denominator = n * stt - st * st;
        if denominator.abs() < f64::EPSILON {
            return None;
        }
        let slope = (n * stv - st * sv) / denominator;
        if slope.abs() < f64::EPSILON {
            return None;
        }
        let intercept = (sv - slope * st) / n;
        let t_stop = -intercept / slope;
        (t_stop > 0.0).then_some(t_stop)
    }

    /// The deceleration now, m/s^2.
    pub fn calculate(
        &mut self,
        p: &AutowarePidParams,
        stop_dist_m: f64,
        speed_mps: f64,
        accel_mps2: f64,
        history: &VecDeque<(f64, f64)>,
        now_s: f64,
    ) -> f64 {
        if stop_dist_m < p.smooth_stop_strong_stop_dist {
            return p.smooth_stop_strong_stop_acc;
        }
        if stop_dist_m < p.smooth_stop_weak_stop_dist {
            return p.smooth_stop_weak_stop_acc;
        }
        let running =
            speed_mps.abs() > p.smooth_stop_min_running_vel || accel_mps2.abs() > p.smooth_stop_min_running_acc;
        if running {
            let t_stop = Self::time_to_stop_s(history, now_s);
            let strong = match t_stop {
                Some(t) => t > p.smooth_stop_weak_stop_time + p.delay_compensation_time,
                None => speed_mps.abs() > p.smooth_stop_max_fast_vel,
            };
            if strong {
                return self.strong_acc_mps2;
            }
            self.weak_acc_time_s = now_s;
            return p.smooth_stop_weak_acc;
        }
        if now_s - self.weak_acc_time_s < WEAK_HOLD_AFTER_STOP_S {
            p.smooth_stop_weak_acc
        } else {
            p.smooth_stop_strong_stop_acc
        }
    }
}
