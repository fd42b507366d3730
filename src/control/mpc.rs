//! A linear MPC on the speed, solved every control step as a QP with Clarabel: the
//! approach the paper abandoned for its cost, so that cost can be measured.
//!
//! Model over the horizon (step h, N steps): `v_{k+1} = v_k + h (F_k / M - d)`, with
//! `d = g sin(theta) + mu_r g cos(theta)` from the estimated grade held constant.
//! Decision variables: the wheel forces `F_0..F_{N-1}` and the speeds `v_1..v_N` they
//! make (the sparse form: the model is a set of equality rows). Cost:
//! `sum_k q (v_k - r_k)^2 + rho F_k^2 + sigma (F_k - F_{k-1})^2`, the reference `r_k`
//! the planner's profile. Constraints: the motor's and the brakes' force range at the
//! current speed, and a force rate limit. The first force goes through the same
//! inversion as GA-SDC's.

use std::path::Path;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};
use serde::Deserialize;

use super::model::LongitudinalModel;
use super::{ControlOutput, Controller, ControllerRegistry, PreparedController};
use crate::config::{check, key, read_toml, Checker, ConfigError};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};
use crate::STANDARD_GRAVITY_MPS2;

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
    /// Weight on the squared force, per kN^2.
    pub effort_weight: f64,
    /// Weight on the squared force change between steps, per kN^2.
    pub smoothness_weight: f64,
    /// Largest force change per second, N/s.
    pub force_rate_limit_n_per_s: f64,
    /// |F| below this coasts, N.
    pub coast_band_n: f64,
    /// Re-solve the QP every this many seconds, applying the solved force sequence in
    /// between (each force for its model step); absent: re-solve every control step.
    #[serde(default)]
    pub solve_period_s: Option<f64>,
}

impl MpcParams {
    /// Loads and checks a parameter file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p: Self = read_toml(path)?;
        let c = Checker::new(path);
        check!(c, int_range, p.horizon_steps, 1, 200)?;
        check!(c, range_open_low, p.step_s, 0.0, 1.0, "s")?;
        check!(c, range_open_low, p.speed_weight, 0.0, 1e6, "")?;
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
}

/// The horizon's QP: the Hessian and the constraint matrix depend only on the tunables
/// and the model, so the solver is set up once; each step updates the linear term and
/// the bounds (Clarabel's data updates keep the KKT system's symbolic factorization).
struct Qp {
    solver: DefaultSolver<f64>,
    /// Linear term, updated each step.
    lin: Vec<f64>,
    /// Constraint bounds, updated each step.
    rhs: Vec<f64>,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp")
            .field("variables", &self.lin.len())
            .finish_non_exhaustive()
    }
}

/// Gap and feasibility tolerance of the QP (Clarabel's defaults are 1e-8): forces are
/// in kN, so 1e-6 is a milli-newton, far below what the pedals resolve.
const QP_TOLERANCE: f64 = 1e-6;

/// Forces in the QP are in kN, for conditioning.
const KN: f64 = 1000.0;

/// The MPC controller.
#[derive(Debug)]
pub struct Mpc {
    params: MpcParams,
    model: LongitudinalModel,
    clock: PlanClock,
    last_force_n: f64,
    qp: Option<Qp>,
    /// The last solve's forces F_0..F_{N-1}, N (empty before the first solve).
    planned_forces_n: Vec<f64>,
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
            planned_forces_n: Vec::new(),
            since_solve_s: 0.0,
            failed_solves: 0,
            solves: 0,
        }
    }

    /// Speed gain per kN of force per model step.
    fn gain(&self) -> f64 {
        self.params.step_s * KN / self.model.mass_kg
    }

    /// Sets up the QP in its sparse form: the variables are the forces `F_0..F_{N-1}`
    /// (kN) then the speeds `v_1..v_N`, tied by the model as equality rows, so the
    /// Hessian is tridiagonal and the KKT system banded (the condensed form, forces
    /// only, has a dense Hessian and costs several times more per solve). Rows: N
    /// equalities `v_{k+1} - v_k - b F_k = -h d` (with `v_0` the measured speed), then
    /// per step `F_i <= max`, `-F_i <= -min` and the two rate limits (against the last
    /// applied force for i = 0). The matrices are fixed; [`Mpc::solve`] updates the
    /// linear term and the right-hand sides.
    fn setup(&self) -> Option<Qp> {
        let p = &self.params;
        let n = p.horizon_steps;
        let b = self.gain();
        let speed = |k: usize| n + k - 1; // column of v_k, k = 1..N
                                          // Hessian, upper triangle: effort and smoothness on the forces, tracking on the speeds.
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let smooth = if i + 1 < n { 2.0 } else { 1.0 };
            pi.push(i);
            pj.push(i);
            pv.push(2.0 * p.effort_weight + 2.0 * p.smoothness_weight * smooth);
            if i + 1 < n && p.smoothness_weight != 0.0 {
                pi.push(i);
                pj.push(i + 1);
                pv.push(-2.0 * p.smoothness_weight);
            }
        }
        for k in 1..=n {
            pi.push(speed(k));
            pj.push(speed(k));
            pv.push(2.0 * p.speed_weight);
        }
        let hessian = CscMatrix::new_from_triplets(2 * n, 2 * n, pi, pj, pv);
        let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
        let mut row = 0;
        let mut push = |entries: &[(usize, f64)]| {
            for &(col, v) in entries {
                ai.push(row);
                aj.push(col);
                av.push(v);
            }
            row += 1;
        };
        for k in 1..=n {
            if k == 1 {
                push(&[(speed(1), 1.0), (0, -b)]);
            } else {
                push(&[(speed(k), 1.0), (speed(k - 1), -1.0), (k - 1, -b)]);
            }
        }
        for i in 0..n {
            push(&[(i, 1.0)]);
            push(&[(i, -1.0)]);
            if i == 0 {
                push(&[(0, 1.0)]);
                push(&[(0, -1.0)]);
            } else {
                push(&[(i, 1.0), (i - 1, -1.0)]);
                push(&[(i, -1.0), (i - 1, 1.0)]);
            }
        }
        let rows = row;
        let a = CscMatrix::new_from_triplets(rows, 2 * n, ai, aj, av);
        let lin = vec![0.0; 2 * n];
        let rhs = vec![1.0; rows];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .tol_gap_abs(QP_TOLERANCE)
            .tol_gap_rel(QP_TOLERANCE)
            .tol_feas(QP_TOLERANCE)
            .iterative_refinement_enable(false)
            .build()
            .ok()?;
        let cones = [ZeroConeT(n), NonnegativeConeT(rows - n)];
        let solver = DefaultSolver::new(&hessian, &lin, &a, &rhs, &cones, settings).ok()?;
        Some(Qp { solver, lin, rhs })
    }

    /// Solves the horizon's QP into `planned_forces_n`; returns the first force, N.
    fn solve(&mut self, plan: &Plan, elapsed_s: f64, m: &Measurements) -> Option<f64> {
        if self.qp.is_none() {
            self.qp = self.setup();
        }
        let p = &self.params;
        let n = p.horizon_steps;
        let h = p.step_s;
        let d = STANDARD_GRAVITY_MPS2 * m.grade_rad.sin()
            + self.model.rolling_resistance * STANDARD_GRAVITY_MPS2 * m.grade_rad.cos();
        let f_max = self.model.max_drive_force_n(m.speed_mps) / KN;
        let f_min = -self.model.max_brake_force_n(m.speed_mps) / KN;
        let rate = p.force_rate_limit_n_per_s * h / KN;
        let last_kn = self.last_force_n / KN;
        let qp = self.qp.as_mut()?;
        // Linear term: smoothness against the last applied force on F_0, and
        // -2 q r_k on v_k (the reference the planner's profile at step k).
        qp.lin[..n].fill(0.0);
        qp.lin[0] = -2.0 * p.smoothness_weight * last_kn;
        for k in 1..=n {
            qp.lin[n + k - 1] = -2.0 * p.speed_weight * plan.profile_mps(elapsed_s + h * k as f64);
        }
        // Model rows: v_1 - b F_0 = v_0 - h d, v_{k+1} - v_k - b F_k = -h d.
        qp.rhs[0] = m.speed_mps - h * d;
        qp.rhs[1..n].fill(-h * d);
        for i in 0..n {
            let r = &mut qp.rhs[n + 4 * i..n + 4 * i + 4];
            r[0] = f_max;
            r[1] = -f_min;
            if i == 0 {
                r[2] = rate + last_kn;
                r[3] = rate - last_kn;
            } else {
                r[2] = rate;
                r[3] = rate;
            }
        }
        self.solves += 1;
        qp.solver.update_q(&qp.lin).ok()?;
        qp.solver.update_b(&qp.rhs).ok()?;
        qp.solver.solve();
        match qp.solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                self.planned_forces_n.clear();
                self.planned_forces_n
                    .extend(qp.solver.solution.x[..n].iter().map(|f| f * KN));
                Some(self.planned_forces_n[0])
            }
            _ => None,
        }
    }
}

/// Registers `mpc`, with its tunables from `controllers/mpc.toml`.
pub fn register(registry: &mut ControllerRegistry) {
    registry.register("mpc", "a linear MPC solved as a QP every step", |ctx| {
        let path = ctx.data_dir.join("controllers/mpc.toml");
        let params = MpcParams::load(&path)?;
        Ok(PreparedController::new(vec![path], move |model| {
            Box::new(Mpc::new(params.clone(), model))
        }))
    });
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
            Some(period) => self.planned_forces_n.is_empty() || self.since_solve_s + 1e-9 >= period,
        };
        let force = if due {
            self.since_solve_s = 0.0;
            match self.solve(&plan, elapsed_s, m) {
                Some(f) => f,
                None => {
                    self.failed_solves += 1;
                    self.planned_forces_n.clear();
                    self.last_force_n
                }
            }
        } else {
            // Between solves: the solved sequence, each force for its model step.
            let k = ((self.since_solve_s + 1e-9) / self.params.step_s) as usize;
            self.planned_forces_n[k.min(self.planned_forces_n.len() - 1)]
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
