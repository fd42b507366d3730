//! Smooth actuation: `smooth:NAME` cuts every built-in controller's
//! pedal/brake reversals at least tenfold on cruise-60s (e2o, undulating road) for at
//! most 10 % more RMS error (controllers/smooth.toml's settings).

use crate::common;

use gradbed::control::ControllerRegistry;
use gradbed::experiment::Experiment;

fn run(controller: &str) -> (f64, f64) {
    let exp = Experiment::builder()
        .data_dir(common::root())
        .terrain("undulating")
        .scenario("cruise-60s")
        .build()
        .unwrap();
    let mut c = exp.controller(&common::registry(), controller).unwrap();
    let s = exp.run(&mut *c).unwrap().summary;
    assert!(s.error.is_none(), "{:?}", s.error);
    let q = s.drive_quality.unwrap();
    (s.metrics.rms_error_kmh.unwrap(), q.reversals_per_min.unwrap())
}

/// Each of the built-in controllers, smoothed, reverses at most a tenth as
/// often as it does alone, and its RMS error grows by at most 10 %. (The MPC has since
/// smoothed itself: see the next test.)
#[test]
fn smoothing_cuts_reversals_tenfold_for_little_error() {
    for name in ["ga-sdc", "pid", "pid-ff", "mpc-issue-13"] {
        let (rms, reversals) = run(name);
        let (smooth_rms, smooth_reversals) = run(&format!("smooth:{name}"));
        println!("{name}: {reversals:.1} -> {smooth_reversals:.1} reversals/min, RMS {rms:.3} -> {smooth_rms:.3} km/h");
        assert!(
            smooth_reversals * 10.0 <= reversals,
            "{name}: {reversals} -> {smooth_reversals}"
        );
        assert!(smooth_rms <= 1.1 * rms, "{name}: {rms} -> {smooth_rms} km/h");
    }
}

/// The MPC with its own input-rate penalty and terminal cost reverses no more often
/// than the adaptive GA-SDC and less than with its first, cycle-tuned weights,
/// for at most 1 % more RMS error; smoothing it further still reverses less, for at
/// most 10 % more RMS error.
#[test]
fn the_mpcs_input_rate_penalty_smooths_it() {
    let (before_rms, before) = run("mpc-issue-13");
    let (rms, reversals) = run("mpc");
    let (_, adaptive) = run("ga-sdc-adaptive");
    assert!(
        reversals <= adaptive,
        "mpc {reversals} against ga-sdc-adaptive {adaptive}"
    );
    let (smooth_rms, smooth_reversals) = run("smooth:mpc");
    println!("ga-sdc-adaptive {adaptive:.1}; mpc: {before:.1} -> {reversals:.1} -> {smooth_reversals:.1} reversals/min, RMS {before_rms:.3} -> {rms:.3} -> {smooth_rms:.3} km/h");
    assert!(reversals < before, "{before} -> {reversals}");
    assert!(rms <= 1.01 * before_rms, "{before_rms} -> {rms} km/h");
    assert!(smooth_reversals < reversals, "{reversals} -> {smooth_reversals}");
    assert!(smooth_rms <= 1.1 * rms, "{rms} -> {smooth_rms} km/h");
}

/// `smooth:` wraps any name the registry resolves, and refuses an unknown one.
#[test]
fn smooth_names_resolve() {
    let registered: Vec<String> = ControllerRegistry::builtin()
        .names()
        .into_iter()
        .map(String::from)
        .collect();
    assert!(ControllerRegistry::names_controller(&registered, "smooth:ga-sdc"));
    assert!(ControllerRegistry::names_controller(
        &registered,
        "smooth:exec:python3 x.py"
    ));
    assert!(!ControllerRegistry::names_controller(&registered, "smooth:nope"));
    let exp = Experiment::builder().data_dir(common::root()).build().unwrap();
    let err = exp
        .controller(&ControllerRegistry::builtin(), "smooth:nope")
        .err()
        .unwrap();
    assert!(err.to_string().contains("unknown controller `nope`"), "{err}");
}
