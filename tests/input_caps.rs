//! Bounded reads of every input: a special file that never ends
//! (`/dev/zero`) given as a data file, a CSV profile, a sweep or a result file is
//! refused with exit 2, naming the file and the cap, without reading it into memory.

#![cfg(unix)]

use crate::common;

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// Address-space limit of the child, KiB (4 GiB): a read of `/dev/zero` into memory
/// hits it within seconds and aborts instead of taking the machine's memory.
const CHILD_MEMORY_KIB: u64 = 4 << 20;

/// `gradbed ARGS` under a 4 GiB address-space limit and a 120 s timeout, from `dir`.
fn bounded_gradbed(dir: &Path, args: &[&str]) -> Output {
    let mut script = format!("ulimit -v {CHILD_MEMORY_KIB} && exec \"$0\"");
    for i in 1..=args.len() {
        script += &format!(" \"${i}\"");
    }
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_gradbed"))
        .args(args)
        .current_dir(dir)
        .env("GRADBED_DATA_DIR", common::root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start gradbed");
    let started = Instant::now();
    while child.try_wait().expect("poll gradbed").is_none() {
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("gradbed {args:?} still runs after 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("gradbed exits")
}

/// Asserts exit 2 with a message naming `file` and `cap`.
fn assert_refused(out: &Output, what: &str, file: &str, cap: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
    assert!(
        stderr.contains(file),
        "{what}: the message does not name {file}: {stderr}"
    );
    assert!(
        stderr.contains(cap),
        "{what}: the message does not name the cap {cap}: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
}

/// `/dev/zero` as a vehicle, a terrain, a scenario, a sweep file, or a terrain's CSV
/// elevation profile is refused with exit 2 naming the file and the 64 MiB input cap,
/// within the child's 4 GiB memory limit.
#[test]
fn endless_data_files_are_refused_at_the_input_cap() {
    let dir = tempfile::tempdir().unwrap();
    let terrain = dir.path().join("zero-profile.toml");
    std::fs::write(
        &terrain,
        "description = \"a CSV profile that never ends\"\n\
         start_station_m = 30.0\n\
         [surface]\nname = \"dry asphalt\"\nfriction_scale = 1.0\n\
         [profile]\nkind = \"csv\"\npath = \"/dev/zero\"\n",
    )
    .unwrap();
    let terrain = terrain.to_str().unwrap();
    let cases: [(&str, Vec<&str>); 5] = [
        ("vehicle", vec!["drive", "--vehicle", "/dev/zero", "--duration", "1"]),
        ("terrain", vec!["drive", "--terrain", "/dev/zero", "--duration", "1"]),
        ("scenario", vec!["run", "--no-record", "--scenario", "/dev/zero"]),
        ("sweep", vec!["stress", "/dev/zero", "--list"]),
        ("CSV profile", vec!["drive", "--terrain", terrain, "--duration", "1"]),
    ];
    for (what, args) in cases {
        assert_refused(&bounded_gradbed(dir.path(), &args), what, "/dev/zero", "64 MiB");
    }
}

/// `/dev/zero` as the result file of `stress --resume` and as a shard of `merge` is
/// refused with exit 2 naming the file and the 1 MiB cap on a record's line: result
/// files are read a line at a time, never whole.
#[test]
fn an_endless_result_file_is_refused_at_the_line_cap() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = common::root().join("stress/ci.toml");
    let sweep = sweep.to_str().unwrap();
    let merged = dir.path().join("merged.jsonl");
    let cases: [(&str, Vec<&str>); 2] = [
        (
            "stress --resume",
            vec![
                "stress",
                sweep,
                "--out",
                "/dev/zero",
                "--resume",
                "--no-plots",
                "--jobs",
                "1",
            ],
        ),
        ("merge", vec!["merge", "/dev/zero", "--out", merged.to_str().unwrap()]),
    ];
    for (what, args) in cases {
        assert_refused(&bounded_gradbed(dir.path(), &args), what, "/dev/zero", "1 MiB");
    }
    assert!(!merged.exists(), "merge wrote {}", merged.display());
}
