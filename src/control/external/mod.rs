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

//!
//! | file | what it holds |
//! |---|---|
//! | this file | the settings, [`prepare`] and [`ExternalController`] (the run's side) |
//! | `process` | the running process: spawning it, its stdout and stderr threads, stopping and reaping it |
//! | `messages` | what is sent (`init`, `plan`, `step`: the latter from the table of [`super::quantities`]) and the answers' parsing and checks |

use std::path::Path;
use std::sync::mpsc::RecvTimeoutError;
use std::time::Duration;

use super::model::LongitudinalModel;
use super::prepared::{ControllerError, PreparedController};
use super::quantities::Sample;
use super::{ControlOutput, Controller, RunInfo};
use crate::estimation::Measurements;
use crate::plan::{Plan, PlanClock};

mod messages;
mod process;

use messages::{parse_init_answer, parse_step_answer, quote, write_step, InitMessage, PlanMessage, VehicleSummary};
use process::{Line, Process};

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
/// How long a failure waits for a process that broke its pipe to report its exit
/// status, for the message.
const EXIT_STATUS_WAIT: Duration = Duration::from_millis(500);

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
        self.buf.clear();
        write_step(&mut self.buf, k, &Sample { m, dt_s, plan: tick });
        let at = format!("step {k} (t = {:.3} s)", m.t_s);
        if !self.send_buf(&at) {
            return ControlOutput::coast();
        }
        let Some(line) = self.receive(&at, self.settings.step_timeout_s) else {
            return ControlOutput::coast();
        };
        match parse_step_answer(&line, &self.signal_names, &mut self.signal_values) {
            Ok(request) => request.output(&self.model, m),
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
}
