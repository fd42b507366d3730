//! The JSONL result file: one line per finished run, written whole.
//!
//! Every line carries the sweep's fingerprint, the run's index, draw, seed, parameters
//! and metrics. The file holds no wall-clock quantities, so the same sweep gives the
//! same lines whatever the machine, thread count or order; only the line order differs,
//! and [`canonical`] sorts by run index.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::CaseParams;
use crate::metrics::Metrics;

/// A file beside the result file `results`: its stem followed by `suffix`
/// (`R.jsonl`, `.summary.json` -> `R.summary.json`).
pub fn beside(results: &Path, suffix: &str) -> PathBuf {
    let stem = results
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "stress".into());
    results.with_file_name(format!("{stem}{suffix}"))
}

/// One finished run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// Fingerprint of the sweep that made it ([`super::Sweep::fingerprint`]).
    pub sweep: String,
    /// Run index.
    pub index: u64,
    /// Draw.
    pub sample: u64,
    /// Run seed.
    pub seed: u64,
    /// Axis values.
    pub params: CaseParams,
    /// The run's metrics (the controller compute-time fields are left empty: they are
    /// wall-clock readings, not results).
    pub metrics: Metrics,
    /// The physics failure that ended the run early, if any.
    pub error: Option<String>,
}

impl RunRecord {
    /// The record as one JSONL line, newline included.
    pub fn line(&self) -> String {
        // Serialising plain data to a String cannot fail.
        let mut s = serde_json::to_string(self).unwrap_or_default();
        s.push('\n');
        s
    }
}

/// A result file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// The file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error (in the message, so not a chained source).
        error: std::io::Error,
    },
    /// A complete line is not a run record.
    #[error("{path}: line {line}: not a gradbed stress record: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What the parser said.
        message: String,
    },
    /// The file holds runs of another sweep (or of changed data files).
    #[error("{path}: line {line} belongs to sweep {found}, not this sweep ({expected}); a sweep file or a data file it reads has changed since: write to a new file")]
    OtherSweep {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// This sweep's fingerprint.
        expected: String,
        /// The line's.
        found: String,
    },
    /// Another process holds the file.
    #[error("{path} is locked by another gradbed stress writing to it: wait for it, or write to another file")]
    Locked {
        /// The file.
        path: PathBuf,
    },
    /// A line's parameters or seed are not those of its run index in this sweep.
    #[error("{path}: run {index} has other parameters or seed than this sweep's run {index}: it was written by another version of gradbed or sweep")]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Run index.
        index: u64,
    },
    /// Two lines for the same run disagree.
    #[error("{path}: run {index} appears twice with different results")]
    Conflict {
        /// The file.
        path: PathBuf,
        /// Run index.
        index: u64,
    },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ResultsError + '_ {
    move |error| ResultsError::Io {
        path: path.to_owned(),
        error,
    }
}

/// What an existing result file holds.
#[derive(Debug, Default)]
pub struct Existing {
    /// The records, by run index.
    pub records: BTreeMap<u64, RunRecord>,
    /// Bytes of a torn last line (a crash mid-write), dropped.
    pub torn_bytes: usize,
}

/// Reads every complete line of `path`; a trailing line without its newline is torn
/// and reported in [`Existing::torn_bytes`], not parsed. With `expected_sweep`, every
/// line must carry that fingerprint.
pub fn read(path: &Path, expected_sweep: Option<&str>) -> Result<Existing, ResultsError> {
    let mut text = String::new();
    File::open(path)
        .and_then(|mut f| f.read_to_string(&mut text))
        .map_err(io(path))?;
    parse(&text, path, expected_sweep)
}

/// Opens (creating it if need be) the result file `path` to continue it: takes an
/// exclusive lock, so a second `gradbed stress` on the same file stops instead of
/// interleaving its lines, and reads what the file holds.
pub fn open_locked(path: &Path, expected_sweep: &str) -> Result<(File, Existing), ResultsError> {
    let mut f = OpenOptions::new()
        .read(true)
        .append(true)
        .create(true)
        .open(path)
        .map_err(io(path))?;
    f.try_lock().map_err(|e| match e {
        std::fs::TryLockError::WouldBlock => ResultsError::Locked { path: path.to_owned() },
        std::fs::TryLockError::Error(error) => ResultsError::Io {
            path: path.to_owned(),
            error,
        },
    })?;
    let mut text = String::new();
    f.read_to_string(&mut text).map_err(io(path))?;
    let existing = parse(&text, path, Some(expected_sweep))?;
    Ok((f, existing))
}

fn parse(text: &str, path: &Path, expected_sweep: Option<&str>) -> Result<Existing, ResultsError> {
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let mut out = Existing {
        torn_bytes: text.len() - complete,
        ..Default::default()
    };
    let mut expected = expected_sweep.map(str::to_owned);
    for (i, line) in text[..complete].lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let record: RunRecord = serde_json::from_str(line).map_err(|e| ResultsError::Corrupt {
            path: path.to_owned(),
            line: i + 1,
            message: e.to_string(),
        })?;
        match &expected {
            Some(id) if *id != record.sweep => {
                return Err(ResultsError::OtherSweep {
                    path: path.to_owned(),
                    line: i + 1,
                    expected: id.clone(),
                    found: record.sweep,
                })
            }
            Some(_) => {}
            None => expected = Some(record.sweep.clone()),
        }
        insert(&mut out.records, record, path)?;
    }
    Ok(out)
}

fn insert(records: &mut BTreeMap<u64, RunRecord>, record: RunRecord, path: &Path) -> Result<(), ResultsError> {
    match records.get(&record.index) {
        Some(old) if *old != record => Err(ResultsError::Conflict {
            path: path.to_owned(),
            index: record.index,
        }),
        Some(_) => Ok(()),
        None => {
            records.insert(record.index, record);
            Ok(())
        }
    }
}

/// Cuts a torn last line off a file opened by [`open_locked`], so the next line
/// starts on a line of its own (appends go to the end whatever the position).
pub fn cut_torn_line(f: &mut File, path: &Path, existing: &Existing) -> Result<(), ResultsError> {
    if existing.torn_bytes > 0 {
        let len = f.metadata().map_err(io(path))?.len();
        f.set_len(len.saturating_sub(existing.torn_bytes as u64))
            .map_err(io(path))?;
    }
    Ok(())
}

/// Appends one record as a single write of the whole line.
pub fn append(f: &mut File, path: &Path, record: &RunRecord) -> Result<(), ResultsError> {
    f.write_all(record.line().as_bytes()).map_err(io(path))
}

/// The canonical text of a set of records: one line each, by run index.
pub fn canonical<'a>(records: impl IntoIterator<Item = &'a RunRecord>) -> String {
    let mut sorted: Vec<&RunRecord> = records.into_iter().collect();
    sorted.sort_by_key(|r| r.index);
    sorted.iter().map(|r| r.line()).collect()
}

/// Merges result files (shards of one sweep) into their canonical text. The files must
/// come from the same sweep; a run found in two files must agree.
pub fn merge(paths: &[PathBuf]) -> Result<(BTreeMap<u64, RunRecord>, Vec<usize>), ResultsError> {
    let mut all = BTreeMap::new();
    let mut sweep: Option<(String, PathBuf)> = None;
    let mut torn = Vec::with_capacity(paths.len());
    for path in paths {
        let existing = read(path, sweep.as_ref().map(|(id, _)| id.as_str()))?;
        torn.push(existing.torn_bytes);
        if let (None, Some(first)) = (&sweep, existing.records.values().next()) {
            sweep = Some((first.sweep.clone(), path.clone()));
        }
        for record in existing.records.into_values() {
            insert(&mut all, record, path)?;
        }
    }
    Ok((all, torn))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(sweep: &str, index: u64, rms: f64) -> RunRecord {
        RunRecord {
            sweep: sweep.into(),
            index,
            sample: 0,
            seed: 9,
            params: CaseParams {
                vehicle: "e2o".into(),
                scenario: "set-point".into(),
                controller: "ga-sdc".into(),
                road: crate::stress::RoadKind::Sine,
                grade_amplitude_pct: 8.0,
                wavelength_m: 110.0,
                mass_error_pct: 0.0,
                rolling_resistance_error_pct: 0.0,
                friction_scale: 1.0,
                noise_scale: 1.0,
                actuator_delay_s: 0.0,
                planner_rate_hz: None,
            },
            metrics: Metrics {
                rms_error_kmh: Some(rms),
                ..Default::default()
            },
            error: None,
        }
    }

    /// A line parses back to the same record, so merging re-serialises bit-identically.
    #[test]
    fn lines_round_trip() {
        let r = record("ab", 3, 0.1 + 0.2);
        let back: RunRecord = serde_json::from_str(r.line().trim_end()).unwrap();
        assert_eq!(back, r);
        assert_eq!(back.line(), r.line());
    }

    /// A torn last line is reported and cut off before appending; complete lines stay.
    #[test]
    fn torn_last_line_is_cut_before_appending() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.jsonl");
        let text = format!(
            "{}{}{{\"sweep\":\"ab\",\"ind",
            record("ab", 0, 1.0).line(),
            record("ab", 1, 2.0).line()
        );
        std::fs::write(&path, &text).unwrap();
        let existing = read(&path, Some("ab")).unwrap();
        assert_eq!(existing.records.len(), 2);
        assert_eq!(existing.torn_bytes, "{\"sweep\":\"ab\",\"ind".len());
        let (mut f, existing2) = open_locked(&path, "ab").unwrap();
        assert_eq!(existing2.torn_bytes, existing.torn_bytes);
        cut_torn_line(&mut f, &path, &existing2).unwrap();
        append(&mut f, &path, &record("ab", 2, 3.0)).unwrap();
        drop(f);
        let again = read(&path, Some("ab")).unwrap();
        assert_eq!((again.records.len(), again.torn_bytes), (3, 0));
    }

    /// Lines of another sweep, and two different results for one run, are refused.
    #[test]
    fn other_sweeps_and_conflicts_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.jsonl");
        std::fs::write(&a, record("ab", 0, 1.0).line()).unwrap();
        assert!(matches!(
            read(&a, Some("cd")),
            Err(ResultsError::OtherSweep { line: 1, .. })
        ));
        let b = dir.path().join("b.jsonl");
        std::fs::write(&b, record("ab", 0, 1.5).line()).unwrap();
        assert!(matches!(
            merge(&[a.clone(), b]),
            Err(ResultsError::Conflict { index: 0, .. })
        ));
        let c = dir.path().join("c.jsonl");
        std::fs::write(&c, record("cd", 1, 1.0).line()).unwrap();
        assert!(matches!(merge(&[a, c]), Err(ResultsError::OtherSweep { .. })));
    }

    /// A second writer on a result file is refused while the first holds it.
    #[test]
    fn a_second_writer_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.jsonl");
        let (first, _) = open_locked(&path, "ab").unwrap();
        assert!(matches!(open_locked(&path, "ab"), Err(ResultsError::Locked { .. })));
        drop(first);
        assert!(open_locked(&path, "ab").is_ok());
    }
}
