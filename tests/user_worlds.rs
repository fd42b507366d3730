//! Users' own worlds: sweeps over terrain files (by name, path and
//! folder glob) beside the generated roads, vehicles given by path with their own
//! controller settings beside them, and a controller settings file given with
//! `--controller-config` or a sweep's `[controller_config]`.

use crate::common;

use std::fs;
use std::path::{Path, PathBuf};

use serde_json::Value;

use common::{describe, gradbed, root};

/// A 4 s step scenario to 3 m/s, so every sweep here runs in seconds.
fn scenario(dir: &Path) -> PathBuf {
    let path = dir.join("step.toml");
    fs::write(
        &path,
        "description = \"4 s step\"\nplanner_rate_hz = 10.0\nlookahead_s = 1.0\nmin_horizon_s = 0.5\n\
         segments = [\n  { until_s = 1.0, target_mps = 3.0, shape = \"step\" },\n  \
         { until_s = 4.0, target_mps = 3.0, shape = \"step\" },\n]\n",
    )
    .unwrap();
    path
}

/// Two terrain files in `dir/terrains/`: a copy of the shipped CSV hill (with its
/// profile) and of the 5 % slope.
fn terrain_folder(dir: &Path) -> PathBuf {
    let terrains = dir.join("terrains");
    fs::create_dir_all(terrains.join("profiles")).unwrap();
    for f in ["csv-profile.toml", "slope-5pct.toml", "profiles/example-hill.csv"] {
        fs::copy(root().join("terrains").join(f), terrains.join(f)).unwrap();
    }
    terrains
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The result file's records, sorted by run index.
fn records(path: &Path) -> Vec<Value> {
    let mut v: Vec<Value> = fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    v.sort_by_key(|r| r["index"].as_u64().unwrap());
    v
}

fn stress(sweep: &Path, out: &Path) {
    let o = gradbed(&["stress", s(sweep), "--out", s(out), "--no-plots"]);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
}

/// A sweep's road axis takes terrain files (a shipped name and a folder glob) beside a
/// generated road: each file runs once per other cell, with no generated grade or
/// wavelength; the generated road's runs keep the numbers, seeds and results they have
/// in a sweep of the generated road alone; a file's run replays exactly.
#[test]
fn a_sweep_runs_terrain_files_beside_generated_roads() {
    let dir = tempfile::tempdir().unwrap();
    let step = scenario(dir.path());
    let terrains = terrain_folder(dir.path());
    let sweep = |roads: &str| {
        format!(
            "description = \"roads\"\nseed = 3\nfailure_rms_error_kmh = 50.0\n[axes]\n\
             scenario = ['{}']\ncontroller = [\"ga-sdc\", \"pid\"]\nroad = [{roads}]\n\
             grade_amplitude_pct = [0.0, 4.0]\n",
            step.display()
        )
    };
    let both = dir.path().join("both.toml");
    fs::write(
        &both,
        sweep(&format!("\"sine\", \"undulating\", '{}/*.toml'", terrains.display())),
    )
    .unwrap();
    let alone = dir.path().join("alone.toml");
    fs::write(&alone, sweep("\"sine\"")).unwrap();
    let (both_out, alone_out) = (dir.path().join("both.jsonl"), dir.path().join("alone.jsonl"));
    stress(&both, &both_out);
    stress(&alone, &alone_out);
    let both = records(&both_out);
    // Per controller: sine x 2 grades, undulating, the two files of the glob.
    assert_eq!(both.len(), 2 * (2 + 1 + 2));
    let roads: Vec<&str> = both[..5]
        .iter()
        .map(|r| r["params"]["road"].as_str().unwrap())
        .collect();
    let csv = terrains.join("csv-profile.toml");
    let slope = terrains.join("slope-5pct.toml");
    assert_eq!(roads, ["sine", "sine", "undulating", s(&csv), s(&slope)]);
    for r in &both {
        let p = &r["params"];
        let generated = p["road"] == "sine";
        assert_eq!(p["grade_amplitude_pct"].is_number(), generated, "{p}");
        assert_eq!(p["wavelength_m"].is_number(), generated, "{p}");
        assert!(r["error"].is_null(), "{r}");
        assert!(r["metrics"]["rms_error_kmh"].as_f64().unwrap() > 0.0);
    }
    // The 5 % slope costs the PID more steady-state error than the flat sine cell.
    let ss = |i: usize| both[i]["metrics"]["steady_state_error_kmh"].as_f64().unwrap();
    assert!(ss(9) > ss(5), "pid: slope {} against flat {}", ss(9), ss(5));
    // The generated road's runs are those of the sweep without the files, renumbered
    // only by the files' cells that precede them (none for the first controller).
    let alone = records(&alone_out);
    for (a, b) in alone.iter().zip([&both[0], &both[1], &both[5], &both[6]]) {
        assert_eq!(
            (&a["params"], &a["metrics"], &a["seed"]),
            (&b["params"], &b["metrics"], &b["seed"])
        );
    }
    assert_eq!(alone[0]["index"], both[0]["index"]);
    // A file road's run replays exactly.
    let json = dir.path().join("case.json");
    let index = both[3]["index"].as_u64().unwrap().to_string();
    let both_sweep = dir.path().join("both.toml");
    let o = gradbed(&[
        "run",
        "--sweep",
        s(&both_sweep),
        "--case",
        &index,
        "--json",
        s(&json),
        "--no-record",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    let replay: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(replay["metrics"]["rms_error_kmh"], both[3]["metrics"]["rms_error_kmh"]);
}

/// A road that names no terrain file, and a glob that matches none, are refused before
/// any run, naming the sweep's key.
#[test]
fn bad_terrain_files_in_a_sweep_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let step = scenario(dir.path());
    for (road, expected) in [
        ("\"no-such-road\"", "axes.road[0]"),
        ("'/nonexistent/*.toml'", "matches no file"),
    ] {
        let sweep = dir.path().join("bad.toml");
        fs::write(
            &sweep,
            format!(
                "description = \"bad\"\nseed = 1\nfailure_rms_error_kmh = 5.0\n[axes]\nscenario = ['{}']\n\
                 controller = [\"ga-sdc\"]\nroad = [{road}]\n",
                step.display()
            ),
        )
        .unwrap();
        let out = dir.path().join("bad.jsonl");
        let o = gradbed(&["stress", s(&sweep), "--out", s(&out), "--no-plots"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}", describe(&o));
        assert!(err.contains(expected), "{road}: {err}");
        assert!(!out.exists());
    }
}

/// A vehicle given by path finds its PID gains beside it (and says where it looked, and
/// which `tune` command writes them, when they are missing); `--controller-config`
/// replaces a controller's settings, is listed among the run's inputs, and a bad one is
/// an error naming its file and key.
#[test]
fn settings_beside_a_vehicle_and_from_controller_config() {
    let dir = tempfile::tempdir().unwrap();
    let van = dir.path().join("myvan.toml");
    fs::copy(root().join("vehicles/e2o.toml"), &van).unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "--scenario", "set-point", "--no-record"];
        args.extend_from_slice(extra);
        gradbed(&args)
    };
    let o = run(&["--vehicle", s(&van), "--controller", "pid"]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{}", describe(&o));
    assert!(
        err.contains(&format!("{}", dir.path().join("pid-myvan.toml").display())),
        "{err}"
    );
    assert!(
        err.contains(&format!("gradbed tune --vehicle {}", van.display())),
        "{err}"
    );
    fs::copy(
        root().join("controllers/pid-e2o.toml"),
        dir.path().join("pid-myvan.toml"),
    )
    .unwrap();
    let json = dir.path().join("van.json");
    let o = run(&["--vehicle", s(&van), "--controller", "pid", "--json", s(&json)]);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    let van_run: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    let inputs = van_run["provenance"]["inputs"].to_string();
    assert!(inputs.contains("pid-myvan.toml"), "{inputs}");
    // The same gains as the e2o's, on the same car: the same run.
    let o = run(&["--controller", "pid", "--json", s(&json)]);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    let e2o_run: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    for m in ["rms_error_kmh", "steady_state_error_kmh", "energy_wh"] {
        assert_eq!(van_run["metrics"][m], e2o_run["metrics"][m], "{m}");
    }

    // An MPC with a 1 s horizon instead of 2 s tracks differently.
    let mpc = dir.path().join("short-mpc.toml");
    let text = fs::read_to_string(root().join("controllers/mpc.toml")).unwrap();
    assert!(text.contains("horizon_steps = 20 "));
    fs::write(&mpc, text.replace("horizon_steps = 20 ", "horizon_steps = 10 ")).unwrap();
    let (own, short) = (dir.path().join("own.json"), dir.path().join("short.json"));
    for (json, extra) in [(&own, None), (&short, Some(&mpc))] {
        let mut args = vec!["--controller", "mpc", "--json", s(json)];
        if let Some(p) = extra {
            args.extend(["--controller-config", s(p)]);
        }
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    }
    let read = |p: &Path| -> Value { serde_json::from_str(&fs::read_to_string(p).unwrap()).unwrap() };
    let (own, short) = (read(&own), read(&short));
    assert_ne!(own["metrics"]["rms_error_kmh"], short["metrics"]["rms_error_kmh"]);
    assert!(short["provenance"]["inputs"].to_string().contains("short-mpc.toml"));
    assert!(!own["provenance"]["inputs"].to_string().contains("short-mpc.toml"));
    fs::write(&mpc, text.replace("horizon_steps = 20 ", "horizon_steps = 0 ")).unwrap();
    let o = run(&["--controller", "mpc", "--controller-config", s(&mpc)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", describe(&o));
    assert!(err.contains("short-mpc.toml") && err.contains("horizon_steps"), "{err}");
}

/// A sweep's `[controller_config]` gives one controller its settings file (the run
/// matches `run --controller-config` with the same file), and naming a controller the
/// sweep does not run is refused.
#[test]
fn a_sweep_takes_controller_config() {
    let dir = tempfile::tempdir().unwrap();
    let step = scenario(dir.path());
    let mpc = dir.path().join("short-mpc.toml");
    let text = fs::read_to_string(root().join("controllers/mpc.toml")).unwrap();
    fs::write(&mpc, text.replace("horizon_steps = 20 ", "horizon_steps = 10 ")).unwrap();
    let sweep = dir.path().join("cfg.toml");
    let write = |name: &str| {
        fs::write(
            &sweep,
            format!(
                "description = \"cfg\"\nseed = 1\nfailure_rms_error_kmh = 50.0\n[axes]\nscenario = ['{}']\n\
                 controller = [\"mpc\"]\ngrade_amplitude_pct = [4.0]\n[controller_config]\n{name} = '{}'\n",
                step.display(),
                mpc.display()
            ),
        )
        .unwrap()
    };
    write("mpc");
    let out = dir.path().join("cfg.jsonl");
    stress(&sweep, &out);
    let rec = &records(&out)[0];
    let json = dir.path().join("replay.json");
    let o = gradbed(&[
        "run",
        "--sweep",
        s(&sweep),
        "--case",
        "0",
        "--json",
        s(&json),
        "--no-record",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    let replay: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(replay["metrics"]["rms_error_kmh"], rec["metrics"]["rms_error_kmh"]);
    // Without the file the same case differs.
    fs::write(
        &sweep,
        fs::read_to_string(&sweep)
            .unwrap()
            .replace("[controller_config]\nmpc", "[controller_config]\n#mpc"),
    )
    .unwrap();
    let plain = dir.path().join("plain.jsonl");
    stress(&sweep, &plain);
    assert_ne!(records(&plain)[0]["metrics"], rec["metrics"]);
    write("pid");
    let o = gradbed(&[
        "stress",
        s(&sweep),
        "--out",
        s(&dir.path().join("x.jsonl")),
        "--no-plots",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", describe(&o));
    assert!(err.contains("controller_config.pid"), "{err}");
}

/// A sweep over two terrain files, one of them a GPX import (the shipped synthetic
/// survey, smoothed) and one a CSV hill given by path, runs every cell on each, and the
/// GPX road's run is the one `gradbed run --terrain synthetic-survey` makes with the
/// case's seed.
#[test]
fn a_sweep_over_a_gpx_import_and_a_csv_hill() {
    let dir = tempfile::tempdir().unwrap();
    let step = scenario(dir.path());
    let sweep = dir.path().join("survey.toml");
    fs::write(
        &sweep,
        format!(
            "description = \"surveys\"\nseed = 4\nfailure_rms_error_kmh = 50.0\n[axes]\nscenario = ['{}']\n\
             controller = [\"ga-sdc\", \"pid\"]\nroad = [\"synthetic-survey\", '{}']\n",
            step.display(),
            root().join("terrains/csv-profile.toml").display()
        ),
    )
    .unwrap();
    let out = dir.path().join("survey.jsonl");
    stress(&sweep, &out);
    let recs = records(&out);
    assert_eq!(recs.len(), 4);
    for r in &recs {
        assert!(r["error"].is_null(), "{r}");
        assert!(r["params"]["grade_amplitude_pct"].is_null());
    }
    assert_eq!(recs[0]["params"]["road"], "synthetic-survey");
    let json = dir.path().join("gpx.json");
    let seed = recs[0]["seed"].as_u64().unwrap().to_string();
    let o = gradbed(&[
        "run",
        "--terrain",
        "synthetic-survey",
        "--scenario",
        s(&step),
        "--controller",
        "ga-sdc",
        "--seed",
        &seed,
        "--json",
        s(&json),
        "--no-record",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    let run: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(run["terrain"], "synthetic-survey");
    assert_eq!(run["metrics"]["rms_error_kmh"], recs[0]["metrics"]["rms_error_kmh"]);
}
