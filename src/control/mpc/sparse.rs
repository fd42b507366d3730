//! The horizon QP in its sparse form, solved by Clarabel's interior-point method: the
//! reference the active-set solver is checked against, and a `solver = "clarabel"`
//! choice in `controllers/mpc.toml`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};

use super::{HorizonProblem, HorizonSolver, HorizonWeights};

/// Gap and feasibility tolerance of the QP (Clarabel's defaults are 1e-8): forces are
/// in kN, so 1e-6 is a milli-newton, far below what the pedals resolve.
pub const QP_TOLERANCE: f64 = 1e-6;

/// The sparse form: the variables are the forces `F_0..F_{N-1}` (kN) then the speeds
/// `v_1..v_N`, tied by the model as equality rows, so the Hessian is tridiagonal and
/// the KKT system banded. Rows: N equalities `v_{k+1} - v_k - b F_k = -h d` (with
/// `v_0` the measured speed), then per step `F_i <= max`, `-F_i <= -min` and the two
/// rate limits (against the last applied force for i = 0). The matrices are fixed;
/// each solve updates the linear term and the right-hand sides (Clarabel's data
/// updates keep the KKT system's symbolic factorization).
pub struct SparseQp {
    n: usize,
    weights: HorizonWeights,
    solver: DefaultSolver<f64>,
    /// Linear term, updated each solve.
    lin: Vec<f64>,
    /// Constraint bounds, updated each solve.
    rhs: Vec<f64>,
}

impl std::fmt::Debug for SparseQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseQp")
            .field("variables", &self.lin.len())
            .finish_non_exhaustive()
    }
}

impl SparseQp {
    /// Sets the QP up for these weights, with this gap and feasibility tolerance;
    /// `None` if Clarabel refuses it.
    pub fn new(weights: HorizonWeights, tolerance: f64) -> Option<Self> {
        let w = &weights;
        let n = w.horizon_steps;
        let b = w.gain_mps_per_kn;
        let speed = |k: usize| n + k - 1; // column of v_k, k = 1..N
                                          // Hessian, upper triangle: effort and smoothness on the forces, tracking (and
                                          // the terminal cost on v_N) on the speeds.
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let smooth = if i + 1 < n { 2.0 } else { 1.0 };
            pi.push(i);
            pj.push(i);
            pv.push(2.0 * w.effort + 2.0 * w.smoothness * smooth);
            if i + 1 < n && w.smoothness != 0.0 {
                pi.push(i);
                pj.push(i + 1);
                pv.push(-2.0 * w.smoothness);
            }
        }
        for k in 1..=n {
            pi.push(speed(k));
            pj.push(speed(k));
            pv.push(2.0 * w.speed_weight_at(k));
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
            .tol_gap_abs(tolerance)
            .tol_gap_rel(tolerance)
            .tol_feas(tolerance)
            .iterative_refinement_enable(tolerance < QP_TOLERANCE)
            .build()
            .ok()?;
        let cones = [ZeroConeT(n), NonnegativeConeT(rows - n)];
        let solver = DefaultSolver::new(&hessian, &lin, &a, &rhs, &cones, settings).ok()?;
        Some(Self {
            n,
            weights,
            solver,
            lin,
            rhs,
        })
    }
}

impl HorizonSolver for SparseQp {
    fn solve(&mut self, p: &HorizonProblem<'_>, forces_kn: &mut Vec<f64>) -> bool {
        let n = self.n;
        let w = &self.weights;
        // Linear term: smoothness against the last applied force on F_0, and
        // -2 q_k r_k on v_k.
        self.lin[..n].fill(0.0);
        self.lin[0] = -2.0 * w.smoothness * p.last_force_kn;
        for k in 1..=n {
            self.lin[n + k - 1] = -2.0 * w.speed_weight_at(k) * p.reference_mps[k - 1];
        }
        // Model rows: v_1 - b F_0 = v_0 - h d, v_{k+1} - v_k - b F_k = -h d.
        self.rhs[0] = p.speed_mps - p.loss_per_step_mps;
        self.rhs[1..n].fill(-p.loss_per_step_mps);
        for i in 0..n {
            let r = &mut self.rhs[n + 4 * i..n + 4 * i + 4];
            r[0] = p.force_max_kn;
            r[1] = -p.force_min_kn;
            if i == 0 {
                r[2] = p.rate_kn + p.last_force_kn;
                r[3] = p.rate_kn - p.last_force_kn;
            } else {
                r[2] = p.rate_kn;
                r[3] = p.rate_kn;
            }
        }
        if self.solver.update_q(&self.lin).is_err() || self.solver.update_b(&self.rhs).is_err() {
            return false;
        }
        self.solver.solve();
        match self.solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                forces_kn.clear();
                forces_kn.extend_from_slice(&self.solver.solution.x[..n]);
                true
            }
            _ => false,
        }
    }
}
