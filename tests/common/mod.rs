//! Helpers shared by the integration tests: data-file paths, loading, and a reference
//! ODE integrator for the analytic longitudinal models.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

use gradbed::platform::Platform;
use gradbed::terrain::Terrain;
use gradbed::vehicle::VehicleParams;

/// The crate root (where `vehicles/` and `terrains/` live).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Path of `vehicles/<name>.toml`.
pub fn vehicle_path(name: &str) -> PathBuf {
    root().join("vehicles").join(format!("{name}.toml"))
}

/// Path of `terrains/<name>.toml`.
pub fn terrain_path(name: &str) -> PathBuf {
    root().join("terrains").join(format!("{name}.toml"))
}

/// Loads a shipped vehicle, panicking with the loader's message on failure.
pub fn vehicle(name: &str) -> VehicleParams {
    platform(name).vehicle
}

/// Loads a shipped vehicle file with its sensors and estimator, panicking with the
/// loader's message on failure.
pub fn platform(name: &str) -> Platform {
    let path = vehicle_path(name);
    Platform::load(&path).unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()))
}

/// Loads a shipped terrain, panicking with the loader's message on failure.
pub fn terrain(name: &str) -> Terrain {
    let path = terrain_path(name);
    Terrain::load(&path).unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()))
}

/// Integrates `dv/dt = f(v)` with classical RK4 from `v0` over `duration_s` at step
/// `h_s`, returning v at the end.
pub fn rk4(v0: f64, duration_s: f64, h_s: f64, f: impl Fn(f64) -> f64) -> f64 {
    let steps = (duration_s / h_s).round() as u64;
    let mut v = v0;
    for _ in 0..steps {
        let k1 = f(v);
        let k2 = f(v + 0.5 * h_s * k1);
        let k3 = f(v + 0.5 * h_s * k2);
        let k4 = f(v + h_s * k3);
        v += h_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    v
}

/// Root of `f` in `[lo, hi]` by bisection; `f(lo)` and `f(hi)` must differ in sign.
pub fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (flo, fhi) = (f(lo), f(hi));
    assert!(
        flo.signum() != fhi.signum(),
        "no sign change in [{lo}, {hi}]: f = {flo}, {fhi}"
    );
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid).signum() == flo.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Relative error of `measured` against `expected`.
pub fn rel_err(measured: f64, expected: f64) -> f64 {
    (measured - expected).abs() / expected.abs()
}

/// Runs the `gradbed` binary from the crate root.
pub fn gradbed(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(args)
        .current_dir(root())
        .env_remove("GRADBED_DATA_DIR")
        .output()
        .expect("run the gradbed binary")
}

/// Exit code, stdout and stderr of a finished command, for assertion messages.
pub fn describe(out: &Output) -> String {
    format!(
        "exit {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Writes a terrain with a kerb into `dir` and returns its path: a CSV road, flat to
/// 100 m, rising `height_m` over the next metre (a slope the profile checks allow) and
/// level after, on 0.1 m cells; the car starts at station 30 m.
pub fn kerb_terrain(dir: &std::path::Path, height_m: f64) -> PathBuf {
    let mut rows = String::from("distance_m,elevation_m\n");
    for i in 0..400 {
        let x = i as f64;
        rows.push_str(&format!("{x},{}\n", if i > 100 { height_m } else { 0.0 }));
    }
    std::fs::write(dir.join("kerb.csv"), rows).unwrap();
    let terrain = dir.join("kerb.toml");
    std::fs::write(
        &terrain,
        "description = \"a kerb at 100 m\"\ncell_size_m = 0.1\nstart_station_m = 30.0\n\
         [surface]\nname = \"dry asphalt\"\nfriction_scale = 1.0\n\
         [profile]\nkind = \"csv\"\npath = \"kerb.csv\"\n",
    )
    .unwrap();
    terrain
}

/// The built-in controllers and `mpc-issue-13`: the MPC with the weights it had before
/// issue 14 raised its input-rate penalty and coast band (smoothness 1, coast band
/// 5 N, no terminal cost), the closest trace follower gradbed has (the FASTSim check
/// drives with it) and the baseline of the smoothing tests.
pub fn registry() -> gradbed::control::ControllerRegistry {
    use gradbed::control::mpc::{Mpc, MpcParams};
    use gradbed::control::{ControllerRegistry, PreparedController};
    let mut r = ControllerRegistry::builtin();
    r.register("mpc-issue-13", "the MPC with issue 13's weights", |ctx| {
        let path = ctx.data_dir.join("controllers/mpc.toml");
        let mut params = MpcParams::load(&path)?;
        params.smoothness_weight = 1.0;
        params.coast_band_n = 5.0;
        params.terminal_weight = 0.0;
        Ok(PreparedController::new(vec![path], move |model| {
            Box::new(Mpc::new(params.clone(), model))
        }))
    });
    r
}
