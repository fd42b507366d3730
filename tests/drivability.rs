//! The run's warnings: a controller that chatters between
//! accelerator and brake is flagged in the summary, its JSON, compare's table and a
//! sweep's thresholds; a drive cycle the vehicle cannot follow by the EPA band rule is
//! flagged with what limits the vehicle.

use std::fs;

use crate::common;

use gradbed::experiment::{Experiment, RunSummary, RunWarning};
use gradbed::metrics::CHATTER_REVERSALS_PER_MIN;
use tempfile::TempDir;

fn summary(vehicle: &str, terrain: &str, scenario: &str, controller: &str) -> RunSummary {
    let exp = Experiment::builder()
        .data_dir(common::root())
        .vehicle(vehicle)
        .terrain(terrain)
        .scenario(scenario)
        .build()
        .unwrap();
    let mut c = exp.controller(&common::registry(), controller).unwrap();
    let s = exp.run(&mut *c).unwrap().summary;
    assert!(s.error.is_none(), "{controller}: {:?}", s.error);
    s
}

fn chatter(s: &RunSummary) -> Option<f64> {
    s.warnings.iter().find_map(|w| match w {
        RunWarning::Chatter { reversals_per_min, .. } => Some(*reversals_per_min),
        _ => None,
    })
}

/// GA-SDC on cruise-60s (e2o, undulating road) switches pedals about 100 times a
/// minute, above the 20 of the drivability limit, and its summary says so with the
/// rate it measured; `smooth:ga-sdc` on the same run stays under the limit and is not
/// flagged.
#[test]
fn a_chattering_controller_is_flagged_and_a_smooth_one_is_not() {
    let raw = summary("e2o", "undulating", "cruise-60s", "ga-sdc");
    let rate = raw.metrics.reversals_per_min.unwrap();
    let reversals = raw.metrics.pedal_brake_reversals.unwrap() as f64;
    // The rate is the count over the run's minutes (its 10 ms rows from t = 0).
    let minutes = raw.sim_time_s / 60.0;
    assert!(
        (rate - reversals / minutes).abs() < 1e-9 * rate,
        "{rate} vs {reversals} in {minutes} min"
    );
    assert!(rate > CHATTER_REVERSALS_PER_MIN, "ga-sdc: {rate} reversals a minute");
    assert_eq!(chatter(&raw), Some(rate), "{:?}", raw.warnings);
    let json = serde_json::to_value(&raw).unwrap();
    assert_eq!(json["warnings"][0]["kind"], "chatter", "{json}");
    assert_eq!(json["warnings"][0]["limit_per_min"], CHATTER_REVERSALS_PER_MIN);

    let smooth = summary("e2o", "undulating", "cruise-60s", "smooth:ga-sdc");
    let smooth_rate = smooth.metrics.reversals_per_min.unwrap();
    assert!(smooth_rate <= CHATTER_REVERSALS_PER_MIN, "smooth:ga-sdc: {smooth_rate}");
    assert!(smooth.warnings.is_empty(), "{:?}", smooth.warnings);
}

/// `gradbed run` prints the rate beside the count and a warning line naming the limit;
/// `--max-reversals-per-min` makes the chatter a failed run (exit 1).
#[test]
fn run_prints_the_chatter_warning_and_can_fail_on_it() {
    let args = ["run", "--scenario", "cruise-60s", "--no-record"];
    let out = common::gradbed(&args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", common::describe(&out));
    assert!(text.contains("a minute; drivable up to 20)"), "{text}");
    assert!(
        text.contains("warning: the controller switched between accelerator and brake"),
        "{text}"
    );
    let mut gated = args.to_vec();
    gated.extend(["--max-reversals-per-min", "20"]);
    let out = common::gradbed(&gated);
    assert_eq!(out.status.code(), Some(1), "{}", common::describe(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("pedal/brake reversals"),
        "{}",
        common::describe(&out)
    );
}

/// A sweep gates on drivability: a threshold on `reversals_per_min` at 20 a minute is
/// breached by GA-SDC (exit 1) and met by `smooth:ga-sdc` alone (exit 0).
#[test]
fn a_sweep_threshold_on_reversals_per_minute() {
    let dir = TempDir::new().unwrap();
    let sweep = |controllers: &str| {
        format!(
            "description = \"drivability\"\nseed = 1\nsamples = 1\nfailure_rms_error_kmh = 50.0\n\
             [axes]\nscenario = [\"cruise-60s\"]\ncontroller = [{controllers}]\n\
             [[thresholds]]\nname = \"drivable\"\nmetric = \"reversals_per_min\"\nstatistic = \"max\"\nmax = 20.0\n"
        )
    };
    for (name, controllers, code) in [
        ("raw", "\"ga-sdc\", \"smooth:ga-sdc\"", 1),
        ("smooth", "\"smooth:ga-sdc\"", 0),
    ] {
        let path = dir.path().join(format!("{name}.toml"));
        fs::write(&path, sweep(controllers)).unwrap();
        let out_path = dir.path().join(format!("{name}.jsonl"));
        let out = common::gradbed(&[
            "stress",
            path.to_str().unwrap(),
            "--out",
            out_path.to_str().unwrap(),
            "--no-plots",
        ]);
        assert_eq!(out.status.code(), Some(code), "{name}: {}", common::describe(&out));
    }
}

/// The e2o cannot follow UDDS (it needs 91.3 km/h; the e2o tops out at its maker's
/// 81 km/h): the run warns, naming the top speed; the 2016 Leaf, which can, is not
/// warned (driven by `smooth:ga-sdc`, which does not chatter either).
#[test]
fn a_cycle_beyond_the_vehicle_is_flagged_with_what_limits_it() {
    let e2o = summary("e2o", "flat", "scenarios/cycles/udds.csv", "smooth:ga-sdc");
    let reason = e2o
        .warnings
        .iter()
        .find_map(|w| match w {
            RunWarning::CycleBeyondVehicle { cycle, reason } => Some((cycle.clone(), reason.clone())),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no cycle warning: {:?}", e2o.warnings));
    assert_eq!(reason.0, "udds");
    assert!(
        reason.1.contains("needs 91.3 km/h, its top speed is 81.0 km/h"),
        "{}",
        reason.1
    );
    let q = e2o.drive_quality.as_ref().unwrap();
    assert!(q.time_outside_band_s.unwrap() > 10.0, "{q:?}");

    let leaf = summary("leaf-2016", "flat", "scenarios/cycles/udds.csv", "smooth:ga-sdc");
    assert!(leaf.warnings.is_empty(), "{:?}", leaf.warnings);
}
