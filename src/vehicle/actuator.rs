//! Actuators: a dead time, then a first-order lag with a rate limit, between command
//! and position. The pedals move over [0, 1] of their travel; the steering actuator
//! ([`crate::vehicle::steering`]) uses the same dynamics over its own range, in rad.

use std::collections::VecDeque;

use serde::Deserialize;

use crate::config::{check, Checker, ConfigError};

/// A pedal actuator's dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorParams {
    /// First-order lag time constant, s (0: no lag).
    pub time_constant_s: f64,
    /// Largest rate of pedal travel, fraction of full travel per second.
    pub rate_limit_per_s: f64,
    /// Pure transport delay before the lag (bus latency, valve dead time), s. Default 0.
    #[serde(default)]
    pub dead_time_s: f64,
}

/// Longest actuator dead time a vehicle file may give, s.
pub const MAX_DEAD_TIME_S: f64 = 1.0;

impl ActuatorParams {
    /// Checks ranges; `key` is the table, e.g. `actuators.pedal`.
    pub fn check(&self, c: &Checker, key: &str) -> Result<(), ConfigError> {
        check!(c, range, format!("{key}."), self.time_constant_s, 0.0, 5.0, "s")?;
        check!(
            c,
            range_open_low,
            format!("{key}."),
            self.rate_limit_per_s,
            0.0,
            1000.0,
            "1/s"
        )?;
        check!(c, range, format!("{key}."), self.dead_time_s, 0.0, MAX_DEAD_TIME_S, "s")?;
        Ok(())
    }
}

/// A pedal actuator: its position, fraction of travel in [0, 1], and the commands still
/// in its dead time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Actuator {
    /// Current position.
    pub position: f64,
    dead_time: DeadTime,
    lag: LagFactor,
}

/// The first-order lag's step factor `1 - exp(-dt / tau)` for the last `(dt, tau)` it
/// was asked for: the same inputs give the same bits, so a run at a fixed step takes one
/// `exp_m1` in all instead of one a step. A cache, not state: it never makes two
/// actuators unequal.
#[derive(Debug, Clone, Copy, Default)]
struct LagFactor {
    /// `(dt_s, time_constant_s, factor)`; `None` before the first step.
    last: Option<(f64, f64, f64)>,
}

impl LagFactor {
    fn get(&mut self, dt_s: f64, time_constant_s: f64) -> f64 {
        match self.last {
            Some((dt, tau, factor)) if dt == dt_s && tau == time_constant_s => factor,
            _ => {
                let factor = -(-dt_s / time_constant_s).exp_m1();
                self.last = Some((dt_s, time_constant_s, factor));
                factor
            }
        }
    }
}

impl PartialEq for LagFactor {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Actuator {
    /// A released pedal whose commands take `p.dead_time_s` (whole steps of `dt_s`) to
    /// arrive.
    pub fn new(p: &ActuatorParams, dt_s: f64) -> Self {
        Self {
            position: 0.0,
            dead_time: DeadTime::new(p.dead_time_s, dt_s),
            lag: LagFactor::default(),
        }
    }

    /// Takes this step's `command` and moves toward the one its dead time delivers
    /// (clamped to [0, 1]) over `dt_s`: the exact first-order response, then limited to
    /// the rate limit.
    pub fn advance(&mut self, p: &ActuatorParams, command: f64, dt_s: f64) {
        self.advance_within(p.time_constant_s, p.rate_limit_per_s, command, (0.0, 1.0), dt_s);
    }

    /// [`Actuator::advance`] over the range `(lo, hi)` (the command and the position
    /// clamped to it) with lag `time_constant_s` (0: none) and a rate limit in the
    /// position's units per second.
    pub fn advance_within(
        &mut self,
        time_constant_s: f64,
        rate_limit_per_s: f64,
        command: f64,
        (lo, hi): (f64, f64),
        dt_s: f64,
    ) {
        let command = self.dead_time.push(command).clamp(lo, hi);
        let step = if time_constant_s > 0.0 {
            (command - self.position) * self.lag.get(dt_s, time_constant_s)
        } else {
            command - self.position
        };
        let max_step = rate_limit_per_s * dt_s;
        self.position = (self.position + step.clamp(-max_step, max_step)).clamp(lo, hi);
    }

    /// An actuator at rest at 0 whose commands take `dead_time_s` (whole steps of
    /// `dt_s`) to arrive.
    pub fn with_dead_time(dead_time_s: f64, dt_s: f64) -> Self {
        Self {
            position: 0.0,
            dead_time: DeadTime::new(dead_time_s, dt_s),
            lag: LagFactor::default(),
        }
    }
}

/// A pure delay of a whole number of physics steps: a command given at step n comes out
/// at step n + `steps`. Before that it puts out the initial command (pedal released).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DeadTime {
    line: VecDeque<f64>,
}

impl DeadTime {
    /// A delay of `dead_time_s` rounded to whole steps of `dt_s`, holding 0 at first.
    pub fn new(dead_time_s: f64, dt_s: f64) -> Self {
        let steps = (dead_time_s / dt_s).round() as usize;
        Self {
            line: std::iter::repeat_n(0.0, steps).collect(),
        }
    }

    /// Takes this step's command and returns the one from `steps` steps ago.
    pub fn push(&mut self, command: f64) -> f64 {
        if self.line.is_empty() {
            return command;
        }
        self.line.push_back(command);
        self.line.pop_front().unwrap_or(command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without a rate limit in play, the pedal follows 1 - exp(-t / tau).
    #[test]
    fn follows_first_order_response() {
        let p = ActuatorParams {
            time_constant_s: 0.1,
            rate_limit_per_s: 1e3,
            dead_time_s: 0.0,
        };
        let mut a = Actuator::default();
        for _ in 0..100 {
            a.advance(&p, 1.0, 1e-3);
        }
        assert!((a.position - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
    }

    /// The lag's step factor is taken anew when the step or the time constant changes:
    /// an actuator stepped at 1 ms, then at 2 ms, then with another lag, moves exactly
    /// as the first-order response `(c - x) (1 - exp(-dt / tau))` says at each step.
    #[test]
    fn the_lag_factor_follows_the_step_and_the_time_constant() {
        let mut a = Actuator::default();
        let mut x = 0.0_f64;
        for (dt, tau) in [
            (1e-3, 0.1),
            (1e-3, 0.1),
            (2e-3, 0.1),
            (2e-3, 0.1),
            (2e-3, 0.05),
            (1e-3, 0.1),
        ] {
            a.advance_within(tau, 1e3, 1.0, (0.0, 1.0), dt);
            x += (1.0 - x) * -(-dt / tau).exp_m1();
            assert_eq!(a.position.to_bits(), x.to_bits(), "dt {dt} tau {tau}");
        }
    }

    #[test]
    fn rate_limit_bounds_travel() {
        let p = ActuatorParams {
            time_constant_s: 0.0,
            rate_limit_per_s: 2.0,
            dead_time_s: 0.0,
        };
        let mut a = Actuator::default();
        a.advance(&p, 1.0, 0.1);
        assert!((a.position - 0.2).abs() < 1e-12);
    }

    /// A dead time of 0.0125 s at 1 ms steps delays a command by 13 steps (rounded), exactly.
    #[test]
    fn dead_time_delays_by_whole_steps() {
        let mut d = DeadTime::new(0.0125, 1e-3);
        let out: Vec<f64> = (0..20).map(|k| d.push(k as f64 + 1.0)).collect();
        assert!(out[..13].iter().all(|&v| v == 0.0));
        assert_eq!(out[13], 1.0);
        assert_eq!(out[19], 7.0);
        let mut none = DeadTime::new(0.0, 1e-3);
        assert_eq!(none.push(0.7), 0.7);
    }
}
