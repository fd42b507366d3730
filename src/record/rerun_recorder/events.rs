//! The text log at `log` and the events' markers at `events/<kind>`.

use rerun::components::MarkerShape;
use rerun::{Scalars, SeriesPoints, TextLog};

use super::{EventKind, LogLevel, RerunRecorder, TIMELINE};

/// Where an event of `kind` is marked, under the run's root.
fn event_entity(kind: EventKind) -> &'static str {
    match kind {
        EventKind::Plan { .. } => "events/plan",
        EventKind::Mode(_) => "events/mode",
        EventKind::Warning => "events/warning",
        EventKind::Failure => "events/failure",
    }
}

/// The marker style of each event entity: plans at the new target (on the plan-target
/// line), the others at the car's speed `v_mps`.
pub(super) fn event_styles() -> [(&'static str, SeriesPoints); 4] {
    let style = |name: &str, marker: MarkerShape, color: [u8; 4], size: f32| {
        SeriesPoints::new()
            .with_names([name])
            .with_markers([marker])
            .with_colors([color])
            .with_marker_sizes([size])
    };
    [
        (
            "events/plan",
            style(
                "plan (new target) [m/s]",
                MarkerShape::Diamond,
                [80, 160, 255, 255],
                5.0,
            ),
        ),
        (
            "events/mode",
            style(
                "mode switch (at v) [m/s]",
                MarkerShape::Circle,
                [200, 200, 200, 255],
                4.0,
            ),
        ),
        (
            "events/warning",
            style("warning (at v) [m/s]", MarkerShape::Up, [255, 160, 0, 255], 7.0),
        ),
        (
            "events/failure",
            style("failure (at v) [m/s]", MarkerShape::Cross, [255, 40, 40, 255], 9.0),
        ),
    ]
}

/// rerun's name of a log level.
fn level_str(level: LogLevel) -> &'static str {
    match level {
        LogLevel::Info => "INFO",
        LogLevel::Warn => "WARN",
        LogLevel::Error => "ERROR",
    }
}

impl RerunRecorder {
    /// Logs each event entity's marker style (static), at the first row.
    pub(super) fn log_event_styles(&self) {
        for (entity, style) in event_styles() {
            let _ = self.rec.log_static(self.path(entity), &style);
        }
    }

    /// A line of the text log at `t_s`.
    pub(super) fn log_text(&mut self, t_s: f64, level: LogLevel, text: &str) {
        self.rec.set_duration_secs(TIMELINE, t_s);
        let _ = self
            .rec
            .log(self.path("log"), &TextLog::new(text).with_level(level_str(level)));
    }

    /// An event at `t_s`: a line of the log, and a marker at its entity (plans at their
    /// new target, the others at the car's last speed).
    pub(super) fn log_event(&mut self, t_s: f64, kind: EventKind, text: &str) {
        self.log_text(t_s, kind.level(), text);
        let value = match kind {
            EventKind::Plan { target_mps } => target_mps,
            _ => self.last_v_mps,
        };
        if value.is_finite() {
            let _ = self.rec.log(self.path(event_entity(kind)), &Scalars::single(value));
        }
    }
}
