//! Rerun recordings: what a run's recording holds, read back through rerun's own
//! types (memory sink, chunk decoding, the .rrd decoder).
#![cfg(feature = "rerun")]

use crate::common;

use std::collections::BTreeSet;
use std::io::BufReader;
use std::process::{Command, Stdio};
use std::time::Duration;

use gradbed::control::ControllerRegistry;
use gradbed::experiment::Experiment;
use gradbed::record::rerun_recorder::RerunRecorder;
use gradbed::record::Tee;
use gradbed::trace::CsvTrace;
use rerun::log::{Chunk, LogMsg};

/// The entity paths and the `signals/v_mps` series of a short run's recording, taken
/// from rerun's memory sink.
fn record_in_memory(csv: &mut Vec<u8>) -> (BTreeSet<String>, Vec<(f64, f64)>) {
    let exp = Experiment::builder()
        .vehicle("e2o")
        .terrain("undulating")
        .scenario("set-point")
        .build()
        .expect("inputs load");
    let mut controller = exp.controller(&ControllerRegistry::builtin(), "ga-sdc").unwrap();
    let (rec, storage) = rerun::RecordingStreamBuilder::new("gradbed-test")
        .memory()
        .expect("memory sink");
    let mut recorder = RerunRecorder::with_stream(rec, 50.0);
    let mut sinks = Tee::new();
    sinks.push(CsvTrace::new(&mut *csv, "the trace CSV"));
    sinks.push(&mut recorder);
    let summary = exp.run_with(controller.as_mut(), &mut sinks).expect("runs").summary;
    drop(sinks);
    assert!(summary.error.is_none());
    let mut paths = BTreeSet::new();
    let mut v = Vec::new();
    let component = rerun::Scalars::descriptor_scalars().component;
    for msg in storage.take() {
        let LogMsg::ArrowMsg(_, arrow) = msg else { continue };
        let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk decodes");
        let path = chunk.entity_path().to_string();
        if path == "/signals/v_mps" && !chunk.is_static() {
            let times = chunk
                .timelines()
                .get(&"sim_time".into())
                .expect("on sim_time")
                .times_raw()
                .to_vec();
            let values: Vec<f64> = chunk.iter_slices::<f64>(component).flat_map(|s| s.to_vec()).collect();
            assert_eq!(times.len(), values.len());
            v.extend(times.iter().map(|&ns| ns as f64 * 1e-9).zip(values));
        }
        paths.insert(path);
    }
    (paths, v)
}

/// A run's recording holds the scene, the car, the signals and the log at the
/// documented entity paths, and its `signals/v_mps` equals the trace's `v_mps` at
/// the same sim times.
#[test]
fn recording_holds_the_scene_and_the_trace() {
    let mut csv = Vec::new();
    let (paths, v) = record_in_memory(&mut csv);
    for p in [
        "/world",
        "/world/terrain",
        "/world/centre_line",
        "/world/vehicle",
        "/world/vehicle/chassis",
        "/world/vehicle/wheel_fl",
        "/world/vehicle/wheel_rr",
        "/world/trail",
        "/signals/v_mps",
        "/signals/v_ref_mps",
        "/signals/v_meas_mps",
        "/signals/pedal",
        "/signals/brake",
        "/signals/grade_rad",
        "/signals/grade_est_rad",
        "/signals/mode",
        "/log",
    ] {
        assert!(paths.contains(p), "no {p} in {paths:?}");
    }
    let text = String::from_utf8(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (it, iv) = (
        header.iter().position(|&c| c == "t_s").unwrap(),
        header.iter().position(|&c| c == "v_mps").unwrap(),
    );
    let trace: Vec<(f64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[it].parse().unwrap(), f[iv].parse().unwrap())
        })
        .collect();
    assert_eq!(v.len(), trace.len(), "one sample per trace row");
    let mut v = v;
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    for ((tr, vr), (tt, vt)) in v.iter().zip(&trace) {
        assert!((tr - tt).abs() < 1e-9, "time {tr} vs {tt}");
        assert_eq!(vr.to_bits(), vt.to_bits(), "v_mps at {tt}: {vr} vs {vt}");
    }
}

/// The size of a recording whose run is under way, bytes: past rerun's header and the
/// scene, a few seconds of signals.
const RECORDING_UNDER_WAY_BYTES: u64 = 200_000;

/// A run interrupted by `signal` (what Ctrl-C, `timeout`, Slurm preemption, container
/// stops and a closed terminal send) stops cleanly (exit 1, "interrupted") and leaves
/// a recording that rerun's decoder reads to its end.
#[cfg(unix)]
fn signal_leaves_a_valid_recording(signal: &str) {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("interrupted.rrd");
    let child = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["drive", "--duration", "1200", "--record"])
        .arg(&rrd)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    // The marker: the recording has data in it (the run is under way), not a fixed
    // time that a slow machine might not reach.
    let started = std::time::Instant::now();
    while std::fs::metadata(&rrd).map_or(0, |m| m.len()) < RECORDING_UNDER_WAY_BYTES {
        assert!(started.elapsed() < Duration::from_secs(120), "the recording never grew");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
    let out = child.wait_with_output().expect("exits");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "SIG{signal}: {stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let file = std::fs::File::open(&rrd).expect("the recording exists");
    let decoder =
        rerun::external::re_log_encoding::Decoder::<LogMsg>::decode_eager(BufReader::new(file)).expect("valid rrd");
    let mut chunks = 0;
    for msg in decoder {
        if let LogMsg::ArrowMsg(..) = msg.expect("every message decodes") {
            chunks += 1;
        }
    }
    assert!(chunks > 10, "only {chunks} chunks");
}

/// SIGINT (Ctrl-C): see [`signal_leaves_a_valid_recording`].
#[cfg(unix)]
#[test]
fn sigint_leaves_a_valid_recording() {
    signal_leaves_a_valid_recording("INT");
}

/// SIGTERM (`timeout`, Slurm preemption, container stops) is handled like SIGINT.
#[cfg(unix)]
#[test]
fn sigterm_leaves_a_valid_recording() {
    signal_leaves_a_valid_recording("TERM");
}

/// SIGHUP (a closed terminal) is handled like SIGINT.
#[cfg(unix)]
#[test]
fn sighup_leaves_a_valid_recording() {
    signal_leaves_a_valid_recording("HUP");
}

/// Reads a recording with rerun's decoder: every message must decode; returns the
/// entity paths and the text-log lines.
fn read_rrd(path: &std::path::Path) -> (BTreeSet<String>, Vec<String>) {
    let file = std::fs::File::open(path).expect("the recording exists");
    let decoder =
        rerun::external::re_log_encoding::Decoder::<LogMsg>::decode_eager(BufReader::new(file)).expect("valid rrd");
    let mut paths = BTreeSet::new();
    let mut lines = Vec::new();
    let text = rerun::TextLog::descriptor_text().component;
    for msg in decoder {
        if let LogMsg::ArrowMsg(_, arrow) = msg.expect("every message decodes") {
            let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk decodes");
            if chunk.entity_path().to_string() == "/log" {
                for s in chunk.iter_slices::<String>(text) {
                    lines.extend(s.iter().map(|t| t.to_string()));
                }
            }
            paths.insert(chunk.entity_path().to_string());
        }
    }
    (paths, lines)
}

/// A run that ends in a physics failure (here the car drives off a short road) still
/// leaves a finished recording holding everything up to the failure, with the error
/// in the text log.
#[test]
fn physics_failure_keeps_the_recording_and_logs_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("short.csv");
    let mut rows = String::from("distance_m,elevation_m\n");
    for i in 0..=10 {
        rows.push_str(&format!("{},{}\n", 10.0 * i as f64, 0.02 * i as f64));
    }
    std::fs::write(&csv, rows).unwrap();
    let terrain = dir.path().join("short.toml");
    std::fs::write(
        &terrain,
        "description = \"short\"\nstart_station_m = 30.0\n[surface]\nname = \"dry\"\nfriction_scale = 1.0\n[profile]\nkind = \"csv\"\npath = \"short.csv\"\n",
    )
    .unwrap();
    let rrd = dir.path().join("fail.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["drive", "--pedal", "1", "--duration", "60", "--terrain"])
        .arg(&terrain)
        .arg("--record")
        .arg(&rrd)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let (paths, lines) = read_rrd(&rrd);
    assert!(
        paths.contains("/signals/v_mps") && paths.contains("/world/vehicle"),
        "{paths:?}"
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains("physics failure") && l.contains("left the terrain")),
        "{lines:?}"
    );
}

/// An unwritable recording path is a clear error (exit 2) before the run starts.
#[test]
fn unwritable_recording_path_fails_before_the_run() {
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--record", "/nonexistent-dir/x/run.rrd"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("/nonexistent-dir/x/run.rrd"), "{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).is_empty(), "no run happened");
}

/// A recording that cannot be written (here to /dev/full, a device that is always
/// full) fails the run with exit 2, naming the recording's path, instead of exiting 0
/// with a truncated file.
#[cfg(target_os = "linux")]
#[test]
fn a_recording_that_cannot_be_written_fails_the_run() {
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--record", "/dev/full"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("cannot write the recording /dev/full"), "{stderr}");
}

/// The first trace rows come before the tires have loaded: a run on the road logs no
/// "wheel lifted off" before a wheel has been down (a set-point run on the undulating
/// road keeps all four wheels on the road, so its log has none at all).
#[test]
fn no_lift_off_warning_before_the_wheels_are_down() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("run.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--record"])
        .arg(&rrd)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (_, lines) = read_rrd(&rrd);
    assert!(lines.iter().any(|l| l.starts_with("mode: ")), "{lines:?}");
    let lifted: Vec<&String> = lines.iter().filter(|l| l.contains("lifted off")).collect();
    assert!(lifted.is_empty(), "{lifted:?}");
}

/// A recording whose writes start failing mid-run (here a file-size limit, as a full
/// disk would) fails the run with exit 2, naming the recording and the OS error
/// (EFBIG, "File too large (os error 27)"; rerun's flush alone says only that its
/// writer thread shut down), instead of exiting 0 with a truncated file.
#[cfg(target_os = "linux")]
#[test]
fn a_recording_cut_short_by_a_full_disk_fails_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("limited.rrd");
    // The shell ignores SIGXFSZ (kept across exec), so a write past the limit fails
    // with EFBIG instead of killing the process; 100 blocks of 512 bytes.
    let script = format!(
        "trap '' XFSZ; ulimit -f 100; exec '{}' run --scenario stop-and-go --record '{}'",
        env!("CARGO_BIN_EXE_gradbed"),
        rrd.display()
    );
    let out = Command::new("sh").args(["-c", &script]).output().expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("cannot write the recording {}", rrd.display())),
        "{stderr}"
    );
    assert!(stderr.contains("(os error 27)"), "{stderr}");
}

/// GNU `timeout` delivers its signal to the run and to its process group, so the run
/// can get the same SIGINT twice at once: that is still one request to stop, and the
/// run stops cleanly ("interrupted", a recording the decoder reads to its end) every
/// time, instead of exiting at once on the copy.
#[cfg(target_os = "linux")]
#[test]
fn a_signal_delivered_twice_at_once_is_one_stop() {
    let dir = tempfile::tempdir().unwrap();
    for attempt in 0..4 {
        let rrd = dir.path().join(format!("timeout-{attempt}.rrd"));
        let out = Command::new("timeout")
            .args([
                "-s",
                "INT",
                "1.5",
                env!("CARGO_BIN_EXE_gradbed"),
                "drive",
                "--duration",
                "1200",
                "--record",
            ])
            .arg(&rrd)
            .stdout(Stdio::null())
            .output()
            .expect("timeout runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("interrupted"), "attempt {attempt}: {stderr}");
        let (paths, _) = read_rrd(&rrd);
        assert!(paths.contains("/signals/v_mps"), "attempt {attempt}: {paths:?}");
    }
}

/// An impact past 3 g (a 0.2 m kerb hit at 10 m/s: 6.5 g over 10 ms) is a warning in
/// the recording's text log, with its size and station, while the run goes on and
/// exits 0; its summary names it.
#[test]
fn an_impact_is_a_warning_in_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let terrain = common::kerb_terrain(dir.path(), 0.2);
    let rrd = dir.path().join("kerb.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args([
            "drive",
            "--pedal",
            "0",
            "--initial-speed",
            "10",
            "--duration",
            "10",
            "--terrain",
        ])
        .arg(&terrain)
        .arg("--record")
        .arg(&rrd)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(0), "{}", common::describe(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("warning: 1 impact past 3 g"), "{stdout}");
    let (_, lines) = read_rrd(&rrd);
    let impacts: Vec<&String> = lines.iter().filter(|l| l.contains("impact:")).collect();
    assert_eq!(impacts.len(), 1, "{lines:?}");
    assert!(impacts[0].contains(" g over 10 ms at station 9"), "{impacts:?}");
}

/// What an .rrd holds, by store: the recording's entity paths, its static chunks'
/// scalar components by entity, the distinct blueprint stores, the blueprint's views
/// (each view's content queries) and the activation commands.
#[derive(Default)]
struct RrdContents {
    paths: BTreeSet<String>,
    /// (entity path, component) -> the static scalar values.
    static_scalars: std::collections::BTreeMap<(String, String), Vec<f64>>,
    /// Entity paths with temporal (non-static) data on `sim_time`.
    temporal: BTreeSet<String>,
    blueprints: BTreeSet<String>,
    /// Each view's content queries, by its blueprint entity (`/view/<id>`).
    view_queries: std::collections::BTreeMap<String, Vec<String>>,
    activations: usize,
}

fn read_contents(path: &std::path::Path, scalar_components: &[&'static str]) -> RrdContents {
    use rerun::external::re_sdk_types::blueprint::archetypes::ViewContents;
    let file = std::fs::File::open(path).expect("the recording exists");
    let decoder =
        rerun::external::re_log_encoding::Decoder::<LogMsg>::decode_eager(BufReader::new(file)).expect("valid rrd");
    let query = ViewContents::descriptor_query().component;
    let mut out = RrdContents::default();
    for msg in decoder {
        match msg.expect("every message decodes") {
            LogMsg::SetStoreInfo(info) if info.info.store_id.is_blueprint() => {
                out.blueprints.insert(format!("{:?}", info.info.store_id));
            }
            LogMsg::BlueprintActivationCommand(_) => out.activations += 1,
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk decodes");
                let entity = chunk.entity_path().to_string();
                if store.is_blueprint() {
                    out.blueprints.insert(format!("{store:?}"));
                    let queries: Vec<String> = chunk
                        .iter_slices::<String>(query)
                        .flat_map(|s| s.iter().map(|q| q.to_string()).collect::<Vec<_>>())
                        .collect();
                    if !queries.is_empty() {
                        let view = entity.trim_end_matches("/ViewContents").to_owned();
                        out.view_queries.entry(view).or_default().extend(queries);
                    }
                    continue;
                }
                if chunk.is_static() {
                    for &c in scalar_components {
                        let values: Vec<f64> = chunk.iter_slices::<f64>(c.into()).flat_map(|s| s.to_vec()).collect();
                        if !values.is_empty() {
                            out.static_scalars.insert((entity.clone(), c.to_owned()), values);
                        }
                    }
                } else if chunk.timelines().contains_key(&"sim_time".into()) {
                    out.temporal.insert(entity.clone());
                }
                out.paths.insert(entity);
            }
            _ => {}
        }
    }
    out
}

/// `compare --record` writes every run of the comparison (here two controllers on
/// the paper's three scenarios and two terrains) into one .rrd, each run under its own
/// root `/runs/<scenario>/<terrain>/<controller>` with its speed and plan-target
/// series, its car and its metrics (equal to `compare --json`'s), and one blueprint
/// (one blueprint store, activated once) with, for every scenario and terrain, a time
/// series view that overlays both controllers' speeds and the plan target; the
/// comparison's provenance (as `--json`'s, naming the recording among its outputs) is
/// at `/provenance`.
#[test]
fn compare_record_overlays_the_controllers_in_one_recording() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("compare.rrd");
    let json = dir.path().join("compare.json");
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["compare", "--controller", "ga-sdc", "--controller", "pid", "--record"])
        .arg(&rrd)
        .arg("--json")
        .arg(&json)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", common::describe(&out));
    let rows: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = rows["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 12);
    let got = read_contents(&rrd, &["metrics.rms_error_kmh", "schema_version"]);
    assert_eq!(got.blueprints.len(), 1, "one blueprint: {:?}", got.blueprints);
    let provenance: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let provenance = &provenance["provenance"];
    assert_eq!(
        got.static_scalars
            .get(&("/provenance".to_owned(), "schema_version".to_owned())),
        Some(&vec![provenance["schema_version"].as_f64().unwrap()])
    );
    assert!(
        provenance["outputs"].to_string().contains("compare.rrd"),
        "{provenance}"
    );
    assert_eq!(got.activations, 1);
    for row in rows {
        let root = format!(
            "/runs/{}/{}/{}",
            row["scenario"].as_str().unwrap(),
            row["terrain"].as_str().unwrap(),
            row["controller"].as_str().unwrap()
        );
        for rel in ["signals/v_mps", "signals/plan_target_mps", "world/vehicle", "log"] {
            let p = format!("{root}/{rel}");
            assert!(got.temporal.contains(&p), "no time series {p}");
        }
        for rel in ["world/terrain", "metrics"] {
            let p = format!("{root}/{rel}");
            assert!(got.paths.contains(&p), "no {p}");
        }
        let rms = got
            .static_scalars
            .get(&(format!("{root}/metrics"), "metrics.rms_error_kmh".to_owned()))
            .unwrap_or_else(|| panic!("no metrics.rms_error_kmh at {root}/metrics"));
        assert_eq!(rms, &[row["metrics"]["rms_error_kmh"].as_f64().unwrap()], "{root}");
    }
    // Nothing outside the runs' roots but their common frame, the provenance and
    // rerun's own properties.
    for p in &got.paths {
        assert!(
            p == "/runs" || p == "/provenance" || p.starts_with("/runs/") || p.starts_with("/__properties"),
            "{p}"
        );
    }
    for scenario in ["set-point", "rising", "stop-and-go"] {
        for terrain in ["flat", "undulating"] {
            let want = [
                format!("/runs/{scenario}/{terrain}/ga-sdc/signals/v_mps"),
                format!("/runs/{scenario}/{terrain}/pid/signals/v_mps"),
                format!("/runs/{scenario}/{terrain}/ga-sdc/signals/plan_target_mps"),
            ];
            let overlaid = got
                .view_queries
                .values()
                .any(|queries| want.iter().all(|w| queries.iter().any(|q| q.contains(w.as_str()))));
            assert!(overlaid, "no view overlays {want:?}: {:?}", got.view_queries);
        }
    }
}

/// A single run's recording keeps its paths at the root and adds, beside the trace's
/// columns: the grades in percent (100 tan of the angle, at every row), the events as
/// marker series (`events/plan` at each new target, `events/mode` at each switch, as
/// many as the text log's plan and mode lines), the run's summary at `metrics` and its
/// provenance at `provenance`;
/// its blueprint (one) puts the plan target and the event markers in the speed view
/// and has a 3D view whose origin is the car and a top-down map (the road and the car).
#[test]
fn a_run_recording_has_markers_percent_grades_metrics_and_a_car_view() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("run.rrd");
    let json = dir.path().join("run.json");
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["run", "--scenario", "stop-and-go", "--record"])
        .arg(&rrd)
        .arg("--json")
        .arg(&json)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", common::describe(&out));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let got = read_contents(
        &rrd,
        &[
            "metrics.rms_error_kmh",
            "metrics.energy_wh",
            "peak_accel_mps2",
            "schema_version",
        ],
    );
    assert_eq!(got.blueprints.len(), 1);
    // Where the run comes from, stored before it starts: the summary's
    // provenance, which names the recording among the outputs.
    assert_eq!(
        got.static_scalars
            .get(&("/provenance".to_owned(), "schema_version".to_owned())),
        Some(&vec![summary["provenance"]["schema_version"].as_f64().unwrap()])
    );
    assert!(
        summary["provenance"]["outputs"].to_string().contains("run.rrd"),
        "{}",
        summary["provenance"]
    );
    for p in [
        "/signals/grade_pct",
        "/signals/grade_est_pct",
        "/signals/plan_target_mps",
        "/events/plan",
        "/events/mode",
        "/map/car",
    ] {
        assert!(got.temporal.contains(p), "no time series {p}");
    }
    assert!(got.paths.contains("/map/road"), "no top-down map of the road");
    assert!(
        got.view_queries
            .values()
            .any(|q| q.iter().any(|x| x.contains("/map/**"))),
        "no view of the map: {:?}",
        got.view_queries
    );
    for (component, field) in [
        ("metrics.rms_error_kmh", &summary["metrics"]["rms_error_kmh"]),
        ("metrics.energy_wh", &summary["metrics"]["energy_wh"]),
        ("peak_accel_mps2", &summary["peak_accel_mps2"]),
    ] {
        let stored = got.static_scalars.get(&("/metrics".to_owned(), component.to_owned()));
        assert_eq!(stored, Some(&vec![field.as_f64().unwrap()]), "{component}");
    }
    let speed_view = got.view_queries.values().find(|q| {
        [
            "/signals/v_mps",
            "/signals/plan_target_mps",
            "/events/plan",
            "/events/mode",
        ]
        .iter()
        .all(|w| q.iter().any(|x| x.contains(w)))
    });
    assert!(speed_view.is_some(), "{:?}", got.view_queries);
    // Markers: one per plan and per mode line of the text log, on their series.
    let (_, lines) = read_rrd(&rrd);
    let file = std::fs::File::open(&rrd).unwrap();
    let decoder = rerun::external::re_log_encoding::Decoder::<LogMsg>::decode_eager(BufReader::new(file)).unwrap();
    let scalars = rerun::Scalars::descriptor_scalars().component;
    let (mut plans, mut modes) = (0, 0);
    let mut grade = Vec::new();
    let mut grade_pct = Vec::new();
    for msg in decoder {
        let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() else {
            continue;
        };
        if store.is_blueprint() {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
        if chunk.is_static() {
            continue;
        }
        let n: Vec<f64> = chunk.iter_slices::<f64>(scalars).flat_map(|s| s.to_vec()).collect();
        match chunk.entity_path().to_string().as_str() {
            "/events/plan" => plans += n.len(),
            "/events/mode" => modes += n.len(),
            "/signals/grade_rad" => grade.extend(n),
            "/signals/grade_pct" => grade_pct.extend(n),
            _ => {}
        }
    }
    assert_eq!(plans, lines.iter().filter(|l| l.starts_with("plan: ")).count());
    assert_eq!(modes, lines.iter().filter(|l| l.starts_with("mode: ")).count());
    assert!(plans > 0 && modes > 0);
    assert_eq!(grade.len(), grade_pct.len());
    assert!(grade.len() > 1000);
    for (rad, pct) in grade.iter().zip(&grade_pct) {
        assert!((100.0 * rad.tan() - pct).abs() < 1e-12, "{rad} rad vs {pct} %");
    }
}

/// `compare --record` to a path that cannot be written is a clear error (exit 2, naming
/// the path) before any run, and `--record` does not combine with `--record-dir` or
/// `--cycles` (exit 2).
#[test]
fn compare_record_refuses_bad_paths_and_combinations() {
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args([
            "compare",
            "--controller",
            "pid",
            "--record",
            "/nonexistent-dir/x/compare.rrd",
        ])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("/nonexistent-dir/x/compare.rrd"), "{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).is_empty(), "no run happened");
    for extra in [&["--record-dir", "/tmp"][..], &["--cycles"][..]] {
        let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
            .args(["compare", "--record", "/tmp/never-written.rrd"])
            .args(extra)
            .output()
            .expect("runs");
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {}", common::describe(&out));
    }
}

/// `drive --record` stores where the run comes from at `/provenance`, as `run` does:
/// its schema version, and its inputs (the vehicle and terrain files).
#[test]
fn a_drive_recording_has_its_provenance() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("drive.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["drive", "--duration", "2", "--record"])
        .arg(&rrd)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", common::describe(&out));
    let got = read_contents(&rrd, &["schema_version"]);
    assert_eq!(
        got.static_scalars
            .get(&("/provenance".to_owned(), "schema_version".to_owned()))
            .map(Vec::len),
        Some(1),
        "{:?}",
        got.paths
    );
}

/// A second run of the same scenario, terrain, controller and seed
/// into the same recordings folder does not replace the first run's recording: it
/// writes `...-seed<N>-2.rrd` and says so; both files verify as recordings.
#[test]
fn a_default_recording_never_replaces_an_earlier_one() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("set-point-undulating-pid-seed4.rrd");
    let second = dir.path().join("set-point-undulating-pid-seed4-2.rrd");
    for expected in [&first, &second] {
        let out = common::gradbed(&[
            "run",
            "--controller",
            "pid",
            "--seed",
            "4",
            "--record-dir",
            dir.path().to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(0), "{}", common::describe(&out));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            stdout.contains(&format!("recording               {}", expected.display())),
            "{}",
            common::describe(&out)
        );
    }
    // The same run's entities (the blueprint's containers and views have random ids).
    let entities = |path: &std::path::Path| -> BTreeSet<String> {
        read_rrd(path)
            .0
            .into_iter()
            .filter(|p| !p.starts_with("/container/") && !p.starts_with("/view/"))
            .collect()
    };
    let first_entities = entities(&first);
    assert!(first_entities.contains("/signals/v_mps"), "{first_entities:?}");
    assert_eq!(first_entities, entities(&second));
}

/// Where `run` records by default: into `recordings/` of the data directory when no CI
/// system runs it, nowhere when `CI` is set (to anything but empty, `false` or `0`),
/// and into `GRADBED_RECORD_DIR` under CI too when that is set.
#[test]
fn the_default_recording_goes_to_recordings_unless_under_ci() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    for sub in ["vehicles", "terrains", "scenarios", "controllers"] {
        std::os::unix::fs::symlink(common::root().join(sub), data.join(sub)).unwrap();
    }
    let scenario = common::cruise_scenario(dir.path(), 5.0, 6.0);
    let run = |ci: Option<&str>, record_dir: Option<&std::path::Path>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_gradbed"));
        cmd.args(["run", "--terrain", "flat", "--scenario", scenario.to_str().unwrap()])
            .env("GRADBED_DATA_DIR", &data)
            .env_remove("CI")
            .env_remove("GRADBED_RECORD_DIR");
        if let Some(v) = ci {
            cmd.env("CI", v);
        }
        if let Some(d) = record_dir {
            cmd.env("GRADBED_RECORD_DIR", d);
        }
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", common::describe(&out));
    };
    let recordings = data.join("recordings");
    let count = |d: &std::path::Path| std::fs::read_dir(d).map_or(0, |r| r.count());
    run(Some("true"), None);
    assert_eq!(count(&recordings), 0, "recorded under CI");
    run(Some("false"), None);
    assert_eq!(count(&recordings), 1, "CI=false is not a CI system");
    run(None, None);
    assert_eq!(count(&recordings), 2, "a second default recording beside the first");
    let elsewhere = dir.path().join("elsewhere");
    run(Some("1"), Some(&elsewhere));
    assert_eq!(count(&elsewhere), 1, "GRADBED_RECORD_DIR records under CI");
    assert_eq!(count(&recordings), 2);
}
