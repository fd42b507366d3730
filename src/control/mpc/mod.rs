//! A linear MPC on the speed, solved every control step as a QP: the approach the
//! paper abandoned for its cost, so that cost can be measured.
//!
//! Model over the horizon (step h, N steps): `v_{k+1} = v_k + h (F_k / M - d)`, with
//! `d = g sin(theta) + mu_r g cos(theta)` from the estimated grade held constant. Cost:
//! `sum_k q (v_k - r_k)^2 + q_T (v_N - r_N)^2 + rho F_k^2 + sigma (F_k - F_{k-1})^2`,
//! the reference `r_k` the planner's profile, `q_T` the terminal cost and `sigma` the
//! input-rate penalty (against the last applied force for `F_0`). Constraints: the
//! motor's and the brakes' force range at the current speed, and a force rate limit.
//! The first force goes through the same inversion as GA-SDC's.
//!
//! Two solvers behind [`HorizonSolver`]: [`condensed`] (the default, `solver =
//! "active-set"`: forces only, a warm-started primal active-set method) and [`sparse`]
//! (`solver = "clarabel"`: forces and speeds, Clarabel's interior-point method, the
//! reference the other is checked against).

pub mod condensed;
pub mod sparse;

use std::path::Path;

use serde::Deserialize;

use super::model::LongitudinalModel;
use super::{ControlOutput, Controller, ControllerRegistry, PreparedController};
use crate::config::{check, key, read_toml, Checker, ConfigError};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};
use crate::STANDARD_GRAVITY_MPS2;

/// Which method solves the horizon's QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolverKind {
    /// The condensed QP by a warm-started primal active-set method ([`condensed`]).
    #[default]
    ActiveSet,
    /// The sparse QP by Clarabel's interior-point method ([`sparse`]).
    Clarabel,
}

/// MPC tunables (`controllers/mpc.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcParams {
    /// Horizon length N, steps.
    pub horizon_steps: usize,
    /// Model step h, s.
    pub step_s: f64,
    /// Weight on the squared speed error, per (m/s)^2.
    pub speed_weight: f64,
    /// Terminal cost: extra weight on the last step's squared speed error, per (m/s)^2.
    #[serde(default)]
    pub terminal_weight: f64,
    /// Weight on the squared force, per kN^2.
    pub effort_weight: f64,
    /// Input-rate penalty: weight on the squared force change between steps, per kN^2.
    pub smoothness_weight: f64,
    /// Largest force change per second, N/s.
    pub force_rate_limit_n_per_s: f64,
    /// |F| below this coasts, N.
    pub coast_band_n: f64,
    /// Re-solve the QP every this many seconds, applying the solved force sequence in
    /// between (each force for its model step); absent: re-solve every control step.
    #[serde(default)]
    pub solve_period_s: Option<f64>,
    /// The QP solver.
    #[serde(default)]
    pub solver: QpSolverKind,
}

impl MpcParams {
    /// Loads and checks a parameter file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p: Self = read_toml(path)?;
        let c = Checker::new(path);
        check!(c, int_range, p.horizon_steps, 1, 200)?;
        check!(c, range_open_low, p.step_s, 0.0, 1.0, "s")?;
        check!(c, range_open_low, p.speed_weight, 0.0, 1e6, "")?;
        check!(c, range, p.terminal_weight, 0.0, 1e6, "")?;
        check!(c, range, p.effort_weight, 0.0, 1e6, "")?;
        check!(c, range, p.smoothness_weight, 0.0, 1e6, "")?;
        check!(c, range_open_low, p.force_rate_limit_n_per_s, 0.0, 1e7, "N/s")?;
        check!(c, range, p.coast_band_n, 0.0, 1000.0, "N")?;
        if let Some(period) = p.solve_period_s {
            c.range_open_low(
                key!(p.solve_period_s),
                period,
                0.0,
                p.step_s * p.horizon_steps as f64,
                "s (at most the horizon)",
            )?;
        }
        Ok(p)
    }

    /// The QP's weights for a car of this mass.
    pub fn weights(&self, mass_kg: f64) -> HorizonWeights {
        HorizonWeights {
            horizon_steps: self.horizon_steps,
            gain_mps_per_kn: self.step_s * KN / mass_kg,
            speed_weight: self.speed_weight,
            terminal_weight: self.terminal_weight,
            effort: self.effort_weight,
            smoothness: self.smoothness_weight,
        }
    }
}

/// The horizon QP's fixed data: what its Hessian and constraint matrix depend on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizonWeights {
    /// N.
    pub horizon_steps: usize,
    /// b: speed gained per model step per kN of force, m/s per kN.
    pub gain_mps_per_kn: f64,
    /// q, per (m/s)^2.
    pub speed_weight: f64,
    /// q_T, per (m/s)^2, on v_N.
    pub terminal_weight: f64,
    /// rho, per kN^2.
    pub effort: f64,
    /// sigma, per kN^2.
    pub smoothness: f64,
}

impl HorizonWeights {
    /// The weight on the squared speed error at step `k` (1..=N).
    pub fn speed_weight_at(&self, k: usize) -> f64 {
        if k == self.horizon_steps {
            self.speed_weight + self.terminal_weight
        } else {
            self.speed_weight
        }
    }
}

/// One solve's data (forces in kN).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizonProblem<'a> {
    /// v_0, the measured speed, m/s.
    pub speed_mps: f64,
    /// h d: the speed lost per model step to grade and rolling resistance, m/s.
    pub loss_per_step_mps: f64,
    /// r_1..r_N, m/s.
    pub reference_mps: &'a [f64],
    /// Smallest force (the brakes' largest, negative), kN.
    pub force_min_kn: f64,
    /// Largest force (the motor's at this speed), kN.
    pub force_max_kn: f64,
    /// Largest force change per model step, kN.
    pub rate_kn: f64,
    /// The force applied last, kN.
    pub last_force_kn: f64,
}

/// A method that solves the horizon QP.
pub trait HorizonSolver: std::fmt::Debug + Send {
    /// Solves `problem` into `forces_kn` (F_0..F_{N-1}); false if it found no optimum.
    fn solve(&mut self, problem: &HorizonProblem<'_>, forces_kn: &mut Vec<f64>) -> bool;
}

/// Builds the solver `kind` for these weights; `None` if the QP cannot be set up.
pub fn horizon_solver(kind: QpSolverKind, weights: HorizonWeights) -> Option<Box<dyn HorizonSolver>> {
    Some(match kind {
        QpSolverKind::ActiveSet => Box::new(condensed::CondensedQp::new(weights)?),
        QpSolverKind::Clarabel => Box::new(sparse::SparseQp::new(weights, sparse::QP_TOLERANCE)?),
    })
}

/// Forces in the QP are in kN, for conditioning.
const KN: f64 = 1000.0;

/// The MPC controller.
#[derive(Debug)]
pub struct Mpc {
    params: MpcParams,
    model: LongitudinalModel,
    clock: PlanClock,
    last_force_n: f64,
    qp: Option<Box<dyn HorizonSolver>>,
    /// The reference r_1..r_N of the current solve, m/s.
    reference_mps: Vec<f64>,
    /// The last solve's forces F_0..F_{N-1}, kN (empty before the first solve).
    planned_forces_kn: Vec<f64>,
    /// Time since the last solve, s.
    since_solve_s: f64,
    /// Solves that did not reach optimality (the last good force is kept).
    pub failed_solves: u64,
    /// QP solves made.
    pub solves: u64,
}

impl Mpc {
    /// An MPC with these tunables and this model of the car.
    pub fn new(params: MpcParams, model: LongitudinalModel) -> Self {
        Self {
            params,
            model,
            clock: PlanClock::default(),
            last_force_n: 0.0,
            qp: None,
            reference_mps: Vec::new(),
            planned_forces_kn: Vec::new(),
            since_solve_s: 0.0,
            failed_solves: 0,
            solves: 0,
        }
    }

    /// The QP of this step, from the plan and the measurements.
    fn problem(&mut self, plan: &Plan, elapsed_s: f64, m: &Measurements) -> HorizonProblem<'_> {
        let p = &self.params;
        let h = p.step_s;
        let d = STANDARD_GRAVITY_MPS2 * m.grade_rad.sin()
            + self.model.rolling_resistance * STANDARD_GRAVITY_MPS2 * m.grade_rad.cos();
        self.reference_mps.clear();
        self.reference_mps
            .extend((1..=p.horizon_steps).map(|k| plan.profile_mps(elapsed_s + h * k as f64)));
        HorizonProblem {
            speed_mps: m.speed_mps,
            loss_per_step_mps: h * d,
            reference_mps: &self.reference_mps,
            force_min_kn: -self.model.max_brake_force_n(m.speed_mps) / KN,
            force_max_kn: self.model.max_drive_force_n(m.speed_mps) / KN,
            rate_kn: p.force_rate_limit_n_per_s * h / KN,
            last_force_kn: self.last_force_n / KN,
        }
    }

    /// Solves the horizon's QP into `planned_forces_kn`; returns the first force, N.
    fn solve(&mut self, plan: &Plan, elapsed_s: f64, m: &Measurements) -> Option<f64> {
        if self.qp.is_none() {
            self.qp = horizon_solver(self.params.solver, self.params.weights(self.model.mass_kg));
        }
        let mut qp = self.qp.take()?;
        let mut forces = std::mem::take(&mut self.planned_forces_kn);
        let solved = qp.solve(&self.problem(plan, elapsed_s, m), &mut forces);
        self.qp = Some(qp);
        self.solves += 1;
        if solved {
            self.planned_forces_kn = forces;
            self.planned_forces_kn.first().map(|f| f * KN)
        } else {
            None
        }
    }
}

/// Registers `mpc`, with its tunables from `controllers/mpc.toml`.
pub fn register(registry: &mut ControllerRegistry) {
    registry.register(
        "mpc",
        "a linear MPC solved as a QP every step (active set; Clarabel on request)",
        |ctx| {
            let path = ctx.settings_file("mpc.toml");
            let params = MpcParams::load(&path)?;
            Ok(PreparedController::new(vec![path], move |model| {
                Box::new(Mpc::new(params.clone(), model))
            }))
        },
    );
}

impl Controller for Mpc {
    fn name(&self) -> &'static str {
        "mpc"
    }

    fn reset(&mut self) {
        *self = Self::new(self.params.clone(), self.model.clone());
    }

    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }

    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let Some((plan, elapsed_s)) = self.clock.tick(dt_s) else {
            return ControlOutput::coast();
        };
        self.since_solve_s += dt_s;
        let due = match self.params.solve_period_s {
            None => true,
            Some(period) => self.planned_forces_kn.is_empty() || self.since_solve_s + 1e-9 >= period,
        };
        let force = if due {
            self.since_solve_s = 0.0;
            match self.solve(&plan, elapsed_s, m) {
                Some(f) => f,
                None => {
                    // Hold the last good force, within what the motor and brakes can
                    // do now (a held force outside the range would keep the next
                    // horizon infeasible).
                    self.failed_solves += 1;
                    self.planned_forces_kn.clear();
                    let lo = -self.model.max_brake_force_n(m.speed_mps);
                    let hi = self.model.max_drive_force_n(m.speed_mps);
                    if self.last_force_n.is_finite() && lo <= hi {
                        self.last_force_n.clamp(lo, hi)
                    } else {
                        0.0
                    }
                }
            }
        } else {
            // Between solves: the solved sequence, each force for its model step.
            let k = ((self.since_solve_s + 1e-9) / self.params.step_s) as usize;
            self.planned_forces_kn[k.min(self.planned_forces_kn.len() - 1)] * KN
        };
        self.last_force_n = force;
        self.model
            .output_for_force(force, m.speed_mps, self.params.coast_band_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mpc(solve_period_s: Option<f64>) -> Mpc {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let vehicle = crate::platform::Platform::load(&root.join("vehicles/e2o.toml"))
            .unwrap()
            .vehicle;
        let mut params = MpcParams::load(&root.join("controllers/mpc.toml")).unwrap();
        params.solve_period_s = solve_period_s;
        Mpc::new(params, LongitudinalModel::from_vehicle(&vehicle))
    }

    /// Re-solved every control step by default; with `solve_period_s = 0.1` at 10 ms
    /// steps, once per 10 steps, applying the solved sequence in between, which starts
    /// with the force the every-step MPC applies at the same instant.
    #[test]
    fn solve_period_sets_how_often_the_qp_is_solved() {
        let plan = Plan {
            target_mps: 4.0,
            horizon_s: 2.0,
            issued_s: 0.0,
            reference_mps: 4.0,
        };
        let m = Measurements {
            speed_mps: 1.0,
            grade_rad: 0.05,
            ..Measurements::default()
        };
        let (mut every, mut periodic) = (mpc(None), mpc(Some(0.1)));
        every.on_plan(&plan, &m);
        periodic.on_plan(&plan, &m);
        let first = (every.step(&m, 0.01), periodic.step(&m, 0.01));
        assert_eq!(first.0, first.1);
        for _ in 1..100 {
            every.step(&m, 0.01);
            periodic.step(&m, 0.01);
        }
        assert_eq!((every.solves, periodic.solves), (100, 10));
        assert_eq!((every.failed_solves, periodic.failed_solves), (0, 0));
    }
}
