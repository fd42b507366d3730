//! The MPC's QP: the condensed active-set solver finds the same
//! optimum as Clarabel's interior-point solve of the sparse form, over horizons that
//! saturate the motor, the brakes and the rate limit: the same cost to 1e-6 (relative,
//! and never higher), the same applied force to 1e-6 kN. The forces late in the
//! horizon are weakly determined (a milli-newton changes the cost by 1e-10), so there
//! the reference solve itself is only good to about 1e-6 kN; they agree to 1e-5 kN.

use gradbed::control::mpc::condensed::CondensedQp;
use gradbed::control::mpc::sparse::SparseQp;
use gradbed::control::mpc::{HorizonProblem, HorizonSolver, HorizonWeights};

/// The reference solve: Clarabel with gap and feasibility tolerances of 1e-13 (and
/// iterative refinement).
const REFERENCE_TOLERANCE: f64 = 1e-13;

/// The most solves of the 100 long horizons without smoothing the active set may hand
/// to Clarabel (measured: 3 at N = 50, 0 at N = 80).
const LONG_HORIZON_FALLBACKS_MAX: u64 = 5;

fn weights(terminal_weight: f64, smoothness: f64) -> HorizonWeights {
    weights_over(20, terminal_weight, smoothness)
}

fn weights_over(horizon_steps: usize, terminal_weight: f64, smoothness: f64) -> HorizonWeights {
    // controllers/mpc.toml's weights on the e2o (1,290 kg with its driver, 0.1 s steps).
    HorizonWeights {
        horizon_steps,
        gain_mps_per_kn: 0.1 * 1000.0 / 1290.0,
        speed_weight: 100.0,
        terminal_weight,
        effort: 0.01,
        smoothness,
    }
}

/// A deterministic spread of problems: standing starts, cruising, steps up and down,
/// hills both ways, the last force anywhere in its range.
fn problems() -> Vec<(f64, f64, Vec<f64>, f64, f64, f64)> {
    problems_over(20)
}

fn problems_over(horizon_steps: usize) -> Vec<(f64, f64, Vec<f64>, f64, f64, f64)> {
    let mut out = Vec::new();
    for (i, &speed) in [0.0, 2.0, 8.0, 16.7, 25.0].iter().enumerate() {
        for (j, &grade) in [-0.1_f64, -0.03, 0.0, 0.05, 0.12].iter().enumerate() {
            for shape in 0..4 {
                let reference: Vec<f64> = (1..=horizon_steps)
                    .map(|k| {
                        let t = 0.1 * k as f64;
                        match shape {
                            0 => speed,                      // hold
                            1 => speed + 4.0 * t.min(1.0),   // step up
                            2 => (speed - 3.0 * t).max(0.0), // brake towards a stop
                            _ => speed + (2.0 * t).sin(),    // wave
                        }
                    })
                    .collect();
                let last_kn = [-3.0, -0.4, 0.0, 0.6, 2.5][(i + j + shape) % 5];
                let loss = 0.1 * 9.80665 * (grade.sin() + 0.015 * grade.cos());
                let force_max_kn = if speed > 20.0 { 1.6 } else { 2.9 };
                out.push((speed, loss, reference, last_kn, force_max_kn, 1.5));
            }
        }
    }
    out
}

fn problem<'a>(p: &'a (f64, f64, Vec<f64>, f64, f64, f64)) -> HorizonProblem<'a> {
    HorizonProblem {
        speed_mps: p.0,
        loss_per_step_mps: p.1,
        reference_mps: &p.2,
        force_min_kn: -9.0,
        force_max_kn: p.4,
        rate_kn: p.5,
        last_force_kn: p.3,
    }
}

/// The cost of forces `f` on problem `p`, from its definition (the speeds simulated),
/// and the largest bound violation, kN.
fn cost_and_violation(w: &HorizonWeights, p: &HorizonProblem<'_>, f: &[f64]) -> (f64, f64) {
    let (mut v, mut prev, mut cost, mut violation) = (p.speed_mps, p.last_force_kn, 0.0, 0.0_f64);
    for (k, &fk) in f.iter().enumerate() {
        v += w.gain_mps_per_kn * fk - p.loss_per_step_mps;
        cost += w.speed_weight_at(k + 1) * (v - p.reference_mps[k]).powi(2)
            + w.effort * fk * fk
            + w.smoothness * (fk - prev).powi(2);
        violation = violation
            .max(fk - p.force_max_kn)
            .max(p.force_min_kn - fk)
            .max((fk - prev).abs() - p.rate_kn);
        prev = fk;
    }
    (cost, violation)
}

/// Every problem, solved in sequence by one active-set solver (so each solve starts
/// from the last one's active set, as in a run) and afresh by Clarabel: the forces
/// agree to 1e-6 kN, with and without the terminal cost and the input-rate penalty,
/// the active set finishing every solve itself (its Clarabel fallback is off, so a
/// broken active set cannot pass as Clarabel against Clarabel).
#[test]
fn active_set_finds_clarabels_optimum() {
    let problems = problems();
    for (terminal, smoothness) in [(0.0, 1.0), (200.0, 1.0), (200.0, 0.0), (0.0, 20.0)] {
        let w = weights(terminal, smoothness);
        let mut active_set = CondensedQp::new(w).unwrap().without_fallback();
        let mut reference = SparseQp::new(w, REFERENCE_TOLERANCE).unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let (mut worst_force, mut worst_first, mut worst_cost) = (0.0_f64, 0.0_f64, 0.0_f64);
        let mut saturated = 0;
        for p in &problems {
            let p = problem(p);
            assert!(active_set.solve(&p, &mut a), "active set failed on {p:?}");
            assert!(reference.solve(&p, &mut b), "Clarabel failed on {p:?}");
            let (cost_a, violation_a) = cost_and_violation(&w, &p, &a);
            let (cost_b, _) = cost_and_violation(&w, &p, &b);
            assert!(violation_a <= 1e-9, "infeasible by {violation_a} kN on {p:?}");
            assert!(cost_a <= cost_b * (1.0 + 1e-9), "{cost_a} worse than {cost_b} on {p:?}");
            worst_cost = worst_cost.max((cost_a - cost_b).abs() / cost_b.max(1e-12));
            worst_first = worst_first.max((a[0] - b[0]).abs());
            for (x, y) in a.iter().zip(&b) {
                worst_force = worst_force.max((x - y).abs());
            }
            if a.iter()
                .any(|&f| (f - p.force_max_kn).abs() < 1e-9 || (f - p.force_min_kn).abs() < 1e-9)
            {
                saturated += 1;
            }
        }
        println!(
            "terminal {terminal}, smoothness {smoothness}: cost {worst_cost:.1e} relative, \
             first force {worst_first:.1e} kN, any force {worst_force:.1e} kN; {saturated} saturated"
        );
        assert!(worst_cost <= 1e-6, "cost differs by {worst_cost} (relative)");
        assert!(worst_first <= 1e-6, "the applied force differs by {worst_first} kN");
        assert!(worst_force <= 1e-5, "a planned force differs by {worst_force} kN");
        assert!(saturated > 10, "the spread should saturate the forces: {saturated}");
    }
}

/// A solve warm started from another problem's active set finds the same optimum as a
/// fresh solver's (both by the active set alone).
#[test]
fn warm_start_does_not_change_the_optimum() {
    let problems = problems();
    let w = weights(200.0, 1.0);
    let mut warm = CondensedQp::new(w).unwrap().without_fallback();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for p in problems.iter().rev() {
        let p = problem(p);
        let mut cold = CondensedQp::new(w).unwrap().without_fallback();
        assert!(warm.solve(&p, &mut a) && cold.solve(&p, &mut b));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-9, "{x} against {y} on {p:?}");
        }
    }
}

/// A last force further than the rate limit from the force range leaves the first
/// force no value: both solvers (and the active set without its fallback) report no
/// optimum instead of returning one.
#[test]
fn an_infeasible_horizon_is_reported() {
    let w = weights(0.0, 1.0);
    let reference = vec![10.0; 20];
    let p = HorizonProblem {
        speed_mps: 10.0,
        loss_per_step_mps: 0.0,
        reference_mps: &reference,
        force_min_kn: -9.0,
        force_max_kn: 1.0,
        rate_kn: 1.5,
        last_force_kn: 4.0,
    };
    let mut out = Vec::new();
    assert!(!CondensedQp::new(w).unwrap().solve(&p, &mut out));
    assert!(!CondensedQp::new(w).unwrap().without_fallback().solve(&p, &mut out));
    assert!(!SparseQp::new(w, REFERENCE_TOLERANCE).unwrap().solve(&p, &mut out));
}

/// A non-finite speed (a failed sensor) has no optimum: the active set says so, as
/// Clarabel does, instead of returning NaN forces.
#[test]
fn a_nan_speed_is_no_optimum() {
    let w = weights(100.0, 10.0);
    let reference = vec![10.0; 20];
    let p = HorizonProblem {
        speed_mps: f64::NAN,
        loss_per_step_mps: 0.0,
        reference_mps: &reference,
        force_min_kn: -9.0,
        force_max_kn: 3.0,
        rate_kn: 1.5,
        last_force_kn: 0.0,
    };
    let mut out = Vec::new();
    assert!(!CondensedQp::new(w).unwrap().solve(&p, &mut out));
}

/// Long horizons without an input-rate penalty (N = 50 and 80, smoothness 0: the
/// forces late in the horizon barely matter) still reach Clarabel's optimum: where the
/// active set cannot, the solver hands the horizon to Clarabel, for at most 5 of the
/// 100 horizons.
#[test]
fn long_horizons_without_smoothing_reach_the_optimum() {
    for n in [50, 80] {
        let w = weights_over(n, 100.0, 0.0);
        let mut active_set = CondensedQp::new(w).unwrap();
        let mut reference = SparseQp::new(w, REFERENCE_TOLERANCE).unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut worst_first = 0.0_f64;
        for p in &problems_over(n) {
            let p = problem(p);
            assert!(active_set.solve(&p, &mut a), "N = {n}: no optimum on {p:?}");
            assert!(reference.solve(&p, &mut b), "Clarabel failed on {p:?}");
            let (cost_a, violation_a) = cost_and_violation(&w, &p, &a);
            let (cost_b, _) = cost_and_violation(&w, &p, &b);
            assert!(violation_a <= 1e-9, "infeasible by {violation_a} kN on {p:?}");
            assert!(cost_a <= cost_b * (1.0 + 1e-6), "{cost_a} worse than {cost_b} on {p:?}");
            worst_first = worst_first.max((a[0] - b[0]).abs());
        }
        println!(
            "N = {n}: first force within {worst_first:.1e} kN; {} of {} solves by the fallback",
            active_set.fallbacks,
            problems_over(n).len()
        );
        assert!(
            worst_first <= 1e-6,
            "N = {n}: the applied force differs by {worst_first} kN"
        );
        assert!(
            active_set.fallbacks <= LONG_HORIZON_FALLBACKS_MAX,
            "N = {n}: {} solves by the fallback",
            active_set.fallbacks
        );
    }
}
