//! Verdicts as JUnit XML, the test-report form GitHub, GitLab and Jenkins show: a
//! sweep's thresholds and failed runs (`gradbed stress --junit`), and single runs
//! against optional limits (`gradbed run --junit`, `gradbed compare --junit`). Each
//! failure carries the measured value, the limit and the command that replays it.
//! Written with `quick-junit` (the JUnit writer of cargo-nextest).

use std::path::Path;

use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};

use crate::experiment::RunSummary;
use crate::stress::report::Report as SweepReport;

/// Limits a run is held to, each optional.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunLimits {
    /// Largest whole-run RMS speed error, km/h.
    pub max_rms_error_kmh: Option<f64>,
    /// Largest steady-state error, km/h.
    pub max_steady_state_error_kmh: Option<f64>,
    /// Most accelerator/brake switches a minute ([`crate::metrics::Metrics::reversals_per_min`]).
    pub max_reversals_per_min: Option<f64>,
}

fn failure(message: String, description: String) -> TestCaseStatus {
    let mut status = TestCaseStatus::non_success(NonSuccessKind::Failure);
    status.set_message(message).set_description(description);
    status
}

/// A run as a test case named `controller / scenario / terrain`: it fails if the run
/// failed (physics, controller) or broke a limit; `replay` is the command that
/// repeats it.
pub fn run_case(summary: &RunSummary, limits: &RunLimits, replay: &str) -> TestCase {
    let name = format!("{} / {} / {}", summary.controller, summary.scenario, summary.terrain);
    let mut broken = Vec::new();
    if let Some(e) = &summary.error {
        broken.push(format!("the run failed: {e}"));
    }
    let m = &summary.metrics;
    for (what, value, limit, unit) in [
        ("RMS error", m.rms_error_kmh, limits.max_rms_error_kmh, "km/h"),
        (
            "steady-state error",
            m.steady_state_error_kmh,
            limits.max_steady_state_error_kmh,
            "km/h",
        ),
        (
            "pedal/brake reversals",
            m.reversals_per_min,
            limits.max_reversals_per_min,
            "a minute",
        ),
    ] {
        let Some(limit) = limit else { continue };
        match value {
            Some(v) if v <= limit => {}
            Some(v) => broken.push(format!("{what} {v:.4} {unit}, above the limit {limit} {unit}")),
            None => broken.push(format!("{what}: not measured (limit {limit} {unit})")),
        }
    }
    let status = if broken.is_empty() {
        TestCaseStatus::success()
    } else {
        failure(broken.join("; "), format!("replay: {replay}"))
    };
    let mut case = TestCase::new(name, status);
    case.set_classname(format!("gradbed.run.{}", summary.controller))
        .set_time(std::time::Duration::from_secs_f64(summary.wall_time_s.max(0.0)));
    for (key, value) in [
        ("rms_error_kmh", m.rms_error_kmh),
        ("steady_state_error_kmh", m.steady_state_error_kmh),
        ("reversals_per_min", m.reversals_per_min),
    ] {
        if let Some(v) = value {
            case.add_property((key.to_owned(), format!("{v}")));
        }
    }
    case.add_property(("seed".to_owned(), summary.seed.to_string()));
    case
}

/// Runs as one test suite `name`.
pub fn runs_report(name: &str, cases: Vec<TestCase>) -> Report {
    let mut suite = TestSuite::new(name.to_owned());
    suite.add_test_cases(cases);
    let mut report = Report::new("gradbed");
    report.add_test_suite(suite);
    report
}

/// A sweep's report as a test suite: one test case per threshold (failing with every
/// breached cell, its value, the limit and the command that replays the cell's worst
/// run) and one for the sweep's run limit (failing with each failed run's replay).
pub fn sweep_report(report: &SweepReport, sweep_path: &str) -> Report {
    let replay = |index: u64| report.replay_command(sweep_path, index);
    let mut suite = TestSuite::new(format!("gradbed stress {sweep_path}"));
    suite
        .add_property(("sweep".to_owned(), report.sweep.clone()))
        .add_property(("runs".to_owned(), report.runs.to_string()));
    for t in &report.thresholds {
        let breached: Vec<_> = t.cells.iter().filter(|c| !c.pass).collect();
        let status = if t.pass {
            TestCaseStatus::success()
        } else if t.cells.is_empty() {
            failure("no runs fall in this threshold's cells".into(), String::new())
        } else {
            let lines: Vec<String> = breached
                .iter()
                .map(|c| {
                    let cell: Vec<String> = c.cell.iter().map(|(k, v)| format!("{k} = {v}")).collect();
                    format!(
                        "{} [{}]: {} {} = {:.4}, above the limit {} ({} runs){}",
                        c.controller,
                        cell.join(", "),
                        t.statistic,
                        t.metric.name(),
                        c.value,
                        t.max,
                        c.n,
                        c.worst_index
                            .map_or(String::new(), |i| format!("; worst run: {}", replay(i)))
                    )
                })
                .collect();
            failure(
                format!("{} of {} cells breached: {}", breached.len(), t.cells.len(), lines[0]),
                lines.join("\n"),
            )
        };
        let mut case = TestCase::new(t.name.clone(), status);
        case.set_classname("gradbed.stress.threshold");
        let worst = t.cells.iter().map(|c| c.value).fold(f64::NEG_INFINITY, f64::max);
        case.add_property(("max".to_owned(), t.max.to_string()))
            .add_property(("worst_value".to_owned(), worst.to_string()));
        suite.add_test_case(case);
    }
    let status = if report.failures.is_empty() {
        TestCaseStatus::success()
    } else {
        let lines: Vec<String> = report
            .failures
            .iter()
            .map(|f| {
                let why = match (&f.error, f.rms_error_kmh) {
                    (Some(e), _) => e.clone(),
                    (None, Some(v)) => format!("RMS error {v:.4} km/h"),
                    (None, None) => "no RMS error".into(),
                };
                format!(
                    "run {} ({}): {why}; replay: {}",
                    f.index,
                    f.params.controller,
                    replay(f.index)
                )
            })
            .collect();
        failure(format!("{} failed runs: {}", lines.len(), lines[0]), lines.join("\n"))
    };
    let mut case = TestCase::new("every run completes within the sweep's RMS limit", status);
    case.set_classname("gradbed.stress.runs");
    suite.add_test_case(case);
    let mut out = Report::new("gradbed");
    out.add_test_suite(suite);
    out
}

/// Writes `report` to `path`.
pub fn write(report: &Report, path: &Path) -> std::io::Result<()> {
    let file = std::fs::File::create(path)?;
    let mut w = std::io::BufWriter::new(file);
    report.serialize(&mut w).map_err(std::io::Error::other)?;
    std::io::Write::flush(&mut w)
}
