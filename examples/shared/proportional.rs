//! A controller written outside gradbed: proportional speed feedback on the planner's
//! profile plus a feedforward of the grade and rolling resistance the car's model
//! predicts. It uses only gradbed's public API.

use gradbed::control::model::LongitudinalModel;
use gradbed::control::{ControlOutput, Controller};
use gradbed::estimation::Measurements;
use gradbed::plan::{Plan, PlanClock};

/// `F = M k (v_profile - v) + M g sin(theta) + rolling(theta)`, then the model's
/// force -> pedal inversion.
pub struct ProportionalFf {
    model: LongitudinalModel,
    /// Feedback gain, 1/s (acceleration asked per m/s of speed error).
    gain_per_s: f64,
    /// |F| below this coasts, N.
    coast_band_n: f64,
    clock: PlanClock,
    last_force_n: f64,
    last_error_mps: f64,
}

impl ProportionalFf {
    /// Feedback gain `gain_per_s`; `model` is the controller's model of the car.
    pub fn new(model: LongitudinalModel, gain_per_s: f64) -> Self {
        Self {
            model,
            gain_per_s,
            coast_band_n: 5.0,
            clock: PlanClock::default(),
            last_force_n: 0.0,
            last_error_mps: 0.0,
        }
    }
}

impl Controller for ProportionalFf {
    fn name(&self) -> &str {
        "p-ff"
    }

    fn reset(&mut self) {
        self.clock = PlanClock::default();
        self.last_force_n = 0.0;
        self.last_error_mps = 0.0;
    }

    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }

    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let Some((plan, elapsed_s)) = self.clock.tick(dt_s) else {
            return ControlOutput::coast();
        };
        let error_mps = plan.profile_mps(elapsed_s) - m.speed_mps;
        let moving = plan.target_mps > 0.05 || m.speed_mps > 0.05;
        let rolling_n = if moving {
            self.model.rolling_force_n(m.grade_rad)
        } else {
            0.0
        };
        let force_n =
            self.model.mass_kg * self.gain_per_s * error_mps + self.model.grade_force_n(m.grade_rad) + rolling_n;
        self.last_force_n = force_n;
        self.last_error_mps = error_mps;
        self.model.output_for_force(force_n, m.speed_mps, self.coast_band_n)
    }

    fn signal_names(&self) -> Vec<String> {
        vec!["force_n".into(), "error_mps".into()]
    }

    fn signals(&self, out: &mut Vec<f64>) {
        out.extend([self.last_force_n, self.last_error_mps]);
    }
}
