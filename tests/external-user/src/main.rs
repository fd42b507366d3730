//! A user's crate: its own controller, run on gradbed's undulating road with the
//! set-point scenario through the experiment API only. Exits non-zero when the run
//! fails or tracks worse than a loose bound.

use gradbed::control::model::LongitudinalModel;
use gradbed::control::{ControlOutput, Controller};
use gradbed::estimation::Measurements;
use gradbed::experiment::Experiment;
use gradbed::plan::{Plan, PlanClock};

/// Bang-bang-free proportional control on the planner's profile, with the model's grade
/// feedforward.
struct Mine {
    model: LongitudinalModel,
    clock: PlanClock,
}

impl Controller for Mine {
    fn name(&self) -> &str {
        "external-p"
    }
    fn reset(&mut self) {
        self.clock = PlanClock::default();
    }
    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }
    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let Some((plan, elapsed_s)) = self.clock.tick(dt_s) else {
            return ControlOutput::coast();
        };
        let error_mps = plan.profile_mps(elapsed_s) - m.speed_mps;
        let force_n = self.model.mass_kg * 1.5 * error_mps
            + self.model.grade_force_n(m.grade_rad)
            + self.model.rolling_force_n(m.grade_rad);
        self.model.output_for_force(force_n, m.speed_mps, 5.0)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let exp = Experiment::builder()
        .vehicle("e2o")
        .terrain("undulating")
        .scenario("set-point")
        .seed(0)
        .build()?;
    let mut mine = Mine {
        model: exp.model(),
        clock: PlanClock::default(),
    };
    let outcome = exp.run(&mut mine)?;
    let m = &outcome.summary.metrics;
    println!(
        "{} on {}: RMS error {:?} km/h, steady-state error {:?} km/h",
        outcome.summary.controller, outcome.summary.terrain, m.rms_error_kmh, m.steady_state_error_kmh
    );
    if let Some(e) = outcome.summary.error {
        return Err(e.into());
    }
    match m.steady_state_error_kmh {
        Some(e) if e < 1.0 => Ok(()),
        other => Err(format!("steady-state error {other:?} km/h is not below 1 km/h").into()),
    }
}
