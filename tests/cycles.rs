//! Drive cycles: the shipped cycles against their published figures, the
//! Leaf's road-load energies on UDDS against NREL FASTSim 3.1's, regenerative braking,
//! ambient air, graded and long cycles, and the CLI on bad cycle files.

use crate::common;

use std::path::Path;

use gradbed::control::ControllerRegistry;
use gradbed::experiment::{Experiment, Outcome};
use gradbed::plan::cycle::DriveCycle;
use gradbed::plan::SpeedReference;

/// The controller the Leaf's FASTSim check drives with: the closest trace follower,
/// the MPC with its first, cycle-tuned weights (RMSSE 0.05 km/h on UDDS; FASTSim follows the
/// trace exactly). The shipped MPC, smoothed since, draws 1.1 % less positive tractive
/// energy on the same cycle.
const CYCLE_CONTROLLER: &str = "mpc-issue-13";
/// FASTSim's default air density (its figure for 22 C at 180 m), kg/m^3.
const FASTSIM_AIR_DENSITY_KGPM3: f64 = 1.17285;

fn run(builder: gradbed::experiment::ExperimentBuilder, controller: &str) -> Outcome {
    let exp = builder.data_dir(common::root()).build().expect("the experiment builds");
    let mut c = exp
        .controller(&common::registry(), controller)
        .expect("the controller builds");
    let outcome = exp.run(&mut *c).expect("the run completes");
    assert!(outcome.failure.is_none(), "{:?}", outcome.failure);
    outcome
}

fn shipped(name: &str) -> DriveCycle {
    let path = common::root().join("scenarios/cycles").join(format!("{name}.csv"));
    DriveCycle::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Every shipped cycle has its published duration, distance and top speed
/// (scenarios/cycles/PROVENANCE.md gives each figure's source; the published
/// distances are rounded, so they are checked to 0.1 %).
#[test]
fn shipped_cycles_match_their_published_figures() {
    // (file, duration s, distance km, top speed km/h)
    let published = [
        ("udds", 1369.0, 11.99, 91.25),       // 7.45 mi, 56.7 mph (40 CFR 86 App. I)
        ("hwfet", 765.0, 16.51, 96.40),       // 10.26 mi, 59.9 mph (40 CFR 600 App. I)
        ("us06", 600.0, 12.89, 129.23),       // 8.01 mi, 80.3 mph; the table runs to 600 s
        ("wltc-class1", 1022.0, 8.091, 64.4), // GTR 15, Low1 + Medium1
        ("wltc-class2", 1800.0, 22.649, 123.1),
        ("wltc-class3b", 1800.0, 23.262, 131.3),
        ("nedc", 1180.0, 11.007, 120.0), // ECE R83: 4 x 1.013 km + 6.955 km
    ];
    for (name, duration_s, distance_km, top_kmh) in published {
        let c = shipped(name);
        assert_eq!(c.duration_s(), duration_s, "{name} duration");
        let km = c.distance_m() / 1000.0;
        assert!(
            (km - distance_km).abs() / distance_km < 1e-3,
            "{name}: {km} km against the published {distance_km} km"
        );
        let top = c.max_speed_mps() * 3.6;
        assert!((top - top_kmh).abs() < 0.1, "{name}: {top} km/h against {top_kmh} km/h");
    }
}

/// The Leaf on UDDS (flat road, FASTSim's air density) drives the cycle's distance and
/// the road-load energies of NREL FASTSim 3.1's 2016 Leaf on its UDDS: the reference
/// figures (11.990 km; positive tractive 5.441 MJ, net 2.875 MJ of which aero 1.337 MJ
/// and rolling 1.538 MJ) are FASTSim 3.1's outputs; and it stays
/// inside the EPA speed band throughout.
#[test]
fn leaf_on_udds_matches_fastsim_road_load_energies() {
    let outcome = run(
        Experiment::builder()
            .vehicle("leaf-2016")
            .terrain("flat")
            .scenario("udds")
            .air_density_kgpm3(FASTSIM_AIR_DENSITY_KGPM3),
        CYCLE_CONTROLLER,
    );
    let e = &outcome.summary.energy;
    let within = |what: &str, got: f64, want: f64, tol: f64| {
        assert!(
            ((got - want) / want).abs() <= tol,
            "{what}: {got:.4} against FASTSim's {want} ({:+.2} %)",
            (got / want - 1.0) * 100.0
        );
    };
    within("distance km", e.distance_m / 1000.0, 11.990, 0.003);
    within("positive tractive MJ", e.wheel_positive_mj, 5.441, 0.01);
    within("net tractive MJ", e.wheel_net_mj, 2.875, 0.01);
    within("aero MJ", e.aero_mj, 1.337, 0.01);
    within("rolling MJ", e.rolling_mj, 1.538, 0.01);
    let q = outcome.summary.drive_quality.expect("closed loop has drive quality");
    assert_eq!(q.time_outside_band_s, Some(0.0), "{q:?}");
}

/// Regenerative braking lowers the Leaf's battery energy per km on UDDS against the
/// same car braking on friction alone, and returns a share of what it drew.
#[test]
fn regen_lowers_battery_energy_per_km_on_udds() {
    let base = || {
        Experiment::builder()
            .vehicle("leaf-2016")
            .terrain("flat")
            .scenario("udds")
    };
    let with_regen = run(base(), "ga-sdc").summary.energy;
    let mut platform = common::platform("leaf-2016");
    platform.vehicle.regen = None;
    let friction_only = run(base().platform(platform).vehicle_name("leaf-2016"), "ga-sdc")
        .summary
        .energy;
    let (regen_wh, friction_wh) = (
        with_regen.battery_wh_per_km.unwrap(),
        friction_only.battery_wh_per_km.unwrap(),
    );
    let share = with_regen.regen_share.unwrap();
    println!(
        "UDDS battery: {regen_wh:.1} Wh/km with regen (recovered {:.1} %), {friction_wh:.1} Wh/km friction only",
        share * 100.0
    );
    assert!(regen_wh < 0.9 * friction_wh, "{regen_wh} against {friction_wh} Wh/km");
    assert!(share > 0.1 && share < 0.6, "{share}");
    assert_eq!(friction_only.shaft_regen_mj, 0.0);
    assert!(friction_only.friction_brake_mj > with_regen.friction_brake_mj);
}

/// Aerodynamic drag's work scales with the air density: the same drive at two
/// densities gives aero work in their ratio (to the small difference the drag makes
/// to the speed the controller tracks).
#[test]
fn aero_work_scales_with_air_density() {
    let aero = |rho: f64| {
        run(
            Experiment::builder()
                .vehicle("leaf-2016")
                .terrain("flat")
                .scenario("hwfet")
                .duration_s(300.0)
                .air_density_kgpm3(rho),
            "ga-sdc",
        )
        .summary
        .energy
        .aero_mj
    };
    let (low, high) = (aero(1.0), aero(1.2));
    assert!(((high / low) - 1.2).abs() < 0.002, "{high} / {low}");
}

/// A terrain file's `[ambient]` sets the air density: 22 C at 180 m is ISA's pressure
/// at 180 m over R T.
#[test]
fn terrain_ambient_sets_air_density() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("warm.toml");
    std::fs::write(
        &path,
        "description = \"flat, warm\"\n[surface]\nname = \"dry\"\nfriction_scale = 1.0\n[profile]\nkind = \"flat\"\n\
         [ambient]\ntemperature_c = 22.0\naltitude_m = 180.0\n",
    )
    .unwrap();
    let exp = Experiment::builder()
        .data_dir(common::root())
        .terrain(path.to_str().unwrap())
        .build()
        .unwrap();
    let p_pa = 101_325.0 * (1.0 - 0.0065 * 180.0 / 288.15_f64).powf(5.25588);
    let rho = p_pa / (287.058 * 295.15);
    assert!((exp.air_density_kgpm3() - rho).abs() < 1e-9);
    assert!((rho - 1.1710).abs() < 5e-4, "{rho}");
}

/// A cycle with a grade column drives its own road: the car climbs the cycle's grade.
#[test]
fn graded_cycle_builds_its_own_road() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hill.csv");
    let mut text = String::from("# a climb\ntime_s,speed_kmh,grade_pct\n");
    for t in 0..=60 {
        let v = if t < 10 { 4.0 * t as f64 } else { 40.0 };
        text.push_str(&format!("{t},{v},4.0\n"));
    }
    std::fs::write(&path, text).unwrap();
    let exp = Experiment::builder()
        .data_dir(common::root())
        .scenario(path.to_str().unwrap())
        .build()
        .unwrap();
    assert!(exp.terrain().name().contains("hill"));
    let grade = exp.terrain().grade_rad(300.0);
    assert!((grade - 0.04_f64.atan()).abs() < 1e-6, "{grade}");
    let registry = ControllerRegistry::builtin();
    let mut c = exp.controller(&registry, "ga-sdc").unwrap();
    let outcome = exp.run(&mut *c).unwrap();
    assert!(outcome.failure.is_none());
    // Climbing 4 % at 40 km/h: the RMS error stays small.
    assert!(outcome.summary.metrics.rms_error_kmh.unwrap() < 2.0);
    // A terrain given as well is refused: the cycle has its own.
    let err = Experiment::builder()
        .data_dir(common::root())
        .scenario(path.to_str().unwrap())
        .terrain("flat")
        .build()
        .err()
        .expect("refused");
    assert!(err.to_string().contains("its own road"), "{err}");
}

/// A cycle of over 3 hours (UDDS driven eight times, `repeat = 8`) loads and runs to its end.
#[test]
fn three_hour_cycle_runs() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("udds-x8.toml");
    let csv = common::root().join("scenarios/cycles/udds.csv");
    std::fs::write(
        &path,
        format!(
            "description = \"UDDS eight times\"\ncycle = {:?}\nrepeat = 8\n",
            csv.to_str().unwrap()
        ),
    )
    .unwrap();
    let cycle = DriveCycle::load(&path).unwrap();
    assert_eq!(cycle.duration_s(), 8.0 * 1369.0);
    let outcome = run(
        Experiment::builder()
            .vehicle("leaf-2016")
            .terrain("flat")
            .scenario(path.to_str().unwrap()),
        "ga-sdc",
    );
    assert!((outcome.summary.sim_time_s - 8.0 * 1369.0).abs() < 0.02);
    assert!((outcome.summary.energy.distance_m / 1000.0 - 8.0 * 11.99).abs() < 1.0);
}

/// A malformed cycle CSV is refused by the CLI with exit 2, naming the file and line.
#[test]
fn bad_cycle_files_exit_2_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "time_s,speed_mps\n0,0\n1,5\n1,6\n",
            "line 4",
            "greater than the row before",
        ),
        ("time_s,speed_mps\n0,0\n1,-5\n", "line 3", "must be in [0, 100]"),
        ("time_s,velocity\n0,0\n1,5\n", "line 1", "header row"),
        ("time_s,speed\n0,0\n1,5\n", "line 1", "speed_unit"),
        ("time_s,speed_kmh\n0,0\n1,abc\n", "line 3", "not a finite number"),
        (
            "# only a comment\ntime_s,speed_mph\n0,0\n",
            "line 3",
            "at least 2 data rows",
        ),
    ];
    for (k, (text, line, why)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{k}.csv"));
        std::fs::write(&path, text).unwrap();
        let out = common::gradbed(&["run", "--scenario", path.to_str().unwrap(), "--no-record"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {stderr}");
        assert!(
            stderr.contains(&path.display().to_string()) && stderr.contains(line) && stderr.contains(why),
            "{text}: {stderr}"
        );
    }
    // A name that is neither a scenario nor a shipped cycle lists both.
    let out = common::gradbed(&["run", "--scenario", "no-such-cycle", "--no-record"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr.contains("cycles: ") && stderr.contains("udds"), "{stderr}");
}

/// The mph, km/h and m/s columns name one trace: the same cycle in each unit loads to
/// the same speeds.
#[test]
fn speed_units_convert() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        DriveCycle::load(&p).unwrap()
    };
    let mph = write("a.csv", "time_s,speed_mph\n0,0\n10,10\n");
    let kmh = write("b.csv", "time_s,speed_kmh\n0,0\n10,16.09344\n");
    let mps = write("c.csv", "time_s,speed_mps\n0,0\n10,4.4704\n");
    for c in [&mph, &kmh, &mps] {
        assert!((c.speed_at(10.0) - 4.4704).abs() < 1e-12);
    }
    assert!(Path::new(&common::root().join("scenarios/cycles/PROVENANCE.md")).is_file());
}

/// A route profile (speed by distance) is followed by where the car is: the car slows
/// to the lower limit on the stretch that has it, whenever it gets there.
#[test]
fn route_profile_is_followed_by_station() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("limits.csv");
    std::fs::write(
        &path,
        "# 50 km/h, a 30 km/h zone from 300 to 500 m, 50 again, stop at 900 m\n\
         station_m,speed_kmh\n0,50\n250,50\n300,30\n500,30\n550,50\n850,50\n900,0\n",
    )
    .unwrap();
    let exp = Experiment::builder()
        .data_dir(common::root())
        .terrain("flat")
        .scenario(path.to_str().unwrap())
        .initial_speed_mps(50.0 / 3.6)
        .build()
        .unwrap();
    let registry = ControllerRegistry::builtin();
    let mut c = exp.controller(&registry, "pid-ff").unwrap();
    let outcome = exp.run(&mut *c).unwrap();
    assert!(outcome.failure.is_none(), "{:?}", outcome.failure);
    // The reference passed through the zone as the car drove it, and the car followed.
    let last = outcome.samples.last().unwrap();
    assert!(
        last.v_ref_mps < 0.5 && last.v_mps < 0.5,
        "the route ends at rest: {last:?}"
    );
    let zone: Vec<_> = outcome
        .samples
        .iter()
        .filter(|s| (s.v_ref_mps - 30.0 / 3.6).abs() < 1e-9)
        .collect();
    assert!(zone.len() > 100, "{} rows at the zone's 30 km/h", zone.len());
    let worst = zone.iter().map(|s| (s.v_mps - s.v_ref_mps).abs()).fold(0.0, f64::max);
    assert!(worst * 3.6 < 5.0, "{} km/h off in the zone", worst * 3.6);
    let rms = outcome.summary.metrics.rms_error_kmh.unwrap();
    assert!(rms < 3.0, "RMS {rms} km/h against the route's speeds");
    assert!(
        (outcome.summary.energy.distance_m - 900.0).abs() < 20.0,
        "{}",
        outcome.summary.energy.distance_m
    );
}

/// Which cycles a vehicle can follow: the e2o's 85 km/h top speed rules out UDDS
/// (91 km/h); the Leaf follows UDDS within the EPA band at full power; a trace asking
/// 4 m/s^2 for 5 s (to 72 km/h) leaves the e2o (under 2 m/s^2 at best) far behind.
#[test]
fn cycle_fit_names_the_shortfall() {
    use gradbed::experiment::cycle_fit;
    let rho = gradbed::AIR_DENSITY_KGPM3;
    let e2o = common::vehicle("e2o");
    let leaf = common::vehicle("leaf-2016");
    let err = cycle_fit(&e2o, &shipped("udds"), rho).unwrap_err();
    assert!(err.contains("top speed"), "{err}");
    assert!(cycle_fit(&leaf, &shipped("udds"), rho).is_ok());
    let sprint = DriveCycle::new(
        "sprint",
        vec![0.0, 5.0, 20.0],
        vec![0.0, 20.0, 0.0],
        None,
        Default::default(),
    )
    .unwrap();
    let err = cycle_fit(&e2o, &sprint, rho).unwrap_err();
    assert!(err.contains("behind the trace"), "{err}");
}

/// On a constant target (the set-point's hold from t = 0) the inertial-work and
/// speed-change ratings are undefined (their target sums are 0) and reported as none,
/// while the others and RMSSE are still given.
#[test]
fn undefined_ratings_leave_the_others() {
    let outcome = run(Experiment::builder().terrain("flat").scenario("set-point"), "ga-sdc");
    let q = outcome.summary.drive_quality.unwrap();
    assert!(
        q.rmsse_kmh.is_some() && q.dr_pct.is_some() && q.er_pct.is_some(),
        "{q:?}"
    );
    assert_eq!((q.iwr_pct, q.ascr_pct), (None, None), "{q:?}");
}
