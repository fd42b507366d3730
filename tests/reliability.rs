//! Reliability at the process's edges: closed pipes, signals, outputs that collide.

use crate::common;

use std::process::{Command, Stdio};

/// A command whose standard output is closed at once (`gradbed run | head -0`) neither
/// panics nor loses its files: it finishes the run, writes its summary JSON and exits 0.
#[test]
fn a_closed_stdout_is_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("run.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--no-record", "--json"])
        .arg(&json)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("exits");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(summary["metrics"]["rms_error_kmh"].as_f64().is_some());
}

/// Two outputs of one run given the same file (`--csv X --record X`, `--csv X --json X`)
/// are refused before the run (exit 2, naming both flags and the file), and so is an
/// output that is one of the run's input files; nothing is written.
#[test]
fn outputs_that_collide_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let x = dir.path().join("x.out");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let vehicle = root.join("vehicles/e2o.toml");
    let before = std::fs::read(&vehicle).unwrap();
    let cases: Vec<Vec<std::ffi::OsString>> = vec![
        vec![
            "drive".into(),
            "--csv".into(),
            x.clone().into(),
            "--record".into(),
            x.clone().into(),
        ],
        vec![
            "run".into(),
            "--csv".into(),
            x.clone().into(),
            "--json".into(),
            x.clone().into(),
            "--no-record".into(),
        ],
        vec![
            "run".into(),
            "--json".into(),
            x.clone().into(),
            "--record".into(),
            dir.path().join(".").join("x.out").into(),
        ],
        vec![
            "run".into(),
            "--no-record".into(),
            "--csv".into(),
            vehicle.clone().into(),
        ],
    ];
    for args in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
            .args(&args)
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("same file"), "{args:?}: {stderr}");
        assert!(!x.exists(), "{args:?} wrote {}", x.display());
    }
    assert_eq!(std::fs::read(&vehicle).unwrap(), before, "the vehicle file was touched");
}

/// Unsigned flags given a negative or zero value name the flag and the allowed range
/// (exit 2), instead of clap's "unexpected argument" or a silent single run.
#[test]
fn negative_and_zero_counts_name_their_range() {
    for (args, flag, range) in [
        (
            &["stress", "stress/ci.toml", "--out", "/tmp/never.jsonl", "--jobs", "-2"][..],
            "--jobs",
            "1..=1024",
        ),
        (&["bench", "--repeats", "-1"][..], "--repeats", "1..=10000"),
        (&["bench", "--repeats", "0"][..], "--repeats", "1..=10000"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(flag) && stderr.contains(range), "{args:?}: {stderr}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args([
            "stress",
            "stress/ci.toml",
            "--out",
            "/tmp/never.jsonl",
            "--shard",
            "-1/3",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--shard") && stderr.contains("1 <= K <= N"), "{stderr}");
}

/// `stress --list` to a full device fails (exit 2, naming standard output) instead of
/// exiting 0 with nothing written.
#[cfg(target_os = "linux")]
#[test]
fn listing_to_a_full_device_fails() {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["stress", "stress/ci.toml", "--list"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(full)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("standard output"), "{stderr}");
}

/// `--connect` to an address where no viewer listens fails at once (exit 2, naming the
/// URL) instead of hanging: the child is given 60 s before the test calls it hung.
#[test]
fn connect_to_no_viewer_fails_instead_of_hanging() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let mut child = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--connect", &url])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    let start = std::time::Instant::now();
    while child.try_wait().expect("waits").is_none() {
        if start.elapsed() > std::time::Duration::from_secs(60) {
            let _ = child.kill();
            panic!("`run --connect {url}` hung");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let out = child.wait_with_output().expect("exits");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(&url), "{stderr}");
}

/// A run shorter than one control or trace period (`--duration 0.001`) simulates
/// nothing and is refused (exit 2, naming the setting and the shortest allowed run).
#[test]
fn a_run_that_simulates_nothing_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["drive", "--duration", "0.001", "--physics-rate", "200"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("duration_s") && stderr.contains("0.01 s"), "{stderr}");
}

/// Writes to the trace CSV and the summary JSON that fail (a full device) name the
/// file and exit 2.
#[cfg(target_os = "linux")]
#[test]
fn failed_csv_and_json_writes_name_the_file() {
    for flag in ["--csv", "--json"] {
        let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
            .args(["run", "--no-record", flag, "/dev/full"])
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {stderr}");
        assert!(stderr.contains("/dev/full"), "{flag}: {stderr}");
    }
}

/// A closed-loop run on a CSV road that ends before the distance its scenario drives
/// (cruise-60s drives 352.5 m from station 30; this road ends at 200 m) is refused before it starts
/// (exit 2, naming the terrain, its end and the length needed) instead of failing
/// midway with the car off the road.
#[test]
fn a_road_shorter_than_the_run_is_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let mut rows = String::from("distance_m,elevation_m\n");
    for i in 0..=20 {
        rows.push_str(&format!("{},0.0\n", 10.0 * i as f64));
    }
    std::fs::write(dir.path().join("short.csv"), rows).unwrap();
    let terrain = dir.path().join("short.toml");
    std::fs::write(
        &terrain,
        "description = \"short\"\nstart_station_m = 30.0\n[surface]\nname = \"dry\"\nfriction_scale = 1.0\n[profile]\nkind = \"csv\"\npath = \"short.csv\"\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--no-record", "--scenario", "cruise-60s", "--terrain"])
        .arg(&terrain)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("terrain `short` ends at station 200.0 m") && stderr.contains("needs road to"),
        "{stderr}"
    );
    // The same road is long enough for the 20 s set-point (about 76 m at 4 m/s).
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--no-record", "--scenario", "set-point", "--terrain"])
        .arg(&terrain)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A crash is a physics failure: a 0.2 m kerb hit at 20 m/s slams
/// the car at 14.5 g over 10 ms, past the 8 g limit, and the run fails (exit 1, naming
/// the crash, its size and station) instead of driving on with exit 0.
#[test]
fn a_kerb_hit_at_speed_is_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let terrain = common::kerb_terrain(dir.path(), 0.2);
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args([
            "drive",
            "--pedal",
            "0",
            "--initial-speed",
            "20",
            "--duration",
            "10",
            "--terrain",
        ])
        .arg(&terrain)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1), "{}", common::describe(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("the car crashed") && stderr.contains("g over 10 ms at station 9"),
        "{stderr}"
    );
}

/// The summary reports the run's peak 10 ms acceleration and its impacts: coasting over
/// the 0.2 m kerb from 10 m/s has one impact between the 3 g warning and the 8 g
/// failure; the same coast on the flat road stays under 0.3 g with none.
#[test]
fn the_summary_counts_impacts() {
    use gradbed::experiment::{Experiment, FixedPedals};
    use gradbed::sim::{IMPACT_FAILURE_MPS2, IMPACT_WARNING_MPS2};
    let dir = tempfile::tempdir().unwrap();
    let kerb = common::kerb_terrain(dir.path(), 0.2);
    let flat = common::terrain_path("flat");
    let summary = |terrain: &std::path::Path| {
        let exp = Experiment::builder()
            .data_dir(common::root())
            .terrain(terrain.to_str().unwrap())
            .open_loop()
            .duration_s(10.0)
            .initial_speed_mps(10.0)
            .build()
            .expect("builds");
        exp.run(&mut FixedPedals::new(0.0, 0.0)).expect("runs").summary
    };
    let hit = summary(&kerb);
    assert_eq!(hit.impacts, 1, "{hit:?}");
    assert!(
        hit.peak_accel_mps2 > IMPACT_WARNING_MPS2 && hit.peak_accel_mps2 < IMPACT_FAILURE_MPS2,
        "peak {} m/s^2",
        hit.peak_accel_mps2
    );
    assert!(hit.error.is_none(), "{:?}", hit.error);
    let smooth = summary(&flat);
    assert_eq!(smooth.impacts, 0);
    assert!(
        smooth.peak_accel_mps2 < 0.3 * 9.80665,
        "peak {} m/s^2",
        smooth.peak_accel_mps2
    );
}

/// A physics rate below what the vehicle's tire needs to converge
/// (`sim::min_physics_rate_hz`: about 900 Hz for the stiffest allowed tire, p_kx1 = 100
/// and sigma_x = 0.02 m) is refused before the run (exit 2, naming `physics_rate_hz`,
/// the vehicle file, the tire keys and the allowed range), while the stock e2o runs at
/// the range's 200 Hz.
#[test]
fn a_physics_rate_too_low_for_the_tire_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let stock = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/vehicles/e2o.toml")).unwrap();
    let stiff = stock
        .replace("p_kx1 = 12.0", "p_kx1 = 100.0")
        .replace("relaxation_length_long_m = 0.25", "relaxation_length_long_m = 0.02");
    assert_ne!(stiff, stock);
    let path = dir.path().join("stiff.toml");
    std::fs::write(&path, stiff).unwrap();
    let drive = |vehicle: &str, rate: &str| {
        Command::new(env!("CARGO_BIN_EXE_gradbed"))
            .args([
                "drive",
                "--no-record",
                "--duration",
                "1",
                "--vehicle",
                vehicle,
                "--physics-rate",
                rate,
            ])
            .output()
            .expect("runs")
    };
    let out = drive(path.to_str().unwrap(), "500");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    for needle in [
        "physics_rate_hz = 500",
        &path.display().to_string(),
        "tire.p_kx1",
        "relaxation_length_long_m",
        "must be in [9",
    ] {
        assert!(stderr.contains(needle), "missing {needle:?}: {stderr}");
    }
    let out = drive(path.to_str().unwrap(), "1000");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let out = drive("e2o", "200");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}

/// `gradbed --help` states the exit codes, the same text as the
/// library's `EXIT_CODES_HELP`, and the codes it names are the CLI's constants.
#[test]
fn help_states_the_exit_codes() {
    let out = common::gradbed(&["--help"]);
    assert_eq!(out.status.code(), Some(0), "{}", common::describe(&out));
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(help.contains(gradbed::cli::EXIT_CODES_HELP), "{help}");
    assert!(gradbed::cli::EXIT_CODES_HELP.contains(&format!("\n  {}  a run failed", gradbed::cli::EXIT_RUN_FAILED)));
    assert!(gradbed::cli::EXIT_CODES_HELP.contains(&format!("\n  {}  bad input", gradbed::cli::EXIT_BAD_INPUT)));
}
