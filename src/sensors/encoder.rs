//! Quadrature wheel encoders (HEDS-5645 class): integer counts from the true wheel
//! angle, x4 decoding, speed from count differences over the sampling period.
//!
//! The HEDS-5600 family is sold with codewheels from 96 to 1024 counts per revolution
//! (CPR); x4 decoding of the A/B channels gives 4 x CPR edges per turn, so one count
//! is exactly `2 pi / (4 CPR)` rad and the speed resolution over a period T is
//! `2 pi / (4 CPR T)` rad/s: at 500 CPR and 100 Hz, 0.314 rad/s (8.5 cm/s at the rim).

use serde::Deserialize;

use super::noise::{stream, Noise};
use crate::config::{check, key, Checker, ConfigError};
use crate::types::WheelId;

/// Encoder parameters (`[sensors.encoders]` in the vehicle file).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderParams {
    /// Codewheel counts per revolution (before x4 decoding).
    pub counts_per_rev: u32,
    /// Sampling rate of the count, Hz.
    pub rate_hz: f64,
    /// Optional faults.
    pub faults: Vec<EncoderFault>,
}

impl Default for EncoderParams {
    fn default() -> Self {
        Self {
            counts_per_rev: 500,
            rate_hz: 100.0,
            faults: Vec::new(),
        }
    }
}

/// A fault of one wheel's encoder.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum EncoderFault {
    /// Each edge is lost with this probability (a dirty codewheel, EMI).
    MissedCounts {
        /// The wheel (`fl`, `fr`, `rl` or `rr` in the file).
        wheel: WheelId,
        /// Probability that an edge is not counted, in [0, 1].
        probability: f64,
    },
    /// The count freezes from `after_s` on (a dead sensor or cut cable).
    Dead {
        /// The wheel (`fl`, `fr`, `rl` or `rr` in the file).
        wheel: WheelId,
        /// Sim time the encoder dies, s.
        after_s: f64,
    },
}

impl EncoderParams {
    /// Checks ranges (the faults' wheels are checked as the file is read).
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, int_range, "sensors.encoders.", self.counts_per_rev, 1, 100_000)?;
        check!(
            c,
            range_open_low,
            "sensors.encoders.",
            self.rate_hz,
            0.0,
            10_000.0,
            "Hz"
        )?;
        let faults = key!("sensors.encoders.", self.faults);
        for (i, fault) in self.faults.iter().enumerate() {
            match *fault {
                EncoderFault::MissedCounts { probability, .. } => {
                    check!(c, range, format!("{faults}[{i}]."), probability, 0.0, 1.0, "")?;
                }
                EncoderFault::Dead { after_s, .. } => {
                    check!(c, range, format!("{faults}[{i}]."), after_s, 0.0, 1e6, "s")?;
                }
            }
        }
        Ok(())
    }

    /// Angle of one decoded count, rad.
    pub fn count_angle_rad(&self) -> f64 {
        std::f64::consts::TAU / (4.0 * f64::from(self.counts_per_rev))
    }
}

/// One encoder sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EncoderSample {
    /// Sample time, s.
    pub t_s: f64,
    /// Accumulated decoded counts per wheel.
    pub counts: [i64; 4],
    /// Wheel speed from the count difference over the last period, rad/s.
    pub omega_radps: [f64; 4],
}

/// The four encoders' state.
#[derive(Debug, Clone)]
pub struct Encoders {
    count_angle_rad: f64,
    period_s: f64,
    /// Edge index of the true angle at the last sample, per wheel.
    last_true_edges: [i64; 4],
    counts: [i64; 4],
    missed_probability: [f64; 4],
    dead_after_s: [f64; 4],
    noise: [Noise; 4],
}

impl Encoders {
    /// Encoders whose zero is the wheels' initial angles; faults scaled by `scale`
    /// (0: ideal, only quantization remains).
    pub fn new(params: &EncoderParams, scale: f64, seed: u64, initial_angles_rad: [f64; 4]) -> Self {
        let count_angle_rad = params.count_angle_rad();
        let mut missed_probability = [0.0; 4];
        let mut dead_after_s = [f64::INFINITY; 4];
        if scale > 0.0 {
            for fault in &params.faults {
                match fault {
                    EncoderFault::MissedCounts { wheel, probability } => {
                        missed_probability[wheel.index()] = (probability * scale).min(1.0)
                    }
                    EncoderFault::Dead { wheel, after_s } => dead_after_s[wheel.index()] = *after_s,
                }
            }
        }
        Self {
            count_angle_rad,
            period_s: 1.0 / params.rate_hz,
            last_true_edges: initial_angles_rad.map(|a| (a / count_angle_rad).floor() as i64),
            counts: [0; 4],
            missed_probability,
            dead_after_s,
            noise: std::array::from_fn(|i| Noise::new(seed, stream::ENCODER + i as u64)),
        }
    }

    /// Sampling period, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Counts the edges since the last sample from the true wheel angles.
    pub fn sample(&mut self, t_s: f64, wheel_angles_rad: [f64; 4]) -> EncoderSample {
        let mut omega_radps = [0.0; 4];
        for i in 0..4 {
            let edges = (wheel_angles_rad[i] / self.count_angle_rad).floor() as i64;
            let mut delta = edges - self.last_true_edges[i];
            self.last_true_edges[i] = edges;
            if t_s >= self.dead_after_s[i] {
                delta = 0;
            } else if self.missed_probability[i] > 0.0 {
                let lost = (0..delta.unsigned_abs())
                    .filter(|_| self.noise[i].uniform() < self.missed_probability[i])
                    .count();
                delta -= delta.signum() * lost as i64;
            }
            self.counts[i] += delta;
            omega_radps[i] = delta as f64 * self.count_angle_rad / self.period_s;
        }
        EncoderSample {
            t_s,
            counts: self.counts,
            omega_radps,
        }
    }
}
