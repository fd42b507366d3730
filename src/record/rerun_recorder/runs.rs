//! Many runs in one recording, each under `/runs/<key...>` ([`RunsRecording`]).

use std::time::Duration;

use rerun::{EntityPathPart, RecordingStream, ViewCoordinates};

use super::document::log_document;
use super::errors::flush_error;
use super::{blueprint, Opened, RerunRecorder, SinkError, Target};

/// The top-level entity under which a [`RunsRecording`] puts its runs.
pub const RUNS_ROOT: &str = "runs";

/// One recording holding many runs, each under its own root `/runs/<key...>` (what
/// [`RerunRecorder`] writes at the root of a single run's recording), with one
/// blueprint that overlays them: the runs whose keys differ only in their last part
/// (compare's controllers of one scenario and terrain) share a tab whose time series
/// draw each of them, a line per run, and whose 3D view shows all their cars on the
/// road. `gradbed compare --record` writes one.
pub struct RunsRecording {
    rec: RecordingStream,
    pose_rate_hz: f64,
    target: String,
    file: Option<String>,
    flush_timeout: Duration,
    /// Each run's key, in the order the runs were opened.
    keys: Vec<Vec<String>>,
    finished: bool,
}

impl RunsRecording {
    /// A recording called `recording_name`, sent to `sink`.
    pub fn new(sink: Target, recording_name: &str, pose_rate_hz: f64) -> anyhow::Result<Self> {
        let opened = Opened::new(sink, recording_name)?;
        let mut runs = Self::with_stream(opened.rec, pose_rate_hz);
        runs.target = opened.target;
        runs.file = opened.file;
        runs.flush_timeout = opened.flush_timeout;
        Ok(runs)
    }

    /// Runs recorded into an existing stream (e.g. rerun's memory sink, for tests).
    pub fn with_stream(rec: RecordingStream, pose_rate_hz: f64) -> Self {
        // The runs' common ancestor says which way is up (each run's `world` does too),
        // for the views whose origin is above the runs' worlds.
        let _ = rec.log_static(RUNS_ROOT, &ViewCoordinates::RIGHT_HAND_Z_UP());
        Self {
            rec,
            pose_rate_hz,
            target: "a rerun stream".to_owned(),
            file: None,
            flush_timeout: Duration::MAX,
            keys: Vec::new(),
            finished: false,
        }
    }

    /// The entity path of the run `key` (its parts escaped as rerun's paths need:
    /// `exec:python3 pi.py` is one part), without a leading `/`.
    pub fn root(key: &[&str]) -> String {
        std::iter::once(RUNS_ROOT.to_owned())
            .chain(key.iter().map(|part| EntityPathPart::new(*part).escaped_string()))
            .collect::<Vec<_>>()
            .join("/")
    }

    /// Stores where the set of runs comes from (gradbed version, commit, inputs'
    /// hashes, command line, outputs: [`crate::provenance::Provenance`]) at
    /// `/provenance`, beside `/runs`, as a single run's recording does at its root.
    pub fn log_provenance(&mut self, provenance: &serde_json::Value) {
        log_document(&self.rec, "provenance", "Where these runs come from", provenance);
    }

    /// The recorder of the run `key` (e.g. scenario, terrain, controller): a
    /// [`RerunRecorder`] writing under [`root`](Self::root)`(key)`, whose `finish`
    /// flushes the recording and leaves it open for the next run.
    pub fn run(&mut self, key: &[&str]) -> RerunRecorder {
        self.keys.push(key.iter().map(|p| (*p).to_owned()).collect());
        let mut recorder = RerunRecorder::with_stream(self.rec.clone(), self.pose_rate_hz);
        recorder.prefix = format!("{}/", Self::root(key));
        recorder.owns_stream = false;
        recorder.target = self.target.clone();
        recorder.file = self.file.clone();
        recorder.flush_timeout = self.flush_timeout;
        recorder
    }

    /// Sends the blueprint over every run opened, flushes, and writes the file's
    /// footer. Idempotent.
    pub fn finish(&mut self) -> Result<(), SinkError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let _ = blueprint::runs_blueprint(&self.keys).send(&self.rec, rerun::blueprint::BlueprintActivation::default());
        let flushed = self.rec.flush_with_timeout(self.flush_timeout);
        self.rec.finalize_deferred_sinks();
        flushed.map_err(|e| flush_error(&self.target, self.file.as_deref(), e))
    }
}

impl Drop for RunsRecording {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run's root escapes each key part as one entity-path part: an `exec:`
    /// controller's name, with its spaces, colon and slashes, reads back as one part.
    #[test]
    fn a_root_keeps_each_key_part_whole() {
        let name = "exec:python3 examples/pi.py";
        let root = RunsRecording::root(&["set-point", "flat", name]);
        let path = rerun::EntityPath::from(format!("/{root}/signals/v_mps"));
        let parts: Vec<&str> = path.iter().map(|p| p.unescaped_str()).collect();
        assert_eq!(parts, ["runs", "set-point", "flat", name, "signals", "v_mps"]);
    }
}
