//! Small types every layer shares: wheel ids, the pedal command, the actuator mode, the
//! trace period, the every-n-th-step countdown, a name made safe for a file name. A leaf module: it imports nothing from the rest of the crate, so any
//! module may use it without forming a cycle.

use serde::de::{self, Deserializer};
use serde::{Deserialize, Serialize};

/// `name` as a piece of a file name: characters other than ASCII letters, digits, `-`,
/// `_` and `.` become `_` (an `exec:` controller's name holds spaces and slashes).
pub fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Trace sampling period, s (one row per 10 ms).
pub const TRACE_PERIOD_S: f64 = 0.01;

/// Wheel positions, in the order used everywhere: front-left, front-right, rear-left,
/// rear-right.
pub const WHEEL_NAMES: [&str; 4] = ["fl", "fr", "rl", "rr"];

/// One of the four wheels; its index is its place in [`WHEEL_NAMES`] order.
///
/// Written and read as its name (`fl`, `fr`, `rl`, `rr`); reading any other name fails
/// with `invalid value: string "x", expected one of fl, fr, rl, rr`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WheelId {
    /// Front left.
    Fl,
    /// Front right.
    Fr,
    /// Rear left.
    Rl,
    /// Rear right.
    Rr,
}

impl WheelId {
    /// Every wheel, in index order.
    pub const ALL: [WheelId; 4] = [WheelId::Fl, WheelId::Fr, WheelId::Rl, WheelId::Rr];

    /// Index in `fl, fr, rl, rr` order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// `fl`, `fr`, `rl` or `rr`.
    pub fn name(self) -> &'static str {
        WHEEL_NAMES[self.index()]
    }
}

impl<'de> Deserialize<'de> for WheelId {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        WheelId::ALL.into_iter().find(|w| w.name() == name).ok_or_else(|| {
            let expected = format!("one of {}", WHEEL_NAMES.join(", "));
            de::Error::invalid_value(de::Unexpected::Str(&name), &expected.as_str())
        })
    }
}

/// What the driver (open loop or a controller) asks of the two pedal actuators and the
/// steering actuator.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PedalCommand {
    /// Accelerator pedal command, fraction of travel in [0, 1].
    pub pedal: f64,
    /// Brake pedal command, fraction of travel in [0, 1].
    pub brake: f64,
    /// Steering command: the bicycle model's road-wheel angle, positive left, rad
    /// (0: straight ahead; the steering actuator clamps it to its lock).
    pub steer_rad: f64,
}

impl PedalCommand {
    /// Pedal and brake, steering straight ahead.
    pub const fn pedals(pedal: f64, brake: f64) -> Self {
        Self {
            pedal,
            brake,
            steer_rad: 0.0,
        }
    }
}

/// Which actuator a command uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Accelerator pedal, no brake.
    Drive,
    /// Brake pedal, no accelerator.
    Brake,
    /// Neither.
    #[default]
    Coast,
}

impl Mode {
    /// `drive`, `brake` or `coast`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Drive => "drive",
            Self::Brake => "brake",
            Self::Coast => "coast",
        }
    }

    /// The trace's numeric code: 1 drive, -1 brake, 0 coast.
    pub fn code(self) -> f64 {
        match self {
            Self::Drive => 1.0,
            Self::Brake => -1.0,
            Self::Coast => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The countdown ticks exactly where the step number is a multiple of its period.
    #[test]
    fn every_nth_step_ticks_at_the_multiples() {
        for n in 1..8 {
            let mut every = EveryNthStep::new(n);
            for k in 1..200_u64 {
                assert_eq!(every.tick(), k % n == 0, "n {n} k {k}");
            }
        }
    }

    #[test]
    fn wheel_ids_follow_the_names() {
        for (i, w) in WheelId::ALL.into_iter().enumerate() {
            assert_eq!(w.index(), i);
            assert_eq!(w.name(), WHEEL_NAMES[i]);
            let json = serde_json::to_string(&w).unwrap();
            assert_eq!(json, format!("\"{}\"", WHEEL_NAMES[i]));
            assert_eq!(serde_json::from_str::<WheelId>(&json).unwrap(), w);
        }
        let err = serde_json::from_str::<WheelId>("\"front-left\"")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(r#"invalid value: string "front-left", expected one of fl, fr, rl, rr"#),
            "{err}"
        );
    }
}

/// Every `n`-th of a run of steps, counted down: [`EveryNthStep::tick`] at steps 1, 2,
/// 3, ... is true at steps n, 2n, 3n, ..., as `k % n == 0` is, without a division a
/// step (a 64-bit division costs tens of cycles, a fair share of a physics step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EveryNthStep {
    every: u64,
    left: u64,
}

impl EveryNthStep {
    /// Every `every` steps (at least 1: 0 is taken as 1).
    pub fn new(every: u64) -> Self {
        let every = every.max(1);
        Self { every, left: every }
    }

    /// The period, steps.
    pub fn every(&self) -> u64 {
        self.every
    }

    /// Counts one step; true when it is a multiple of the period.
    #[inline]
    pub fn tick(&mut self) -> bool {
        self.left -= 1;
        if self.left == 0 {
            self.left = self.every;
            true
        } else {
            false
        }
    }
}
