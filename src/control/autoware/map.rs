//! The accel/brake map: pedal x speed -> acceleration on flat ground, in the CSV form of
//! Autoware's `raw_vehicle_cmd_converter` (`accel_map.csv`, `brake_map.csv`): the first
//! row a name then the speeds (m/s), each further row a pedal travel then the
//! accelerations (m/s^2) at those speeds. The accelerator map rises with the pedal,
//! the brake map falls with the brake; pedal 0 is the same coasting row in both.
//!
//! A desired acceleration becomes pedals as the converter does it: each row is
//! interpolated at the current speed (clamped to the map's speeds), then the curve is
//! inverted along the pedal; the accelerator when the wish is at least the coasting
//! acceleration, else the brake.

use std::fmt::Write as _;
use std::path::Path;

use crate::config::{ConfigError, CsvData};

/// One map: `accel_mps2[row][column]` at `pedals[row]` and `speeds_mps[column]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PedalMap {
    /// Speeds, m/s, strictly increasing.
    pub speeds_mps: Vec<f64>,
    /// Pedal (or brake) travels in [0, 1], strictly increasing, starting at 0.
    pub pedals: Vec<f64>,
    /// Accelerations, m/s^2, one row per pedal.
    pub accel_mps2: Vec<Vec<f64>>,
}

/// The accelerator and the brake map of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelBrakeMap {
    /// Accelerator pedal -> acceleration (rising with the pedal).
    pub accel: PedalMap,
    /// Brake pedal -> acceleration (falling with the brake).
    pub brake: PedalMap,
}

/// Linear interpolation in a strictly increasing table, clamped at its ends.
fn lerp_clamped(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    let last = xs.len() - 1;
    if x >= xs[last] {
        return ys[last];
    }
    let i = xs.partition_point(|&v| v <= x) - 1;
    let f = (x - xs[i]) / (xs[i + 1] - xs[i]);
    ys[i] + f * (ys[i + 1] - ys[i])
}

impl PedalMap {
    /// The acceleration of each row at `speed_mps` (clamped to the map's speeds).
    fn curve_at(&self, speed_mps: f64) -> Vec<f64> {
        self.accel_mps2
            .iter()
            .map(|row| lerp_clamped(&self.speeds_mps, row, speed_mps))
            .collect()
    }

    /// The acceleration at `pedal` and `speed_mps`, both clamped to the map (bilinear).
    pub fn accel_mps2(&self, pedal: f64, speed_mps: f64) -> f64 {
        lerp_clamped(&self.pedals, &self.curve_at(speed_mps), pedal)
    }

    /// Writes the map in Autoware's CSV form (four decimals: one more than its
    /// calibrator writes, so that rows 0.001 m/s^2 apart stay apart).
    pub fn to_csv(&self, name: &str, comments: &str) -> String {
        let mut s = String::new();
        for line in comments.lines() {
            let _ = writeln!(s, "# {line}");
        }
        s.push_str(name);
        for v in &self.speeds_mps {
            let _ = write!(s, ",{v:.4}");
        }
        s.push('\n');
        for (p, row) in self.pedals.iter().zip(&self.accel_mps2) {
            let _ = write!(s, "{p:.3}");
            for a in row {
                let _ = write!(s, ",{a:.4}");
            }
            s.push('\n');
        }
        s
    }

    /// Reads one map file; `rising`: the accelerator map (else the brake map).
    pub fn load(path: &Path, rising: bool) -> Result<Self, ConfigError> {
        let data = CsvData::read(path, true)?;
        let header = &data.headers;
        if header.len() < 3 {
            return Err(data.error(
                data.header_line,
                format!(
                    "the first row needs a name and at least two speeds (m/s), found {} fields",
                    header.len()
                ),
            ));
        }
        let mut speeds_mps = Vec::with_capacity(header.len() - 1);
        for (k, field) in header.iter().enumerate().skip(1) {
            let v: f64 = field
                .trim()
                .parse()
                .map_err(|_| data.error(data.header_line, format!("speed {k} `{field}` is not a number (m/s)")))?;
            if !(0.0..=150.0).contains(&v) || speeds_mps.last().is_some_and(|&l| v <= l) {
                return Err(data.error(
                    data.header_line,
                    format!("speed {k} = {v}: speeds must rise strictly, within 0..150 m/s"),
                ));
            }
            speeds_mps.push(v);
        }
        let (mut pedals, mut accel_mps2) = (Vec::new(), Vec::new());
        for (line, record) in &data.rows {
            let line = *line;
            if record.len() != header.len() {
                return Err(data.error(
                    line,
                    format!("{} fields, the first row has {}", record.len(), header.len()),
                ));
            }
            let pedal = data.number(line, record, 0)?;
            if !(0.0..=1.0).contains(&pedal) || pedals.last().is_some_and(|&l| pedal <= l) {
                return Err(data.error(line, format!("pedal {pedal}: pedals must rise strictly, within 0..1")));
            }
            if pedals.is_empty() && pedal != 0.0 {
                return Err(data.error(line, format!("the first row is pedal 0 (coasting), not {pedal}")));
            }
            let mut row = Vec::with_capacity(speeds_mps.len());
            for k in 1..record.len() {
                let a = data.number(line, record, k)?;
                if !(-20.0..=20.0).contains(&a) {
                    return Err(data.error(
                        line,
                        format!("acceleration {a} at {} m/s: allowed -20..20 m/s^2", speeds_mps[k - 1]),
                    ));
                }
                row.push(a);
            }
            if let Some(prev) = accel_mps2.last() {
                let prev: &Vec<f64> = prev;
                for (k, (&a, &b)) in prev.iter().zip(&row).enumerate() {
                    let ok = if rising { b > a } else { b < a };
                    if !ok {
                        return Err(data.error(
                            line,
                            format!(
                                "at {} m/s the acceleration must {} with the pedal ({a} then {b})",
                                speeds_mps[k],
                                if rising { "rise" } else { "fall" }
                            ),
                        ));
                    }
                }
            }
            pedals.push(pedal);
            accel_mps2.push(row);
        }
        if pedals.len() < 2 {
            return Err(data.error(0, "a map needs at least two pedal rows".into()));
        }
        Ok(Self {
            speeds_mps,
            pedals,
            accel_mps2,
        })
    }
}

/// Pedals for a wished acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pedals {
    /// Accelerator travel in [0, 1].
    pub accel: f64,
    /// Brake travel in [0, 1].
    pub brake: f64,
}

/// Inverts a monotone curve (`rising` or falling with the pedal) at `a`, clamped to the
/// pedal range.
fn invert(pedals: &[f64], curve: &[f64], a: f64, rising: bool) -> f64 {
    let n = pedals.len();
    for i in 0..n - 1 {
        let (a0, a1) = (curve[i], curve[i + 1]);
        let inside = if rising { a <= a1 } else { a >= a1 };
        if inside {
            return pedals[i] + (a - a0) / (a1 - a0) * (pedals[i + 1] - pedals[i]);
        }
    }
    pedals[n - 1]
}

impl AccelBrakeMap {
    /// Loads `<stem>accel_map.csv` and `<stem>brake_map.csv` and checks that they share
    /// their coasting row and speeds.
    pub fn load(accel_path: &Path, brake_path: &Path) -> Result<Self, ConfigError> {
        let accel = PedalMap::load(accel_path, true)?;
        let brake = PedalMap::load(brake_path, false)?;
        if accel.speeds_mps != brake.speeds_mps {
            return Err(ConfigError::Value {
                path: brake_path.to_owned(),
                key: "speeds".into(),
                value: format!("{:?}", brake.speeds_mps),
                allowed: format!(
                    "must be the speeds of the accelerator map {}, {:?}",
                    accel_path.display(),
                    accel.speeds_mps
                ),
            });
        }
        if accel.accel_mps2[0] != brake.accel_mps2[0] {
            return Err(ConfigError::Value {
                path: brake_path.to_owned(),
                key: "pedal 0 row".into(),
                value: format!("{:?}", brake.accel_mps2[0]),
                allowed: format!(
                    "must be the coasting row of the accelerator map {}, {:?}",
                    accel_path.display(),
                    accel.accel_mps2[0]
                ),
            });
        }
        Ok(Self { accel, brake })
    }

    /// The pedals for acceleration `accel_mps2` at `speed_mps`, as Autoware's converter
    /// finds them: never both; each within [0, 1] (the converter's `max_throttle` 0.4
    /// and `max_brake` 0.8 are its Lexus's).
    pub fn pedals_for(&self, accel_mps2: f64, speed_mps: f64) -> Pedals {
        let v = speed_mps.abs();
        let curve = self.accel.curve_at(v);
        if accel_mps2 >= curve[0] {
            let p = invert(&self.accel.pedals, &curve, accel_mps2, true);
            return Pedals {
                accel: p.clamp(0.0, 1.0),
                brake: 0.0,
            };
        }
        let curve = self.brake.curve_at(v);
        let b = if accel_mps2 >= curve[0] {
            0.0
        } else {
            invert(&self.brake.pedals, &curve, accel_mps2, false)
        };
        Pedals {
            accel: 0.0,
            brake: b.clamp(0.0, 1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> AccelBrakeMap {
        let speeds = vec![0.0, 10.0];
        AccelBrakeMap {
            accel: PedalMap {
                speeds_mps: speeds.clone(),
                pedals: vec![0.0, 0.5, 1.0],
                accel_mps2: vec![vec![0.0, -0.4], vec![1.0, 0.6], vec![3.0, 2.0]],
            },
            brake: PedalMap {
                speeds_mps: speeds,
                pedals: vec![0.0, 0.5, 1.0],
                accel_mps2: vec![vec![0.0, -0.4], vec![-3.0, -3.4], vec![-8.0, -8.4]],
            },
        }
    }

    /// The inversion undoes the forward map, on both maps and between the speeds.
    #[test]
    fn pedals_for_inverts_the_map() {
        let m = map();
        for &v in &[0.0, 3.0, 10.0, 15.0] {
            for &p in &[0.0, 0.2, 0.5, 0.9] {
                let a = m.accel.accel_mps2(p, v);
                let got = m.pedals_for(a, v);
                assert!((got.accel - p).abs() < 1e-12 && got.brake == 0.0, "{v} {p} {got:?}");
            }
            for &b in &[0.1, 0.5, 0.8] {
                let a = m.brake.accel_mps2(b, v);
                let got = m.pedals_for(a, v);
                assert!((got.brake - b).abs() < 1e-12 && got.accel == 0.0, "{v} {b} {got:?}");
            }
        }
        // Beyond the map: full travel, never past it.
        assert_eq!(m.pedals_for(9.0, 5.0).accel, 1.0);
        assert_eq!(m.pedals_for(-20.0, 5.0).brake, 1.0);
    }

    /// The CSV form reads back to the same map, and a map that does not fall with the
    /// brake is refused with its line.
    #[test]
    fn csv_round_trip_and_monotonicity() {
        let dir = std::env::temp_dir().join(format!("gradbed-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let m = map();
        let (a, b) = (dir.join("accel_map.csv"), dir.join("brake_map.csv"));
        std::fs::write(&a, m.accel.to_csv("default", "test")).unwrap();
        std::fs::write(&b, m.brake.to_csv("default", "")).unwrap();
        assert_eq!(AccelBrakeMap::load(&a, &b).unwrap(), m);
        std::fs::write(&b, "default,0,10\n0,0,-0.4\n0.5,0.1,-3\n").unwrap();
        let err = AccelBrakeMap::load(&a, &b).unwrap_err().to_string();
        assert!(err.contains("brake_map.csv") && err.contains("fall"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
