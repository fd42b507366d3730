//! The pinned trace: the 60 s open-loop drive `gradbed bench` times (the e2o at pedal
//! 0.7 on terrains/undulating.toml, 1 kHz physics, the run loop's default periods)
//! against a reference committed under tests/data/, so that work on the step's speed
//! cannot change the physics unnoticed.
//!
//! Every 100 ms the test takes t, station, z, speed, pitch, the chassis' linear and
//! angular velocity, each wheel's spin, normal load and longitudinal force, and the
//! motor's speed and torque, each as the hex of its f64 bits. It compares them with
//! the reference within the free-body tolerance the physics tests use for two ways of
//! making the same step (tests/physics.rs: 1e-9, there absolute in m, m/s, rad; here
//! relative to `max(|reference|, 1)`, so a normal load of 3 kN may move by 3 uN): the
//! step's arithmetic may be regrouped (e.g. `cos(atan x)` as `1 / sqrt(1 + x^2)`), which
//! moves the last bits. It also prints how many values are bit-identical.
//!
//! The reference was written with the code before the world-reuse changes:
//! `GRADBED_PIN_WRITE=1 cargo test --release --test pinned_trace` rewrites it (only do
//! that for a deliberate change of the physics, and say so in the commit).

use crate::common;

use gradbed::run_loop::{run_open_loop, RunPeriods};
use gradbed::sim::{SimConfig, Simulation, VehicleState};
use gradbed::types::PedalCommand;

const DURATION_S: f64 = 60.0;
/// Samples of the run loop (every 10 ms) kept: every tenth, 100 ms apart.
const KEEP_EVERY: usize = 10;
const TOLERANCE: f64 = 1e-9;

fn reference_path() -> std::path::PathBuf {
    common::root().join("tests/data/pinned_trace_undulating_60s.txt")
}

/// The columns of one kept sample.
const COLUMNS: &str =
    "t_s x_m z_m v_mps pitch_rad vx vy vz wx wy wz motor_speed_radps motor_torque_nm omega[4] fz_n[4] fx_n[4]";

fn row(s: &VehicleState) -> Vec<f64> {
    let v = s.linvel_world_mps;
    let w = s.angvel_world_radps;
    let mut r = vec![
        s.t_s,
        s.x_m,
        s.z_m,
        s.v_mps,
        s.pitch_rad,
        v.x,
        v.y,
        v.z,
        w.x,
        w.y,
        w.z,
        s.motor_speed_radps,
        s.motor_torque_nm,
    ];
    r.extend(s.wheels.iter().map(|w| w.omega_radps));
    r.extend(s.wheels.iter().map(|w| w.fz_n));
    r.extend(s.wheels.iter().map(|w| w.fx_n));
    r
}

/// The drive as `gradbed bench` makes it, its kept samples' rows.
fn drive() -> Vec<Vec<f64>> {
    let vehicle = common::vehicle("e2o");
    let terrain = common::terrain("undulating");
    let config = SimConfig::for_duration(&vehicle, DURATION_S, 0.0);
    let mut sim = Simulation::new(vehicle, terrain, &config);
    let command = PedalCommand::pedals(0.7, 0.0);
    let mut rows = Vec::new();
    let mut k = 0;
    run_open_loop(
        &mut sim,
        DURATION_S,
        RunPeriods::default(),
        |_| command,
        |s| {
            if k % KEEP_EVERY == 0 {
                rows.push(row(s));
            }
            k += 1;
        },
    )
    .expect("the drive completes");
    rows
}

#[test]
fn the_bench_drive_matches_its_pinned_trace() {
    let rows = drive();
    assert_eq!(rows.len(), 601, "a sample every 100 ms from 0 to 60 s");
    let path = reference_path();
    if std::env::var_os("GRADBED_PIN_WRITE").is_some() {
        let mut text =
            format!("# {COLUMNS}\n# f64 bits in hex; written by GRADBED_PIN_WRITE=1 (tests/pinned_trace.rs)\n");
        for r in &rows {
            let fields: Vec<String> = r.iter().map(|x| format!("{:016x}", x.to_bits())).collect();
            text.push_str(&fields.join(" "));
            text.push('\n');
        }
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let reference: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            l.split_whitespace()
                .map(|h| f64::from_bits(u64::from_str_radix(h, 16).expect("hex bits")))
                .collect()
        })
        .collect();
    assert_eq!(reference.len(), rows.len(), "rows");
    let (mut identical, mut total, mut worst) = (0usize, 0usize, 0.0f64);
    for (k, (got, want)) in rows.iter().zip(&reference).enumerate() {
        assert_eq!(got.len(), want.len(), "columns of row {k}");
        for (c, (&g, &w)) in got.iter().zip(want).enumerate() {
            total += 1;
            identical += usize::from(g.to_bits() == w.to_bits());
            let error = (g - w).abs() / w.abs().max(1.0);
            worst = worst.max(error);
            assert!(
                error <= TOLERANCE,
                "row {k} (t = {:.1} s), column {c} of `{COLUMNS}`: {g:?} vs the reference's {w:?} (relative {error:e})",
                want[0]
            );
        }
    }
    eprintln!("pinned trace: {identical} of {total} values bit-identical, worst relative deviation {worst:e}");
}
