//! JUnit output, read back with a JUnit parser (`junit-parser`, the
//! form CI systems read): a passing and a failing sweep, and a run against a limit.

use crate::common;

use std::path::Path;
use std::process::Command;

fn gradbed(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(args)
        .env("GRADBED_DATA_DIR", common::root())
        .current_dir(dir)
        .output()
        .expect("gradbed runs")
}

fn parse(path: &Path) -> junit_parser::TestSuites {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    junit_parser::from_reader(std::io::BufReader::new(file)).expect("valid JUnit XML")
}

/// A two-run sweep (GA-SDC on the sine road, two grades) with one threshold; `max`
/// decides whether it passes.
fn sweep(dir: &Path, max: f64) -> std::path::PathBuf {
    let path = dir.join(format!("sweep-{max}.toml"));
    std::fs::write(
        &path,
        format!(
            r#"description = "junit test"
seed = 1
failure_rms_error_kmh = 3.0
[axes]
scenario = ["rising"]
controller = ["ga-sdc"]
road = ["sine"]
grade_amplitude_pct = [0.0, 6.0]
[[thresholds]]
name = "GA-SDC RMS error p95 <= {max} km/h at each grade"
metric = "rms_error_kmh"
statistic = "p95"
max = {max}
per = ["grade_amplitude_pct"]
"#
        ),
    )
    .unwrap();
    path
}

/// The passing sweep's file: one suite, the threshold and the run limit as passing
/// test cases. The failing one's: the threshold fails with each breached cell's value,
/// the limit and the replay command of its worst run; the exit code is 1.
#[test]
fn sweep_verdicts_as_junit() {
    let dir = std::env::temp_dir().join(format!("gradbed-junit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (max, passes) in [(50.0, true), (0.01, false)] {
        let sweep = sweep(&dir, max);
        let junit = dir.join(format!("verdicts-{max}.xml"));
        let out = dir.join(format!("runs-{max}.jsonl"));
        let o = gradbed(
            &[
                "stress",
                sweep.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--no-plots",
                "--jobs",
                "1",
                "--junit",
                junit.to_str().unwrap(),
            ],
            &dir,
        );
        assert_eq!(o.status.code(), Some(if passes { 0 } else { 1 }), "{o:?}");
        let suites = parse(&junit);
        assert_eq!(suites.suites.len(), 1);
        let suite = &suites.suites[0];
        assert_eq!(suite.tests, 2);
        let names: Vec<&str> = suite.cases.iter().map(|c| c.original_name.as_str()).collect();
        assert_eq!(
            names,
            [
                format!("GA-SDC RMS error p95 <= {max} km/h at each grade").as_str(),
                "every run completes within the sweep's RMS limit"
            ]
        );
        assert!(suite.cases[1].status.is_success());
        if passes {
            assert_eq!(suite.failures, 0);
            assert!(suite.cases[0].status.is_success());
        } else {
            assert_eq!(suite.failures, 1);
            let junit_parser::TestStatus::Failure(f) = &suite.cases[0].status else {
                panic!("{:?}", suite.cases[0].status)
            };
            assert!(f.message.starts_with("2 of 2 cells breached"), "{}", f.message);
            // Each breached cell: its value, the limit, the worst run's replay.
            assert_eq!(f.text.lines().count(), 2, "{}", f.text);
            for line in f.text.lines() {
                assert!(
                    line.contains("p95 rms_error_kmh = ") && line.contains("above the limit 0.01"),
                    "{line}"
                );
                assert!(
                    line.contains(&format!("gradbed run --sweep {} --case ", sweep.display())),
                    "{line}"
                );
                let value: f64 = line
                    .split("= ")
                    .nth(2)
                    .unwrap()
                    .split(',')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap();
                assert!(value > 0.01, "{line}");
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run against `--max-rms-kmh`: a breach is a failed test case carrying the measured
/// value and the limit, and exit 1; within the limit it passes, with the metrics as
/// properties.
#[test]
fn run_limits_as_junit() {
    let dir = std::env::temp_dir().join(format!("gradbed-junit-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (limit, passes) in [("10", true), ("0.01", false)] {
        let junit = dir.join(format!("run-{limit}.xml"));
        let o = gradbed(
            &[
                "run",
                "--scenario",
                "rising",
                "--no-record",
                "--max-rms-kmh",
                limit,
                "--junit",
                junit.to_str().unwrap(),
            ],
            &dir,
        );
        assert_eq!(o.status.code(), Some(if passes { 0 } else { 1 }), "{o:?}");
        let suites = parse(&junit);
        let case = &suites.suites[0].cases[0];
        assert_eq!(case.original_name, "ga-sdc / rising / undulating");
        assert_eq!(case.classname.as_deref(), Some("gradbed.run.ga-sdc"));
        let rms: f64 = case
            .properties
            .hashmap
            .get("rms_error_kmh")
            .expect("the RMS error as a property")
            .parse()
            .unwrap();
        assert!(rms > 0.0 && rms < 10.0, "{rms}");
        match (&case.status, passes) {
            (s, true) => assert!(s.is_success(), "{s:?}"),
            (junit_parser::TestStatus::Failure(f), false) => {
                assert!(
                    f.message
                        .contains(&format!("RMS error {rms:.4} km/h, above the limit 0.01 km/h")),
                    "{}",
                    f.message
                );
                assert!(
                    f.text.contains("replay: ") && f.text.contains("--scenario rising"),
                    "{}",
                    f.text
                );
            }
            (s, false) => panic!("{s:?}"),
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--junit` naming the sweep file (an input) or the result file is refused (exit 2)
/// before anything runs, and the sweep file is left as it was.
#[test]
fn junit_never_overwrites_an_input_or_the_results() {
    let dir = std::env::temp_dir().join(format!("gradbed-junit-clash-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sweep = sweep(&dir, 50.0);
    let before = std::fs::read(&sweep).unwrap();
    let out = dir.join("runs.jsonl");
    for junit in [sweep.clone(), out.clone()] {
        let o = gradbed(
            &[
                "stress",
                sweep.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--junit",
                junit.to_str().unwrap(),
            ],
            &dir,
        );
        assert_eq!(o.status.code(), Some(2), "{o:?}");
    }
    assert_eq!(std::fs::read(&sweep).unwrap(), before);
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
