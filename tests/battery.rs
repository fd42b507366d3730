//! An empty battery: no power, no torque, at any speed; the run
//! ends as a failure naming the distance, its trace kept.

use std::fs;

use crate::common;

use gradbed::experiment::Experiment;
use gradbed::sim::SimErrorKind;
use tempfile::TempDir;

/// The 2016 Leaf with its battery at `soc` at the start, as a vehicle file in `dir`.
fn leaf_at(dir: &TempDir, soc: f64) -> std::path::PathBuf {
    let text = fs::read_to_string(common::vehicle_path("leaf-2016")).unwrap();
    assert!(
        text.contains("initial_soc = 0.9"),
        "the shipped Leaf's initial_soc moved: update the test"
    );
    let path = dir.path().join("leaf-low.toml");
    fs::write(
        &path,
        text.replace("initial_soc = 0.9", &format!("initial_soc = {soc}")),
    )
    .unwrap();
    path
}

/// The vehicle file at `vehicle` driven by GA-SDC up the 5 % grade at cruise
/// (`slope-5pct`, `cruise-60s`): the experiment and its outcome.
fn climb(vehicle: &std::path::Path) -> (Experiment, gradbed::experiment::Outcome) {
    let exp = Experiment::builder()
        .data_dir(common::root())
        .vehicle(vehicle.to_str().unwrap())
        .terrain("slope-5pct")
        .scenario("cruise-60s")
        .build()
        .unwrap();
    let mut c = exp.controller(&common::registry(), "ga-sdc").unwrap();
    let outcome = exp.run(&mut *c).unwrap();
    (exp, outcome)
}

/// The run drew (net of regen) at most the open-circuit energy of `charge` (a fraction
/// of the capacity) at state of charge `soc`, and more than 90 % of it.
fn assert_drew_the_charge(exp: &Experiment, outcome: &gradbed::experiment::Outcome, soc: f64, charge: f64) {
    let battery = exp.platform().vehicle.battery.as_ref().unwrap();
    let ocv_bound_j = battery.ocv_v(soc) * charge * battery.capacity_ah * 3600.0;
    let e = &outcome.summary.energy;
    let drawn_j = (e.battery_discharge_mj.unwrap() - e.battery_regen_mj.unwrap()) * 1e6;
    assert!(
        drawn_j <= ocv_bound_j && drawn_j > 0.9 * ocv_bound_j,
        "drew {drawn_j} J, bound {ocv_bound_j} J"
    );
}

/// A Leaf starting with 0.2 % charge (59 Wh of its 30 kWh) climbing a 5 % grade at
/// cruise: the state of charge reaches 0 within the run and the run ends there as a
/// battery-empty failure naming the distance driven; the charge drawn is the
/// battery's 0.2 % of 82 Ah (the state of charge integrates the current), and the
/// terminal energy is at most the open-circuit voltage's over that charge.
#[test]
fn an_empty_battery_ends_the_run() {
    let dir = TempDir::new().unwrap();
    let (exp, outcome) = climb(&leaf_at(&dir, 0.002));
    let failure = outcome
        .failure
        .clone()
        .expect("the battery should run out within the run");
    let SimErrorKind::BatteryEmpty { distance_m, .. } = failure.kind else {
        panic!("expected an empty battery, got {failure}");
    };
    let s = &outcome.summary;
    eprintln!("{}; energy {:?}", s.error.as_deref().unwrap_or(""), s.energy);
    assert!(
        s.error.as_deref().unwrap().starts_with("battery empty at t = "),
        "{:?}",
        s.error
    );
    assert!(failure.t_s < 55.0 && distance_m > 10.0, "{failure}");
    assert_eq!(s.energy.final_soc, Some(0.0));
    assert_drew_the_charge(&exp, &outcome, 0.002, 0.002);
}

/// A battery with a reserve (`min_soc = 0.05`) is empty at 5 %: the Leaf starting at
/// 5.2 % on the 5 % grade runs out within the run, at a final state of charge of 5 %
/// (to within one step's charge), having drawn at most the open-circuit energy of the
/// 0.2 % above the reserve; a vehicle file whose start is at or below its reserve is
/// refused naming the key.
#[test]
fn a_reserve_is_where_the_battery_is_empty() {
    let dir = TempDir::new().unwrap();
    let vehicle = leaf_at(&dir, 0.052);
    let text = fs::read_to_string(&vehicle).unwrap();
    let with_reserve = |soc_line: &str| text.replace("initial_soc = 0.052", &format!("{soc_line}\nmin_soc = 0.05"));
    let path = dir.path().join("leaf-reserve.toml");
    fs::write(&path, with_reserve("initial_soc = 0.052")).unwrap();
    let (exp, outcome) = climb(&path);
    let failure = outcome
        .failure
        .clone()
        .expect("the battery should reach its reserve within the run");
    assert!(
        matches!(failure.kind, SimErrorKind::BatteryEmpty { min_soc, .. } if min_soc == 0.05),
        "{failure}"
    );
    assert!(
        failure.to_string().contains("state of charge 5.0 %, its minimum"),
        "{failure}"
    );
    let s = &outcome.summary;
    let final_soc = s.energy.final_soc.unwrap();
    assert!((0.0499..=0.05).contains(&final_soc), "{final_soc}");
    assert_drew_the_charge(&exp, &outcome, 0.052, 0.002);
    fs::write(&path, with_reserve("initial_soc = 0.05")).unwrap();
    let e = gradbed::platform::Platform::load(&path).err().unwrap().to_string();
    assert!(
        e.contains("battery.initial_soc") && e.contains("must be above battery.min_soc (0.05)"),
        "{e}"
    );
}

/// `gradbed run` on an empty battery exits 1 (a failed run) and keeps the trace up to
/// the moment the battery ran out.
#[test]
fn the_cli_exits_1_and_keeps_the_trace() {
    let dir = TempDir::new().unwrap();
    let vehicle = leaf_at(&dir, 0.002);
    let csv = dir.path().join("t.csv");
    let out = common::gradbed(&[
        "run",
        "--vehicle",
        vehicle.to_str().unwrap(),
        "--terrain",
        "slope-5pct",
        "--scenario",
        "cruise-60s",
        "--no-record",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", common::describe(&out));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("the battery is empty"),
        "{}",
        common::describe(&out)
    );
    let rows = fs::read_to_string(&csv).unwrap().lines().count();
    assert!(rows > 100, "{rows} rows kept");
}

/// The usable energy of `battery` from state of charge `soc` down to 0: the capacity
/// times the open-circuit voltage's integral over the charge (the trapezoid rule on a
/// fine grid of the piecewise-linear OCV curve), Wh.
fn usable_wh(battery: &gradbed::vehicle::electric::BatteryParams, soc: f64) -> f64 {
    let n = 10_000;
    let h = soc / n as f64;
    let volts: f64 = (0..n)
        .map(|k| 0.5 * (battery.ocv_v(k as f64 * h) + battery.ocv_v((k + 1) as f64 * h)) * h)
        .sum();
    battery.capacity_ah * volts
}

/// A range test (SAE J1634's multi-cycle test): the 2016 Leaf from 20 % charge drives
/// the UDDS back to back until its battery is empty. The run ends there without a
/// failure (exit 0), and the range it reports is within 15 % of the hand calculation
/// usable energy / consumption: the capacity times the OCV's integral from 0 to 20 %,
/// over the summary's battery Wh/km. The JSON summary carries the range, and the
/// recording the "battery empty" event.
#[test]
fn a_range_test_drives_the_cycle_until_the_battery_is_empty() {
    let dir = TempDir::new().unwrap();
    let vehicle = leaf_at(&dir, 0.2);
    let json = dir.path().join("range.json");
    let csv = dir.path().join("range.csv");
    let out = common::gradbed(&[
        "run",
        "--vehicle",
        vehicle.to_str().unwrap(),
        "--scenario",
        "range-udds",
        "--controller",
        "ga-sdc",
        "--no-record",
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", common::describe(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("range (battery empty)"), "{stdout}");
    let summary: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    let range = &summary["range"];
    assert_eq!(range["battery_empty"], true, "{range}");
    assert!(summary["error"].is_null(), "{}", summary["error"]);
    let range_km = range["range_km"].as_f64().unwrap();
    let wh_per_km = summary["energy"]["battery_wh_per_km"].as_f64().unwrap();
    let battery = gradbed::platform::Platform::load(&vehicle)
        .unwrap()
        .vehicle
        .battery
        .unwrap();
    let usable = usable_wh(&battery, 0.2);
    let hand_km = usable / wh_per_km;
    eprintln!(
        "Leaf from 20 % on UDDS: range {range_km:.2} km in {:.2} cycles ({:.0} s); hand: {usable:.0} Wh / {wh_per_km:.1} Wh/km = {hand_km:.2} km",
        range["cycles"].as_f64().unwrap(),
        range["time_s"].as_f64().unwrap()
    );
    assert!(range["cycles"].as_f64().unwrap() > 1.0, "{range}");
    assert!(
        (range_km - hand_km).abs() <= 0.15 * hand_km,
        "{range_km} km vs {hand_km} km"
    );
    // The trace is kept to the end.
    let rows = fs::read_to_string(&csv).unwrap().lines().count();
    assert!(
        rows as f64 > 100.0 * range["time_s"].as_f64().unwrap() * 0.9,
        "{rows} rows"
    );
}

/// A range test needs a battery: the e2o file without one is refused before the run.
#[test]
fn a_range_test_without_a_battery_is_refused() {
    let text = fs::read_to_string(common::vehicle_path("e2o")).unwrap();
    assert!(
        !text.contains("[battery]"),
        "the shipped e2o has a battery now: pick a vehicle without one"
    );
    let out = common::gradbed(&["run", "--vehicle", "e2o", "--scenario", "range-udds", "--no-record"]);
    assert_eq!(out.status.code(), Some(2), "{}", common::describe(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("a range test needs a vehicle with a [battery]"),
        "{}",
        common::describe(&out)
    );
}
