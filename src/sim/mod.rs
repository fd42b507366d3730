//! The simulation: a rapier rigid-body chassis on a heightfield terrain, with ray-cast
//! wheel contacts, suspension, wheel spin, tires, powertrain and brakes.
//!
//! [`Simulation::step`] is the only place time advances. Each step has two phases, as
//! in Chrono::Vehicle: first every subsystem reads the others' outputs from the start of
//! the step (contacts, loads, speeds), then every state advances by `dt` (actuators,
//! wheel spin, tire deflection, and the chassis through rapier).

mod state;
mod world_cache;

pub use state::{EnergyTotals, VehicleState, WheelState};
pub use world_cache::{WorldCache, WorldCacheStats, WORLD_CACHE_CAPACITY};

use rapier3d::dynamics::RigidBodyVelocity;
use rapier3d::math::{Matrix, Pose, Real, Rotation, Vector};
use rapier3d::parry::query::{Ray, RayCast, RayIntersection};
use rapier3d::parry::shape::{HeightField, Triangle};
use rapier3d::prelude::{
    Collider, ColliderBuilder, ColliderHandle, MassProperties, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};

use std::sync::Arc;

use crate::terrain::{Road, SharedRoad, TerrainExtent, RUN_UP_M};
use crate::types::{EveryNthStep, PedalCommand};
use crate::vehicle::actuator::Actuator;
use crate::vehicle::electric::BatteryState;
use crate::vehicle::steering::{ackermann_angles_rad, SteeringActuator};
use crate::vehicle::tire::{SpinBound, SpinCoupling, TireForces, TireInput, TireState};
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
/// The run stops when the body comes within this of an end of the road, m.
const TERRAIN_END_MARGIN_M: f64 = 1.0;

/// The largest heightfield tile, in grid nodes: 2^22 nodes, 32 MiB of f64 heights plus
/// a byte a cell in parry. The road is built in tiles of at most this many nodes (but
/// never shorter than [`MIN_TILE_LENGTH_M`]); the simulation keeps one at a time and
/// builds the next around the car as it nears a tile's end, so memory stays bounded
/// whatever the run's duration. Every file the terrain ranges allow (cells of 0.05 m
/// and up, roads up to 50 m wide: at most 1,001 rows) fits a tile of 200 m.
pub const TILE_MAX_NODES: usize = 1 << 22;
/// The shortest heightfield tile, m.
pub const MIN_TILE_LENGTH_M: f64 = 200.0;
/// A new tile is built when the body comes within this of the current tile's end
/// (where the road goes on), m: less than the run-up behind the start, so a car that
/// starts by rolling back a little stays on its first tile.
const TILE_SWAP_MARGIN_M: f64 = 10.0;
/// A new tile starts this far behind the car (in its direction of travel), m.
const TILE_BEHIND_M: f64 = 50.0;

/// The window the chassis' acceleration is judged on for impacts, s: its mean over
/// 10 ms, what an accelerometer filtered to 100 Hz would read (one physics step's
/// velocity change is too short a window: a bump stop's spike lasts a few steps).
pub const IMPACT_WINDOW_S: f64 = 0.01;
/// A window's mean acceleration (gravity excluded) beyond this is an impact, reported
/// as a warning: 3 g, beyond what tires can give on a road (about 1 g) and what the
/// stock roads' curvature adds at speed (measured: at most 0.2 g over every stock road and
/// scenario), m/s^2.
pub const IMPACT_WARNING_MPS2: f64 = 3.0 * STANDARD_GRAVITY_MPS2;
/// A window's mean acceleration beyond this is a crash, which stops the run as a
/// physics failure: 8 g, m/s^2.
pub const IMPACT_FAILURE_MPS2: f64 = 8.0 * STANDARD_GRAVITY_MPS2;

/// The explicit wheel-spin update is stable while its stability number (see
/// `spin_stability_number`) is below 1; up to this fraction of that bound the step
/// takes it (as the default e2o at 1 kHz always does), past it the implicit update.
pub const EXPLICIT_SPIN_STABILITY_LIMIT: f64 = 0.75;
/// A wheel whose surface speed `|omega| R` passes this many times the car's design
/// speed (the faster of its motor's top-speed bound and the initial speed, plus 10 %)
/// has blown up ...
const WHEEL_SPIN_SPEED_FACTOR: f64 = 3.0;
/// ... or this surface speed, whichever is higher, m/s.
const MIN_WHEEL_SPIN_BOUND_MPS: f64 = 100.0;
/// Motor speed step of the central difference for the drive torque's slope, rad/s.
const MOTOR_SLOPE_STEP_RADPS: f64 = 1e-3;

/// Largest gain allowed around the loop the implicit wheel update's contact-speed
/// predictor closes through the chassis (see [`min_physics_rate_hz`]): the loop
/// `a' = -g (a - a_prev)` is stable for g < 0.5; this keeps a margin for the corner
/// loads' swings over the static load.
pub const MAX_TIRE_COUPLING_GAIN: f64 = 0.3;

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
    /// Road the run may drive ahead of the start station, m: the first heightfield
    /// tile covers it (and [`RUN_UP_M`] behind the start) when it fits
    /// `tile_max_nodes`; the road goes on past it in further tiles.
    pub road_ahead_m: f64,
    /// The largest heightfield tile, in grid nodes ([`TILE_MAX_NODES`]).
    pub tile_max_nodes: usize,
    /// Run rapier's whole pipeline every step, also while the chassis can touch
    /// nothing ([`Simulation::step`]); off by default, when those steps advance the
    /// body with the same update directly (2.5x cheaper, the same trajectory).
    pub pipeline_every_step: bool,
    /// Air density for the aerodynamic drag, kg/m^3 (default ISA sea level; the
    /// experiment sets the road's [`crate::terrain::Road::ambient`] or its override).
    pub air_density_kgpm3: f64,
}

impl SimConfig {
    /// Settings for a run of `duration_s`: enough road ahead for the vehicle at its
    /// speed bound (or the initial speed, if higher) plus 50 m.
    pub fn for_duration(vehicle: &VehicleParams, duration_s: f64, initial_speed_mps: f64) -> Self {
        let speed = design_speed_mps(vehicle, initial_speed_mps);
        Self {
            physics_rate_hz: DEFAULT_PHYSICS_RATE_HZ,
            initial_speed_mps,
            road_ahead_m: speed * duration_s + ROAD_EXTRA_M,
            tile_max_nodes: TILE_MAX_NODES,
            pipeline_every_step: false,
            air_density_kgpm3: AIR_DENSITY_KGPM3,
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
    /// The chassis' acceleration over an [`IMPACT_WINDOW_S`] window passed
    /// [`IMPACT_FAILURE_MPS2`]: the car crashed into the road.
    #[error("the car crashed: its acceleration reached {:.1} g over {:.0} ms at station {station_m:.1} m (the limit is {:.0} g)", accel_mps2 / STANDARD_GRAVITY_MPS2, IMPACT_WINDOW_S * 1e3, IMPACT_FAILURE_MPS2 / STANDARD_GRAVITY_MPS2)]
    Impact {
        /// The window's mean acceleration, m/s^2.
        accel_mps2: f64,
        /// Station of the centre of mass, m.
        station_m: f64,
    },
    /// The run was interrupted (Ctrl-C).
    #[error("interrupted")]
    Interrupted,
    /// A wheel spun faster than any speed the car can reach: the wheel-spin
    /// integration blew up.
    #[error("wheel {wheel} spins at {omega_radps:.0} rad/s, past the {bound_radps:.0} rad/s bound (surface speed {bound_mps:.0} m/s): the wheel-spin integration blew up")]
    WheelSpin {
        /// The wheel's name (`fl`, `fr`, `rl`, `rr`).
        wheel: &'static str,
        /// Its spin, rad/s.
        omega_radps: f64,
        /// The bound, rad/s.
        bound_radps: f64,
        /// The bound as a surface speed, m/s.
        bound_mps: f64,
    },
    /// The controller could not go on (its `Controller::failure`): e.g.
    /// an external controller's process exited, hung or answered garbage.
    #[error("{message}")]
    Controller {
        /// What the controller reported: the step, and what went wrong.
        message: String,
    },
    /// The battery's state of charge reached its minimum (`battery.min_soc`, default
    /// 0): the motor has nothing left to drive with, and the run ends (a range test's
    /// end, a failure of any other run).
    #[error("the battery is empty (state of charge {:.1} %, its minimum) after {:.3} km, at station {station_m:.1} m", 100.0 * min_soc, distance_m / 1000.0)]
    BatteryEmpty {
        /// The battery's minimum state of charge, fraction.
        min_soc: f64,
        /// Distance along the road from the start, m.
        distance_m: f64,
        /// Station of the centre of mass, m.
        station_m: f64,
    },
    /// The car reached an end of the road.
    #[error("the car left the terrain at station {x_m:.1} m (the road covers {x_min_m:.1} to {x_max_m:.1} m)")]
    OffTerrain {
        /// Station of the centre of mass, m.
        x_m: f64,
        /// First station of the road's heightfield, m.
        x_min_m: f64,
        /// Last station of the road's heightfield, m.
        x_max_m: f64,
    },
}

/// A run stopped by a physics failure (or an interrupt), with the sim time it happened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{} at t = {t_s:.3} s: {kind}", match kind { SimErrorKind::Interrupted => "stopped", SimErrorKind::Controller { .. } => "controller failure", SimErrorKind::BatteryEmpty { .. } => "battery empty", _ => "physics failure" })]
pub struct SimError {
    /// Sim time, s.
    pub t_s: f64,
    /// What happened.
    pub kind: SimErrorKind,
}

/// Per-wheel state carried between steps.
#[derive(Debug, Clone, Copy, Default)]
struct Wheel {
    /// The ground triangle the suspension ray hit last step.
    ground_triangle: Option<GroundTriangle>,
    omega_radps: f64,
    angle_rad: f64,
    compression_m: f64,
    last: WheelState,
}

/// The simulated vehicle on its terrain.
pub struct Simulation {
    vehicle: VehicleParams,
    /// The road, known only through [`Road`].
    terrain: SharedRoad,
    /// The stretch the current heightfield tile covers.
    extent: TerrainExtent,
    /// Whether the tile's low (high) end is the road's end: no tile lies beyond it.
    road_ends: (bool, bool),
    /// The stretch the run was sized for (the scene drawn in recordings).
    route: TerrainExtent,
    /// The longest tile, m; and the station of the first tile's first node, which
    /// every tile's grid is aligned to.
    tile_length_m: f64,
    grid_origin_m: f64,
    /// Tiles built so far, the first included.
    tiles_built: usize,
    world: PhysicsWorld,
    chassis: RigidBodyHandle,
    ground: ColliderHandle,
    body_collider: ColliderHandle,
    /// See [`SimConfig::pipeline_every_step`].
    pipeline_every_step: bool,
    /// Points on the underbody's outline (chassis frame) for the proximity gate.
    underbody_points_m: Vec<Vector>,
    dt_s: f64,
    /// Air density, kg/m^3.
    air_density_kgpm3: f64,
    step_index: u64,
    pedal: Actuator,
    brake: Actuator,
    steering: SteeringActuator,
    /// Each wheel's steer angle this step (the front ones' Ackermann angles), rad.
    steer_angles_rad: [f64; 4],
    wheels: [Wheel; 4],
    /// Each wheel's tire deflections, side by side as the four-tire evaluations take
    /// them (`TireState::forces_and_spin_bounds`, `TireState::advance_all`).
    tires: [TireState; 4],
    /// The step's corners, written by [`Simulation::load_corner`] (`None`: airborne)
    /// and read through the step in place.
    corners: [Option<Corner>; 4],
    /// The step's tire inputs, side by side for the four-tire evaluations (an airborne
    /// wheel's is [`AIRBORNE_TIRE`]); after the chassis step, the deflections' inputs.
    tire_inputs: [TireInput; 4],
    /// Each loaded patch's force on the chassis this step (the normal load and the tire
    /// forces), at its contact point, N.
    patch_forces_n: [Vector; 4],
    wheel_xy_m: [(f64, f64); 4],
    wheel_inertia_kgm2: [f64; 4],
    driven: [bool; 4],
    hardpoint_z_m: [f64; 4],
    motor_torque_nm: f64,
    motor_speed_radps: f64,
    /// The regen share of the step's brake demand: the motor's generating torque (N m,
    /// positive) and the fraction of the map's torque left to the friction brakes.
    regen_torque_nm: f64,
    friction_share: f64,
    /// The brake map's torque at each wheel for the step (at its spin at the step's
    /// start), N m: the regen's demand and, times `friction_share`, the friction
    /// brakes' capacity.
    brake_map_torques_nm: [f64; 4],
    battery: Option<BatteryState>,
    energy: EnergyTotals,
    /// The power at the wheels summed over the step's corners, W.
    step_wheel_power_w: f64,
    /// How much a driven wheel's drive torque falls per rad/s of its own spin (the
    /// motor's torque-speed slope through the gearbox and differential; never
    /// negative), N m s/rad.
    drive_damping_nmspr: f64,
    /// Past this spin (either way) a wheel has blown up, rad/s.
    wheel_spin_bound_radps: f64,
    prev_linvel: Vector,
    accel_world_mps2: Vector,
    /// The steps of an [`IMPACT_WINDOW_S`] window; the velocity at the window's start.
    impact_window: EveryNthStep,
    window_linvel: Vector,
    /// The last whole window's mean acceleration magnitude, and the run's largest, m/s^2.
    window_accel_mps2: f64,
    peak_window_accel_mps2: f64,
    /// Impacts so far: windows past [`IMPACT_WARNING_MPS2`] after one that was not.
    impacts: usize,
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
        Self::build(vehicle, terrain, config, None)
    }

    /// [`Simulation::with_road`], taking the first terrain tile from `cache` when it
    /// holds one built for `road_key` over the same span (and keeping the one built
    /// otherwise). `road_key` must name the road's geometry: roads of one key have the
    /// same heights (their friction may differ: the simulation reads it from
    /// `terrain`). The simulation is the same, bit for bit, as one from
    /// [`Simulation::with_road`]: its rapier world is new, around a clone of the
    /// cached collider.
    pub fn with_road_reusing(
        vehicle: VehicleParams,
        terrain: SharedRoad,
        config: &SimConfig,
        road_key: &str,
        cache: &mut WorldCache,
    ) -> Self {
        Self::build(vehicle, terrain, config, Some((road_key, cache)))
    }

    fn build(
        vehicle: VehicleParams,
        terrain: SharedRoad,
        config: &SimConfig,
        cache: Option<(&str, &mut WorldCache)>,
    ) -> Self {
        let s0 = terrain.start_station_m();
        let cell = terrain.cell_size_m();
        let rows = (terrain.road_width_m() / cell).ceil().max(1.0) + 1.0;
        let tile_columns = (config.tile_max_nodes as f64 / rows).floor();
        let tile_length_m = ((tile_columns - 1.0) * cell).max(MIN_TILE_LENGTH_M);
        // Every tile's nodes lie on one grid, from the run-up's start in whole cells.
        let grid_origin_m = s0 - RUN_UP_M;
        // Rolling backwards, the run may drive as far behind the start as ahead.
        let behind_m = RUN_UP_M
            + if config.initial_speed_mps < 0.0 {
                (config.road_ahead_m / cell).ceil() * cell
            } else {
                0.0
            };
        let mut route = (s0 - behind_m, s0 + config.road_ahead_m);
        if let Some((d0, d1)) = terrain.domain_m() {
            route = (route.0.max(d0), route.1.min(d1));
        }
        let route = TerrainExtent {
            x_min_m: route.0,
            x_max_m: route.1,
        };
        // The first tile: the whole route when it fits; else a tile from the run-up on
        // (or around the start, rolling backwards).
        let route_fits = route.x_max_m - route.x_min_m <= tile_length_m;
        let first = if route_fits {
            (s0 - behind_m, s0 + config.road_ahead_m)
        } else if config.initial_speed_mps < 0.0 {
            (s0 - 0.5 * tile_length_m, s0 + 0.5 * tile_length_m)
        } else {
            (s0 - RUN_UP_M, s0 - RUN_UP_M + tile_length_m)
        };
        let (span, road_ends) = tile_span(&*terrain, grid_origin_m, first);
        let (ground_collider, extent) = match cache {
            Some((key, cache)) => cache.collider(key, &*terrain, span),
            None => terrain.collider(span.0, span.1),
        };
        let route = if route_fits { extent } else { route };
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
        let wheel_spin_bound_mps = (WHEEL_SPIN_SPEED_FACTOR * design_speed_mps(&vehicle, config.initial_speed_mps))
            .max(MIN_WHEEL_SPIN_BOUND_MPS);
        let wheel_spin_bound_radps = wheel_spin_bound_mps / vehicle.wheel.radius_m;
        let pedal = Actuator::new(&vehicle.actuators.pedal, dt_s);
        let brake = Actuator::new(&vehicle.actuators.brake, dt_s);
        let steering = SteeringActuator::new(&vehicle.steering, dt_s);
        let battery = vehicle.battery.as_ref().map(BatteryState::new);
        let mut sim = Self {
            wheel_xy_m: vehicle.wheel_xy_m(),
            wheel_inertia_kgm2: std::array::from_fn(|i| vehicle.effective_wheel_inertia_kgm2(i)),
            driven: std::array::from_fn(|i| vehicle.is_driven(i)),
            hardpoint_z_m: vehicle.hardpoint_z_m(),
            vehicle,
            grid_origin_m,
            terrain,
            extent,
            road_ends,
            route,
            tile_length_m,
            tiles_built: 1,
            world,
            chassis,
            ground,
            body_collider,
            pipeline_every_step: config.pipeline_every_step,
            underbody_points_m,
            dt_s,
            air_density_kgpm3: config.air_density_kgpm3,
            step_index: 0,
            pedal,
            brake,
            steering,
            steer_angles_rad: [0.0; 4],
            wheels: [Wheel {
                omega_radps: omega0,
                ..Wheel::default()
            }; 4],
            tires: [TireState::default(); 4],
            corners: [None; 4],
            tire_inputs: [AIRBORNE_TIRE; 4],
            patch_forces_n: [Vector::ZERO; 4],
            motor_torque_nm: 0.0,
            motor_speed_radps: 0.0,
            regen_torque_nm: 0.0,
            friction_share: 1.0,
            brake_map_torques_nm: [0.0; 4],
            battery,
            energy: EnergyTotals::default(),
            step_wheel_power_w: 0.0,
            drive_damping_nmspr: 0.0,
            wheel_spin_bound_radps,
            prev_linvel: forward * config.initial_speed_mps,
            accel_world_mps2: Vector::ZERO,
            impact_window: EveryNthStep::new((IMPACT_WINDOW_S / dt_s).round() as u64),
            window_linvel: forward * config.initial_speed_mps,
            window_accel_mps2: 0.0,
            peak_window_accel_mps2: 0.0,
            impacts: 0,
        };
        let contacts = sim.contacts();
        for (wheel, contact) in sim.wheels.iter_mut().zip(contacts) {
            wheel.compression_m = contact.map_or(0.0, |c| c.compression_m);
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

    /// The stretch of road the current heightfield tile covers.
    pub fn extent(&self) -> TerrainExtent {
        self.extent
    }

    /// The stretch of road the run was sized for: from the run-up behind the start
    /// (farther when rolling backwards) to [`SimConfig::road_ahead_m`] ahead, within
    /// the road's domain. Recordings draw it.
    pub fn route(&self) -> TerrainExtent {
        self.route
    }

    /// How many heightfield tiles the run has built, the first included.
    pub fn tiles_built(&self) -> usize {
        self.tiles_built
    }

    /// Builds the heightfield tile the car drives on next: from [`TILE_BEHIND_M`]
    /// behind the car (in its direction of travel, `forward`) to a tile length
    /// ahead, on the first tile's grid (the same nodes, so the same surface).
    fn build_tile_around(&mut self, station_m: f64, forward: bool) {
        let lo = if forward {
            station_m - TILE_BEHIND_M
        } else {
            station_m + TILE_BEHIND_M - self.tile_length_m
        };
        let (span, road_ends) = tile_span(&*self.terrain, self.grid_origin_m, (lo, lo + self.tile_length_m));
        let (collider, extent) = self.terrain.collider(span.0, span.1);
        let ground = &mut self.world.colliders[self.ground];
        ground.set_shape(collider.shared_shape().clone());
        ground.set_position(*collider.position());
        self.extent = extent;
        self.road_ends = road_ends;
        self.tiles_built += 1;
        // The cached triangles are in the old tile's frame.
        for wheel in &mut self.wheels {
            wheel.ground_triangle = None;
        }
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

    /// Advances the simulation by one physics step under `command`.
    pub fn step(&mut self, command: &PedalCommand) -> Result<(), SimError> {
        // Phase 1: read. The chassis' frame and the contacts at the start of the step.
        let chassis = self.chassis_frame();
        let contacts = self.contacts_along(&chassis.axes, chassis.origin);

        // Phase 2: advance.
        let drive_torque_per_wheel_nm = self.advance_powertrain(command);
        self.advance_steering(command);
        self.advance_corners(&contacts, drive_torque_per_wheel_nm, &chassis);
        self.apply_chassis_forces();
        self.advance_chassis();
        self.account_energy();

        // Post-step updates.
        self.advance_tire_deflections();
        self.update_acceleration();
        self.check()
    }

    /// The step's read phase alone: the four suspension rays cast at the current
    /// chassis pose (with their triangle caches, as [`Simulation::step`] casts them);
    /// each wheel's compression, m (`None`: airborne). Time does not advance. For
    /// benchmarks of the contact query (benches/step.rs).
    pub fn probe_wheel_contacts(&mut self) -> [Option<f64>; 4] {
        self.contacts().map(|c| c.map(|c| c.compression_m))
    }

    /// The step's powertrain stage alone: the pedal and brake actuators advance under
    /// `command` and the motor's speed and torque are set, as at the start of
    /// [`Simulation::step`]; returns the drive torque at each driven wheel, N m. Time
    /// does not advance and the chassis does not move. For benchmarks (benches/step.rs).
    pub fn advance_powertrain_alone(&mut self, command: &PedalCommand) -> f64 {
        self.advance_powertrain(command)
    }

    /// The four wheels' ray-cast contacts at the current chassis pose.
    fn contacts(&mut self) -> [Option<Contact>; 4] {
        let world_from_chassis = self.world_from_chassis();
        self.contacts_along(
            &Matrix::from_quat(world_from_chassis.rotation),
            world_from_chassis.translation,
        )
    }

    /// [`Simulation::contacts`], given the chassis' rotation as a matrix (`axes`, its
    /// columns the chassis' axes in the world: the rays run down the third) and its
    /// origin in the world (`chassis_origin`).
    fn contacts_along(&mut self, axes: &Matrix, chassis_origin: Vector) -> [Option<Contact>; 4] {
        // The ground collider and its frame, looked up once for the four rays.
        let ground = &self.world.colliders[self.ground];
        let world_from_ground = ground.position();
        // The rotations as matrices, once a step: a matrix turns a vector in 15
        // operations, a quaternion in about 40.
        let ground_from_world_rotation = Matrix::from_quat(world_from_ground.rotation.inverse());
        let ground_origin = world_from_ground.translation;
        let down = -axes.z_axis;
        let local_down = ground_from_world_rotation * down;
        let reach = self.vehicle.suspension.free_length_m + self.vehicle.wheel.radius_m;
        // Wheel `i`'s ray-cast contact.
        let mut contact = |i: usize| {
            let (x, y) = self.wheel_xy_m[i];
            let hardpoint = *axes * Vector::new(x, y, self.hardpoint_z_m[i]) + chassis_origin;
            let ray = Ray::new(hardpoint, down);
            // As `ray.inverse_transform_by(ground.position())`, the direction turned once.
            let local = Ray::new(ground_from_world_rotation * (hardpoint - ground_origin), local_down);
            let wheel = &mut self.wheels[i];
            let hit = cast_on_ground_cached(
                ground,
                &ray,
                &local,
                reach,
                reach - wheel.compression_m,
                &mut wheel.ground_triangle,
            )?;
            Some(Contact {
                point: ray.point_at(hit.time_of_impact),
                normal: hit.normal,
                compression_m: reach - hit.time_of_impact,
            })
        };
        [contact(0), contact(1), contact(2), contact(3)]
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
        let omega_m = self.motor_speed_radps;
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
        self.regen_torque_nm = 0.0;
        self.friction_share = 1.0;
        // The map's torque at each wheel, once a step (the corners take it too).
        self.brake_map_torques_nm = v
            .brake
            .wheel_torques_nm(self.wheels.map(|w| w.omega_radps), self.brake.position);
        let mut regen_axle_nm = 0.0;
        if let (Some(r), true) = (&v.regen, self.brake.position > 0.0) {
            let demand_nm: f64 = self.brake_map_torques_nm.iter().sum();
            let wheel_speed_mps = mean_driven_omega * v.wheel.radius_m;
            let mut shaft_limit_nm = r.limit_nm(omega_m, wheel_speed_mps);
            if omega_m > 0.0 {
                shaft_limit_nm = shaft_limit_nm.min(charge_limit_w / omega_m);
            }
            let axle_limit_nm = shaft_limit_nm * v.driveline.gear_ratio / v.driveline.efficiency;
            if demand_nm > 0.0 && axle_limit_nm > 0.0 {
                regen_axle_nm = demand_nm.min(axle_limit_nm);
                self.regen_torque_nm = regen_axle_nm * v.driveline.efficiency / v.driveline.gear_ratio;
                self.friction_share = 1.0 - regen_axle_nm / demand_nm;
            }
        }
        self.motor_torque_nm = drive_nm - self.regen_torque_nm;
        self.step_wheel_power_w = 0.0;
        // The drive torque's slope over one driven wheel's spin: the motor turns at the
        // driven wheels' mean, so a wheel moves it by gear_ratio / driven_count.
        let axle_at = |speed: f64| {
            v.driveline
                .axle_torque_nm(v.motor_torque_nm(self.pedal.position, speed))
        };
        let axle_slope = (axle_at(self.motor_speed_radps + MOTOR_SLOPE_STEP_RADPS)
            - axle_at(self.motor_speed_radps - MOTOR_SLOPE_STEP_RADPS))
            / (2.0 * MOTOR_SLOPE_STEP_RADPS);
        self.drive_damping_nmspr = (-axle_slope * v.driveline.gear_ratio / (driven_count * driven_count)).max(0.0);
        // Drive and regen reach the axle each through the driveline's efficiency its own
        // way (they overlap while one pedal releases as the other applies).
        (v.driveline.axle_torque_nm(drive_nm) - regen_axle_nm) / driven_count
    }

    /// Advances the steering actuator under `command` and sets the front wheels'
    /// Ackermann angles (the rear wheels do not steer).
    fn advance_steering(&mut self, command: &PedalCommand) {
        let p = &self.vehicle.steering;
        self.steering.advance(p, command.steer_rad, self.dt_s);
        let ch = &self.vehicle.chassis;
        let (left, right) = ackermann_angles_rad(
            self.steering.angle_rad(),
            ch.wheelbase_m,
            ch.track_m,
            p.ackermann_fraction,
        );
        self.steer_angles_rad = [left, right, 0.0, 0.0];
    }

    /// Adds the step's energies: at the wheels, at the shaft, at the battery (whose
    /// charge it advances).
    fn account_energy(&mut self) {
        let dt = self.dt_s;
        let e = &mut self.energy;
        e.wheel_net_j += self.step_wheel_power_w * dt;
        e.wheel_positive_j += self.step_wheel_power_w.max(0.0) * dt;
        let shaft_w = self.motor_torque_nm * self.motor_speed_radps;
        if shaft_w >= 0.0 {
            e.shaft_motoring_j += shaft_w * dt;
        } else {
            e.shaft_regen_j -= shaft_w * dt;
        }
        if let (Some(p), Some(b)) = (&self.vehicle.battery, &mut self.battery) {
            let eta = p.drive_efficiency();
            let dc_w = if shaft_w >= 0.0 { shaft_w / eta } else { shaft_w * eta } + p.auxiliary_power_w;
            let terminal_w = b.advance(p, dc_w, dt);
            if terminal_w >= 0.0 {
                e.battery_discharge_j += terminal_w * dt;
            } else {
                e.battery_charge_j -= terminal_w * dt;
            }
        }
    }

    /// The chassis' axes and velocities at the start of the step.
    fn chassis_frame(&self) -> ChassisFrame {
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
    fn advance_corners(
        &mut self,
        contacts: &[Option<Contact>; 4],
        drive_torque_per_wheel_nm: f64,
        chassis: &ChassisFrame,
    ) {
        // The four contact frames' headings first: their normalisations (a square root
        // and a division each) are independent, so they overlap.
        let mut longs = [Vector::ZERO; 4];
        for (i, (contact, long)) in contacts.iter().zip(&mut longs).enumerate() {
            if let Some(contact) = contact {
                *long = self.contact_heading(i, contact, chassis);
            }
        }
        for (i, (contact, long)) in contacts.iter().zip(longs).enumerate() {
            self.load_corner(i, *contact, long, drive_torque_per_wheel_nm, chassis);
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
    fn load_corner(
        &mut self,
        i: usize,
        contact: Option<Contact>,
        long: Vector,
        drive_torque_per_wheel_nm: f64,
        chassis: &ChassisFrame,
    ) {
        let dt = self.dt_s;
        let v = &self.vehicle;
        let wheel = &mut self.wheels[i];
        let j = self.wheel_inertia_kgm2[i];
        let (drive, drive_damping) = if self.driven[i] {
            (drive_torque_per_wheel_nm, self.drive_damping_nmspr)
        } else {
            (0.0, 0.0)
        };
        let brake_capacity = self.friction_share * self.brake_map_torques_nm[i];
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
            let contact_speed_change_mps = dt * self.accel_world_mps2.dot(long);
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

    /// Sets the forces on the chassis for the step: every loaded patch's force at its
    /// contact point and the aerodynamic drag at the centre of mass (rapier keeps user
    /// forces and torques until cleared: both are cleared first).
    fn apply_chassis_forces(&mut self) {
        let ch = &self.vehicle.chassis;
        let body = &mut self.world.bodies[self.chassis];
        body.reset_forces(false);
        body.reset_torques(false);
        for (corner, &force) in self.corners.iter().zip(&self.patch_forces_n) {
            if let Some(corner) = corner {
                if force != Vector::ZERO {
                    body.add_force_at_point(force, corner.contact.point, true);
                }
            }
        }
        let velocity = body.linvel();
        let drag =
            -0.5 * self.air_density_kgpm3 * ch.drag_coefficient * ch.frontal_area_m2 * velocity.length() * velocity;
        body.add_force(drag, true);
        self.energy.aero_j -= drag.dot(velocity) * self.dt_s;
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
    fn advance_tire_deflections(&mut self) {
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

    /// The chassis acceleration over the step, from the change in its velocity.
    fn update_acceleration(&mut self) {
        let linvel = self.world.bodies[self.chassis].linvel();
        self.accel_world_mps2 = (linvel - self.prev_linvel) / self.dt_s;
        self.prev_linvel = linvel;
        if self.impact_window.tick() {
            let window_s = self.impact_window.every() as f64 * self.dt_s;
            let accel_mps2 = (linvel - self.window_linvel).length() / window_s;
            if accel_mps2 > IMPACT_WARNING_MPS2 && self.window_accel_mps2 <= IMPACT_WARNING_MPS2 {
                self.impacts += 1;
            }
            self.window_accel_mps2 = accel_mps2;
            self.peak_window_accel_mps2 = self.peak_window_accel_mps2.max(self.window_accel_mps2);
            self.window_linvel = linvel;
        }
    }

    /// The largest mean acceleration of the chassis over any [`IMPACT_WINDOW_S`]
    /// window so far (gravity excluded), m/s^2.
    pub fn peak_window_accel_mps2(&self) -> f64 {
        self.peak_window_accel_mps2
    }

    /// Impacts so far: windows whose mean acceleration passed [`IMPACT_WARNING_MPS2`]
    /// after one that had not.
    pub fn impacts(&self) -> usize {
        self.impacts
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

    fn check(&mut self) -> Result<(), SimError> {
        let body = &self.world.bodies[self.chassis];
        let p = body.translation();
        let vel = body.linvel();
        let t_s = self.time_s();
        let fail = |kind| Err(SimError { t_s, kind });
        if !(p.is_finite() && vel.is_finite() && self.wheels.iter().all(|w| w.omega_radps.is_finite())) {
            return fail(SimErrorKind::NonFinite {
                position: p.to_array(),
                velocity: vel.to_array(),
            });
        }
        let bound_radps = self.wheel_spin_bound_radps;
        if let Some(i) = self.wheels.iter().position(|w| w.omega_radps.abs() > bound_radps) {
            return fail(SimErrorKind::WheelSpin {
                wheel: crate::types::WHEEL_NAMES[i],
                omega_radps: self.wheels[i].omega_radps,
                bound_radps,
                bound_mps: bound_radps * self.vehicle.wheel.radius_m,
            });
        }
        // The chassis' z in the world, its vertical part alone: `1 - 2 (x^2 + y^2)` of
        // the unit quaternion.
        let q = body.rotation();
        let up_z = 1.0 - 2.0 * (q.x * q.x + q.y * q.y);
        if self.window_accel_mps2 > IMPACT_FAILURE_MPS2 {
            let (station_m, _) = self.terrain.road_coordinates_m(p.x, p.y);
            return fail(SimErrorKind::Impact {
                accel_mps2: self.window_accel_mps2,
                station_m,
            });
        }
        if up_z < MIN_UPRIGHT_COS {
            return fail(SimErrorKind::Flipped {
                tilt_deg: up_z.clamp(-1.0, 1.0).acos().to_degrees(),
            });
        }
        let half = 0.5 * self.vehicle.chassis.body_length_m + TERRAIN_END_MARGIN_M;
        let (station_m, _) = self.terrain.road_coordinates_m(p.x, p.y);
        let min_soc = self.vehicle.battery.as_ref().map_or(0.0, |p| p.min_soc);
        if self.battery.is_some_and(|b| b.soc <= min_soc) {
            return fail(SimErrorKind::BatteryEmpty {
                min_soc,
                distance_m: station_m - self.terrain.start_station_m(),
                station_m,
            });
        }
        let near_low = station_m - half - TILE_SWAP_MARGIN_M < self.extent.x_min_m;
        let near_high = station_m + half + TILE_SWAP_MARGIN_M > self.extent.x_max_m;
        if (near_low && !self.road_ends.0) || (near_high && !self.road_ends.1) {
            self.build_tile_around(station_m, near_high);
        }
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
        let (station_m, lateral_m) = self.terrain.road_coordinates_m(p.x, p.y);
        let tangent = self.terrain.tangent(station_m);
        let grade_rad = self.terrain.surface_grade_rad(station_m, self.extent);
        let forward = world_from_chassis.rotation * Vector::X;
        VehicleState {
            t_s: self.time_s(),
            world_from_chassis,
            linvel_world_mps: body.linvel(),
            angvel_world_radps: body.angvel(),
            accel_world_mps2: self.accel_world_mps2,
            window_accel_mps2: self.window_accel_mps2,
            x_m: station_m,
            lateral_m,
            z_m: p.z,
            v_mps: body.linvel().dot(tangent),
            a_mps2: self.accel_world_mps2.dot(tangent),
            pitch_rad: forward.z.clamp(-1.0, 1.0).asin(),
            grade_rad,
            pedal: self.pedal.position,
            brake: self.brake.position,
            steer_rad: self.steering.angle_rad(),
            motor_torque_nm: self.motor_torque_nm,
            motor_speed_radps: self.motor_speed_radps,
            wheels: self.wheels.map(|w| w.last),
            regen_torque_nm: self.regen_torque_nm,
            battery: self.battery,
            energy: self.energy,
        }
    }
}

/// The fastest the car may go on a run starting at `initial_speed_mps`: its speed bound
/// (or the initial speed, if higher) plus [`ROAD_SPEED_MARGIN`], m/s. The road is built
/// for it, and a wheel spinning far past it has blown up.
fn design_speed_mps(vehicle: &VehicleParams, initial_speed_mps: f64) -> f64 {
    vehicle.top_speed_bound_mps().max(initial_speed_mps.abs()) * ROAD_SPEED_MARGIN
}

/// The stations of a tile asked for over `[lo, hi]`: `lo` moved down onto the grid of
/// nodes `grid_origin_m + k cell` (or up to the first node within the road's domain),
/// and whether each end reaches the road's end (no tile lies beyond it).
fn tile_span(road: &(dyn Road + Send + Sync), grid_origin_m: f64, (lo, hi): (f64, f64)) -> ((f64, f64), (bool, bool)) {
    let cell = road.cell_size_m();
    let on_grid = |x: f64, round: fn(f64) -> f64| grid_origin_m + round((x - grid_origin_m) / cell) * cell;
    match road.domain_m() {
        None => ((on_grid(lo, f64::floor), hi), (false, false)),
        Some((d0, d1)) => {
            let lo_on_grid = if lo < d0 {
                on_grid(d0, f64::ceil)
            } else {
                on_grid(lo, f64::floor)
            };
            ((lo_on_grid.max(d0), hi), (lo <= d0, hi >= d1))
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

/// A ground triangle a suspension ray hit, in the ground collider's frame, with its
/// face normal as the hit gave it in that frame and in the world: a later hit on it
/// with the same (or the opposite) normal takes the world normal without turning it
/// again (the same bits: a rotation is odd in its vector).
#[derive(Debug, Clone, Copy)]
struct GroundTriangle {
    triangle: Triangle,
    local_normal: Vector,
    world_normal: Vector,
}

/// [`cast_on_ground`] with a one-triangle cache: the ray, given in the world (`ray`)
/// and in the collider's frame (`local`: `ray.inverse_transform_by` the collider's
/// pose, or the same to rounding), is first cast (parry's ray-triangle query, in the
/// collider's frame) against the triangle it hit last step; a near-vertical ray meets
/// a single-valued surface once, so a hit there is the hit. Otherwise, on a
/// heightfield, the cell under the ray (at `toi_guess` along it, the last step's hit) is
/// found by index and its two triangles cast ([`cast_on_cell`]): a hit inside that cell
/// is the one parry's whole-heightfield cast returns (bit for bit, given parry's own
/// `local`). Failing that, the whole collider is cast and the hit triangle cached: a
/// heightfield's from the cell under the hit, a triangle mesh's by the hit's sub-shape
/// id (other shapes cache nothing). About a quarter of the cost of a full cast when the
/// wheel stays on a triangle.
fn cast_on_ground_cached(
    ground: &Collider,
    ray: &Ray,
    local: &Ray,
    max_toi: f64,
    toi_guess: f64,
    cache: &mut Option<GroundTriangle>,
) -> Option<RayIntersection> {
    let world_from_ground = ground.position();
    // As parry's `cast_ray_and_get_normal` and `cast_on_ground`: the normal into the
    // world frame, facing the ray's origin.
    let face_origin = |mut hit: RayIntersection, world_normal: Vector| {
        hit.normal = if world_normal.dot(ray.dir) > 0.0 {
            -world_normal
        } else {
            world_normal
        };
        hit
    };
    if let Some(cached) = cache {
        if let Some(hit) = cached.triangle.cast_local_ray_and_get_normal(local, max_toi, true) {
            let world_normal = if hit.normal == cached.local_normal {
                cached.world_normal
            } else if hit.normal == -cached.local_normal {
                -cached.world_normal
            } else {
                world_from_ground.rotation * hit.normal
            };
            return Some(face_origin(hit, world_normal));
        }
    }
    let remember = |triangle: Triangle, local_normal: Vector| GroundTriangle {
        triangle,
        local_normal,
        world_normal: world_from_ground.rotation * local_normal,
    };
    let shape = ground.shape();
    if let Some(hf) = shape.as_heightfield() {
        if let Some((hit, triangle)) = cast_on_cell(hf, local, max_toi, toi_guess) {
            let entry = remember(triangle, hit.normal);
            *cache = Some(entry);
            return Some(face_origin(hit, entry.world_normal));
        }
    }
    let hit = cast_on_ground(ground, ray, max_toi)?;
    // The triangle with its face normal as the triangle query gives it.
    let hit_on = |t: Triangle| {
        t.cast_local_ray_and_get_normal(local, max_toi, true)
            .map(|h| remember(t, h.normal))
    };
    *cache = match shape.as_heightfield() {
        Some(hf) => {
            let point = local.point_at(hit.time_of_impact);
            hf.cell_at_point(point).and_then(|(i, j)| {
                let (a, b) = hf.triangles_at(i, j);
                [a, b].into_iter().flatten().find_map(hit_on)
            })
        }
        // A triangle mesh (a curved road's strip) names the triangle hit.
        None => shape.as_trimesh().and_then(|mesh| hit_on(mesh.triangle(hit.subshape))),
    };
    Some(hit)
}

/// A hit this close to a cell's side (in the heightfield's frame) is left to the
/// whole-heightfield cast, m.
const CELL_MARGIN_M: f64 = 1e-9;

/// The ray (in the heightfield's frame) cast on the two triangles of the one cell
/// under its point at `toi_guess`, found by index. Returns the hit and the triangle
/// to cache only when the hit lies inside that cell by [`CELL_MARGIN_M`]: then it is
/// what parry's heightfield cast returns (its walk along the ray tests the cells the
/// ray crosses, in order, with these same triangle queries, and a near-vertical ray
/// meets the single-valued surface once), and the triangle is the one
/// [`cast_on_ground_cached`]'s full-cast path caches (the cell's first triangle the ray
/// meets). Else `None`: the caller casts the whole heightfield.
fn cast_on_cell(hf: &HeightField, local: &Ray, max_toi: f64, toi_guess: f64) -> Option<(RayIntersection, Triangle)> {
    let (i, j) = hf.cell_at_point(local.point_at(toi_guess.clamp(0.0, max_toi)))?;
    let (a, b) = hf.triangles_at(i, j);
    let hit_a = a.and_then(|t| t.cast_local_ray_and_get_normal(local, max_toi, true));
    let hit_b = b.and_then(|t| t.cast_local_ray_and_get_normal(local, max_toi, true));
    // Within a cell, parry's heightfield cast takes the first triangle's hit only
    // when it is strictly nearer.
    let (hit, triangle) = match (hit_a, hit_b) {
        (Some(x), Some(y)) => (if x.time_of_impact < y.time_of_impact { x } else { y }, a?),
        (Some(x), None) => (x, a?),
        (None, Some(y)) => (y, b?),
        (None, None) => return None,
    };
    let p = local.point_at(hit.time_of_impact);
    let inside = p.x > hf.x_at(j) + CELL_MARGIN_M
        && p.x < hf.x_at(j + 1) - CELL_MARGIN_M
        && p.z > hf.z_at(i) + CELL_MARGIN_M
        && p.z < hf.z_at(i + 1) - CELL_MARGIN_M;
    inside.then_some((hit, triangle))
}

/// Lateral offset of the retry in [`cast_on_ground`], m.
const EDGE_NUDGE_M: f64 = 1e-7;

/// Spin update with Coulomb friction torques (brake, rolling resistance): the free
/// update under `torque_nm`, then up to `friction_nm` opposing the spin; a wheel that
/// the friction can stop within the step stops (and holds) instead of reversing.
/// Returns the new spin.
fn spin(omega_radps: f64, torque_nm: f64, friction_nm: f64, inertia_kgm2: f64, dt_s: f64) -> f64 {
    // One division for both torques.
    let dt_per_inertia = dt_s / inertia_kgm2;
    let free = omega_radps + torque_nm * dt_per_inertia;
    let friction_dw = friction_nm * dt_per_inertia;
    if free.abs() <= friction_dw {
        0.0
    } else {
        free - friction_dw * free.signum()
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

/// The wheel-spin update's stability number: the explicit update (the spin under the
/// torques at the step's start, then the patch deflection under the new spin) is
/// stable while this is below 1. For `J dw/dt = -b w - R K u`, `du/dt = R w - r u`
/// (`b`: the damping of the spin by the low-speed damper `R^2 c` and the motor's
/// slope, N m s/rad; `R^2 K`: the patch stiffness seen at the wheel, N m; the
/// relaxation `e = exp(-r dt)`, `phi = (1 - e) / r`) the step's map is stable iff
/// `(phi dt R^2 K / J + (1 + e) dt b / J) / (2 (1 + e)) < 1`; this bounds it from above
/// by `(response_bound_s dt R^2 K / J + dt b / J) / 2` (with `phi <= response_bound_s`).
fn spin_stability_number(
    dt_s: f64,
    inertia_kgm2: f64,
    damping_nmspr: f64,
    stiffness_nm: f64,
    response_bound_s: f64,
) -> f64 {
    0.5 * dt_s * (response_bound_s * stiffness_nm + damping_nmspr) / inertia_kgm2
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
    /// The chassis' rotation in the world, as a matrix: its columns are the chassis'
    /// axes ([`ChassisFrame::heading`], [`ChassisFrame::left`], [`ChassisFrame::up`]).
    axes: Matrix,
    /// The chassis' origin in the world.
    origin: Vector,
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
struct Corner {
    contact: Contact,
    long: Vector,
    lat: Vector,
    drive: f64,
    drive_damping: f64,
    brake_capacity: f64,
    steer_rad: f64,
}

/// The tire input of an airborne wheel in a four-tire evaluation: no load, so no force
/// (its result is not used).
const AIRBORNE_TIRE: TireInput = TireInput {
    omega_radps: 0.0,
    radius_m: 0.0,
    v_long_mps: 0.0,
    v_lat_mps: 0.0,
    fz_n: 0.0,
    friction_scale: 0.0,
    corner_mass_kg: 0.0,
};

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
            let local = ray.inverse_transform_by(ground.position());
            let fast = cast_on_ground_cached(&ground, &ray, &local, 0.6, 0.35, &mut cache).expect("hits");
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

    /// A wheel spinning past its bound (three times the car's design speed, at least
    /// 100 m/s at the rim) stops the run as a physics failure of its own, naming the
    /// wheel; the stock e2o's bound is 100 m/s / 0.27 m = 370 rad/s.
    #[test]
    fn a_wheel_spin_blow_up_is_a_physics_failure() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let vehicle = crate::platform::Platform::load(&root.join("vehicles/e2o.toml"))
            .unwrap()
            .vehicle;
        let terrain = Terrain::load(&root.join("terrains/flat.toml")).unwrap();
        let config = SimConfig::for_duration(&vehicle, 5.0, 0.0);
        let mut sim = Simulation::new(vehicle, terrain, &config);
        let coast = PedalCommand::pedals(0.0, 0.0);
        sim.step(&coast).expect("a car at rest steps");
        sim.wheels[2].omega_radps = 1e4;
        let error = sim.step(&coast).expect_err("a wheel at 1e4 rad/s has blown up");
        let SimErrorKind::WheelSpin { wheel, bound_radps, .. } = error.kind else {
            panic!("{error}");
        };
        assert_eq!(wheel, "rl");
        assert!((bound_radps - 100.0 / 0.27).abs() < 1e-9, "{bound_radps}");
        let message = error.to_string();
        assert!(
            message.starts_with("physics failure") && message.contains("wheel rl"),
            "{message}"
        );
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
