//! The command line: raw flags (clap) become checked settings, then a command runs.
//!
//! Exit codes: 0 success, 1 the run failed (a physics failure), 2 bad input (flags,
//! data files, unwritable output).

pub mod compare;
mod drive;
pub mod record;
pub mod run;
pub mod stress;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

pub use drive::{BenchArgs, DriveArgs};

/// Exit code for a run that failed in the physics.
pub const EXIT_RUN_FAILED: u8 = 1;
/// Exit code for bad input.
pub const EXIT_BAD_INPUT: u8 = 2;

/// gradbed: judge longitudinal speed controllers on hills.
#[derive(Debug, Parser)]
#[command(name = "gradbed", version, about, long_about = None)]
pub struct Cli {
    /// What to do (default: `run` with its defaults).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Closed loop: a controller drives a scenario on a terrain; prints the metrics.
    Run(run::RunArgs),
    /// Open-loop drive at a fixed pedal and brake; prints a summary, optionally a trace CSV.
    Drive(DriveArgs),
    /// Every controller on the paper's scenarios and terrains, beside the paper's Tables.
    Compare(compare::CompareArgs),
    /// Tunes the PID baseline on the flat set-point scenario; writes controllers/pid-VEHICLE.toml.
    Tune(run::TuneArgs),
    /// Measures the simulator's real-time factor on an open-loop drive.
    Bench(BenchArgs),
    /// A sweep of closed-loop runs (stress/*.toml): parallel, resumable, shardable;
    /// prints the report, writes plots, exits 1 when a threshold is breached.
    Stress(stress::StressArgs),
    /// Merges a sweep's shard result files into one, sorted by run index.
    Merge(stress::MergeArgs),
}

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    /// Process exit code.
    pub code: u8,
    /// The error, printed with `{:#}`.
    pub error: anyhow::Error,
}

impl CliError {
    /// Bad input (exit 2).
    pub fn bad_input(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: EXIT_BAD_INPUT,
            error: error.into(),
        }
    }

    /// A failed run (exit 1).
    pub fn run_failed(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: EXIT_RUN_FAILED,
            error: error.into(),
        }
    }
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    // Ctrl-C stops the run at its next control step, so recordings are finished.
    let _ = ctrlc::set_handler(|| crate::drive::INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));
    match cli.command.unwrap_or_else(|| Command::Run(run::RunArgs::default())) {
        Command::Run(args) => run::run(args),
        Command::Tune(args) => run::tune(args),
        Command::Compare(args) => compare::compare(args),
        Command::Drive(args) => drive::drive(args),
        Command::Bench(args) => drive::bench(args),
        Command::Stress(args) => stress::stress(args),
        Command::Merge(args) => stress::merge(args),
    }
}

/// A clap value parser for an f64 in `[lo, hi]`.
pub(crate) fn f64_in(lo: f64, hi: f64) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number"))?;
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(format!("{v} is outside the allowed range [{lo}, {hi}]"))
        }
    }
}

/// Where a named vehicle or terrain is looked up.
pub(crate) fn data_path(what: &'static str, sub: &str, name: &str) -> Result<PathBuf, CliError> {
    crate::config::resolve(what, &crate::config::data_dir().join(sub), name).map_err(CliError::bad_input)
}
