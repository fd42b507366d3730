//! Provenance: `run --json`, `compare --json` and the sweep
//! summary name the build (version, git commit, dirty flag), the schema version, every
//! input file with its SHA-256 (checked against `sha256sum`), the command line and the
//! outputs.

use crate::common;

use std::path::Path;
use std::process::Command;

fn sha256sum(path: &Path) -> String {
    let out = Command::new("sha256sum").arg(path).output().expect("sha256sum runs");
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .next()
        .unwrap()
        .to_owned()
}

/// Checks a provenance object; returns its inputs' paths.
fn check(p: &serde_json::Value, outputs: &[&Path]) -> Vec<String> {
    assert_eq!(p["gradbed_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(p["schema_version"], 1);
    let commit = p["git_commit"].as_str().unwrap();
    let head = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(common::root())
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned());
    match head {
        // Built from this checkout: its commit (HEAD may have moved on since the build
        // only if the test binary is stale, which cargo does not allow).
        Some(head) => {
            assert_eq!(commit, head);
            assert!(["true", "false"].contains(&p["git_dirty"].as_str().unwrap()));
        }
        None => assert_eq!(commit, "unknown"),
    }
    let inputs = p["inputs"].as_array().unwrap();
    assert!(!inputs.is_empty());
    for input in inputs {
        let path = Path::new(input["path"].as_str().unwrap());
        assert_eq!(input["sha256"].as_str().unwrap(), sha256sum(path), "{}", path.display());
    }
    let written: Vec<&str> = p["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap())
        .collect();
    for o in outputs {
        assert!(
            written.contains(&o.to_str().unwrap()),
            "{written:?} lacks {}",
            o.display()
        );
    }
    assert!(p["command_line"].as_array().unwrap().len() > 1);
    inputs.iter().map(|i| i["path"].as_str().unwrap().to_owned()).collect()
}

fn gradbed(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(args)
        .env("GRADBED_DATA_DIR", common::root())
        .output()
        .expect("gradbed runs");
    assert!(out.status.success(), "{out:?}");
}

/// A run's summary names the vehicle, terrain, scenario and controller settings it read.
#[test]
fn run_summary_carries_provenance() {
    let dir = std::env::temp_dir().join(format!("gradbed-prov-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("run.json");
    gradbed(&[
        "run",
        "--scenario",
        "rising",
        "--no-record",
        "--json",
        json.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let inputs = check(&v["provenance"], &[&json]);
    for needed in [
        "vehicles/e2o.toml",
        "terrains/undulating.toml",
        "scenarios/rising.toml",
        "controllers/ga-sdc.toml",
    ] {
        assert!(inputs.iter().any(|i| i.ends_with(needed)), "{inputs:?} lacks {needed}");
    }
    let compare = dir.join("compare.json");
    gradbed(&["compare", "--controller", "pid", "--json", compare.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&compare).unwrap()).unwrap();
    let inputs = check(&v["provenance"], &[&compare]);
    assert!(
        inputs.iter().any(|i| i.ends_with("controllers/pid-e2o.toml")),
        "{inputs:?}"
    );
    // A sweep's summary: the sweep file, the result file, the summary itself.
    let sweep = dir.join("sweep.toml");
    std::fs::write(
        &sweep,
        "description = \"provenance\"\nseed = 1\nfailure_rms_error_kmh = 3.0\n[axes]\n\
         scenario = [\"rising\"]\ncontroller = [\"ga-sdc\"]\nroad = [\"sine\"]\n",
    )
    .unwrap();
    let out = dir.join("runs.jsonl");
    gradbed(&[
        "stress",
        sweep.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ]);
    let summary = dir.join("runs.summary.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let inputs = check(&v["provenance"], &[&out, &summary]);
    assert_eq!(inputs, [sweep.display().to_string()]);
    std::fs::remove_dir_all(&dir).unwrap();
}
