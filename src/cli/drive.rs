//! `gradbed drive` and `gradbed bench`.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use super::{data_path, f64_in, CliError};
use crate::drive::{run_observed, run_with, RunPeriods};
use crate::estimation::Perception;
use crate::sim::{DriverCommand, SimConfig, Simulation, VehicleState};
use crate::terrain::Terrain;
use crate::trace::CsvTrace;
use crate::vehicle::VehicleParams;

/// Flags of `gradbed drive`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct DriveArgs {
    /// Vehicle: a NAME in vehicles/ or a PATH to a .toml file.
    #[arg(long, default_value = "e2o")]
    pub vehicle: String,
    /// Terrain: a NAME in terrains/ or a PATH to a .toml file.
    #[arg(long, default_value = "undulating")]
    pub terrain: String,
    /// Accelerator pedal, fraction of travel in [0, 1].
    #[arg(long, default_value_t = 0.7, value_parser = f64_in(0.0, 1.0))]
    pub pedal: f64,
    /// Brake pedal, fraction of travel in [0, 1].
    #[arg(long, default_value_t = 0.0, value_parser = f64_in(0.0, 1.0))]
    pub brake: f64,
    /// Speed along the road at t = 0, m/s.
    #[arg(long = "initial-speed", default_value_t = 0.0, value_parser = f64_in(-30.0, 60.0))]
    pub initial_speed_mps: f64,
    /// Simulated duration, s.
    #[arg(long = "duration", default_value_t = 30.0, value_parser = f64_in(0.001, 3600.0))]
    pub duration_s: f64,
    /// Physics rate, Hz.
    #[arg(long = "physics-rate", default_value_t = 1000.0, value_parser = f64_in(200.0, 20000.0))]
    pub physics_rate_hz: f64,
    /// Write the trace (one row per 10 ms) to this CSV file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Seed of all sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Recording (none by default for `drive`).
    #[command(flatten)]
    pub record: super::record::RecordArgs,
}

/// Flags of `gradbed bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Vehicle: a NAME in vehicles/ or a PATH.
    #[arg(long, default_value = "e2o")]
    pub vehicle: String,
    /// Terrain: a NAME in terrains/ or a PATH.
    #[arg(long, default_value = "undulating")]
    pub terrain: String,
    /// Simulated duration of each run, s.
    #[arg(long = "duration", default_value_t = 60.0, value_parser = f64_in(1.0, 3600.0))]
    pub duration_s: f64,
    /// Number of timed runs.
    #[arg(long, default_value_t = 5)]
    pub repeats: u32,
    /// Run rapier's whole pipeline every step, also while the chassis can touch nothing
    /// (the default advances it directly then: the same trajectory, cheaper).
    #[arg(long = "pipeline-every-step")]
    pub pipeline_every_step: bool,
}

fn vehicle_path(vehicle: &str) -> Result<PathBuf, CliError> {
    data_path("vehicle", "vehicles", vehicle)
}

fn load(vehicle: &str, terrain: &str) -> Result<(VehicleParams, Terrain), CliError> {
    let vehicle = VehicleParams::load(&vehicle_path(vehicle)?).map_err(CliError::bad_input)?;
    let terrain = Terrain::load(&data_path("terrain", "terrains", terrain)?).map_err(CliError::bad_input)?;
    Ok((vehicle, terrain))
}

/// Summary statistics of a run.
#[derive(Debug, Default)]
struct Summary {
    samples: usize,
    v_min: f64,
    v_max: f64,
    v_sum: f64,
    max_abs_grade: f64,
    last: Option<VehicleState>,
}

impl Summary {
    fn push(&mut self, s: &VehicleState) {
        if self.samples == 0 {
            self.v_min = s.v_mps;
            self.v_max = s.v_mps;
        }
        self.samples += 1;
        self.v_min = self.v_min.min(s.v_mps);
        self.v_max = self.v_max.max(s.v_mps);
        self.v_sum += s.v_mps;
        self.max_abs_grade = self.max_abs_grade.max(s.grade_rad.abs());
        self.last = Some(*s);
    }
}

pub(super) fn drive(args: DriveArgs) -> Result<(), CliError> {
    let (vehicle, terrain) = load(&args.vehicle, &args.terrain)?;
    let mut trace = match &args.csv {
        Some(path) => {
            let file = File::create(path)
                .with_context(|| format!("cannot create the trace file {}", path.display()))
                .map_err(CliError::bad_input)?;
            Some(CsvTrace::new(BufWriter::new(file)).map_err(CliError::bad_input)?)
        }
        None => None,
    };
    let mut config = SimConfig::for_duration(&vehicle, args.duration_s, args.initial_speed_mps);
    config.physics_rate_hz = args.physics_rate_hz;
    let vehicle_name = vehicle.name.clone();
    let terrain_name = terrain.name.clone();
    let start_x = terrain.start_station_m;
    let vehicle_path = vehicle_path(&args.vehicle)?;
    let mut recorder = super::record::open(&args.record, None, &format!("drive {} {}", args.vehicle, args.terrain))?;
    let mut sim = Simulation::new(vehicle, terrain, &config);
    if let Some(r) = recorder.as_deref_mut() {
        r.scene(sim.terrain(), sim.extent(), sim.vehicle());
    }
    let names = crate::trace::header();
    let mut events = crate::record::EventDetector::default();
    let mut perception = Perception::new(sim.vehicle(), sim.dt_s(), args.seed, &sim.state())
        .map_err(|e| CliError::bad_input(anyhow::anyhow!("{}: {e}", vehicle_path.display())))?;
    let command = DriverCommand {
        pedal: args.pedal,
        brake: args.brake,
    };
    let mut summary = Summary::default();
    let mut write_error = None;
    let wall = Instant::now();
    let result = run_observed(
        &mut sim,
        args.duration_s,
        RunPeriods::default(),
        &mut perception,
        |_, _| command,
        |s, m| {
            summary.push(s);
            if recorder.is_none() && trace.is_none() {
                return;
            }
            let mut values = crate::trace::row(s);
            values.extend(crate::trace::measured_row(m));
            if let Some(r) = recorder.as_deref_mut() {
                r.row(&crate::record::RecordRow {
                    t_s: s.t_s,
                    state: s,
                    names: &names,
                    values: &values,
                });
                for (level, text) in events.events(s, Some(m), None, None) {
                    r.log(s.t_s, level, &text);
                }
            }
            if let (Some(t), None) = (trace.as_mut(), &write_error) {
                if let Err(e) = t.push_values(&values, &[]) {
                    write_error = Some(e);
                }
            }
        },
    );
    let wall_s = wall.elapsed().as_secs_f64();
    if let Some(r) = recorder.as_deref_mut() {
        if let Err(e) = &result {
            r.log(e.t_s, crate::record::LogLevel::Error, &e.to_string());
        }
        r.finish();
    }
    if let Some(t) = trace.as_mut() {
        if let Err(e) = t.flush() {
            write_error.get_or_insert(e);
        }
    }
    if let Some(e) = write_error {
        return Err(CliError::bad_input(
            anyhow::Error::new(e).context("cannot write the trace CSV"),
        ));
    }
    let last = summary.last.expect("the run loop samples t = 0");
    println!(
        "gradbed drive: {vehicle_name} on {terrain_name}, pedal {:.2}, brake {:.2}",
        args.pedal, args.brake
    );
    println!("  sim time          {:>10.2} s", last.t_s);
    println!("  distance          {:>10.1} m", last.x_m - start_x);
    println!("  final speed       {:>10.2} m/s", last.v_mps);
    println!("  speed min / max   {:>10.2} / {:.2} m/s", summary.v_min, summary.v_max);
    println!(
        "  mean speed        {:>10.2} m/s",
        summary.v_sum / summary.samples as f64
    );
    println!("  max |grade|       {:>10.2} %", summary.max_abs_grade.tan() * 100.0);
    println!(
        "  wall time         {:>10.3} s ({:.0}x real time)",
        wall_s,
        last.t_s / wall_s.max(1e-9)
    );
    if let Some(path) = &args.csv {
        println!("  trace             {} ({} rows)", path.display(), summary.samples);
    }
    result.map_err(CliError::run_failed)
}

pub(super) fn bench(args: BenchArgs) -> Result<(), CliError> {
    let (vehicle, terrain) = load(&args.vehicle, &args.terrain)?;
    let command = DriverCommand { pedal: 0.7, brake: 0.0 };
    let mut factors = Vec::new();
    for _ in 0..args.repeats.max(1) {
        let config = SimConfig {
            pipeline_every_step: args.pipeline_every_step,
            ..SimConfig::for_duration(&vehicle, args.duration_s, 0.0)
        };
        let wall = Instant::now();
        let mut sim = Simulation::new(vehicle.clone(), terrain.clone(), &config);
        run_with(&mut sim, args.duration_s, RunPeriods::default(), |_| command, |_| {})
            .map_err(CliError::run_failed)?;
        factors.push(args.duration_s / wall.elapsed().as_secs_f64());
    }
    factors.sort_by(f64::total_cmp);
    println!(
        "gradbed bench: {} s open-loop drive of {} on {} at {:.0} Hz physics{}, {} runs (including world setup)",
        args.duration_s,
        vehicle.name,
        terrain.name,
        crate::sim::DEFAULT_PHYSICS_RATE_HZ,
        if args.pipeline_every_step {
            ", rapier's pipeline every step"
        } else {
            ""
        },
        factors.len()
    );
    println!(
        "  real-time factor: median {:.0}x, best {:.0}x, worst {:.0}x",
        factors[factors.len() / 2],
        factors[factors.len() - 1],
        factors[0]
    );
    Ok(())
}
