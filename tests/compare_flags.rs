//! Flags shared across the commands: `compare`'s `--scenario`/`--terrain`
//! filters, `--jobs`, `--control-rate`, `--physics-rate`; `bench --physics-rate`.

use crate::common;

use std::fs;
use std::path::Path;

use serde_json::Value;

use common::{describe, gradbed};

/// `compare --json` with `extra` flags on the rising scenario over flat ground: each
/// row's (controller, scenario, terrain) and metrics without the wall-clock ones.
fn rows(dir: &Path, name: &str, extra: &[&str]) -> Vec<(String, String)> {
    let json = dir.join(name);
    let mut args = vec![
        "compare",
        "--controller",
        "ga-sdc",
        "--controller",
        "pid",
        "--json",
        json.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = gradbed(&args);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    let v: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let mut m = r["metrics"].clone();
            let m = m.as_object_mut().unwrap();
            m.remove("control_step_ns_median");
            m.remove("control_step_ns_p99");
            (
                format!("{} {} {}", r["controller"], r["scenario"], r["terrain"]),
                serde_json::to_string(m).unwrap(),
            )
        })
        .collect()
}

/// The filters pick the runs (in the paper's order); two threads give the rows of one;
/// the control and physics rates reach the runs; a name the paper does not have is
/// refused.
#[test]
fn compare_filters_threads_and_rates() {
    let dir = tempfile::tempdir().unwrap();
    let filter = ["--scenario", "stop-and-go", "--scenario", "rising", "--terrain", "flat"];
    let one = rows(dir.path(), "one.json", &filter);
    let names: Vec<&str> = one.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "\"ga-sdc\" \"rising\" \"flat\"",
            "\"pid\" \"rising\" \"flat\"",
            "\"ga-sdc\" \"stop-and-go\" \"flat\"",
            "\"pid\" \"stop-and-go\" \"flat\""
        ]
    );
    let mut two_threads = filter.to_vec();
    two_threads.extend(["--jobs", "2"]);
    assert_eq!(rows(dir.path(), "two.json", &two_threads), one);
    for (flag, value) in [("--control-rate", "50"), ("--physics-rate", "2000")] {
        let mut other = filter.to_vec();
        other.extend([flag, value]);
        let changed = rows(dir.path(), "rate.json", &other);
        assert_eq!(changed.len(), one.len());
        assert_ne!(changed, one, "{flag} {value} changed nothing");
    }
    let o = gradbed(&["compare", "--scenario", "cruise-60s"]);
    assert_eq!(o.status.code(), Some(2), "{}", describe(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("set-point"));
}

/// `bench --physics-rate` runs the plant at that rate (its report says so) within the
/// range `run` and `drive` accept, and refuses a rate outside it.
#[test]
fn bench_takes_the_physics_rate() {
    let o = gradbed(&["bench", "--duration", "1", "--repeats", "1", "--physics-rate", "2000"]);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("at 2000 Hz physics"),
        "{}",
        describe(&o)
    );
    let o = gradbed(&["bench", "--duration", "1", "--repeats", "1", "--physics-rate", "50"]);
    assert_eq!(o.status.code(), Some(2), "{}", describe(&o));
}
