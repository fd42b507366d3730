//! The simulation: a rapier rigid-body chassis on a heightfield terrain, with ray-cast
//! wheel contacts, suspension, wheel spin, tires, powertrain and brakes.
//!
//! [`Simulation::step`] is the only place time advances. Each step has two phases, as
//! in Chrono::Vehicle: first every subsystem reads the others' outputs from the start of
//! the step (contacts, loads, speeds), then every state advances by `dt` (actuators,
//! wheel spin, tire deflection, and the chassis through rapier).

mod state;

pub use state::{VehicleState, WheelState};

use rapier3d::dynamics::RigidBodyVelocity;
use rapier3d::math::{Pose, Real, Rotation, Vector};
use rapier3d::parry::query::{Ray, RayCast, RayIntersection};
use rapier3d::parry::shape::Triangle;
use rapier3d::prelude::{
    Collider, ColliderBuilder, ColliderHandle, MassProperties, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};

use std::sync::Arc;

use crate::terrain::{Road, SharedRoad, TerrainExtent, RUN_UP_M};
use crate::types::PedalCommand;
use crate::vehicle::actuator::Actuator;
use crate::vehicle::tire::{TireForces, TireInput, TireState};
use crate::vehicle::{SuspensionParams, VehicleParams};
use crate::{AIR_DENSITY_KGPM3, STANDARD_GRAVITY_MPS2};

/// Default physics rate, Hz.
pub const DEFAULT_PHYSICS_RATE_HZ: f64 = 1000.0;

/// Underbody clearance below which the body's collision box is live, m.
pub const PROXIMITY_MARGIN_M: f64 = 0.10;
/// Physics steps between proximity checks of the body's collision box.
const PROXIMITY_CHECK_STEPS: u64 = 20;
/// Stations along the underbody checked for proximity (each on both sides).
const UNDERBODY_STATIONS: usize = 5;

/// Road built ahead: the speed bound times this (downhill the car can beat its
/// motor's bound) ...
const ROAD_SPEED_MARGIN: f64 = 1.1;
/// ... times the duration, plus this, m.
const ROAD_EXTRA_M: f64 = 50.0;
/// Below this cosine of the chassis tilt (60 degrees) the car has flipped.
const MIN_UPRIGHT_COS: f64 = 0.5;
/// The run stops when the body comes within this of an end of the built road, m.
const TERRAIN_END_MARGIN_M: f64 = 1.0;

/// `probe_ground` casts from this far above the analytic road, m.
const PROBE_HEIGHT_M: f64 = 50.0;

/// rapier solver iterations per step (its default is 4).
const SOLVER_ITERATIONS: usize = 1;
// rapier splits a step into `num_solver_iterations` substeps; `advance_free_body` makes
// the one-substep update.
const _: () = assert!(SOLVER_ITERATIONS == 1, "advance_free_body assumes one solver substep");

/// Settings of one simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Physics steps per second.
    pub physics_rate_hz: f64,
    /// Speed along the road at t = 0, m/s (negative: rolling backwards).
    pub initial_speed_mps: f64,
    /// Road length to build ahead of the start station, m.
    pub road_ahead_m: f64,
    /// Run rapier's whole pipeline every step, also while the chassis can touch
    /// nothing ([`Simulation::step`]); off by default, when those steps advance the
    /// body with the same update directly (2.5x cheaper, the same trajectory).
    pub pipeline_every_step: bool,
}

impl SimConfig {
    /// Settings for a run of `duration_s`: enough road ahead for the vehicle at its
    /// speed bound (or the initial speed, if higher) plus 50 m.
    pub fn for_duration(vehicle: &VehicleParams, duration_s: f64, initial_speed_mps: f64) -> Self {
        let speed = vehicle.top_speed_bound_mps().max(initial_speed_mps.abs()) * ROAD_SPEED_MARGIN;
        Self {
            physics_rate_hz: DEFAULT_PHYSICS_RATE_HZ,
            initial_speed_mps,
            road_ahead_m: speed * duration_s + ROAD_EXTRA_M,
            pipeline_every_step: false,
        }
    }
}

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimErrorKind {
    /// The state became NaN or infinite.
    #[error("the chassis state is not finite (position {position:?}, velocity {velocity:?}): the physics blew up")]
    NonFinite {
        /// World position, m.
        position: [f64; 3],
        /// World velocity, m/s.
        velocity: [f64; 3],
    },
    /// The chassis rolled or pitched past 60 degrees.
    #[error("the car flipped: its up axis is {tilt_deg:.0} degrees from vertical")]
    Flipped {
        /// Angle between chassis z and world z, degrees.
        tilt_deg: f64,
    },
    /// The run was interrupted (Ctrl-C).
    #[error("interrupted")]
    Interrupted,
    /// The car reached an end of the built terrain.
    #[error("the car left the terrain at station {x_m:.1} m (terrain covers {x_min_m:.1} to {x_max_m:.1} m)")]
    OffTerrain {
        /// Station of the centre of mass, m.
        x_m: f64,
        /// First station of the terrain, m.
        x_min_m: f64,
        /// Last station of the terrain, m.
        x_max_m: f64,
    },
}

/// A run stopped by a physics failure (or an interrupt), with the sim time it happened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{} at t = {t_s:.3} s: {kind}", if matches!(kind, SimErrorKind::Interrupted) { "stopped" } else { "physics failure" })]
pub struct SimError {
    /// Sim time, s.
    pub t_s: f64,
    /// What happened.
    pub kind: SimErrorKind,
}

/// Per-wheel state carried between steps.
#[derive(Debug, Clone, Copy, Default)]
struct Wheel {
    /// The heightfield triangle (its local frame) the suspension ray hit last step.
    ground_triangle: Option<Triangle>,
    omega_radps: f64,
    angle_rad: f64,
    tire: TireState,
    compression_m: f64,
    last: WheelState,
}

/// The simulated vehicle on its terrain.
pub struct Simulation {
    vehicle: VehicleParams,
    /// The road, known only through [`Road`].
    terrain: SharedRoad,
    extent: TerrainExtent,
    world: PhysicsWorld,
    chassis: RigidBodyHandle,
    ground: ColliderHandle,
    body_collider: ColliderHandle,
    /// See [`SimConfig::pipeline_every_step`].
    pipeline_every_step: bool,
    /// Points on the underbody's outline (chassis frame) for the proximity gate.
    underbody_points_m: Vec<Vector>,
    dt_s: f64,
    step_index: u64,
    pedal: Actuator,
    brake: Actuator,
    wheels: [Wheel; 4],
    wheel_xy_m: [(f64, f64); 4],
    wheel_inertia_kgm2: [f64; 4],
    driven: [bool; 4],
    hardpoint_z_m: [f64; 4],
    motor_torque_nm: f64,
    motor_speed_radps: f64,
    prev_linvel: Vector,
    accel_world_mps2: Vector,
}

impl Simulation {
    /// Builds the world: terrain heightfield, chassis at static ride height at the
    /// terrain's start station, pitched with the road, moving at the initial speed.
    /// `terrain` is any [`Road`], e.g. a [`crate::terrain::Terrain`].
    pub fn new(vehicle: VehicleParams, terrain: impl Road + Send + Sync + 'static, config: &SimConfig) -> Self {
        Self::with_road(vehicle, Arc::new(terrain), config)
    }

    /// [`Simulation::new`] on a road that is already shared.
    pub fn with_road(vehicle: VehicleParams, terrain: SharedRoad, config: &SimConfig) -> Self {
        let s0 = terrain.start_station_m();
        let (ground_collider, extent) = terrain.collider(s0 - RUN_UP_M, s0 + config.road_ahead_m);
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -STANDARD_GRAVITY_MPS2);
        let dt_s = 1.0 / config.physics_rate_hz;
        world.integration_parameters.dt = dt_s;
        // One body and, except when bottoming out, no contacts: few solver iterations
        // suffice, and at 1 kHz nothing moves fast enough to need CCD.
        world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
        world.integration_parameters.max_ccd_substeps = 0;
        let ground = world.colliders.insert(ground_collider);

        let ch = &vehicle.chassis;
        // On the centre line at the start station, heading along the road (yaw) and
        // pitched with its grade.
        let (x0, y0) = terrain.world_xy_m(s0, 0.0);
        let grade = terrain.grade_rad(s0);
        let tangent = terrain.tangent(s0);
        let yaw = tangent.y.atan2(tangent.x);
        let normal = terrain.normal(x0, y0);
        let ground_point = Vector::new(x0, y0, terrain.height_m(x0, y0));
        let world_from_chassis = Pose::from_parts(
            ground_point + normal * ch.cg_height_m,
            Rotation::from_rotation_z(yaw) * Rotation::from_rotation_y(-grade),
        );
        let forward = world_from_chassis.rotation * Vector::X;
        let body = RigidBodyBuilder::dynamic()
            .pose(world_from_chassis)
            .linvel(forward * config.initial_speed_mps)
            .additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                ch.mass_kg,
                Vector::new(ch.roll_inertia_kgm2, ch.pitch_inertia_kgm2, ch.yaw_inertia_kgm2),
            ))
            .can_sleep(false)
            .build();
        let chassis = world.bodies.insert(body);
        // The body's collision box: its underbody sits ground_clearance above flat ground.
        let body_z = -ch.cg_height_m + ch.ground_clearance_m + 0.5 * ch.body_height_m;
        let body_box = ColliderBuilder::cuboid(0.5 * ch.body_length_m, 0.5 * ch.body_width_m, 0.5 * ch.body_height_m)
            .translation(Vector::new(0.0, 0.0, body_z))
            .density(0.0)
            .friction(0.5)
            .build();
        let body_collider = world.colliders.insert_with_parent(body_box, chassis, &mut world.bodies);
        let half_length = 0.5 * ch.body_length_m;
        let half_width = 0.5 * ch.body_width_m;
        let underbody_z = -ch.cg_height_m + ch.ground_clearance_m;
        let underbody_points_m: Vec<Vector> = (0..UNDERBODY_STATIONS)
            .flat_map(|k| {
                let x = -half_length + 2.0 * half_length * k as f64 / (UNDERBODY_STATIONS - 1) as f64;
                [
                    Vector::new(x, half_width, underbody_z),
                    Vector::new(x, -half_width, underbody_z),
                ]
            })
            .collect();

        let omega0 = config.initial_speed_mps / vehicle.wheel.radius_m;
        let pedal = Actuator::new(&vehicle.actuators.pedal, dt_s);
        let brake = Actuator::new(&vehicle.actuators.brake, dt_s);
        let mut sim = Self {
            wheel_xy_m: vehicle.wheel_xy_m(),
            wheel_inertia_kgm2: std::array::from_fn(|i| vehicle.effective_wheel_inertia_kgm2(i)),
            driven: std::array::from_fn(|i| vehicle.is_driven(i)),
            hardpoint_z_m: vehicle.hardpoint_z_m(),
            vehicle,
            terrain,
            extent,
            world,
            chassis,
            ground,
            body_collider,
            pipeline_every_step: config.pipeline_every_step,
            underbody_points_m,
            dt_s,
            step_index: 0,
            pedal,
            brake,
            wheels: [Wheel {
                omega_radps: omega0,
                ..Wheel::default()
            }; 4],
            motor_torque_nm: 0.0,
            motor_speed_radps: 0.0,
            prev_linvel: forward * config.initial_speed_mps,
            accel_world_mps2: Vector::ZERO,
        };
        for i in 0..4 {
            let contact = sim.contact(i);
            sim.wheels[i].compression_m = contact.map_or(0.0, |c| c.compression_m);
        }
        sim
    }

    /// The vehicle's parameters.
    pub fn vehicle(&self) -> &VehicleParams {
        &self.vehicle
    }

    /// The terrain (ground truth).
    pub fn terrain(&self) -> &(dyn Road + Send + Sync) {
        &*self.terrain
    }

    /// The terrain, shared (e.g. to keep it past the simulation).
    pub fn shared_terrain(&self) -> SharedRoad {
        Arc::clone(&self.terrain)
    }

    /// The stretch of road the heightfield covers.
    pub fn extent(&self) -> TerrainExtent {
        self.extent
    }

    /// The physics step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Sim time, s.
    pub fn time_s(&self) -> f64 {
        self.step_index as f64 * self.dt_s
    }

    /// The rapier world (read-only), e.g. for ray queries in tests.
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// Casts a ray straight down onto the terrain collider from above (x, y); returns
    /// the hit point and normal. Used to check the heightfield against the analytic road.
    pub fn probe_ground(&self, x_m: f64, y_m: f64) -> Option<(Vector, Vector)> {
        let collider = &self.world.colliders[self.ground];
        let top = self.terrain.height_m(x_m, y_m) + PROBE_HEIGHT_M;
        let ray = Ray::new(Vector::new(x_m, y_m, top), Vector::new(0.0, 0.0, -1.0));
        let hit = collider
            .shape()
            .cast_ray_and_get_normal(collider.position(), &ray, 2.0 * PROBE_HEIGHT_M, true)?;
        Some((ray.point_at(hit.time_of_impact), hit.normal))
    }

    fn world_from_chassis(&self) -> Pose {
        *self.world.bodies[self.chassis].position()
    }

    /// Ray-cast contact of wheel `i` at the current chassis pose.
    fn contact(&mut self, i: usize) -> Option<Contact> {
        let world_from_chassis = self.world_from_chassis();
        let (x, y) = self.wheel_xy_m[i];
        let hardpoint = world_from_chassis * Vector::new(x, y, self.hardpoint_z_m[i]);
        let down = world_from_chassis.rotation * Vector::NEG_Z;
        let reach = self.vehicle.suspension.free_length_m + self.vehicle.wheel.radius_m;
        let ray = Ray::new(hardpoint, down);
        let hit = cast_on_ground_cached(
            &self.world.colliders[self.ground],
            &ray,
            reach,
            &mut self.wheels[i].ground_triangle,
        )?;
        Some(Contact {
            point: ray.point_at(hit.time_of_impact),
            normal: hit.normal,
            compression_m: reach - hit.time_of_impact,
        })
    }

    /// Advances the simulation by one physics step under `command`.
    pub fn step(&mut self, command: &PedalCommand) -> Result<(), SimError> {
        // Phase 1: read. Contacts at the start of the step.
        let contacts = self.contacts();

        // Phase 2: advance.
        let drive_torque_per_wheel_nm = self.advance_powertrain(command);
        let chassis = self.chassis_frame();
        let mut patches: [Option<Patch>; 4] = [None; 4];
        for (i, patch) in patches.iter_mut().enumerate() {
            self.advance_corner(i, contacts[i], drive_torque_per_wheel_nm, &chassis, patch);
        }
        self.apply_chassis_forces(&patches);
        self.advance_chassis();

        // Post-step updates.
        self.advance_tire_deflections(&patches);
        self.update_acceleration();
        self.check()
    }

    /// The four wheels' ray-cast contacts at the current chassis pose.
    fn contacts(&mut self) -> [Option<Contact>; 4] {
        [self.contact(0), self.contact(1), self.contact(2), self.contact(3)]
    }

    /// Advances the pedal and brake actuators under `command` and sets the motor's
    /// speed (the mean driven-wheel spin times the gear ratio) and torque. Returns the
    /// drive torque at each driven wheel (open differential: equal split), N m.
    fn advance_powertrain(&mut self, command: &PedalCommand) -> f64 {
        let dt = self.dt_s;
        let v = &self.vehicle;
        self.pedal.advance(&v.actuators.pedal, command.pedal, dt);
        self.brake.advance(&v.actuators.brake, command.brake, dt);
        let driven = &self.driven;
        let driven_count = driven.iter().filter(|&&d| d).count() as f64;
        let mean_driven_omega = (0..4)
            .filter(|&i| driven[i])
            .map(|i| self.wheels[i].omega_radps)
            .sum::<f64>()
            / driven_count;
        self.motor_speed_radps = mean_driven_omega * v.driveline.gear_ratio;
        self.motor_torque_nm = v.motor.torque_nm(self.pedal.position, self.motor_speed_radps);
        v.driveline.axle_torque_nm(self.motor_torque_nm) / driven_count
    }

    /// The chassis' axes and velocities at the start of the step.
    fn chassis_frame(&self) -> ChassisFrame {
        let body = &self.world.bodies[self.chassis];
        let rotation = body.position().rotation;
        ChassisFrame {
            heading: rotation * Vector::X,
            up: rotation * Vector::Z,
            vels: *body.vels(),
            world_com: body.center_of_mass(),
        }
    }

    /// One corner over the step: the suspension's normal load, the tire's forces and
    /// the wheel's spin under drive, brake and rolling resistance. Sets `patch` to the
    /// loaded contact patch (with its force on the chassis); leaves it `None` when the
    /// wheel is airborne (it spins under drive and brake only; the patch unloads).
    // The patch is written in place (returning it costs a 160-byte copy per wheel).
    #[inline(always)]
    fn advance_corner(
        &mut self,
        i: usize,
        contact: Option<Contact>,
        drive_torque_per_wheel_nm: f64,
        chassis: &ChassisFrame,
        patch: &mut Option<Patch>,
    ) {
        let dt = self.dt_s;
        let v = &self.vehicle;
        let wheel = &mut self.wheels[i];
        let j = self.wheel_inertia_kgm2[i];
        let drive = if self.driven[i] { drive_torque_per_wheel_nm } else { 0.0 };
        let brake_capacity = if i < 2 {
            v.brake.front_torque_nm(wheel.omega_radps, self.brake.position)
        } else {
            v.brake.rear_torque_nm(wheel.omega_radps, self.brake.position)
        };
        let Some(contact) = contact else {
            let (omega, _) = spin(wheel.omega_radps, drive, brake_capacity, j, dt);
            wheel.omega_radps = omega;
            wheel.tire = TireState::default();
            wheel.compression_m = 0.0;
            wheel.angle_rad += wheel.omega_radps * dt;
            wheel.last = WheelState {
                omega_radps: wheel.omega_radps,
                angle_rad: wheel.angle_rad,
                drive_torque_nm: drive,
                brake_torque_capacity_nm: brake_capacity,
                ..WheelState::default()
            };
            return;
        };
        let radius = v.wheel.radius_m;
        // The body's velocity at the contact point (rapier's `velocity_at_point`).
        let v_contact = chassis.vels.velocity_at_point(contact.point, chassis.world_com);
        let fz = suspension_load_n(&v.suspension, &contact, v_contact, chassis.up);
        let heading = chassis.heading;
        let long = (heading - contact.normal * heading.dot(contact.normal)).normalize();
        let lat = contact.normal.cross(long);
        let input = TireInput {
            omega_radps: wheel.omega_radps,
            radius_m: radius,
            v_long_mps: v_contact.dot(long),
            v_lat_mps: v_contact.dot(lat),
            fz_n: fz,
            friction_scale: self.terrain.friction_scale(contact.point.x, contact.point.y),
            corner_mass_kg: 0.25 * v.chassis.mass_kg,
        };
        let TireForces { fx_n, fy_n, slip } = wheel.tire.forces(&v.tire, &input);
        let rolling_resistance_nm = v.wheel.rolling_resistance_coefficient * fz * radius;
        let (omega, _) = spin(
            wheel.omega_radps,
            drive - fx_n * radius,
            brake_capacity + rolling_resistance_nm,
            j,
            dt,
        );
        wheel.omega_radps = omega;
        wheel.compression_m = contact.compression_m;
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
        };
        // Every patch force acts on the body at the contact point, whose velocity
        // drives it (the damper, the slip): collocated, so the coupling is passive.
        // Applied at the ground, the tire's tangential force carries the drive and
        // brake torque reactions with it, so the body gets no separate reaction torque.
        *patch = Some(Patch {
            point: contact.point,
            force: contact.normal * fz + long * fx_n + lat * fy_n,
            long,
            lat,
            input,
        });
    }

    /// Sets the forces on the chassis for the step: every loaded patch's force at its
    /// contact point and the aerodynamic drag at the centre of mass (rapier keeps user
    /// forces and torques until cleared: both are cleared first).
    fn apply_chassis_forces(&mut self, patches: &[Option<Patch>; 4]) {
        let ch = &self.vehicle.chassis;
        let body = &mut self.world.bodies[self.chassis];
        body.reset_forces(false);
        body.reset_torques(false);
        for patch in patches.iter().flatten() {
            if patch.force != Vector::ZERO {
                body.add_force_at_point(patch.force, patch.point, true);
            }
        }
        let velocity = body.linvel();
        let drag = -0.5 * AIR_DENSITY_KGPM3 * ch.drag_coefficient * ch.frontal_area_m2 * velocity.length() * velocity;
        body.add_force(drag, true);
    }

    /// Advances the chassis by the step: rapier's pipeline whenever the body can touch
    /// the road (its collision box is live) and at the first step, which sets up its
    /// mass properties; otherwise [`Simulation::advance_free_body`].
    fn advance_chassis(&mut self) {
        if self.step_index.is_multiple_of(PROXIMITY_CHECK_STEPS) {
            self.gate_body_collider();
        }
        if self.pipeline_every_step || self.step_index == 0 || self.body_collider_live() {
            self.world.step();
        } else {
            self.advance_free_body();
        }
        self.step_index += 1;
    }

    /// The patch deflections advance with the velocities *after* the step (the
    /// wheels' spin was updated before it): a symplectic update of the tire springs,
    /// which an explicit one would make grow at standstill.
    fn advance_tire_deflections(&mut self, patches: &[Option<Patch>; 4]) {
        let dt = self.dt_s;
        let body = &self.world.bodies[self.chassis];
        for (wheel, patch) in self.wheels.iter_mut().zip(patches) {
            if let Some(Patch {
                point,
                long,
                lat,
                mut input,
                ..
            }) = *patch
            {
                let v_contact = body.velocity_at_point(point);
                input.v_long_mps = v_contact.dot(long);
                input.v_lat_mps = v_contact.dot(lat);
                input.omega_radps = wheel.omega_radps;
                wheel.tire.advance(&self.vehicle.tire, &input, dt);
            }
        }
    }

    /// The chassis acceleration over the step, from the change in its velocity.
    fn update_acceleration(&mut self) {
        let linvel = self.world.bodies[self.chassis].linvel();
        self.accel_world_mps2 = (linvel - self.prev_linvel) / self.dt_s;
        self.prev_linvel = linvel;
    }

    /// Advances the chassis by one step while it can touch nothing (its collision box
    /// gated off): the update rapier's pipeline makes for a dynamic body with no
    /// contacts and no joints (one substep, no damping, the centre of mass at the body
    /// origin, as this simulation builds it), without the pipeline's per-step set-up
    /// (62 % of a step, for one body). Semi-implicit Euler: `v += dt (F / m + g)`;
    /// `w += dt I_world^-1 tau`, then rapier's gyroscopic correction; the pose by
    /// rapier's linearised quaternion update. The user forces and torques are then
    /// cleared, as after a pipeline step. `set_position` refreshes the world inertia.
    /// While these steps run, the (disabled) body collider's stored pose lags the body;
    /// rapier re-syncs it at the next pipeline step, before any contact is computed.
    /// Tests (tests/physics.rs) check the trajectory against the pipeline's.
    fn advance_free_body(&mut self) {
        let dt = self.dt_s;
        let gravity = self.world.gravity;
        let body = &mut self.world.bodies[self.chassis];
        let mass_props = body.mass_properties();
        let (inv_inertia, inv_mass) = (mass_props.effective_world_inv_inertia, mass_props.effective_inv_mass);
        let linvel = body.linvel() + dt * (body.user_force() * inv_mass + gravity * body.gravity_scale());
        // As rapier's solver: the torque's increment first, then the gyroscopic
        // correction of the result.
        body.set_angvel(body.angvel() + dt * (inv_inertia * body.user_torque()), false);
        let angvel = if body.gyroscopic_forces_enabled() {
            body.angvel_with_gyroscopic_forces(dt)
        } else {
            body.angvel()
        };
        // rapier's linearised rotation update: q <- normalize((w dt / 2, 1) q).
        let half = angvel * (0.5 * dt);
        let mut pose = *body.position();
        pose.translation += linvel * dt;
        pose.rotation = (Rotation::from_xyzw(half.x, half.y, half.z, 1.0) * pose.rotation).normalize();
        body.set_linvel(linvel, true);
        body.set_angvel(angvel, true);
        body.set_position(pose, true);
        body.reset_forces(true);
        body.reset_torques(true);
    }

    /// The body's collision box is live only while its underbody is within
    /// [`PROXIMITY_MARGIN_M`] of the road (asked of the terrain's analytic height): a
    /// broad phase of our own, since rapier's sees the box inside the heightfield's
    /// bounding box at all times and would run the box-triangle tests every step.
    /// Bottoming out is still a real rapier contact.
    fn gate_body_collider(&mut self) {
        let world_from_chassis = self.world_from_chassis();
        let near = self.underbody_points_m.iter().any(|&p| {
            let p_world = world_from_chassis * p;
            p_world.z - self.terrain.height_m(p_world.x, p_world.y) < PROXIMITY_MARGIN_M
        });
        let collider = &mut self.world.colliders[self.body_collider];
        if collider.is_enabled() != near {
            collider.set_enabled(near);
        }
    }

    /// Whether the body's collision box is currently live (near the ground).
    pub fn body_collider_live(&self) -> bool {
        self.world.colliders[self.body_collider].is_enabled()
    }

    /// Whether the body's collision box touches the road (bottoming out), as rapier's
    /// narrow phase found at the last pipeline step.
    pub fn body_touches_road(&self) -> bool {
        self.body_collider_live()
            && self
                .world
                .narrow_phase
                .contact_pair(self.ground, self.body_collider)
                .is_some_and(|pair| pair.has_any_active_contact())
    }

    fn check(&self) -> Result<(), SimError> {
        let body = &self.world.bodies[self.chassis];
        let p = body.translation();
        let vel = body.linvel();
        let fail = |kind| {
            Err(SimError {
                t_s: self.time_s(),
                kind,
            })
        };
        if !(p.is_finite() && vel.is_finite() && self.wheels.iter().all(|w| w.omega_radps.is_finite())) {
            return fail(SimErrorKind::NonFinite {
                position: p.to_array(),
                velocity: vel.to_array(),
            });
        }
        let up = body.rotation() * Vector::Z;
        if up.z < MIN_UPRIGHT_COS {
            return fail(SimErrorKind::Flipped {
                tilt_deg: up.z.clamp(-1.0, 1.0).acos().to_degrees(),
            });
        }
        let half = 0.5 * self.vehicle.chassis.body_length_m + TERRAIN_END_MARGIN_M;
        let (station_m, _) = self.terrain.road_coordinates_m(p.x, p.y);
        if station_m - half < self.extent.x_min_m || station_m + half > self.extent.x_max_m {
            return fail(SimErrorKind::OffTerrain {
                x_m: station_m,
                x_min_m: self.extent.x_min_m,
                x_max_m: self.extent.x_max_m,
            });
        }
        Ok(())
    }

    /// The ground-truth state after the last step.
    pub fn state(&self) -> VehicleState {
        let body = &self.world.bodies[self.chassis];
        let world_from_chassis = *body.position();
        let p = world_from_chassis.translation;
        // The road's frame at the car: station, tangent and grade.
        let (station_m, _) = self.terrain.road_coordinates_m(p.x, p.y);
        let (tangent, grade_rad) = self.terrain.tangent_and_grade(station_m);
        let forward = world_from_chassis.rotation * Vector::X;
        VehicleState {
            t_s: self.time_s(),
            world_from_chassis,
            linvel_world_mps: body.linvel(),
            angvel_world_radps: body.angvel(),
            accel_world_mps2: self.accel_world_mps2,
            x_m: station_m,
            z_m: p.z,
            v_mps: body.linvel().dot(tangent),
            a_mps2: self.accel_world_mps2.dot(tangent),
            pitch_rad: forward.z.clamp(-1.0, 1.0).asin(),
            grade_rad,
            pedal: self.pedal.position,
            brake: self.brake.position,
            motor_torque_nm: self.motor_torque_nm,
            motor_speed_radps: self.motor_speed_radps,
            wheels: self.wheels.map(|w| w.last),
        }
    }
}

/// Casts a suspension ray onto the terrain collider (parry's heightfield ray cast). A
/// ray that runs exactly along a triangle edge can slip between the two triangles in
/// floating point (parry misses it): then it is retried 0.2 micrometre to the side,
/// off both grid axes and the cell diagonals. The normal returned faces the ray's origin.
fn cast_on_ground(ground: &Collider, ray: &Ray, max_toi: f64) -> Option<RayIntersection> {
    let cast = |ray: &Ray| {
        ground
            .shape()
            .cast_ray_and_get_normal(ground.position(), ray, max_toi, true)
    };
    let mut hit = cast(ray).or_else(|| {
        cast(&Ray::new(
            ray.origin + Vector::new(EDGE_NUDGE_M, 2.0 * EDGE_NUDGE_M, 0.0),
            ray.dir,
        ))
    })?;
    if hit.normal.dot(ray.dir) > 0.0 {
        hit.normal = -hit.normal;
    }
    Some(hit)
}

/// [`cast_on_ground`] with a one-triangle cache: the ray is first cast (parry's
/// ray-triangle query, in the heightfield's frame) against the triangle it hit last
/// step; a near-vertical ray meets a single-valued surface once, so a hit there is the
/// hit. Otherwise the whole heightfield is cast and the hit triangle cached. About a
/// quarter of the cost of a full cast when the wheel stays on a triangle.
fn cast_on_ground_cached(
    ground: &Collider,
    ray: &Ray,
    max_toi: f64,
    cache: &mut Option<Triangle>,
) -> Option<RayIntersection> {
    let world_from_ground = ground.position();
    let local = ray.inverse_transform_by(world_from_ground);
    if let Some(triangle) = cache {
        if let Some(mut hit) = triangle.cast_local_ray_and_get_normal(&local, max_toi, true) {
            hit.normal = world_from_ground.rotation * hit.normal;
            if hit.normal.dot(ray.dir) > 0.0 {
                hit.normal = -hit.normal;
            }
            return Some(hit);
        }
    }
    let hit = cast_on_ground(ground, ray, max_toi)?;
    *cache = ground.shape().as_heightfield().and_then(|hf| {
        let point = local.point_at(hit.time_of_impact);
        let (i, j) = hf.cell_at_point(point)?;
        let (a, b) = hf.triangles_at(i, j);
        [a, b]
            .into_iter()
            .flatten()
            .find(|t| t.cast_local_ray(&local, max_toi, true).is_some())
    });
    Some(hit)
}

/// Lateral offset of the retry in [`cast_on_ground`], m.
const EDGE_NUDGE_M: f64 = 1e-7;

/// Spin update with Coulomb friction torques (brake, rolling resistance): the free
/// update under `torque_nm`, then up to `friction_nm` opposing the spin; a wheel that
/// the friction can stop within the step stops (and holds) instead of reversing.
/// Returns the new spin and the friction torque actually applied (signed, about the
/// spin axis).
fn spin(omega_radps: f64, torque_nm: f64, friction_nm: f64, inertia_kgm2: f64, dt_s: f64) -> (f64, f64) {
    let free = omega_radps + dt_s * torque_nm / inertia_kgm2;
    let friction_dw = dt_s * friction_nm / inertia_kgm2;
    let omega = if free.abs() <= friction_dw {
        0.0
    } else {
        free - friction_dw * free.signum()
    };
    (omega, (omega - free) * inertia_kgm2 / dt_s)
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
struct ChassisFrame {
    /// Chassis x (forward).
    heading: Vector,
    /// Chassis z (up), the struts' axis.
    up: Vector,
    /// Linear and angular velocity.
    vels: RigidBodyVelocity<Real>,
    /// World position of the centre of mass.
    world_com: Vector,
}

/// A loaded contact patch's frame, force and inputs, kept across the chassis step.
#[derive(Debug, Clone, Copy)]
struct Patch {
    point: Vector,
    /// The patch's force on the chassis (normal load and tire forces), at `point`.
    force: Vector,
    long: Vector,
    lat: Vector,
    input: TireInput,
}

/// A wheel's ray-cast contact with the terrain.
#[derive(Debug, Clone, Copy)]
struct Contact {
    point: Vector,
    normal: Vector,
    compression_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::{build_heightfield, Terrain};

    /// The one-triangle cache gives the same hits as the full heightfield cast for a
    /// wheel rolling along the road (cache hits and misses alike).
    #[test]
    fn cached_cast_matches_full_cast() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/undulating.toml");
        let terrain = Terrain::load(&path).unwrap();
        let (ground, _) = build_heightfield(&terrain, -20.0, 400.0);
        let mut cache = None;
        let mut hits = 0;
        let mut exact_matches = 0;
        for k in 0..20_000 {
            let x = 0.013 * k as f64;
            let tilt = 0.05 * (0.001 * k as f64).sin();
            let dir = Vector::new(tilt.sin(), 0.0, -tilt.cos());
            let ray = Ray::new(Vector::new(x, 0.65, terrain.height_m(x, 0.0) + 0.35), dir);
            let had_cache = cache.is_some();
            let fast = cast_on_ground_cached(&ground, &ray, 0.6, &mut cache).expect("hits");
            let full = cast_on_ground(&ground, &ray, 0.6).expect("hits");
            hits += usize::from(had_cache);
            // On a cell edge the full cast may take its 0.2 um nudge onto the triangle
            // next door: the same point to within the nudge times the slope, and a
            // normal within the two triangles' difference (curvature 0.0087/m x 0.35 m).
            let exact = (fast.time_of_impact - full.time_of_impact).abs() < 1e-12
                && (fast.normal - full.normal).length() < 1e-12;
            exact_matches += usize::from(exact);
            assert!((fast.time_of_impact - full.time_of_impact).abs() < 1e-6, "k = {k}");
            assert!((fast.normal - full.normal).length() < 5e-3, "k = {k}");
        }
        assert!(hits > 19_000, "the cache is used");
        assert!(exact_matches > 19_900, "{exact_matches} of 20000 identical");
    }

    /// A suspension ray always finds the ground, even one running exactly along a
    /// heightfield cell edge (y = 0 and y = +-0.6 m lie on row lines here), and its hit
    /// lies on the analytic road.
    #[test]
    fn suspension_ray_always_finds_the_ground() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/undulating.toml");
        let terrain = Terrain::load(&path).unwrap();
        let (ground, _) = build_heightfield(&terrain, -20.0, 400.0);
        for k in 0..2000 {
            let x = 0.173 * k as f64;
            let tilt = 0.2 * ((k % 7) as f64 - 3.0) / 3.0;
            let dir = Vector::new(tilt.sin(), 0.0, -tilt.cos());
            let origin = Vector::new(x, 0.3 * ((k % 5) as f64 - 2.0), terrain.height_m(x, 0.0) + 0.3);
            let ray = Ray::new(origin, dir);
            let hit = cast_on_ground(&ground, &ray, 0.6).unwrap_or_else(|| panic!("misses at k = {k}: {ray:?}"));
            let p = ray.point_at(hit.time_of_impact);
            assert!((p.z - terrain.height_m(p.x, p.y)).abs() < 1e-3, "k = {k}: {p:?}");
            assert!(hit.normal.z > 0.99, "k = {k}: {:?}", hit.normal);
        }
    }
}
