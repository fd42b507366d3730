//! `gradbed stress` and `gradbed merge`: sweeps of closed-loop runs, and combining the
//! result files of a sweep's shards.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use clap::Args;

use super::run::{run_case, ControllerKind, ControllerSettings, RunInputs};
use super::{data_path, CliError};
use crate::control::model::LongitudinalModel;
use crate::plan::Scenario;
use crate::stress::execute::{execute, CaseOutcome, ExecError, ExecOptions, Shard};
use crate::stress::{report, results, AxisName, Case, RoadKind, Sweep};
use crate::terrain::Terrain;
use crate::vehicle::VehicleParams;

/// The sweep `gradbed stress` runs without one named.
pub const DEFAULT_SWEEP: &str = "stress/default.toml";

/// Failed runs the printed report lists (all are in the summary JSON).
pub const MAX_FAILURES_PRINTED: usize = 20;

/// Flags of `gradbed stress`.
#[derive(Debug, Args, Clone)]
pub struct StressArgs {
    /// The sweep file (default: stress/default.toml).
    pub sweep: Option<PathBuf>,
    /// Result file (JSONL, one line per finished run); plots and the summary JSON go
    /// beside it.
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
    /// Check the sweep and print its runs (index, draw, seed, parameters; one JSON line
    /// each, of this shard) without running them.
    #[arg(long, conflicts_with_all = ["resume", "jobs", "no_plots"])]
    pub list: bool,
    /// Worker threads (default: the machine's cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub jobs: Option<u32>,
    /// Continue an existing result file: run exactly the runs it lacks. On a complete
    /// file (e.g. after `gradbed merge`) this runs nothing and only reports.
    #[arg(long)]
    pub resume: bool,
    /// Run only shard K of N (runs whose index is K-1 modulo N).
    #[arg(long, value_parser = clap::value_parser!(Shard))]
    pub shard: Option<Shard>,
    /// Write no plots.
    #[arg(long = "no-plots")]
    pub no_plots: bool,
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

/// A sweep with every file it names loaded and checked.
pub struct PreparedSweep {
    /// The sweep.
    pub sweep: Sweep,
    /// Vehicles by NAME: (file stem, path, parameters).
    vehicles: BTreeMap<String, (String, PathBuf, VehicleParams)>,
    /// Scenarios by NAME.
    scenarios: BTreeMap<String, Scenario>,
    /// Controller settings by (controller name, vehicle file stem), loaded once.
    controllers: BTreeMap<(String, String), ControllerSettings>,
    /// The data files the runs read, for the fingerprint.
    data_files: Vec<(String, Vec<u8>)>,
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, CliError> {
    std::fs::read(path)
        .with_context(|| format!("cannot read {}", path.display()))
        .map_err(CliError::bad_input)
}

impl PreparedSweep {
    /// Loads the sweep and every vehicle, scenario and controller file it names, so a
    /// bad name or file is reported before any run starts. `known_controllers` are
    /// the controller names the sweep may use (and uses all of when it names none).
    pub fn load(path: &Path, known_controllers: &[&str]) -> Result<Self, CliError> {
        let sweep = Sweep::load(path, known_controllers).map_err(CliError::bad_input)?;
        // Errors in a file the sweep names say which key of the sweep named it.
        let at = |axis: &str, i: usize, name: &str| {
            let key = format!("{}: key `axes.{axis}[{i}]` = \"{name}\"", path.display());
            move |e: CliError| CliError {
                code: e.code,
                error: e.error.context(key.clone()),
            }
        };
        let mut data_files = Vec::new();
        let mut vehicles = BTreeMap::new();
        for (i, name) in sweep.names(AxisName::VEHICLE).into_iter().enumerate() {
            let ctx = at("vehicle", i, &name);
            let p = data_path("vehicle", "vehicles", &name).map_err(&ctx)?;
            let v = VehicleParams::load(&p).map_err(CliError::bad_input).map_err(&ctx)?;
            let stem = super::run::stem(&p);
            data_files.push((format!("vehicle {name}"), read_bytes(&p)?));
            vehicles.insert(name, (stem, p, v));
        }
        let mut scenarios = BTreeMap::new();
        for (i, name) in sweep.names(AxisName::SCENARIO).into_iter().enumerate() {
            let ctx = at("scenario", i, &name);
            let p = data_path("scenario", "scenarios", &name).map_err(&ctx)?;
            let s = Scenario::load(&p).map_err(CliError::bad_input).map_err(&ctx)?;
            data_files.push((format!("scenario {name}"), read_bytes(&p)?));
            scenarios.insert(name, s);
        }
        // Every controller's settings for every vehicle, loaded once (PID gains exist,
        // files parse); runs build their controllers from these.
        let mut controllers = BTreeMap::new();
        for (i, c) in sweep.names(AxisName::CONTROLLER).into_iter().enumerate() {
            let in_sweep = at("controller", i, &c);
            let kind = ControllerKind::from_name(&c).ok_or_else(|| {
                CliError::bad_input(anyhow!(
                    "{}: unknown controller `{c}`; known: {}",
                    path.display(),
                    known_controllers.join(", ")
                ))
            })?;
            for (stem, _, _) in vehicles.values() {
                let settings = ControllerSettings::load(kind, stem).map_err(&in_sweep)?;
                let file = ControllerSettings::path(kind, stem);
                data_files.push((format!("controller {c} {stem}"), read_bytes(&file)?));
                controllers.insert((c.clone(), stem.clone()), settings);
            }
        }
        data_files.sort();
        data_files.dedup();
        Ok(Self {
            sweep,
            vehicles,
            scenarios,
            controllers,
            data_files,
        })
    }

    /// The sweep's fingerprint (results of another sweep or of changed files differ).
    pub fn fingerprint(&self) -> String {
        self.sweep.fingerprint(&self.data_files)
    }

    /// The inputs and controller of a case: the plant with the case's road, friction,
    /// sensor noise and actuator delay; the controller's model with its mass and
    /// rolling-resistance errors.
    pub fn build(&self, case: &Case) -> Result<(RunInputs, Box<dyn crate::control::Controller>), CliError> {
        let p = &case.params;
        let (stem, path, nominal) = self
            .vehicles
            .get(&p.vehicle)
            .ok_or_else(|| CliError::bad_input(anyhow!("vehicle `{}` is not in the sweep", p.vehicle)))?;
        let mut vehicle = nominal.clone();
        vehicle.actuators.pedal.dead_time_s += p.actuator_delay_s;
        vehicle.actuators.brake.dead_time_s += p.actuator_delay_s;
        vehicle.sensors.noise_scale *= p.noise_scale;
        let mut model = LongitudinalModel::from_vehicle(nominal);
        model.mass_kg *= 1.0 + p.mass_error_pct / 100.0;
        model.rolling_resistance *= 1.0 + p.rolling_resistance_error_pct / 100.0;
        let slope = p.grade_amplitude_pct / 100.0;
        let mut terrain = match p.road {
            RoadKind::Sine => Terrain::sine_road(slope, p.wavelength_m),
            RoadKind::Fractal => Terrain::fractal_road(case.seed, slope, p.wavelength_m),
        };
        terrain.cell_size_m = self.sweep.cell_size_m;
        terrain.surface.friction_scale = p.friction_scale;
        if p.friction_scale != 1.0 {
            terrain.surface.name = format!("friction {}", p.friction_scale);
        }
        let mut scenario = self
            .scenarios
            .get(&p.scenario)
            .cloned()
            .ok_or_else(|| CliError::bad_input(anyhow!("scenario `{}` is not in the sweep", p.scenario)))?;
        if let Some(rate) = p.planner_rate_hz {
            scenario.planner_rate_hz = rate;
        }
        let controller = self
            .controllers
            .get(&(p.controller.clone(), stem.clone()))
            .ok_or_else(|| CliError::bad_input(anyhow!("controller `{}` is not in the sweep", p.controller)))?
            .build(model);
        Ok((
            RunInputs {
                vehicle_name: stem.clone(),
                vehicle_path: path.clone(),
                vehicle,
                terrain,
                scenario,
            },
            controller,
        ))
    }

    /// Runs a case with no trace or recording.
    pub fn run(&self, case: &Case) -> CaseOutcome {
        let (inputs, mut controller) = match self.build(case) {
            Ok(x) => x,
            Err(e) => {
                return CaseOutcome::Done {
                    metrics: Default::default(),
                    error: Some(format!("{:#}", e.error)),
                    sim_time_s: 0.0,
                }
            }
        };
        match run_case(
            &inputs,
            controller.as_mut(),
            case.seed,
            self.sweep.control_rate_hz,
            None,
            None,
        ) {
            Ok(s) if s.interrupted => CaseOutcome::Interrupted,
            Ok(s) => CaseOutcome::Done {
                metrics: Box::new(s.metrics),
                error: s.error,
                sim_time_s: s.sim_time_s,
            },
            Err(e) => CaseOutcome::Done {
                metrics: Default::default(),
                error: Some(format!("{:#}", e.error)),
                sim_time_s: 0.0,
            },
        }
    }
}

pub(super) fn stress(args: StressArgs) -> Result<(), CliError> {
    let sweep_path = args
        .sweep
        .clone()
        .unwrap_or_else(|| crate::config::data_dir().join(DEFAULT_SWEEP));
    let prepared = PreparedSweep::load(&sweep_path, &ControllerKind::ALL.map(ControllerKind::name))?;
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
    println!(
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
        interrupt: &crate::drive::INTERRUPT,
    };
    let summary = execute(sweep, &fingerprint, &out, opts, &|case| prepared.run(case)).map_err(|e| match e {
        ExecError::Pool { .. } => CliError::run_failed(e),
        other => CliError::bad_input(other),
    })?;
    if summary.torn_bytes > 0 {
        println!(
            "  dropped a torn last line ({} bytes) left by an earlier crash",
            summary.torn_bytes
        );
    }
    println!(
        "  {} runs already done, {} run now in {:.1} s wall ({:.2} runs/s; {:.0} s simulated, {:.0}x real time over {jobs} jobs)",
        summary.already_done,
        summary.ran,
        summary.wall_s,
        summary.ran as f64 / summary.wall_s.max(1e-9),
        summary.sim_s,
        summary.sim_s / summary.wall_s.max(1e-9)
    );
    if summary.interrupted {
        return Err(CliError::run_failed(anyhow!(
            "interrupted: {} of {} runs of this shard are in {}; rerun with --resume to finish",
            summary.already_done + summary.ran,
            summary.shard_runs,
            out.display()
        )));
    }
    let records = &summary.records;
    let report = report::build(sweep, &fingerprint, records, summary.shard_runs);
    print!(
        "{}",
        report::render(&report, &sweep_path.display().to_string(), MAX_FAILURES_PRINTED)
    );
    if shard != Shard::ALL {
        println!(
            "\n(the report covers shard {shard} only, so its thresholds do not set the exit code: merge the shards, then \
             `gradbed stress SWEEP --out MERGED --resume` reports on and gates the whole sweep)"
        );
    }
    let summary_path = results::beside(&out, ".summary.json");
    std::fs::File::create(&summary_path)
        .map_err(anyhow::Error::from)
        .and_then(|mut f| {
            serde_json::to_writer_pretty(&mut f, &report)?;
            writeln!(f)?;
            Ok(())
        })
        .with_context(|| format!("cannot write {}", summary_path.display()))
        .map_err(CliError::bad_input)?;
    println!("\n  summary  {}", summary_path.display());
    if !args.no_plots {
        match crate::stress::plot::write(sweep, records, &out) {
            Ok(paths) => {
                for p in paths {
                    println!("  plot     {}", p.display());
                }
            }
            Err(e) => eprintln!("gradbed stress: warning: no plots: {e}"),
        }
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
        if writeln!(stdout, "{line}").is_err() {
            break; // a closed pipe (`| head`) ends the listing
        }
    }
    Ok(())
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
            println!("  {}: dropped a torn last line ({bytes} bytes)", path.display());
        }
    }
    println!(
        "gradbed merge: {} runs from {} files -> {} (sorted by run index)",
        records.len(),
        args.shards.len(),
        args.out.display()
    );
    Ok(())
}
