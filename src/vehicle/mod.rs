//! The vehicle: its parameter file (`vehicles/*.toml`) and one module per subsystem.
//!
//! | module | subsystem |
//! |---|---|
//! | [`tire`] | PAC2002 longitudinal force, transient slip, lateral force |
//! | [`powertrain`] | motor models, gearbox, open differential |
//! | [`brake`] | brake map and per-wheel brake torque |
//! | [`actuator`] | pedal lag and rate limit |
//! | [`steering`] | steering actuator, Ackermann geometry |
//! | [`electric`] | regenerative brake blending's and the traction battery's parameters |
//! | [`drive`] | the powertrain's step: actuators, motor under battery limits, regen, charge |
//! | [`wheel_spin`] | a wheel's spin update and its stability number |
//! | this file | chassis, suspension and wheel parameters, loading and checks |

pub mod actuator;
pub mod brake;
pub mod drive;
pub mod electric;
pub mod powertrain;
pub mod steering;
pub mod tire;
pub mod wheel_spin;

use serde::Deserialize;

use crate::config::{check, key, Checker, ConfigError};
use crate::STANDARD_GRAVITY_MPS2;
use actuator::ActuatorParams;
use brake::BrakeParams;
use powertrain::{DrivelineParams, DrivenAxle, MotorParams};
use steering::SteeringParams;
use tire::TireParams;

/// Chassis (sprung body) parameters. The chassis frame has its origin at the centre of
/// mass, x forward, y left, z up.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisParams {
    /// Total vehicle mass (the wheels are massless in translation), kg.
    pub mass_kg: f64,
    /// Moment of inertia about the chassis x axis, kg m^2.
    pub roll_inertia_kgm2: f64,
    /// Moment of inertia about the chassis y axis, kg m^2.
    pub pitch_inertia_kgm2: f64,
    /// Moment of inertia about the chassis z axis, kg m^2.
    pub yaw_inertia_kgm2: f64,
    /// Height of the centre of mass above flat ground at static ride height, m.
    pub cg_height_m: f64,
    /// Front to rear axle distance, m.
    pub wheelbase_m: f64,
    /// Left to right wheel centre distance, m.
    pub track_m: f64,
    /// Fraction of the static weight on the front axle.
    pub front_axle_load_fraction: f64,
    /// Length of the collision box, m.
    pub body_length_m: f64,
    /// Width of the collision box, m.
    pub body_width_m: f64,
    /// Height of the collision box, m.
    pub body_height_m: f64,
    /// Gap between the underbody and flat ground at static ride height, m.
    pub ground_clearance_m: f64,
    /// Frontal area for drag, m^2.
    pub frontal_area_m2: f64,
    /// Aerodynamic drag coefficient Cd.
    pub drag_coefficient: f64,
}

/// Suspension at each corner: a linear spring-damper along the chassis z axis with a
/// bump stop.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionParams {
    /// Spring rate at the wheel, N/m.
    pub spring_rate_npm: f64,
    /// Damping at the wheel, N s/m.
    pub damping_nspm: f64,
    /// Wheel-centre distance below the hardpoint at zero spring force (full rebound), m.
    pub free_length_m: f64,
    /// Compression from full rebound at which the bump stop engages, m.
    pub bump_stop_compression_m: f64,
    /// Bump stop rate, N/m.
    pub bump_stop_rate_npm: f64,
}

/// Wheel parameters (all four alike).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelParams {
    /// Effective rolling radius, m.
    pub radius_m: f64,
    /// Spin inertia of wheel, tire, hub and brake disc, kg m^2.
    pub inertia_kgm2: f64,
    /// Rolling resistance coefficient mu_r (moment mu_r Fz R opposing the spin).
    pub rolling_resistance_coefficient: f64,
}

/// The two pedal actuators.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorsParams {
    /// Accelerator pedal.
    pub pedal: ActuatorParams,
    /// Brake pedal.
    pub brake: ActuatorParams,
}

/// A complete vehicle: the sections of `vehicles/*.toml` but the sensors and the
/// estimation (`platform::Platform` holds all three).
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    /// Human-readable name.
    pub name: String,
    /// Chassis.
    pub chassis: ChassisParams,
    /// Suspension (all corners alike).
    pub suspension: SuspensionParams,
    /// Wheels.
    pub wheel: WheelParams,
    /// Tires.
    pub tire: TireParams,
    /// Traction motor.
    pub motor: MotorParams,
    /// Gearbox and differential.
    pub driveline: DrivelineParams,
    /// Brakes.
    pub brake: BrakeParams,
    /// Pedal actuators.
    pub actuators: ActuatorsParams,
    /// Regenerative braking (`None`: friction brakes alone).
    pub regen: Option<electric::RegenParams>,
    /// The traction battery (`None`: no battery model; energy at the shaft only).
    pub battery: Option<electric::BatteryParams>,
    /// Steering (the file's optional `[steering]`; defaults in [`SteeringParams`]).
    pub steering: SteeringParams,
}

impl VehicleParams {
    /// Checks every value's range and the consistency between the vehicle's subsystems.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, range, self.chassis.mass_kg, 50.0, 50_000.0, "kg")?;
        check!(c, range_open_low, self.chassis.roll_inertia_kgm2, 0.0, 1e6, "kg m^2")?;
        check!(c, range_open_low, self.chassis.pitch_inertia_kgm2, 0.0, 1e6, "kg m^2")?;
        check!(c, range_open_low, self.chassis.yaw_inertia_kgm2, 0.0, 1e6, "kg m^2")?;
        check!(c, range, self.chassis.cg_height_m, 0.1, 3.0, "m")?;
        check!(c, range, self.chassis.wheelbase_m, 0.5, 10.0, "m")?;
        check!(c, range, self.chassis.track_m, 0.5, 3.0, "m")?;
        check!(c, range, self.chassis.front_axle_load_fraction, 0.2, 0.8, "")?;
        check!(c, range, self.chassis.body_length_m, 0.5, 20.0, "m")?;
        check!(c, range, self.chassis.body_width_m, 0.5, 3.0, "m")?;
        check!(c, range, self.chassis.body_height_m, 0.1, 5.0, "m")?;
        check!(c, range, self.chassis.ground_clearance_m, 0.02, 1.0, "m")?;
        let ch = &self.chassis;
        if ch.ground_clearance_m >= ch.cg_height_m {
            return Err(c.error(
                key!(self.chassis.ground_clearance_m),
                ch.ground_clearance_m,
                format!("must be below {} ({})", key!(self.chassis.cg_height_m), ch.cg_height_m),
            ));
        }
        check!(c, range, self.chassis.frontal_area_m2, 0.0, 20.0, "m^2")?;
        check!(c, range, self.chassis.drag_coefficient, 0.0, 2.0, "")?;

        check!(c, range_open_low, self.suspension.spring_rate_npm, 0.0, 1e7, "N/m")?;
        check!(c, range, self.suspension.damping_nspm, 0.0, 1e6, "N s/m")?;
        check!(c, range, self.suspension.free_length_m, 0.05, 1.0, "m")?;
        let s = &self.suspension;
        check!(
            c,
            range,
            self.suspension.bump_stop_compression_m,
            0.01,
            s.free_length_m,
            "m"
        )?;
        check!(c, range, self.suspension.bump_stop_rate_npm, 0.0, 1e8, "N/m")?;
        let heaviest_corner_n = self.max_static_corner_load_n();
        let static_compression_m = heaviest_corner_n / s.spring_rate_npm;
        if static_compression_m >= s.bump_stop_compression_m {
            return Err(c.error(
                key!(self.suspension.spring_rate_npm),
                s.spring_rate_npm,
                format!(
                    "is too soft: the static load ({heaviest_corner_n:.0} N per corner) compresses it {static_compression_m:.3} m, past the bump stop at {} m; must exceed {:.0} N/m",
                    s.bump_stop_compression_m,
                    heaviest_corner_n / s.bump_stop_compression_m
                ),
            ));
        }

        check!(c, range, self.wheel.radius_m, 0.1, 1.5, "m")?;
        check!(c, range_open_low, self.wheel.inertia_kgm2, 0.0, 100.0, "kg m^2")?;
        check!(c, range, self.wheel.rolling_resistance_coefficient, 0.0, 0.1, "")?;
        if self.wheel.radius_m >= ch.cg_height_m + s.free_length_m {
            return Err(c.error(
                key!(self.wheel.radius_m),
                self.wheel.radius_m,
                format!(
                    "must be smaller than {} + {}",
                    key!(self.chassis.cg_height_m),
                    key!(self.suspension.free_length_m)
                ),
            ));
        }
        self.tire.check(c)?;
        self.motor.check(c)?;
        self.driveline.check(c)?;
        self.brake.check(c)?;
        self.actuators.pedal.check(c, key!(self.actuators.pedal))?;
        self.actuators.brake.check(c, key!(self.actuators.brake))?;
        if let Some(regen) = &self.regen {
            regen.check(c)?;
        }
        if let Some(battery) = &self.battery {
            battery.check(c)?;
        }
        self.steering.check(c, ch.wheelbase_m, ch.track_m)?;
        Ok(())
    }

    /// Static normal load on each wheel on flat ground, N, in [`crate::types::WHEEL_NAMES`] order.
    pub fn static_corner_loads_n(&self) -> [f64; 4] {
        let weight = self.chassis.mass_kg * STANDARD_GRAVITY_MPS2;
        let front = 0.5 * weight * self.chassis.front_axle_load_fraction;
        let rear = 0.5 * weight * (1.0 - self.chassis.front_axle_load_fraction);
        [front, front, rear, rear]
    }

    fn max_static_corner_load_n(&self) -> f64 {
        self.static_corner_loads_n().into_iter().fold(0.0, f64::max)
    }

    /// Wheel-centre x and y in the chassis frame, m, in [`crate::types::WHEEL_NAMES`] order.
    pub fn wheel_xy_m(&self) -> [(f64, f64); 4] {
        let ch = &self.chassis;
        // Static moment balance: a * F_front = b * F_rear.
        let a = ch.wheelbase_m * (1.0 - ch.front_axle_load_fraction);
        let b = ch.wheelbase_m - a;
        let half = 0.5 * ch.track_m;
        [(a, half), (a, -half), (-b, half), (-b, -half)]
    }

    /// Suspension hardpoint heights in the chassis frame, m, chosen so the chassis rides
    /// level at `cg_height_m` under its static load.
    pub fn hardpoint_z_m(&self) -> [f64; 4] {
        let loads = self.static_corner_loads_n();
        loads.map(|load| {
            let compression = load / self.suspension.spring_rate_npm;
            // Ground is cg_height below the CG; wheel centre radius above it; hardpoint
            // (free_length - compression) above the wheel centre.
            -self.chassis.cg_height_m + self.wheel.radius_m + self.suspension.free_length_m - compression
        })
    }

    /// Whether wheel `i` (in [`crate::types::WHEEL_NAMES`] order) is driven.
    pub fn is_driven(&self, i: usize) -> bool {
        match self.driveline.driven_axle {
            DrivenAxle::Front => i < 2,
            DrivenAxle::Rear => i >= 2,
        }
    }

    /// Spin inertia of wheel `i` including its share of the motor rotor reflected
    /// through the gearbox (exact when both driven wheels turn alike), kg m^2.
    pub fn effective_wheel_inertia_kgm2(&self, i: usize) -> f64 {
        let base = self.wheel.inertia_kgm2;
        if self.is_driven(i) {
            base + 0.5 * self.motor.rotor_inertia_kgm2() * self.driveline.gear_ratio.powi(2)
        } else {
            base
        }
    }

    /// Translational mass plus all spinning inertia referred to the road, kg: the mass a
    /// longitudinal force accelerates.
    pub fn effective_mass_kg(&self) -> f64 {
        let spin: f64 = (0..4).map(|i| self.effective_wheel_inertia_kgm2(i)).sum();
        self.chassis.mass_kg + spin / self.wheel.radius_m.powi(2)
    }

    /// A speed the vehicle cannot exceed under its own power on flat ground: the motor's
    /// speed limit through the gearbox, or the governed speed if lower, m/s.
    pub fn top_speed_bound_mps(&self) -> f64 {
        let motor_mps = self.motor.max_speed_radps() / self.driveline.gear_ratio * self.wheel.radius_m;
        self.driveline
            .governed_speed_mps
            .map_or(motor_mps, |g| motor_mps.min(g))
    }

    /// The motor's shaft torque at accelerator `pedal` and shaft speed `omega_radps`,
    /// as the governor passes it (the road speed the shaft's speed means through the
    /// gearbox and the wheel), N m.
    pub fn motor_torque_nm(&self, pedal: f64, omega_radps: f64) -> f64 {
        let road_speed_mps = omega_radps / self.driveline.gear_ratio * self.wheel.radius_m;
        self.driveline
            .governed_torque_nm(self.motor.torque_nm(pedal, omega_radps), road_speed_mps)
    }
}
