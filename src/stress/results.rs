//! The JSONL result file: one line per finished run, written whole.
//!
//! Every line carries the sweep's fingerprint, the run's index, draw, seed, parameters
//! and metrics. The file holds no wall-clock quantities, so the same sweep gives the
//! same lines whatever the machine, thread count or order; only the line order differs,
//! and [`canonical`] sorts by run index.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Write};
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
    /// The file is not a result file (of this sweep): its last line, without a newline,
    /// cannot be a torn record, so it is neither dropped nor cut off.
    #[error("{path} is not a gradbed stress result file: {why}; it is left as it is (write to another file)")]
    NotResults {
        /// The file.
        path: PathBuf,
        /// What shows it.
        why: String,
    },
    /// The file is larger than any result file can be.
    #[error("{path}: holds more than {cap}, the cap on result files: not a gradbed stress result file")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// The cap, e.g. `4 GiB`.
        cap: String,
    },
    /// A line is longer than any record can be.
    #[error("{path}: line {line} is longer than {cap}, the longest a record may be: not a gradbed stress result file")]
    LineTooLong {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The cap, e.g. `1 MiB`.
        cap: String,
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

/// Largest result file read, bytes (4 GiB): the most runs a sweep may define
/// ([`super::sweep::MAX_RUNS`]) at about 0.7 kB a line take under 1 GiB, so the cap is met
/// only by a file that is not a result file (a special file such as `/dev/zero`).
pub const MAX_RESULT_BYTES: u64 = 4 << 30;

/// Longest line of a result file, bytes (1 MiB): a record is under 1 kB, plus the text
/// of its physics failure. The file is read a line at a time, so memory holds at most
/// one line beyond the records.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// How every line of a result file begins (the record's first field, its sweep).
const RECORD_START: &[u8] = b"{\"sweep\":\"";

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
///
/// A file that is not a result file is refused ([`ResultsError::NotResults`]) rather
/// than have its last line taken for a torn record: when that line does not begin as
/// a record does, or when no complete record precedes it (unless it is the torn start
/// of a record of `expected_sweep`, fingerprint and all). An empty file holds no
/// records and is accepted. The file may hold at most [`MAX_RESULT_BYTES`], in lines
/// of at most [`MAX_LINE_BYTES`].
pub fn read(path: &Path, expected_sweep: Option<&str>) -> Result<Existing, ResultsError> {
    let f = File::open(path).map_err(io(path))?;
    parse(BufReader::new(f), path, expected_sweep)
}

/// Opens (creating it if need be) the result file `path` to continue it: takes an
/// exclusive lock, so a second `gradbed stress` on the same file stops instead of
/// interleaving its lines, and reads what the file holds (as [`read`] does).
pub fn open_locked(path: &Path, expected_sweep: &str) -> Result<(File, Existing), ResultsError> {
    let f = OpenOptions::new()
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
    let existing = parse(BufReader::new(&f), path, Some(expected_sweep))?;
    Ok((f, existing))
}

/// Parses the result file text from `reader` a line at a time. The torn tail is kept
/// as bytes and never decoded, so a tear inside a multi-byte character is only a torn
/// line like any other.
fn parse(reader: impl BufRead, path: &Path, expected_sweep: Option<&str>) -> Result<Existing, ResultsError> {
    let mut reader = reader.take(MAX_RESULT_BYTES + 1);
    let mut out = Existing::default();
    let mut expected = expected_sweep.map(str::to_owned);
    let mut buf = Vec::new();
    let mut total = 0u64;
    let mut i = 0;
    loop {
        buf.clear();
        let n = (&mut reader)
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', &mut buf)
            .map_err(io(path))?;
        if n == 0 {
            break;
        }
        i += 1;
        total += n as u64;
        if total > MAX_RESULT_BYTES {
            return Err(ResultsError::TooLarge {
                path: path.to_owned(),
                cap: crate::config::human_bytes(MAX_RESULT_BYTES),
            });
        }
        let Some(line) = buf.strip_suffix(b"\n") else {
            if buf.len() > MAX_LINE_BYTES {
                return Err(ResultsError::LineTooLong {
                    path: path.to_owned(),
                    line: i,
                    cap: crate::config::human_bytes(MAX_LINE_BYTES as u64),
                });
            }
            // A line without its newline that is not over the cap ends the file.
            break;
        };
        if line.len() > MAX_LINE_BYTES {
            return Err(ResultsError::LineTooLong {
                path: path.to_owned(),
                line: i,
                cap: crate::config::human_bytes(MAX_LINE_BYTES as u64),
            });
        }
        let corrupt = |message: String| ResultsError::Corrupt {
            path: path.to_owned(),
            line: i,
            message,
        };
        let line = std::str::from_utf8(line).map_err(|e| corrupt(format!("not UTF-8 text: {e}")))?;
        if line.trim().is_empty() {
            continue;
        }
        let record: RunRecord = serde_json::from_str(line).map_err(|e| corrupt(e.to_string()))?;
        match &expected {
            Some(id) if *id != record.sweep => {
                return Err(ResultsError::OtherSweep {
                    path: path.to_owned(),
                    line: i,
                    expected: id.clone(),
                    found: record.sweep,
                })
            }
            Some(_) => {}
            None => expected = Some(record.sweep.clone()),
        }
        insert(&mut out.records, record, path)?;
    }
    out.torn_bytes = buf.len();
    if let Some(why) = torn_tail_problem(&buf, expected.as_deref(), !out.records.is_empty()) {
        return Err(ResultsError::NotResults {
            path: path.to_owned(),
            why,
        });
    }
    Ok(out)
}

/// Why a torn last line `tail` (the bytes after the last newline) shows that the file
/// is not a result file, if it does: it does not begin as a record does; or no
/// complete record came before it (`has_records` false) and it is not the torn start
/// of a record of the sweep `fingerprint` (which a crash during the first write
/// leaves).
fn torn_tail_problem(tail: &[u8], fingerprint: Option<&str>, has_records: bool) -> Option<String> {
    if tail.is_empty() {
        return None;
    }
    let begins_as_record = if tail.len() <= RECORD_START.len() {
        RECORD_START.starts_with(tail)
    } else {
        tail.starts_with(RECORD_START)
    };
    if !begins_as_record {
        return Some(format!(
            "its last line ({} bytes, no newline) does not begin as a record does (`{}`)",
            tail.len(),
            String::from_utf8_lossy(RECORD_START)
        ));
    }
    let own_start = fingerprint.map(|fp| format!("{{\"sweep\":\"{fp}\","));
    if !has_records && !own_start.is_some_and(|start| tail.starts_with(start.as_bytes())) {
        return Some(format!(
            "it holds no complete record of this sweep, only a last line of {} bytes without a newline",
            tail.len()
        ));
    }
    None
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
                road: "sine".into(),
                grade_amplitude_pct: Some(8.0),
                wavelength_m: Some(110.0),
                mass_error_pct: 0.0,
                rolling_resistance_error_pct: 0.0,
                friction_scale: 1.0,
                noise_scale: 1.0,
                actuator_delay_s: 0.0,
                planner_rate_hz: None,
                ..CaseParams::default()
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

    /// A torn tail that ends inside a multi-byte character is cut as bytes, never
    /// decoded: the complete lines are read and the tail's length is its byte count.
    #[test]
    fn a_tear_inside_a_character_is_a_torn_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.jsonl");
        let mut bytes = record("ab", 0, 1.0).line().into_bytes();
        let torn = [
            b"{\"sweep\":\"ab\",\"error\":\"caf".as_slice(),
            &"\u{e9}".as_bytes()[..1],
        ]
        .concat();
        bytes.extend_from_slice(&torn);
        std::fs::write(&path, &bytes).unwrap();
        let existing = read(&path, Some("ab")).unwrap();
        assert_eq!((existing.records.len(), existing.torn_bytes), (1, torn.len()));
    }

    /// A last line without a newline that cannot be a torn record is refused, with the
    /// file's records or without; an empty file, a torn tail after records, and the
    /// torn start of this sweep's first record alone are accepted.
    #[test]
    fn a_tail_that_is_not_a_record_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.jsonl");
        let line = record("ab", 0, 1.0).line();
        let cases: [(String, bool); 8] = [
            (String::new(), true),
            ("\n\n".into(), true),
            (format!("{line}{{\"swe"), true),
            (format!("{line}{{\"sweep\":\"zz\",\"in"), true),
            ("{\"sweep\":\"ab\",\"ind".into(), true),
            ("notes with no newline".into(), false),
            (format!("{line}notes"), false),
            ("{\"sweep\":\"a".into(), false),
        ];
        for (text, ok) in cases {
            std::fs::write(&path, &text).unwrap();
            let got = read(&path, Some("ab"));
            assert_eq!(got.is_ok(), ok, "{text:?}: {got:?}");
            if !ok {
                assert!(matches!(got, Err(ResultsError::NotResults { .. })), "{text:?}: {got:?}");
            }
        }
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
