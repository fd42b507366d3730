//! Controllers as FMUs (`fmu:PATH.fmu`, FMI 2.0 and 3.0 co-simulation): FMUs built by
//! the tests themselves from tests/fmu-src/pi_controller.c (gcc, no FMI headers) and
//! packed with a model description written here. The PI as an FMU drives the
//! set-point scenario to the same trace, bit for bit, as the same PI in Rust; an
//! output mapped to a requested acceleration goes through the car's model; parameters
//! come from the mapping; every failure exits 2 before the run or 1 at the step, naming
//! the FMU, the variable or the step.

#![cfg(feature = "fmu")]

use crate::common;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{describe, gradbed, root};
use gradbed::control::{ControlOutput, Controller, ControllerRegistry, SettingsContext};
use gradbed::estimation::Measurements;
use gradbed::experiment::Experiment;
use gradbed::plan::{Plan, PlanClock};
use gradbed::record::Tee;
use gradbed::trace::CsvTrace;
use gradbed::types::PedalCommand;

/// How a test FMU is packed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Variant {
    /// 2 or 3.
    fmi: u8,
    /// Model exchange only (no `<CoSimulation>`).
    model_exchange_only: bool,
    /// No binary for this machine in the archive.
    no_binary: bool,
    /// `canBeInstantiatedOnlyOncePerProcess="true"`, and the binary refuses a second
    /// live instance.
    once_per_process: bool,
}

impl Variant {
    fn cs(fmi: u8) -> Self {
        Self {
            fmi,
            model_exchange_only: false,
            no_binary: false,
            once_per_process: false,
        }
    }
}

/// The model description of the PI (tests/fmu-src/pi-fmi2.xml or pi-fmi3.xml, which
/// .ci/run's FMU step packs too), with `v`'s interface element.
fn model_description(v: Variant) -> String {
    let once = if v.once_per_process { "true" } else { "false" };
    let interface = if v.model_exchange_only {
        r#"<ModelExchange modelIdentifier="pi"/>"#.to_owned()
    } else {
        format!(
            r#"<CoSimulation modelIdentifier="pi" canHandleVariableCommunicationStepSize="true" canBeInstantiatedOnlyOncePerProcess="{once}"/>"#
        )
    };
    let template = root().join(format!("tests/fmu-src/pi-fmi{}.xml", v.fmi));
    std::fs::read_to_string(&template)
        .unwrap()
        .replace("@INTERFACE@", &interface)
}

/// Compiles pi_controller.c for `v` into `dir`, returning the library.
fn compile(dir: &Path, v: Variant) -> PathBuf {
    let lib = dir.join(format!(
        "pi{}{}.so",
        v.fmi,
        if v.once_per_process { "-once" } else { "" }
    ));
    if lib.is_file() {
        return lib;
    }
    let mut gcc = Command::new("gcc");
    gcc.args(["-shared", "-fPIC", "-O2", "-ffp-contract=off", "-Wall", "-Werror"])
        .arg(format!("-DFMI_MAJOR={}", v.fmi));
    if v.once_per_process {
        gcc.arg("-DONCE_PER_PROCESS");
    }
    let out = gcc
        .arg("-o")
        .arg(&lib)
        .arg(root().join("tests/fmu-src/pi_controller.c"))
        .output()
        .expect("run gcc");
    assert!(out.status.success(), "gcc: {}", describe(&out));
    lib
}

/// Builds and packs the PI as `dir/NAME.fmu`.
fn build_fmu(dir: &Path, name: &str, v: Variant) -> PathBuf {
    let lib = compile(dir, v);
    let path = dir.join(format!("{name}.fmu"));
    let file = std::fs::File::create(&path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("modelDescription.xml", options).unwrap();
    zip.write_all(model_description(v).as_bytes()).unwrap();
    if !v.no_binary {
        let platform = if v.fmi == 2 { "linux64" } else { "x86_64-linux" };
        zip.start_file(format!("binaries/{platform}/pi.so"), options).unwrap();
        zip.write_all(&std::fs::read(lib).unwrap()).unwrap();
    } else {
        // Another platform's folder only: the most common FMU problem.
        zip.start_file("binaries/win64/pi.dll", options).unwrap();
        zip.write_all(b"not for this machine").unwrap();
    }
    zip.finish().unwrap();
    path
}

fn fmu_name(path: &Path) -> String {
    format!("fmu:{}", path.display())
}

/// The same PI as pi_controller.c, in Rust: the same operations in the same order.
struct RustPi {
    kp: f64,
    ki: f64,
    integral: f64,
    clock: PlanClock,
}

impl RustPi {
    fn new() -> Self {
        Self {
            kp: 0.5,
            ki: 0.1,
            integral: 0.0,
            clock: PlanClock::default(),
        }
    }
}

impl Controller for RustPi {
    fn name(&self) -> &str {
        "rust-pi"
    }
    fn reset(&mut self) {
        self.integral = 0.0;
        self.clock = PlanClock::default();
    }
    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
    }
    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let (plan, elapsed_s) = self.clock.tick(dt_s).expect("a plan before the first step");
        let e = plan.profile_mps(elapsed_s) - m.speed_mps;
        self.integral += e * dt_s; // the C: integral = integral + e * h
        let u = self.kp * e + self.ki * self.integral;
        let pedal = if u > 0.0 { u.min(1.0) } else { 0.0 };
        let brake = if u < 0.0 { (-u).min(1.0) } else { 0.0 };
        ControlOutput::from_command(PedalCommand::pedals(pedal, brake))
    }
}

/// Runs `name` from `registry` on the default experiment (e2o, set-point, seed 0),
/// writing the trace to `csv`.
fn run_to_csv(registry: &ControllerRegistry, name: &str, csv: &Path) -> gradbed::experiment::Outcome {
    let exp = Experiment::builder().seed(0).build().unwrap();
    let mut controller = exp.controller(registry, name).unwrap();
    let mut sinks = Tee::new();
    sinks.push(CsvTrace::create(csv).unwrap());
    let outcome = exp.run_with(controller.as_mut(), &mut sinks).unwrap();
    drop(sinks);
    outcome
}

#[test]
fn the_pi_as_an_fmu_gives_the_rust_pis_trace_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mut registry = ControllerRegistry::builtin();
    registry.register_fn("rust-pi", "the test PI", |_| Box::new(RustPi::new()));
    let rust_csv = dir.path().join("rust.csv");
    let rust = run_to_csv(&registry, "rust-pi", &rust_csv);
    assert!(rust.failure.is_none());
    let rust_text = std::fs::read_to_string(&rust_csv).unwrap();
    // 20 s at 10 ms: a real run that tracks.
    assert_eq!(rust_text.lines().count(), 2002, "header and 2001 rows");
    let rms = rust.summary.metrics.rms_error_kmh.expect("an RMS error");
    assert!(rms < 6.0, "{rms} km/h");
    for fmi in [2, 3] {
        let fmu = build_fmu(dir.path(), &format!("pi{fmi}"), Variant::cs(fmi));
        let csv = dir.path().join(format!("fmu{fmi}.csv"));
        let outcome = run_to_csv(&registry, &fmu_name(&fmu), &csv);
        assert!(outcome.failure.is_none(), "FMI {fmi}: {:?}", outcome.failure);
        let text = std::fs::read_to_string(&csv).unwrap();
        // Every column of every row, as written (floats in shortest round-trip form):
        // equal text is equal bits.
        assert_eq!(text.lines().count(), rust_text.lines().count(), "FMI {fmi}");
        for (k, (a, b)) in text.lines().zip(rust_text.lines()).enumerate() {
            assert_eq!(a, b, "FMI {fmi}: trace line {k} differs");
        }
        assert_eq!(
            outcome.summary.metrics.rms_error_kmh.map(f64::to_bits),
            rust.summary.metrics.rms_error_kmh.map(f64::to_bits)
        );
    }
}

/// Writes `text` as the mapping beside `fmu`.
fn write_mapping(fmu: &Path, text: &str) {
    std::fs::write(fmu.with_extension("mapping.toml"), text).unwrap();
}

/// Runs `gradbed run --controller fmu:.. --no-record` with `extra` flags.
fn run_cli(fmu: &Path, extra: &[&str]) -> std::process::Output {
    let name = fmu_name(fmu);
    let mut args = vec!["run", "--controller", name.as_str(), "--no-record"];
    args.extend_from_slice(extra);
    gradbed(&args)
}

#[test]
fn the_cli_runs_an_fmu_by_name_and_each_bad_fmu_or_mapping_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    for fmi in [2u8, 3] {
        let fmi_dir = dir.path().join(format!("fmi{fmi}"));
        std::fs::create_dir(&fmi_dir).unwrap();
        let dir = fmi_dir.as_path();
        // By name, no mapping: speed_mps and reference_mps fed, pedal and brake read.
        let good = build_fmu(dir, "good", Variant::cs(fmi));
        let json = dir.join("summary.json");
        let out = run_cli(&good, &["--json", json.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(0), "FMI {fmi}: {}", describe(&out));
        let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(summary["controller"], fmu_name(&good).as_str());

        let me = build_fmu(
            dir,
            "me",
            Variant {
                model_exchange_only: true,
                ..Variant::cs(fmi)
            },
        );
        let no_binary = build_fmu(
            dir,
            "nobin",
            Variant {
                no_binary: true,
                ..Variant::cs(fmi)
            },
        );
        let platform = if fmi == 2 {
            "binaries/linux64/pi.so"
        } else {
            "binaries/x86_64-linux/pi.so"
        };
        let (real, integer) = if fmi == 2 {
            ("Real", "Integer")
        } else {
            ("Float64", "Int32")
        };
        let mut cases: Vec<(PathBuf, Option<&str>, String)> = vec![
            (
                me.clone(),
                None,
                format!("FMU {}: offers model exchange only (no <CoSimulation>", me.display()),
            ),
            (
                no_binary.clone(),
                None,
                format!(
                    "FMU {}: has no binary for this machine (x86_64-linux): {platform} is missing from the archive (its binaries: win64)",
                    no_binary.display()
                ),
            ),
        ];
        let mapped = |name: &str| dir.join(format!("{name}.fmu"));
        let mapping_cases: [(&str, &str, String); 7] = [
            (
                "missing",
                "[inputs]\nnope = \"speed_mps\"\n",
                "key `inputs.nope` = \"speed_mps\": FMU_PATH has no variable `nope` (its inputs: speed_mps, reference_mps, grade_in)".into(),
            ),
            (
                "causality",
                "[inputs]\nkp = \"speed_mps\"\n",
                "key `inputs.kp` = \"speed_mps\": variable `kp` of FMU_PATH has causality parameter: must be input".into(),
            ),
            (
                "type",
                "[outputs]\npedal = \"fail_status\"\n",
                format!("key `outputs.pedal` = \"fail_status\": variable `fail_status` of FMU_PATH is {integer}: must be {real}"),
            ),
            (
                "unit",
                "[inputs]\nspeed_mps = \"accel_mps2\"\n",
                if fmi == 2 {
                    "key `inputs.speed_mps` = \"accel_mps2\": variable `speed_mps` of FMU_PATH is in `m/s`, which is not m/s2".into()
                } else {
                    "key `inputs.speed_mps` = \"accel_mps2\": variable `speed_mps` of FMU_PATH is in m/s, whose <BaseUnit> is not m/s2".into()
                },
            ),
            (
                "quantity",
                "[inputs]\nspeed_mps = \"speed_kmh\"\n",
                "key `inputs.speed_mps` = \"speed_kmh\": must be one of t_s, dt_s, speed_mps".into(),
            ),
            (
                "parameter",
                "[parameters]\nfail_status = 2.5\n",
                format!("key `parameters.fail_status` = 2.5: `fail_status` is {integer}: must be an integer"),
            ),
            (
                "outputs",
                "[outputs]\npedal = \"pedal\"\naccel_mps2 = \"u\"\n",
                "key `outputs` = \"accel_mps2, pedal\": must map either pedal (and brake), or accel_mps2, or force_n: exactly one of the three".into(),
            ),
        ];
        for (name, mapping, _) in &mapping_cases {
            let fmu = build_fmu(dir, name, Variant::cs(fmi));
            write_mapping(&fmu, mapping);
        }
        for (name, _, expected) in &mapping_cases {
            let fmu = mapped(name);
            let mapping = fmu.with_extension("mapping.toml");
            let expected = format!(
                "{}: {}",
                mapping.display(),
                expected.replace("FMU_PATH", &fmu.display().to_string())
            );
            cases.push((fmu, Some(name), expected));
        }
        for (fmu, what, expected) in cases {
            let out = run_cli(&fmu, &[]);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "FMI {fmi} {what:?}: {}", describe(&out));
            assert!(
                stderr.contains(&expected),
                "FMI {fmi} {what:?}: expected\n{expected}\n{}",
                describe(&out)
            );
        }
        // A name of a file that is not there.
        let out = run_cli(&dir.join("absent.fmu"), &[]);
        assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
        assert!(String::from_utf8_lossy(&out.stderr).contains("absent.fmu: no such file"));
    }
}

/// Each status a step can fail with, and how the message names it.
const STEP_FAILURES: [(i32, &str, &str); 4] = [
    (3, "fmi2DoStep returned fmi2Error", "fmi3DoStep returned fmi3Error"),
    (2, "fmi2DoStep returned fmi2Discard", "fmi3DoStep returned fmi3Discard"),
    (4, "fmi2DoStep returned fmi2Fatal", "fmi3DoStep returned fmi3Fatal"),
    (3, "fmi2DoStep returned fmi2Error", "fmi3DoStep returned fmi3Error"),
];

/// The CSV trace's `t_s` column.
fn trace_times(csv: &Path) -> Vec<f64> {
    common::trace_column(csv, "t_s")
}

#[test]
fn a_step_that_fails_exits_1_naming_the_fmu_step_and_time_keeping_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    for fmi in [2u8, 3] {
        for (k, (status, msg2, msg3)) in STEP_FAILURES.iter().enumerate() {
            let fmu = build_fmu(dir.path(), &format!("fail{fmi}-{k}"), Variant::cs(fmi));
            // The parameters come from the mapping file (the last case sets them through
            // a --controller-config's [fmu] section instead).
            let params = format!("fail_at_s = 0.5\nfail_status = {status}\n");
            let csv = dir.path().join(format!("fail{fmi}-{k}.csv"));
            let mut extra = vec!["--csv", csv.to_str().unwrap()];
            let config = dir.path().join(format!("config{fmi}-{k}.toml"));
            if k == 3 {
                std::fs::write(&config, format!("[fmu.parameters]\n{params}")).unwrap();
                extra.extend(["--controller-config", config.to_str().unwrap()]);
            } else {
                write_mapping(&fmu, &format!("[parameters]\n{params}"));
            }
            let out = run_cli(&fmu, &extra);
            assert_eq!(
                out.status.code(),
                Some(1),
                "FMI {fmi} status {status}: {}",
                describe(&out)
            );
            let what = if fmi == 2 { msg2 } else { msg3 };
            let expected = format!(
                "controller failure at t = 0.500 s: `{}` at step 50 (t = 0.500 s): {what}",
                fmu_name(&fmu)
            );
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(stderr.contains(&expected), "expected\n{expected}\n{}", describe(&out));
            let times = trace_times(&csv);
            assert_eq!(times.len(), 51, "rows 0 to 0.5 s");
            assert_eq!(times.last().copied(), Some(0.5));
        }
    }
}

/// Measurements at speed `v` on grade `grade`.
fn measurements(t_s: f64, v: f64, grade: f64) -> Measurements {
    let mut m = Measurements::default();
    m.t_s = t_s;
    m.speed_mps = v;
    m.grade_rad = grade;
    m
}

#[test]
fn a_controller_config_maps_an_acceleration_output_through_the_cars_model_with_its_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let exp = Experiment::builder().seed(0).build().unwrap();
    let car = exp.model();
    for fmi in [2u8, 3] {
        let fmu = build_fmu(dir.path(), &format!("accel{fmi}"), Variant::cs(fmi));
        // A file beside the FMU that must not be read: the config's section wins.
        write_mapping(&fmu, "[inputs]\nnope = \"speed_mps\"\n");
        let config = dir.path().join(format!("accel{fmi}.toml"));
        std::fs::write(
            &config,
            "[fmu.inputs]\nspeed_mps = \"speed_mps\"\nreference_mps = \"plan_target_mps\"\ngrade_in = \"grade_rad\"\n\
             [fmu.outputs]\naccel_mps2 = \"u\"\n[fmu.parameters]\nkp = 0.8\nki = 0.0\n",
        )
        .unwrap();
        let registry = ControllerRegistry::builtin();
        let data_dir = root();
        let ctx = SettingsContext {
            config: Some(&config),
            ..SettingsContext::new(&data_dir, "e2o")
        };
        let prepared = registry.prepare(&fmu_name(&fmu), &ctx).unwrap();
        assert_eq!(prepared.settings_files(), [fmu.clone(), config.clone()]);
        let mut c = prepared.build(car.clone());
        c.begin_run(&gradbed::control::RunInfo::new(0, 0.01));
        c.reset();
        let plan = Plan {
            target_mps: 12.0,
            horizon_s: 5.0,
            issued_s: 0.0,
            reference_mps: 10.0,
        };
        for (k, (v, grade)) in [(10.0, 0.0), (11.0, 0.05), (12.5, -0.03), (13.0, 0.0)]
            .into_iter()
            .enumerate()
        {
            let m = measurements(k as f64 * 0.01, v, grade);
            if k == 0 {
                c.on_plan(&plan, &m);
            }
            let out = c.step(&m, 0.01);
            assert!(c.failure().is_none(), "{:?}", c.failure());
            // u = kp e (ki = 0 from the file; the FMU's own kp is 0.5), e against the
            // plan's target (mapped to the FMU's reference input).
            let a = 0.8 * (12.0 - v);
            let force = (car.mass_kg + car.spin_mass_kg) * a
                + car.grade_force_n(grade)
                + car.rolling_force_n(grade)
                + car.drag_force_n(v);
            let expected = car.output_for_force(force, v, 0.0);
            assert_eq!(out, expected, "FMI {fmi} step {k}: a = {a} m/s2, F = {force} N");
            assert!(out.command.pedal > 0.0 || out.command.brake > 0.0, "step {k}: {out:?}");
        }
        c.end_run();
    }
}

#[test]
fn sweeps_run_fmu_cases_in_parallel_and_serialize_an_fmu_that_allows_one_instance() {
    let dir = tempfile::tempdir().unwrap();
    for (name, once) in [("pi", false), ("once", true)] {
        let fmu = build_fmu(
            dir.path(),
            name,
            Variant {
                once_per_process: once,
                ..Variant::cs(3)
            },
        );
        let sweep = dir.path().join(format!("{name}.toml"));
        let out = dir.path().join(format!("{name}.jsonl"));
        std::fs::write(
            &sweep,
            format!(
                "description = \"fmu controller\"\nseed = 1\nsamples = 1\nfailure_rms_error_kmh = 50.0\n[axes]\nscenario = [\"set-point\"]\n\
                 controller = [\"{}\"]\ngrade_amplitude_pct = [0.0, 2.0, 4.0, 6.0]\n",
                fmu_name(&fmu)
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
            "4",
        ]);
        assert_eq!(run.status.code(), Some(0), "{name}: {}", describe(&run));
        let lines: Vec<serde_json::Value> = std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 4, "{name}");
        for l in &lines {
            // The once-per-process binary refuses a second live instance: a run that
            // overlapped another would fail at its instantiation.
            assert!(l["error"].is_null(), "{name}: {l}");
            assert!(l["metrics"]["rms_error_kmh"].as_f64().unwrap() < 10.0, "{name}: {l}");
        }
    }
}

/// A C program that loads an FMI 2.0 binary and instantiates it twice, printing which
/// instantiations succeeded (`1 0`: the second was refused).
const TWICE: &str = r#"
#include <dlfcn.h>
#include <stdio.h>
typedef void *(*instantiate_fn)(const char *, int, const char *, const char *, const void *, int, int);
int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW);
    if (!lib || argc < 2) return 10;
    instantiate_fn instantiate = (instantiate_fn)dlsym(lib, "fmi2Instantiate");
    if (!instantiate) return 11;
    void *a = instantiate("a", 1, "g", "", 0, 0, 0);
    void *b = instantiate("b", 1, "g", "", 0, 0, 0);
    printf("%d %d\n", a != 0, b != 0);
    return 0;
}
"#;

#[test]
fn a_second_instance_of_a_once_per_process_fmu_waits_for_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let once = Variant {
        once_per_process: true,
        ..Variant::cs(2)
    };
    // The binary does refuse a second live instance (so the sweep above, which would
    // fail at an instantiation if two runs overlapped, proves the serialization).
    let lib = compile(dir.path(), once);
    std::fs::write(dir.path().join("twice.c"), TWICE).unwrap();
    let harness = dir.path().join("twice");
    let out = Command::new("gcc")
        .arg("-o")
        .arg(&harness)
        .arg(dir.path().join("twice.c"))
        .arg("-ldl")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", describe(&out));
    let out = Command::new(&harness).arg(&lib).output().unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "1 0", "{}", describe(&out));

    // Through gradbed: a controller in another thread waits at its reset until the
    // first ends its run, then instantiates.
    let fmu = build_fmu(dir.path(), "once", once);
    let registry = ControllerRegistry::builtin();
    let exp = Experiment::builder().seed(0).build().unwrap();
    let prepared = registry.prepare(&fmu_name(&fmu), &exp.settings_context()).unwrap();
    let model = exp.model();
    let mut a = prepared.build(model.clone());
    a.reset();
    assert!(a.failure().is_none(), "{:?}", a.failure());
    // The marker: a flag set just before the first controller ends its run; the
    // second's reset must not return before it is set.
    let a_ended = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (started_tx, started_rx) = std::sync::mpsc::channel();
    let b = std::thread::spawn({
        let a_ended = a_ended.clone();
        move || {
            let mut b = prepared.build(model);
            started_tx.send(()).unwrap();
            b.reset();
            let ended_first = a_ended.load(std::sync::atomic::Ordering::SeqCst);
            let failure = b.failure();
            b.end_run();
            (failure, ended_first)
        }
    });
    started_rx.recv().unwrap();
    // Give the second controller time to reach its reset (the assertion below holds
    // whatever the timing; this only makes the wait likely to be exercised).
    std::thread::sleep(std::time::Duration::from_millis(100));
    a_ended.store(true, std::sync::atomic::Ordering::SeqCst);
    a.end_run();
    let (failure, ended_first) = b.join().unwrap();
    assert!(failure.is_none(), "{failure:?}");
    assert!(
        ended_first,
        "the second instance's reset returned before the first ended its run"
    );
}

/// A sweep whose controller axis holds an `exec:` and an `fmu:`
/// controller (names with `:`, `/`, spaces) and that varies two other axes exits 0 and
/// writes each controller's heatmap under a file name made safe from its name.
#[test]
fn a_sweep_of_exec_and_fmu_controllers_over_two_axes_writes_its_heatmaps() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build_fmu(dir.path(), "pi", Variant::cs(3));
    let exec = format!(
        "exec:python3 {}",
        root().join("examples/controllers/pi_controller.py").display()
    );
    let sweep = dir.path().join("two.toml");
    std::fs::write(
        &sweep,
        format!(
            "description = \"exec and fmu over two axes\"\nseed = 1\nsamples = 1\nfailure_rms_error_kmh = 50.0\n[axes]\n\
             scenario = [\"set-point\"]\ncontroller = [\"{exec}\", \"{}\"]\ngrade_amplitude_pct = [0.0, 4.0]\nmass_error_pct = [0.0, 10.0]\n",
            fmu_name(&fmu)
        ),
    )
    .unwrap();
    let out = dir.path().join("two.jsonl");
    let run = gradbed(&[
        "stress",
        sweep.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert_eq!(run.status.code(), Some(0), "{}", describe(&run));
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 8);
    let mut heatmaps: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("two-heatmap-"))
        .collect();
    heatmaps.sort();
    // Two files a controller, named from it with only safe characters.
    assert_eq!(heatmaps.len(), 4, "{heatmaps:?}");
    for name in &heatmaps {
        assert!(
            name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)),
            "{name}"
        );
    }
    for prefix in ["two-heatmap-exec_python3_", "two-heatmap-fmu_"] {
        for ext in [".png", ".svg"] {
            assert!(
                heatmaps.iter().any(|n| n.starts_with(prefix) && n.ends_with(ext)),
                "no {prefix}*{ext} in {heatmaps:?}"
            );
        }
    }
    for name in &heatmaps {
        assert!(std::fs::metadata(dir.path().join(name)).unwrap().len() > 1000, "{name}");
    }
}

/// Set by `.ci/run`: a missing pythonfmu (or registry FMU folder) fails the tests of
/// FMUs other exporters built instead of skipping them.
pub const REQUIRE_FMU_TOOLS: &str = "GRADBED_REQUIRE_FMU_TOOLS";

/// An FMU built by pythonfmu (tests/fmu-src/python/speed_pi.py, packed by `python3 -m
/// pythonfmu build`), whose binary expects its host to carry Python, loads out of the
/// box (gradbed loads python3's libpython with global symbols first) and drives the
/// default run exactly as its Rust twin (the PI of pi_controller.c): every trace line
/// equal.
#[test]
fn a_pythonfmu_fmu_loads_and_drives_as_its_rust_twin() {
    let have = Command::new("python3")
        .args(["-c", "import pythonfmu"])
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        assert!(
            std::env::var_os(REQUIRE_FMU_TOOLS).is_none(),
            "{REQUIRE_FMU_TOOLS} is set and python3 has no pythonfmu (pip install pythonfmu)"
        );
        eprintln!("skipped: python3 has no pythonfmu (pip install pythonfmu==0.7.0 to run this test)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let built = Command::new("python3")
        .args(["-m", "pythonfmu", "build", "-f"])
        .arg(root().join("tests/fmu-src/python/speed_pi.py"))
        .arg("-d")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(built.status.success(), "{}", describe(&built));
    let mut registry = ControllerRegistry::builtin();
    registry.register_fn("rust-pi", "the test PI", |_| Box::new(RustPi::new()));
    let rust_csv = dir.path().join("rust.csv");
    let rust = run_to_csv(&registry, "rust-pi", &rust_csv);
    let csv = dir.path().join("python.csv");
    let fmu = dir.path().join("SpeedPI.fmu");
    let python = run_to_csv(&registry, &fmu_name(&fmu), &csv);
    assert!(python.failure.is_none(), "{:?}", python.failure);
    let (a, b) = (
        std::fs::read_to_string(&csv).unwrap(),
        std::fs::read_to_string(&rust_csv).unwrap(),
    );
    assert_eq!(a.lines().count(), 2002);
    for (k, (x, y)) in a.lines().zip(b.lines()).enumerate() {
        assert_eq!(x, y, "trace line {k} differs");
    }
    eprintln!(
        "pythonfmu SpeedPI: RMS error {:?} km/h, the Rust twin's {:?}",
        python.summary.metrics.rms_error_kmh, rust.summary.metrics.rms_error_kmh
    );
    // The CLI runs it too.
    let out = run_cli(&fmu, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", describe(&out));
}

/// Every read quantity of the one table (`control::quantities`) is an FMU input, by
/// name or mapped, and every command an output: the pedals (with the steering, read by
/// name when the FMU has a `steer_rad` output), an acceleration or a force, each with
/// the steering.
#[test]
fn an_fmu_may_read_every_quantity_of_the_table_and_give_every_command() {
    use gradbed::control::quantities::{self, Command};
    let dir = tempfile::tempdir().unwrap();
    let lib = compile(dir.path(), Variant::cs(3));
    let mut vars = String::new();
    let mut vr = 1;
    for e in quantities::reads() {
        vars.push_str(&format!(
            "<Float64 name=\"{}\" valueReference=\"{vr}\" causality=\"input\" variability=\"continuous\" unit=\"{}\" start=\"0\"/>\n",
            e.name,
            e.unit()
        ));
        vr += 1;
    }
    for (name, unit) in [
        ("pedal", "1"),
        ("brake", "1"),
        ("steer_rad", "rad"),
        ("a", "m/s2"),
        ("f", "N"),
    ] {
        vars.push_str(&format!(
            "<Float64 name=\"{name}\" valueReference=\"{vr}\" causality=\"output\" variability=\"discrete\" initial=\"calculated\" unit=\"{unit}\"/>\n"
        ));
        vr += 1;
    }
    let xml = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"3.0\" modelName=\"all\" instantiationToken=\"{{all}}\">\n\
         <CoSimulation modelIdentifier=\"pi\"/>\n<ModelVariables>\n{vars}</ModelVariables>\n</fmiModelDescription>\n"
    );
    let fmu = dir.path().join("all.fmu");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("modelDescription.xml", options).unwrap();
    zip.write_all(xml.as_bytes()).unwrap();
    zip.start_file("binaries/x86_64-linux/pi.so", options).unwrap();
    zip.write_all(&std::fs::read(lib).unwrap()).unwrap();
    zip.finish().unwrap();

    let registry = ControllerRegistry::builtin();
    let data_dir = root();
    let ctx = SettingsContext::new(&data_dir, "e2o");
    // By name: every input is a quantity of the table.
    registry.prepare(&fmu_name(&fmu), &ctx).unwrap();
    // Mapped: each quantity, and each form of command with the steering.
    let inputs: String = quantities::reads()
        .map(|e| format!("{0} = \"{0}\"\n", e.name))
        .collect();
    for outputs in [
        "pedal = \"pedal\"\nbrake = \"brake\"\nsteer_rad = \"steer_rad\"\n",
        "accel_mps2 = \"a\"\nsteer_rad = \"steer_rad\"\n",
        "force_n = \"f\"\nsteer_rad = \"steer_rad\"\n",
    ] {
        write_mapping(&fmu, &format!("[inputs]\n{inputs}[outputs]\n{outputs}"));
        if let Err(e) = registry.prepare(&fmu_name(&fmu), &ctx) {
            panic!("{outputs}: {e}");
        }
    }
    // Every command's name is an output's mapping key.
    for c in Command::ALL {
        let var = match c {
            Command::AccelMps2 => "a",
            Command::ForceN => "f",
            other => other.name(),
        };
        let extra = if matches!(c, Command::SteerRad) {
            "pedal = \"pedal\"\n"
        } else {
            ""
        };
        write_mapping(&fmu, &format!("[outputs]\n{} = \"{var}\"\n{extra}", c.name()));
        assert!(registry.prepare(&fmu_name(&fmu), &ctx).is_ok(), "{}", c.name());
    }
}
