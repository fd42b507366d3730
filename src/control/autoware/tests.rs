//! The unit tests of `autoware-pid`.

use super::map::PedalMap;
use super::*;

fn params() -> AutowarePidParams {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    AutowarePidParams::load(&root.join("controllers/autoware-pid.toml")).unwrap()
}

/// A map in which pedal travel is acceleration / 3 and brake travel deceleration / 8.
fn linear_map() -> Arc<AccelBrakeMap> {
    let speeds = vec![0.0, 30.0];
    Arc::new(AccelBrakeMap {
        accel: PedalMap {
            speeds_mps: speeds.clone(),
            pedals: vec![0.0, 1.0],
            accel_mps2: vec![vec![0.0, -0.001], vec![3.0, 2.999]],
        },
        brake: PedalMap {
            speeds_mps: speeds,
            pedals: vec![0.0, 1.0],
            accel_mps2: vec![vec![0.0, -0.001], vec![-8.0, -8.001]],
        },
    })
}

fn controller() -> AutowarePid {
    AutowarePid::new(params(), linear_map())
}

fn at(speed_mps: f64) -> Measurements {
    Measurements {
        speed_mps,
        ..Measurements::default()
    }
}

fn plan(reference_mps: f64, target_mps: f64, horizon_s: f64) -> Plan {
    Plan {
        target_mps,
        horizon_s,
        issued_s: 0.0,
        reference_mps,
    }
}

/// It starts STOPPED and holds the brake; a plan that moves off (its profile is at
/// rest at its first instant, so from the second) keeps it stopped for one more
/// cycle (the steer-convergence check), then it drives.
#[test]
fn stopped_to_drive_takes_one_extra_cycle() {
    let mut c = controller();
    let out = c.step(&at(0.0), 0.01);
    assert_eq!(c.state(), ControlState::Stopped);
    assert_eq!(out.mode, crate::types::Mode::Brake);
    c.on_plan(&plan(0.0, 5.0, 5.0), &at(0.0));
    c.step(&at(0.0), 0.01);
    assert_eq!(c.state(), ControlState::Stopped, "the plan is at rest at its start");
    c.step(&at(0.0), 0.01);
    assert_eq!(c.state(), ControlState::Stopped, "the first departing cycle keeps it");
    let out = c.step(&at(0.0), 0.01);
    assert_eq!(c.state(), ControlState::Drive);
    // The command leaves the brake hold at max_acc_cmd_diff (50 m/s^3, 0.5 m/s^2 a
    // step): from stopped_acc (-3.4) the accelerator is on within 8 steps.
    assert_eq!(out.mode, crate::types::Mode::Brake);
    let mut prev = c.prev_out_acc;
    let steps = (1..20)
        .find(|_| {
            let mode = c.step(&at(0.0), 0.01).mode;
            assert!(c.prev_out_acc - prev <= 0.5 + 1e-12, "{prev} -> {}", c.prev_out_acc);
            prev = c.prev_out_acc;
            mode == crate::types::Mode::Drive
        })
        .unwrap();
    assert!(steps <= 8, "{steps}");
}

/// Driving towards a stop: STOPPING once the stop point is within 0.5 m, STOPPED
/// once the car has stood for 0.1 s; back to DRIVE from STOPPING only when the stop
/// point moves more than 1.5 m ahead.
#[test]
fn drive_stopping_stopped_and_back() {
    let mut c = controller();
    c.on_plan(&plan(5.0, 5.0, 1.0), &at(5.0));
    for _ in 0..50 {
        c.step(&at(5.0), 0.01);
    }
    assert_eq!(c.state(), ControlState::Drive);
    // A stop 0.5 * 1 m/s * 1.6 s = 0.8 m ahead: not yet.
    c.on_plan(&plan(1.0, 0.0, 1.6), &at(1.0));
    c.step(&at(1.0), 0.01);
    assert_eq!(c.state(), ControlState::Drive);
    // 0.4 m ahead: stopping.
    c.on_plan(&plan(1.0, 0.0, 0.8), &at(1.0));
    c.step(&at(1.0), 0.01);
    assert_eq!(c.state(), ControlState::Stopping);
    // A stop 1.25 m ahead does not end the stopping (it needs 1.5 m) ...
    c.on_plan(&plan(1.0, 0.0, 2.5), &at(1.0));
    c.step(&at(1.0), 0.01);
    assert_eq!(c.state(), ControlState::Stopping);
    // ... standing for 0.1 s does.
    c.on_plan(&plan(0.0, 0.0, 1.0), &at(0.0));
    for _ in 0..9 {
        c.step(&at(0.0), 0.01);
        assert_eq!(c.state(), ControlState::Stopping);
    }
    c.step(&at(0.0), 0.01);
    c.step(&at(0.0), 0.01);
    assert_eq!(c.state(), ControlState::Stopped);
    // And from STOPPING, a plan that moves on more than 1.5 m ahead drives.
    let mut c = controller();
    c.state = ControlState::Stopping;
    c.on_plan(&plan(1.0, 1.0, 1.0), &at(1.0));
    c.step(&at(1.0), 0.01);
    assert_eq!(c.state(), ControlState::Drive);
}

/// A car that runs more than 1.5 m past a plan at rest is an emergency: it brakes
/// towards `emergency_acc` at `emergency_jerk`, and it ends only in a stop.
#[test]
fn overshoot_is_an_emergency_until_stopped() {
    let mut c = controller();
    c.state = ControlState::Drive;
    c.on_plan(&plan(0.0, 0.0, 1.0), &at(3.0));
    let mut steps = 0;
    while c.state() != ControlState::Emergency {
        c.step(&at(3.0), 0.01);
        steps += 1;
        assert!(steps < 100, "no emergency after {steps} steps");
    }
    // On the first step past 1.5 m (3 cm a step).
    assert!(c.past_stop_m > 1.5 && c.past_stop_m - 0.03 <= 1.5, "{}", c.past_stop_m);
    let first = c.prev_raw_acc;
    c.step(&at(3.0), 0.01);
    assert!(
        (c.prev_raw_acc - (first - 3.0 * 0.01)).abs() < 1e-12,
        "jerk-limited ramp"
    );
    c.step(&at(2.0), 0.01);
    assert_eq!(c.state(), ControlState::Emergency);
    for _ in 0..11 {
        c.step(&at(0.0), 0.01);
    }
    assert_eq!(c.state(), ControlState::Stopped);
}

/// The PID's terms are limited one by one: a large error saturates P at max_p_effort
/// and the integral at max_i_effort, and the sum at max_out.
#[test]
fn pid_terms_are_limited() {
    let p = params();
    let mut pid = Pid::default();
    for _ in 0..10_000 {
        pid.calculate(&p, 10.0, 0.01, true);
    }
    assert!((p.ki * pid.integral - p.max_i_effort).abs() < 1e-12);
    let out = pid.calculate(&p, 10.0, 0.01, true);
    assert_eq!(out, p.max_out.min(p.max_p_effort + p.max_i_effort));
    // Without integration the integral holds.
    let held = pid.integral;
    pid.calculate(&p, -10.0, 0.01, false);
    assert_eq!(pid.integral, held);
}

/// Below `current_vel_threshold_pid_integration` the integral does not run (the
/// low-speed rule, `enable_integration_at_low_speed = false`); above it, it does.
#[test]
fn no_integration_at_low_speed() {
    let mut c = controller();
    c.state = ControlState::Drive;
    c.on_plan(&plan(0.4, 0.4, 1.0), &at(0.3));
    for _ in 0..300 {
        c.step(&at(0.3), 0.01);
    }
    assert_eq!(c.pid.integral, 0.0);
    c.on_plan(&plan(0.8, 0.8, 1.0), &at(0.6));
    c.step(&at(0.6), 0.01);
    assert!(c.pid.integral > 0.0);
}

/// Slope compensation adds g sin(pitch), the pitch low-passed and clamped to
/// +-0.1 rad: on a long 0.3 rad climb the command settles 9.81 sin(0.1) above flat.
#[test]
fn slope_compensation_is_clamped() {
    let run = |pitch_rad: f64| {
        let mut c = controller();
        c.state = ControlState::Drive;
        c.on_plan(&plan(5.0, 5.0, 1.0), &at(5.0));
        let m = Measurements {
            speed_mps: 5.0,
            pitch_rad,
            ..Measurements::default()
        };
        for _ in 0..2000 {
            c.step(&m, 0.01);
        }
        c.prev_out_acc
    };
    let (flat, climb) = (run(0.0), run(0.3));
    assert!((climb - flat - 9.81 * 0.1_f64.sin()).abs() < 1e-6, "{flat} {climb}");
}

/// The delay's prediction: with no commands yet, the measured acceleration held over
/// 0.17 s (stopping where the speed would reach zero); then the commands' history.
#[test]
fn delay_prediction() {
    let c = controller();
    let (v, d) = c.predict_after_delay(10.0, 1.0);
    assert!((v - 10.17).abs() < 1e-12 && (d - (1.7 + 0.5 * 0.17 * 0.17)).abs() < 1e-12);
    // Braking to a stop within the delay: stops at 0.1 s.
    let (v, d) = c.predict_after_delay(0.5, -5.0);
    assert!(v.abs() < 1e-12 && (d - 0.025).abs() < 1e-12, "{v} {d}");
    let mut c = controller();
    c.now_s = 1.0;
    c.acc_history.extend([(0.9, 1.0), (0.95, 2.0)]);
    let (v, _) = c.predict_after_delay(10.0, -9.0);
    assert!((v - (10.0 + 0.05 * 1.0 + 0.05 * 2.0)).abs() < 1e-12, "{v}");
}

/// The plan as a trajectory: the point a distance ahead along a ramp, and the stop
/// distance of a ramp to rest.
#[test]
fn plan_geometry() {
    let p = plan(10.0, 0.0, 4.0); // 20 m to rest at -2.5 m/s^2
    let (v, a) = point_at_distance(&p, 0.0, 11.25); // v^2 = 100 - 2 * 2.5 * 11.25
    assert!((v - 6.614378277661476).abs() < 1e-9 && a == -2.5, "{v}");
    assert_eq!(point_at_distance(&p, 0.0, 25.0), (0.0, 0.0));
    let mut c = controller();
    assert!((c.stop_distance(&p, 0.0, 10.0, 0.01) - 20.0).abs() < 1e-12);
    assert!(c.stop_distance(&plan(5.0, 5.0, 1.0), 0.0, 5.0, 0.01).is_infinite());
}
