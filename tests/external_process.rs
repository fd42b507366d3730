//! Controllers as external processes (`exec:CMD ARGS...`, docs/controller-protocol.md):
//! the example PI controller tracks; a process that exits, hangs, writes garbage,
//! answers NaN or a pedal out of range stops the run with exit 1 and a message naming
//! the step, the time and what was received; the trace up to there is kept; no
//! process is left running or unreaped; sweeps run one process per case.

use crate::common;

use std::path::{Path, PathBuf};

use common::{describe, gradbed, root};
use gradbed::control::{ControllerRegistry, ExternalSettings};
use gradbed::experiment::Experiment;
use gradbed::record::Tee;
use gradbed::sim::SimErrorKind;
use gradbed::trace::CsvTrace;

/// The example controller, as a controller name.
fn pi_controller() -> String {
    format!(
        "exec:python3 {}",
        root().join("examples/controllers/pi_controller.py").display()
    )
}

/// The step the misbehaving process misbehaves at (t = 0.5 s at 100 Hz).
const BAD_STEP: u64 = 50;

/// A process that writes its PID to `pid_file`, answers `init`, drives gently for
/// `BAD_STEP` steps, then does `mode`: `exit`, `hang`, `garbage`, `nan`, `range`.
const MISBEHAVING: &str = r#"
import json, sys, time
mode, pid_file, bad_step = sys.argv[1], sys.argv[2], int(sys.argv[3])
with open(pid_file, "w") as f:
    f.write(str(__import__("os").getpid()))
for line in sys.stdin:
    msg = json.loads(line)
    if msg["type"] == "init":
        assert msg["protocol"] == 1 and msg["seed"] == 0 and msg["control_period_s"] == 0.01, msg
        print(json.dumps({"ok": True}), flush=True)
    elif msg["type"] == "step":
        if msg["step"] < bad_step:
            print('{"pedal": 0.1, "brake": 0}', flush=True)
        elif mode == "exit":
            print("giving up", file=sys.stderr, flush=True)
            sys.exit(3)
        elif mode == "hang":
            time.sleep(1000)
        elif mode == "garbage":
            print("this is not json", flush=True)
        elif mode == "nan":
            print(json.dumps({"pedal": float("nan"), "brake": 0.0}), flush=True)
        elif mode == "range":
            print(json.dumps({"pedal": 1.5, "brake": 0.0}), flush=True)
"#;

/// The script, in `dir`.
fn misbehaving_script(dir: &Path) -> PathBuf {
    let path = dir.join("misbehave.py");
    std::fs::write(&path, MISBEHAVING).unwrap();
    path
}

/// Whether process `pid` exists (running, or a zombie nobody has reaped).
fn process_exists(pid: &str) -> bool {
    Path::new("/proc").join(pid.trim()).exists()
}

/// The CSV trace's `t_s` column.
fn trace_times(csv: &Path) -> Vec<f64> {
    common::trace_column(csv, "t_s")
}

/// Each failure: the mode, and what the message must say about what was received.
const FAILURES: [(&str, &str); 5] = [
    (
        "exit",
        "received nothing: the process exited (exit status: 3); its last stderr lines: giving up",
    ),
    (
        "hang",
        "received no answer within the 0.5 s timeout (the process was killed)",
    ),
    ("garbage", "received `this is not json`: not JSON"),
    (
        "nan",
        r#"received `{"pedal": NaN, "brake": 0.0}`: pedal = NaN: not a finite number, must be in [0, 1]"#,
    ),
    (
        "range",
        r#"received `{"pedal": 1.5, "brake": 0.0}`: pedal = 1.5: out of range, must be in [0, 1]"#,
    ),
];

#[test]
fn the_example_pi_controller_tracks_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("trace.csv");
    let json = dir.path().join("summary.json");
    let name = pi_controller();
    let out = gradbed(&[
        "run",
        "--controller",
        &name,
        "--no-record",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", describe(&out));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(summary["controller"], name.as_str());
    // Measured: RMS 3.42 km/h (GA-SDC: 3.40, mostly the set-point's step itself),
    // steady state 0.25 km/h, overshoot 5.7 %.
    let rms = summary["metrics"]["rms_error_kmh"].as_f64().unwrap();
    let steady = summary["metrics"]["steady_state_error_kmh"].as_f64().unwrap();
    assert!(rms < 3.6, "RMS error {rms} km/h");
    assert!(steady < 0.5, "steady-state error {steady} km/h");
    // The controller's signals are trace columns; the whole 20 s are there.
    let header = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_owned();
    for column in ["ctrl_error_mps", "ctrl_integral_mps_s", "ctrl_force_n"] {
        assert!(header.split(',').any(|c| c == column), "{column} in {header}");
    }
    assert_eq!(trace_times(&csv).last().copied(), Some(20.0));
}

#[test]
fn each_failure_exits_1_naming_step_time_and_answer_keeping_the_trace_and_no_process() {
    let dir = tempfile::tempdir().unwrap();
    let script = misbehaving_script(dir.path());
    for (mode, received) in FAILURES {
        let csv = dir.path().join(format!("{mode}.csv"));
        let pid_file = dir.path().join(format!("{mode}.pid"));
        let name = format!(
            "exec:python3 {} {mode} {} {BAD_STEP}",
            script.display(),
            pid_file.display()
        );
        // One mode writes a recording too (the other runs skip its cost).
        let rrd = dir.path().join(format!("{mode}.rrd"));
        let mut args = vec![
            "run",
            "--controller",
            &name,
            "--controller-timeout",
            "0.5",
            "--csv",
            csv.to_str().unwrap(),
        ];
        match mode {
            "hang" => args.extend(["--record", rrd.to_str().unwrap()]),
            _ => args.push("--no-record"),
        }
        let out = gradbed(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{mode}: {}", describe(&out));
        let expected =
            format!("controller failure at t = 0.500 s: `{name}` at step {BAD_STEP} (t = 0.500 s): {received}");
        assert!(
            stderr.contains(&expected),
            "{mode}: expected\n{expected}\n{}",
            describe(&out)
        );
        // The trace is kept, up to the failing step.
        let times = trace_times(&csv);
        assert_eq!(times.len(), 51, "{mode}: rows 0 to 0.5 s");
        assert_eq!(times.last().copied(), Some(0.5), "{mode}");
        if mode == "hang" {
            // The recording is finished (the sink path of a physics failure).
            assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000, "{mode}: recording");
        }
        // No process is left running (gradbed killed and reaped it before exiting).
        let pid = std::fs::read_to_string(&pid_file).unwrap();
        assert!(!process_exists(&pid), "{mode}: process {pid} is still there");
    }
}

/// Through the library, in this process: a zombie of ours would show in /proc, so the
/// process being gone proves it was reaped, not just reparented.
#[test]
fn failures_through_the_library_reap_the_process_and_keep_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    let script = misbehaving_script(dir.path());
    let mut registry = ControllerRegistry::builtin();
    registry.set_external_settings(ExternalSettings { step_timeout_s: 0.5 });
    let exp = Experiment::builder().seed(0).build().unwrap();
    for (mode, received) in FAILURES {
        let csv = dir.path().join(format!("lib-{mode}.csv"));
        let pid_file = dir.path().join(format!("lib-{mode}.pid"));
        let name = format!(
            "exec:python3 {} {mode} {} {BAD_STEP}",
            script.display(),
            pid_file.display()
        );
        let mut controller = exp.controller(&registry, &name).unwrap();
        let mut sinks = Tee::new();
        sinks.push(CsvTrace::create(&csv).unwrap());
        let outcome = exp.run_with(controller.as_mut(), &mut sinks).unwrap();
        drop(sinks);
        let failure = outcome.failure.expect("the run fails");
        assert_eq!(failure.t_s, 0.5, "{mode}");
        let SimErrorKind::Controller { message } = &failure.kind else {
            panic!("{mode}: {failure}");
        };
        assert!(
            message.contains(&format!("at step {BAD_STEP}")) && message.contains(received),
            "{mode}: {message}"
        );
        assert_eq!(outcome.summary.error.as_deref(), Some(failure.to_string().as_str()));
        assert_eq!(trace_times(&csv).last().copied(), Some(0.5), "{mode}");
        // Gone while the controller still exists: reaped at the failure.
        let pid = std::fs::read_to_string(&pid_file).unwrap();
        assert!(!process_exists(&pid), "{mode}: process {pid} is still there");
    }
}

#[test]
fn a_missing_program_or_a_bad_command_is_bad_input() {
    let out = gradbed(&["run", "--controller", "exec:no-such-program-gradbed", "--no-record"]);
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot find the program `no-such-program-gradbed`"));
    let out = gradbed(&["run", "--controller", "exec:python3 'unclosed", "--no-record"]);
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot split"));
}

#[test]
fn runs_are_deterministic_and_the_process_ends_with_the_run() {
    let registry = ControllerRegistry::builtin();
    let exp = Experiment::builder().seed(3).build().unwrap();
    let mut controller = exp.controller(&registry, &pi_controller()).unwrap();
    let a = exp.run(controller.as_mut()).unwrap();
    // The same controller again: reset starts a new process.
    let b = exp.run(controller.as_mut()).unwrap();
    assert!(a.failure.is_none() && b.failure.is_none());
    let v = |o: &gradbed::experiment::Outcome| o.samples.iter().map(|s| s.v_mps.to_bits()).collect::<Vec<_>>();
    assert_eq!(v(&a), v(&b));
    assert_eq!(a.summary.metrics.rms_error_kmh, b.summary.metrics.rms_error_kmh);
}

#[test]
fn a_sweep_runs_one_process_per_case_in_parallel() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("exec.toml");
    let out = dir.path().join("exec.jsonl");
    std::fs::write(
        &sweep,
        format!(
            "description = \"exec controller\"\nseed = 1\nsamples = 1\nfailure_rms_error_kmh = 50.0\n[axes]\nscenario = [\"set-point\"]\n\
             controller = [\"{}\"]\ngrade_amplitude_pct = [0.0, 2.0, 4.0, 6.0]\n",
            pi_controller()
        ),
    )
    .unwrap();
    let run = gradbed(&[
        "stress",
        sweep.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
        "--jobs",
        "2",
    ]);
    assert_eq!(run.status.code(), Some(0), "{}", describe(&run));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4);
    for l in &lines {
        assert!(l["error"].is_null(), "{l}");
        let rms = l["metrics"]["rms_error_kmh"].as_f64().unwrap();
        assert!(rms < 4.0, "{l}");
    }
}

/// A process that checks each step holds every read key of the one table
/// (`control::quantities`, passed as its arguments) and answers the command form
/// `form`: `accel` (a P law on the reference as an acceleration, with a steering
/// angle), `force`, or `pedals`.
const EVERY_QUANTITY: &str = r#"
import json, sys
form, keys = sys.argv[1], sys.argv[2:]
for line in sys.stdin:
    msg = json.loads(line)
    if msg["type"] == "init":
        print(json.dumps({"ok": True}), flush=True)
    elif msg["type"] == "step":
        missing = [k for k in keys if k not in msg]
        if missing:
            print(json.dumps({"missing": missing}), flush=True)
            continue
        e = msg["reference_mps"] - msg["speed_mps"]
        if form == "accel":
            print(json.dumps({"accel_mps2": 0.8 * e, "steer_rad": 0.0}), flush=True)
        elif form == "force":
            print(json.dumps({"force_n": 1000.0 * e}), flush=True)
        else:
            print(json.dumps({"pedal": min(max(0.3 * e, 0.0), 1.0), "brake": 0.0, "steer_rad": 0.0}), flush=True)
"#;

#[test]
fn a_process_sees_every_quantity_of_the_table_and_may_command_acceleration_or_force() {
    use gradbed::control::quantities;
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("every.py");
    std::fs::write(&script, EVERY_QUANTITY).unwrap();
    let mut keys: Vec<&str> = quantities::reads().map(|e| e.key).collect();
    keys.dedup();
    let registry = ControllerRegistry::builtin();
    let exp = Experiment::builder().seed(0).duration_s(5.0).build().unwrap();
    for form in ["accel", "force", "pedals"] {
        let name = format!("exec:python3 {} {form} {}", script.display(), keys.join(" "));
        let mut controller = exp.controller(&registry, &name).unwrap();
        let mut sinks = Tee::new();
        let csv = dir.path().join(format!("{form}.csv"));
        sinks.push(CsvTrace::create(&csv).unwrap());
        let outcome = exp.run_with(controller.as_mut(), &mut sinks).unwrap();
        drop(sinks);
        assert!(outcome.failure.is_none(), "{form}: {:?}", outcome.failure);
        let v = common::trace_column(&csv, "v_mps");
        assert!(v.last().unwrap() > &1.0, "{form}: the car moved ({:?})", v.last());
    }
}
