//! `gradbed run`, `gradbed tune`: closed-loop runs of a controller on a scenario.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};
use serde::Serialize;

use super::{data_path, CliError};
use crate::closed_loop::{run_scenario, ClosedLoopRow, CONTROL_RATE_RANGE_HZ, DEFAULT_CONTROL_RATE_HZ};
use crate::control::ga_sdc::{GaSdc, GaSdcParams};
use crate::control::model::LongitudinalModel;
use crate::control::mpc::{Mpc, MpcParams};
use crate::control::pid::{Pid, PidParams};
use crate::control::Controller;
use crate::estimation::Perception;
use crate::metrics::{compute, Metrics};
use crate::plan::Scenario;
use crate::record::{EventDetector, LogLevel, RecordRow, Recorder};
use crate::sim::{SimConfig, Simulation};
use crate::terrain::Terrain;
use crate::trace::{self, CsvTrace};
use crate::vehicle::VehicleParams;

/// The controllers gradbed ships.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The paper's gradient-aware shrinking-domain controller.
    GaSdc,
    /// The flat-tuned PID baseline.
    Pid,
    /// The same PID with slope feedforward.
    PidFf,
    /// A linear MPC solved as a QP each step.
    Mpc,
}

impl ControllerKind {
    /// Every shipped controller.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::GaSdc,
        ControllerKind::Pid,
        ControllerKind::PidFf,
        ControllerKind::Mpc,
    ];

    /// The controller with CLI name `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Self::GaSdc => "ga-sdc",
            Self::Pid => "pid",
            Self::PidFf => "pid-ff",
            Self::Mpc => "mpc",
        }
    }
}

/// Flags of `gradbed run`.
#[derive(Debug, Args, Clone)]
#[command(allow_negative_numbers = true)]
pub struct RunArgs {
    /// Vehicle: a NAME in vehicles/ or a PATH.
    #[arg(long, default_value = "e2o")]
    pub vehicle: String,
    /// Terrain: a NAME in terrains/ or a PATH.
    #[arg(long, default_value = "undulating")]
    pub terrain: String,
    /// Scenario: a NAME in scenarios/ or a PATH.
    #[arg(long, default_value = "set-point")]
    pub scenario: String,
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::GaSdc)]
    pub controller: ControllerKind,
    /// Seed of all sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Control rate, Hz.
    #[arg(long = "control-rate", default_value_t = DEFAULT_CONTROL_RATE_HZ, value_parser = super::f64_in(CONTROL_RATE_RANGE_HZ.0, CONTROL_RATE_RANGE_HZ.1))]
    pub control_rate_hz: f64,
    /// Replay run `--case` of this sweep file (instead of the flags above).
    #[arg(long, requires = "case", conflicts_with_all = ["vehicle", "terrain", "scenario", "controller", "seed", "control_rate_hz"])]
    pub sweep: Option<PathBuf>,
    /// The run index to replay (see `--sweep`).
    #[arg(long, requires = "sweep")]
    pub case: Option<u64>,
    /// Write the summary JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the trace (one row per 10 ms) here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Recording.
    #[command(flatten)]
    pub record: super::record::RecordArgs,
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            vehicle: "e2o".into(),
            terrain: "undulating".into(),
            scenario: "set-point".into(),
            controller: ControllerKind::GaSdc,
            seed: 0,
            control_rate_hz: DEFAULT_CONTROL_RATE_HZ,
            sweep: None,
            case: None,
            json: None,
            csv: None,
            record: super::record::RecordArgs {
                pose_rate_hz: 50.0,
                ..Default::default()
            },
        }
    }
}

/// A run's summary (the `--json` document; `compare --json` lists these).
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Vehicle name (file stem).
    pub vehicle: String,
    /// Terrain name.
    pub terrain: String,
    /// Scenario name.
    pub scenario: String,
    /// Controller name.
    pub controller: &'static str,
    /// Sensor noise seed.
    pub seed: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time, s.
    pub wall_time_s: f64,
    /// Simulated / wall-clock time.
    pub real_time_factor: f64,
    /// The metrics.
    pub metrics: Metrics,
    /// The physics failure that ended the run early, if any.
    pub error: Option<String>,
    /// Whether the run was stopped by an interrupt (Ctrl-C) rather than finishing.
    #[serde(skip)]
    pub interrupted: bool,
}

/// Everything a run needs, loaded and checked.
pub struct RunInputs {
    /// Vehicle file stem.
    pub vehicle_name: String,
    /// Vehicle file path.
    pub vehicle_path: PathBuf,
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The terrain.
    pub terrain: Terrain,
    /// The scenario.
    pub scenario: Scenario,
}

impl RunInputs {
    /// Loads the named vehicle, terrain and scenario.
    pub fn load(vehicle: &str, terrain: &str, scenario: &str) -> Result<Self, CliError> {
        let vehicle_path = data_path("vehicle", "vehicles", vehicle)?;
        Ok(Self {
            vehicle_name: stem(&vehicle_path),
            vehicle: VehicleParams::load(&vehicle_path).map_err(CliError::bad_input)?,
            vehicle_path,
            terrain: Terrain::load(&data_path("terrain", "terrains", terrain)?).map_err(CliError::bad_input)?,
            scenario: Scenario::load(&data_path("scenario", "scenarios", scenario)?).map_err(CliError::bad_input)?,
        })
    }
}

/// A file's stem (`vehicles/e2o.toml` -> `e2o`), empty when it has none.
pub(super) fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The PID gains file of a vehicle.
pub fn pid_gains_path(vehicle_name: &str) -> PathBuf {
    crate::config::data_dir()
        .join("controllers")
        .join(format!("pid-{vehicle_name}.toml"))
}

/// Builds a controller for a vehicle from the shipped controller files, with the
/// vehicle file as its model of the car.
pub fn build_controller(
    kind: ControllerKind,
    vehicle_name: &str,
    vehicle: &VehicleParams,
) -> Result<Box<dyn Controller>, CliError> {
    build_controller_with_model(kind, vehicle_name, LongitudinalModel::from_vehicle(vehicle))
}

/// A controller's settings, loaded from its file: build as many controllers from it as
/// needed without reading the file again.
#[derive(Debug, Clone)]
pub enum ControllerSettings {
    /// `controllers/ga-sdc.toml`.
    GaSdc(GaSdcParams),
    /// `controllers/pid-VEHICLE.toml`; `true` with slope feedforward.
    Pid(PidParams, bool),
    /// `controllers/mpc.toml`.
    Mpc(MpcParams),
}

impl ControllerSettings {
    /// The file `kind`'s settings come from for vehicle `vehicle_name`.
    pub fn path(kind: ControllerKind, vehicle_name: &str) -> PathBuf {
        match kind {
            ControllerKind::GaSdc => crate::config::data_dir().join("controllers/ga-sdc.toml"),
            ControllerKind::Mpc => crate::config::data_dir().join("controllers/mpc.toml"),
            ControllerKind::Pid | ControllerKind::PidFf => pid_gains_path(vehicle_name),
        }
    }

    /// Loads `kind`'s settings for vehicle `vehicle_name` (the PID's gains are those
    /// tuned for it).
    pub fn load(kind: ControllerKind, vehicle_name: &str) -> Result<Self, CliError> {
        let path = Self::path(kind, vehicle_name);
        Ok(match kind {
            ControllerKind::GaSdc => Self::GaSdc(GaSdcParams::load(&path).map_err(CliError::bad_input)?),
            ControllerKind::Pid | ControllerKind::PidFf => {
                if !path.is_file() {
                    return Err(CliError::bad_input(anyhow::anyhow!(
                        "no PID gains for vehicle `{vehicle_name}` ({} is missing): run `gradbed tune --vehicle {vehicle_name}` first",
                        path.display()
                    )));
                }
                Self::Pid(
                    PidParams::load(&path).map_err(CliError::bad_input)?,
                    kind == ControllerKind::PidFf,
                )
            }
            ControllerKind::Mpc => Self::Mpc(MpcParams::load(&path).map_err(CliError::bad_input)?),
        })
    }

    /// A controller with these settings and `model` as its model of the car.
    pub fn build(&self, model: LongitudinalModel) -> Box<dyn Controller> {
        match self {
            Self::GaSdc(p) => Box::new(GaSdc::new(p.clone(), model)),
            Self::Pid(p, feedforward) => Box::new(Pid::new(p.clone(), model, *feedforward)),
            Self::Mpc(p) => Box::new(Mpc::new(p.clone(), model)),
        }
    }
}

/// Builds a controller from the shipped controller files (the PID's gains are those
/// tuned for `vehicle_name`) with `model` as its model of the car.
pub fn build_controller_with_model(
    kind: ControllerKind,
    vehicle_name: &str,
    model: LongitudinalModel,
) -> Result<Box<dyn Controller>, CliError> {
    Ok(ControllerSettings::load(kind, vehicle_name)?.build(model))
}

/// Runs one closed-loop case; `trace_out` receives the trace rows.
pub fn run_case(
    inputs: &RunInputs,
    controller: &mut dyn Controller,
    seed: u64,
    control_rate_hz: f64,
    trace_out: Option<&mut dyn Write>,
    mut recorder: Option<&mut (dyn Recorder + 'static)>,
) -> Result<RunSummary, CliError> {
    let config = SimConfig::for_duration(
        &inputs.vehicle,
        inputs.scenario.duration_s(),
        inputs.scenario.initial_speed_mps,
    );
    let mut sim = Simulation::new(inputs.vehicle.clone(), inputs.terrain.clone(), &config);
    if let Some(r) = recorder.as_deref_mut() {
        r.scene(&inputs.terrain, sim.extent(), &inputs.vehicle);
    }
    // The closed loop's columns: the drive trace's, then the plan's and the mode
    // (a code in the recording, text in the CSV).
    let mut columns = trace::header();
    columns.extend(["v_ref_mps", "plan_target_mps", "plan_horizon_s", "mode"].map(String::from));
    let mut events = EventDetector::default();
    let mut perception = Perception::new(sim.vehicle(), sim.dt_s(), seed, &sim.state())
        .map_err(|e| CliError::bad_input(anyhow::anyhow!("{}: {e}", inputs.vehicle_path.display())))?;
    let mut write_error: Option<std::io::Error> = None;
    let mut csv = match trace_out.map(|out| CsvTrace::with_columns(out, &columns)).transpose() {
        Ok(csv) => csv,
        Err(e) => {
            write_error = Some(e);
            None
        }
    };
    let name = controller.name();
    let result = run_scenario(
        &mut sim,
        &mut perception,
        &inputs.scenario,
        controller,
        control_rate_hz,
        |row: &ClosedLoopRow| {
            if recorder.is_none() && csv.is_none() {
                return;
            }
            let mut values = trace::row(row.state);
            values.extend(trace::measured_row(row.measurements));
            values.extend([row.v_ref_mps, row.plan.target_mps, row.plan.horizon_s, row.mode.code()]);
            if let Some(r) = recorder.as_deref_mut() {
                r.row(&RecordRow {
                    t_s: row.state.t_s,
                    state: row.state,
                    names: &columns,
                    values: &values,
                });
                let events = events.events(
                    row.state,
                    Some(row.measurements),
                    Some(row.mode.as_str()),
                    Some(row.plan.target_mps),
                );
                for (level, text) in events {
                    r.log(row.state.t_s, level, &text);
                }
            }
            if let (Some(csv), None) = (csv.as_mut(), &write_error) {
                let numeric = &values[..values.len() - 1];
                if let Err(e) = csv.push_values(numeric, &[row.mode.as_str()]) {
                    write_error = Some(e);
                }
            }
        },
    );
    if let Some(csv) = csv.as_mut() {
        if let Err(e) = csv.flush() {
            write_error.get_or_insert(e);
        }
    }
    if let Some(r) = recorder {
        if let Some(e) = &result.error {
            r.log(e.t_s, LogLevel::Error, &e.to_string());
        }
        r.finish();
    }
    if let Some(e) = write_error {
        return Err(CliError::bad_input(
            anyhow::Error::new(e).context("cannot write the trace CSV"),
        ));
    }
    Ok(RunSummary {
        vehicle: inputs.vehicle_name.clone(),
        terrain: inputs.terrain.name.clone(),
        scenario: inputs.scenario.name.clone(),
        controller: name,
        seed,
        sim_time_s: result.sim_time_s,
        wall_time_s: result.wall_time_s,
        real_time_factor: result.sim_time_s / result.wall_time_s.max(1e-9),
        metrics: compute(&inputs.scenario, &result.samples, &result.step_ns),
        interrupted: result
            .error
            .as_ref()
            .is_some_and(|e| e.kind == crate::sim::SimErrorKind::Interrupted),
        error: result.error.map(|e| e.to_string()),
    })
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("n/a".to_owned(), |x| format!("{x:.digits$}"))
}

/// Prints a summary as a table.
pub fn print_summary(s: &RunSummary) {
    let m = &s.metrics;
    println!(
        "gradbed run: {} on {}, scenario {}, controller {}, seed {}",
        s.vehicle, s.terrain, s.scenario, s.controller, s.seed
    );
    println!("  rise time 10-90 %        {:>10} s", fmt_opt(m.rise_time_s, 2));
    println!("  RMS error (whole run)    {:>10} km/h", fmt_opt(m.rms_error_kmh, 4));
    println!(
        "  steady-state error       {:>10} km/h",
        fmt_opt(m.steady_state_error_kmh, 4)
    );
    println!("  overshoot                {:>10} %", fmt_opt(m.overshoot_pct, 2));
    println!("  settling time (2 %)      {:>10} s", fmt_opt(m.settling_time_s, 2));
    println!(
        "  max |error|              {:>10} km/h",
        fmt_opt(m.max_abs_error_kmh, 3)
    );
    println!("  energy (motor shaft)     {:>10} Wh", fmt_opt(m.energy_wh, 2));
    println!("  RMS jerk                 {:>10} m/s^3", fmt_opt(m.rms_jerk_mps3, 2));
    println!(
        "  pedal/brake reversals    {:>10}",
        m.pedal_brake_reversals.map_or("n/a".into(), |r| r.to_string())
    );
    println!(
        "  control step median/p99  {:>10} / {} ns",
        fmt_opt(m.control_step_ns_median, 0),
        fmt_opt(m.control_step_ns_p99, 0)
    );
    println!(
        "  sim {:.1} s in {:.3} s wall ({:.0}x real time)",
        s.sim_time_s, s.wall_time_s, s.real_time_factor
    );
    if let Some(e) = &s.error {
        println!("  run ended early: {e}");
    }
}

pub(super) fn run(args: RunArgs) -> Result<(), CliError> {
    let (inputs, mut controller, controller_name, seed, control_rate_hz) = match (&args.sweep, args.case) {
        (Some(path), Some(index)) => {
            let prepared = super::stress::PreparedSweep::load(path, &ControllerKind::ALL.map(ControllerKind::name))?;
            let runs = prepared.sweep.runs();
            if index >= runs {
                return Err(CliError::bad_input(anyhow::anyhow!(
                    "--case {index}: {} defines runs 0 to {}",
                    path.display(),
                    runs - 1
                )));
            }
            let case = prepared.sweep.case(index);
            println!(
                "gradbed run: replaying run {index} of {}: {:?}",
                path.display(),
                case.params
            );
            let (inputs, controller) = prepared.build(&case)?;
            let name = controller.name();
            (inputs, controller, name, case.seed, prepared.sweep.control_rate_hz)
        }
        _ => {
            let inputs = RunInputs::load(&args.vehicle, &args.terrain, &args.scenario)?;
            let controller = build_controller(args.controller, &inputs.vehicle_name, &inputs.vehicle)?;
            (
                inputs,
                controller,
                args.controller.name(),
                args.seed,
                args.control_rate_hz,
            )
        }
    };
    let json_out = args
        .json
        .as_ref()
        .map(|p| File::create(p).with_context(|| format!("cannot create {}", p.display())))
        .transpose()
        .map_err(CliError::bad_input)?;
    let mut csv_out = args
        .csv
        .as_ref()
        .map(|p| {
            File::create(p)
                .map(BufWriter::new)
                .with_context(|| format!("cannot create {}", p.display()))
        })
        .transpose()
        .map_err(CliError::bad_input)?;
    let default_recording = crate::config::data_dir().join("recordings").join(format!(
        "{}-{}-{}-seed{}.rrd",
        inputs.scenario.name, inputs.terrain.name, controller_name, seed
    ));
    let name = format!(
        "{} {} {} seed {}",
        inputs.scenario.name, inputs.terrain.name, controller_name, seed
    );
    let mut recorder = super::record::open(&args.record, Some(default_recording.clone()), &name)?;
    let summary = run_case(
        &inputs,
        controller.as_mut(),
        seed,
        control_rate_hz,
        csv_out.as_mut().map(|w| w as &mut dyn Write),
        recorder.as_deref_mut(),
    )?;
    drop(recorder);
    print_summary(&summary);
    if let Some(path) = args.record.record.as_ref().or((!args.record.no_record
        && !args.record.spawn
        && args.record.connect.is_none())
    .then_some(&default_recording))
    {
        println!("  recording               {}", path.display());
    }
    if let Some(mut f) = json_out {
        serde_json::to_writer_pretty(&mut f, &summary)
            .map_err(anyhow::Error::from)
            .and_then(|_| writeln!(f).map_err(anyhow::Error::from))
            .context("cannot write the summary JSON")
            .map_err(CliError::bad_input)?;
    }
    match &summary.error {
        Some(e) => Err(CliError::run_failed(anyhow::anyhow!("{e}"))),
        None => Ok(()),
    }
}

/// Flags of `gradbed tune`.
#[derive(Debug, Args, Clone)]
pub struct TuneArgs {
    /// Vehicle: a NAME in vehicles/ (the gains go to controllers/pid-NAME.toml).
    #[arg(long, default_value = "e2o")]
    pub vehicle: String,
    /// Write the gains here instead of controllers/pid-NAME.toml.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// RMS jerk a tuned PID may not exceed on the flat set-point, m/s^3: the comfort limit
/// an engineer tuning a production speed controller imposes (without it ITAE alone
/// drives the gains to bang-bang, chattering on the encoders' quantization).
pub const TUNING_MAX_RMS_JERK_MPS3: f64 = 2.0;

/// The tuning objective: ITAE, the integral of t |v - v_ref| dt, on the flat set-point;
/// infinite when the run breaks the comfort limit [`TUNING_MAX_RMS_JERK_MPS3`].
pub fn tuning_cost(inputs: &RunInputs, gains: &PidParams) -> f64 {
    let mut pid = Pid::new(gains.clone(), LongitudinalModel::from_vehicle(&inputs.vehicle), false);
    let mut samples = Vec::new();
    let config = SimConfig::for_duration(
        &inputs.vehicle,
        inputs.scenario.duration_s(),
        inputs.scenario.initial_speed_mps,
    );
    let mut sim = Simulation::new(inputs.vehicle.clone(), inputs.terrain.clone(), &config);
    let mut perception = match Perception::new(sim.vehicle(), sim.dt_s(), 0, &sim.state()) {
        Ok(p) => p,
        Err(_) => return f64::INFINITY,
    };
    let result = run_scenario(
        &mut sim,
        &mut perception,
        &inputs.scenario,
        &mut pid,
        DEFAULT_CONTROL_RATE_HZ,
        |row| {
            samples.push((row.state.t_s, row.state.v_mps - row.v_ref_mps));
        },
    );
    if result.error.is_some() {
        return f64::INFINITY;
    }
    let metrics = compute(&inputs.scenario, &result.samples, &[]);
    if metrics.rms_jerk_mps3.is_none_or(|j| j > TUNING_MAX_RMS_JERK_MPS3) {
        return f64::INFINITY;
    }
    let dt = crate::drive::TRACE_PERIOD_S;
    samples.iter().map(|(t, e)| t * e.abs() * dt).sum()
}

/// The PID tuning procedure: a coarse log grid of (kp, ki, kd), then two rounds of
/// refinement around the best point, minimising [`tuning_cost`] on the flat set-point
/// scenario only (as the paper tuned its PID). Deterministic: seed 0, fixed grids.
pub fn tune_pid(vehicle: &str) -> Result<(PidParams, f64), CliError> {
    let inputs = RunInputs::load(vehicle, "flat", "set-point")?;
    let base = PidParams {
        kp_n_per_mps: 0.0,
        ki_n_per_m: 0.0,
        kd_n_per_mps2: 0.0,
        derivative_filter_s: 0.1,
        feedforward_filter_s: 0.5,
        coast_band_n: 5.0,
    };
    let with = |kp: f64, ki: f64, kd: f64| PidParams {
        kp_n_per_mps: kp,
        ki_n_per_m: ki,
        kd_n_per_mps2: kd,
        ..base.clone()
    };
    let mass = inputs.vehicle.chassis.mass_kg;
    let mut best = (with(mass, 0.0, 0.0), f64::INFINITY);
    for kp in [0.25, 0.5, 1.0, 2.0, 4.0, 8.0] {
        for ki in [0.0, 0.125, 0.25, 0.5, 1.0, 2.0] {
            for kd in [0.0, 0.1] {
                let g = with(kp * mass, ki * mass, kd * mass);
                let cost = tuning_cost(&inputs, &g);
                if cost < best.1 {
                    best = (g, cost);
                }
            }
        }
    }
    for step in [1.5, 1.2] {
        let centre = best.0.clone();
        for fp in [1.0 / step, 1.0, step] {
            for fi in [1.0 / step, 1.0, step] {
                for fd in [1.0 / step, 1.0, step] {
                    let g = with(
                        centre.kp_n_per_mps * fp,
                        centre.ki_n_per_m * fi,
                        centre.kd_n_per_mps2 * fd,
                    );
                    let cost = tuning_cost(&inputs, &g);
                    if cost < best.1 {
                        best = (g, cost);
                    }
                }
            }
        }
    }
    Ok(best)
}

pub(super) fn tune(args: TuneArgs) -> Result<(), CliError> {
    let (gains, cost) = tune_pid(&args.vehicle)?;
    let vehicle_name = stem(&data_path("vehicle", "vehicles", &args.vehicle)?);
    let out = args.out.unwrap_or_else(|| pid_gains_path(&vehicle_name));
    let text = format!(
        "# PID gains for `{vehicle_name}`, written by `gradbed tune --vehicle {vehicle_name}`:\n\
         # the best ITAE on the flat set-point scenario (seed 0) with RMS jerk at most\n\
         # {TUNING_MAX_RMS_JERK_MPS3} m/s^3, over a log grid and two refinements (src/cli/run.rs,\n\
         # tune_pid). ITAE = {cost:.6} m s.\n{}",
        toml::to_string(&gains).map_err(|e| CliError::bad_input(anyhow::Error::new(e)))?
    );
    std::fs::write(&out, text)
        .with_context(|| format!("cannot write {}", out.display()))
        .map_err(CliError::bad_input)?;
    println!(
        "gradbed tune: {vehicle_name}: kp = {:.1} N/(m/s), ki = {:.1} N/m, kd = {:.1} N/(m/s^2), ITAE {cost:.4} m s -> {}",
        gains.kp_n_per_mps,
        gains.ki_n_per_m,
        gains.kd_n_per_mps2,
        out.display()
    );
    Ok(())
}
