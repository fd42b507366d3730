//! `autoware-pid`: its accel/brake map is the plant's own, measured
//! as Autoware's maps are, and the controller stops and starts through its states on
//! the paper's stop-and-go.

use crate::common;

use gradbed::control::autoware::map::AccelBrakeMap;
use gradbed::control::autoware::map_paths;
use gradbed::control::{ControlOutput, Controller, ControllerRegistry};
use gradbed::estimation::Measurements;
use gradbed::experiment::calibrate::{calibrate_map, CalibrationGrid, TrueSpeeds};
use gradbed::experiment::Experiment;
use gradbed::plan::Plan;
use gradbed::record::{RecordRow, Sink, SinkError};

fn shipped_map(vehicle: &str) -> AccelBrakeMap {
    let (a, b) = map_paths(&common::root(), vehicle);
    AccelBrakeMap::load(&a, &b).unwrap_or_else(|e| panic!("{e}"))
}

/// The shipped e2o map is what `gradbed calibrate --vehicle e2o` measures now (to the
/// file's four decimals): the map file and the plant agree, and the command in its
/// header regenerates it.
#[test]
fn the_shipped_map_is_a_fresh_calibration() {
    let base = Experiment::builder().data_dir(common::root()).vehicle("e2o");
    let exp = base
        .clone()
        .terrain("flat")
        .open_loop()
        .duration_s(1.0)
        .build()
        .unwrap();
    let grid = CalibrationGrid::for_vehicle(&exp.platform().vehicle);
    let fresh = calibrate_map(&base, &grid).unwrap();
    let shipped = shipped_map("e2o");
    for (what, a, b) in [
        ("accel", &fresh.accel, &shipped.accel),
        ("brake", &fresh.brake, &shipped.brake),
    ] {
        assert_eq!(a.pedals, b.pedals, "{what}");
        for (ra, rb) in a.accel_mps2.iter().zip(&b.accel_mps2) {
            for (x, y) in ra.iter().zip(rb) {
                assert!((x - y).abs() <= 5.1e-5, "{what}: {x} against the file's {y}");
            }
        }
    }
}

/// Asks the map for a fixed acceleration at every step.
struct MapDriver {
    map: AccelBrakeMap,
    accel_mps2: f64,
}

impl Controller for MapDriver {
    fn name(&self) -> &str {
        "map-driver"
    }
    fn reset(&mut self) {}
    fn on_plan(&mut self, _plan: &Plan, _m: &Measurements) {}
    fn step(&mut self, m: &Measurements, _dt_s: f64) -> ControlOutput {
        let p = self.map.pedals_for(self.accel_mps2, m.speed_mps);
        if p.accel > 0.0 {
            ControlOutput::drive(p.accel)
        } else {
            ControlOutput::brake(p.brake)
        }
    }
}

/// A car whose pedals come from its map for a wished acceleration accelerates (or
/// brakes) at that acceleration on flat ground: within 0.05 m/s^2 over seconds 1 to
/// 3, for +0.5, -0.5 and -3 m/s^2 from 10 m/s.
#[test]
fn the_map_gives_the_acceleration_asked_for() {
    for vehicle in ["e2o", "leaf-2016"] {
        for wish in [0.5, -0.5, -3.0] {
            let exp = Experiment::builder()
                .data_dir(common::root())
                .vehicle(vehicle)
                .terrain("flat")
                .open_loop()
                .duration_s(3.0)
                .initial_speed_mps(10.0)
                .build()
                .unwrap();
            let mut driver = MapDriver {
                map: shipped_map(vehicle),
                accel_mps2: wish,
            };
            let mut speeds = TrueSpeeds::default();
            exp.run_with(&mut driver, &mut speeds).unwrap();
            let got = (speeds.0[300] - speeds.0[100]) / 2.0;
            println!("{vehicle}: asked {wish} m/s^2, got {got:.4}");
            assert!((got - wish).abs() <= 0.05, "{vehicle}: asked {wish}, got {got} m/s^2");
        }
    }
}

/// The trace's `ctrl_state` column, and the true speeds.
#[derive(Default)]
struct States {
    states: Vec<f64>,
    speeds: Vec<f64>,
}

impl Sink for States {
    fn row(&mut self, row: &RecordRow) -> Result<(), SinkError> {
        let k = row
            .names
            .iter()
            .position(|n| n == "ctrl_state")
            .expect("a ctrl_state column");
        self.states.push(row.values[k]);
        self.speeds.push(row.state.v_mps);
        Ok(())
    }
    fn finish(&mut self) -> Result<(), SinkError> {
        Ok(())
    }
}

/// On the stop-and-go (0 -> 3 -> 0 -> 3 m/s, flat) it starts STOPPED, drives, stops
/// smoothly (STOPPING, then STOPPED while the plan is at rest), drives off again, and
/// is never in EMERGENCY; standing, the car does not roll.
#[test]
fn stop_and_go_runs_through_the_states() {
    let exp = Experiment::builder()
        .data_dir(common::root())
        .terrain("flat")
        .scenario("stop-and-go")
        .build()
        .unwrap();
    let mut c = exp.controller(&ControllerRegistry::builtin(), "autoware-pid").unwrap();
    let mut sink = States::default();
    let outcome = exp.run_with(&mut *c, &mut sink).unwrap();
    assert!(outcome.failure.is_none(), "{:?}", outcome.failure);
    let s = &sink.states;
    let mut sequence: Vec<f64> = Vec::new();
    for &x in s {
        if sequence.last() != Some(&x) {
            sequence.push(x);
        }
    }
    // DRIVE 0, STOPPING 1, STOPPED 2, EMERGENCY 3.
    assert_eq!(sequence, vec![2.0, 0.0, 1.0, 2.0, 0.0], "{sequence:?}");
    for (k, (&state, &v)) in s.iter().zip(&sink.speeds).enumerate() {
        if state == 2.0 && k > 0 {
            assert!(v.abs() < 0.02, "rolling at {v} m/s while STOPPED (row {k})");
        }
    }
    let m = &outcome.summary.metrics;
    println!("autoware-pid stop-and-go: RMS {:?} km/h", m.rms_error_kmh);
    assert!(m.rms_error_kmh.unwrap() < 1.0);
}
