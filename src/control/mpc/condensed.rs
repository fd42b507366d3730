//! The horizon QP in its condensed form, solved by a primal active-set method warm
//! started from the previous solve's active set.
//!
//! Substituting the model `v_k = v_0 - k h d + b (F_0 + ... + F_{k-1})` leaves the
//! forces alone as variables: `min 1/2 F' H F + g' F` subject to `F_min <= F_i <= F_max`
//! and `|F_i - F_{i-1}| <= r` (with `F_{-1}` the last applied force). `H` depends only
//! on the weights and the model, so its inverse is computed once; a solve costs the
//! unconstrained optimum `-H^-1 g` and, per active-set iteration, one small Cholesky
//! factorization of the active constraints' Schur complement `C_W H^-1 C_W'`.
//!
//! No permissively licensed dense QP solver of this kind exists as a Rust crate (the
//! Goldfarb-Idnani port `quadprog` is GPL-2.0; OSQP measured 45 us median with its
//! polish on this problem, see docs/controllers.md), so the method is written here, in
//! the textbook form of Nocedal & Wright, Numerical Optimization (2nd ed.), Algorithm
//! 16.3, and pinned against Clarabel's solution by `tests/mpc.rs`.

use nalgebra::{DMatrix, DVector};

use super::sparse::SparseQp;
use super::{HorizonProblem, HorizonSolver, HorizonWeights};

/// A constraint row: the force bound on `F_i`, or the rate bound on `F_i - F_{i-1}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Row {
    Force(usize),
    Rate(usize),
}

/// A row held at one of its bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Active {
    row: Row,
    upper: bool,
}

/// A step shorter than this (kN, largest component) is no step.
const STEP_TOLERANCE_KN: f64 = 1e-10;
/// A multiplier of the wrong sign smaller than this is zero.
const MULTIPLIER_TOLERANCE: f64 = 1e-10;
/// A bound violated by less than this (kN) is met.
const FEASIBILITY_TOLERANCE_KN: f64 = 1e-9;
/// Active-set iterations allowed per force before a solve is given up (each adds or
/// drops one row).
const ITERATIONS_PER_FORCE: usize = 10;
/// A row whose change along the step is smaller than this fraction of the step's
/// largest component does not block it (it is parallel to the step up to rounding:
/// held by the working set's rows, and adding it would make them dependent).
const PARALLEL_TOLERANCE: f64 = 1e-9;

/// Gap and feasibility tolerance of the fallback's Clarabel solve: the active set's own
/// feasibility, so a solve handed over is as good as one that was not.
const FALLBACK_TOLERANCE: f64 = 1e-10;

/// The condensed QP and its active-set solver.
#[derive(Debug)]
pub struct CondensedQp {
    n: usize,
    weights: HorizonWeights,
    /// `H^-1`, N x N.
    h_inv: DMatrix<f64>,
    /// The last solve's active set: the next solve's first guess.
    working: Vec<Active>,
    /// Active-set iterations of the last solve.
    pub last_iterations: usize,
    /// Clarabel's sparse form, built the first time the active set finds no optimum.
    fallback: Option<SparseQp>,
    /// Solves handed to the fallback.
    pub fallbacks: u64,
    /// Whether a solve the active set cannot finish goes to Clarabel (default); off,
    /// it reports no optimum (for tests of the active set alone).
    fallback_enabled: bool,
}

impl CondensedQp {
    /// The condensed QP for these weights; `None` if its Hessian is not positive
    /// definite (it is whenever the speed or effort weight is positive).
    pub fn new(weights: HorizonWeights) -> Option<Self> {
        let n = weights.horizon_steps;
        let b = weights.gain_mps_per_kn;
        // tail[m] = sum of the speed weights w_k for k > m (k = 1..N).
        let mut tail = vec![0.0; n + 1];
        for m in (0..n).rev() {
            tail[m] = tail[m + 1] + weights.speed_weight_at(m + 1);
        }
        let h = DMatrix::from_fn(n, n, |i, j| {
            // 2 (B' W B + rho I + sigma D' D); (B' W B)_ij = b^2 sum_{k > max(i, j)} w_k.
            let mut v = b * b * tail[i.max(j)];
            if i == j {
                v += weights.effort + weights.smoothness * if i + 1 < n { 2.0 } else { 1.0 };
            } else if i.abs_diff(j) == 1 {
                v -= weights.smoothness;
            }
            2.0 * v
        });
        let h_inv = h.cholesky()?.inverse();
        Some(Self {
            n,
            weights,
            h_inv,
            working: Vec::new(),
            last_iterations: 0,
            fallback: None,
            fallbacks: 0,
            fallback_enabled: true,
        })
    }

    /// The same solver without the Clarabel fallback: a solve the active set cannot
    /// finish reports no optimum.
    pub fn without_fallback(mut self) -> Self {
        self.fallback_enabled = false;
        self
    }

    /// `c x` for constraint row `row`.
    fn dot(row: Row, x: &[f64]) -> f64 {
        match row {
            Row::Force(i) | Row::Rate(i @ 0) => x[i],
            Row::Rate(i) => x[i] - x[i - 1],
        }
    }

    /// The row's lower and upper bound.
    fn bounds(row: Row, p: &HorizonProblem<'_>) -> (f64, f64) {
        match row {
            Row::Force(_) => (p.force_min_kn, p.force_max_kn),
            Row::Rate(0) => (p.last_force_kn - p.rate_kn, p.last_force_kn + p.rate_kn),
            Row::Rate(_) => (-p.rate_kn, p.rate_kn),
        }
    }

    fn bound(a: Active, p: &HorizonProblem<'_>) -> f64 {
        let (lo, hi) = Self::bounds(a.row, p);
        if a.upper {
            hi
        } else {
            lo
        }
    }

    /// Writes `H^-1 c'` for row `row` into `out`.
    fn h_inv_column(&self, row: Row, out: &mut [f64]) {
        match row {
            Row::Force(i) | Row::Rate(i @ 0) => out.copy_from_slice(self.h_inv.column(i).as_slice()),
            Row::Rate(i) => {
                let (hi, lo) = (self.h_inv.column(i), self.h_inv.column(i - 1));
                for (o, (a, b)) in out.iter_mut().zip(hi.iter().zip(lo.iter())) {
                    *o = a - b;
                }
            }
        }
    }

    fn rows(n: usize) -> impl Iterator<Item = Row> {
        (0..n).flat_map(|i| [Row::Force(i), Row::Rate(i)])
    }

    fn feasible(x: &[f64], p: &HorizonProblem<'_>) -> bool {
        Self::rows(x.len()).all(|row| {
            let (lo, hi) = Self::bounds(row, p);
            let cx = Self::dot(row, x);
            cx >= lo - FEASIBILITY_TOLERANCE_KN && cx <= hi + FEASIBILITY_TOLERANCE_KN
        })
    }

    /// The optimum with the rows of `working` held at their bounds: `x = x_u - Y l`
    /// with `Y = H^-1 C_W'` and `(C_W Y) l = C_W x_u - b_W`. Writes `x` and the
    /// multipliers `l` (an upper bound's must be >= 0, a lower bound's <= 0); false if
    /// the working set's rows are dependent.
    fn optimum_on(
        &self,
        x_u: &[f64],
        p: &HorizonProblem<'_>,
        working: &[Active],
        x: &mut [f64],
        multipliers: &mut Vec<f64>,
    ) -> bool {
        let (n, m) = (self.n, working.len());
        x.copy_from_slice(x_u);
        multipliers.clear();
        if m == 0 {
            return true;
        }
        let mut y = DMatrix::zeros(n, m);
        for (j, a) in working.iter().enumerate() {
            self.h_inv_column(a.row, y.column_mut(j).as_mut_slice());
        }
        let s = DMatrix::from_fn(m, m, |i, j| Self::dot(working[i].row, y.column(j).as_slice()));
        let rhs = DVector::from_fn(m, |i, _| Self::dot(working[i].row, x_u) - Self::bound(working[i], p));
        let Some(chol) = s.cholesky() else {
            return false;
        };
        let l = chol.solve(&rhs);
        for (j, &lj) in l.iter().enumerate() {
            for (xi, yij) in x.iter_mut().zip(y.column(j).iter()) {
                *xi -= yij * lj;
            }
        }
        multipliers.extend(l.iter());
        true
    }

    /// A feasible point near `x_u`: each force clamped to its bounds given the one
    /// before; `None` if the first force has no feasible value (the last applied force
    /// is further than the rate limit from the force range).
    fn feasible_start(x_u: &[f64], p: &HorizonProblem<'_>, x: &mut [f64]) -> Option<()> {
        let mut prev = p.last_force_kn;
        for (xi, &ui) in x.iter_mut().zip(x_u) {
            let lo = p.force_min_kn.max(prev - p.rate_kn);
            let hi = p.force_max_kn.min(prev + p.rate_kn);
            if lo > hi + FEASIBILITY_TOLERANCE_KN {
                return None;
            }
            *xi = ui.clamp(lo, hi.max(lo));
            prev = *xi;
        }
        Some(())
    }
}

impl HorizonSolver for CondensedQp {
    /// Warm started from the last solve's active set; should that fail (rounding can
    /// make a working set dependent), once more from none; should that fail too (long
    /// horizons without an input-rate penalty, whose late forces barely change the cost,
    /// can exhaust the iteration budget: `tests/mpc.rs`), by Clarabel's interior point.
    fn solve(&mut self, p: &HorizonProblem<'_>, forces_kn: &mut Vec<f64>) -> bool {
        if self.solve_from_working_set(p, forces_kn) {
            return true;
        }
        self.working.clear();
        if self.solve_from_working_set(p, forces_kn) {
            return true;
        }
        self.working.clear();
        if !self.fallback_enabled {
            return false;
        }
        if self.fallback.is_none() {
            self.fallback = SparseQp::new(self.weights, FALLBACK_TOLERANCE);
        }
        let Some(fallback) = self.fallback.as_mut() else {
            return false;
        };
        self.fallbacks += 1;
        fallback.solve(p, forces_kn)
    }
}

impl CondensedQp {
    fn solve_from_working_set(&mut self, p: &HorizonProblem<'_>, forces_kn: &mut Vec<f64>) -> bool {
        let n = self.n;
        let w = self.weights;
        // g = 2 B' W e - 2 sigma F_{-1} e_0, e_k = v_0 - k h d - r_k the free response's
        // error; (B' W e)_i = b sum_{k > i} w_k e_k, a suffix sum.
        let mut g = DVector::zeros(n);
        let mut acc = 0.0;
        for i in (0..n).rev() {
            let k = i + 1;
            let e = p.speed_mps - k as f64 * p.loss_per_step_mps - p.reference_mps[i];
            acc += w.speed_weight_at(k) * e;
            g[i] = 2.0 * w.gain_mps_per_kn * acc;
        }
        g[0] -= 2.0 * w.smoothness * p.last_force_kn;
        let x_u = -(&self.h_inv * g);
        let x_u = x_u.as_slice();
        // A non-finite speed, reference or last force has no optimum (and would pass
        // the step test below, which a NaN does not fail).
        if !x_u.iter().all(|v| v.is_finite()) {
            return false;
        }

        let mut working = std::mem::take(&mut self.working);
        let mut x = vec![0.0; n];
        let mut x_eq = vec![0.0; n];
        let mut step = vec![0.0; n];
        let mut multipliers = Vec::with_capacity(2 * n);
        // Warm start: the previous active set's optimum, if it is feasible now.
        let warm = self.optimum_on(x_u, p, &working, &mut x, &mut multipliers) && Self::feasible(&x, p);
        if !warm {
            working.clear();
            if Self::feasible_start(x_u, p, &mut x).is_none() {
                return false;
            }
        }
        let max_iterations = ITERATIONS_PER_FORCE * (n + 1);
        for iteration in 1..=max_iterations {
            if !self.optimum_on(x_u, p, &working, &mut x_eq, &mut multipliers) {
                return false;
            }
            let mut largest = 0.0_f64;
            for ((s, e), xi) in step.iter_mut().zip(&x_eq).zip(&x) {
                *s = e - xi;
                largest = largest.max(s.abs());
            }
            if largest <= STEP_TOLERANCE_KN {
                // At the working set's optimum: done if every multiplier has its sign,
                // else release the row whose multiplier is most wrong.
                let worst = working
                    .iter()
                    .zip(&multipliers)
                    .map(|(a, &l)| if a.upper { l } else { -l })
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                match worst {
                    Some((j, l)) if l < -MULTIPLIER_TOLERANCE => {
                        working.remove(j);
                    }
                    _ => {
                        forces_kn.clear();
                        forces_kn.extend_from_slice(&x);
                        self.working = working;
                        self.last_iterations = iteration;
                        return true;
                    }
                }
                continue;
            }
            // Step towards the working set's optimum as far as the other rows allow.
            let mut alpha = 1.0;
            let mut blocking = None;
            let parallel = PARALLEL_TOLERANCE * largest;
            for row in Self::rows(n) {
                if working.iter().any(|a| a.row == row) {
                    continue;
                }
                let cp = Self::dot(row, &step);
                let (lo, hi) = Self::bounds(row, p);
                let cx = Self::dot(row, &x);
                let (limit, upper) = if cp > parallel {
                    ((hi - cx) / cp, true)
                } else if cp < -parallel {
                    ((lo - cx) / cp, false)
                } else {
                    continue;
                };
                if limit < alpha {
                    alpha = limit.max(0.0);
                    blocking = Some(Active { row, upper });
                }
            }
            for (xi, s) in x.iter_mut().zip(&step) {
                *xi += alpha * s;
            }
            if let Some(a) = blocking {
                working.push(a);
            }
        }
        false
    }
}
