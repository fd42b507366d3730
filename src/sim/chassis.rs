//! The chassis: the forces on it for the step (the patches' and the aerodynamic
//! drag), and its advance, through rapier's pipeline while its collision box is near
//! the road (the proximity gate) and as a free body otherwise.

use rapier3d::math::{Rotation, Vector};

use super::Simulation;

/// Underbody clearance below which the body's collision box is live, m.
pub const PROXIMITY_MARGIN_M: f64 = 0.10;
/// Physics steps between proximity checks of the body's collision box.
const PROXIMITY_CHECK_STEPS: u64 = 20;
/// Stations along the underbody checked for proximity (each on both sides).
pub(super) const UNDERBODY_STATIONS: usize = 5;

/// rapier solver iterations per step (its default is 4).
pub(super) const SOLVER_ITERATIONS: usize = 1;
// rapier splits a step into `num_solver_iterations` substeps; `advance_free_body` makes
// the one-substep update.
const _: () = assert!(SOLVER_ITERATIONS == 1, "advance_free_body assumes one solver substep");

impl Simulation {
    /// Sets the forces on the chassis for the step: every loaded patch's force at its
    /// contact point and the aerodynamic drag at the centre of mass (rapier keeps user
    /// forces and torques until cleared: both are cleared first).
    pub(super) fn apply_chassis_forces(&mut self) {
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
    pub(super) fn advance_chassis(&mut self) {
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
}
