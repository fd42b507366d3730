//! Powertrain: accelerator pedal -> motor torque -> gearbox and differential -> wheels.

use serde::Deserialize;

use crate::config::{check, Checker, ConfigError};

/// A traction motor model, selected by `model` in the vehicle file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MotorParams {
    /// The paper's V/f-fed squirrel-cage induction motor: `T = k1 Ep^2 (1 - k2 w)`, with
    /// the inverter voltage `Ep = pedal * max_voltage_v` and `w` the shaft speed.
    InductionVf {
        /// k1, N m / V^2.
        k1_nm_per_v2: f64,
        /// k2, s / rad (1 / k2 is the synchronous speed).
        k2_s_per_rad: f64,
        /// Inverter voltage Ep at full pedal, V.
        max_voltage_v: f64,
        /// Largest torque the drive delivers, N m.
        max_torque_nm: f64,
        /// Most negative (generating) torque the drive accepts, N m.
        min_torque_nm: f64,
        /// Above this shaft speed the inverter cuts torque, rad/s.
        max_speed_radps: f64,
        /// Rotor inertia, kg m^2.
        rotor_inertia_kgm2: f64,
    },
    /// A permanent-magnet synchronous motor under torque control: pedal sets a fraction
    /// of the envelope `min(max_torque_nm, max_power_w / w)`.
    PmsmTorqueControl {
        /// Peak torque below base speed, N m.
        max_torque_nm: f64,
        /// Peak power above base speed, W.
        max_power_w: f64,
        /// Above this shaft speed the inverter cuts torque, rad/s.
        max_speed_radps: f64,
        /// Rotor inertia, kg m^2.
        rotor_inertia_kgm2: f64,
    },
}

impl MotorParams {
    /// Checks ranges.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        match *self {
            Self::InductionVf {
                k1_nm_per_v2,
                k2_s_per_rad,
                max_voltage_v,
                max_torque_nm,
                min_torque_nm,
                max_speed_radps,
                rotor_inertia_kgm2,
            } => {
                check!(c, range_open_low, "motor.", k1_nm_per_v2, 0.0, 100.0, "N m/V^2")?;
                check!(c, range_open_low, "motor.", k2_s_per_rad, 0.0, 1.0, "s/rad")?;
                check!(c, range_open_low, "motor.", max_voltage_v, 0.0, 1000.0, "V")?;
                check!(c, range_open_low, "motor.", max_torque_nm, 0.0, 5000.0, "N m")?;
                check!(c, range, "motor.", min_torque_nm, -5000.0, 0.0, "N m")?;
                check!(c, range_open_low, "motor.", max_speed_radps, 0.0, 3000.0, "rad/s")?;
                check!(c, range, "motor.", rotor_inertia_kgm2, 0.0, 10.0, "kg m^2")?;
            }
            Self::PmsmTorqueControl {
                max_torque_nm,
                max_power_w,
                max_speed_radps,
                rotor_inertia_kgm2,
            } => {
                check!(c, range_open_low, "motor.", max_torque_nm, 0.0, 5000.0, "N m")?;
                check!(c, range_open_low, "motor.", max_power_w, 0.0, 1e6, "W")?;
                check!(c, range_open_low, "motor.", max_speed_radps, 0.0, 3000.0, "rad/s")?;
                check!(c, range, "motor.", rotor_inertia_kgm2, 0.0, 10.0, "kg m^2")?;
            }
        }
        Ok(())
    }

    /// Shaft torque (N m) at accelerator `pedal` in [0, 1] and shaft speed `omega_radps`.
    pub fn torque_nm(&self, pedal: f64, omega_radps: f64) -> f64 {
        let pedal = pedal.clamp(0.0, 1.0);
        match *self {
            Self::InductionVf {
                k1_nm_per_v2,
                k2_s_per_rad,
                max_voltage_v,
                max_torque_nm,
                min_torque_nm,
                max_speed_radps,
                ..
            } => {
                if omega_radps.abs() > max_speed_radps {
                    return 0.0;
                }
                let ep = pedal * max_voltage_v;
                (k1_nm_per_v2 * ep * ep * (1.0 - k2_s_per_rad * omega_radps)).clamp(min_torque_nm, max_torque_nm)
            }
            Self::PmsmTorqueControl {
                max_torque_nm,
                max_power_w,
                max_speed_radps,
                ..
            } => {
                if omega_radps.abs() > max_speed_radps {
                    return 0.0;
                }
                let envelope = max_torque_nm.min(max_power_w / omega_radps.abs().max(1e-9));
                pedal * envelope
            }
        }
    }

    /// The accelerator pedal in [0, 1] that makes `torque_nm` at shaft speed
    /// `omega_radps`: the inverse of [`Self::torque_nm`] (clamped to the pedal's range).
    /// For the induction motor `Ep = sqrt(T / (k1 (1 - k2 w)))`, the square root the
    /// paper's Algorithm step 11 omits (paper-notes item 2).
    pub fn pedal_for_torque(&self, torque_nm: f64, omega_radps: f64) -> f64 {
        if torque_nm <= 0.0 {
            return 0.0;
        }
        match *self {
            Self::InductionVf {
                k1_nm_per_v2,
                k2_s_per_rad,
                max_voltage_v,
                ..
            } => {
                let per_v2 = k1_nm_per_v2 * (1.0 - k2_s_per_rad * omega_radps);
                if per_v2 <= 0.0 {
                    return 1.0;
                }
                ((torque_nm / per_v2).sqrt() / max_voltage_v).clamp(0.0, 1.0)
            }
            Self::PmsmTorqueControl { .. } => {
                let envelope = self.torque_nm(1.0, omega_radps);
                if envelope <= 0.0 {
                    1.0
                } else {
                    (torque_nm / envelope).clamp(0.0, 1.0)
                }
            }
        }
    }

    /// Rotor inertia, kg m^2.
    pub fn rotor_inertia_kgm2(&self) -> f64 {
        match *self {
            Self::InductionVf { rotor_inertia_kgm2, .. } | Self::PmsmTorqueControl { rotor_inertia_kgm2, .. } => {
                rotor_inertia_kgm2
            }
        }
    }

    /// Largest shaft speed at which the motor still drives, rad/s.
    pub fn max_speed_radps(&self) -> f64 {
        match *self {
            Self::InductionVf { max_speed_radps, .. } | Self::PmsmTorqueControl { max_speed_radps, .. } => {
                max_speed_radps
            }
        }
    }
}

/// Which axle the differential feeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DrivenAxle {
    /// Front-wheel drive.
    Front,
    /// Rear-wheel drive.
    Rear,
}

/// Gearbox (single fixed reduction) and open differential.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrivelineParams {
    /// Motor speed / wheel speed.
    pub gear_ratio: f64,
    /// Fraction of motor power reaching the wheels (applies both ways: when the motor
    /// generates, the wheels must supply torque / efficiency).
    pub efficiency: f64,
    /// The driven axle.
    pub driven_axle: DrivenAxle,
    /// The road speed the vehicle's controller governs it to, m/s (the maker's top
    /// speed): the drive torque falls linearly to zero over the last
    /// [`GOVERNOR_BAND_MPS`] below it (generating torque is untouched). None: only the
    /// motor's own limits.
    #[serde(default)]
    pub governed_speed_mps: Option<f64>,
}

/// The speed band below a governed speed over which the governor takes the drive
/// torque from full to zero, m/s (2 km/h).
pub const GOVERNOR_BAND_MPS: f64 = 2.0 / 3.6;

impl DrivelineParams {
    /// Checks ranges.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, range, "driveline.", self.gear_ratio, 1.0, 50.0, "")?;
        check!(c, range_open_low, "driveline.", self.efficiency, 0.0, 1.0, "")?;
        if let Some(governed_speed_mps) = self.governed_speed_mps {
            check!(c, range, "driveline.", governed_speed_mps, 1.0, 150.0, "m/s")?;
        }
        Ok(())
    }

    /// The fraction of the motor's drive torque the governor lets through at road speed
    /// `road_speed_mps` (the driven wheels' rolling speed): 1 up to [`GOVERNOR_BAND_MPS`]
    /// below the governed speed, 0 at and above it, linear between; 1 without a governor.
    pub fn governor_fraction(&self, road_speed_mps: f64) -> f64 {
        match self.governed_speed_mps {
            Some(governed_mps) => ((governed_mps - road_speed_mps.abs()) / GOVERNOR_BAND_MPS).clamp(0.0, 1.0),
            None => 1.0,
        }
    }

    /// A motor's shaft torque `motor_torque_nm` as the governor passes it at road speed
    /// `road_speed_mps`: drive torque scaled by [`Self::governor_fraction`], generating
    /// torque as it is.
    pub fn governed_torque_nm(&self, motor_torque_nm: f64, road_speed_mps: f64) -> f64 {
        if motor_torque_nm > 0.0 {
            motor_torque_nm * self.governor_fraction(road_speed_mps)
        } else {
            motor_torque_nm
        }
    }

    /// Total torque at the driven axle (N m) for a motor shaft torque.
    pub fn axle_torque_nm(&self, motor_torque_nm: f64) -> f64 {
        if motor_torque_nm >= 0.0 {
            motor_torque_nm * self.gear_ratio * self.efficiency
        } else {
            motor_torque_nm * self.gear_ratio / self.efficiency
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e2o_motor() -> MotorParams {
        MotorParams::InductionVf {
            k1_nm_per_v2: 0.06692,
            k2_s_per_rad: 0.00126,
            max_voltage_v: 37.0,
            max_torque_nm: 200.0,
            min_torque_nm: -50.0,
            max_speed_radps: 900.0,
            rotor_inertia_kgm2: 0.02,
        }
    }

    /// The induction motor's torque is k1 Ep^2 at standstill and zero at synchronous speed.
    #[test]
    fn induction_torque_matches_paper_formula() {
        let m = e2o_motor();
        assert!((m.torque_nm(1.0, 0.0) - 0.06692 * 37.0 * 37.0).abs() < 1e-9);
        assert!(m.torque_nm(1.0, 1.0 / 0.00126).abs() < 1e-9);
        assert!((m.torque_nm(0.5, 100.0) - 0.06692 * 18.5 * 18.5 * (1.0 - 0.126)).abs() < 1e-9);
    }

    /// The pedal inverse reproduces the torque, through the square root of Ep.
    #[test]
    fn pedal_inverse_reproduces_torque() {
        let m = e2o_motor();
        for pedal in [0.1, 0.35, 0.8] {
            for omega in [0.0, 150.0, 500.0] {
                let t = m.torque_nm(pedal, omega);
                assert!((m.pedal_for_torque(t, omega) - pedal).abs() < 1e-12);
            }
        }
        // T = k1 Ep^2 (1 - k2 w): 20 N m at 100 rad/s needs Ep = sqrt(20 / (k1 (1 - 0.126))).
        let ep = (20.0_f64 / (0.06692 * (1.0 - 0.126))).sqrt();
        assert!((m.pedal_for_torque(20.0, 100.0) - ep / 37.0).abs() < 1e-12);
    }

    #[test]
    fn driveline_loses_power_both_ways() {
        let d = DrivelineParams {
            gear_ratio: 10.0,
            efficiency: 0.8,
            driven_axle: DrivenAxle::Rear,
            governed_speed_mps: None,
        };
        assert!((d.axle_torque_nm(10.0) - 80.0).abs() < 1e-12);
        assert!((d.axle_torque_nm(-10.0) + 125.0).abs() < 1e-12);
    }

    /// The governor passes the whole drive torque below its band, none at or above the
    /// governed speed, the straight line between, and generating torque always.
    #[test]
    fn governor_cuts_drive_torque_over_its_band() {
        let d = DrivelineParams {
            gear_ratio: 8.19,
            efficiency: 0.97,
            driven_axle: DrivenAxle::Front,
            governed_speed_mps: Some(40.0),
        };
        assert_eq!(d.governed_torque_nm(200.0, 40.0 - GOVERNOR_BAND_MPS), 200.0);
        assert_eq!(d.governed_torque_nm(200.0, 10.0), 200.0);
        assert!((d.governed_torque_nm(200.0, 40.0 - 0.25 * GOVERNOR_BAND_MPS) - 50.0).abs() < 1e-9);
        assert_eq!(d.governed_torque_nm(200.0, 40.0), 0.0);
        assert_eq!(d.governed_torque_nm(200.0, 45.0), 0.0);
        assert_eq!(d.governed_torque_nm(-30.0, 45.0), -30.0);
        let free = DrivelineParams {
            governed_speed_mps: None,
            ..d
        };
        assert_eq!(free.governed_torque_nm(200.0, 45.0), 200.0);
    }
}
