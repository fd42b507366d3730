//! The accel/brake map of a vehicle from its own constant-pedal runs on flat ground,
//! as Autoware's maps are made (`raw_vehicle_cmd_converter`'s README: drive on a flat
//! road at constant pedal, tabulate the acceleration per pedal and speed).
//!
//! Each cell (pedal or brake travel, speed v) is one open-loop run on `flat` from a
//! start speed chosen so that the car passes v at [`MEASURE_AT_S`], when the actuator
//! has settled: the start is moved by the shortfall and the run repeated until it does
//! to [`SPEED_TOLERANCE_MPS`]. The cell is the true speed's central difference over
//! [`WINDOW_S`] there. At v = 0 the accelerator rows start from rest; a brake cannot
//! decelerate a car at rest, so the brake rows copy the next speed's values. Each row
//! is then made strictly monotone in the pedal by at least 0.001 m/s^2, as Autoware's
//! calibrator does.

use super::{Experiment, ExperimentBuilder, ExperimentError, FixedPedals};
use crate::control::autoware::map::{AccelBrakeMap, PedalMap};
use crate::record::{RecordRow, Sink, SinkError};

/// When the acceleration is measured, s after the pedal is set.
pub const MEASURE_AT_S: f64 = 0.8;
/// The central difference's span, s.
pub const WINDOW_S: f64 = 0.2;
/// How close to the cell's speed the car must pass at [`MEASURE_AT_S`], m/s.
pub const SPEED_TOLERANCE_MPS: f64 = 0.02;
/// The earliest a cell is measured, s after the pedal is set (the accelerator has
/// settled: full travel takes 0.2 s at 5 travels/s, plus a 50 ms lag).
pub const EARLIEST_S: f64 = 0.4;
/// Runs per cell at most before it is given up.
const MAX_ATTEMPTS: usize = 8;
/// The margin by which each row must exceed the previous one, m/s^2.
const MONOTONE_MARGIN_MPS2: f64 = 1e-3;

/// The grid's speed spacing: Autoware's maps', 5 km/h, m/s.
pub const SPEED_STEP_MPS: f64 = 5.0 / 3.6;
/// Pedal and brake rows per unit travel (tenths, as Autoware's maps).
pub const ROWS_PER_TRAVEL: usize = 10;
/// The grid reaches this fraction of the vehicle's top-speed bound (near the bound the
/// accelerator rows merge).
pub const TOP_SPEED_FRACTION: f64 = 0.9;

/// The calibration grid.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationGrid {
    /// Speeds, m/s, from 0, strictly increasing.
    pub speeds_mps: Vec<f64>,
    /// Accelerator travels, from 0 (coasting, shared by both maps).
    pub pedals: Vec<f64>,
    /// Brake travels, from 0.
    pub brakes: Vec<f64>,
}

impl CalibrationGrid {
    /// The standard grid for `vehicle`: up to [`TOP_SPEED_FRACTION`] of its top-speed
    /// bound.
    pub fn for_vehicle(vehicle: &crate::vehicle::VehicleParams) -> Self {
        Self::standard(TOP_SPEED_FRACTION * vehicle.top_speed_bound_mps())
    }

    /// Autoware's grid spacing, 5 km/h, up to `max_speed_mps`; pedal and brake in
    /// tenths of their travel.
    pub fn standard(max_speed_mps: f64) -> Self {
        let step = SPEED_STEP_MPS;
        let n = (max_speed_mps / step).floor() as usize;
        let tenths = (0..=ROWS_PER_TRAVEL)
            .map(|i| i as f64 / ROWS_PER_TRAVEL as f64)
            .collect::<Vec<_>>();
        Self {
            speeds_mps: (0..=n).map(|i| i as f64 * step).collect(),
            pedals: tenths.clone(),
            brakes: tenths,
        }
    }
}

/// A sink that keeps the true speed (m/s) of every trace row.
#[derive(Debug, Default)]
pub struct TrueSpeeds(pub Vec<f64>);

impl Sink for TrueSpeeds {
    fn row(&mut self, row: &RecordRow) -> Result<(), SinkError> {
        self.0.push(row.state.v_mps);
        Ok(())
    }
    fn finish(&mut self) -> Result<(), SinkError> {
        Ok(())
    }
}

/// One run from `start_mps` at fixed pedals: the true speed every trace row.
fn speeds(base: &ExperimentBuilder, pedal: f64, brake: f64, start_mps: f64) -> Result<Vec<f64>, ExperimentError> {
    let exp: Experiment = base
        .clone()
        .terrain("flat")
        .open_loop()
        .duration_s(MEASURE_AT_S + WINDOW_S)
        .initial_speed_mps(start_mps)
        .build()?;
    let mut speeds = TrueSpeeds::default();
    let outcome = exp.run_with(&mut FixedPedals::new(pedal, brake), &mut speeds)?;
    if let Some(e) = outcome.failure {
        return Err(ExperimentError::Setting {
            key: "calibration run",
            value: format!("pedal {pedal}, brake {brake} from {start_mps} m/s"),
            allowed: format!("a run that completes ({e})"),
        });
    }
    Ok(speeds.0)
}

/// The speed and the acceleration (central difference over [`WINDOW_S`]) at `t_s`.
fn at(speeds: &[f64], t_s: f64) -> (f64, f64) {
    let row = |t: f64| speeds[((t / crate::types::TRACE_PERIOD_S).round() as usize).min(speeds.len() - 1)];
    let half = 0.5 * WINDOW_S;
    (row(t_s), (row(t_s + half) - row(t_s - half)) / WINDOW_S)
}

/// The acceleration at `pedal`/`brake` as the car passes `speed_mps`.
fn cell(base: &ExperimentBuilder, pedal: f64, brake: f64, speed_mps: f64) -> Result<f64, ExperimentError> {
    if speed_mps == 0.0 {
        return Ok(at(&speeds(base, pedal, brake, 0.0)?, EARLIEST_S).1);
    }
    let mut start = speed_mps;
    for _ in 0..MAX_ATTEMPTS {
        let trace = speeds(base, pedal, brake, start)?;
        let (v, a) = at(&trace, MEASURE_AT_S);
        if (v - speed_mps).abs() <= SPEED_TOLERANCE_MPS {
            return Ok(a);
        }
        if start == 0.0 && v > speed_mps {
            // Even from rest the car is past this speed by then: measure as it passes
            // it, but not before the pedal has settled.
            let passing = trace.iter().position(|&s| s >= speed_mps).unwrap_or(0);
            let t = (passing as f64 * crate::types::TRACE_PERIOD_S).max(EARLIEST_S);
            return Ok(at(&trace, t).1);
        }
        start = (start + speed_mps - v).max(0.0);
    }
    Err(ExperimentError::Setting {
        key: "calibration cell",
        value: format!("pedal {pedal}, brake {brake} at {speed_mps:.2} m/s"),
        allowed: format!("a start speed from which the car passes it at {MEASURE_AT_S} s"),
    })
}

/// Measures the accel/brake map of `base`'s vehicle on `grid`.
pub fn calibrate_map(base: &ExperimentBuilder, grid: &CalibrationGrid) -> Result<AccelBrakeMap, ExperimentError> {
    let mut accel_rows = Vec::with_capacity(grid.pedals.len());
    for &p in &grid.pedals {
        let mut row = Vec::with_capacity(grid.speeds_mps.len());
        for &v in &grid.speeds_mps {
            row.push(cell(base, p, 0.0, v)?);
        }
        accel_rows.push(row);
    }
    let mut brake_rows = vec![accel_rows[0].clone()];
    for &b in grid.brakes.iter().skip(1) {
        let mut row = Vec::with_capacity(grid.speeds_mps.len());
        for &v in grid.speeds_mps.iter().skip(1) {
            row.push(cell(base, 0.0, b, v)?);
        }
        row.insert(0, row[0]);
        brake_rows.push(row);
    }
    let monotone = |rows: &mut Vec<Vec<f64>>, rising: bool| {
        for i in 1..rows.len() {
            for k in 0..rows[i].len() {
                let prev = rows[i - 1][k];
                rows[i][k] = if rising {
                    rows[i][k].max(prev + MONOTONE_MARGIN_MPS2)
                } else {
                    rows[i][k].min(prev - MONOTONE_MARGIN_MPS2)
                };
            }
        }
    };
    monotone(&mut accel_rows, true);
    monotone(&mut brake_rows, false);
    Ok(AccelBrakeMap {
        accel: PedalMap {
            speeds_mps: grid.speeds_mps.clone(),
            pedals: grid.pedals.clone(),
            accel_mps2: accel_rows,
        },
        brake: PedalMap {
            speeds_mps: grid.speeds_mps.clone(),
            pedals: grid.brakes.clone(),
            accel_mps2: brake_rows,
        },
    })
}
