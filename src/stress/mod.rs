//! Stress sweeps of gradient robustness: many closed-loop runs over axes of road
//! difficulty and model error, in parallel, resumable, shardable, with a report.
//!
//! - [`sweep`]: the sweep file and its checks.
//! - [`Sweep::case`]: run `index` of a sweep, its parameters and seed (pure: the same
//!   index always gives the same case, whatever the thread count or order).
//! - [`results`]: the JSONL result file: one whole line per finished run; resume and
//!   merge with a canonical sort.
//! - [`execute`]: runs the missing cases of a shard on a thread pool, streaming lines.
//! - [`report`]: statistics per controller and axis value, failures, thresholds.
//! - [`plot`]: PNG and SVG plots beside the results.
//!
//! The engine does not know how a case is simulated: the command line hands it a
//! runner ([`execute::CaseRunner`]), so the engine's tests need no physics.

pub mod execute;
pub mod plot;
pub mod report;
pub mod results;
pub mod sweep;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Distribution as _;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

pub use sweep::{Axis, AxisKind, AxisName, AxisValues, Distribution, Sweep};

/// The parameters of one run: a value for every axis.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseParams {
    /// Vehicle NAME.
    pub vehicle: String,
    /// Scenario NAME.
    pub scenario: String,
    /// Controller name.
    pub controller: String,
    /// Generated road kind: `sine` or `fractal`.
    pub road: String,
    /// Peak road grade, %.
    pub grade_amplitude_pct: f64,
    /// Road wavelength (fractal: longest), m.
    pub wavelength_m: f64,
    /// Controller model's mass error, %.
    pub mass_error_pct: f64,
    /// Controller model's rolling-resistance error, %.
    pub rolling_resistance_error_pct: f64,
    /// Road friction scale.
    pub friction_scale: f64,
    /// Sensor noise scale.
    pub noise_scale: f64,
    /// Added actuator dead time, s.
    pub actuator_delay_s: f64,
    /// Planner rate, Hz (`None`: the scenario's own).
    pub planner_rate_hz: Option<f64>,
}

impl CaseParams {
    /// The value of a numeric axis (`None` for text axes and a default planner rate).
    pub fn number(&self, axis: AxisName) -> Option<f64> {
        Some(match axis {
            AxisName::GradeAmplitudePct => self.grade_amplitude_pct,
            AxisName::WavelengthM => self.wavelength_m,
            AxisName::MassErrorPct => self.mass_error_pct,
            AxisName::RollingResistanceErrorPct => self.rolling_resistance_error_pct,
            AxisName::FrictionScale => self.friction_scale,
            AxisName::NoiseScale => self.noise_scale,
            AxisName::ActuatorDelayS => self.actuator_delay_s,
            AxisName::PlannerRateHz => return self.planner_rate_hz,
            AxisName::Vehicle | AxisName::Scenario | AxisName::Controller | AxisName::Road => return None,
        })
    }

    /// The value of a text axis (`None` for numeric axes).
    pub fn text(&self, axis: AxisName) -> Option<&str> {
        Some(match axis {
            AxisName::Vehicle => &self.vehicle,
            AxisName::Scenario => &self.scenario,
            AxisName::Controller => &self.controller,
            AxisName::Road => &self.road,
            _ => return None,
        })
    }

    /// The value of any axis, as text (numbers in Rust's shortest round-trip form).
    pub fn label(&self, axis: AxisName) -> String {
        match (self.text(axis), self.number(axis)) {
            (Some(t), _) => t.to_owned(),
            (None, Some(x)) => format!("{x}"),
            (None, None) => "scenario's".to_owned(),
        }
    }

    fn set_number(&mut self, axis: AxisName, x: f64) {
        match axis {
            AxisName::GradeAmplitudePct => self.grade_amplitude_pct = x,
            AxisName::WavelengthM => self.wavelength_m = x,
            AxisName::MassErrorPct => self.mass_error_pct = x,
            AxisName::RollingResistanceErrorPct => self.rolling_resistance_error_pct = x,
            AxisName::FrictionScale => self.friction_scale = x,
            AxisName::NoiseScale => self.noise_scale = x,
            AxisName::ActuatorDelayS => self.actuator_delay_s = x,
            AxisName::PlannerRateHz => self.planner_rate_hz = Some(x),
            AxisName::Vehicle | AxisName::Scenario | AxisName::Controller | AxisName::Road => {}
        }
    }

    fn set_text(&mut self, axis: AxisName, s: &str) {
        let slot = match axis {
            AxisName::Vehicle => &mut self.vehicle,
            AxisName::Scenario => &mut self.scenario,
            AxisName::Controller => &mut self.controller,
            AxisName::Road => &mut self.road,
            _ => return,
        };
        s.clone_into(slot);
    }
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Run index in `0..sweep.runs()`.
    pub index: u64,
    /// Which draw (`index % samples`): every grid cell's draw `k` shares its seed and
    /// drawn values (common random numbers), so controllers meet the same roads and noise.
    pub sample: u64,
    /// The run's seed: sensor noise and the fractal road.
    pub seed: u64,
    /// The axis values.
    pub params: CaseParams,
}

impl Sweep {
    /// Run `index` (must be below [`Sweep::runs`]).
    ///
    /// The last axis in canonical order varies fastest over the grid cells; the draw is
    /// innermost. The run's random numbers come from ChaCha8 stream `k` of the sweep
    /// seed, `k` the draw number (with `common_draws`, the default) or the run index:
    /// its first word is the run seed, then one value per distribution axis in
    /// canonical order.
    pub fn case(&self, index: u64) -> Case {
        let sample = index % self.samples;
        let mut cell = index / self.samples;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(if self.common_draws { sample } else { index });
        let seed = rng.next_u64();
        let mut params = CaseParams::default();
        // Grid: mixed radix, last axis fastest.
        for axis in self.axes.iter().rev() {
            let n = axis.values.grid_len() as u64;
            let k = (cell % n) as usize;
            cell /= n;
            match &axis.values {
                AxisValues::Text(v) => params.set_text(axis.name, &v[k]),
                AxisValues::Numbers(v) => params.set_number(axis.name, v[k]),
                AxisValues::Distribution(_) | AxisValues::ScenarioDefault => {}
            }
        }
        // Draws, in canonical order.
        for axis in &self.axes {
            if let AxisValues::Distribution(d) = axis.values {
                params.set_number(axis.name, draw(&mut rng, d, axis.name.kind()));
            }
        }
        Case {
            index,
            sample,
            seed,
            params,
        }
    }

    /// A fingerprint of the inputs that decide the runs' results: gradbed's version, the
    /// sweep's seed, samples, rates and axes, and the bytes of the data files the runs
    /// read (`data_files`, e.g. vehicles, scenarios, controller settings). Thresholds,
    /// plots and the failure rule are left out, so changing them needs no rerun. The
    /// code is not in it beyond the version: results of a changed build go to a new file.
    pub fn fingerprint(&self, data_files: &[(String, Vec<u8>)]) -> String {
        let mut h = Sha256::new();
        h.update(format!(
            "gradbed-sweep-v1 gradbed={} seed={} samples={} common_draws={} control_rate_hz={} cell_size_m={}\n",
            env!("CARGO_PKG_VERSION"),
            self.seed,
            self.samples,
            self.common_draws,
            self.control_rate_hz,
            self.cell_size_m
        ));
        for axis in &self.axes {
            h.update(format!("{}={:?}\n", axis.name.key(), axis.values));
        }
        for (name, bytes) in data_files {
            h.update(format!("{name} {}\n", bytes.len()));
            h.update(bytes);
        }
        h.finalize().iter().take(8).map(|b| format!("{b:02x}")).collect()
    }
}

fn draw(rng: &mut ChaCha8Rng, d: Distribution, kind: AxisKind) -> f64 {
    let (lo, hi) = match kind {
        AxisKind::Number { lo, hi, .. } => (lo, hi),
        AxisKind::Text => (f64::NEG_INFINITY, f64::INFINITY),
    };
    match d {
        Distribution::Uniform { lo, hi } => rand_distr::Uniform::new(lo, hi).map_or(lo, |u| u.sample(rng)),
        Distribution::Normal { mean, std } => {
            let Ok(n) = rand_distr::Normal::new(mean, std) else {
                return mean;
            };
            // Redrawn until inside the axis's range; the mean is inside it, so this
            // ends quickly (the cap only guards a pathological std).
            for _ in 0..1000 {
                let x = n.sample(rng);
                if (lo..=hi).contains(&x) {
                    return x;
                }
            }
            mean
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn sweep(text: &str) -> Sweep {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(text.as_bytes()).unwrap();
        Sweep::load(f.path()).unwrap()
    }

    /// The grid numbers runs with the last axis fastest and the draw innermost; every
    /// cell's draw k has the same seed.
    #[test]
    fn cases_enumerate_the_grid() {
        let s = sweep(
            "description = \"t\"\nseed = 5\nsamples = 2\nfailure_rms_error_kmh = 1.0\n\
             [axes]\ncontroller = [\"ga-sdc\", \"pid\"]\ngrade_amplitude_pct = { from = 0, to = 4, step = 2 }\n",
        );
        assert_eq!(s.runs(), 12);
        let c = s.case(0);
        assert_eq!(
            (c.params.controller.as_str(), c.params.grade_amplitude_pct, c.sample),
            ("ga-sdc", 0.0, 0)
        );
        let c = s.case(3);
        assert_eq!(
            (c.params.controller.as_str(), c.params.grade_amplitude_pct, c.sample),
            ("ga-sdc", 2.0, 1)
        );
        let c = s.case(7);
        assert_eq!(
            (c.params.controller.as_str(), c.params.grade_amplitude_pct, c.sample),
            ("pid", 0.0, 1)
        );
        assert_eq!(s.case(1).seed, s.case(7).seed);
        assert_ne!(s.case(0).seed, s.case(1).seed);
        assert_eq!(s.case(7), s.case(7));
    }

    /// Distribution axes are drawn per sample, inside their range, the same for every
    /// grid cell, and a uniform draw's mean is near the interval's middle.
    #[test]
    fn distributions_are_drawn_per_sample() {
        let s = sweep(
            "description = \"t\"\nseed = 9\nsamples = 400\nfailure_rms_error_kmh = 1.0\n\
             [axes]\ncontroller = [\"ga-sdc\", \"pid\"]\nmass_error_pct = { uniform = [-20, 20] }\n\
             friction_scale = { normal = [1.0, 0.5] }\n",
        );
        let draws: Vec<f64> = (0..400).map(|i| s.case(i).params.mass_error_pct).collect();
        assert!(draws.iter().all(|x| (-20.0..20.0).contains(x)));
        let mean = draws.iter().sum::<f64>() / 400.0;
        // std of the mean: 40 / sqrt(12 * 400) = 0.58; 3 sigma.
        assert!(mean.abs() < 1.8, "mean {mean}");
        assert!((0..400).all(|i| (0.05..=2.0).contains(&s.case(i).params.friction_scale)));
        assert_eq!(
            s.case(3).params,
            CaseParams {
                controller: "ga-sdc".into(),
                ..s.case(403).params
            }
        );
    }

    fn load_err(text: &str) -> String {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(text.as_bytes()).unwrap();
        Sweep::load(f.path()).unwrap_err().to_string()
    }

    /// Step ranges end exactly at `to` despite rounding; a range that repeats a value
    /// or makes too many values is refused with the key named.
    #[test]
    fn ranges_are_exact_and_checked() {
        let head = "description = \"t\"\nseed = 1\nfailure_rms_error_kmh = 1.0\n[axes]\n";
        let s = sweep(&format!(
            "{head}friction_scale = {{ from = 0.1, to = 0.3, step = 0.1 }}\n"
        ));
        let AxisValues::Numbers(v) = &s.axis(AxisName::FrictionScale).values else {
            panic!()
        };
        assert_eq!(v.len(), 3);
        assert_eq!(*v.last().unwrap(), 0.3);
        let e = load_err(&format!(
            "{head}grade_amplitude_pct = {{ from = 2, to = 2, count = 3 }}\n"
        ));
        assert!(e.contains("axes.grade_amplitude_pct[1]") && e.contains("twice"), "{e}");
        let e = load_err(&format!(
            "{head}grade_amplitude_pct = {{ from = 0, to = 10, step = 1e-20 }}\n"
        ));
        assert!(
            e.contains("axes.grade_amplitude_pct.step") && e.contains("more than"),
            "{e}"
        );
        let e = load_err(&format!("{head}[plots]\nx = \"controller\"\n"));
        assert!(e.contains("plots.x") && e.contains("numeric"), "{e}");
    }

    /// With `common_draws = false` every run has its own seed and draws, from its run
    /// index; still the same for the same index.
    #[test]
    fn independent_draws_follow_the_run_index() {
        let s = sweep(
            "description = \"t\"\nseed = 5\nsamples = 2\ncommon_draws = false\nfailure_rms_error_kmh = 1.0\n\
             [axes]\ncontroller = [\"ga-sdc\", \"pid\"]\nmass_error_pct = { uniform = [-20, 20] }\n",
        );
        assert_ne!(s.case(0).seed, s.case(2).seed);
        assert_ne!(s.case(0).params.mass_error_pct, s.case(2).params.mass_error_pct);
        assert_eq!(s.case(3), s.case(3));
    }
}
