//! `gradbed run`, `gradbed tune`: closed-loop runs of a controller on a scenario.

use std::fs::File;
use std::io::Write;
use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;

use super::{CliError, Context};
use crate::closed_loop::{CONTROL_RATE_RANGE_HZ, DEFAULT_CONTROL_RATE_HZ};
use crate::control::external::DEFAULT_STEP_TIMEOUT_S;
use crate::control::lateral::PathFollowerKind;
use crate::control::pid::gains_path;
use crate::control::pid::tune::TUNING_MAX_RMS_JERK_MPS3;
use crate::control::Controller;
use crate::experiment::{tune_pid, Experiment, RunSummary, AIR_DENSITY_RANGE_KGPM3};
use crate::metrics::{summary_lines, SummaryBlock};
use crate::record::Tee;
use crate::sim::DEFAULT_PHYSICS_RATE_HZ;
use crate::sim::IMPACT_WARNING_MPS2;
use crate::stress::PreparedSweep;
use crate::trace::CsvTrace;
use crate::STANDARD_GRAVITY_MPS2;

/// `--curvature-preview`'s default, m.
pub const DEFAULT_CURVATURE_PREVIEW_M: f64 = crate::plan::DEFAULT_CURVATURE_PREVIEW_M;

/// The controller `gradbed run` uses unless told otherwise.
pub const DEFAULT_CONTROLLER: &str = "ga-sdc";

/// Flags of `gradbed run`.
#[derive(Debug, Args, Clone)]
#[command(allow_negative_numbers = true)]
pub struct RunArgs {
    /// Vehicle: a NAME in vehicles/ or a PATH.
    #[arg(long, default_value = "e2o")]
    pub vehicle: String,
    /// Terrain: a NAME in terrains/ or a PATH [default: undulating; a drive cycle with
    /// a grade column drives its own road].
    #[arg(long)]
    pub terrain: Option<String>,
    /// The road or route of an OpenDRIVE --terrain.
    #[command(flatten)]
    pub road: super::RoadArgs,
    /// Scenario: a NAME in scenarios/ (or a shipped cycle in scenarios/cycles/, e.g.
    /// `udds`) or a PATH: a scenario or cycle-scenario .toml, or a drive-cycle .csv.
    #[arg(long, default_value = "set-point")]
    pub scenario: String,
    /// Air density, kg/m^3 [default: the terrain's `[ambient]`, ISA sea level 1.225].
    #[arg(long = "air-density", value_name = "KG_PER_M3", value_parser = super::f64_in(AIR_DENSITY_RANGE_KGPM3.0, AIR_DENSITY_RANGE_KGPM3.1))]
    pub air_density_kgpm3: Option<f64>,
    /// Controller: a registered name (`ga-sdc`, `pid`, `pid-ff`, `mpc`, `ga-sdc-adaptive`,
    /// `autoware-pid`, and any a custom binary adds), `smooth:NAME`, `exec:CMD ARGS...`: a process speaking
    /// docs/controller-protocol.md on its stdin/stdout, or `fmu:PATH.fmu`: an FMI 2.0/3.0 co-simulation FMU
    /// (its mapping in PATH.mapping.toml or the `[fmu]` section of --controller-config).
    #[arg(long, default_value = DEFAULT_CONTROLLER)]
    pub controller: String,
    /// The controller's settings file, instead of its own in controllers/ (e.g. a copy
    /// of controllers/mpc.toml with other weights; for pid and pid-ff, a gains file;
    /// for `fmu:`, a file with an `[fmu]` mapping section).
    #[arg(long = "controller-config", value_name = "PATH")]
    pub controller_config: Option<PathBuf>,
    /// Seconds an `exec:` controller has to answer each step.
    #[arg(long = "controller-timeout", value_name = "SECONDS", default_value_t = DEFAULT_STEP_TIMEOUT_S, value_parser = super::f64_in(0.001, 3600.0))]
    pub controller_timeout_s: f64,
    /// Seed of all sensor noise [default: 0; with --sweep, the sweep seed, as `stress
    /// --seed`].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Control rate, Hz [default: 100; with --sweep, as `stress --control-rate`].
    #[arg(long = "control-rate", value_name = "HZ", value_parser = super::f64_in(CONTROL_RATE_RANGE_HZ.0, CONTROL_RATE_RANGE_HZ.1))]
    pub control_rate_hz: Option<f64>,
    /// Physics rate, Hz (as `drive --physics-rate`) [default: 1000; with --sweep, as
    /// `stress --physics-rate`].
    #[arg(long = "physics-rate", value_name = "HZ", value_parser = super::f64_in(crate::experiment::PHYSICS_RATE_RANGE_HZ.0, crate::experiment::PHYSICS_RATE_RANGE_HZ.1))]
    pub physics_rate_hz: Option<f64>,
    /// The path follower that steers along the road's centre line: `none` (straight
    /// ahead; refused on a road that bends within the run's reach), `pure-pursuit`,
    /// `stanley`, or `controller` (the controller's own `steer_rad`: an `exec:` or FMU
    /// controller that steers itself).
    #[arg(long = "path-follower", value_name = "FOLLOWER", default_value_t = PathFollowerKind::None)]
    pub path_follower: PathFollowerKind,
    /// Cap the speed reference where the road curves: at most sqrt(a / |curvature|)
    /// over the curvature within `--curvature-preview` ahead, a in m/s^2.
    #[arg(long = "max-lateral-accel", value_name = "MPS2", value_parser = super::f64_in(crate::plan::MAX_LATERAL_ACCEL_RANGE_MPS2.0, crate::plan::MAX_LATERAL_ACCEL_RANGE_MPS2.1))]
    pub max_lateral_accel_mps2: Option<f64>,
    /// How far ahead `--max-lateral-accel` looks at the curvature, m.
    #[arg(long = "curvature-preview", value_name = "M", default_value_t = DEFAULT_CURVATURE_PREVIEW_M, value_parser = super::f64_in(crate::plan::CURVATURE_PREVIEW_RANGE_M.0, crate::plan::CURVATURE_PREVIEW_RANGE_M.1), requires = "max_lateral_accel_mps2")]
    pub curvature_preview_m: f64,
    /// Replay run `--case` of this sweep file (instead of the flags above; `--seed`,
    /// `--control-rate` and `--physics-rate` set the sweep's, as for `stress`).
    #[arg(long, requires = "case", conflicts_with_all = ["vehicle", "terrain", "road_id", "route", "route_length_m", "scenario", "controller", "controller_config", "air_density_kgpm3", "path_follower", "max_lateral_accel_mps2"])]
    pub sweep: Option<PathBuf>,
    /// The run index to replay (see `--sweep`).
    #[arg(long, requires = "sweep")]
    pub case: Option<u64>,
    /// Print the speed error, grade and lateral offset by 100 m stretch of road (the
    /// summary JSON's `by_station`).
    #[arg(long = "by-station")]
    pub by_station: bool,
    /// Write the summary JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the trace (one row per 10 ms) here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Recording.
    #[command(flatten)]
    pub record: super::record::RecordArgs,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub verdicts: super::JunitArgs,
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            vehicle: "e2o".into(),
            terrain: None,
            road: Default::default(),
            air_density_kgpm3: None,
            scenario: "set-point".into(),
            controller: DEFAULT_CONTROLLER.into(),
            controller_config: None,
            controller_timeout_s: DEFAULT_STEP_TIMEOUT_S,
            seed: None,
            control_rate_hz: None,
            physics_rate_hz: None,
            path_follower: PathFollowerKind::None,
            max_lateral_accel_mps2: None,
            curvature_preview_m: DEFAULT_CURVATURE_PREVIEW_M,
            sweep: None,
            case: None,
            by_station: false,
            json: None,
            csv: None,
            record: super::record::RecordArgs {
                pose_rate_hz: 50.0,
                ..Default::default()
            },
            verdicts: super::JunitArgs::default(),
        }
    }
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("n/a".to_owned(), |x| format!("{x:.digits$}"))
}

/// The run's peak 10 ms acceleration in g, and its impacts (a warning) if any.
pub(super) fn impacts_line(s: &RunSummary) -> String {
    let g = STANDARD_GRAVITY_MPS2;
    let peak = format!("{:>9.2} g", s.peak_accel_mps2 / g);
    match s.impacts {
        0 => peak,
        n => format!(
            "{peak}  warning: {n} impact{} past {:.0} g",
            if n == 1 { "" } else { "s" },
            IMPACT_WARNING_MPS2 / g
        ),
    }
}

/// Prints a run's metrics by stretch of road as a table.
pub fn print_by_station(bins: &[crate::metrics::StationBin]) {
    outln!("  by station       m   RMS error km/h   max |error| km/h   mean grade %   max |offset| m");
    for b in bins {
        outln!(
            "  {:>7.0} - {:>7.0} {:>16.3} {:>18.3} {:>14.2} {:>16.3}",
            b.start_m,
            b.end_m,
            b.rms_error_kmh,
            b.max_abs_error_kmh,
            b.mean_grade_pct,
            b.max_abs_lateral_m
        );
    }
}

/// Prints a summary as a table.
pub fn print_summary(s: &RunSummary) {
    let m = &s.metrics;
    outln!(
        "gradbed run: {} on {}, scenario {}, controller {}, seed {}",
        s.vehicle,
        s.terrain,
        s.scenario,
        s.controller,
        s.seed
    );
    // A run that ended before it had two rows to measure (a controller that failed as
    // it was made, or at its first step) has no metrics: say why, not a table of n/a.
    if let (Some(e), true) = (&s.error, *m == crate::metrics::Metrics::default()) {
        outln!(
            "  run ended at {:.2} s, before anything could be measured: {e}",
            s.sim_time_s
        );
        return;
    }
    // The metrics' lines (crate::metrics::METRICS): a set-point's saturated rise
    // dominates the whole-run RMS, so its tracking after the rise comes first.
    for block in [SummaryBlock::Lead, SummaryBlock::Tracking] {
        for line in summary_lines(m, block) {
            outln!("{line}");
        }
    }
    if let Some(q) = &s.drive_quality {
        outln!(
            "  SAE J2951 RMSSE / ER / DR {:>9} km/h / {} % / {} %",
            fmt_opt(q.rmsse_kmh, 3),
            fmt_opt(q.er_pct, 2),
            fmt_opt(q.dr_pct, 2)
        );
        outln!(
            "  outside the EPA band     {:>10} s ({} excursions over 2 s)",
            fmt_opt(q.time_outside_band_s, 1),
            q.band_excursions_over_2s.map_or("n/a".into(), |n| n.to_string())
        );
    }
    let e = &s.energy;
    outln!(
        "  energy wheels / battery  {:>10} / {} Wh/km (regen returned {} %)",
        fmt_opt(e.wheel_wh_per_km, 1),
        fmt_opt(e.battery_wh_per_km, 1),
        fmt_opt(e.regen_share.map(|r| r * 100.0), 1)
    );
    if let Some(r) = &s.range {
        outln!(
            "  range ({})    {:>10.2} km in {:.2} cycles, {:.0} s ({:.0} Wh from the battery, {:.1} Wh/km)",
            if r.battery_empty { "battery empty" } else { "at least  " },
            r.range_km,
            r.cycles,
            r.time_s,
            r.battery_net_wh,
            r.battery_wh_per_km
        );
    }
    for line in summary_lines(m, SummaryBlock::Compute) {
        outln!("{line}");
    }
    outln!("  peak acceleration (10 ms) {}", impacts_line(s));
    outln!(
        "  sim {:.1} s in {:.3} s wall ({:.0}x real time)",
        s.sim_time_s,
        s.wall_time_s,
        s.real_time_factor
    );
    for w in &s.warnings {
        outln!("  warning: {w}");
    }
    if let Some(e) = &s.error {
        outln!("  run ended early: {e}");
    }
}

pub(super) fn run(args: RunArgs, ctx: &Context) -> Result<(), CliError> {
    let (exp, mut controller): (Experiment, Box<dyn Controller>) = match (&args.sweep, args.case) {
        (Some(path), Some(index)) => {
            let mut prepared = PreparedSweep::load(path, &ctx.data_dir, &ctx.registry)
                .map_err(CliError::bad_input)?
                .with_interrupt(ctx.interrupt.clone());
            prepared.sweep.apply(crate::stress::SweepOverrides {
                seed: args.seed,
                control_rate_hz: args.control_rate_hz,
                physics_rate_hz: args.physics_rate_hz,
            });
            let runs = prepared.sweep.runs();
            if index >= runs {
                return Err(CliError::bad_input(anyhow::anyhow!(
                    "--case {index}: {} defines runs 0 to {}",
                    path.display(),
                    runs - 1
                )));
            }
            let case = prepared.sweep.case(index);
            outln!(
                "gradbed run: replaying run {index} of {}: {}",
                path.display(),
                serde_json::to_string(&case.params).unwrap_or_default()
            );
            prepared.build(&case).map_err(CliError::bad_input)?
        }
        _ => {
            let mut builder = ctx
                .experiment()
                .vehicle(&args.vehicle)
                .scenario(&args.scenario)
                .seed(args.seed.unwrap_or(0))
                .control_rate_hz(args.control_rate_hz.unwrap_or(DEFAULT_CONTROL_RATE_HZ))
                .physics_rate_hz(args.physics_rate_hz.unwrap_or(DEFAULT_PHYSICS_RATE_HZ))
                .path_follower(args.path_follower);
            if let Some(a) = args.max_lateral_accel_mps2 {
                builder = builder.curvature_speed_cap(a, args.curvature_preview_m);
            }
            if let Some(terrain) = &args.terrain {
                builder = builder.terrain(terrain);
            }
            builder = builder.road_selection(args.road.selection()?);
            if let Some(rho) = args.air_density_kgpm3 {
                builder = builder.air_density_kgpm3(rho);
            }
            if let Some(path) = &args.controller_config {
                builder = builder.controller_config(path);
            }
            let exp = builder.build().map_err(CliError::bad_input)?;
            let controller = exp
                .controller(&ctx.registry, &args.controller)
                .map_err(CliError::bad_input)?;
            (exp, controller)
        }
    };
    let scenario = exp.reference().map_or("", |r| r.name()).to_owned();
    let controller_name = controller.name().to_owned();
    // Numbered past an earlier run's file of the same name (`...-seed0-2.rrd`).
    let default_recording = super::record::default_dir(&args.record, exp.data_dir()).map(|dir| {
        super::record::first_free(dir.join(format!(
            "{scenario}-{}-{}-seed{}.rrd",
            exp.terrain().name(),
            super::record::file_safe(&controller_name),
            exp.seed()
        )))
    });
    let name = format!(
        "{scenario} {} {controller_name} seed {}",
        exp.terrain().name(),
        exp.seed()
    );
    let recording = super::record::file_path(&args.record, default_recording.as_deref());
    // The default recording's folder (`--record-dir` may name a new one).
    if let Some(dir) = recording
        .as_deref()
        .filter(|r| Some(*r) == default_recording.as_deref())
        .and_then(std::path::Path::parent)
    {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the recordings folder {}", dir.display()))
            .map_err(CliError::bad_input)?;
    }
    let mut outputs: Vec<(&str, &std::path::Path)> = Vec::new();
    outputs.extend(args.json.as_deref().map(|p| ("--json", p)));
    outputs.extend(args.csv.as_deref().map(|p| ("--csv", p)));
    outputs.extend(recording.as_deref().map(|p| ("--record", p)));
    outputs.extend(args.verdicts.junit.as_deref().map(|p| ("--junit", p)));
    super::check_outputs(&outputs, exp.input_files())?;
    let json_out = args
        .json
        .as_ref()
        .map(|p| File::create(p).with_context(|| format!("cannot create {}", p.display())))
        .transpose()
        .map_err(CliError::bad_input)?;
    let mut sinks = Tee::new();
    if let Some(p) = &args.csv {
        let csv = CsvTrace::create(p)
            .with_context(|| format!("cannot create {}", p.display()))
            .map_err(CliError::bad_input)?;
        sinks.push(csv);
    }
    // Where the run comes from, known before it starts: in the recording and the summary.
    let mut inputs = exp.input_files().to_vec();
    if let Ok(prepared) = ctx.registry.prepare(&controller_name, &exp.settings_context()) {
        inputs.extend(prepared.settings_files().iter().cloned());
    }
    if let Some(sweep) = &args.sweep {
        inputs.insert(0, sweep.clone());
    }
    let mut output_paths: Vec<&std::path::Path> = outputs.iter().map(|(_, p)| *p).collect();
    output_paths.extend(recording.as_deref());
    let provenance =
        crate::provenance::Provenance::new(&inputs, crate::provenance::Provenance::command_line(), output_paths);
    let provenance_json = serde_json::to_value(&provenance).ok();
    if let Some(recorder) =
        super::record::open(&args.record, default_recording.clone(), &name, provenance_json.as_ref())?
    {
        sinks.push_boxed(recorder);
    }
    let outcome = exp
        .run_with(controller.as_mut(), &mut sinks)
        .map_err(CliError::bad_input)?;
    drop(sinks);
    let mut summary = outcome.summary;
    summary.provenance = Some(provenance);
    let summary = &summary;
    print_summary(summary);
    if args.by_station {
        print_by_station(&summary.by_station);
    }
    if let Some(path) = &recording {
        outln!("  recording               {}", path.display());
    }
    if let Some(mut f) = json_out {
        serde_json::to_writer_pretty(&mut f, summary)
            .map_err(anyhow::Error::from)
            .and_then(|_| writeln!(f).map_err(anyhow::Error::from))
            .with_context(|| {
                format!(
                    "cannot write the summary JSON {}",
                    args.json.as_ref().map_or(String::new(), |p| p.display().to_string())
                )
            })
            .map_err(CliError::bad_input)?;
    }
    let case = crate::junit::run_case(summary, &args.verdicts.limits(), &super::command_line());
    args.verdicts.finish("gradbed run", vec![case])?;
    match &summary.error {
        Some(e) => Err(CliError::run_failed(anyhow::anyhow!("{e}"))),
        None => Ok(()),
    }
}

/// Flags of `gradbed tune`.
#[derive(Debug, Args, Clone)]
pub struct TuneArgs {
    /// Vehicle: a NAME in vehicles/ (the gains go to controllers/pid-NAME.toml) or a
    /// PATH (the gains go beside it, as pid-STEM.toml, where pid and pid-ff look first).
    #[arg(long, default_value = "e2o")]
    pub vehicle: String,
    /// Write the gains here instead.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub(super) fn tune(args: TuneArgs, ctx: &Context) -> Result<(), CliError> {
    let exp = ctx
        .experiment()
        .vehicle(&args.vehicle)
        .terrain("flat")
        .scenario("set-point")
        .build()
        .map_err(CliError::bad_input)?;
    let (gains, cost) = tune_pid(&exp);
    let vehicle_name = exp.vehicle_name();
    // Beside a vehicle file of its own, where the PID looks first; else controllers/.
    let out = args.out.unwrap_or_else(|| match exp.vehicle_dir() {
        Some(dir) => dir.join(crate::control::pid::gains_file_name(vehicle_name)),
        None => gains_path(exp.data_dir(), vehicle_name),
    });
    let text = format!(
        "# PID gains for `{vehicle_name}`, written by `gradbed tune --vehicle {}`:\n\
         # the best ITAE on the flat set-point scenario (seed 0) with RMS jerk at most\n\
         # {TUNING_MAX_RMS_JERK_MPS3} m/s^3, over a log grid and two refinements (src/control/pid/tune.rs,\n\
         # tune). ITAE = {cost:.6} m s.\n{}",
        args.vehicle,
        toml::to_string(&gains).map_err(|e| CliError::bad_input(anyhow::Error::new(e)))?
    );
    std::fs::write(&out, text)
        .with_context(|| format!("cannot write {}", out.display()))
        .map_err(CliError::bad_input)?;
    outln!(
        "gradbed tune: {vehicle_name}: kp = {:.1} N/(m/s), ki = {:.1} N/m, kd = {:.1} N/(m/s^2), ITAE {cost:.4} m s -> {}",
        gains.kp_n_per_mps,
        gains.ki_n_per_m,
        gains.kd_n_per_mps2,
        out.display()
    );
    Ok(())
}
