//! GA-SDC: the paper's gradient-aware shrinking-domain controller (its Algorithm), with
//! the corrections and choices recorded in `docs/ga-sdc.md`.
//!
//! Each plan (V_T, T) opens a domain of `n = T / dt` control steps. At step i the time
//! left is `t = T (1 - i/n)`, floored at `min_time_s`; the required force is
//! `F = M (V_T - U) / t + F_grade + F_rolling` with U the measured speed and the grade
//! from the estimator; the demanded acceleration is bounded (dead band below `a_ll`,
//! clamp at `a_ul`); `F > 0` inverts the motor model for the pedal, `F < 0` the brake
//! map for the brake pedal, `F = 0` coasts. Nothing is predicted: every step starts
//! again from fresh measurements.

use std::path::Path;

use serde::Deserialize;

use super::model::LongitudinalModel;
use super::{ControlOutput, Controller, ControllerRegistry, PreparedController};
use crate::config::{check, read_toml, Checker, ConfigError};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};

/// GA-SDC's tunables (`controllers/ga-sdc.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaSdcParams {
    /// a_ul: the largest |demanded acceleration|, m/s^2.
    pub max_accel_mps2: f64,
    /// a_ll: below this |demanded acceleration| there is no demand (a dead band), m/s^2.
    pub dead_band_mps2: f64,
    /// Floor on the time left t once the domain has run out, s.
    pub min_time_s: f64,
    /// |F| below this is "F = 0": coast, N.
    pub coast_band_n: f64,
    /// Below this speed (measured and targeted) the car is at rest: no rolling
    /// resistance to overcome, m/s.
    pub rest_speed_mps: f64,
}

impl GaSdcParams {
    /// Loads and checks a parameter file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p: Self = read_toml(path)?;
        let c = Checker::new(path);
        check!(c, range_open_low, p.max_accel_mps2, 0.0, 20.0, "m/s^2")?;
        check!(c, range, p.dead_band_mps2, 0.0, p.max_accel_mps2, "m/s^2")?;
        check!(c, range_open_low, p.min_time_s, 0.0, 10.0, "s")?;
        check!(c, range, p.coast_band_n, 0.0, 1000.0, "N")?;
        check!(c, range, p.rest_speed_mps, 0.0, 1.0, "m/s")?;
        Ok(p)
    }
}

/// One control step's working, for tests and traces.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GaSdcStep {
    /// Time left in the domain, t, s.
    pub time_left_s: f64,
    /// Demanded acceleration after the bounds, m/s^2.
    pub accel_mps2: f64,
    /// Required force F, N.
    pub force_n: f64,
}

/// The GA-SDC controller.
#[derive(Debug, Clone)]
pub struct GaSdc {
    params: GaSdcParams,
    model: LongitudinalModel,
    clock: PlanClock,
    last: GaSdcStep,
}

impl GaSdc {
    /// A controller with these tunables and this model of the car.
    pub fn new(params: GaSdcParams, model: LongitudinalModel) -> Self {
        Self {
            params,
            model,
            clock: PlanClock::default(),
            last: GaSdcStep::default(),
        }
    }

    /// Uses `mass_kg` as the car's mass from now on (an estimator's, e.g.
    /// [`super::adaptive`]).
    pub fn set_mass_kg(&mut self, mass_kg: f64) {
        self.model.mass_kg = mass_kg;
    }

    /// The last step's working.
    pub fn last_step(&self) -> GaSdcStep {
        self.last
    }

    /// The required force for target `v_target`, speed `u`, grade, time left: steps 5-9.
    fn required_force_n(&self, v_target: f64, u: f64, grade_rad: f64, time_left_s: f64) -> (f64, f64) {
        let p = &self.params;
        let mut accel = (v_target - u) / time_left_s;
        if accel.abs() < p.dead_band_mps2 {
            accel = 0.0;
        }
        accel = accel.clamp(-p.max_accel_mps2, p.max_accel_mps2);
        let at_rest = u.abs() < p.rest_speed_mps && v_target.abs() < p.rest_speed_mps;
        let rolling = if at_rest {
            0.0
        } else {
            self.model.rolling_force_n(grade_rad)
        };
        let hindrance = self.model.grade_force_n(grade_rad) + rolling;
        (accel, self.model.mass_kg * accel + hindrance)
    }
}

/// Registers `ga-sdc`, with its tunables from `controllers/ga-sdc.toml`.
pub fn register(registry: &mut ControllerRegistry) {
    registry.register(
        "ga-sdc",
        "the paper's gradient-aware shrinking-domain controller",
        |ctx| {
            let path = ctx.settings_file("ga-sdc.toml");
            let params = GaSdcParams::load(&path)?;
            Ok(PreparedController::new(vec![path], move |model| {
                Box::new(GaSdc::new(params.clone(), model))
            }))
        },
    );
}

impl Controller for GaSdc {
    fn name(&self) -> &'static str {
        "ga-sdc"
    }

    fn reset(&mut self) {
        self.clock = PlanClock::default();
        self.last = GaSdcStep::default();
    }

    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }

    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let Some((plan, elapsed_s)) = self.clock.tick(dt_s) else {
            return ControlOutput::coast();
        };
        // t = T (1 - i/n) with n = T / dt: the time left, floored (paper-notes item 6).
        let time_left_s = (plan.horizon_s - elapsed_s).max(self.params.min_time_s);
        let (accel, force) = self.required_force_n(plan.target_mps, m.speed_mps, m.grade_rad, time_left_s);
        self.last = GaSdcStep {
            time_left_s,
            accel_mps2: accel,
            force_n: force,
        };
        self.model
            .output_for_force(force, m.speed_mps, self.params.coast_band_n)
    }

    /// The last step's working (steps 5-9): the shrinking domain's time left, the
    /// acceleration it asks for, and the required force.
    fn signal_names(&self) -> Vec<String> {
        ["time_left_s", "accel_mps2", "force_n"].map(String::from).to_vec()
    }

    fn signals(&self, out: &mut Vec<f64>) {
        out.extend([self.last.time_left_s, self.last.accel_mps2, self.last.force_n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Mode;
    use crate::vehicle::VehicleParams;
    use crate::STANDARD_GRAVITY_MPS2 as G;

    fn e2o() -> VehicleParams {
        crate::platform::Platform::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("vehicles/e2o.toml"))
            .unwrap()
            .vehicle
    }

    fn params() -> GaSdcParams {
        GaSdcParams {
            max_accel_mps2: 2.0,
            dead_band_mps2: 0.02,
            min_time_s: 0.2,
            coast_band_n: 5.0,
            rest_speed_mps: 0.05,
        }
    }

    fn meas(speed_mps: f64, grade_rad: f64) -> Measurements {
        Measurements {
            speed_mps,
            grade_rad,
            ..Measurements::default()
        }
    }

    fn plan(target_mps: f64, horizon_s: f64) -> Plan {
        Plan {
            target_mps,
            horizon_s,
            issued_s: 0.0,
            reference_mps: target_mps,
        }
    }

    /// The required force is M (V_T - U) / t + M g sin(theta) + mu_r M g cos(theta),
    /// and a positive force becomes the pedal through Ep = sqrt(T_m / (k1 (1 - k2 w))),
    /// T_m = R F / (r_g eta): checked against numbers worked by hand for the e2o.
    #[test]
    fn drive_branch_matches_hand_computation() {
        let v = e2o();
        let mut c = GaSdc::new(params(), LongitudinalModel::from_vehicle(&v));
        c.on_plan(&plan(4.0, 2.0), &meas(3.0, 0.03));
        let out = c.step(&meas(3.0, 0.03), 0.01);
        // t = T at the first step: a = (4 - 3) / 2 = 0.5 m/s^2.
        let force = 1250.0 * 0.5 + 1250.0 * G * 0.03f64.sin() + 0.0275 * 1250.0 * G * 0.03f64.cos();
        let step = c.last_step();
        assert_eq!(step.time_left_s, 2.0);
        assert!((step.accel_mps2 - 0.5).abs() < 1e-12);
        assert!((step.force_n - force).abs() < 1e-9, "{} vs {force}", step.force_n);
        let t_m = 0.27 * force / (10.23 * 0.85);
        let omega_m = 3.0 / 0.27 * 10.23;
        let ep = (t_m / (0.06692 * (1.0 - 0.00126 * omega_m))).sqrt();
        assert_eq!(out.mode, Mode::Drive);
        assert!(
            (out.command.pedal - ep / 37.0).abs() < 1e-12,
            "{} vs {}",
            out.command.pedal,
            ep / 37.0
        );
        assert_eq!(out.command.brake, 0.0);
    }

    /// A negative force brakes: T_b = R_w |F| on all four wheels, the pedal from the
    /// brake map's inverse; and the demanded deceleration is clamped at a_ul.
    #[test]
    fn brake_branch_inverts_the_map_and_clamps() {
        let v = e2o();
        let model = LongitudinalModel::from_vehicle(&v);
        let mut c = GaSdc::new(params(), model.clone());
        c.on_plan(&plan(0.0, 1.0), &meas(5.0, 0.0));
        let out = c.step(&meas(5.0, 0.0), 0.01);
        // (0 - 5) / 1 = -5 m/s^2, clamped to -2.
        let force = 1250.0 * -2.0 + 0.0275 * 1250.0 * G;
        assert!((c.last_step().force_n - force).abs() < 1e-9);
        assert_eq!(out.mode, Mode::Brake);
        let torque = -force * 0.27;
        let pedal = out.command.brake;
        assert!((model.brake.total_torque_nm(5.0 / 0.27, pedal) - torque).abs() < 1e-6);
        assert_eq!(out.command.pedal, 0.0);
    }

    /// When the demand and the hindrance cancel (F = 0), neither pedal is pressed; a
    /// demand inside the dead band a_ll counts as none, leaving the hindrance alone.
    #[test]
    fn coast_branch_and_dead_band() {
        let v = e2o();
        let mut c = GaSdc::new(params(), LongitudinalModel::from_vehicle(&v));
        // Downhill grade whose pull cancels rolling resistance: tan(theta) = -mu_r.
        let grade = (-0.0275f64).atan();
        c.on_plan(&plan(4.0, 2.0), &meas(4.0, grade));
        let out = c.step(&meas(4.0, grade), 0.01);
        assert!(c.last_step().force_n.abs() < 1e-9);
        assert_eq!(out.mode, Mode::Coast);
        assert_eq!(out.command.pedal + out.command.brake, 0.0);
        // 0.03 m/s short over 2 s is 0.015 m/s^2 < a_ll: no demand, hindrance only.
        c.on_plan(&plan(4.03, 2.0), &meas(4.0, 0.0));
        c.step(&meas(4.0, 0.0), 0.01);
        assert_eq!(c.last_step().accel_mps2, 0.0);
        assert!((c.last_step().force_n - 0.0275 * 1250.0 * G).abs() < 1e-9);
    }

    /// The domain shrinks by one control step per step, t = T (1 - i/n), floors at
    /// min_time_s once T has passed, and a new plan restarts it.
    #[test]
    fn domain_shrinks_floors_and_restarts() {
        let v = e2o();
        let mut c = GaSdc::new(params(), LongitudinalModel::from_vehicle(&v));
        let m = meas(2.0, 0.0);
        c.on_plan(&plan(3.0, 0.5), &m);
        let mut left = Vec::new();
        for _ in 0..60 {
            c.step(&m, 0.01);
            left.push(c.last_step().time_left_s);
        }
        for (i, t) in left.iter().enumerate().take(30) {
            assert!((t - (0.5 - 0.01 * i as f64)).abs() < 1e-12, "step {i}: {t}");
        }
        assert!(left[30..].iter().all(|&t| t == 0.2), "the floor holds after T");
        // Near the end the demand grows as 1/t: (3 - 2) / 0.2 = 5, clamped to 2.
        assert_eq!(c.last_step().accel_mps2, 2.0);
        c.on_plan(&plan(3.0, 1.0), &m);
        c.step(&m, 0.01);
        assert_eq!(c.last_step().time_left_s, 1.0);
        assert!((c.last_step().accel_mps2 - 1.0).abs() < 1e-12);
    }

    /// With no plan yet the controller does nothing.
    #[test]
    fn no_plan_coasts() {
        let v = e2o();
        let mut c = GaSdc::new(params(), LongitudinalModel::from_vehicle(&v));
        assert_eq!(c.step(&meas(1.0, 0.1), 0.01), ControlOutput::coast());
    }
}
