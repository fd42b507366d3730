//! `gradbed compare`: every controller x the paper's three scenarios x {flat,
//! undulating}, with the paper's published numbers beside gradbed's.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use serde::Serialize;

use super::record::{RecordingsDir, RunRecordings};
use super::{CliError, Context};
use crate::experiment::RunSummary;
use crate::metrics::{Metrics, CHATTER_REVERSALS_PER_MIN};
use crate::record::Tee;

/// Flags of `gradbed compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Vehicle: a NAME in vehicles/ or a PATH.
    #[arg(long, default_value = "e2o")]
    pub vehicle: String,
    /// Seed of all sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write `{"rows": [...]}` of run summaries here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the tables as Markdown here (docs/results.md is made this way).
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Record every run into this directory (one .rrd per run).
    #[arg(long = "record-dir", conflicts_with_all = ["record", "cycles"])]
    pub record_dir: Option<PathBuf>,
    /// Record every run into this one .rrd, each under its own root
    /// `/runs/<scenario>/<terrain>/<controller>`, with a blueprint that overlays the
    /// controllers of each scenario and terrain (docs/recordings.md, "Comparisons").
    #[arg(long, value_name = "PATH", conflicts_with = "cycles")]
    pub record: Option<PathBuf>,
    /// Compare these controllers only (repeatable): registered names,
    /// `exec:CMD ARGS...` or `fmu:PATH.fmu`; default: every registered controller.
    #[arg(long = "controller", value_name = "NAME")]
    pub controllers: Vec<String>,
    /// Every controller on every shipped drive cycle each shipped vehicle can follow,
    /// flat road (docs/cycles.md), instead of the paper's scenarios.
    #[arg(long)]
    pub cycles: bool,
    /// Compare on these of the paper's scenarios only (repeatable): `set-point`,
    /// `rising`, `stop-and-go`; default: all three.
    #[arg(long = "scenario", value_name = "NAME", value_parser = clap::builder::PossibleValuesParser::new(SCENARIOS), conflicts_with = "cycles")]
    pub scenarios: Vec<String>,
    /// Compare on these of the paper's terrains only (repeatable): `flat`,
    /// `undulating`; default: both.
    #[arg(long = "terrain", value_name = "NAME", value_parser = clap::builder::PossibleValuesParser::new(TERRAINS.map(|t| t.0)), conflicts_with = "cycles")]
    pub terrains: Vec<String>,
    /// Control rate, Hz (as `run --control-rate`).
    #[arg(long = "control-rate", default_value_t = crate::closed_loop::DEFAULT_CONTROL_RATE_HZ, value_parser = super::f64_in(crate::closed_loop::CONTROL_RATE_RANGE_HZ.0, crate::closed_loop::CONTROL_RATE_RANGE_HZ.1), conflicts_with = "cycles")]
    pub control_rate_hz: f64,
    /// Physics rate, Hz (as `run --physics-rate`).
    #[arg(long = "physics-rate", default_value_t = crate::sim::DEFAULT_PHYSICS_RATE_HZ, value_parser = super::f64_in(crate::experiment::PHYSICS_RATE_RANGE_HZ.0, crate::experiment::PHYSICS_RATE_RANGE_HZ.1), conflicts_with = "cycles")]
    pub physics_rate_hz: f64,
    /// Worker threads (as `stress --jobs`; default 1). The rows, tables and files do
    /// not depend on it; recordings (`--record`, `--record-dir`) are written one run
    /// at a time.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024), conflicts_with = "cycles")]
    pub jobs: u32,
    /// Seconds an `exec:` controller has to answer each step.
    #[arg(long = "controller-timeout", value_name = "SECONDS", default_value_t = crate::control::external::DEFAULT_STEP_TIMEOUT_S, value_parser = super::f64_in(0.001, 3600.0))]
    pub controller_timeout_s: f64,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub verdicts: super::JunitArgs,
}

/// Which of the paper's runs `compare` makes, and how.
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// Scenarios, a subset of [`SCENARIOS`] in its order.
    pub scenarios: Vec<&'static str>,
    /// Terrains, a subset of [`TERRAINS`]' names in its order.
    pub terrains: Vec<&'static str>,
    /// Control rate, Hz.
    pub control_rate_hz: f64,
    /// Physics rate, Hz.
    pub physics_rate_hz: f64,
    /// Worker threads for runs that are not recorded.
    pub jobs: usize,
    /// The files the comparison writes (its JSON, Markdown, JUnit, recordings), for the
    /// provenance its recordings store.
    pub outputs: Vec<std::path::PathBuf>,
}

impl Default for CompareOptions {
    /// The paper's scenarios and terrains at the default rates, one thread.
    fn default() -> Self {
        Self {
            scenarios: SCENARIOS.to_vec(),
            terrains: TERRAINS.iter().map(|t| t.0).collect(),
            control_rate_hz: crate::closed_loop::DEFAULT_CONTROL_RATE_HZ,
            physics_rate_hz: crate::sim::DEFAULT_PHYSICS_RATE_HZ,
            jobs: 1,
            outputs: Vec::new(),
        }
    }
}

impl CompareArgs {
    /// The files this comparison writes: its JSON, Markdown, JUnit and recordings.
    fn outputs(&self) -> Vec<std::path::PathBuf> {
        [
            &self.json,
            &self.markdown,
            &self.verdicts.junit,
            &self.record,
            &self.record_dir,
        ]
        .into_iter()
        .flatten()
        .cloned()
        .collect()
    }
}

impl CompareOptions {
    /// From `compare`'s flags: the named scenarios and terrains (all when none), in
    /// the paper's order.
    fn from_args(args: &CompareArgs) -> Self {
        let pick = |all: Vec<&'static str>, named: &[String]| -> Vec<&'static str> {
            all.into_iter()
                .filter(|n| named.is_empty() || named.iter().any(|m| m == n))
                .collect()
        };
        Self {
            scenarios: pick(SCENARIOS.to_vec(), &args.scenarios),
            terrains: pick(TERRAINS.iter().map(|t| t.0).collect(), &args.terrains),
            control_rate_hz: args.control_rate_hz,
            physics_rate_hz: args.physics_rate_hz,
            jobs: args.jobs as usize,
            outputs: args.outputs(),
        }
    }
}

/// The scenarios and terrains the paper reports, in its order.
pub const SCENARIOS: [&str; 3] = ["set-point", "rising", "stop-and-go"];
/// The paper's terrains: gradbed's names and the paper's.
pub const TERRAINS: [(&str, &str); 2] = [("flat", "flat"), ("undulating", "gradient")];

/// A published number of the paper: (table, scenario, terrain, PID, GA-SDC).
type Published = (&'static str, &'static str, &'static str, f64, f64);

/// The paper's Tables (paper-notes, "Published numbers").
pub const PAPER: [Published; 12] = [
    ("rise", "set-point", "flat", 10.07, 1.81),
    ("rise", "set-point", "undulating", 13.60, 2.05),
    ("rms", "rising", "flat", 0.0635, 0.0295),
    ("rms", "rising", "undulating", 0.1201, 0.0390),
    ("rms", "stop-and-go", "flat", 0.0904, 0.0467),
    ("rms", "stop-and-go", "undulating", 0.2050, 0.0708),
    ("ss", "set-point", "flat", 0.5091, 0.3853),
    ("ss", "set-point", "undulating", 2.2026, 0.3935),
    ("ss", "rising", "flat", 0.8994, 0.3931),
    ("ss", "rising", "undulating", 2.3945, 0.3991),
    ("ss", "stop-and-go", "flat", 1.0199, 0.2127),
    ("ss", "stop-and-go", "undulating", 1.7345, 0.2024),
];

#[derive(Serialize)]
struct Rows<'a> {
    rows: &'a [RunSummary],
    provenance: crate::provenance::Provenance,
}

fn metric(m: &Metrics, table: &str) -> Option<f64> {
    match table {
        "rise" => m.rise_time_s,
        "rms" => m.rms_error_kmh,
        _ => m.steady_state_error_kmh,
    }
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or("n/a".into(), |x| format!("{x:.digits$}"))
}

/// Runs the comparison (every controller of `ctx`'s registry on the paper's scenarios
/// and terrains) and renders it as Markdown; records each run into `recordings` when
/// given (its key: scenario, terrain, controller), finishing them at the end.
pub fn compare_runs(
    ctx: &Context,
    vehicle: &str,
    seed: u64,
    recordings: Option<&mut dyn RunRecordings>,
) -> Result<(Vec<RunSummary>, String), CliError> {
    let names: Vec<String> = ctx.registry.names().into_iter().map(String::from).collect();
    compare_controllers(ctx, &names, vehicle, seed, recordings)
}

/// [`compare_runs`] of `controllers` (registered names, `exec:CMD ARGS...` or `fmu:PATH.fmu`).
pub fn compare_controllers(
    ctx: &Context,
    controllers: &[String],
    vehicle: &str,
    seed: u64,
    recordings: Option<&mut dyn RunRecordings>,
) -> Result<(Vec<RunSummary>, String), CliError> {
    let compared = compare_with(ctx, controllers, vehicle, seed, &CompareOptions::default(), recordings)?;
    Ok((compared.rows, compared.markdown))
}

/// What [`compare_with`] ran: the rows, their Markdown, and the files the runs read (the
/// vehicle, terrains, scenarios and the controllers' settings), for the provenance.
#[derive(Debug)]
pub struct Compared {
    /// One summary per run, in the paper's order.
    pub rows: Vec<RunSummary>,
    /// The tables.
    pub markdown: String,
    /// The input files, in the order the runs read them (repeats included).
    pub inputs: Vec<std::path::PathBuf>,
}

/// [`compare_controllers`] on `opts`' scenarios and terrains, at its rates, on its
/// threads (the rows in the same order whatever the thread count).
pub fn compare_with(
    ctx: &Context,
    controllers: &[String],
    vehicle: &str,
    seed: u64,
    opts: &CompareOptions,
    mut recordings: Option<&mut dyn RunRecordings>,
) -> Result<Compared, CliError> {
    // Every (terrain, scenario) experiment and each controller's settings for it, in the
    // paper's order: what the runs read is known before they start.
    let mut runs = Vec::new();
    let mut inputs = Vec::new();
    for &terrain in &opts.terrains {
        for &scenario in &opts.scenarios {
            let exp = ctx
                .experiment()
                .vehicle(vehicle)
                .terrain(terrain)
                .scenario(scenario)
                .seed(seed)
                .control_rate_hz(opts.control_rate_hz)
                .physics_rate_hz(opts.physics_rate_hz)
                .build()
                .map_err(CliError::bad_input)?;
            inputs.extend(exp.input_files().iter().cloned());
            let exp = std::sync::Arc::new(exp);
            for kind in controllers {
                let prepared = ctx
                    .registry
                    .prepare(kind, &exp.settings_context())
                    .map_err(CliError::bad_input)?;
                inputs.extend(prepared.settings_files().iter().cloned());
                runs.push((terrain, scenario, kind.as_str(), exp.clone(), prepared));
            }
        }
    }
    if let Some(recordings) = recordings.as_deref_mut() {
        let provenance = crate::provenance::Provenance::new(
            &inputs,
            crate::provenance::Provenance::command_line(),
            opts.outputs.iter().map(std::path::PathBuf::as_path),
        );
        recordings
            .set_provenance(serde_json::to_value(&provenance).map_err(|e| CliError::bad_input(anyhow::Error::new(e)))?);
    }
    let run_one = |exp: &crate::experiment::Experiment,
                   prepared: &crate::control::PreparedController,
                   sinks: &mut Tee|
     -> Result<RunSummary, CliError> {
        let mut controller = prepared.build(exp.model());
        let outcome = exp.run_with(controller.as_mut(), sinks).map_err(CliError::bad_input)?;
        Ok(outcome.summary)
    };
    let rows: Vec<RunSummary> = match recordings.as_deref_mut() {
        None if opts.jobs > 1 => {
            use rayon::prelude::*;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(opts.jobs)
                .build()
                .map_err(|e| CliError::bad_input(anyhow::Error::new(e)))?;
            pool.install(|| {
                runs.par_iter()
                    .map(|(_, _, _, exp, prepared)| run_one(exp, prepared, &mut Tee::new()))
                    .collect::<Result<Vec<_>, _>>()
            })?
        }
        None => runs
            .iter()
            .map(|(_, _, _, exp, prepared)| run_one(exp, prepared, &mut Tee::new()))
            .collect::<Result<Vec<_>, _>>()?,
        Some(recordings) => {
            let mut rows = Vec::with_capacity(runs.len());
            for (terrain, scenario, kind, exp, prepared) in &runs {
                let mut sinks = Tee::new();
                let name = format!("{scenario} {terrain} {kind} seed {seed}");
                sinks.push_boxed(recordings.open_run(&[scenario, terrain, kind], &name)?);
                rows.push(run_one(exp, prepared, &mut sinks)?);
            }
            rows
        }
    };
    if let Some(recordings) = recordings {
        recordings.finish()?;
    }
    let find = |c: &str, s: &str, t: &str| {
        rows.iter()
            .find(|r| r.controller == c && r.scenario == s && r.terrain == t)
    };
    let mut md = String::new();
    let _ = writeln!(md, "# gradbed results: the paper's Tables, reproduced\n");
    let _ = writeln!(
        md,
        "Generated by `cargo run --release -- compare --markdown docs/results.md` (vehicle `{vehicle}`, seed {seed}). \
         gradbed's metrics are defined in `docs/metrics.md`; the paper's RMS and steady-state numbers cannot share one \
         window (paper-notes item 8), so gradbed's RMS is over the whole run and its steady state over the reference's \
         holds. \"gradient\" is gradbed's `undulating` road.\n"
    );
    for (table, title, unit, digits) in [
        ("rise", "Rise time, 10 % to 90 % (set-point)", "s", 2),
        ("rms", "RMS speed error, whole run", "km/h", 4),
        ("ss", "Steady-state error", "km/h", 4),
    ] {
        let _ = writeln!(md, "## {title} ({unit})\n");
        let _ = writeln!(
            md,
            "| profile | terrain | paper PID | paper GA-SDC | paper PID/GA-SDC | PID | GA-SDC | PID/GA-SDC | PID-ff | MPC |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
        for &(t, s, terrain, paper_pid, paper_ga) in PAPER
            .iter()
            .filter(|p| p.0 == table && opts.scenarios.contains(&p.1) && opts.terrains.contains(&p.2))
        {
            debug_assert_eq!(t, table);
            let paper_terrain = TERRAINS.iter().find(|(g, _)| *g == terrain).map_or(terrain, |(_, p)| p);
            let v = |c| find(c, s, terrain).and_then(|r| metric(&r.metrics, table));
            let (pid, ga) = (v("pid"), v("ga-sdc"));
            let ratio = pid.zip(ga).map(|(p, g)| p / g);
            let _ = writeln!(
                md,
                "| {s} | {paper_terrain} | {paper_pid} | {paper_ga} | {:.2} | {} | {} | {} | {} | {} |",
                paper_pid / paper_ga,
                cell(pid, digits),
                cell(ga, digits),
                cell(ratio, 2),
                cell(v("pid-ff"), digits),
                cell(v("mpc"), digits),
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "## Every metric of every run\n");
    // Every metric's column (crate::metrics::METRICS).
    let first = ["controller", "scenario", "terrain"];
    let (header, separator) = crate::metrics::compare_header(&first);
    let _ = writeln!(md, "{header}");
    let _ = writeln!(md, "{separator}");
    for r in &rows {
        let first = [r.controller.as_str(), r.scenario.as_str(), r.terrain.as_str()];
        let _ = writeln!(md, "{}", crate::metrics::compare_cells(&first, &r.metrics));
    }
    let _ = writeln!(
        md,
        "\nA rate above {:.0} reversals a minute (one switch every {:.0} s) is marked `chatter`: no car is driven so \
         (docs/metrics.md, Drivability).",
        CHATTER_REVERSALS_PER_MIN,
        60.0 / CHATTER_REVERSALS_PER_MIN
    );
    let median = |c: &str| {
        let mut v: Vec<f64> = rows
            .iter()
            .filter(|r| r.controller == c)
            .filter_map(|r| r.metrics.control_step_ns_median)
            .collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    };
    if let (Some(ga), Some(mpc)) = (median("ga-sdc"), median("mpc")) {
        let _ = writeln!(
            md,
            "\nCompute per control step (median over the runs' medians; wall-clock, machine dependent): GA-SDC {ga:.0} ns, \
             MPC {mpc:.0} ns, MPC / GA-SDC = {:.0}.",
            mpc / ga
        );
    }
    Ok(Compared {
        rows,
        markdown: md,
        inputs,
    })
}

/// The recordings in `boxed`, borrowed (an `Option` does not coerce its content's
/// lifetime by itself).
fn reborrow(boxed: &mut Option<Box<dyn RunRecordings>>) -> Option<&mut dyn RunRecordings> {
    match boxed {
        Some(b) => Some(&mut **b),
        None => None,
    }
}

pub(super) fn compare(args: CompareArgs, ctx: &Context) -> Result<(), CliError> {
    let mut recordings: Option<Box<dyn RunRecordings>> = None;
    if let Some(dir) = &args.record_dir {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create {}", dir.display()))
            .map_err(CliError::bad_input)?;
        recordings = Some(Box::new(RecordingsDir {
            dir: dir.clone(),
            seed: args.seed,
            pose_rate_hz: super::record::RecordArgs::default_pose_rate_hz(),
            provenance: None,
        }));
    }
    if let Some(path) = &args.record {
        let name = format!("gradbed compare: {} seed {}", args.vehicle, args.seed);
        recordings = Some(super::record::open_runs_file(
            path,
            &name,
            super::record::RecordArgs::default_pose_rate_hz(),
        )?);
    }
    // The files the runs read, for the provenance (a cycle comparison names none yet).
    let mut inputs = Vec::new();
    let (rows, md) = if args.cycles {
        let controllers: Vec<String> = if args.controllers.is_empty() {
            ctx.registry.names().into_iter().map(String::from).collect()
        } else {
            args.controllers.clone()
        };
        super::cycles::compare_cycles(ctx, &controllers, args.seed)?
    } else {
        let controllers: Vec<String> = if args.controllers.is_empty() {
            ctx.registry.names().into_iter().map(String::from).collect()
        } else {
            args.controllers.clone()
        };
        let compared = compare_with(
            ctx,
            &controllers,
            &args.vehicle,
            args.seed,
            &CompareOptions::from_args(&args),
            reborrow(&mut recordings),
        )?;
        inputs = compared.inputs;
        (compared.rows, compared.markdown)
    };
    if let Some(path) = &args.record {
        // Standard output is the Markdown (`compare > results.md`).
        eprintln!("gradbed compare: recording {}", path.display());
    }
    out!("{md}");
    if let Some(path) = &args.json {
        let outputs = args.outputs();
        let provenance = crate::provenance::Provenance::new(
            &inputs,
            crate::provenance::Provenance::command_line(),
            outputs.iter().map(std::path::PathBuf::as_path),
        );
        let text = serde_json::to_string_pretty(&Rows {
            rows: &rows,
            provenance,
        })
        .map_err(|e| CliError::bad_input(anyhow::Error::new(e)))?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("cannot write {}", path.display()))
            .map_err(CliError::bad_input)?;
    }
    if let Some(path) = &args.markdown {
        std::fs::write(path, &md)
            .with_context(|| format!("cannot write {}", path.display()))
            .map_err(CliError::bad_input)?;
    }
    let limits = args.verdicts.limits();
    let cases = rows
        .iter()
        .map(|r| {
            let replay = format!(
                "gradbed run --vehicle {} --controller '{}' --scenario {} --terrain {} --seed {}",
                r.vehicle, r.controller, r.scenario, r.terrain, r.seed
            );
            crate::junit::run_case(r, &limits, &replay)
        })
        .collect();
    args.verdicts.finish("gradbed compare", cases)?;
    match rows.iter().find_map(|r| r.error.as_ref().map(|e| (r, e))) {
        Some((r, e)) => Err(CliError::run_failed(anyhow::anyhow!(
            "{} / {} / {}: {e}",
            r.controller,
            r.scenario,
            r.terrain
        ))),
        None => Ok(()),
    }
}
