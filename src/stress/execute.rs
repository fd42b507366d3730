//! Running a sweep: the shard's missing runs on a thread pool, each finished run
//! streamed to the result file as one whole line.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::results::{self, ResultsError, RunRecord};
use super::{Case, Sweep};
use crate::metrics::Metrics;

/// What running one case gave.
#[derive(Debug, Clone, PartialEq)]
pub enum CaseOutcome {
    /// The run ended (at its end, or early in a physics failure named in `error`).
    Done {
        /// Its metrics.
        metrics: Box<Metrics>,
        /// The physics failure, if any.
        error: Option<String>,
        /// Simulated time, s.
        sim_time_s: f64,
    },
    /// Stopped by an interrupt before its end: nothing is recorded.
    Interrupted,
}

/// Runs one case. Called from many threads at once.
pub type CaseRunner<'a> = dyn Fn(&Case) -> CaseOutcome + Sync + 'a;

/// `K/N`: the runs whose index is `K - 1` modulo `N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub k: u64,
    /// Number of shards.
    pub n: u64,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// Whether run `index` belongs to this shard.
    pub fn contains(self, index: u64) -> bool {
        index % self.n == self.k - 1
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}` is not a shard K/N with 1 <= K <= N (e.g. 2/3)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (u64, u64) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

/// How to run.
#[derive(Debug, Clone, Copy)]
pub struct ExecOptions<'a> {
    /// Worker threads.
    pub jobs: usize,
    /// Continue an existing result file instead of refusing to touch it.
    pub resume: bool,
    /// Which share of the runs.
    pub shard: Shard,
    /// Set (e.g. by a Ctrl-C handler) to stop: no new run starts, the runs under way
    /// finish or stop early as their runner decides, and the summary says interrupted.
    pub interrupt: &'a AtomicBool,
}

/// What a sweep execution did.
#[derive(Debug, Clone, PartialEq)]
pub struct ExecSummary {
    /// Runs in this shard.
    pub shard_runs: u64,
    /// Already in the file when it started.
    pub already_done: u64,
    /// Finished and written now.
    pub ran: u64,
    /// A torn last line that was cut off, bytes.
    pub torn_bytes: usize,
    /// Wall-clock time, s.
    pub wall_s: f64,
    /// Simulated time of the runs made now, s.
    pub sim_s: f64,
    /// Stopped by an interrupt before every run was made.
    pub interrupted: bool,
    /// Every run the file now holds (those it had and those written now), by index.
    pub records: BTreeMap<u64, RunRecord>,
}

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// The result file exists and `--resume` was not given.
    #[error("{0} already exists: pass --resume to continue it, or write to another file")]
    Exists(PathBuf),
    /// The result file is unusable.
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// The result file holds a run that is not in this sweep or shard.
    #[error("{path} holds run {index}, which is not in shard {shard} of this sweep ({runs} runs): resume it with the shard that wrote it")]
    WrongShard {
        /// The file.
        path: PathBuf,
        /// The stray run.
        index: u64,
        /// The shard asked for.
        shard: Shard,
        /// Runs in the sweep.
        runs: u64,
    },
    /// The thread pool could not start.
    #[error("cannot start {jobs} worker threads: {message}")]
    Pool {
        /// Threads asked for.
        jobs: usize,
        /// Why not.
        message: String,
    },
}

/// Runs every run of `shard` not yet in `out`, `jobs` at a time, appending one line per
/// finished run. The lines' content does not depend on `jobs` or order.
pub fn execute(
    sweep: &Sweep,
    fingerprint: &str,
    out: &Path,
    opts: ExecOptions<'_>,
    runner: &CaseRunner,
) -> Result<ExecSummary, ExecError> {
    if out.exists() && !opts.resume {
        return Err(ExecError::Exists(out.to_owned()));
    }
    let (mut file, mut existing) = results::open_locked(out, fingerprint)?;
    if let Some(&stray) = existing
        .records
        .keys()
        .find(|&&i| i >= sweep.runs() || !opts.shard.contains(i))
    {
        return Err(ExecError::WrongShard {
            path: out.to_owned(),
            index: stray,
            shard: opts.shard,
            runs: sweep.runs(),
        });
    }
    // Every line must be what this sweep's run would be: same parameters and seed.
    if let Some(r) = existing.records.values().find(|r| {
        let case = sweep.case(r.index);
        case.params != r.params || case.seed != r.seed || case.sample != r.sample
    }) {
        return Err(ExecError::Results(ResultsError::Mismatch {
            path: out.to_owned(),
            index: r.index,
        }));
    }
    results::cut_torn_line(&mut file, out, &existing)?;
    let shard_indices: Vec<u64> = (0..sweep.runs()).filter(|&i| opts.shard.contains(i)).collect();
    let pending: Vec<u64> = shard_indices
        .iter()
        .copied()
        .filter(|i| !existing.records.contains_key(i))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()
        .map_err(|e| ExecError::Pool {
            jobs: opts.jobs,
            message: e.to_string(),
        })?;
    let started = Instant::now();
    let mut progress = Progress::new(pending.len() as u64);
    let stop = AtomicBool::new(false);
    let mut summary = ExecSummary {
        shard_runs: shard_indices.len() as u64,
        already_done: existing.records.len() as u64,
        ran: 0,
        torn_bytes: existing.torn_bytes,
        wall_s: 0.0,
        sim_s: 0.0,
        interrupted: false,
        records: BTreeMap::new(),
    };
    let mut write_error = None;
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<(RunRecord, f64)>();
        let stop = &stop;
        let pending = &pending;
        let interrupt = opts.interrupt;
        scope.spawn(move || {
            pool.install(|| {
                pending.par_iter().for_each_with(tx, |tx, &index| {
                    if stop.load(Ordering::Relaxed) || interrupt.load(Ordering::Relaxed) {
                        return;
                    }
                    let case = sweep.case(index);
                    // A panic in one run (a bug) is that run's recorded failure, not the
                    // sweep's end.
                    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| runner(&case)))
                        .unwrap_or_else(|panic| CaseOutcome::Done {
                            metrics: Box::default(),
                            error: Some(format!("the run panicked: {}", panic_message(&panic))),
                            sim_time_s: 0.0,
                        });
                    if let CaseOutcome::Done {
                        mut metrics,
                        error,
                        sim_time_s,
                    } = outcome
                    {
                        metrics.control_step_ns_median = None;
                        metrics.control_step_ns_p99 = None;
                        let record = RunRecord {
                            sweep: fingerprint.to_owned(),
                            index,
                            sample: case.sample,
                            seed: case.seed,
                            params: case.params,
                            metrics: *metrics,
                            error,
                        };
                        let _ = tx.send((record, sim_time_s));
                    }
                });
            });
        });
        for (record, sim_time_s) in rx {
            if write_error.is_some() {
                continue;
            }
            match results::append(&mut file, out, &record) {
                Ok(()) => {
                    summary.ran += 1;
                    summary.sim_s += sim_time_s;
                    existing.records.insert(record.index, record);
                    progress.inc();
                }
                Err(e) => {
                    stop.store(true, Ordering::Relaxed);
                    write_error = Some(e);
                }
            }
        }
    });
    progress.finish();
    if let Some(e) = write_error {
        return Err(e.into());
    }
    summary.wall_s = started.elapsed().as_secs_f64();
    summary.interrupted = summary.ran < pending.len() as u64;
    summary.records = existing.records;
    Ok(summary)
}

fn panic_message(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".to_owned())
}

/// A progress bar with ETA on a terminal; plain lines every 10 s otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    done: u64,
    started: Instant,
    last_line: Instant,
}

/// Period of the plain progress lines when stderr is not a terminal.
const PLAIN_PROGRESS_PERIOD: Duration = Duration::from_secs(10);

impl Progress {
    fn new(total: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} runs  {per_sec}  ETA {eta}",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar
        });
        let now = Instant::now();
        Self {
            bar,
            total,
            done: 0,
            started: now,
            last_line: now,
        }
    }

    fn inc(&mut self) {
        self.done += 1;
        if let Some(bar) = &self.bar {
            bar.inc(1);
        } else if self.last_line.elapsed() >= PLAIN_PROGRESS_PERIOD {
            self.last_line = Instant::now();
            let elapsed = self.started.elapsed().as_secs_f64();
            let rate = self.done as f64 / elapsed.max(1e-9);
            let eta = (self.total - self.done) as f64 / rate.max(1e-9);
            eprintln!(
                "gradbed stress: {}/{} runs, {:.0} s elapsed, {:.1} runs/s, ETA {:.0} s",
                self.done, self.total, elapsed, rate, eta
            );
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// A run that panics becomes that run's recorded failure; every other run is
    /// written, and the file has one whole line per run.
    #[test]
    fn a_panicking_run_is_recorded_not_fatal() {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(
            b"description = \"t\"\nseed = 1\nsamples = 3\nfailure_rms_error_kmh = 1.0\n[axes]\ncontroller = [\"pid\"]\n",
        )
        .unwrap();
        let sweep = Sweep::load(f.path(), &["pid"]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("r.jsonl");
        let runner = |case: &Case| {
            if case.index == 1 {
                panic!("boom in run 1");
            }
            CaseOutcome::Done {
                metrics: Box::default(),
                error: None,
                sim_time_s: 1.0,
            }
        };
        let opts = ExecOptions {
            jobs: 2,
            resume: false,
            shard: Shard::ALL,
            interrupt: &AtomicBool::new(false),
        };
        let summary = execute(&sweep, "ab", &out, opts, &runner).unwrap();
        assert_eq!((summary.ran, summary.interrupted), (3, false));
        let records = results::read(&out, Some("ab")).unwrap().records;
        assert_eq!(records.len(), 3);
        assert!(records[&1].error.as_deref().unwrap().contains("boom in run 1"));
        assert!(records[&0].error.is_none() && records[&2].error.is_none());
    }

    /// A set interrupt flag starts no run: nothing is written and the summary says
    /// interrupted; the same call with the flag clear makes every run.
    #[test]
    fn the_interrupt_flag_passed_in_stops_the_sweep() {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(b"description = \"t\"\nseed = 1\nsamples = 4\nfailure_rms_error_kmh = 1.0\n")
            .unwrap();
        let sweep = Sweep::load(f.path(), &["pid", "mpc"]).unwrap();
        assert_eq!(sweep.names(crate::stress::AxisName::CONTROLLER), ["pid", "mpc"]);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("r.jsonl");
        let runner = |_: &Case| CaseOutcome::Done {
            metrics: Box::default(),
            error: None,
            sim_time_s: 1.0,
        };
        let interrupt = AtomicBool::new(true);
        let opts = ExecOptions {
            jobs: 2,
            resume: true,
            shard: Shard::ALL,
            interrupt: &interrupt,
        };
        let summary = execute(&sweep, "ab", &out, opts, &runner).unwrap();
        assert_eq!((summary.ran, summary.interrupted), (0, true));
        assert!(results::read(&out, Some("ab")).unwrap().records.is_empty());
        interrupt.store(false, Ordering::Relaxed);
        let summary = execute(&sweep, "ab", &out, opts, &runner).unwrap();
        assert_eq!((summary.ran, summary.interrupted), (8, false));
    }
}
