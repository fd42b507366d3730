//! The committed JSON Schemas (docs/schemas/) describe the real
//! outputs: a run's summary JSON, every line of a sweep's result file and the sweep
//! summary validate against them, and outputs that break the contract (a metric missing,
//! an unknown key, a bad hash) do not.

use crate::common;

use std::fs;
use std::path::{Path, PathBuf};

use jsonschema::{Retrieve, Uri, Validator};
use serde_json::Value;

use common::{describe, gradbed, root};

/// Resolves `https://gradbed.invalid/schemas/NAME` (the schemas' `$id`s) to
/// docs/schemas/NAME: the schemas refer to each other, and nothing is fetched.
struct SchemaFolder(PathBuf);

impl Retrieve for SchemaFolder {
    fn retrieve(&self, uri: &Uri<String>) -> Result<Value, Box<dyn std::error::Error + Send + Sync>> {
        let name = uri
            .as_str()
            .strip_prefix("https://gradbed.invalid/schemas/")
            .ok_or_else(|| format!("not a gradbed schema: {}", uri.as_str()))?;
        Ok(serde_json::from_str(&fs::read_to_string(self.0.join(name))?)?)
    }
}

fn schema_dir() -> PathBuf {
    root().join("docs/schemas")
}

fn validator(name: &str) -> Validator {
    let schema: Value = serde_json::from_str(&fs::read_to_string(schema_dir().join(name)).unwrap()).unwrap();
    jsonschema::meta::validate(&schema).unwrap_or_else(|e| panic!("{name} is not a valid schema: {e}"));
    jsonschema::options()
        .with_retriever(SchemaFolder(schema_dir()))
        .build(&schema)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Panics with every validation error of `instance`.
fn assert_valid(v: &Validator, instance: &Value, what: &str) {
    let errors: Vec<String> = v
        .iter_errors(instance)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "{what}: {}", errors.join("; "));
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `run --json` on a set-point run and on a drive cycle (which adds the drive-quality
/// ratings) validates against run-summary.schema.json; a summary without a metric, with
/// an unknown key or with a malformed input hash does not.
#[test]
fn run_summaries_validate() {
    let v = validator("run-summary.schema.json");
    let dir = tempfile::tempdir().unwrap();
    for (i, extra) in [
        &["--controller", "pid"][..],
        &["--scenario", "udds", "--vehicle", "leaf-2016", "--terrain", "flat"][..],
    ]
    .iter()
    .enumerate()
    {
        let json = dir.path().join(format!("run{i}.json"));
        let mut args = vec!["run", "--no-record", "--json", s(&json)];
        args.extend_from_slice(extra);
        let o = gradbed(&args);
        assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
        let summary = read_json(&json);
        assert!(summary["provenance"].is_object());
        assert_valid(&v, &summary, &format!("run {extra:?}"));
        if i == 1 {
            assert!(summary["drive_quality"].is_object());
        }
        let mut broken = summary.clone();
        broken["metrics"].as_object_mut().unwrap().remove("rms_error_kmh");
        assert!(!v.is_valid(&broken), "a summary without rms_error_kmh validated");
        let mut broken = summary.clone();
        broken["metrics"]["speed_kmh"] = Value::from(1.0);
        assert!(!v.is_valid(&broken), "an unknown metric validated");
        let mut broken = summary.clone();
        broken["provenance"]["inputs"][0]["sha256"] = Value::from("abc");
        assert!(!v.is_valid(&broken), "a malformed hash validated");
    }
}

/// Every line of a sweep's results (generated roads, a terrain file with its null grade,
/// runs that fail the RMS limit) validates against sweep-result-line.schema.json, and
/// its summary (with failures and a failed threshold) against sweep-summary.schema.json.
#[test]
fn sweep_lines_and_summary_validate() {
    let (line_v, summary_v) = (
        validator("sweep-result-line.schema.json"),
        validator("sweep-summary.schema.json"),
    );
    let dir = tempfile::tempdir().unwrap();
    let sweep = dir.path().join("s.toml");
    fs::write(
        &sweep,
        "description = \"schemas\"\nseed = 2\nsamples = 2\nfailure_rms_error_kmh = 3.2\n[axes]\n\
         scenario = [\"set-point\"]\ncontroller = [\"ga-sdc\", \"pid\"]\nroad = [\"sine\", \"slope-5pct\"]\n\
         grade_amplitude_pct = [0.0, 6.0]\nnoise_scale = { uniform = [0.5, 1.5] }\n\
         [[thresholds]]\nmetric = \"rms_error_kmh\"\nstatistic = \"max\"\nmax = 3.2\nper = [\"road\"]\n",
    )
    .unwrap();
    let out = dir.path().join("s.jsonl");
    let o = gradbed(&["stress", s(&sweep), "--out", s(&out), "--no-plots"]);
    assert_eq!(o.status.code(), Some(1), "the threshold should fail: {}", describe(&o));
    let text = fs::read_to_string(&out).unwrap();
    let lines: Vec<Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2 * 2 * 3);
    for (i, line) in lines.iter().enumerate() {
        assert_valid(&line_v, line, &format!("line {}", i + 1));
    }
    assert!(lines.iter().any(|l| l["params"]["grade_amplitude_pct"].is_null()));
    let summary = read_json(&dir.path().join("s.summary.json"));
    assert!(
        !summary["failures"].as_array().unwrap().is_empty(),
        "no failed runs to check"
    );
    assert_eq!(summary["thresholds"][0]["pass"], false);
    assert_valid(&summary_v, &summary, "summary");
    let mut broken = lines[0].clone();
    broken["params"]["friction_scale"] = Value::from(5.0);
    assert!(!line_v.is_valid(&broken), "a friction scale out of range validated");
    let mut broken = summary.clone();
    broken.as_object_mut().unwrap().remove("thresholds");
    assert!(!summary_v.is_valid(&broken), "a summary without thresholds validated");
}
