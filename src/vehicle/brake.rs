//! Brakes: brake pedal -> wheel brake torque through a measured-style map, as the paper
//! does; the torque is a friction capacity that opposes rotation and can hold a wheel.

use serde::Deserialize;

use crate::config::{check, key, Checker, ConfigError};

/// Brake parameters.
///
/// The map gives the pads' tangential friction force on one front disc, N, over
/// (|wheel speed| rad/s, pedal fraction); torque = force x `brake_radius_m`, and each
/// rear wheel gets `rear_force_scale` of the front value (the brake bias).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakeParams {
    /// Effective pad radius on the disc, m (the paper's "brake radius").
    pub brake_radius_m: f64,
    /// Rear pad force / front pad force.
    pub rear_force_scale: f64,
    /// Map rows: wheel speeds, rad/s, strictly increasing from 0.
    pub map_wheel_speed_radps: Vec<f64>,
    /// Map columns: pedal fractions, strictly increasing from 0 to 1.
    pub map_pedal: Vec<f64>,
    /// Pad friction force per front wheel, N: one row per wheel speed, one column per pedal.
    pub map_pad_force_n: Vec<Vec<f64>>,
}

impl BrakeParams {
    /// Checks the map's shape and values.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, range_open_low, "brake.", self.brake_radius_m, 0.0, 1.0, "m")?;
        check!(c, range, "brake.", self.rear_force_scale, 0.0, 2.0, "")?;
        check!(c, strictly_increasing, "brake.", &self.map_wheel_speed_radps, 1)?;
        check!(
            c,
            all_in_range,
            "brake.",
            &self.map_wheel_speed_radps,
            0.0,
            1000.0,
            "rad/s"
        )?;
        if self.map_wheel_speed_radps[0] != 0.0 {
            return Err(c.error(
                &format!("{}[0]", key!("brake.", self.map_wheel_speed_radps)),
                self.map_wheel_speed_radps[0],
                "must be 0",
            ));
        }
        check!(c, strictly_increasing, "brake.", &self.map_pedal, 2)?;
        let n = self.map_pedal.len();
        if self.map_pedal[0] != 0.0 || self.map_pedal[n - 1] != 1.0 {
            return Err(c.error(
                key!("brake.", self.map_pedal),
                format!("{:?}", self.map_pedal),
                "must start at 0 and end at 1",
            ));
        }
        if self.map_pad_force_n.len() != self.map_wheel_speed_radps.len() {
            return Err(c.error(
                key!("brake.", self.map_pad_force_n),
                format!("{} rows", self.map_pad_force_n.len()),
                format!(
                    "must have one row per {} entry ({})",
                    key!(self.map_wheel_speed_radps),
                    self.map_wheel_speed_radps.len()
                ),
            ));
        }
        for (i, row) in self.map_pad_force_n.iter().enumerate() {
            let key = format!("{}[{i}]", key!("brake.", self.map_pad_force_n));
            if row.len() != n {
                return Err(c.error(
                    &key,
                    format!("{} values", row.len()),
                    format!("must have one value per {} entry ({n})", key!(self.map_pedal)),
                ));
            }
            c.all_in_range(&key, row, 0.0, 1e6, "N")?;
            if row[0] != 0.0 {
                return Err(c.error(&format!("{key}[0]"), row[0], "must be 0 (no force at zero pedal)"));
            }
            if let Some(j) = row.windows(2).position(|w| w[1] < w[0]) {
                return Err(c.error(
                    &format!("{key}[{}]", j + 1),
                    row[j + 1],
                    format!(
                        "must not be below the value before it ({}): force grows with pedal",
                        row[j]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Brake torque capacity on a front wheel (N m) at |wheel speed| and pedal.
    pub fn front_torque_nm(&self, wheel_speed_radps: f64, pedal: f64) -> f64 {
        if pedal <= 0.0 {
            return 0.0;
        }
        self.pad_force_n(wheel_speed_radps.abs(), pedal.clamp(0.0, 1.0)) * self.brake_radius_m
    }

    /// Brake torque capacity on a rear wheel (N m).
    pub fn rear_torque_nm(&self, wheel_speed_radps: f64, pedal: f64) -> f64 {
        self.front_torque_nm(wheel_speed_radps, pedal) * self.rear_force_scale
    }

    /// Brake torque capacity on four wheels (front left, front right, rear left, rear
    /// right; N m) at their wheel speeds and one pedal: each wheel's
    /// [`BrakeParams::front_torque_nm`] or [`BrakeParams::rear_torque_nm`] (the same
    /// values), with the pedal's place in the map found once.
    pub fn wheel_torques_nm(&self, wheel_speeds_radps: [f64; 4], pedal: f64) -> [f64; 4] {
        if pedal <= 0.0 {
            return [0.0; 4];
        }
        let pedal_at = bracket(&self.map_pedal, pedal.clamp(0.0, 1.0));
        let mut torques_nm = [0.0; 4];
        for (i, (torque_nm, speed)) in torques_nm.iter_mut().zip(wheel_speeds_radps).enumerate() {
            let front_nm =
                self.pad_force_at(bracket(&self.map_wheel_speed_radps, speed.abs()), pedal_at) * self.brake_radius_m;
            *torque_nm = if i < 2 {
                front_nm
            } else {
                front_nm * self.rear_force_scale
            };
        }
        torques_nm
    }

    /// The largest total brake torque on all four wheels at standstill, N m.
    pub fn max_total_torque_nm(&self) -> f64 {
        2.0 * (1.0 + self.rear_force_scale) * self.front_torque_nm(0.0, 1.0)
    }

    /// Total brake torque on all four wheels (N m) at |wheel speed| and pedal.
    pub fn total_torque_nm(&self, wheel_speed_radps: f64, pedal: f64) -> f64 {
        2.0 * (1.0 + self.rear_force_scale) * self.front_torque_nm(wheel_speed_radps, pedal)
    }

    /// The brake pedal in [0, 1] giving `total_torque_nm` on all four wheels at
    /// |wheel speed|: the exact inverse of the map (piecewise linear in pedal at a
    /// given speed), clamped to full pedal.
    pub fn pedal_for_total_torque(&self, total_torque_nm: f64, wheel_speed_radps: f64) -> f64 {
        if total_torque_nm <= 0.0 {
            return 0.0;
        }
        let mut prev_pedal = 0.0;
        let mut prev_torque = 0.0;
        for &pedal in &self.map_pedal[1..] {
            let torque = self.total_torque_nm(wheel_speed_radps, pedal);
            if torque >= total_torque_nm && torque > prev_torque {
                return prev_pedal + (pedal - prev_pedal) * (total_torque_nm - prev_torque) / (torque - prev_torque);
            }
            prev_pedal = pedal;
            prev_torque = torque;
        }
        1.0
    }

    /// Bilinear interpolation in the map, clamped at its edges.
    fn pad_force_n(&self, speed: f64, pedal: f64) -> f64 {
        self.pad_force_at(
            bracket(&self.map_wheel_speed_radps, speed),
            bracket(&self.map_pedal, pedal),
        )
    }

    /// [`BrakeParams::pad_force_n`] at the speed's and the pedal's places in the map
    /// (their [`bracket`]s).
    fn pad_force_at(&self, (i, ti): (usize, f64), (j, tj): (usize, f64)) -> f64 {
        let m = &self.map_pad_force_n;
        let at = |r: usize, col: usize| m[r.min(m.len() - 1)][col.min(m[0].len() - 1)];
        let lo = at(i, j) * (1.0 - tj) + at(i, j + 1) * tj;
        let hi = at(i + 1, j) * (1.0 - tj) + at(i + 1, j + 1) * tj;
        lo * (1.0 - ti) + hi * ti
    }
}

/// Index of the interval holding `x` in the increasing `axis`, and the fraction within.
fn bracket(axis: &[f64], x: f64) -> (usize, f64) {
    if axis.len() == 1 || x <= axis[0] {
        return (0, 0.0);
    }
    let last = axis.len() - 1;
    if x >= axis[last] {
        return (last, 0.0);
    }
    let i = axis.partition_point(|&a| a <= x) - 1;
    (i, (x - axis[i]) / (axis[i + 1] - axis[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map of three wheel speeds by four pedal positions.
    fn three_speed_map() -> BrakeParams {
        BrakeParams {
            brake_radius_m: 0.14,
            rear_force_scale: 0.6,
            map_wheel_speed_radps: vec![0.0, 10.0, 40.0],
            map_pedal: vec![0.0, 0.25, 0.5, 1.0],
            map_pad_force_n: vec![
                vec![0.0, 900.0, 2500.0, 5900.0],
                vec![0.0, 880.0, 2400.0, 5800.0],
                vec![0.0, 800.0, 2300.0, 5500.0],
            ],
        }
    }

    /// The brake map's inverse returns the pedal that reproduces a torque.
    #[test]
    fn inverse_reproduces_torque() {
        let b = three_speed_map();
        for speed in [0.0, 5.0, 25.0, 60.0] {
            for k in 1..20 {
                let pedal = k as f64 / 20.0;
                let torque = b.total_torque_nm(speed, pedal);
                assert!((b.pedal_for_total_torque(torque, speed) - pedal).abs() < 1e-9);
            }
        }
        assert_eq!(b.pedal_for_total_torque(1e9, 0.0), 1.0);
        assert_eq!(b.pedal_for_total_torque(-5.0, 0.0), 0.0);
    }

    #[test]
    fn map_interpolates_bilinearly() {
        let b = BrakeParams {
            brake_radius_m: 0.1,
            rear_force_scale: 0.5,
            map_wheel_speed_radps: vec![0.0, 10.0],
            map_pedal: vec![0.0, 1.0],
            map_pad_force_n: vec![vec![0.0, 1000.0], vec![0.0, 800.0]],
        };
        assert!((b.front_torque_nm(0.0, 0.5) - 50.0).abs() < 1e-9);
        assert!((b.front_torque_nm(5.0, 1.0) - 90.0).abs() < 1e-9);
        assert!((b.front_torque_nm(-50.0, 1.0) - 80.0).abs() < 1e-9);
        assert!((b.rear_torque_nm(0.0, 1.0) - 50.0).abs() < 1e-9);
    }

    /// The four wheels' torques at once are each wheel's own front or rear torque,
    /// bit for bit, across the map, past its edges and at a released pedal.
    #[test]
    fn four_wheel_torques_are_the_single_wheel_ones() {
        let b = three_speed_map();
        for pedal in [-0.1, 0.0, 0.1, 0.25, 0.37, 0.5, 0.99, 1.0, 1.3] {
            for base in [-60.0, -3.0, 0.0, 2.5, 9.99, 10.0, 17.0, 40.0, 55.0] {
                let speeds = [base, base + 0.3, -base, base * 1.7];
                let torques = b.wheel_torques_nm(speeds, pedal);
                for (i, (&torque, &speed)) in torques.iter().zip(&speeds).enumerate() {
                    let single = if i < 2 {
                        b.front_torque_nm(speed, pedal)
                    } else {
                        b.rear_torque_nm(speed, pedal)
                    };
                    assert_eq!(
                        torque.to_bits(),
                        single.to_bits(),
                        "wheel {i}, speed {speed}, pedal {pedal}"
                    );
                }
            }
        }
    }
}
