//! The corners: each wheel's normal load from its strut, its contact frame, its tire's
//! forces (the four tires evaluated side by side) and its spin over the step, and
//! after the chassis step the tires' patch deflections. Also the tire coupling's
//! bound on the physics rate.

use rapier3d::dynamics::RigidBodyVelocity;
use rapier3d::math::{Matrix, Real, Vector};

use super::contacts::Contact;
use super::Simulation;
use crate::sim::WheelState;
use crate::vehicle::tire::{SpinBound, SpinCoupling, TireForces, TireInput, TireState};
use crate::vehicle::wheel_spin::{spin, stability_number as spin_stability_number, EXPLICIT_SPIN_STABILITY_LIMIT};
use crate::vehicle::{SuspensionParams, VehicleParams};

/// Largest gain allowed around the loop the implicit wheel update's contact-speed
/// predictor closes through the chassis (see [`min_physics_rate_hz`]): the loop
/// `a' = -g (a - a_prev)` is stable for g < 0.5; this keeps a margin for the corner
/// loads' swings over the static load.
pub const MAX_TIRE_COUPLING_GAIN: f64 = 0.3;

impl Simulation {
    /// The chassis' axes and velocities at the start of the step.
    pub(super) fn chassis_frame(&self) -> ChassisFrame {
        let body = &self.world.bodies[self.chassis];
        // The rotation as a matrix: its columns are the axes.
        let axes = Matrix::from_quat(body.position().rotation);
        ChassisFrame {
            axes,
            origin: body.translation(),
            vels: *body.vels(),
            world_com: body.center_of_mass(),
        }
    }

    /// The four corners over the step: each corner's load and contact frame
    /// ([`Simulation::load_corner`]), the four tires' forces at once (so that their
    /// libm calls overlap), then each loaded wheel's spin
    /// ([`Simulation::advance_loaded_corner`]). Leaves the corners, their tire inputs
    /// and their patch forces on the simulation for the rest of the step.
    pub(super) fn advance_corners(&mut self, contacts: &[Option<Contact>; 4], chassis: &ChassisFrame) {
        // The four contact frames' headings first: their normalisations (a square root
        // and a division each) are independent, so they overlap.
        let mut longs = [Vector::ZERO; 4];
        for (i, (contact, long)) in contacts.iter().zip(&mut longs).enumerate() {
            if let Some(contact) = contact {
                *long = self.contact_heading(i, contact, chassis);
            }
        }
        for (i, (contact, long)) in contacts.iter().zip(longs).enumerate() {
            self.load_corner(i, *contact, long, chassis);
        }
        let forces = TireState::forces_and_spin_bounds(&self.tires, &self.vehicle.tire, &self.tire_inputs);
        for (i, forces) in forces.into_iter().enumerate() {
            if let Some(corner) = self.corners[i] {
                self.advance_loaded_corner(i, &corner, forces);
            }
        }
    }

    /// One corner at the start of the step: its drive, brake capacity, and, loaded,
    /// the suspension's normal load and the contact frame (`corners[i]`, about `long`,
    /// the wheel's [`Simulation::contact_heading`]) with the tire's inputs
    /// (`tire_inputs[i]`). An airborne wheel (`contact` `None`; `long` unused) is
    /// advanced here: it spins under drive and brake only and its patch unloads; its
    /// corner is `None`.
    #[inline(always)]
    fn load_corner(&mut self, i: usize, contact: Option<Contact>, long: Vector, chassis: &ChassisFrame) {
        let dt = self.dt_s;
        let v = &self.vehicle;
        let powertrain = self.drive.step();
        let wheel = &mut self.wheels[i];
        let j = self.wheel_inertia_kgm2[i];
        let (drive, drive_damping) = if self.driven[i] {
            (powertrain.drive_torque_per_wheel_nm, powertrain.drive_damping_nmspr)
        } else {
            (0.0, 0.0)
        };
        let brake_capacity = powertrain.friction_share * powertrain.brake_map_torques_nm[i];
        let Some(contact) = contact else {
            // Past the explicit bound, the motor's slope is taken implicitly (as inertia).
            let stability = spin_stability_number(dt, j, drive_damping, 0.0, 0.0);
            let j_step = if stability <= EXPLICIT_SPIN_STABILITY_LIMIT {
                j
            } else {
                j + dt * drive_damping
            };
            wheel.omega_radps = spin(wheel.omega_radps, drive, brake_capacity, j_step, dt);
            self.tires[i] = TireState::default();
            wheel.compression_m = 0.0;
            wheel.angle_rad += wheel.omega_radps * dt;
            wheel.last = WheelState {
                omega_radps: wheel.omega_radps,
                angle_rad: wheel.angle_rad,
                drive_torque_nm: drive,
                brake_torque_capacity_nm: brake_capacity,
                steer_rad: self.steer_angles_rad[i],
                ..WheelState::default()
            };
            self.corners[i] = None;
            self.tire_inputs[i] = AIRBORNE_TIRE;
            return;
        };
        let radius = v.wheel.radius_m;
        // The body's velocity at the contact point (rapier's `velocity_at_point`).
        let v_contact = chassis.vels.velocity_at_point(contact.point, chassis.world_com);
        let fz = suspension_load_n(&v.suspension, &contact, v_contact, chassis.up());
        let steer_rad = self.steer_angles_rad[i];
        // The wheel's lateral axis: about the contact normal from its heading.
        let lat = contact.normal.cross(long);
        self.tire_inputs[i] = TireInput {
            omega_radps: wheel.omega_radps,
            radius_m: radius,
            v_long_mps: v_contact.dot(long),
            v_lat_mps: v_contact.dot(lat),
            fz_n: fz,
            friction_scale: self.terrain.friction_scale(contact.point.x, contact.point.y),
            corner_mass_kg: 0.25 * v.chassis.mass_kg,
        };
        self.corners[i] = Some(Corner {
            contact,
            long,
            lat,
            drive,
            drive_damping,
            brake_capacity,
            steer_rad,
        });
    }

    /// Wheel `i`'s heading on its contact: the chassis' x turned by the wheel's steer
    /// angle about the chassis' z (the kingpin's axis, idealised), then onto the
    /// contact plane (unit).
    #[inline(always)]
    fn contact_heading(&self, i: usize, contact: &Contact, chassis: &ChassisFrame) -> Vector {
        let steer_rad = self.steer_angles_rad[i];
        let heading = if steer_rad == 0.0 {
            chassis.heading()
        } else {
            let (sin, cos) = steer_rad.sin_cos();
            chassis.heading() * cos + chassis.left() * sin
        };
        (heading - contact.normal * heading.dot(contact.normal)).normalize()
    }

    /// Loaded corner `i` over the step, from [`Simulation::load_corner`] and its tire's
    /// forces: the wheel's spin under drive, brake, rolling resistance and the tire.
    /// Sets the patch's force on the chassis (`patch_forces_n[i]`).
    #[inline(always)]
    fn advance_loaded_corner(
        &mut self,
        i: usize,
        corner: &Corner,
        (TireForces { fx_n, fy_n, slip }, bound): (TireForces, SpinBound),
    ) {
        let dt = self.dt_s;
        let v = &self.vehicle;
        let wheel = &mut self.wheels[i];
        let j = self.wheel_inertia_kgm2[i];
        let &Corner {
            contact,
            long,
            lat,
            drive,
            drive_damping,
            brake_capacity,
            steer_rad,
        } = corner;
        let input = self.tire_inputs[i];
        let radius = v.wheel.radius_m;
        let fz = input.fz_n;
        let rolling_resistance_nm = v.wheel.rolling_resistance_coefficient * fz * radius;
        let friction_nm = brake_capacity + rolling_resistance_nm;
        let SpinBound {
            stiffness_bound_npm,
            damping_nspm,
        } = bound;
        // The deflection's response over the step is at most dt, and at most
        // sigma_x / |v_x| (the relaxation's time constant).
        let sigma = v.tire.relaxation_length_long_m;
        let response_bound_s = dt.min(sigma / input.v_long_mps.abs());
        let r2 = radius * radius;
        let stability = spin_stability_number(
            dt,
            j,
            drive_damping + r2 * damping_nspm,
            r2 * stiffness_bound_npm,
            response_bound_s,
        );
        let omega = if stability <= EXPLICIT_SPIN_STABILITY_LIMIT {
            spin(wheel.omega_radps, drive - fx_n * radius, friction_nm, j, dt)
        } else {
            // Linearly implicit (backward Euler) in the spin, the patch deflection
            // through the relaxation's response, the low-speed damper and the motor's
            // slope: the torques at the step's end, linearised about its start.
            let SpinCoupling {
                stiffness_npm,
                damping_nspm,
                response_s,
                relaxation_rate_ps,
            } = self.tires[i].spin_coupling(&v.tire, &input, dt);
            let k_response = stiffness_npm * response_s;
            // The contact moves on during the step: the slip velocity at its end is
            // predicted with the chassis' acceleration over the last step (else a
            // wheel far lighter than the body would trail it by a step's change in
            // speed, and the damper would pull with that lag).
            let contact_speed_change_mps = dt * self.monitor.accel_world_mps2.dot(long);
            let slip_velocity_mps = wheel.omega_radps * radius - input.v_long_mps;
            let deflection_force_n = k_response
                * (slip_velocity_mps - contact_speed_change_mps - relaxation_rate_ps * self.tires[i].deflection_long_m)
                - damping_nspm * contact_speed_change_mps;
            let effective_j = j + dt * (drive_damping + r2 * (k_response + damping_nspm));
            spin(
                wheel.omega_radps,
                drive - (fx_n + deflection_force_n) * radius,
                friction_nm,
                effective_j,
                dt,
            )
        };
        wheel.omega_radps = omega;
        wheel.compression_m = contact.compression_m;
        // Energy: the tire's work on the car, the rolling resistance and the friction
        // brakes' heat over the step (the Coulomb torques act only while the wheel turns).
        let rolling_w = rolling_resistance_nm * omega.abs();
        let spin_w = 0.5 * v.wheel.inertia_kgm2 * (omega * omega - input.omega_radps * input.omega_radps) / dt;
        self.step_wheel_power_w += fx_n * input.v_long_mps + rolling_w + spin_w;
        self.energy.rolling_j += rolling_w * dt;
        self.energy.friction_brake_j += brake_capacity * omega.abs() * dt;
        wheel.angle_rad += wheel.omega_radps * dt;
        wheel.last = WheelState {
            omega_radps: wheel.omega_radps,
            angle_rad: wheel.angle_rad,
            slip,
            fz_n: fz,
            fx_n,
            fy_n,
            compression_m: contact.compression_m,
            in_contact: true,
            drive_torque_nm: drive,
            brake_torque_capacity_nm: brake_capacity,
            steer_rad,
            slip_angle_tan: self.tires[i].deflection_lat_m / v.tire.relaxation_length_lat_m,
        };
        // Every patch force acts on the body at the contact point, whose velocity
        // drives it (the damper, the slip): collocated, so the coupling is passive.
        // Applied at the ground, the tire's tangential force carries the drive and
        // brake torque reactions with it, so the body gets no separate reaction torque.
        self.patch_forces_n[i] = contact.normal * fz + long * fx_n + lat * fy_n;
    }

    /// The patch deflections advance with the velocities *after* the step (the
    /// wheels' spin was updated before it): a symplectic update of the tire springs,
    /// which an explicit one would make grow at standstill.
    pub(super) fn advance_tire_deflections(&mut self) {
        let dt = self.dt_s;
        let body = &self.world.bodies[self.chassis];
        // The body's velocities and centre of mass, read once for the four contacts
        // (rapier's `velocity_at_point` of each, without its four calls).
        let (vels, world_com) = (*body.vels(), body.center_of_mass());
        // An airborne wheel's patch was unloaded by the step (its state is the default,
        // which the unloaded input keeps).
        for ((input, corner), wheel) in self.tire_inputs.iter_mut().zip(&self.corners).zip(&self.wheels) {
            if let Some(Corner {
                contact: Contact { point, .. },
                long,
                lat,
                ..
            }) = *corner
            {
                let v_contact = vels.velocity_at_point(point, world_com);
                input.v_long_mps = v_contact.dot(long);
                input.v_lat_mps = v_contact.dot(lat);
                input.omega_radps = wheel.omega_radps;
            }
        }
        TireState::advance_all(&mut self.tires, &self.vehicle.tire, &self.tire_inputs, dt);
    }
}

/// The tire coupling's numbers at a vehicle's heaviest static corner, as
/// [`min_physics_rate_hz`] uses them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TireCoupling {
    /// The patch's longitudinal stiffness at zero slip, `K_x(F_z) / sigma_x`, N/m.
    pub stiffness_npm: f64,
    /// The low-speed damper at rest, `2 zeta sqrt(K m)`, N s/m.
    pub damping_nspm: f64,
    /// The corner's share of the mass, kg.
    pub corner_mass_kg: f64,
}

impl TireCoupling {
    /// At `vehicle`'s heaviest static corner load.
    pub fn of(vehicle: &VehicleParams) -> Self {
        let tire = &vehicle.tire;
        let fz_n = vehicle.static_corner_loads_n().into_iter().fold(0.0, f64::max);
        let corner_mass_kg = 0.25 * vehicle.chassis.mass_kg;
        let stiffness_npm = tire.slip_stiffness_n(fz_n).max(0.0) / tire.relaxation_length_long_m;
        let damping_nspm = tire.low_speed_damping_nspm(stiffness_npm, corner_mass_kg);
        Self {
            stiffness_npm,
            damping_nspm,
            corner_mass_kg,
        }
    }

    /// The loop gain `dt (c + K dt) / m` at a physics step of `dt_s`.
    pub fn gain(&self, dt_s: f64) -> f64 {
        dt_s * (self.damping_nspm + self.stiffness_npm * dt_s) / self.corner_mass_kg
    }
}

/// The lowest physics rate at which `vehicle`'s tires converge, Hz: where the loop gain
/// [`TireCoupling::gain`] is [`MAX_TIRE_COUPLING_GAIN`]. Where the implicit wheel
/// update runs, it predicts the contact's speed at the step's end from the chassis'
/// acceleration over the last step; the tire's damper and spring (stiffness `K`, seen
/// over the step's deflection response `dt`) then pass a change in that acceleration
/// back to the chassis with gain `dt (c + K dt) / m` per corner. Measured on the
/// undulating road at pedal 0.7 against 20 kHz: the stiffest allowed tire
/// (`p_kx1 = 100`, `sigma_x = 0.02 m`) converges at 1 kHz (gain 0.28; speed within
/// 0.004 m/s) and swings +-10 m/s^2 at 500 Hz (gain 0.65); the e2o's needs 95 Hz.
pub fn min_physics_rate_hz(vehicle: &VehicleParams) -> f64 {
    let c = TireCoupling::of(vehicle);
    let (k, d, g) = (
        c.stiffness_npm,
        c.damping_nspm,
        MAX_TIRE_COUPLING_GAIN * c.corner_mass_kg,
    );
    // The positive root of K dt^2 + c dt - g m = 0.
    let dt_s = if k > 0.0 {
        2.0 * g / (d + (d * d + 4.0 * k * g).sqrt())
    } else if d > 0.0 {
        g / d
    } else {
        f64::INFINITY
    };
    1.0 / dt_s
}

/// The strut's normal load, N: spring, damper and bump stop at the contact's
/// compression, never pulling. The compression rate is the body's velocity toward the
/// ground at the contact point, projected on the strut (the chassis' `up`), as in
/// rapier's ray-cast vehicle.
fn suspension_load_n(s: &SuspensionParams, contact: &Contact, v_contact: Vector, up: Vector) -> f64 {
    let compression_rate = -contact.normal.dot(v_contact) / contact.normal.dot(up).max(0.1);
    let bump = (contact.compression_m - s.bump_stop_compression_m).max(0.0) * s.bump_stop_rate_npm;
    (s.spring_rate_npm * contact.compression_m + s.damping_nspm * compression_rate + bump).max(0.0)
}

/// The chassis at the start of a step: its axes in the world frame and its velocities.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChassisFrame {
    /// The chassis' rotation in the world, as a matrix: its columns are the chassis'
    /// axes ([`ChassisFrame::heading`], [`ChassisFrame::left`], [`ChassisFrame::up`]).
    pub(super) axes: Matrix,
    /// The chassis' origin in the world.
    pub(super) origin: Vector,
    /// Linear and angular velocity.
    vels: RigidBodyVelocity<Real>,
    /// World position of the centre of mass.
    world_com: Vector,
}

impl ChassisFrame {
    /// Chassis x (forward).
    fn heading(&self) -> Vector {
        self.axes.x_axis
    }

    /// Chassis y (left).
    fn left(&self) -> Vector {
        self.axes.y_axis
    }

    /// Chassis z (up), the struts' axis.
    fn up(&self) -> Vector {
        self.axes.z_axis
    }
}

/// A loaded corner at the start of the step ([`Simulation::load_corner`]): its contact,
/// the contact frame's axes, and the wheel's drive and brake (its tire's inputs are
/// kept beside the others', in `Simulation::tire_inputs`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Corner {
    pub(super) contact: Contact,
    long: Vector,
    lat: Vector,
    drive: f64,
    drive_damping: f64,
    brake_capacity: f64,
    steer_rad: f64,
}

/// The tire input of an airborne wheel in a four-tire evaluation: no load, so no force
/// (its result is not used).
pub(super) const AIRBORNE_TIRE: TireInput = TireInput {
    omega_radps: 0.0,
    radius_m: 0.0,
    v_long_mps: 0.0,
    v_lat_mps: 0.0,
    fz_n: 0.0,
    friction_scale: 0.0,
    corner_mass_kg: 0.0,
};
