//! rerun's own error messages, kept so that a recording that cannot be written names
//! the OS error behind it.

use std::collections::VecDeque;
use std::sync::Mutex;

use super::SinkError;

/// rerun's latest error-level log messages ([`capture_rerun_errors`]), oldest first.
static RERUN_ERRORS: Mutex<VecDeque<String>> = Mutex::new(VecDeque::new());
/// How many of rerun's error messages are kept.
const RERUN_ERRORS_KEPT: usize = 64;

/// A tracing layer that keeps rerun's error messages: its file writer reports there
/// the OS error that stopped it, while its flush only says the writer shut down.
struct RerunErrors;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RerunErrors {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: tracing_subscriber::layer::Context<'_, S>) {
        let meta = event.metadata();
        if *meta.level() != tracing::Level::ERROR || !meta.target().starts_with("re_") {
            return;
        }
        let mut message = Message(String::new());
        event.record(&mut message);
        let mut kept = RERUN_ERRORS.lock().unwrap_or_else(|e| e.into_inner());
        if kept.len() == RERUN_ERRORS_KEPT {
            kept.pop_front();
        }
        kept.push_back(message.0);
    }
}

/// An event's `message` field as text.
struct Message(String);

impl tracing::field::Visit for Message {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

/// Installs, as the process's tracing subscriber, a layer that keeps rerun's error
/// messages, so a recording that cannot be written names the OS error behind it (e.g.
/// "File too large (os error 27)"); nothing is printed. Once per process, and only if
/// no subscriber is installed yet (a program with its own keeps it). The CLI calls it.
pub fn capture_rerun_errors() {
    use tracing_subscriber::layer::SubscriberExt as _;
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = tracing::subscriber::set_global_default(tracing_subscriber::registry().with(RerunErrors));
    });
}

/// A flush's error `e` of a recording sent to `target` (`file` its path, if a file):
/// names the target and, for a file, the OS error behind it when rerun reported one.
pub(super) fn flush_error(target: &str, file: Option<&str>, e: impl std::fmt::Display) -> SinkError {
    // The file writer's own report of what stopped it, if it was captured.
    let cause = file.and_then(|path| {
        let kept = RERUN_ERRORS.lock().unwrap_or_else(|e| e.into_inner());
        let prefix = format!("Failed to write log stream to {path}: ");
        kept.iter().find_map(|m| m.strip_prefix(&prefix).map(str::to_owned))
    });
    SinkError {
        sink: target.to_owned(),
        error: std::io::Error::other(cause.unwrap_or_else(|| e.to_string())),
    }
}
