//! A controller in another process, in any language: `exec:CMD ARGS...`.
//!
//! [`ExternalController`] starts `CMD ARGS...` (split like a POSIX shell would, by
//! `shlex`; no shell is run) once per run, in its own process group, and speaks
//! newline-delimited JSON over its stdin and stdout: an `init` line, a `plan` line for
//! each plan, a `step` line for each control step, `end` last. The process answers
//! `init` and every `step` with exactly one line. The schema, versioned
//! ([`PROTOCOL_VERSION`]), is `docs/controller-protocol.md`.
//!
//! A process that exits, does not answer a step within the step timeout
//! ([`ExternalSettings::step_timeout_s`]), writes something that is not an answer, or
//! answers NaN or pedals outside [0, 1] fails the run: [`Controller::failure`] names
//! the step and what was received, and the closed loop ends the run there (the trace is
//! kept). On a failure, at the end of a run and on drop the process's stdin is closed,
//! the process is killed if still running and waited for: none is left running or
//! unreaped.
//!
//! Its stderr is passed through to gradbed's stderr line by line (so its prints are
//! seen), and the last lines are kept for the message when it exits.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::Value;

use super::model::LongitudinalModel;
use super::prepared::{ControllerError, PreparedController};
use super::{ControlOutput, Controller, RunInfo};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};
use crate::types::PedalCommand;

/// The prefix of an external controller's name: `exec:CMD ARGS...`.
pub const EXEC_PREFIX: &str = "exec:";
/// The protocol's version, sent as `"protocol"` in `init`.
pub const PROTOCOL_VERSION: u32 = 1;
/// Default time a process has to answer a step, s.
pub const DEFAULT_STEP_TIMEOUT_S: f64 = 1.0;
/// Time a process has to answer `init` (it may be starting an interpreter), s: this or
/// the step timeout, whichever is longer.
pub const INIT_TIMEOUT_S: f64 = 10.0;
/// Time a process has to exit after `end` before it is killed, s.
pub const END_GRACE_S: f64 = 1.0;
/// The longest answer line read, bytes.
pub const MAX_ANSWER_BYTES: usize = 1 << 20;
/// Lines of the process's stderr kept for the message when it exits.
const STDERR_LINES_KEPT: usize = 5;
/// Characters of a bad answer quoted in the message.
const QUOTED_CHARS: usize = 200;
/// How long a failure waits for a process that broke its pipe to report its exit
/// status, for the message.
const EXIT_STATUS_WAIT: Duration = Duration::from_millis(500);
/// How long a stopped process's stderr reader is given to pass on its last lines (a
/// grandchild holding the pipe open must not hold the run up).
const STDERR_DRAIN_WAIT: Duration = Duration::from_millis(200);

/// How external controllers are run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalSettings {
    /// The time the process has to answer each step, s (finite, > 0).
    pub step_timeout_s: f64,
}

impl Default for ExternalSettings {
    fn default() -> Self {
        Self {
            step_timeout_s: DEFAULT_STEP_TIMEOUT_S,
        }
    }
}

/// Splits `name` (`exec:CMD ARGS...`) into the program and its arguments.
pub fn parse_command(name: &str) -> Result<Vec<String>, String> {
    let Some(command) = name.strip_prefix(EXEC_PREFIX) else {
        return Err(format!("`{name}` does not start with `{EXEC_PREFIX}`"));
    };
    match shlex::split(command) {
        None => Err(format!(
            "cannot split `{command}` into words (an unclosed quote or a trailing backslash?)"
        )),
        Some(words) if words.is_empty() => Err(format!("no command after `{EXEC_PREFIX}`")),
        Some(words) => Ok(words),
    }
}

/// Whether `program` can be started: a path (with a `/`) that exists, or a name found
/// on the `PATH`.
fn find_program(program: &str) -> bool {
    if program.contains('/') {
        return Path::new(program).is_file();
    }
    std::env::var_os("PATH").is_some_and(|path| std::env::split_paths(&path).any(|dir| dir.join(program).is_file()))
}

/// The prepared form of controller `name` (`exec:CMD ARGS...`): the command is split
/// and its program looked up now, so a sweep names a missing program before any run.
pub fn prepare(name: &str, settings: &ExternalSettings) -> Result<PreparedController, ControllerError> {
    let other = |message: String| ControllerError::Other {
        name: name.to_owned(),
        message,
    };
    let argv = parse_command(name).map_err(other)?;
    if !find_program(&argv[0]) {
        return Err(other(format!(
            "cannot find the program `{}` ({})",
            argv[0],
            if argv[0].contains('/') {
                "no such file"
            } else {
                "not on the PATH"
            }
        )));
    }
    if !(settings.step_timeout_s.is_finite() && settings.step_timeout_s > 0.0) {
        return Err(other(format!(
            "step timeout {} s: must be a finite number of seconds > 0",
            settings.step_timeout_s
        )));
    }
    let (name, settings) = (name.to_owned(), *settings);
    Ok(PreparedController::new(Vec::new(), move |model| {
        Box::new(ExternalController::new(&name, argv.clone(), model, settings))
    }))
}

/// A line read from the process's stdout.
enum Line {
    Text(String),
    TooLong,
}

/// The running process and the threads that read its outputs.
struct Process {
    child: Child,
    stdin: Option<BufWriter<ChildStdin>>,
    lines: Receiver<Line>,
    stderr_tail: Arc<Mutex<VecDeque<String>>>,
    stderr_done: Receiver<()>,
}

impl Process {
    fn spawn(argv: &[String]) -> std::io::Result<Self> {
        let mut command = Command::new(&argv[0]);
        command
            .args(&argv[1..])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        // Its own process group: a Ctrl-C at the terminal stops gradbed's run (which
        // then ends the process), not the process under it.
        #[cfg(unix)]
        std::os::unix::process::CommandExt::process_group(&mut command, 0);
        let mut child = command.spawn()?;
        let stdin = child.stdin.take().map(BufWriter::new);
        let stdout = child.stdout.take().expect("stdout is piped");
        let stderr = child.stderr.take().expect("stderr is piped");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            let mut buf = Vec::new();
            loop {
                buf.clear();
                match reader
                    .by_ref()
                    .take(MAX_ANSWER_BYTES as u64 + 1)
                    .read_until(b'\n', &mut buf)
                {
                    Ok(0) | Err(_) => return,
                    Ok(_) if buf.len() > MAX_ANSWER_BYTES => {
                        let _ = tx.send(Line::TooLong);
                        return;
                    }
                    Ok(_) => {
                        let text = String::from_utf8_lossy(&buf).trim_end_matches(['\n', '\r']).to_owned();
                        if tx.send(Line::Text(text)).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        let stderr_tail = Arc::new(Mutex::new(VecDeque::new()));
        let tail = stderr_tail.clone();
        let (done_tx, stderr_done) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stderr);
            let mut buf = Vec::new();
            while let Ok(n) = reader.read_until(b'\n', &mut buf) {
                if n == 0 {
                    break;
                }
                let line = String::from_utf8_lossy(&buf).trim_end_matches(['\n', '\r']).to_owned();
                eprintln!("{line}");
                if let Ok(mut t) = tail.lock() {
                    if t.len() == STDERR_LINES_KEPT {
                        t.pop_front();
                    }
                    t.push_back(line);
                }
                buf.clear();
            }
            let _ = done_tx.send(());
        });
        Ok(Self {
            child,
            stdin,
            lines,
            stderr_tail,
            stderr_done,
        })
    }

    /// Writes `line` and a newline, and flushes.
    fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        let stdin = self
            .stdin
            .as_mut()
            .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::BrokenPipe, "stdin closed"))?;
        stdin.write_all(line)?;
        stdin.write_all(b"\n")?;
        stdin.flush()
    }

    /// Closes stdin, gives the process `grace` to exit, kills it if it has not, and
    /// waits for it (reaps it). Its exit status, if it could be read.
    fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Some(mut stdin) = self.stdin.take() {
            let _ = stdin.flush();
        }
        let mut status = self.exited(grace);
        if status.is_none() {
            let _ = self.child.kill();
            status = self.child.wait().ok();
        }
        // Let the stderr thread pass on the last lines (it ends at the pipe's end; a
        // grandchild holding the pipe open must not hold the run up).
        let _ = self.stderr_done.recv_timeout(STDERR_DRAIN_WAIT);
        status
    }

    /// The exit status if the process has exited, waiting up to `wait` for it.
    fn exited(&mut self, wait: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + wait;
        loop {
            match self.child.try_wait() {
                Ok(Some(s)) => return Some(s),
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(1)),
                _ => return None,
            }
        }
    }

    fn stderr_tail(&self) -> String {
        let tail = self.stderr_tail.lock().map(|t| t.iter().cloned().collect::<Vec<_>>());
        match tail {
            Ok(lines) if !lines.is_empty() => format!("; its last stderr lines: {}", lines.join(" | ")),
            _ => String::new(),
        }
    }
}

/// What is sent: `init`.
#[derive(Serialize)]
struct InitMessage<'a> {
    #[serde(rename = "type")]
    kind: &'static str,
    protocol: u32,
    controller: &'a str,
    vehicle: VehicleSummary,
    control_period_s: f64,
    seed: u64,
    step_timeout_s: f64,
}

/// The controller's model of the car, as sent in `init`.
#[derive(Serialize)]
struct VehicleSummary {
    mass_kg: f64,
    wheel_radius_m: f64,
    rolling_resistance_coefficient: f64,
    gear_ratio: f64,
    driveline_efficiency: f64,
    max_drive_force_n: f64,
    max_brake_force_n: f64,
}

impl VehicleSummary {
    fn new(m: &LongitudinalModel) -> Self {
        Self {
            mass_kg: m.mass_kg,
            wheel_radius_m: m.wheel_radius_m,
            rolling_resistance_coefficient: m.rolling_resistance,
            gear_ratio: m.driveline.gear_ratio,
            driveline_efficiency: m.driveline.efficiency,
            max_drive_force_n: m.max_drive_force_n(0.0),
            max_brake_force_n: m.max_brake_force_n(1.0),
        }
    }
}

/// What is sent: `plan`.
#[derive(Serialize)]
struct PlanMessage {
    #[serde(rename = "type")]
    kind: &'static str,
    t_s: f64,
    target_mps: f64,
    horizon_s: f64,
    reference_mps: f64,
}

/// What is sent: `step`.
#[derive(Serialize)]
struct StepMessage {
    #[serde(rename = "type")]
    kind: &'static str,
    step: u64,
    t_s: f64,
    dt_s: f64,
    speed_mps: f64,
    accel_mps2: f64,
    grade_rad: f64,
    pitch_rad: f64,
    roll_rad: f64,
    yaw_rad: f64,
    wheel_speeds_radps: [f64; 4],
    slip: [f64; 4],
    plan_target_mps: Option<f64>,
    plan_horizon_s: Option<f64>,
    reference_mps: Option<f64>,
}

/// A controller in another process (see the [module](self)).
pub struct ExternalController {
    name: String,
    argv: Vec<String>,
    model: LongitudinalModel,
    settings: ExternalSettings,
    run: RunInfo,
    process: Option<Process>,
    failure: Option<String>,
    signal_names: Vec<String>,
    signal_values: Vec<f64>,
    clock: PlanClock,
    step_index: u64,
    buf: Vec<u8>,
}

impl ExternalController {
    /// Controller `name` running `argv` (program, then arguments), with `model` as its
    /// model of the car (sent in `init`). The process starts at each run's
    /// [`reset`](Controller::reset).
    pub fn new(name: &str, argv: Vec<String>, model: LongitudinalModel, settings: ExternalSettings) -> Self {
        assert!(!argv.is_empty(), "an external controller needs a program");
        Self {
            name: name.to_owned(),
            argv,
            model,
            settings,
            run: RunInfo::new(0, 0.01),
            process: None,
            failure: None,
            signal_names: Vec::new(),
            signal_values: Vec::new(),
            clock: PlanClock::default(),
            step_index: 0,
            buf: Vec::with_capacity(512),
        }
    }

    /// Records a failure at `at` (e.g. `step 12`): the process is stopped and reaped.
    fn fail(&mut self, at: &str, what: String) {
        let mut message = format!("`{}` at {at}: {what}", self.name);
        if let Some(mut p) = self.process.take() {
            p.stop(Duration::ZERO);
            message.push_str(&p.stderr_tail());
        }
        self.failure = Some(message);
    }

    /// Sends the line in `self.buf`; on a write error, fails at `at`.
    fn send_buf(&mut self, at: &str) -> bool {
        let Some(p) = self.process.as_mut() else {
            return false;
        };
        if let Err(e) = p.send(&self.buf) {
            let status = p.exited(EXIT_STATUS_WAIT);
            let what = match status {
                Some(s) => format!("the process exited ({s}) and could not be sent the message ({e})"),
                None => format!("cannot write to the process: {e}"),
            };
            self.fail(at, what);
            return false;
        }
        true
    }

    /// The process's answer line, or why there is none (and fails at `at`).
    fn receive(&mut self, at: &str, timeout_s: f64) -> Option<String> {
        let p = self.process.as_mut()?;
        match p.lines.recv_timeout(Duration::from_secs_f64(timeout_s)) {
            Ok(Line::Text(line)) => Some(line),
            Ok(Line::TooLong) => {
                self.fail(at, format!("received a line longer than {MAX_ANSWER_BYTES} bytes"));
                None
            }
            Err(RecvTimeoutError::Timeout) => {
                self.fail(
                    at,
                    format!("received no answer within the {timeout_s} s timeout (the process was killed)"),
                );
                None
            }
            Err(RecvTimeoutError::Disconnected) => {
                let status = p.exited(EXIT_STATUS_WAIT);
                let what = match status {
                    Some(s) => format!("received nothing: the process exited ({s})"),
                    None => "received nothing: the process closed its stdout".to_owned(),
                };
                self.fail(at, what);
                None
            }
        }
    }

    fn start(&mut self) {
        let process = match Process::spawn(&self.argv) {
            Ok(p) => p,
            Err(e) => {
                self.failure = Some(format!("`{}`: cannot start `{}`: {e}", self.name, self.argv[0]));
                return;
            }
        };
        self.process = Some(process);
        let init = InitMessage {
            kind: "init",
            protocol: PROTOCOL_VERSION,
            controller: &self.name,
            vehicle: VehicleSummary::new(&self.model),
            control_period_s: self.run.control_period_s,
            seed: self.run.seed,
            step_timeout_s: self.settings.step_timeout_s,
        };
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, &init).expect("init serializes");
        if !self.send_buf("init") {
            return;
        }
        let Some(line) = self.receive("init", INIT_TIMEOUT_S.max(self.settings.step_timeout_s)) else {
            return;
        };
        match parse_init_answer(&line) {
            Ok(names) => {
                self.signal_values = vec![f64::NAN; names.len()];
                self.signal_names = names;
            }
            Err(what) => self.fail("init", format!("received `{}`: {what}", quote(&line))),
        }
    }

    fn stop(&mut self, grace: Duration) {
        if let Some(mut p) = self.process.take() {
            p.stop(grace);
        }
    }
}

impl Drop for ExternalController {
    fn drop(&mut self) {
        self.stop(Duration::ZERO);
    }
}

impl Controller for ExternalController {
    fn name(&self) -> &str {
        &self.name
    }

    fn begin_run(&mut self, run: &RunInfo) {
        self.run = *run;
    }

    /// Ends the process of an earlier run, if any, and starts a new one (sending
    /// `init` and reading its answer).
    fn reset(&mut self) {
        self.stop(Duration::from_secs_f64(END_GRACE_S));
        self.failure = None;
        self.signal_names.clear();
        self.signal_values.clear();
        self.clock = PlanClock::default();
        self.step_index = 0;
        self.start();
    }

    fn on_plan(&mut self, plan: &Plan, _m: &Measurements) {
        self.clock.start(*plan);
        if self.failure.is_some() {
            return;
        }
        let message = PlanMessage {
            kind: "plan",
            t_s: plan.issued_s,
            target_mps: plan.target_mps,
            horizon_s: plan.horizon_s,
            reference_mps: plan.reference_mps,
        };
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, &message).expect("plan serializes");
        let at = format!("the plan before step {}", self.step_index);
        self.send_buf(&at);
    }

    fn step(&mut self, m: &Measurements, dt_s: f64) -> ControlOutput {
        let tick = self.clock.tick(dt_s);
        let k = self.step_index;
        self.step_index += 1;
        if self.failure.is_some() {
            return ControlOutput::coast();
        }
        let message = StepMessage {
            kind: "step",
            step: k,
            t_s: m.t_s,
            dt_s,
            speed_mps: m.speed_mps,
            accel_mps2: m.accel_mps2,
            grade_rad: m.grade_rad,
            pitch_rad: m.pitch_rad,
            roll_rad: m.roll_rad,
            yaw_rad: m.yaw_rad,
            wheel_speeds_radps: m.wheel_speeds_radps,
            slip: m.slip,
            plan_target_mps: tick.map(|(p, _)| p.target_mps),
            plan_horizon_s: tick.map(|(p, _)| p.horizon_s),
            reference_mps: tick.map(|(p, elapsed_s)| p.profile_mps(elapsed_s)),
        };
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, &message).expect("step serializes");
        let at = format!("step {k} (t = {:.3} s)", m.t_s);
        if !self.send_buf(&at) {
            return ControlOutput::coast();
        }
        let Some(line) = self.receive(&at, self.settings.step_timeout_s) else {
            return ControlOutput::coast();
        };
        match parse_step_answer(&line, &self.signal_names, &mut self.signal_values) {
            Ok(command) => ControlOutput::from_command(command),
            Err(what) => {
                self.fail(&at, format!("received `{}`: {what}", quote(&line)));
                ControlOutput::coast()
            }
        }
    }

    fn signal_names(&self) -> Vec<String> {
        self.signal_names.clone()
    }

    fn signals(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.signal_values);
    }

    /// Sends `end`, closes stdin and gives the process [`END_GRACE_S`] to exit before
    /// it is killed; it is reaped either way.
    fn end_run(&mut self) {
        if let Some(p) = self.process.as_mut() {
            let _ = p.send(br#"{"type":"end"}"#);
        }
        self.stop(Duration::from_secs_f64(END_GRACE_S));
    }

    fn failure(&self) -> Option<String> {
        self.failure.clone()
    }
}

/// The start of `line`, for a message.
fn quote(line: &str) -> String {
    if line.chars().count() <= QUOTED_CHARS {
        line.to_owned()
    } else {
        format!("{}...", line.chars().take(QUOTED_CHARS).collect::<String>())
    }
}

/// JSON has no NaN or infinities, but some encoders write them (Python's `json` writes
/// `NaN`, `Infinity`, `-Infinity`): outside strings, these become the strings `"NaN"`,
/// `"Infinity"`, `"-Infinity"`, so the answer parses and the value is named.
fn quote_non_finite(line: &str) -> std::borrow::Cow<'_, str> {
    if !(line.contains("NaN") || line.contains("Infinity")) {
        return line.into();
    }
    let mut out = String::with_capacity(line.len() + 8);
    let (mut in_string, mut escaped) = (false, false);
    let mut rest = line;
    while let Some(c) = rest.chars().next() {
        if in_string {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_string = false;
            }
        } else if c == '"' {
            in_string = true;
        } else if let Some(token) = ["-Infinity", "Infinity", "NaN"]
            .into_iter()
            .find(|t| rest.starts_with(t))
        {
            out.push('"');
            out.push_str(token);
            out.push('"');
            rest = &rest[token.len()..];
            continue;
        }
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    out.into()
}

/// The value as the message shows it (a non-finite number quoted by
/// [`quote_non_finite`] shows as it was sent).
fn show(v: &Value) -> String {
    match v {
        Value::String(s) if ["NaN", "Infinity", "-Infinity"].contains(&s.as_str()) => s.clone(),
        other => other.to_string(),
    }
}

fn parse_object(line: &str) -> Result<serde_json::Map<String, Value>, String> {
    match serde_json::from_str::<Value>(&quote_non_finite(line)) {
        Ok(Value::Object(map)) => Ok(map),
        Ok(other) => Err(format!("not a JSON object but {}", show(&other))),
        Err(e) => Err(format!("not JSON ({e})")),
    }
}

/// The answer to `init`: `{"ok": true}`, with the names of the signals the step
/// answers will carry (`"signals": ["name", ...]`), if any.
fn parse_init_answer(line: &str) -> Result<Vec<String>, String> {
    let map = parse_object(line)?;
    if let Some(key) = map.keys().find(|k| !["ok", "signals", "error"].contains(&k.as_str())) {
        return Err(format!(
            "unknown key `{key}` (an init answer has `ok` and optional `signals`)"
        ));
    }
    match map.get("ok") {
        Some(Value::Bool(true)) => {}
        Some(Value::Bool(false)) => {
            let why = map.get("error").map_or("no reason given".to_owned(), show);
            return Err(format!("the process refused the init: {why}"));
        }
        Some(other) => return Err(format!("ok = {}: must be true", show(other))),
        None => return Err("`ok` is missing (the init answer is {\"ok\": true})".to_owned()),
    }
    let mut names: Vec<String> = Vec::new();
    match map.get("signals") {
        None => {}
        Some(Value::Array(items)) => {
            for item in items {
                let Value::String(name) = item else {
                    return Err(format!("signal name {}: must be a string", show(item)));
                };
                let valid =
                    !name.is_empty() && name.len() <= 64 && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
                if !valid {
                    return Err(format!("signal name `{name}`: must be 1 to 64 of A-Z, a-z, 0-9 and _"));
                }
                if names.contains(name) {
                    return Err(format!("signal name `{name}` is listed twice"));
                }
                names.push(name.clone());
            }
        }
        Some(other) => return Err(format!("signals = {}: must be a list of names", show(other))),
    }
    Ok(names)
}

/// A pedal travel in [0, 1].
fn travel(map: &serde_json::Map<String, Value>, key: &str) -> Result<f64, String> {
    match map.get(key) {
        None => Err(format!(
            "`{key}` is missing (a step answer is {{\"pedal\": p, \"brake\": b}})"
        )),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(x) if (0.0..=1.0).contains(&x) => Ok(x),
            _ => Err(format!("{key} = {n}: out of range, must be in [0, 1]")),
        },
        Some(v @ Value::String(s)) if ["NaN", "Infinity", "-Infinity"].contains(&s.as_str()) => {
            Err(format!("{key} = {}: not a finite number, must be in [0, 1]", show(v)))
        }
        Some(Value::Null) => Err(format!(
            "{key} = null: must be a number in [0, 1] (some encoders write NaN as null)"
        )),
        Some(other) => Err(format!("{key} = {}: must be a number in [0, 1]", show(other))),
    }
}

/// Largest |steer_rad| a step answer may give, rad (a quarter turn: past it the number
/// cannot be a road-wheel angle; the steering actuator clamps to the car's own lock).
const MAX_ABS_STEER_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// The optional road-wheel angle `steer_rad` (default 0, straight ahead).
fn steer_angle(map: &serde_json::Map<String, Value>) -> Result<f64, String> {
    match map.get("steer_rad") {
        None => Ok(0.0),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(x) if x.abs() <= MAX_ABS_STEER_RAD => Ok(x),
            _ => Err(format!(
                "steer_rad = {n}: out of range, must be in [-{MAX_ABS_STEER_RAD:.4}, {MAX_ABS_STEER_RAD:.4}] rad"
            )),
        },
        Some(other) => Err(format!(
            "steer_rad = {}: must be a number in [-{MAX_ABS_STEER_RAD:.4}, {MAX_ABS_STEER_RAD:.4}] rad",
            show(other)
        )),
    }
}

/// The answer to a step: the pedals, the optional steering angle, and the declared signals' values into `values`
/// (a signal not given is NaN).
fn parse_step_answer(line: &str, names: &[String], values: &mut [f64]) -> Result<PedalCommand, String> {
    let map = parse_object(line)?;
    if let Some(key) = map
        .keys()
        .find(|k| !["pedal", "brake", "steer_rad", "signals"].contains(&k.as_str()))
    {
        return Err(format!(
            "unknown key `{key}` (a step answer has `pedal`, `brake`, optional `steer_rad` and optional `signals`)"
        ));
    }
    let command = PedalCommand {
        pedal: travel(&map, "pedal")?,
        brake: travel(&map, "brake")?,
        steer_rad: steer_angle(&map)?,
    };
    values.fill(f64::NAN);
    match map.get("signals") {
        None => {}
        Some(Value::Object(signals)) => {
            for (name, v) in signals {
                let Some(i) = names.iter().position(|n| n == name) else {
                    return Err(format!(
                        "signal `{name}` was not declared in the init answer (declared: {})",
                        if names.is_empty() {
                            "none".to_owned()
                        } else {
                            names.join(", ")
                        }
                    ));
                };
                values[i] = match v {
                    Value::Number(n) => n.as_f64().unwrap_or(f64::NAN),
                    Value::Null => f64::NAN,
                    Value::String(s) if s == "NaN" => f64::NAN,
                    Value::String(s) if s == "Infinity" => f64::INFINITY,
                    Value::String(s) if s == "-Infinity" => f64::NEG_INFINITY,
                    other => return Err(format!("signal {name} = {}: must be a number", show(other))),
                };
            }
        }
        Some(other) => return Err(format!("signals = {}: must be an object of numbers", show(other))),
    }
    Ok(command)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_split_like_a_shell_without_one() {
        assert_eq!(
            parse_command("exec:python3 'my dir/c.py' --gain 0.5").unwrap(),
            ["python3", "my dir/c.py", "--gain", "0.5"]
        );
        assert!(parse_command("exec:").unwrap_err().contains("no command"));
        assert!(parse_command("exec:python3 'open")
            .unwrap_err()
            .contains("cannot split"));
    }

    #[test]
    fn step_answers_are_checked() {
        let names = vec!["e_mps".to_owned()];
        let mut v = vec![0.0];
        let ok = parse_step_answer(r#"{"pedal":0.25,"brake":0,"signals":{"e_mps":1.5}}"#, &names, &mut v).unwrap();
        assert_eq!((ok.pedal, ok.brake, ok.steer_rad, v[0]), (0.25, 0.0, 0.0, 1.5));
        let steer = parse_step_answer(r#"{"pedal":0,"brake":0,"steer_rad":-0.1}"#, &names, &mut v).unwrap();
        assert_eq!(steer.steer_rad, -0.1);
        parse_step_answer(r#"{"pedal":0.25,"brake":0}"#, &names, &mut v).unwrap();
        assert!(v[0].is_nan());
        let mut err = |line: &str| parse_step_answer(line, &names, &mut v).unwrap_err();
        assert!(err(r#"{"pedal": NaN, "brake": 0.0}"#).contains("pedal = NaN: not a finite number"));
        assert!(err(r#"{"pedal": 0, "brake": -Infinity}"#).contains("brake = -Infinity"));
        assert!(err(r#"{"pedal": 1.5, "brake": 0}"#).contains("pedal = 1.5: out of range"));
        assert!(err(r#"{"pedal": null, "brake": 0}"#).contains("pedal = null"));
        assert!(err(r#"{"pedal": 0}"#).contains("`brake` is missing"));
        assert!(err(r#"{"pedal": 0, "brake": 0, "brak": 1}"#).contains("unknown key `brak`"));
        assert!(err(r#"{"pedal": 0, "brake": 0, "steer_rad": 2.0}"#).contains("steer_rad = 2.0: out of range"));
        assert!(err(r#"{"pedal": 0, "brake": 0, "steer_rad": NaN}"#).contains("steer_rad = "));
        assert!(err("hello").contains("not JSON"));
        assert!(err("[1]").contains("not a JSON object"));
        assert!(err(r#"{"pedal":0,"brake":0,"signals":{"x":1}}"#).contains("not declared"));
        // A string holding the letters NaN is not touched.
        assert_eq!(quote_non_finite(r#"{"a":"NaN"}"#), r#"{"a":"NaN"}"#);
        assert_eq!(
            quote_non_finite(r#"{"a":NaN,"b":"x\"NaN"}"#),
            r#"{"a":"NaN","b":"x\"NaN"}"#
        );
    }

    #[test]
    fn init_answers_are_checked() {
        assert_eq!(parse_init_answer(r#"{"ok":true}"#).unwrap(), Vec::<String>::new());
        assert_eq!(
            parse_init_answer(r#"{"ok":true,"signals":["a","b_1"]}"#).unwrap(),
            ["a", "b_1"]
        );
        assert!(parse_init_answer(r#"{"ok":false,"error":"no"}"#)
            .unwrap_err()
            .contains("refused"));
        assert!(parse_init_answer(r#"{"ok":true,"signals":["a b"]}"#)
            .unwrap_err()
            .contains("must be"));
        assert!(parse_init_answer(r#"{"ok":true,"signals":["a","a"]}"#)
            .unwrap_err()
            .contains("twice"));
        assert!(parse_init_answer(r#"{}"#).unwrap_err().contains("missing"));
    }
}
