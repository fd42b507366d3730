//! `ga-sdc-adaptive` on the e2o whose true mass is 20 % off the
//! vehicle file's: the estimate converges and tracking improves on GA-SDC's.

use crate::common;

use gradbed::control::model::LongitudinalModel;
use gradbed::control::{ControllerRegistry, SettingsContext};
use gradbed::experiment::{Experiment, Outcome};

/// Runs `controller` (built with the vehicle file's nominal model) on cruise-60s over
/// the undulating road, the plant's mass `mass_factor` times the file's.
fn run(controller: &str, mass_factor: f64) -> (Outcome, f64) {
    let mut platform = common::platform("e2o");
    let nominal = LongitudinalModel::from_vehicle(&platform.vehicle);
    platform.vehicle.chassis.mass_kg *= mass_factor;
    let truth = platform.vehicle.chassis.mass_kg;
    let exp = Experiment::builder()
        .data_dir(common::root())
        .platform(platform)
        .vehicle_name("e2o")
        .terrain("undulating")
        .scenario("cruise-60s")
        .build()
        .unwrap();
    let root = common::root();
    let ctx = SettingsContext::new(&root, "e2o");
    let mut c = ControllerRegistry::builtin().build(controller, &ctx, nominal).unwrap();
    let mut columns = Vec::new();
    struct Capture<'a>(&'a mut Vec<(f64, f64)>, Option<usize>);
    impl gradbed::record::Sink for Capture<'_> {
        fn row(&mut self, row: &gradbed::record::RecordRow) -> Result<(), gradbed::record::SinkError> {
            let i = *self.1.get_or_insert_with(|| {
                row.names
                    .iter()
                    .position(|c| c == "ctrl_mass_est_kg")
                    .unwrap_or(usize::MAX)
            });
            if let Some(v) = row.values.get(i) {
                self.0.push((row.t_s, *v));
            }
            Ok(())
        }
        fn finish(&mut self) -> Result<(), gradbed::record::SinkError> {
            Ok(())
        }
    }
    let outcome = exp.run_with(&mut *c, &mut Capture(&mut columns, None)).unwrap();
    let at_30 = columns.iter().find(|(t, _)| *t >= 30.0).map_or(f64::NAN, |&(_, m)| m);
    (outcome, at_30 / truth)
}

/// From a 20 % mass error either way, the estimate is within 5 % of the true mass by
/// 30 s into cruise-60s, and the RMS error is below GA-SDC's with the same error.
#[test]
fn mass_estimate_converges_and_tracking_improves() {
    for factor in [1.2, 0.8] {
        let (adaptive, ratio) = run("ga-sdc-adaptive", factor);
        let (plain, _) = run("ga-sdc", factor);
        let (a, p) = (
            adaptive.summary.metrics.rms_error_kmh.unwrap(),
            plain.summary.metrics.rms_error_kmh.unwrap(),
        );
        println!("true mass x{factor}: estimate / truth at 30 s = {ratio:.4}; RMS {a:.3} km/h against GA-SDC's {p:.3}");
        assert!((ratio - 1.0).abs() < 0.05, "x{factor}: estimate / truth = {ratio}");
        assert!(a < p, "x{factor}: {a} against {p}");
    }
}
