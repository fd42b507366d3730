//! The PID baseline's tuning procedure, as the paper tuned its PID: on the flat
//! set-point only, over a fixed grid. The cost of a set of gains (a closed-loop run) is
//! supplied by the caller (`experiment::tune_pid` runs the experiment).

use super::PidParams;

/// RMS jerk a tuned PID may not exceed on the flat set-point, m/s^3: the comfort limit
/// an engineer tuning a production speed controller imposes (without it ITAE alone
/// drives the gains to bang-bang, chattering on the encoders' quantization).
pub const TUNING_MAX_RMS_JERK_MPS3: f64 = 2.0;

/// Gains scaled by the vehicle's mass on the coarse grid: kp / M, 1/s.
const KP_PER_KG: [f64; 6] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0];
/// ki / M on the coarse grid, 1/s^2.
const KI_PER_KG: [f64; 6] = [0.0, 0.125, 0.25, 0.5, 1.0, 2.0];
/// kd / M on the coarse grid, dimensionless.
const KD_PER_KG: [f64; 2] = [0.0, 0.1];
/// The refinement rounds' factors: each gain times 1/f, 1 and f around the best.
const REFINEMENT_FACTORS: [f64; 2] = [1.5, 1.2];

/// The gains every candidate shares but kp, ki, kd.
pub fn base_gains() -> PidParams {
    PidParams {
        kp_n_per_mps: 0.0,
        ki_n_per_m: 0.0,
        kd_n_per_mps2: 0.0,
        derivative_filter_s: 0.1,
        feedforward_filter_s: 0.5,
        coast_band_n: 5.0,
    }
}

/// A coarse log grid of (kp, ki, kd) scaled by `mass_kg`, then two rounds of refinement
/// around the best point, minimising `cost` (infinite: rejected). Deterministic: fixed
/// grids, ties keep the first. Returns the best gains and their cost.
pub fn tune(mass_kg: f64, cost: impl Fn(&PidParams) -> f64) -> (PidParams, f64) {
    let base = base_gains();
    let with = |kp: f64, ki: f64, kd: f64| PidParams {
        kp_n_per_mps: kp,
        ki_n_per_m: ki,
        kd_n_per_mps2: kd,
        ..base.clone()
    };
    let mut best = (with(mass_kg, 0.0, 0.0), f64::INFINITY);
    let consider = |g: PidParams, best: &mut (PidParams, f64)| {
        let c = cost(&g);
        if c < best.1 {
            *best = (g, c);
        }
    };
    for kp in KP_PER_KG {
        for ki in KI_PER_KG {
            for kd in KD_PER_KG {
                consider(with(kp * mass_kg, ki * mass_kg, kd * mass_kg), &mut best);
            }
        }
    }
    for step in REFINEMENT_FACTORS {
        let centre = best.0.clone();
        for fp in [1.0 / step, 1.0, step] {
            for fi in [1.0 / step, 1.0, step] {
                for fd in [1.0 / step, 1.0, step] {
                    let g = with(
                        centre.kp_n_per_mps * fp,
                        centre.ki_n_per_m * fi,
                        centre.kd_n_per_mps2 * fd,
                    );
                    consider(g, &mut best);
                }
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a convex cost the procedure ends at the grid point nearest the minimum and
    /// then refines towards it.
    #[test]
    fn tune_finds_the_minimum_of_a_bowl() {
        let target = (2.0 * 1000.0, 0.3 * 1000.0);
        let cost =
            |g: &PidParams| (g.kp_n_per_mps / target.0).ln().powi(2) + (g.ki_n_per_m / target.1 + 1e-9).ln().powi(2);
        let (g, c) = tune(1000.0, cost);
        assert!((g.kp_n_per_mps / target.0 - 1.0).abs() < 0.05, "{g:?}");
        assert!((g.ki_n_per_m / target.1 - 1.0).abs() < 0.25, "{g:?}");
        assert!(c.is_finite());
    }
}
