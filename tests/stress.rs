//! `gradbed stress` and `gradbed merge` end to end: results do not depend on the thread
//! count, a killed sweep resumes to the uninterrupted result, shards merge to the
//! canonical file, bad sweep files are refused before any run, thresholds set the exit
//! code, and `gradbed run --sweep --case` replays a run exactly.
//!
//! Every sweep here drives short step scenarios written to a temporary directory, with
//! the fast controllers only (ga-sdc and pid), so the whole file runs in seconds.

use crate::common;

use std::collections::BTreeSet;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use gradbed::stress::results::RunRecord;
use serde_json::Value;
use tempfile::TempDir;

use common::{describe, gradbed};

/// A temporary directory holding scenarios, sweeps and result files.
struct Dir {
    tmp: TempDir,
}

impl Dir {
    fn new() -> Self {
        Self {
            tmp: tempfile::tempdir().expect("create a temporary directory"),
        }
    }

    /// `name` inside the directory.
    fn path(&self, name: &str) -> PathBuf {
        self.tmp.path().join(name)
    }

    /// Writes `text` to `name` and returns its path.
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.path(name);
        fs::write(&path, text).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
        path
    }

    /// A step scenario to 3 m/s within 1 s, held until `duration_s`.
    fn scenario(&self, name: &str, duration_s: f64) -> PathBuf {
        self.write(
            name,
            &format!(
                "description = \"{duration_s} s step\"\n\
                 planner_rate_hz = 10.0\n\
                 lookahead_s = 1.0\n\
                 min_horizon_s = 0.5\n\
                 segments = [\n    \
                     {{ until_s = 1.0, target_mps = 3.0, shape = \"step\" }},\n    \
                     {{ until_s = {duration_s:.1}, target_mps = 3.0, shape = \"step\" }},\n\
                 ]\n"
            ),
        )
    }
}

/// The text of a sweep over `scenario` with `samples` draws, the `[axes]` lines `axes`
/// (besides the scenario) and any `[[thresholds]]` tables in `thresholds`.
fn sweep_text(scenario: &Path, seed: u64, samples: u64, axes: &str, thresholds: &str) -> String {
    format!(
        "description = \"integration test\"\n\
         seed = {seed}\n\
         samples = {samples}\n\
         failure_rms_error_kmh = 50.0\n\
         [axes]\n\
         scenario = ['{}']\n\
         {axes}\n\
         {thresholds}",
        scenario.display()
    )
}

/// The grid most tests use: both fast controllers, a flat and a hilly road, and a drawn
/// model mass error (so the draws and the common random numbers are exercised too).
const AXES: &str = "controller = [\"ga-sdc\", \"pid\"]\n\
                    grade_amplitude_pct = [0.0, 6.0]\n\
                    mass_error_pct = { uniform = [-10, 10] }\n";

fn s(path: &Path) -> &str {
    path.to_str().expect("temporary paths are UTF-8")
}

/// `gradbed stress SWEEP --out OUT --no-plots` with `extra` flags.
fn stress(sweep: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["stress", s(sweep), "--out", s(out), "--no-plots"];
    args.extend_from_slice(extra);
    gradbed(&args)
}

/// Asserts that `out` exited with `code`.
fn assert_exit(out: &Output, code: i32, what: &str) {
    assert_eq!(out.status.code(), Some(code), "{what}: {}", describe(out));
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The lines of a complete result file sorted by run index, each checked to be a JSON
/// object with the record's fields that reads back as a [`RunRecord`] and writes out as
/// the same text (merge rewrites lines from the records it reads); panics on a torn last
/// line or a duplicated index.
fn canonical_lines(path: &Path) -> Vec<String> {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    assert!(
        text.is_empty() || text.ends_with('\n'),
        "{}: the last line is torn",
        path.display()
    );
    let mut keyed: Vec<(u64, String)> = text
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let v: Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("{} line {}: not JSON ({e}): {line}", path.display(), i + 1));
            for field in ["sweep", "index", "sample", "seed", "params", "metrics", "error"] {
                assert!(
                    v.get(field).is_some(),
                    "{} line {}: no `{field}`: {line}",
                    path.display(),
                    i + 1
                );
            }
            let record: RunRecord = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("{} line {}: not a run record ({e}): {line}", path.display(), i + 1));
            assert_eq!(
                record.line(),
                format!("{line}\n"),
                "{} line {}: the record does not write back as the same text",
                path.display(),
                i + 1
            );
            (record.index, line.to_owned())
        })
        .collect();
    keyed.sort_by_key(|(i, _)| *i);
    for w in keyed.windows(2) {
        assert_ne!(w[0].0, w[1].0, "{}: run {} appears twice", path.display(), w[0].0);
    }
    keyed.into_iter().map(|(_, line)| line).collect()
}

/// Each line of `text` parsed as JSON.
fn json_lines(text: &str) -> Vec<Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

/// The run indices of sorted lines.
fn indices(lines: &[String]) -> Vec<u64> {
    lines
        .iter()
        .map(|l| {
            serde_json::from_str::<Value>(l).expect("JSON")["index"]
                .as_u64()
                .expect("index")
        })
        .collect()
}

/// Number of complete (newline-terminated) lines in `text`.
fn complete_lines(text: &str) -> usize {
    text.matches('\n').count()
}

/// The kill-and-interrupt sweep: a 10 s scenario, 2 x 2 cells x 12 draws = 48 runs, a
/// few seconds at one job (about 55 ms a run in release), so a child can be stopped
/// midway; no thresholds, so a complete run exits 0.
struct LongSweep {
    dir: Dir,
    sweep: PathBuf,
    /// Sorted lines of an uninterrupted run.
    reference: Vec<String>,
}

const LONG_RUNS: usize = 48;

/// The long sweep and its uninterrupted result, made once for the tests that share it.
fn long_sweep() -> &'static LongSweep {
    static LONG: OnceLock<LongSweep> = OnceLock::new();
    LONG.get_or_init(|| {
        let dir = Dir::new();
        let scenario = dir.scenario("ten-seconds.toml", 10.0);
        let sweep = dir.write("long.toml", &sweep_text(&scenario, 11, 12, AXES, ""));
        let out = dir.path("reference.jsonl");
        let run = stress(&sweep, &out, &["--jobs", "2"]);
        assert_exit(&run, 0, "the uninterrupted long sweep");
        let reference = canonical_lines(&out);
        assert_eq!(reference.len(), LONG_RUNS);
        LongSweep { dir, sweep, reference }
    })
}

/// Starts `gradbed stress SWEEP --out OUT --jobs 1 --no-plots` as a child process.
fn spawn_stress(sweep: &Path, out: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_gradbed"))
        .args(["stress", s(sweep), "--out", s(out), "--jobs", "1", "--no-plots"])
        .current_dir(common::root())
        .env_remove("GRADBED_DATA_DIR")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start gradbed stress")
}

/// Waits until `out` holds at least `lines` complete lines while `child` still runs;
/// panics if the child ends first (the sweep is then too small to test an interruption).
fn wait_for_lines(child: &mut Child, out: &Path, lines: usize) {
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("poll the child") {
            panic!(
                "gradbed stress ended ({status}) before it could be stopped with {lines} lines written: make the sweep longer"
            );
        }
        if fs::read_to_string(out).is_ok_and(|t| complete_lines(&t) >= lines) {
            return;
        }
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("not {lines} result lines after 120 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The same sweep at `--jobs 1` and `--jobs 2` writes the same lines (only their order
/// may differ), with every run of the sweep exactly once.
#[test]
fn thread_count_does_not_change_the_results() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    let sweep = dir.write(
        "sweep.toml",
        &sweep_text(
            &scenario,
            3,
            3,
            "controller = [\"ga-sdc\", \"pid\"]\n\
             grade_amplitude_pct = [0.0, 4.0, 8.0]\n\
             mass_error_pct = { uniform = [-10, 10] }\n\
             noise_scale = [1.0, 2.0]\n",
            "",
        ),
    );
    let runs = 2 * 3 * 2 * 3;
    let (one, two) = (dir.path("jobs1.jsonl"), dir.path("jobs2.jsonl"));
    assert_exit(&stress(&sweep, &one, &["--jobs", "1"]), 0, "--jobs 1");
    assert_exit(&stress(&sweep, &two, &["--jobs", "2"]), 0, "--jobs 2");
    let (a, b) = (canonical_lines(&one), canonical_lines(&two));
    assert_eq!(a.len(), runs);
    assert_eq!(indices(&a), (0..runs as u64).collect::<Vec<_>>());
    assert!(a == b, "--jobs 1 and --jobs 2 wrote different lines");
    // Each record is the case its index names: draw = index % samples, one sweep
    // fingerprint, and a draw's seed shared by every cell (common random numbers).
    let records: Vec<Value> = a.iter().map(|l| serde_json::from_str(l).expect("JSON")).collect();
    let fingerprints: BTreeSet<&str> = records.iter().map(|r| r["sweep"].as_str().expect("sweep")).collect();
    assert_eq!(fingerprints.len(), 1, "{fingerprints:?}");
    for r in &records {
        let index = r["index"].as_u64().expect("index");
        assert_eq!(r["sample"].as_u64(), Some(index % 3), "run {index}");
        assert_eq!(r["seed"], records[(index % 3) as usize]["seed"], "run {index}");
        assert_eq!(
            r["params"]["mass_error_pct"],
            records[(index % 3) as usize]["params"]["mass_error_pct"],
            "run {index}"
        );
        assert!(r["error"].is_null(), "run {index} failed: {}", r["error"]);
    }
}

/// A result file is never overwritten: without `--resume` an existing `--out` is
/// refused with exit 2 and left as it was.
#[test]
fn existing_results_are_not_overwritten() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    let sweep = dir.write(
        "sweep.toml",
        &sweep_text(&scenario, 3, 1, "controller = [\"pid\"]\n", ""),
    );
    let out = dir.write("out.jsonl", "not results\n");
    let run = stress(&sweep, &out, &["--jobs", "1"]);
    assert_exit(&run, 2, "an existing --out");
    assert!(stderr(&run).contains("already exists"), "{}", describe(&run));
    assert_eq!(fs::read_to_string(&out).expect("read"), "not results\n");
}

/// A sweep killed (SIGKILL) midway, with a torn partial line appended, resumes with
/// `--resume` to exactly the lines of an uninterrupted run: the complete lines are kept
/// verbatim, the torn one is dropped, only the missing runs are made, and no run appears
/// twice. Resuming the complete file again runs nothing and changes nothing.
#[test]
fn killed_sweep_resumes_to_the_uninterrupted_result() {
    let long = long_sweep();
    let out = long.dir.path("killed.jsonl");
    let mut child = spawn_stress(&long.sweep, &out);
    // A quarter of the runs: enough kept lines that resume must keep them verbatim.
    wait_for_lines(&mut child, &out, LONG_RUNS / 4);
    child.kill().expect("kill the sweep");
    let status = child.wait().expect("reap the sweep");
    assert!(status.code().is_none(), "the sweep finished before the kill: {status}");
    let killed = fs::read_to_string(&out).expect("read the killed file");
    let done = complete_lines(&killed);
    assert!(
        (1..LONG_RUNS).contains(&done),
        "the killed file has {done} complete lines of {LONG_RUNS}"
    );
    eprintln!("killed after {done} of {LONG_RUNS} runs");
    let kept = &killed[..killed.rfind('\n').map_or(0, |i| i + 1)];
    let torn = "{\"sweep\":\"ab";
    fs::OpenOptions::new()
        .append(true)
        .open(&out)
        .and_then(|mut f| f.write_all(torn.as_bytes()))
        .expect("append a torn line");
    let torn_bytes = killed.len() - kept.len() + torn.len();

    let resumed = stress(&long.sweep, &out, &["--jobs", "2", "--resume"]);
    assert_exit(&resumed, 0, "--resume after a kill");
    let text = stdout(&resumed);
    assert!(
        text.contains(&format!("dropped a torn last line ({torn_bytes} bytes)")),
        "{}",
        describe(&resumed)
    );
    assert!(
        text.contains(&format!("{done} runs already done, {} run now", LONG_RUNS - done)),
        "{}",
        describe(&resumed)
    );
    let after = fs::read_to_string(&out).expect("read the resumed file");
    assert!(
        after.starts_with(kept),
        "resume rewrote the lines written before the kill"
    );
    assert!(
        canonical_lines(&out) == long.reference,
        "the resumed result differs from the uninterrupted one"
    );

    let again = stress(&long.sweep, &out, &["--jobs", "2", "--resume"]);
    assert_exit(&again, 0, "--resume on a complete file");
    assert!(
        stdout(&again).contains(&format!("{LONG_RUNS} runs already done, 0 run now")),
        "{}",
        describe(&again)
    );
    assert_eq!(
        fs::read_to_string(&out).expect("read"),
        after,
        "a complete --resume changed the file"
    );
}

/// `signal` (Ctrl-C's SIGINT; SIGTERM from `timeout`, Slurm preemption or a container
/// stop) stops a sweep with exit 1 and records no run it cut short: resuming gives
/// exactly the lines of an uninterrupted run.
#[cfg(unix)]
fn signalled_sweep_exits_1_and_resumes_to_the_uninterrupted_result(signal: &str) {
    let long = long_sweep();
    let out = long.dir.path(&format!("interrupted-{signal}.jsonl"));
    let mut child = spawn_stress(&long.sweep, &out);
    wait_for_lines(&mut child, &out, 1);
    let sent = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(sent.success(), "kill -{signal} failed: {sent}");
    let stopped = child.wait_with_output().expect("wait for the sweep");
    assert_exit(&stopped, 1, "an interrupted sweep");
    assert!(
        stderr(&stopped).contains("rerun with --resume"),
        "{}",
        describe(&stopped)
    );
    let done = canonical_lines(&out).len();
    eprintln!("interrupted after {done} of {LONG_RUNS} runs");
    assert!(
        done < LONG_RUNS,
        "the sweep finished ({done} runs) before the interrupt took effect"
    );

    let resumed = stress(&long.sweep, &out, &["--jobs", "2", "--resume"]);
    assert_exit(&resumed, 0, "--resume after an interrupt");
    assert!(
        stdout(&resumed).contains(&format!("{done} runs already done, {} run now", LONG_RUNS - done)),
        "{}",
        describe(&resumed)
    );
    assert!(
        canonical_lines(&out) == long.reference,
        "the resumed result differs from the uninterrupted one"
    );
}

/// SIGINT: see [`signalled_sweep_exits_1_and_resumes_to_the_uninterrupted_result`].
#[cfg(unix)]
#[test]
fn interrupted_sweep_exits_1_and_resumes_to_the_uninterrupted_result() {
    signalled_sweep_exits_1_and_resumes_to_the_uninterrupted_result("INT");
}

/// SIGTERM is handled like SIGINT.
#[cfg(unix)]
#[test]
fn terminated_sweep_exits_1_and_resumes_to_the_uninterrupted_result() {
    signalled_sweep_exits_1_and_resumes_to_the_uninterrupted_result("TERM");
}

/// Shards 1/3, 2/3 and 3/3 each run exactly their runs (index = K - 1 mod 3), and
/// `gradbed merge` of the three, given in any order, is byte for byte the unsharded
/// sweep merged alone (its canonical form: one line per run, by index). Merge refuses an
/// existing output and the results of another sweep.
#[test]
fn merged_shards_equal_the_unsharded_sweep() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    // 2 x 2 cells x 5 draws = 20 runs: the shards are uneven (7, 7, 6).
    let sweep = dir.write("sweep.toml", &sweep_text(&scenario, 5, 5, AXES, ""));
    let shards: Vec<PathBuf> = (1..=3)
        .map(|k| {
            let out = dir.path(&format!("shard{k}.jsonl"));
            let run = stress(&sweep, &out, &["--jobs", "2", "--shard", &format!("{k}/3")]);
            assert_exit(&run, 0, &format!("shard {k}/3"));
            let expected: Vec<u64> = (0..20).filter(|i| i % 3 == k - 1).collect();
            assert_eq!(indices(&canonical_lines(&out)), expected, "shard {k}/3");
            out
        })
        .collect();
    let merged = dir.path("merged.jsonl");
    let run = gradbed(&[
        "merge",
        s(&shards[2]),
        s(&shards[0]),
        s(&shards[1]),
        "--out",
        s(&merged),
    ]);
    assert_exit(&run, 0, "merge of the shards");

    let whole = dir.path("whole.jsonl");
    assert_exit(&stress(&sweep, &whole, &["--jobs", "2"]), 0, "the unsharded sweep");
    let canonical = dir.path("canonical.jsonl");
    assert_exit(
        &gradbed(&["merge", s(&whole), "--out", s(&canonical)]),
        0,
        "merge of the unsharded file",
    );
    let (merged_bytes, canonical_bytes) = (fs::read(&merged).expect("read"), fs::read(&canonical).expect("read"));
    assert!(
        merged_bytes == canonical_bytes,
        "the merged shards differ from the canonical unsharded file"
    );
    // The canonical file is the sorted lines, in order.
    let sorted = canonical_lines(&whole);
    assert_eq!(indices(&sorted), (0..20).collect::<Vec<u64>>());
    assert_eq!(
        String::from_utf8(canonical_bytes).expect("UTF-8"),
        sorted.join("\n") + "\n"
    );

    // A merge never overwrites.
    let again = gradbed(&["merge", s(&shards[0]), "--out", s(&merged)]);
    assert_exit(&again, 2, "merge onto an existing file");
    assert_eq!(fs::read(&merged).expect("read"), merged_bytes);
    // Results of another sweep (another seed) do not merge.
    let other_sweep = dir.write("other.toml", &sweep_text(&scenario, 6, 5, AXES, ""));
    let other = dir.path("other.jsonl");
    assert_exit(
        &stress(&other_sweep, &other, &["--jobs", "2", "--shard", "1/3"]),
        0,
        "the other sweep",
    );
    let mixed = dir.path("mixed.jsonl");
    let run = gradbed(&["merge", s(&shards[1]), s(&other), "--out", s(&mixed)]);
    assert_exit(&run, 2, "merge of two sweeps' results");
    assert!(stderr(&run).contains("not this sweep"), "{}", describe(&run));
    assert!(!mixed.exists(), "a failed merge wrote {}", mixed.display());
}

/// Bad sweep files are refused with exit 2 before any run starts (no result file is
/// created), and the message names the sweep file and the key at fault.
#[test]
fn bad_sweeps_are_refused_before_any_run() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    let good = "controller = [\"ga-sdc\", \"pid\"]\ngrade_amplitude_pct = [0.0, 6.0]\n";
    let cases: &[(&str, &str, &str, &str)] = &[
        (
            "an empty list",
            "grade_amplitude_pct = []",
            "",
            "key `axes.grade_amplitude_pct`",
        ),
        (
            "an inverted range",
            "grade_amplitude_pct = { from = 8, to = 2, step = 1 }",
            "",
            "key `axes.grade_amplitude_pct`",
        ),
        (
            "an unknown controller",
            "controller = [\"ga-sdc\", \"bang-bang\"]",
            "",
            "key `axes.controller[1]`",
        ),
        ("an unknown axis", "slope_pct = [1.0, 2.0]", "", "key `axes.slope_pct`"),
        (
            "a value out of range",
            "grade_amplitude_pct = [0.0, 45.0]",
            "",
            "key `axes.grade_amplitude_pct[1]`",
        ),
        (
            "an inverted distribution",
            "mass_error_pct = { uniform = [10, -10] }",
            "",
            "key `axes.mass_error_pct.uniform`",
        ),
        (
            "a value listed twice",
            "grade_amplitude_pct = [2.0, 4.0, 2.0]",
            "",
            "key `axes.grade_amplitude_pct[2]`",
        ),
        (
            "an unknown threshold metric",
            "",
            "[[thresholds]]\nmetric = \"rms\"\nstatistic = \"p95\"\nmax = 1.0\n",
            "key `thresholds[0].metric`",
        ),
    ];
    let mut wrong = Vec::new();
    for (n, (label, axis, thresholds, key)) in cases.iter().enumerate() {
        // The bad line replaces the good one of its axis (TOML forbids duplicate keys).
        let name = axis.split(" =").next().unwrap_or_default();
        let axes: String = good
            .lines()
            .filter(|l| name.is_empty() || !l.starts_with(name))
            .chain(std::iter::once(*axis))
            .map(|l| format!("{l}\n"))
            .collect();
        let sweep = dir.write(&format!("bad{n}.toml"), &sweep_text(&scenario, 1, 1, &axes, thresholds));
        let out = dir.path(&format!("bad{n}.jsonl"));
        let run = stress(&sweep, &out, &["--jobs", "1"]);
        let message = stderr(&run);
        eprintln!("{label}: {}", message.trim());
        if run.status.code() != Some(2) {
            wrong.push(format!("{label}: expected exit 2: {}", describe(&run)));
        }
        if out.exists() {
            wrong.push(format!("{label}: {} was created", out.display()));
        }
        if !message.contains(s(&sweep)) {
            wrong.push(format!(
                "{label}: the message does not name {}: {message}",
                sweep.display()
            ));
        }
        if !message.contains(key) {
            wrong.push(format!("{label}: the message does not name {key}: {message}"));
        }
    }
    // A scenario file that does not exist is refused too, naming the missing file.
    let missing = dir.path("no-such-scenario.toml");
    let sweep = dir.write("missing.toml", &sweep_text(&missing, 1, 1, good, ""));
    let out = dir.path("missing.jsonl");
    let run = stress(&sweep, &out, &["--jobs", "1"]);
    if run.status.code() != Some(2) || out.exists() || !stderr(&run).contains(s(&missing)) {
        wrong.push(format!("a missing scenario: {}", describe(&run)));
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// A breached threshold exits 1 and names the breached cells (controller and axis
/// value); the same sweep with a generous limit exits 0. Thresholds are not part of the
/// sweep's fingerprint, so the breached results resume under the generous limit with no
/// rerun and pass.
#[test]
fn thresholds_decide_the_exit_code() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    let threshold = |max: &str| {
        format!(
            "[[thresholds]]\ncontroller = \"ga-sdc\"\nmetric = \"rms_error_kmh\"\nstatistic = \"p95\"\n\
             max = {max}\nper = [\"grade_amplitude_pct\"]\nwhere = {{ grade_amplitude_pct = {{ max = 8.0 }} }}\n"
        )
    };
    let strict = dir.write("strict.toml", &sweep_text(&scenario, 3, 2, AXES, &threshold("0.0001")));
    let generous = dir.write(
        "generous.toml",
        &sweep_text(&scenario, 3, 2, AXES, &threshold("1000.0")),
    );

    let out = dir.path("strict.jsonl");
    let run = stress(&strict, &out, &["--jobs", "2"]);
    assert_exit(&run, 1, "a breached threshold");
    let text = stdout(&run) + &stderr(&run);
    for fragment in [
        "BREACHED",
        "ga-sdc [grade_amplitude_pct = 0]",
        "ga-sdc [grade_amplitude_pct = 6]",
        "thresholds breached",
    ] {
        assert!(text.contains(fragment), "no `{fragment}`: {}", describe(&run));
    }
    assert!(
        !text.contains("pid [grade_amplitude_pct"),
        "a ga-sdc threshold judged pid: {}",
        describe(&run)
    );
    assert_eq!(
        canonical_lines(&out).len(),
        8,
        "a breached sweep still writes every run"
    );
    let summary: Value = serde_json::from_str(&fs::read_to_string(dir.path("strict.summary.json")).expect("summary"))
        .expect("summary JSON");
    assert_eq!(summary["thresholds"][0]["pass"], Value::Bool(false), "{summary}");
    assert_eq!(summary["thresholds"][0]["cells"].as_array().map(Vec::len), Some(2));

    // This run also writes its plots: the tests need a TrueType font (the machine's
    // image ships DejaVu; .ci/run installs it where it is missing; GRADBED_FONT names
    // another).
    let generous_out = dir.path("generous.jsonl");
    let run = gradbed(&["stress", s(&generous), "--out", s(&generous_out), "--jobs", "2"]);
    assert_exit(&run, 0, "a generous threshold");
    assert!(!stdout(&run).contains("BREACHED"), "{}", describe(&run));
    assert!(stdout(&run).contains(": met"), "{}", describe(&run));
    assert!(
        !stderr(&run).contains("no plots"),
        "the plots need a TrueType font: install one (e.g. fonts-dejavu-core) or set GRADBED_FONT: {}",
        describe(&run)
    );
    for plot in [
        "generous-rms_error_kmh-vs-grade_amplitude_pct.png",
        "generous-rms_error_kmh-vs-grade_amplitude_pct.svg",
        "generous-heatmap-ga-sdc.png",
        "generous-heatmap-pid.svg",
    ] {
        let path = dir.path(plot);
        let bytes = fs::metadata(&path).map_or(0, |m| m.len());
        assert!(bytes > 1000, "plot {plot}: {bytes} bytes: {}", describe(&run));
    }

    let run = stress(&generous, &out, &["--jobs", "2", "--resume"]);
    assert_exit(&run, 0, "the breached results judged by the generous threshold");
    assert!(
        stdout(&run).contains("8 runs already done, 0 run now"),
        "{}",
        describe(&run)
    );

    // A shard's report covers only its runs, so its thresholds do not set its exit code;
    // resuming the merged shards reports on, and gates, the whole sweep.
    let shards: Vec<PathBuf> = (1..=2)
        .map(|k| {
            let shard = dir.path(&format!("strict-shard{k}.jsonl"));
            let run = stress(&strict, &shard, &["--jobs", "1", "--shard", &format!("{k}/2")]);
            assert_exit(&run, 0, &format!("shard {k}/2 of the strict sweep"));
            assert!(stdout(&run).contains("BREACHED"), "{}", describe(&run));
            shard
        })
        .collect();
    let merged = dir.path("strict-merged.jsonl");
    assert_exit(
        &gradbed(&["merge", s(&shards[0]), s(&shards[1]), "--out", s(&merged)]),
        0,
        "merge of the strict shards",
    );
    let run = stress(&strict, &merged, &["--jobs", "2", "--resume"]);
    assert_exit(&run, 1, "the merged strict shards");
    assert!(
        stdout(&run).contains("8 runs already done, 0 run now"),
        "{}",
        describe(&run)
    );
    assert!(
        stdout(&run).contains("ga-sdc [grade_amplitude_pct = 6]"),
        "{}",
        describe(&run)
    );
}

/// `--resume` refuses the results of another sweep with exit 2 and leaves them as they
/// were: another seed, or the same sweep file after a scenario it names was edited (the
/// fingerprint covers the data files' bytes).
#[test]
fn resume_refuses_results_of_another_sweep() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    let sweep = dir.write("sweep.toml", &sweep_text(&scenario, 3, 2, AXES, ""));
    let out = dir.path("results.jsonl");
    assert_exit(&stress(&sweep, &out, &["--jobs", "2"]), 0, "the sweep");
    let before = fs::read(&out).expect("read");

    let reseeded = dir.write("reseeded.toml", &sweep_text(&scenario, 4, 2, AXES, ""));
    let run = stress(&reseeded, &out, &["--jobs", "2", "--resume"]);
    assert_exit(&run, 2, "--resume with another seed");
    assert!(stderr(&run).contains("not this sweep"), "{}", describe(&run));

    let text = fs::read_to_string(&scenario).expect("read the scenario");
    fs::write(&scenario, format!("# edited\n{text}")).expect("edit the scenario");
    let run = stress(&sweep, &out, &["--jobs", "2", "--resume"]);
    assert_exit(&run, 2, "--resume after a scenario edit");
    assert!(stderr(&run).contains("not this sweep"), "{}", describe(&run));
    assert!(
        fs::read(&out).expect("read") == before,
        "a refused --resume changed the file"
    );
}

/// `gradbed run --sweep SWEEP --case N` replays run N of the sweep: the same seed and
/// exactly the same metrics as its result line (all but the wall-clock compute times).
#[test]
fn run_replays_a_sweep_case_exactly() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    let sweep = dir.write("sweep.toml", &sweep_text(&scenario, 3, 2, AXES, ""));
    let out = dir.path("results.jsonl");
    assert_exit(&stress(&sweep, &out, &["--jobs", "2"]), 0, "the sweep");
    let records: Vec<Value> = canonical_lines(&out)
        .iter()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    // Run 3: ga-sdc on the 6 % road, draw 1; run 4: pid on the flat road, draw 0.
    for n in [3usize, 4] {
        let record = &records[n];
        let json = dir.path(&format!("replay{n}.json"));
        let run = gradbed(&[
            "run",
            "--sweep",
            s(&sweep),
            "--case",
            &n.to_string(),
            "--no-record",
            "--json",
            s(&json),
        ]);
        assert_exit(&run, 0, &format!("replay of run {n}"));
        let replay: Value = serde_json::from_str(&fs::read_to_string(&json).expect("replay JSON")).expect("JSON");
        assert_eq!(replay["controller"], record["params"]["controller"], "run {n}");
        assert_eq!(replay["seed"], record["seed"], "run {n}");
        let rms = |v: &Value| v["metrics"]["rms_error_kmh"].as_f64();
        assert!(rms(record).is_some(), "run {n} has no RMS error: {record}");
        assert_eq!(rms(&replay), rms(record), "run {n}: RMS error");
        let metrics = record["metrics"].as_object().expect("metrics");
        for (name, value) in metrics {
            if !name.starts_with("control_step_ns") {
                assert_eq!(&replay["metrics"][name], value, "run {n}: {name}");
            }
        }
    }
    // A case the sweep does not define is bad input.
    let run = gradbed(&["run", "--sweep", s(&sweep), "--case", "8", "--no-record"]);
    assert_exit(&run, 2, "--case beyond the sweep");
    assert!(stderr(&run).contains("defines runs 0 to 7"), "{}", describe(&run));
}

/// `stress --seed S --control-rate C --physics-rate P` runs the sweep as if its file
/// said `seed = S`, `control_rate_hz = C` and `physics_rate_hz = P`: the same result
/// lines (all but the wall-clock times) under the same fingerprint, which differs from
/// the file's own; `run --sweep SWEEP --case N` with the same flags replays run N's
/// metrics exactly, and a failed run's printed replay command carries the flags.
#[test]
fn command_line_overrides_equal_the_same_keys_in_the_sweep_file() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 3.0);
    let base = sweep_text(&scenario, 3, 1, AXES, "");
    let sweep = dir.write("sweep.toml", &base);
    let written = dir.write(
        "written.toml",
        &base.replace(
            "seed = 3\n",
            "seed = 11\ncontrol_rate_hz = 50.0\nphysics_rate_hz = 500.0\n",
        ),
    );
    let flags = ["--seed", "11", "--control-rate", "50", "--physics-rate", "500"];
    let (by_flags, by_file, plain) = (dir.path("flags.jsonl"), dir.path("file.jsonl"), dir.path("plain.jsonl"));
    let out = stress(&sweep, &by_flags, &flags);
    assert_exit(&out, 0, "with the flags");
    assert_exit(&stress(&written, &by_file, &[]), 0, "with the keys");
    assert_exit(&stress(&sweep, &plain, &[]), 0, "the file alone");
    let strip = |path: &Path| -> Vec<Value> {
        canonical_lines(path)
            .iter()
            .map(|l| {
                let mut v: Value = serde_json::from_str(l).unwrap();
                v["metrics"]["control_step_ns_median"] = Value::Null;
                v["metrics"]["control_step_ns_p99"] = Value::Null;
                v["wall_time_s"] = Value::Null;
                v
            })
            .collect()
    };
    let (a, b, c) = (strip(&by_flags), strip(&by_file), strip(&plain));
    assert_eq!(a, b, "the flags and the keys give the same lines");
    assert_ne!(a[0]["sweep"], c[0]["sweep"], "the overrides change the fingerprint");
    assert_ne!(a[0]["seed"], c[0]["seed"], "and the runs' seeds");
    let json = dir.path("replay.json");
    let mut args = vec![
        "run",
        "--sweep",
        s(&sweep),
        "--case",
        "1",
        "--no-record",
        "--json",
        s(&json),
    ];
    args.extend_from_slice(&flags);
    assert_exit(&gradbed(&args), 0, "the replay with the flags");
    let replay: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(replay["seed"], a[1]["seed"]);
    for (name, value) in a[1]["metrics"].as_object().unwrap() {
        if !name.starts_with("control_step_ns") {
            assert_eq!(&replay["metrics"][name], value, "{name}");
        }
    }
    // Every run fails a limit of 0 km/h: the report lists each with its replay.
    let failing = dir.write(
        "failing.toml",
        &base.replace("failure_rms_error_kmh = 50.0", "failure_rms_error_kmh = 0.0001"),
    );
    let out = stress(&failing, &dir.path("failing.jsonl"), &flags);
    assert!(
        stdout(&out).contains("--case 0 --seed 11 --control-rate 50 --physics-rate 500"),
        "{}",
        describe(&out)
    );
}

/// `--list` runs nothing and prints the shard's cases: one JSON line per run with the
/// index, draw, seed and parameters the sweep then records for that run.
#[test]
fn list_prints_the_cases_the_sweep_runs() {
    let dir = Dir::new();
    let scenario = dir.scenario("short.toml", 2.0);
    let sweep = dir.write("sweep.toml", &sweep_text(&scenario, 4, 2, AXES, ""));
    let listed = gradbed(&["stress", s(&sweep), "--list"]);
    assert_exit(&listed, 0, "--list");
    let cases = json_lines(&stdout(&listed));
    assert_eq!(cases.len(), 8);
    let shard = json_lines(&stdout(&gradbed(&["stress", s(&sweep), "--list", "--shard", "2/3"])));
    let shard_indices: Vec<u64> = shard.iter().map(|c| c["index"].as_u64().unwrap()).collect();
    assert_eq!(shard_indices, vec![1, 4, 7]);
    let out = dir.path("r.jsonl");
    assert_exit(&stress(&sweep, &out, &[]), 0, "the sweep");
    for (case, line) in cases.iter().zip(canonical_lines(&out)) {
        let record: Value = serde_json::from_str(&line).unwrap();
        for key in ["index", "sample", "seed", "params"] {
            assert_eq!(case[key], record[key], "run {}: {key}", case["index"]);
        }
    }
}

/// The sweep the resume-refusal tests continue: two short pid runs, and the text of
/// its complete result file.
fn two_run_sweep(dir: &Dir) -> (PathBuf, String) {
    let scenario = dir.scenario("short.toml", 3.0);
    let sweep = dir.write(
        "sweep.toml",
        &sweep_text(
            &scenario,
            3,
            1,
            "controller = [\"pid\"]\ngrade_amplitude_pct = [0.0, 4.0]\n",
            "",
        ),
    );
    let reference = dir.path("reference.jsonl");
    assert_exit(&stress(&sweep, &reference, &["--jobs", "1"]), 0, "the reference sweep");
    let text = fs::read_to_string(&reference).expect("read the reference");
    (sweep, text)
}

/// `--resume` refuses (exit 2, naming the file, which is left byte for byte) a file
/// that is not a result file of the sweep: a text file whose only line has no newline,
/// a result file whose last line, without a newline, does not begin as a record does,
/// and a file holding only the torn start of another sweep's record. An empty file is
/// resumed (it holds nothing to lose), and so is a file holding only the torn start of
/// this sweep's first record (what a crash in the first write leaves).
#[test]
fn resume_refuses_a_file_that_is_not_a_result_file() {
    let dir = Dir::new();
    let (sweep, reference) = two_run_sweep(&dir);
    let first = reference.lines().next().expect("a first line");
    let refused = [
        ("notes.txt", "my notes, with no newline at the end".to_owned()),
        ("garbage-tail.jsonl", format!("{first}\nnot a record")),
        ("other-sweep.jsonl", "{\"sweep\":\"0123456789abcdef\",\"ind".to_owned()),
    ];
    for (name, text) in refused {
        let out = dir.write(name, &text);
        let run = stress(&sweep, &out, &["--jobs", "1", "--resume"]);
        assert_exit(&run, 2, name);
        let err = stderr(&run);
        assert!(
            err.contains(s(&out)) && err.contains("not a gradbed stress result file"),
            "{name}: {}",
            describe(&run)
        );
        assert_eq!(fs::read_to_string(&out).expect("read"), text, "{name} was changed");
    }
    for (name, text) in [("empty.jsonl", ""), ("first-torn.jsonl", &first[..first.len() / 2])] {
        let out = dir.write(name, text);
        let run = stress(&sweep, &out, &["--jobs", "1", "--resume"]);
        assert_exit(&run, 0, name);
        assert!(
            canonical_lines(&out) == canonical_lines(&dir.path("reference.jsonl")),
            "{name}: the resumed result differs from the uninterrupted one"
        );
    }
}

/// A torn last line that ends inside a multi-byte UTF-8 character is a torn line like
/// any other: `--resume` drops it (saying how many bytes), keeps the complete lines and
/// finishes the sweep to the uninterrupted result (exit 0).
#[test]
fn a_tear_inside_a_utf8_character_resumes() {
    let dir = Dir::new();
    let (sweep, reference) = two_run_sweep(&dir);
    let first = reference.lines().next().expect("a first line");
    let fingerprint = serde_json::from_str::<Value>(first).expect("JSON")["sweep"]
        .as_str()
        .expect("sweep")
        .to_owned();
    let mut bytes = format!("{first}\n").into_bytes();
    // The start of a record whose failure text holds an `é`, torn after its first byte.
    let torn = [
        format!("{{\"sweep\":\"{fingerprint}\",\"error\":\"caf").as_bytes(),
        &"é".as_bytes()[..1],
    ]
    .concat();
    bytes.extend_from_slice(&torn);
    let out = dir.path("torn-utf8.jsonl");
    fs::write(&out, &bytes).expect("write the torn file");
    let run = stress(&sweep, &out, &["--jobs", "1", "--resume"]);
    assert_exit(&run, 0, "--resume after a tear inside a character");
    assert!(
        stdout(&run).contains(&format!("dropped a torn last line ({} bytes)", torn.len())),
        "{}",
        describe(&run)
    );
    assert!(
        canonical_lines(&out) == canonical_lines(&dir.path("reference.jsonl")),
        "the resumed result differs from the uninterrupted one"
    );
}

/// A stop signal in a sweep's first milliseconds, before or just after its handlers
/// are installed, loses no existing result file: SIGINT sent 0 to 30 ms after
/// `stress --resume` starts on a file holding the first runs of the sweep leaves every
/// line of it in place (the process installs its handlers before it opens any file,
/// and `--resume` only appends), and the file then resumes to the uninterrupted result.
#[cfg(unix)]
#[test]
fn a_signal_at_start_up_loses_no_existing_file() {
    let long = long_sweep();
    let reference = fs::read_to_string(long.dir.path("reference.jsonl")).expect("read the reference");
    let first: String = reference.lines().take(5).map(|l| format!("{l}\n")).collect();
    let out = long.dir.path("early-signal.jsonl");
    for delay_ms in [0, 1, 2, 3, 5, 8, 13, 21, 30] {
        fs::write(&out, &first).expect("write the partial results");
        let child = Command::new(env!("CARGO_BIN_EXE_gradbed"))
            .args([
                "stress",
                s(&long.sweep),
                "--out",
                s(&out),
                "--resume",
                "--jobs",
                "1",
                "--no-plots",
            ])
            .current_dir(common::root())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start gradbed stress");
        std::thread::sleep(Duration::from_millis(delay_ms));
        let sent = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .expect("run kill");
        assert!(sent.success());
        let stopped = child.wait_with_output().expect("wait for the sweep");
        let after = fs::read_to_string(&out).expect("the result file is still there");
        assert!(
            after.starts_with(&first),
            "SIGINT after {delay_ms} ms (exit {:?}) left {} bytes of the {} written before",
            stopped.status.code(),
            after.len(),
            first.len()
        );
    }
    let resumed = stress(&long.sweep, &out, &["--jobs", "2", "--resume"]);
    assert_exit(&resumed, 0, "--resume after the early signals");
    assert!(
        canonical_lines(&out) == long.reference,
        "the resumed result differs from the uninterrupted one"
    );
}

/// A sweep's scenario axis takes any speed reference: a drive cycle (here a short CSV
/// of one, by path) runs on the sweep's roads with its planner-rate axis, one line per
/// run, reproducibly.
#[test]
fn a_sweep_runs_a_drive_cycle() {
    let dir = TempDir::new().unwrap();
    let cycle = dir.path().join("short.csv");
    fs::write(
        &cycle,
        "# a short cycle\ntime_s,speed_kmh\n0,0\n5,18\n15,18\n20,0\n22,0\n",
    )
    .unwrap();
    let sweep = dir.path().join("cycle.toml");
    fs::write(
        &sweep,
        format!(
            "description = \"a cycle in a sweep\"\nseed = 3\nsamples = 1\nfailure_rms_error_kmh = 5.0\n\n[axes]\n\
             scenario = [{:?}]\ncontroller = [\"ga-sdc\", \"smooth:pid-ff\"]\nroad = [\"sine\"]\n\
             grade_amplitude_pct = [0.0, 4.0]\nwavelength_m = [100.0]\nplanner_rate_hz = [5.0, 10.0]\n",
            cycle.display().to_string()
        ),
    )
    .unwrap();
    let run = |name: &str| {
        let out_path = dir.path().join(name);
        let out = gradbed(&[
            "stress",
            sweep.to_str().unwrap(),
            "--out",
            out_path.to_str().unwrap(),
            "--jobs",
            "2",
            "--no-plots",
        ]);
        assert_eq!(out.status.code(), Some(0), "{}", describe(&out));
        fs::read_to_string(out_path).unwrap()
    };
    let (a, b) = (run("a.jsonl"), run("b.jsonl"));
    assert_eq!(a.lines().count(), 2 * 2 * 2);
    for line in a.lines() {
        let v: Value = serde_json::from_str(line).unwrap();
        assert!(
            v["params"]["scenario"].as_str().unwrap().ends_with("short.csv"),
            "{line}"
        );
        assert!(v["metrics"]["rms_error_kmh"].as_f64().unwrap() < 5.0, "{line}");
    }
    let strip = |text: &str| {
        text.lines()
            .map(|l| {
                let mut v: Value = serde_json::from_str(l).unwrap();
                v["metrics"]["control_step_ns_median"] = Value::Null;
                v["metrics"]["control_step_ns_p99"] = Value::Null;
                v["wall_time_s"] = Value::Null;
                v
            })
            .collect::<Vec<_>>()
    };
    // Lines stream in as runs finish: compare them by run index.
    let by_index = |mut v: Vec<Value>| {
        v.sort_by_key(|r| r["index"].as_u64());
        v
    };
    assert_eq!(by_index(strip(&a)), by_index(strip(&b)));
}

/// `stress --record-failures DIR` records exactly the sweep's failed runs (here those
/// whose RMS error is above a limit set between the runs' errors), one rerun recording
/// each, `run-<INDEX>.rrd`, that rerun's decoder reads to its end and that stores the
/// sweep's provenance at `/provenance` (the summary's); `--max-recordings N` records
/// only the N failed runs with the lowest indices.
#[cfg(feature = "rerun")]
#[test]
fn record_failures_records_the_failed_runs_by_index() {
    let dir = Dir::new();
    let scenario = dir.scenario("step.toml", 5.0);
    let text = sweep_text(&scenario, 3, 1, AXES, "");
    let probe = stress(&dir.write("probe.toml", &text), &dir.path("probe.jsonl"), &[]);
    assert_exit(&probe, 0, "probe");
    let mut rms: Vec<(u64, f64)> = json_lines(&fs::read_to_string(dir.path("probe.jsonl")).unwrap())
        .iter()
        .map(|r| {
            (
                r["index"].as_u64().unwrap(),
                r["metrics"]["rms_error_kmh"].as_f64().unwrap(),
            )
        })
        .collect();
    rms.sort_by(|a, b| a.1.total_cmp(&b.1));
    let limit = 0.5 * (rms[rms.len() / 2 - 1].1 + rms[rms.len() / 2].1);
    let mut failed: Vec<u64> = rms.iter().filter(|(_, e)| *e > limit).map(|(i, _)| *i).collect();
    failed.sort();
    assert!(!failed.is_empty() && failed.len() < rms.len(), "{rms:?}");
    let limited = text.replace(
        "failure_rms_error_kmh = 50.0",
        &format!("failure_rms_error_kmh = {limit}"),
    );
    let sweep = dir.write("limited.toml", &limited);
    let recordings = dir.path("failures");
    let out = stress(
        &sweep,
        &dir.path("limited.jsonl"),
        &["--record-failures", s(&recordings)],
    );
    assert_exit(&out, 0, "with --record-failures");
    let mut files: Vec<String> = fs::read_dir(&recordings)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut want: Vec<String> = failed.iter().map(|i| format!("run-{i}.rrd")).collect();
    want.sort();
    assert_eq!(files, want);
    for f in &files {
        let file = fs::File::open(recordings.join(f)).unwrap();
        let decoder = rerun::external::re_log_encoding::Decoder::<rerun::log::LogMsg>::decode_eager(
            std::io::BufReader::new(file),
        )
        .expect("valid rrd");
        let mut paths = BTreeSet::new();
        for msg in decoder {
            if let rerun::log::LogMsg::ArrowMsg(_, arrow) = msg.expect("every message decodes") {
                let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).unwrap();
                paths.insert(chunk.entity_path().to_string());
            }
        }
        assert!(
            paths.contains("/signals/v_mps") && paths.contains("/metrics") && paths.contains("/provenance"),
            "{f}: {paths:?}"
        );
    }
    let summary: Value = serde_json::from_str(&fs::read_to_string(dir.path("limited.summary.json")).unwrap()).unwrap();
    assert!(
        summary["provenance"]["outputs"].to_string().contains("failures"),
        "the recordings folder is among the outputs: {}",
        summary["provenance"]
    );
    assert!(!stderr(&out).contains("replay has RMS error"), "{}", stderr(&out));
    let one = dir.path("one");
    let out = stress(
        &sweep,
        &dir.path("limited-again.jsonl"),
        &["--record-failures", s(&one), "--max-recordings", "1"],
    );
    assert_exit(&out, 0, "with --max-recordings 1");
    let files: Vec<String> = fs::read_dir(&one)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files, [format!("run-{}.rrd", failed[0])]);
}
