//! The controllers' model of the car: what force the road needs, and which pedal makes
//! a force. Built from the vehicle file (the controller's nominal knowledge), so it can
//! differ from the plant when a sweep perturbs either.

use super::ControlOutput;
use crate::vehicle::brake::BrakeParams;
use crate::vehicle::powertrain::{DrivelineParams, MotorParams};
use crate::vehicle::VehicleParams;
use crate::{AIR_DENSITY_KGPM3, STANDARD_GRAVITY_MPS2};

/// Longitudinal model of the car.
#[derive(Debug, Clone, PartialEq)]
pub struct LongitudinalModel {
    /// Mass, kg.
    pub mass_kg: f64,
    /// The spinning parts (wheels, motor rotor through the gearbox) referred to the road
    /// as a mass, kg: a force accelerates `mass_kg + spin_mass_kg`. It does not change
    /// with the load, so an estimator of the mass subtracts it.
    pub spin_mass_kg: f64,
    /// Drag area `C_d A`, m^2.
    pub drag_area_m2: f64,
    /// Wheel radius, m.
    pub wheel_radius_m: f64,
    /// Rolling resistance coefficient.
    pub rolling_resistance: f64,
    /// Motor.
    pub motor: MotorParams,
    /// Gearbox and differential.
    pub driveline: DrivelineParams,
    /// Brakes.
    pub brake: BrakeParams,
}

/// Pedals for a wheel force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuation {
    /// Accelerator pedal fraction.
    Pedal(f64),
    /// Brake pedal fraction.
    Brake(f64),
    /// Neither.
    Coast,
}

impl LongitudinalModel {
    /// The nominal model from a vehicle file.
    pub fn from_vehicle(v: &VehicleParams) -> Self {
        Self {
            mass_kg: v.chassis.mass_kg,
            spin_mass_kg: v.effective_mass_kg() - v.chassis.mass_kg,
            drag_area_m2: v.chassis.drag_coefficient * v.chassis.frontal_area_m2,
            wheel_radius_m: v.wheel.radius_m,
            rolling_resistance: v.wheel.rolling_resistance_coefficient,
            motor: v.motor.clone(),
            driveline: v.driveline.clone(),
            brake: v.brake.clone(),
        }
    }

    /// Gravity's pull along the road on grade `grade_rad`, N (positive uphill).
    pub fn grade_force_n(&self, grade_rad: f64) -> f64 {
        self.mass_kg * STANDARD_GRAVITY_MPS2 * grade_rad.sin()
    }

    /// Rolling resistance on grade `grade_rad`, N.
    pub fn rolling_force_n(&self, grade_rad: f64) -> f64 {
        self.rolling_resistance * self.mass_kg * STANDARD_GRAVITY_MPS2 * grade_rad.cos()
    }

    /// Aerodynamic drag at `speed_mps` in still air of the ISA sea-level density, N
    /// (the controllers do not know the day's air).
    pub fn drag_force_n(&self, speed_mps: f64) -> f64 {
        0.5 * AIR_DENSITY_KGPM3 * self.drag_area_m2 * speed_mps * speed_mps.abs()
    }

    /// Wheel speed at vehicle speed `speed_mps`, rad/s.
    pub fn wheel_speed_radps(&self, speed_mps: f64) -> f64 {
        speed_mps / self.wheel_radius_m
    }

    /// The motor torque that makes total wheel force `force_n` (> 0), N m: the
    /// Algorithm's steps 9-10 with the efficiency as the physics has it,
    /// `T_m = R F / (r_g eta)` (paper-notes item 1).
    pub fn motor_torque_for_force_nm(&self, force_n: f64) -> f64 {
        self.wheel_radius_m * force_n / (self.driveline.gear_ratio * self.driveline.efficiency)
    }

    /// The drive force at accelerator `pedal` and `speed_mps`, the governor's cut
    /// included, N.
    pub fn drive_force_n(&self, pedal: f64, speed_mps: f64) -> f64 {
        let omega = self.wheel_speed_radps(speed_mps) * self.driveline.gear_ratio;
        let shaft_nm = self
            .driveline
            .governed_torque_nm(self.motor.torque_nm(pedal, omega), speed_mps);
        self.driveline.axle_torque_nm(shaft_nm) / self.wheel_radius_m
    }

    /// The largest drive force at `speed_mps`, N.
    pub fn max_drive_force_n(&self, speed_mps: f64) -> f64 {
        self.drive_force_n(1.0, speed_mps)
    }

    /// The largest brake force (positive) at `speed_mps`, N.
    pub fn max_brake_force_n(&self, speed_mps: f64) -> f64 {
        self.brake.total_torque_nm(self.wheel_speed_radps(speed_mps), 1.0) / self.wheel_radius_m
    }

    /// Pedals for total wheel force `force_n` at `speed_mps`: the motor model inverted
    /// for a positive force, the brake map for a negative one (brake torque `R_w |F|`,
    /// the wheel's radius: paper-notes item 5), neither for zero.
    pub fn actuation_for_force(&self, force_n: f64, speed_mps: f64) -> Actuation {
        let omega_wheel = self.wheel_speed_radps(speed_mps);
        if force_n > 0.0 {
            // The governor passes a fraction of the motor's torque: ask the motor for
            // the torque before it (any pedal gives nothing past the governed speed).
            let passed = self.driveline.governor_fraction(speed_mps);
            if passed <= 0.0 {
                return Actuation::Pedal(1.0);
            }
            let torque = self.motor_torque_for_force_nm(force_n) / passed;
            Actuation::Pedal(
                self.motor
                    .pedal_for_torque(torque, omega_wheel * self.driveline.gear_ratio),
            )
        } else if force_n < 0.0 {
            Actuation::Brake(
                self.brake
                    .pedal_for_total_torque(-force_n * self.wheel_radius_m, omega_wheel),
            )
        } else {
            Actuation::Coast
        }
    }

    /// The controller output for total wheel force `force_n`: coast within
    /// `coast_band_n` of zero, else the pedals of [`Self::actuation_for_force`].
    pub fn output_for_force(&self, force_n: f64, speed_mps: f64, coast_band_n: f64) -> ControlOutput {
        if force_n.abs() <= coast_band_n {
            return ControlOutput::coast();
        }
        match self.actuation_for_force(force_n, speed_mps) {
            Actuation::Pedal(x) => ControlOutput::drive(x),
            Actuation::Brake(b) => ControlOutput::brake(b),
            Actuation::Coast => ControlOutput::coast(),
        }
    }
}
