//! `gradbed stress` and `gradbed merge`: sweeps of closed-loop runs, and combining the
//! result files of a sweep's shards.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{anyhow, Context as _};
use clap::Args;

use super::{CliError, Context};
use crate::stress::execute::{execute, ExecError, ExecOptions, Shard};
use crate::stress::{report, results, PreparedSweep, Sweep, SweepOverrides};

/// The sweep `gradbed stress` runs without one named.
pub const DEFAULT_SWEEP: &str = "stress/default.toml";

/// Failed runs the printed report lists (all are in the summary JSON).
pub const MAX_FAILURES_PRINTED: usize = 20;

/// Failed runs `--record-failures` records unless `--max-recordings` says otherwise
/// (a recording of a 60 s cruise is about 6.5 MB).
pub const DEFAULT_MAX_RECORDINGS: usize = 100;

/// Flags of `gradbed stress`.
#[derive(Debug, Args, Clone)]
pub struct StressArgs {
    /// The sweep file (default: stress/default.toml).
    pub sweep: Option<PathBuf>,
    /// Required (except with --list): the result file (JSONL, one line per finished
    /// run); plots and the summary JSON go beside it.
    #[arg(long, value_name = "PATH", required_unless_present = "list")]
    pub out: Option<PathBuf>,
    /// Check the sweep and print its runs (index, draw, seed, parameters; one JSON line
    /// each, of this shard) without running them.
    #[arg(long, conflicts_with_all = ["resume", "jobs", "no_plots"])]
    pub list: bool,
    /// Worker threads (default: the machine's cores).
    #[arg(long, allow_hyphen_values = true, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub jobs: Option<u32>,
    /// Continue an existing result file: run exactly the runs it lacks. On a complete
    /// file (e.g. after `gradbed merge`) this runs nothing and only reports.
    #[arg(long)]
    pub resume: bool,
    /// Run only shard K of N (runs whose index is K-1 modulo N).
    #[arg(long, allow_hyphen_values = true, value_parser = clap::value_parser!(Shard))]
    pub shard: Option<Shard>,
    /// Write no plots.
    #[arg(long = "no-plots")]
    pub no_plots: bool,
    /// Record the sweep's failed runs (a physics failure, or an RMS error above the
    /// sweep's `failure_rms_error_kmh`) into this folder, one rerun recording per run,
    /// `run-<INDEX>.rrd`: after the sweep, each is run again with a recorder (a run is
    /// deterministic: `gradbed run --sweep SWEEP --case INDEX` replays the same run).
    #[arg(long = "record-failures", value_name = "DIR", conflicts_with = "list")]
    pub record_failures: Option<PathBuf>,
    /// Most failed runs `--record-failures` records: those with the lowest indices.
    #[arg(long = "max-recordings", value_name = "N", default_value_t = DEFAULT_MAX_RECORDINGS, requires = "record_failures")]
    pub max_recordings: usize,
    /// Write the verdicts as JUnit XML here: one test case per threshold, and one for
    /// the runs that failed.
    #[arg(long, value_name = "PATH", conflicts_with = "list")]
    pub junit: Option<PathBuf>,
    /// The sweep seed, instead of the file's `seed` (every run's seed and draws derive
    /// from it). These three flags are part of the sweep's fingerprint: `--resume` and
    /// `merge` take the same, and a failed run's replay command carries them.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Control rate of every run, Hz, instead of the file's `control_rate_hz` [default:
    /// the file's, else 100].
    #[arg(long = "control-rate", value_name = "HZ", value_parser = super::f64_in(crate::closed_loop::CONTROL_RATE_RANGE_HZ.0, crate::closed_loop::CONTROL_RATE_RANGE_HZ.1))]
    pub control_rate_hz: Option<f64>,
    /// Physics rate of every run, Hz, instead of the file's `physics_rate_hz` [default:
    /// the file's, else 1000].
    #[arg(long = "physics-rate", value_name = "HZ", value_parser = super::f64_in(crate::experiment::PHYSICS_RATE_RANGE_HZ.0, crate::experiment::PHYSICS_RATE_RANGE_HZ.1))]
    pub physics_rate_hz: Option<f64>,
    /// Seconds an `exec:` controller has to answer each step (not part of the sweep's
    /// fingerprint: a machine's matter, like its speed).
    #[arg(long = "controller-timeout", value_name = "SECONDS", default_value_t = crate::control::external::DEFAULT_STEP_TIMEOUT_S, value_parser = super::f64_in(0.001, 3600.0))]
    pub controller_timeout_s: f64,
}

/// Flags of `gradbed merge`.
#[derive(Debug, Args, Clone)]
pub struct MergeArgs {
    /// Shard result files of one sweep.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// The merged file: every run once, sorted by run index (the canonical order).
    #[arg(long)]
    pub out: PathBuf,
}

impl StressArgs {
    /// The values these flags set over the sweep file's.
    pub fn overrides(&self) -> SweepOverrides {
        SweepOverrides {
            seed: self.seed,
            control_rate_hz: self.control_rate_hz,
            physics_rate_hz: self.physics_rate_hz,
        }
    }
}

pub(super) fn stress(args: StressArgs, ctx: &Context) -> Result<(), CliError> {
    let sweep_path = args.sweep.clone().unwrap_or_else(|| ctx.data_dir.join(DEFAULT_SWEEP));
    let mut prepared = PreparedSweep::load(&sweep_path, &ctx.data_dir, &ctx.registry)
        .map_err(CliError::bad_input)?
        .with_interrupt(ctx.interrupt.clone());
    prepared.sweep.apply(args.overrides());
    let sweep = &prepared.sweep;
    let fingerprint = prepared.fingerprint();
    let jobs = args
        .jobs
        .map(|j| j as usize)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let shard = args.shard.unwrap_or(Shard::ALL);
    let out = match (&args.out, args.list) {
        (Some(out), false) => out.clone(),
        _ => return list(sweep, shard),
    };
    let summary_file = results::beside(&out, ".summary.json");
    let mut outputs: Vec<(&str, &std::path::Path)> = vec![("--out", &out), ("its summary", &summary_file)];
    outputs.extend(args.junit.as_deref().map(|p| ("--junit", p)));
    super::check_outputs(&outputs, std::slice::from_ref(&sweep_path))?;
    if let Some(dir) = &args.record_failures {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the recordings folder {}", dir.display()))
            .map_err(CliError::bad_input)?;
    }
    outln!(
        "gradbed stress: {} ({}): {} cells x {} samples = {} runs{}, {jobs} jobs, sweep {fingerprint}",
        sweep_path.display(),
        sweep.description,
        sweep.cells(),
        sweep.samples,
        sweep.runs(),
        if shard == Shard::ALL {
            String::new()
        } else {
            format!(", shard {shard}")
        }
    );
    let opts = ExecOptions {
        jobs,
        resume: args.resume,
        shard,
        interrupt: &ctx.interrupt,
    };
    let summary = execute(sweep, &fingerprint, &out, opts, &|case| prepared.run(case)).map_err(|e| match e {
        ExecError::Pool { .. } => CliError::run_failed(e),
        other => CliError::bad_input(other),
    })?;
    if summary.torn_bytes > 0 {
        outln!(
            "  dropped a torn last line ({} bytes) left by an earlier crash",
            summary.torn_bytes
        );
    }
    outln!(
        "  {} runs already done, {} run now in {:.1} s wall ({:.2} runs/s; {:.0} s simulated, {:.0}x real time over {jobs} jobs)",
        summary.already_done,
        summary.ran,
        summary.wall_s,
        summary.ran as f64 / summary.wall_s.max(1e-9),
        summary.sim_s,
        summary.sim_s / summary.wall_s.max(1e-9)
    );
    let timings = prepared.timings();
    if timings.run_s > 0.0 {
        let w = timings.worlds;
        outln!(
            "  terrain tiles: {} built in {:.2} s ({:.1} % of the runs' {:.1} s), {} reused",
            w.built,
            w.build_s,
            100.0 * w.build_s / timings.run_s,
            timings.run_s,
            w.reused
        );
        let shares: Vec<String> = timings
            .by_controller
            .iter()
            .map(|(name, (runs, s))| format!("{name} {:.1} % ({runs} runs, {s:.1} s)", 100.0 * s / timings.run_s))
            .collect();
        outln!("  run time by controller: {}", shares.join(", "));
    }
    if summary.interrupted {
        return Err(CliError::run_failed(anyhow!(
            "interrupted: {} of {} runs of this shard are in {}; rerun with --resume to finish",
            summary.already_done + summary.ran,
            summary.shard_runs,
            out.display()
        )));
    }
    let records = &summary.records;
    let mut report = report::build(sweep, &fingerprint, records, summary.shard_runs);
    out!(
        "{}",
        report::render(&report, &sweep_path.display().to_string(), MAX_FAILURES_PRINTED)
    );
    if shard != Shard::ALL {
        outln!(
            "\n(the report covers shard {shard} only, so its thresholds do not set the exit code: merge the shards, then \
             `gradbed stress SWEEP --out MERGED --resume` reports on and gates the whole sweep)"
        );
    }
    let summary_path = results::beside(&out, ".summary.json");
    let mut outputs = vec![out.as_path(), summary_path.as_path()];
    outputs.extend(args.junit.as_deref());
    outputs.extend(args.record_failures.as_deref());
    report.provenance = Some(crate::provenance::Provenance::new(
        std::iter::once(&sweep_path),
        crate::provenance::Provenance::command_line(),
        outputs,
    ));
    std::fs::File::create(&summary_path)
        .map_err(anyhow::Error::from)
        .and_then(|mut f| {
            serde_json::to_writer_pretty(&mut f, &report)?;
            writeln!(f)?;
            Ok(())
        })
        .with_context(|| format!("cannot write {}", summary_path.display()))
        .map_err(CliError::bad_input)?;
    outln!("\n  summary  {}", summary_path.display());
    if let Some(path) = &args.junit {
        crate::junit::write(
            &crate::junit::sweep_report(&report, &sweep_path.display().to_string()),
            path,
        )
        .with_context(|| format!("cannot write the JUnit file {}", path.display()))
        .map_err(CliError::bad_input)?;
        outln!("  junit    {}", path.display());
    }
    if !args.no_plots {
        match crate::stress::plot::write(sweep, records, &out) {
            Ok(paths) => {
                for p in paths {
                    outln!("  plot     {}", p.display());
                }
            }
            Err(e @ crate::stress::plot::PlotError::NoFont(_)) => eprintln!("gradbed stress: warning: no plots: {e}"),
            Err(e) => return Err(CliError::bad_input(e)),
        }
    }
    if let Some(dir) = &args.record_failures {
        let provenance =
            serde_json::to_value(&report.provenance).map_err(|e| CliError::bad_input(anyhow::Error::new(e)))?;
        record_failures(
            &prepared,
            &report.failures,
            dir,
            args.max_recordings,
            &sweep_path,
            &provenance,
        )?;
    }
    if shard == Shard::ALL && !report.thresholds_pass() {
        let breached: Vec<&str> = report
            .thresholds
            .iter()
            .filter(|t| !t.pass)
            .map(|t| t.name.as_str())
            .collect();
        return Err(CliError::run_failed(anyhow!(
            "{} of {} thresholds breached: {}",
            breached.len(),
            report.thresholds.len(),
            breached.join("; ")
        )));
    }
    Ok(())
}

/// `--record-failures`: runs each of the first `max` `failures` again with a
/// recorder, into `dir/run-<index>.rrd`; warns where a replay's RMS error differs from
/// the sweep's (the run would not be deterministic).
fn record_failures(
    prepared: &PreparedSweep,
    failures: &[report::Failure],
    dir: &std::path::Path,
    max: usize,
    sweep_path: &std::path::Path,
    provenance: &serde_json::Value,
) -> Result<(), CliError> {
    let mut recorded = 0;
    for failure in failures.iter().take(max) {
        let case = prepared.sweep.case(failure.index);
        let (exp, mut controller) = prepared.build(&case).map_err(CliError::bad_input)?;
        let path = dir.join(format!("run-{}.rrd", failure.index));
        let args = super::record::RecordArgs {
            record: Some(path.clone()),
            pose_rate_hz: super::record::RecordArgs::default_pose_rate_hz(),
            ..Default::default()
        };
        let name = format!("{} run {}", sweep_path.display(), failure.index);
        let mut sinks = crate::record::Tee::new();
        if let Some(recorder) = super::record::open(&args, None, &name, Some(provenance))? {
            sinks.push_boxed(recorder);
        }
        let outcome = exp
            .run_with(controller.as_mut(), &mut sinks)
            .map_err(CliError::bad_input)?;
        if outcome.summary.interrupted {
            return Err(CliError::run_failed(anyhow!(
                "interrupted while recording the failed runs: {recorded} recorded in {}",
                dir.display()
            )));
        }
        let (was, now) = (failure.rms_error_kmh, outcome.summary.metrics.rms_error_kmh);
        if was.map(f64::to_bits) != now.map(f64::to_bits) {
            eprintln!(
                "gradbed stress: warning: run {}'s replay has RMS error {now:?} km/h, the sweep's {was:?} km/h",
                failure.index
            );
        }
        recorded += 1;
    }
    if recorded > 0 {
        outln!(
            "  recorded {recorded} of {} failed runs in {} (run-<INDEX>.rrd)",
            failures.len(),
            dir.display()
        );
    }
    Ok(())
}

/// `--list`: the shard's runs as JSON lines, nothing run.
fn list(sweep: &Sweep, shard: Shard) -> Result<(), CliError> {
    let mut stdout = std::io::stdout().lock();
    for index in (0..sweep.runs()).filter(|&i| shard.contains(i)) {
        let case = sweep.case(index);
        let line = serde_json::json!({
            "index": case.index,
            "sample": case.sample,
            "seed": case.seed,
            "params": case.params,
        });
        match writeln!(stdout, "{line}") {
            Ok(()) => {}
            // A closed pipe (`| head`) ends the listing.
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
            Err(e) => {
                return Err(CliError::bad_input(anyhow!(
                    "cannot write the listing to standard output: {e}"
                )))
            }
        }
    }
    match stdout.flush() {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(CliError::bad_input(anyhow!(
            "cannot write the listing to standard output: {e}"
        ))),
        _ => Ok(()),
    }
}

pub(super) fn merge(args: MergeArgs) -> Result<(), CliError> {
    if args.out.exists() {
        return Err(CliError::bad_input(anyhow!(
            "{} already exists: merge writes a new file",
            args.out.display()
        )));
    }
    let (records, torn) = results::merge(&args.shards).map_err(CliError::bad_input)?;
    let text = results::canonical(records.values());
    let tmp = results::beside(&args.out, ".jsonl.partial");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, &args.out))
        .with_context(|| format!("cannot write {}", args.out.display()))
        .map_err(CliError::bad_input)?;
    for (path, bytes) in args.shards.iter().zip(torn) {
        if bytes > 0 {
            outln!("  {}: dropped a torn last line ({bytes} bytes)", path.display());
        }
    }
    outln!(
        "gradbed merge: {} runs from {} files -> {} (sorted by run index)",
        records.len(),
        args.shards.len(),
        args.out.display()
    );
    Ok(())
}
