//! `ga-sdc-adaptive`: GA-SDC that learns the car's mass online.
//!
//! The paper's controller trusts the vehicle file's mass; a real car carries passengers
//! and cargo. This one estimates the mass by recursive least squares with forgetting
//! (after Vahidi, Stefanopoulou & Peng, Vehicle System Dynamics 43(1), 2005) on the
//! longitudinal balance
//!
//! `F - m_spin a - F_drag = m (a + g sin(theta) + g mu_r cos(theta))`
//!
//! with `F` the drive force GA-SDC commanded (through its model of the motor), `a` the
//! estimator's acceleration and `theta` its grade; the spinning parts' mass `m_spin` and
//! the drag `F_drag` are the vehicle file's (they do not change with the load). Both sides pass the same first-order
//! low-pass (`filter_time_constant_s`), which keeps the relation and damps the noise
//! and the actuator's lag. The estimate is updated only while the data are informative
//! (excitation gating): driving (not braking, not coasting, the pedal short of full),
//! above `min_speed_mps`, with a filtered regressor of at least `min_excitation_mps2`;
//! otherwise it holds. GA-SDC then computes its force with the estimated mass. The
//! estimate is published as the signal `mass_est_kg` (trace column `ctrl_mass_est_kg`).
//!
//! The grade is estimated from the same balance given the mass ([`GradeEstimator`],
//! the second parameter of Vahidi et al.'s multiple forgetting), published as
//! `grade_est_rad`; GA-SDC uses it only with `use_grade_estimate` (the estimator's IMU
//! grade is twenty times closer to the truth on the undulating road: docs/controllers.md).
//!
//! Settings: `controllers/ga-sdc-adaptive.toml` (GA-SDC's own are
//! `controllers/ga-sdc.toml`). With `delay_compensation_s` GA-SDC acts on the speed
//! predicted over the actuator's dead time ([`DemandPipeline`]; off by default: it cost
//! tracking, docs/controllers.md).

use std::collections::VecDeque;
use std::path::Path;

use serde::Deserialize;

use super::ga_sdc::{GaSdc, GaSdcParams};
use super::model::LongitudinalModel;
use super::{ControlOutput, Controller, ControllerRegistry, PreparedController};
use crate::config::{check, read_toml, Checker, ConfigError};
use crate::estimation::Measurements;
use crate::plan::Plan;
use crate::types::Mode;
use crate::STANDARD_GRAVITY_MPS2;

/// The mass estimator's settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassEstimatorParams {
    /// Forgetting factor per update (1: no forgetting).
    pub forgetting: f64,
    /// Initial covariance of the estimate, kg^2 (how far the nominal mass may be off).
    pub initial_covariance_kg2: f64,
    /// Time constant of the low-pass on both sides of the balance, s.
    pub filter_time_constant_s: f64,
    /// Updates only while the filtered regressor is at least this, m/s^2.
    pub min_excitation_mps2: f64,
    /// Updates only above this speed, m/s.
    pub min_speed_mps: f64,
    /// The estimate stays within this factor of the nominal mass, both ways.
    pub max_ratio: f64,
    /// Forgetting factor per update of the grade estimate (Vahidi et al.'s multiple
    /// forgetting: the grade changes along the road, the mass does not).
    pub grade_forgetting: f64,
    /// GA-SDC uses the force balance's grade estimate instead of the estimator's
    /// (IMU) grade.
    pub use_grade_estimate: bool,
    /// Actuator dead time to compensate, s (0: none): GA-SDC acts on the speed predicted
    /// over it from its own demanded accelerations of the last `delay_compensation_s`,
    /// as Autoware's longitudinal controller does with its `delay_compensation_time`.
    pub delay_compensation_s: f64,
}

impl MassEstimatorParams {
    /// Loads and checks a settings file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p: Self = read_toml(path)?;
        let c = Checker::new(path);
        check!(c, range_open_low, p.forgetting, 0.9, 1.0, "")?;
        check!(c, range_open_low, p.initial_covariance_kg2, 0.0, 1e8, "kg^2")?;
        check!(c, range_open_low, p.filter_time_constant_s, 0.0, 10.0, "s")?;
        check!(c, range, p.min_excitation_mps2, 0.0, 10.0, "m/s^2")?;
        check!(c, range, p.min_speed_mps, 0.0, 30.0, "m/s")?;
        check!(c, range, p.max_ratio, 1.0, 5.0, "")?;
        check!(c, range_open_low, p.grade_forgetting, 0.5, 1.0, "")?;
        check!(c, range, p.delay_compensation_s, 0.0, 2.0, "s")?;
        Ok(p)
    }
}

/// Recursive least squares for one parameter, the mass, with forgetting and gating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassEstimator {
    p: MassEstimatorParams,
    nominal_kg: f64,
    mass_kg: f64,
    covariance_kg2: f64,
    /// Low-passed force (N) and regressor (m/s^2); `None` before the first sample.
    filtered: Option<(f64, f64)>,
}

impl MassEstimator {
    /// Starting from the nominal mass.
    pub fn new(p: MassEstimatorParams, nominal_kg: f64) -> Self {
        Self {
            p,
            nominal_kg,
            mass_kg: nominal_kg,
            covariance_kg2: p.initial_covariance_kg2,
            filtered: None,
        }
    }

    /// The estimate, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// One sample: drive force `force_n` (N) against the regressor `regressor_mps2`
    /// (`a + g sin(theta) + g mu_r cos(theta)`), over `dt_s`; `informative` is whether
    /// the car was driving on the accelerator short of its limit. Returns whether the
    /// estimate was updated.
    pub fn update(&mut self, force_n: f64, regressor_mps2: f64, speed_mps: f64, informative: bool, dt_s: f64) -> bool {
        if !(force_n.is_finite() && regressor_mps2.is_finite()) {
            return false;
        }
        let alpha = dt_s / (self.p.filter_time_constant_s + dt_s);
        let (y, phi) = match self.filtered {
            None => (force_n, regressor_mps2),
            Some((y, phi)) => (y + alpha * (force_n - y), phi + alpha * (regressor_mps2 - phi)),
        };
        self.filtered = Some((y, phi));
        if !informative || speed_mps < self.p.min_speed_mps || phi.abs() < self.p.min_excitation_mps2 {
            return false;
        }
        let p = self.covariance_kg2 / self.p.forgetting;
        let gain = p * phi / (1.0 + phi * p * phi);
        let (lo, hi) = (self.nominal_kg / self.p.max_ratio, self.nominal_kg * self.p.max_ratio);
        self.mass_kg = (self.mass_kg + gain * (y - phi * self.mass_kg)).clamp(lo, hi);
        self.covariance_kg2 = ((1.0 - gain * phi) * p).min(self.p.initial_covariance_kg2);
        true
    }

    /// Back to the nominal mass and the initial covariance.
    pub fn reset(&mut self) {
        *self = Self::new(self.p, self.nominal_kg);
    }
}

/// The road's grade from the force balance, given the mass estimate: the second
/// parameter of Vahidi et al.'s multiple-forgetting least squares. With the mass
/// known, `F / m - a = g (sin(theta) + mu_r cos(theta))` has the regressor `g`, so the
/// recursive estimate of `s = sin(theta) + mu_r cos(theta)` is an exponentially
/// forgetting mean of `(F / m - a) / g` over the informative samples (the same low-pass
/// as the mass's on `F` and `a`); held otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GradeEstimator {
    forgetting: f64,
    rolling_resistance: f64,
    /// Weighted sums of the samples and of the weights; `None` before the first.
    sums: Option<(f64, f64)>,
}

impl GradeEstimator {
    /// No estimate yet; `forgetting` per update, `rolling_resistance` mu_r.
    pub fn new(forgetting: f64, rolling_resistance: f64) -> Self {
        Self {
            forgetting,
            rolling_resistance,
            sums: None,
        }
    }

    /// One sample: drive force `force_n` (N, low-passed), acceleration `accel_mps2`
    /// (low-passed), the mass estimate; only `informative` ones count.
    pub fn update(&mut self, force_n: f64, accel_mps2: f64, mass_kg: f64, informative: bool) {
        if !(informative && force_n.is_finite() && accel_mps2.is_finite() && mass_kg > 0.0) {
            return;
        }
        let sample = (force_n / mass_kg - accel_mps2) / STANDARD_GRAVITY_MPS2;
        let (num, den) = self.sums.unwrap_or((0.0, 0.0));
        self.sums = Some((self.forgetting * num + sample, self.forgetting * den + 1.0));
    }

    /// The grade estimate, rad (uphill positive), if there is one: `theta` with
    /// `sin(theta) + mu_r cos(theta) = s`.
    pub fn grade_rad(&self) -> Option<f64> {
        let (num, den) = self.sums?;
        let s = num / den;
        let norm = (1.0 + self.rolling_resistance * self.rolling_resistance).sqrt();
        Some((s / norm).clamp(-1.0, 1.0).asin() - self.rolling_resistance.atan())
    }
}

/// Absorbs the rounding of a sum of step lengths against the window, s (far below any
/// control period).
const WINDOW_ROUNDING_S: f64 = 1e-9;

/// The demanded accelerations of the last `window_s` (an actuator's dead time): what
/// they will add to the speed once they act.
#[derive(Debug, Clone, PartialEq)]
pub struct DemandPipeline {
    window_s: f64,
    /// Demanded acceleration (m/s^2) and its step length (s), oldest first.
    demands: VecDeque<(f64, f64)>,
    held_s: f64,
}

impl DemandPipeline {
    /// An empty pipeline `window_s` long (0: compensates nothing).
    pub fn new(window_s: f64) -> Self {
        Self {
            window_s,
            demands: VecDeque::new(),
            held_s: 0.0,
        }
    }

    /// A step of `dt_s` demanding `accel_mps2`; demands older than the window leave.
    pub fn push(&mut self, accel_mps2: f64, dt_s: f64) {
        if self.window_s <= 0.0 || !accel_mps2.is_finite() {
            return;
        }
        self.demands.push_back((accel_mps2, dt_s));
        self.held_s += dt_s;
        // A step is kept while any of it lies inside the window.
        while let Some(&(_, oldest_s)) = self.demands.front() {
            if self.held_s - oldest_s < self.window_s - WINDOW_ROUNDING_S {
                break;
            }
            self.demands.pop_front();
            self.held_s -= oldest_s;
        }
    }

    /// The speed the pipeline's demands add, m/s.
    pub fn speed_gain_mps(&self) -> f64 {
        self.demands.iter().map(|(a, dt)| a * dt).sum()
    }

    /// Empty again.
    pub fn clear(&mut self) {
        self.demands.clear();
        self.held_s = 0.0;
    }
}

/// GA-SDC with the mass it estimates.
pub struct AdaptiveGaSdc {
    inner: GaSdc,
    model: LongitudinalModel,
    estimator: MassEstimator,
    grade: GradeEstimator,
    use_grade_estimate: bool,
    /// Low-passed drive force (N) and acceleration (m/s^2) for the grade estimate.
    filtered: Option<(f64, f64)>,
    filter_time_constant_s: f64,
    /// The drive force and mode of the last step's command.
    last: Option<(f64, Mode, bool)>,
    /// The grade estimate of the last step, rad.
    last_grade_rad: f64,
    /// GA-SDC's demands still in the actuator's pipeline.
    demanded: DemandPipeline,
}

impl AdaptiveGaSdc {
    /// GA-SDC with tunables `params` and the estimator's `estimator` settings, starting
    /// from `model`'s mass.
    pub fn new(params: GaSdcParams, estimator: MassEstimatorParams, model: LongitudinalModel) -> Self {
        Self {
            inner: GaSdc::new(params, model.clone()),
            estimator: MassEstimator::new(estimator, model.mass_kg),
            grade: GradeEstimator::new(estimator.grade_forgetting, model.rolling_resistance),
            use_grade_estimate: estimator.use_grade_estimate,
            filtered: None,
            filter_time_constant_s: estimator.filter_time_constant_s,
            model,
            last: None,
            last_grade_rad: 0.0,
            demanded: DemandPipeline::new(estimator.delay_compensation_s),
        }
    }

    /// The mass estimate, kg.
    pub fn mass_est_kg(&self) -> f64 {
        self.estimator.mass_kg()
    }

    /// The force balance's grade estimate, rad (the estimator's grade until there is one).
    pub fn grade_est_rad(&self, m: &Measurements) -> f64 {
        self.grade.grade_rad().unwrap_or(m.grade_rad)
    }
}

impl Controller for AdaptiveGaSdc {
    fn name(&self) -> &str {
        "ga-sdc-adaptive"
    }
    fn reset(&mut self) {
        self.inner.reset();
        self.estimator.reset();
        self.inner.set_mass_kg(self.estimator.mass_kg());
        self.grade = GradeEstimator::new(self.grade.forgetting, self.grade.rolling_resistance);
        self.filtered = None;
        self.last = None;
        self.last_grade_rad = 0.0;
        self.demanded.clear();
    }
    fn on_plan(&mut self, plan: &Plan, m: &Measurements) {
        self.inner.on_plan(plan, m)
    }
    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        // The balance behind the last command: what it asked of the motor, what the car did.
        if let Some((force_n, mode, saturated)) = self.last {
            let g = STANDARD_GRAVITY_MPS2;
            let regressor =
                m.accel_mps2 + g * m.grade_rad.sin() + g * self.model.rolling_resistance * m.grade_rad.cos();
            let informative = mode == Mode::Drive && !saturated;
            // What accelerated the chassis against gravity and rolling: the wheel force
            // less what spun up the wheels and the rotor and less the air's drag (both
            // known from the vehicle file, whatever the load).
            let force_n = force_n - self.model.spin_mass_kg * m.accel_mps2 - self.model.drag_force_n(m.speed_mps);
            if self
                .estimator
                .update(force_n, regressor, m.speed_mps, informative, dt_s)
            {
                self.inner.set_mass_kg(self.estimator.mass_kg());
            }
            let alpha = dt_s / (self.filter_time_constant_s + dt_s);
            let (f, a) = match self.filtered {
                None => (force_n, m.accel_mps2),
                Some((f, a)) => (f + alpha * (force_n - f), a + alpha * (m.accel_mps2 - a)),
            };
            self.filtered = Some((f, a));
            // The grade may also learn while coasting (no force) and braking (the force
            // asked of the brakes), unsaturated; the mass only while driving.
            let known = !saturated && m.speed_mps >= self.estimator.p.min_speed_mps;
            self.grade.update(f, a, self.estimator.mass_kg(), known);
        }
        self.last_grade_rad = self.grade_est_rad(m);
        let seen = Measurements {
            grade_rad: if self.use_grade_estimate {
                self.last_grade_rad
            } else {
                m.grade_rad
            },
            speed_mps: m.speed_mps + self.demanded.speed_gain_mps(),
            ..*m
        };
        let out = self.inner.step(&seen, dt_s);
        self.demanded.push(self.inner.last_step().accel_mps2, dt_s);
        let force_n = match out.mode {
            Mode::Drive => self.model.drive_force_n(out.command.pedal, m.speed_mps),
            // Braking: the (negative) force GA-SDC asked the brakes for, which the model's
            // inversion gave them unless they saturated.
            Mode::Brake => self.inner.last_step().force_n.min(0.0),
            Mode::Coast => 0.0,
        };
        let saturated = out.command.pedal >= 1.0 || out.command.brake >= 1.0;
        self.last = Some((force_n, out.mode, saturated));
        out
    }
    fn signal_names(&self) -> Vec<String> {
        let mut names = self.inner.signal_names();
        names.push("mass_est_kg".into());
        names.push("grade_est_rad".into());
        names
    }
    fn signals(&self, out: &mut Vec<f64>) {
        self.inner.signals(out);
        out.push(self.estimator.mass_kg());
        out.push(self.last_grade_rad);
    }
}

/// Registers `ga-sdc-adaptive`: GA-SDC's tunables from `controllers/ga-sdc.toml`, the
/// estimator's from `controllers/ga-sdc-adaptive.toml`.
pub fn register(registry: &mut ControllerRegistry) {
    registry.register(
        "ga-sdc-adaptive",
        "GA-SDC estimating the car's mass online (recursive least squares, gated)",
        |ctx| {
            let ga_path = ctx.data_dir.join("controllers/ga-sdc.toml");
            let est_path = ctx.settings_file("ga-sdc-adaptive.toml");
            let params = GaSdcParams::load(&ga_path)?;
            let estimator = MassEstimatorParams::load(&est_path)?;
            Ok(PreparedController::new(vec![ga_path, est_path], move |model| {
                Box::new(AdaptiveGaSdc::new(params.clone(), estimator, model))
            }))
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: MassEstimatorParams = MassEstimatorParams {
        forgetting: 0.999,
        initial_covariance_kg2: 1e6,
        filter_time_constant_s: 0.5,
        min_excitation_mps2: 0.2,
        min_speed_mps: 1.0,
        max_ratio: 2.0,
        grade_forgetting: 0.99,
        use_grade_estimate: false,
        delay_compensation_s: 0.0,
    };

    /// On a synthetic drive with known mass (1500 kg) and grade, starting 20 % low, the
    /// estimate converges to the truth.
    #[test]
    fn converges_on_a_synthetic_drive() {
        let g = STANDARD_GRAVITY_MPS2;
        let (truth, mu) = (1500.0, 0.015);
        let mut e = MassEstimator::new(P, 1200.0);
        let dt = 0.01;
        for k in 0..3000 {
            let t = k as f64 * dt;
            let accel = 0.5 + 0.4 * (0.7 * t).sin();
            let grade = 0.05 * (0.2 * t).sin();
            let phi = accel + g * grade.sin() + g * mu * grade.cos();
            e.update(truth * phi, phi, 10.0, true, dt);
        }
        assert!((e.mass_kg() - truth).abs() < 0.005 * truth, "{}", e.mass_kg());
    }

    /// On a synthetic drive of known mass and a grade `0.05 sin(0.2 t)` rad, the force
    /// balance's grade follows the truth as a first-order lag of time constant
    /// `dt / (1 - forgetting)` = 1 s does: its error amplitude is at most
    /// `A w tau / sqrt(1 + (w tau)^2)` = 0.0098 rad (+5 % for the start-up); without
    /// informative samples it holds.
    #[test]
    fn grade_follows_the_truth_and_holds() {
        let g = STANDARD_GRAVITY_MPS2;
        let (truth_kg, mu) = (1500.0, 0.015);
        let mut mass = MassEstimator::new(P, 1200.0);
        let mut grade = GradeEstimator::new(P.grade_forgetting, mu);
        let dt = 0.01;
        let mut worst = 0.0_f64;
        for k in 0..6000 {
            let t = k as f64 * dt;
            let accel = 0.5 + 0.4 * (0.7 * t).sin();
            let theta = 0.05 * (0.2 * t).sin();
            let phi = accel + g * theta.sin() + g * mu * theta.cos();
            let force = truth_kg * phi;
            mass.update(force, phi, 10.0, true, dt);
            grade.update(force, accel, mass.mass_kg(), true);
            if t > 30.0 {
                worst = worst.max((grade.grade_rad().unwrap() - theta).abs());
            }
        }
        let (amplitude, w, tau) = (0.05, 0.2, dt / (1.0 - P.grade_forgetting));
        let lag = amplitude * w * tau / (1.0 + (w * tau).powi(2)).sqrt();
        assert!(worst <= 1.05 * lag, "{worst} against the lag's {lag}");
        let held = grade.grade_rad();
        for _ in 0..1000 {
            grade.update(1e5, 5.0, 1500.0, false);
        }
        assert_eq!(grade.grade_rad(), held);
        assert_eq!(GradeEstimator::new(0.99, mu).grade_rad(), None);
    }

    /// The pipeline of a 0.1 s dead time holds exactly the last 0.1 s of demands: after
    /// 0.3 s of 1 m/s^2 then 0.05 s of -2 m/s^2 (10 ms steps) the speed still to come is
    /// 0.05 x 1 - 0.05 x 2 = -0.05 m/s; without a dead time it is zero.
    #[test]
    fn demand_pipeline_holds_the_dead_time() {
        let mut p = DemandPipeline::new(0.1);
        let mut none = DemandPipeline::new(0.0);
        for k in 0..35 {
            let a = if k < 30 { 1.0 } else { -2.0 };
            p.push(a, 0.01);
            none.push(a, 0.01);
        }
        assert!((p.speed_gain_mps() + 0.05).abs() < 1e-12, "{}", p.speed_gain_mps());
        assert_eq!(none.speed_gain_mps(), 0.0);
        p.clear();
        assert_eq!(p.speed_gain_mps(), 0.0);
    }

    /// Without excitation (a regressor under the gate, or braking) the estimate holds,
    /// whatever the force says.
    #[test]
    fn holds_without_excitation() {
        let mut weak = MassEstimator::new(P, 1200.0);
        let mut braking = MassEstimator::new(P, 1200.0);
        for _ in 0..5000 {
            assert!(!weak.update(5000.0, 0.1, 10.0, true, 0.01));
            assert!(!braking.update(5000.0, 1.0, 10.0, false, 0.01));
        }
        assert_eq!((weak.mass_kg(), braking.mass_kg()), (1200.0, 1200.0));
    }

    /// The estimate stays within `max_ratio` of the nominal mass, and bad numbers are
    /// ignored.
    #[test]
    fn bounded_and_finite() {
        let mut e = MassEstimator::new(P, 1000.0);
        for _ in 0..5000 {
            e.update(1e7, 1.0, 10.0, true, 0.01);
        }
        assert_eq!(e.mass_kg(), 2000.0);
        assert!(!e.update(f64::NAN, 1.0, 10.0, true, 0.01));
        assert_eq!(e.mass_kg(), 2000.0);
    }
}
