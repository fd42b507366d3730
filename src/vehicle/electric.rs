//! Regenerative braking and the traction battery.
//!
//! **Brake blending** (`[regen]`): a brake command asks for the wheel brake torque the
//! brake map gives at that pedal; the car decides the split, as production EVs do. The
//! motor takes as much as it can (its generating envelope, the battery's charge limit,
//! faded out below `fade_start_mps` to nothing at `cut_off_mps`); the friction brakes
//! take the rest, every wheel's share scaled alike. The total, and so the car's
//! deceleration for a pedal, is the map's: the controllers' force-to-pedal model holds
//! with or without regen.
//!
//! **Battery** (`[battery]`): open-circuit voltage over state of charge, one internal
//! resistance, current limits, state of charge by coulomb counting; between it and the
//! motor shaft, constant motor and inverter efficiencies and an auxiliary load.

use serde::Deserialize;

use crate::config::{check, key, Checker, ConfigError};

/// Regenerative braking: the motor's generating limits and the fade at low speed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegenParams {
    /// The largest generating torque at the motor shaft, N m (positive).
    pub max_torque_nm: f64,
    /// The largest generating power at the motor shaft, W (positive).
    pub max_power_w: f64,
    /// Below this wheel speed regen fades linearly..., m/s.
    pub fade_start_mps: f64,
    /// ... to nothing at this one (friction alone below it), m/s.
    pub cut_off_mps: f64,
}

impl RegenParams {
    /// Checks ranges.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, range, "regen.", self.max_torque_nm, 0.0, 5000.0, "N m")?;
        check!(c, range, "regen.", self.max_power_w, 0.0, 1e6, "W")?;
        check!(c, range, "regen.", self.cut_off_mps, 0.0, 20.0, "m/s")?;
        if !(self.fade_start_mps > self.cut_off_mps && self.fade_start_mps <= 40.0) {
            return Err(c.error(
                key!("regen.", self.fade_start_mps),
                self.fade_start_mps,
                format!("must be in ({}, 40] m/s: above regen.cut_off_mps", self.cut_off_mps),
            ));
        }
        Ok(())
    }

    /// The largest generating torque at the shaft (positive), N m, at shaft speed
    /// `omega_radps` and wheel speed `wheel_speed_mps`: the torque and power envelope
    /// times the low-speed fade; nothing while the shaft turns backwards.
    pub fn limit_nm(&self, omega_radps: f64, wheel_speed_mps: f64) -> f64 {
        if omega_radps <= 0.0 {
            return 0.0;
        }
        let fade = ((wheel_speed_mps - self.cut_off_mps) / (self.fade_start_mps - self.cut_off_mps)).clamp(0.0, 1.0);
        self.max_torque_nm.min(self.max_power_w / omega_radps) * fade
    }
}

/// The largest minimum state of charge a battery may have, fraction.
pub const MAX_MIN_SOC: f64 = 0.5;

/// The traction battery and the electric drive between it and the motor shaft.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryParams {
    /// Charge capacity, A h.
    pub capacity_ah: f64,
    /// State of charge at the start of a run, fraction.
    pub initial_soc: f64,
    /// State of charge at which the battery is empty, fraction: below it nothing more
    /// is discharged (default 0: the whole voltage table; a pack's management system
    /// usually keeps a reserve of a few per cent).
    #[serde(default)]
    pub min_soc: f64,
    /// The open-circuit voltage table's states of charge, fractions, strictly
    /// increasing from 0 to 1.
    pub ocv_soc: Vec<f64>,
    /// Open-circuit voltage at each `ocv_soc`, V (non-decreasing).
    pub ocv_v: Vec<f64>,
    /// Internal resistance, ohm.
    pub internal_resistance_ohm: f64,
    /// Largest discharge current, A.
    pub max_discharge_current_a: f64,
    /// Largest charge current, A.
    pub max_charge_current_a: f64,
    /// Motor efficiency, shaft <-> AC, both ways.
    pub motor_efficiency: f64,
    /// Inverter efficiency, AC <-> DC, both ways.
    pub inverter_efficiency: f64,
    /// Auxiliary load on the battery (lights, controls, climate), W.
    #[serde(default)]
    pub auxiliary_power_w: f64,
}

impl BatteryParams {
    /// Checks ranges and the voltage table.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, range_open_low, "battery.", self.capacity_ah, 0.0, 10_000.0, "A h")?;
        check!(c, range, "battery.", self.initial_soc, 0.0, 1.0, "")?;
        check!(c, range, "battery.", self.min_soc, 0.0, MAX_MIN_SOC, "")?;
        if self.initial_soc <= self.min_soc {
            return Err(c.error(
                key!("battery.", self.initial_soc),
                self.initial_soc,
                format!(
                    "must be above battery.min_soc ({}): the battery would be empty at the start",
                    self.min_soc
                ),
            ));
        }
        check!(c, range, "battery.", self.internal_resistance_ohm, 0.0, 10.0, "ohm")?;
        check!(
            c,
            range_open_low,
            "battery.",
            self.max_discharge_current_a,
            0.0,
            10_000.0,
            "A"
        )?;
        check!(c, range, "battery.", self.max_charge_current_a, 0.0, 10_000.0, "A")?;
        check!(c, range_open_low, "battery.", self.motor_efficiency, 0.0, 1.0, "")?;
        check!(c, range_open_low, "battery.", self.inverter_efficiency, 0.0, 1.0, "")?;
        check!(c, range, "battery.", self.auxiliary_power_w, 0.0, 50_000.0, "W")?;
        check!(c, strictly_increasing, "battery.", &self.ocv_soc, 2)?;
        let n = self.ocv_soc.len();
        if self.ocv_soc[0] != 0.0 || self.ocv_soc[n - 1] != 1.0 {
            return Err(c.error(
                key!("battery.", self.ocv_soc),
                format!("{:?}", self.ocv_soc),
                "must start at 0 and end at 1",
            ));
        }
        if self.ocv_v.len() != n {
            return Err(c.error(
                key!("battery.", self.ocv_v),
                format!("{} values", self.ocv_v.len()),
                format!("must have one value per battery.ocv_soc entry ({n})"),
            ));
        }
        check!(c, all_in_range, "battery.", &self.ocv_v, 1.0, 2000.0, "V")?;
        if let Some(j) = self.ocv_v.windows(2).position(|w| w[1] < w[0]) {
            return Err(c.error(
                &format!("{}[{}]", key!("battery.", self.ocv_v), j + 1),
                self.ocv_v[j + 1],
                "must not be below the value before it: the voltage rises with charge",
            ));
        }
        Ok(())
    }

    /// Drive efficiency between the battery terminals and the shaft, both ways.
    pub fn drive_efficiency(&self) -> f64 {
        self.motor_efficiency * self.inverter_efficiency
    }

    /// Open-circuit voltage at `soc` (linear in the table, clamped at its ends), V.
    pub fn ocv_v(&self, soc: f64) -> f64 {
        let (s, v) = (&self.ocv_soc, &self.ocv_v);
        let soc = soc.clamp(0.0, 1.0);
        let i = s.partition_point(|&x| x <= soc).clamp(1, s.len() - 1) - 1;
        v[i] + (v[i + 1] - v[i]) * (soc - s[i]) / (s[i + 1] - s[i])
    }

    /// The terminal power range at `soc`, W: (most charge, negative; most discharge),
    /// from the current limits, `P = V_oc I - R I^2` (no charge when full, no discharge
    /// when empty: at or below [`Self::min_soc`]).
    pub fn terminal_power_range_w(&self, soc: f64) -> (f64, f64) {
        let (v, r) = (self.ocv_v(soc), self.internal_resistance_ohm);
        // Discharge power peaks at I = V / 2R: past it more current gives less power.
        let i_dis = self
            .max_discharge_current_a
            .min(if r > 0.0 { v / (2.0 * r) } else { f64::INFINITY });
        let i_chg = self.max_charge_current_a;
        let discharge = if soc > self.min_soc {
            v * i_dis - r * i_dis * i_dis
        } else {
            0.0
        };
        let charge = if soc < 1.0 {
            -(v * i_chg + r * i_chg * i_chg)
        } else {
            0.0
        };
        (charge, discharge)
    }

    /// The current (A, positive discharging) that delivers terminal power `power_w` at
    /// `soc`: the root of `R I^2 - V_oc I + P = 0` nearer zero (`power_w` within
    /// [`Self::terminal_power_range_w`]).
    pub fn current_a(&self, soc: f64, power_w: f64) -> f64 {
        let (v, r) = (self.ocv_v(soc), self.internal_resistance_ohm);
        if r <= 0.0 {
            return power_w / v;
        }
        let disc = (v * v - 4.0 * r * power_w).max(0.0);
        (v - disc.sqrt()) / (2.0 * r)
    }
}

/// The battery's state over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryState {
    /// State of charge, fraction.
    pub soc: f64,
    /// Terminal current, A (positive discharging).
    pub current_a: f64,
    /// Terminal voltage, V.
    pub voltage_v: f64,
}

impl BatteryState {
    /// At the start of a run.
    pub fn new(p: &BatteryParams) -> Self {
        Self {
            soc: p.initial_soc,
            current_a: 0.0,
            voltage_v: p.ocv_v(p.initial_soc),
        }
    }

    /// Draws terminal power `power_w` (negative: charging) for `dt_s`: the current, the
    /// terminal voltage, the charge counted. Returns the terminal power drawn, W.
    pub fn advance(&mut self, p: &BatteryParams, power_w: f64, dt_s: f64) -> f64 {
        let (lo, hi) = p.terminal_power_range_w(self.soc);
        let power_w = power_w.clamp(lo, hi);
        self.current_a = p.current_a(self.soc, power_w);
        self.voltage_v = p.ocv_v(self.soc) - p.internal_resistance_ohm * self.current_a;
        self.soc = (self.soc - self.current_a * dt_s / (3600.0 * p.capacity_ah)).clamp(0.0, 1.0);
        power_w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pack() -> BatteryParams {
        BatteryParams {
            capacity_ah: 80.0,
            initial_soc: 0.9,
            ocv_soc: vec![0.0, 0.5, 1.0],
            ocv_v: vec![300.0, 360.0, 400.0],
            internal_resistance_ohm: 0.1,
            max_discharge_current_a: 400.0,
            max_charge_current_a: 150.0,
            motor_efficiency: 0.95,
            inverter_efficiency: 0.97,
            auxiliary_power_w: 0.0,
            min_soc: 0.0,
        }
    }

    /// The current solves P = V_oc I - R I^2 both ways, and the terminal voltage sags
    /// by R I.
    #[test]
    fn current_solves_the_circuit() {
        let p = pack();
        for power in [-30_000.0, -1_000.0, 0.0, 5_000.0, 60_000.0] {
            let i = p.current_a(0.5, power);
            assert!((360.0 * i - 0.1 * i * i - power).abs() < 1e-6, "{power}");
        }
        let mut s = BatteryState::new(&p);
        s.advance(&p, 36_000.0, 1.0);
        let v_oc = p.ocv_v(0.9);
        assert!((s.voltage_v - (v_oc - 0.1 * s.current_a)).abs() < 1e-9);
    }

    /// Coulomb counting: one hour at a twentieth of the capacity's current takes 5 %
    /// of the charge (at constant voltage the current is constant).
    #[test]
    fn soc_integrates_the_current() {
        let mut p = pack();
        p.ocv_v = vec![360.0, 360.0, 360.0];
        p.internal_resistance_ohm = 0.0;
        let mut s = BatteryState::new(&p);
        for _ in 0..3600 {
            s.advance(&p, 360.0 * 4.0, 1.0);
        }
        assert!((s.soc - 0.85).abs() < 1e-9);
    }

    /// Regen's limit is the torque or power envelope, faded to nothing at the cut-off.
    #[test]
    fn regen_limit_fades_out() {
        let r = RegenParams {
            max_torque_nm: 200.0,
            max_power_w: 40_000.0,
            fade_start_mps: 4.0,
            cut_off_mps: 1.0,
        };
        assert_eq!(r.limit_nm(100.0, 10.0), 200.0);
        assert_eq!(r.limit_nm(400.0, 10.0), 100.0);
        assert_eq!(r.limit_nm(100.0, 2.5), 100.0);
        assert_eq!(r.limit_nm(100.0, 0.5), 0.0);
        assert_eq!(r.limit_nm(-10.0, 10.0), 0.0);
    }

    /// A full battery takes no charge and an empty one gives none.
    #[test]
    fn limits_at_full_and_empty() {
        let p = pack();
        assert_eq!(p.terminal_power_range_w(1.0).0, 0.0);
        assert_eq!(p.terminal_power_range_w(0.0).1, 0.0);
        let (chg, dis) = p.terminal_power_range_w(0.5);
        assert!((dis - (360.0 * 400.0 - 0.1 * 400.0 * 400.0)).abs() < 1e-9);
        assert!((chg + (360.0 * 150.0 + 0.1 * 150.0 * 150.0)).abs() < 1e-9);
    }
}
