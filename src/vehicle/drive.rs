//! The powertrain's state over a run and its step: the pedal and brake actuators, the
//! motor under the battery's power limits, regenerative brake blending, and the
//! battery's charge. The simulation advances it once a physics step
//! ([`DriveState::advance`], then [`DriveState::draw_battery`] with the step's shaft
//! power); nothing here needs the rigid-body world, so it is tested on its own.

use crate::types::PedalCommand;
use crate::vehicle::actuator::Actuator;
use crate::vehicle::electric::BatteryState;
use crate::vehicle::VehicleParams;

/// Half the motor-speed step of the central difference that gives the drive torque's
/// slope over the motor's speed, rad/s.
const MOTOR_SLOPE_STEP_RADPS: f64 = 1e-3;

/// What one powertrain step sets for the rest of the physics step: the motor's
/// operating point, the regen share of the brake demand, the brake map's torques and
/// the drive torque each driven wheel gets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveStep {
    /// The motor's shaft torque (drive less regen), N m.
    pub motor_torque_nm: f64,
    /// The motor's speed: the driven wheels' mean spin times the gear ratio, rad/s.
    pub motor_speed_radps: f64,
    /// The motor's generating torque under brake blending, N m (positive).
    pub regen_torque_nm: f64,
    /// The fraction of the brake map's torque left to the friction brakes.
    pub friction_share: f64,
    /// The brake map's torque at each wheel (at its spin at the step's start), N m:
    /// the regen's demand and, times [`DriveStep::friction_share`], the friction
    /// brakes' capacity.
    pub brake_map_torques_nm: [f64; 4],
    /// How much a driven wheel's drive torque falls per rad/s of its own spin (the
    /// motor's torque-speed slope through the gearbox and differential; never
    /// negative), N m s/rad.
    pub drive_damping_nmspr: f64,
    /// The drive torque at each driven wheel (open differential: equal split), N m.
    pub drive_torque_per_wheel_nm: f64,
}

impl Default for DriveStep {
    /// Before the first step: the motor at rest, no regen, every brake torque to the
    /// friction brakes.
    fn default() -> Self {
        Self {
            motor_torque_nm: 0.0,
            motor_speed_radps: 0.0,
            regen_torque_nm: 0.0,
            friction_share: 1.0,
            brake_map_torques_nm: [0.0; 4],
            drive_damping_nmspr: 0.0,
            drive_torque_per_wheel_nm: 0.0,
        }
    }
}

/// The powertrain over a run: the two pedal actuators, the battery's state (if the
/// vehicle has one) and the last step's [`DriveStep`].
#[derive(Debug, Clone, PartialEq)]
pub struct DriveState {
    pedal: Actuator,
    brake: Actuator,
    battery: Option<BatteryState>,
    step: DriveStep,
    /// Which wheels the motor drives, and how many.
    driven: [bool; 4],
    driven_count: f64,
}

impl DriveState {
    /// At rest with both pedals released, the battery at its initial charge, for
    /// physics steps of `dt_s` (the actuators' dead times in whole steps).
    pub fn new(vehicle: &VehicleParams, dt_s: f64) -> Self {
        let driven = std::array::from_fn(|i| vehicle.is_driven(i));
        Self {
            pedal: Actuator::new(&vehicle.actuators.pedal, dt_s),
            brake: Actuator::new(&vehicle.actuators.brake, dt_s),
            battery: vehicle.battery.as_ref().map(BatteryState::new),
            step: DriveStep::default(),
            driven,
            driven_count: driven.iter().filter(|&&d| d).count() as f64,
        }
    }

    /// The accelerator's position, fraction of travel.
    pub fn pedal(&self) -> f64 {
        self.pedal.position
    }

    /// The brake pedal's position, fraction of travel.
    pub fn brake(&self) -> f64 {
        self.brake.position
    }

    /// The battery's state (`None`: the vehicle models no battery).
    pub fn battery(&self) -> Option<BatteryState> {
        self.battery
    }

    /// The last step's operating point.
    pub fn step(&self) -> &DriveStep {
        &self.step
    }

    /// One step of `dt_s` under `command`, the wheels spinning at `wheel_omegas_radps`
    /// at its start: the pedal and brake actuators advance; the motor turns at the
    /// driven wheels' mean spin times the gear ratio and gives the map's torque at the
    /// accelerator's position, within the battery's discharge limit (none from an
    /// empty battery); under the brake pedal the motor generates what it can of the
    /// brake map's demand (within its regen limit and the battery's charge limit), and
    /// the friction brakes take the rest. The step's [`DriveStep`] is then
    /// [`DriveState::step`].
    pub fn advance(&mut self, v: &VehicleParams, command: &PedalCommand, wheel_omegas_radps: [f64; 4], dt_s: f64) {
        self.pedal.advance(&v.actuators.pedal, command.pedal, dt_s);
        self.brake.advance(&v.actuators.brake, command.brake, dt_s);
        let driven = &self.driven;
        let driven_count = self.driven_count;
        let mean_driven_omega = (0..4)
            .filter(|&i| driven[i])
            .map(|i| wheel_omegas_radps[i])
            .sum::<f64>()
            / driven_count;
        let motor_speed_radps = mean_driven_omega * v.driveline.gear_ratio;
        let omega_m = motor_speed_radps;
        let mut drive_nm = v.motor_torque_nm(self.pedal.position, omega_m);
        // The battery's power limits reach the shaft through the drive's efficiency.
        let (charge_limit_w, discharge_limit_w) = match (&v.battery, &self.battery) {
            (Some(p), Some(b)) => {
                let (lo, hi) = p.terminal_power_range_w(b.soc);
                let eta = p.drive_efficiency();
                (
                    ((-lo) + p.auxiliary_power_w) / eta,
                    (hi - p.auxiliary_power_w).max(0.0) * eta,
                )
            }
            _ => (f64::INFINITY, f64::INFINITY),
        };
        // No power, no torque: an empty battery drives nothing, at standstill too.
        if drive_nm > 0.0 && discharge_limit_w <= 0.0 {
            drive_nm = 0.0;
        } else if drive_nm > 0.0 && omega_m > 0.0 {
            drive_nm = drive_nm.min(discharge_limit_w / omega_m);
        }
        // Brake blending: the motor generates what it can of the map's demand.
        let mut regen_torque_nm = 0.0;
        let mut friction_share = 1.0;
        // The map's torque at each wheel, once a step (the corners take it too).
        let brake_map_torques_nm = v.brake.wheel_torques_nm(wheel_omegas_radps, self.brake.position);
        let mut regen_axle_nm = 0.0;
        if let (Some(r), true) = (&v.regen, self.brake.position > 0.0) {
            let demand_nm: f64 = brake_map_torques_nm.iter().sum();
            let wheel_speed_mps = mean_driven_omega * v.wheel.radius_m;
            let mut shaft_limit_nm = r.limit_nm(omega_m, wheel_speed_mps);
            if omega_m > 0.0 {
                shaft_limit_nm = shaft_limit_nm.min(charge_limit_w / omega_m);
            }
            let axle_limit_nm = shaft_limit_nm * v.driveline.gear_ratio / v.driveline.efficiency;
            if demand_nm > 0.0 && axle_limit_nm > 0.0 {
                regen_axle_nm = demand_nm.min(axle_limit_nm);
                regen_torque_nm = regen_axle_nm * v.driveline.efficiency / v.driveline.gear_ratio;
                friction_share = 1.0 - regen_axle_nm / demand_nm;
            }
        }
        // The drive torque's slope over one driven wheel's spin: the motor turns at the
        // driven wheels' mean, so a wheel moves it by gear_ratio / driven_count.
        let axle_at = |speed: f64| {
            v.driveline
                .axle_torque_nm(v.motor_torque_nm(self.pedal.position, speed))
        };
        let axle_slope = (axle_at(motor_speed_radps + MOTOR_SLOPE_STEP_RADPS)
            - axle_at(motor_speed_radps - MOTOR_SLOPE_STEP_RADPS))
            / (2.0 * MOTOR_SLOPE_STEP_RADPS);
        self.step = DriveStep {
            motor_torque_nm: drive_nm - regen_torque_nm,
            motor_speed_radps,
            regen_torque_nm,
            friction_share,
            brake_map_torques_nm,
            drive_damping_nmspr: (-axle_slope * v.driveline.gear_ratio / (driven_count * driven_count)).max(0.0),
            // Drive and regen reach the axle each through the driveline's efficiency
            // its own way (they overlap while one pedal releases as the other applies).
            drive_torque_per_wheel_nm: (v.driveline.axle_torque_nm(drive_nm) - regen_axle_nm) / driven_count,
        };
    }

    /// The motor's shaft power over the last step, W (negative: generating).
    pub fn shaft_power_w(&self) -> f64 {
        self.step.motor_torque_nm * self.step.motor_speed_radps
    }

    /// Draws the last step's shaft power from the battery for `dt_s`: through the
    /// drive's efficiency (divided while motoring, times while generating) plus the
    /// auxiliary load. Returns the terminal power drawn, W (negative: charging), or
    /// `None` when the vehicle models no battery.
    pub fn draw_battery(&mut self, v: &VehicleParams, dt_s: f64) -> Option<f64> {
        let shaft_w = self.shaft_power_w();
        match (&v.battery, &mut self.battery) {
            (Some(p), Some(b)) => {
                let eta = p.drive_efficiency();
                let dc_w = if shaft_w >= 0.0 { shaft_w / eta } else { shaft_w * eta } + p.auxiliary_power_w;
                Some(b.advance(p, dc_w, dt_s))
            }
            _ => None,
        }
    }

    /// Whether the battery has reached its minimum state of charge
    /// (`battery.min_soc`); never for a vehicle without a battery.
    pub fn battery_empty(&self, v: &VehicleParams) -> bool {
        let min_soc = v.battery.as_ref().map_or(0.0, |p| p.min_soc);
        self.battery.is_some_and(|b| b.soc <= min_soc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vehicle(name: &str) -> VehicleParams {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        crate::platform::Platform::load(&root.join(format!("vehicles/{name}.toml")))
            .unwrap()
            .vehicle
    }

    const DT_S: f64 = 1e-3;

    /// Holds `command` for `steps` physics steps with every wheel at `omega_radps`.
    fn hold(
        drive: &mut DriveState,
        v: &VehicleParams,
        command: PedalCommand,
        omega_radps: f64,
        steps: usize,
    ) -> DriveStep {
        for _ in 0..steps {
            drive.advance(v, &command, [omega_radps; 4], DT_S);
        }
        *drive.step()
    }

    /// With the pedal held long past its lag and nothing else limiting it, the motor
    /// gives its map's torque at its speed (the driven wheels' spin times the gear
    /// ratio), and each driven wheel gets the axle's torque through the driveline's
    /// efficiency, split equally.
    #[test]
    fn the_motor_gives_its_map_torque_through_the_driveline() {
        let v = vehicle("e2o");
        let mut drive = DriveState::new(&v, DT_S);
        let step = hold(&mut drive, &v, PedalCommand::pedals(0.5, 0.0), 20.0, 5000);
        assert!((drive.pedal() - 0.5).abs() < 1e-9, "{}", drive.pedal());
        let omega_m = 20.0 * v.driveline.gear_ratio;
        assert_eq!(step.motor_speed_radps, omega_m);
        let expected = v.motor_torque_nm(drive.pedal(), omega_m);
        assert!(expected > 0.0);
        assert_eq!(step.motor_torque_nm, expected);
        let driven = (0..4).filter(|&i| v.is_driven(i)).count() as f64;
        let per_wheel = v.driveline.axle_torque_nm(expected) / driven;
        assert!((step.drive_torque_per_wheel_nm - per_wheel).abs() < 1e-12 * per_wheel);
        assert_eq!(step.regen_torque_nm, 0.0);
        assert_eq!(step.friction_share, 1.0);
    }

    /// Under the brake pedal at speed, the motor generates the brake map's demand up to
    /// its regen limit: the regen torque at the axle plus the friction brakes' share of
    /// the map's torque add up to the map's torque (no braking is lost or doubled).
    #[test]
    fn regen_and_friction_brakes_share_the_brake_demand() {
        let v = vehicle("leaf-2016");
        assert!(v.regen.is_some(), "the Leaf blends regen");
        for brake in [0.05, 0.2, 0.6] {
            let mut drive = DriveState::new(&v, DT_S);
            let step = hold(&mut drive, &v, PedalCommand::pedals(0.0, brake), 40.0, 5000);
            let demand_nm: f64 = step.brake_map_torques_nm.iter().sum();
            assert!(demand_nm > 0.0, "brake {brake}");
            assert!(step.regen_torque_nm > 0.0, "brake {brake}: the motor generates");
            let regen_axle_nm = step.regen_torque_nm * v.driveline.gear_ratio / v.driveline.efficiency;
            let friction_nm = step.friction_share * demand_nm;
            assert!(
                (regen_axle_nm + friction_nm - demand_nm).abs() < 1e-9 * demand_nm,
                "brake {brake}: regen {regen_axle_nm} + friction {friction_nm} != demand {demand_nm}"
            );
            assert!((0.0..=1.0).contains(&step.friction_share));
            assert_eq!(step.motor_torque_nm, -step.regen_torque_nm);
        }
    }

    /// A battery at its minimum charge gives no drive torque at all (at standstill
    /// too), and the state says it is empty.
    #[test]
    fn an_empty_battery_drives_nothing() {
        let mut v = vehicle("leaf-2016");
        let battery = v.battery.as_mut().expect("the Leaf has a battery");
        battery.min_soc = 0.2;
        battery.initial_soc = 0.2;
        let mut drive = DriveState::new(&v, DT_S);
        assert!(drive.battery_empty(&v));
        for omega in [0.0, 30.0] {
            let step = hold(&mut drive, &v, PedalCommand::pedals(1.0, 0.0), omega, 2000);
            assert!(step.drive_torque_per_wheel_nm <= 0.0, "omega {omega}: {step:?}");
        }
    }

    /// The drive is capped at the battery's discharge limit: the shaft power never
    /// exceeds the terminal power range's top less the auxiliary load, times the
    /// drive's efficiency; and the terminal power drawn equals the shaft power through
    /// that efficiency plus the auxiliary load.
    #[test]
    fn the_battery_limits_and_pays_for_the_shaft_power() {
        let mut v = vehicle("leaf-2016");
        let p = v.battery.as_mut().expect("the Leaf has a battery");
        // A weak pack, so its limit binds below the motor's map.
        p.max_discharge_current_a = 20.0;
        let p = p.clone();
        let mut drive = DriveState::new(&v, DT_S);
        let step = hold(&mut drive, &v, PedalCommand::pedals(1.0, 0.0), 60.0, 3000);
        let soc = drive.battery().unwrap().soc;
        let (_, hi) = p.terminal_power_range_w(soc);
        let shaft_w = drive.shaft_power_w();
        let cap_w = (hi - p.auxiliary_power_w) * p.drive_efficiency();
        assert!(v.motor_torque_nm(1.0, step.motor_speed_radps) * step.motor_speed_radps > 1.5 * cap_w);
        assert!(
            (shaft_w - cap_w).abs() < 1e-12 * cap_w,
            "shaft {shaft_w} W, cap {cap_w} W"
        );
        let before = drive.battery().unwrap().soc;
        let terminal_w = drive.draw_battery(&v, DT_S).unwrap();
        let expected_w = shaft_w / p.drive_efficiency() + p.auxiliary_power_w;
        assert!((terminal_w - expected_w).abs() < 1e-9 * expected_w);
        assert!(drive.battery().unwrap().soc < before, "discharging lowers the charge");
    }
}
