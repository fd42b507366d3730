//! Tire: PAC2002 (Magic Formula) longitudinal and lateral pure-slip forces, combined
//! slip by PAC2002's weighting functions (`G_x_alpha`, `G_y_kappa`), and a single-point
//! transient (relaxation-length) slip model in both directions.
//!
//! The slip quantities are states, not ratios of speeds: the contact patch deflects
//! with the slip velocity and relaxes over the relaxation length (Pacejka 2012, ch. 7,
//! "single contact point transient tyre model"):
//!
//! `du/dt = (omega R - v_x) - |v_x| u / sigma_x`,  `kappa' = u / sigma_x`
//!
//! At speed `kappa'` follows the steady slip ratio `(omega R - v_x) / |v_x|` with lag
//! `sigma_x / |v_x|`; at standstill the patch is a spring of stiffness `K_x / sigma_x`,
//! so nothing is singular, a braked car rests on the deflection instead of creeping,
//! and a low-speed damper (fading out above `low_speed_mps`) stops that spring ringing.
//!
//! The evaluation here is the fast one: stage by stage across a car's tires, with the
//! `libm` crate's functions and, for small arguments, their Taylor series (`series`).
//! The tests check it against a plain textbook PAC2002 (`textbook`, test-only, std's
//! functions): within 1e-12 of `max(|value|, 1)` over a grid of slips, loads and
//! friction scales.

use serde::Deserialize;

use crate::config::{check, Checker, ConfigError};

mod series;

use series::{atan, cos, exp, expm1, sin};

/// PAC2002 coefficients (longitudinal and lateral pure slip, combined slip) and the
/// transient-model parameters.
///
/// Symbols follow the MF-Tyre/PAC2002 convention (`p_cx1` is pCx1); camber terms are
/// omitted (the wheels stay upright to the chassis, camber zero), and so are the
/// aligning moment and the slip-induced side force `S_Vy_kappa`. Signs are this
/// module's: a positive slip-angle tangent (the patch deflected to the left) gives a
/// positive (leftward) force, so `p_dy1` and `p_ky1` are positive (ISO/TYDEX property
/// files give them negative).
///
/// The lateral and combined-slip keys are optional; their defaults are the passenger-car
/// set of Pacejka (2012), "Tire and Vehicle Dynamics", 3rd ed., Appendix 3, Table A3.1
/// (a 205/60 R15 tyre, `F_z0` = 4000 N), taken relative to this file's `nominal_load_n`;
/// its conicity and ply-steer shifts (`p_hy1`, `p_vy1`) are set to 0 so that a car on
/// a straight, level road runs straight. No PAC2002 fit of a 155/70 R13 (the e2o's) or
/// of a 155/80 R13 / 175/65 R14 is published that this project could find.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TireParams {
    /// Nominal (rated) load Fz0, N.
    pub nominal_load_n: f64,
    /// Shape factor Cx.
    pub p_cx1: f64,
    /// Peak friction at nominal load.
    pub p_dx1: f64,
    /// Variation of peak friction with load.
    pub p_dx2: f64,
    /// Curvature factor at nominal load.
    pub p_ex1: f64,
    /// Variation of curvature with load.
    pub p_ex2: f64,
    /// Variation of curvature with load squared.
    pub p_ex3: f64,
    /// Curvature asymmetry between driving and braking.
    pub p_ex4: f64,
    /// Slip stiffness Kx / Fz at nominal load.
    pub p_kx1: f64,
    /// Variation of slip stiffness with load.
    pub p_kx2: f64,
    /// Exponent of the slip stiffness's variation with load.
    pub p_kx3: f64,
    /// Horizontal shift at nominal load.
    pub p_hx1: f64,
    /// Variation of horizontal shift with load.
    pub p_hx2: f64,
    /// Vertical shift / Fz at nominal load.
    pub p_vx1: f64,
    /// Variation of vertical shift with load.
    pub p_vx2: f64,
    /// Longitudinal relaxation length sigma_x, m.
    pub relaxation_length_long_m: f64,
    /// Lateral relaxation length sigma_y, m.
    pub relaxation_length_lat_m: f64,
    /// Lateral shape factor Cy.
    #[serde(default = "defaults::p_cy1")]
    pub p_cy1: f64,
    /// Lateral peak friction at nominal load.
    #[serde(default = "defaults::p_dy1")]
    pub p_dy1: f64,
    /// Variation of lateral peak friction with load.
    #[serde(default = "defaults::p_dy2")]
    pub p_dy2: f64,
    /// Lateral curvature factor at nominal load.
    #[serde(default = "defaults::p_ey1")]
    pub p_ey1: f64,
    /// Variation of lateral curvature with load.
    #[serde(default = "defaults::p_ey2")]
    pub p_ey2: f64,
    /// Lateral curvature asymmetry (left/right slip).
    #[serde(default = "defaults::p_ey3")]
    pub p_ey3: f64,
    /// Maximum cornering stiffness over the nominal load, Ky_max / Fz0, 1/rad.
    #[serde(default = "defaults::p_ky1")]
    pub p_ky1: f64,
    /// The load at which the cornering stiffness peaks, over the nominal load.
    #[serde(default = "defaults::p_ky2")]
    pub p_ky2: f64,
    /// Lateral horizontal shift at nominal load (conicity).
    #[serde(default)]
    pub p_hy1: f64,
    /// Variation of the lateral horizontal shift with load.
    #[serde(default)]
    pub p_hy2: f64,
    /// Lateral vertical shift / Fz at nominal load (ply steer).
    #[serde(default)]
    pub p_vy1: f64,
    /// Variation of the lateral vertical shift with load.
    #[serde(default)]
    pub p_vy2: f64,
    /// Combined slip: slope factor of `G_x_alpha` (how side slip reduces Fx).
    #[serde(default = "defaults::r_bx1")]
    pub r_bx1: f64,
    /// Combined slip: variation of that slope with the slip ratio.
    #[serde(default = "defaults::r_bx2")]
    pub r_bx2: f64,
    /// Combined slip: shape factor of `G_x_alpha`.
    #[serde(default = "defaults::r_cx1")]
    pub r_cx1: f64,
    /// Combined slip: slope factor of `G_y_kappa` (how longitudinal slip reduces Fy).
    #[serde(default = "defaults::r_by1")]
    pub r_by1: f64,
    /// Combined slip: variation of that slope with the slip angle.
    #[serde(default = "defaults::r_by2")]
    pub r_by2: f64,
    /// Combined slip: slip-angle shift of that slope's variation.
    #[serde(default = "defaults::r_by3")]
    pub r_by3: f64,
    /// Combined slip: shape factor of `G_y_kappa`.
    #[serde(default = "defaults::r_cy1")]
    pub r_cy1: f64,
    /// Below this contact speed the low-speed damper acts (fully at rest, fading to zero here), m/s.
    pub low_speed_mps: f64,
    /// Damping ratio of the low-speed damper against a quarter of the vehicle mass.
    pub low_speed_damping_ratio: f64,
}

/// The default lateral and combined-slip coefficients (see [`TireParams`]).
mod defaults {
    pub fn p_cy1() -> f64 {
        1.193
    }
    pub fn p_dy1() -> f64 {
        0.990
    }
    pub fn p_dy2() -> f64 {
        -0.145
    }
    pub fn p_ey1() -> f64 {
        -1.003
    }
    pub fn p_ey2() -> f64 {
        -0.537
    }
    pub fn p_ey3() -> f64 {
        0.0
    }
    pub fn p_ky1() -> f64 {
        14.95
    }
    pub fn p_ky2() -> f64 {
        2.130
    }
    pub fn r_bx1() -> f64 {
        12.35
    }
    pub fn r_bx2() -> f64 {
        -10.77
    }
    pub fn r_cx1() -> f64 {
        1.092
    }
    pub fn r_by1() -> f64 {
        6.461
    }
    pub fn r_by2() -> f64 {
        4.196
    }
    pub fn r_by3() -> f64 {
        -0.015
    }
    pub fn r_cy1() -> f64 {
        1.081
    }
}

/// Largest |slip| the patch deflection may represent (the patch slides beyond it).
pub const MAX_ABS_SLIP: f64 = 1.0;

impl TireParams {
    /// Checks every coefficient's range.
    pub fn check(&self, c: &Checker) -> Result<(), ConfigError> {
        check!(c, range, "tire.", self.nominal_load_n, 100.0, 1e5, "N")?;
        check!(c, range, "tire.", self.p_cx1, 1.0, 2.0, "")?;
        check!(c, range, "tire.", self.p_dx1, 0.1, 3.0, "")?;
        check!(c, range, "tire.", self.p_dx2, -1.0, 1.0, "")?;
        check!(c, range, "tire.", self.p_ex1, -10.0, 1.0, "")?;
        check!(c, range, "tire.", self.p_ex2, -10.0, 10.0, "")?;
        check!(c, range, "tire.", self.p_ex3, -10.0, 10.0, "")?;
        check!(c, range, "tire.", self.p_ex4, -1.0, 1.0, "")?;
        check!(c, range, "tire.", self.p_kx1, 1.0, 100.0, "")?;
        check!(c, range, "tire.", self.p_kx2, -50.0, 50.0, "")?;
        check!(c, range, "tire.", self.p_kx3, -5.0, 5.0, "")?;
        check!(c, range, "tire.", self.p_hx1, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.p_hx2, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.p_vx1, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.p_vx2, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.relaxation_length_long_m, 0.02, 2.0, "m")?;
        check!(c, range, "tire.", self.relaxation_length_lat_m, 0.02, 3.0, "m")?;
        check!(c, range, "tire.", self.p_cy1, 0.5, 2.0, "")?;
        check!(c, range, "tire.", self.p_dy1, 0.1, 3.0, "")?;
        check!(c, range, "tire.", self.p_dy2, -1.0, 1.0, "")?;
        check!(c, range, "tire.", self.p_ey1, -10.0, 1.0, "")?;
        check!(c, range, "tire.", self.p_ey2, -10.0, 10.0, "")?;
        check!(c, range, "tire.", self.p_ey3, -1.0, 1.0, "")?;
        check!(c, range, "tire.", self.p_ky1, 1.0, 100.0, "1/rad")?;
        check!(c, range, "tire.", self.p_ky2, 0.2, 10.0, "")?;
        check!(c, range, "tire.", self.p_hy1, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.p_hy2, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.p_vy1, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.p_vy2, -0.1, 0.1, "")?;
        check!(c, range, "tire.", self.r_bx1, 0.0, 100.0, "")?;
        check!(c, range, "tire.", self.r_bx2, -100.0, 100.0, "")?;
        check!(c, range, "tire.", self.r_cx1, 0.1, 2.0, "")?;
        check!(c, range, "tire.", self.r_by1, 0.0, 100.0, "")?;
        check!(c, range, "tire.", self.r_by2, -100.0, 100.0, "")?;
        check!(c, range, "tire.", self.r_by3, -0.5, 0.5, "")?;
        check!(c, range, "tire.", self.r_cy1, 0.1, 2.0, "")?;
        check!(c, range, "tire.", self.low_speed_mps, 0.05, 5.0, "m/s")?;
        check!(c, range, "tire.", self.low_speed_damping_ratio, 0.0, 1.0, "")?;
        Ok(())
    }

    /// PAC2002 longitudinal pure-slip force Fx0 (N) at slip ratio `kappa` and load
    /// `fz_n`, with peak friction scaled by `friction_scale` (lambda_mu_x).
    #[inline]
    pub fn longitudinal_force_n(&self, kappa: f64, fz_n: f64, friction_scale: f64) -> f64 {
        self.longitudinal_force_and_slip_stiffness_n(kappa, fz_n, friction_scale)
            .0
    }

    /// [`TireParams::longitudinal_force_n`] and, from the same evaluation, the slip
    /// stiffness [`TireParams::slip_stiffness_n`] at `fz_n` (both zero without load), N.
    #[inline]
    fn longitudinal_force_and_slip_stiffness_n(&self, kappa: f64, fz_n: f64, friction_scale: f64) -> (f64, f64) {
        if fz_n <= 0.0 {
            return (0.0, 0.0);
        }
        let (fx, kx) = self.longitudinal_forces_and_slip_stiffnesses_n(
            [kappa],
            [fz_n],
            [self.load_change(fz_n)],
            [friction_scale],
        );
        (fx[0], kx[0])
    }

    /// [`TireParams::longitudinal_force_and_slip_stiffness_n`] of `N` tires at once
    /// (each load positive, `dfz` its [`TireParams::load_change`]), stage by stage
    /// across them ([`magic_formula_n`]).
    #[inline]
    fn longitudinal_forces_and_slip_stiffnesses_n<const N: usize>(
        &self,
        kappa: [f64; N],
        fz_n: [f64; N],
        dfz: [f64; N],
        friction_scale: [f64; N],
    ) -> ([f64; N], [f64; N]) {
        let cx = self.p_cx1;
        let dx = lanes::<N, _>(|k| (self.p_dx1 + self.p_dx2 * dfz[k]) * friction_scale[k] * fz_n[k]);
        let load_decay = lanes::<N, _>(|k| exp(self.p_kx3 * dfz[k]));
        let kx = lanes::<N, _>(|k| fz_n[k] * (self.p_kx1 + self.p_kx2 * dfz[k]) * load_decay[k]);
        let kappa_x = lanes::<N, _>(|k| kappa[k] + (self.p_hx1 + self.p_hx2 * dfz[k]));
        let bk = lanes::<N, _>(|k| kx[k] / (cx * dx[k]) * kappa_x[k]);
        let ex = lanes::<N, _>(|k| {
            let d = dfz[k];
            ((self.p_ex1 + self.p_ex2 * d + self.p_ex3 * d * d) * (1.0 - self.p_ex4 * kappa_x[k].signum())).min(1.0)
        });
        let svx = lanes::<N, _>(|k| fz_n[k] * (self.p_vx1 + self.p_vx2 * dfz[k]) * friction_scale[k]);
        (magic_formula_n(bk, cx, ex, dx, svx), kx)
    }

    /// An upper bound of the Magic Formula's slope dFx/dkappa at any slip, at load
    /// change `dfz` ([`TireParams::load_change`]) with slip stiffness `kx_n`:
    /// `K_x max(1, 1 - E)` with E the most negative curvature factor either side (the
    /// slope is `B C D` times at most `1 - E` for E < 0 and at most 1 for
    /// 0 <= E <= 1, and `B C D = K_x`).
    #[inline]
    fn slope_bound_n(&self, dfz: f64, kx_n: f64) -> f64 {
        let ex = (self.p_ex1 + self.p_ex2 * dfz + self.p_ex3 * dfz * dfz) * (1.0 + self.p_ex4.abs());
        kx_n.max(0.0) * (1.0 - ex.min(0.0))
    }

    /// Longitudinal slip stiffness Kx = dFx/dkappa at zero slip (N per unit slip).
    pub fn slip_stiffness_n(&self, fz_n: f64) -> f64 {
        let dfz = self.load_change(fz_n);
        fz_n * (self.p_kx1 + self.p_kx2 * dfz) * exp(self.p_kx3 * dfz)
    }

    /// PAC2002 lateral pure-slip force Fy0 (N) at slip-angle tangent `tan_alpha`
    /// (positive force for positive `tan_alpha`) and load `fz_n`, with peak friction
    /// scaled by `friction_scale` (lambda_mu_y).
    #[inline]
    pub fn lateral_force_n(&self, tan_alpha: f64, fz_n: f64, friction_scale: f64) -> f64 {
        if fz_n <= 0.0 {
            return 0.0;
        }
        self.lateral_forces_n([tan_alpha], [fz_n], [self.load_change(fz_n)], [friction_scale])[0]
    }

    /// [`TireParams::lateral_force_n`] of `N` tires at once (each load positive, `dfz`
    /// its [`TireParams::load_change`]), stage by stage across them
    /// ([`magic_formula_n`]).
    #[inline]
    fn lateral_forces_n<const N: usize>(
        &self,
        tan_alpha: [f64; N],
        fz_n: [f64; N],
        dfz: [f64; N],
        friction_scale: [f64; N],
    ) -> [f64; N] {
        let cy = self.p_cy1;
        let dy = lanes::<N, _>(|k| self.lateral_friction_coefficient_at(dfz[k]) * friction_scale[k] * fz_n[k]);
        let alpha_y = lanes::<N, _>(|k| tan_alpha[k] + (self.p_hy1 + self.p_hy2 * dfz[k]));
        let ba = lanes::<N, _>(|k| self.cornering_stiffness_n(fz_n[k]) / (cy * dy[k]) * alpha_y[k]);
        let ey =
            lanes::<N, _>(|k| ((self.p_ey1 + self.p_ey2 * dfz[k]) * (1.0 - self.p_ey3 * alpha_y[k].signum())).min(1.0));
        let svy = lanes::<N, _>(|k| fz_n[k] * (self.p_vy1 + self.p_vy2 * dfz[k]) * friction_scale[k]);
        magic_formula_n(ba, cy, ey, dy, svy)
    }

    /// PAC2002's normalised change of load, `dfz = (F_z - F_z0) / F_z0`, which every
    /// load-dependent coefficient takes.
    #[inline]
    fn load_change(&self, fz_n: f64) -> f64 {
        (fz_n - self.nominal_load_n) / self.nominal_load_n
    }

    /// Cornering stiffness Ky = dFy/d(tan alpha) at zero slip (no shifts), N/rad:
    /// `p_ky1 F_z0 sin(2 atan(F_z / (p_ky2 F_z0)))`, evaluated as
    /// `p_ky1 F_z0 2 z / (1 + z^2)` with `z = F_z / (p_ky2 F_z0)` (the same value to
    /// rounding, without the two transcendental calls).
    #[inline]
    pub fn cornering_stiffness_n(&self, fz_n: f64) -> f64 {
        if fz_n <= 0.0 {
            return 0.0;
        }
        let fz0 = self.nominal_load_n;
        let z = fz_n / (self.p_ky2 * fz0);
        self.p_ky1 * fz0 * (2.0 * z / (1.0 + z * z))
    }

    /// Lateral peak friction coefficient at load `fz_n` on the reference surface
    /// (`p_dy1 + p_dy2 dfz`, never negative).
    #[inline]
    pub fn lateral_friction_coefficient(&self, fz_n: f64) -> f64 {
        self.lateral_friction_coefficient_at(self.load_change(fz_n))
    }

    /// [`TireParams::lateral_friction_coefficient`] at load change `dfz`.
    #[inline]
    fn lateral_friction_coefficient_at(&self, dfz: f64) -> f64 {
        (self.p_dy1 + self.p_dy2 * dfz).max(0.0)
    }

    /// The friction ellipse's longitudinal limit at load `fz_n` (load change `dfz`) on
    /// a surface of friction scale `friction_scale`: the peak friction coefficient
    /// `p_dx1 + p_dx2 dfz` (never negative) times the scale and the load, N.
    #[inline]
    fn longitudinal_friction_limit_n(&self, dfz: f64, fz_n: f64, friction_scale: f64) -> f64 {
        (self.p_dx1 + self.p_dx2 * dfz).max(0.0) * friction_scale * fz_n
    }

    /// How much of the low-speed damper acts at contact speed `v_long_mps`: 1 at rest,
    /// falling linearly to 0 at `low_speed_mps` and above.
    #[inline]
    fn low_speed_fade(&self, v_long_mps: f64) -> f64 {
        (1.0 - v_long_mps.abs() * (1.0 / self.low_speed_mps)).max(0.0)
    }

    /// The low-speed damper's full coefficient on a patch of stiffness `stiffness_npm`
    /// against `corner_mass_kg`: `2 zeta sqrt(k m)` (`zeta` = `low_speed_damping_ratio`),
    /// N s/m.
    #[inline]
    pub fn low_speed_damping_nspm(&self, stiffness_npm: f64, corner_mass_kg: f64) -> f64 {
        2.0 * self.low_speed_damping_ratio * (stiffness_npm * corner_mass_kg).sqrt()
    }

    /// PAC2002's combined-slip weighting of the longitudinal force, `G_x_alpha` in
    /// (0, 1], at slip ratio `kappa` and slip-angle tangent `tan_alpha` (1 at zero side
    /// slip): `cos(r_cx1 atan(B tan_alpha))`, `B = r_bx1 cos(atan(r_bx2 kappa))`, the
    /// inner `cos(atan(x))` as `1 / sqrt(1 + x^2)`.
    #[inline]
    pub fn longitudinal_weight(&self, kappa: f64, tan_alpha: f64) -> f64 {
        self.longitudinal_weights([kappa], [tan_alpha])[0]
    }

    /// [`TireParams::longitudinal_weight`] of `N` tires at once.
    #[inline]
    fn longitudinal_weights<const N: usize>(&self, kappa: [f64; N], tan_alpha: [f64; N]) -> [f64; N] {
        let angle = lanes::<N, _>(|k| {
            let b = self.r_bx1 * cos_atan(self.r_bx2 * kappa[k]);
            atan(b * tan_alpha[k])
        });
        lanes::<N, _>(|k| {
            if tan_alpha[k] == 0.0 {
                1.0
            } else {
                cos(self.r_cx1 * angle[k])
            }
        })
    }

    /// PAC2002's combined-slip weighting of the lateral force, `G_y_kappa` in (0, 1],
    /// at slip ratio `kappa` and slip-angle tangent `tan_alpha` (1 at zero slip ratio):
    /// `cos(r_cy1 atan(B kappa))`, `B = r_by1 cos(atan(r_by2 (tan_alpha - r_by3)))`.
    #[inline]
    pub fn lateral_weight(&self, kappa: f64, tan_alpha: f64) -> f64 {
        self.lateral_weights([kappa], [tan_alpha])[0]
    }

    /// [`TireParams::lateral_weight`] of `N` tires at once.
    #[inline]
    fn lateral_weights<const N: usize>(&self, kappa: [f64; N], tan_alpha: [f64; N]) -> [f64; N] {
        let angle = lanes::<N, _>(|k| {
            let b = self.r_by1 * cos_atan(self.r_by2 * (tan_alpha[k] - self.r_by3));
            atan(b * kappa[k])
        });
        lanes::<N, _>(|k| {
            if kappa[k] == 0.0 {
                1.0
            } else {
                cos(self.r_cy1 * angle[k])
            }
        })
    }
}

/// The Magic Formula `D sin(C atan(Bx - E (Bx - atan(Bx)))) + S_V` of `N` tires, from
/// each one's `Bx` (`b_x`), curvature `E`, peak `D` and vertical shift `S_V`, with the
/// shape factor `C` they share: stage by stage across the tires, so that each stage's
/// libm calls are independent of one another and the processor overlaps their
/// latencies (each tire's value is the bits of its own evaluation). The longitudinal and
/// the lateral pure-slip forces both take it, with [`atan`] and [`sin`] (their series
/// below [`series::SERIES_BOUND`]: a straight run's lateral arguments, an undriven wheel's
/// longitudinal ones).
#[inline(always)]
fn magic_formula_n<const N: usize>(b_x: [f64; N], c: f64, e: [f64; N], d: [f64; N], s_v: [f64; N]) -> [f64; N] {
    let atan_bx = lanes::<N, _>(|k| atan(b_x[k]));
    let outer = lanes::<N, _>(|k| atan(b_x[k] - e[k] * (b_x[k] - atan_bx[k])));
    lanes::<N, _>(|k| d[k] * sin(c * outer[k]) + s_v[k])
}

/// `N` values from `f` of their index: one stage of a many-tire evaluation.
#[inline(always)]
fn lanes<const N: usize, T: Copy + Default>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    // A plain loop: `std::array::from_fn`'s general machinery costs more here.
    let mut out = [T::default(); N];
    for (k, value) in out.iter_mut().enumerate() {
        *value = f(k);
    }
    out
}

/// The tire's transient state: contact-patch deflections.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TireState {
    /// Longitudinal deflection u, m (positive when driving).
    pub deflection_long_m: f64,
    /// Lateral deflection, m (positive resists a rightward slide).
    pub deflection_lat_m: f64,
}

/// Inputs to one tire evaluation, all in the contact frame.
#[derive(Debug, Clone, Copy)]
pub struct TireInput {
    /// Wheel spin, rad/s.
    pub omega_radps: f64,
    /// Effective rolling radius, m.
    pub radius_m: f64,
    /// Contact-point speed along the wheel's heading, m/s.
    pub v_long_mps: f64,
    /// Contact-point speed across the wheel (left positive), m/s.
    pub v_lat_mps: f64,
    /// Normal load, N.
    pub fz_n: f64,
    /// Surface friction scale.
    pub friction_scale: f64,
    /// Mass the tire's low-speed damper is tuned against (a quarter of the vehicle), kg.
    pub corner_mass_kg: f64,
}

/// Forces one tire produces.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TireForces {
    /// Longitudinal force along the heading, N.
    pub fx_n: f64,
    /// Lateral force, left positive, N.
    pub fy_n: f64,
    /// The transient slip ratio kappa' the force was computed from.
    pub slip: f64,
}

impl TireState {
    /// Forces from the current deflection state (no state change).
    pub fn forces(&self, p: &TireParams, input: &TireInput) -> TireForces {
        self.forces_and_spin_bound(p, input).0
    }

    /// [`TireState::forces`] and, from the same evaluation, bounds of how stiffly the
    /// longitudinal force answers the wheel's spin (for the wheel-spin update's
    /// stability test; no more transcendental functions than the forces need).
    pub fn forces_and_spin_bound(&self, p: &TireParams, input: &TireInput) -> (TireForces, SpinBound) {
        Self::forces_and_spin_bounds(&[*self], p, &[*input])[0]
    }

    /// [`TireState::forces_and_spin_bound`] of `N` tires of the same parameters at
    /// once (a car's four wheels), stage by stage across them so that their libm calls
    /// overlap: each tire's result is the bits of its own evaluation.
    pub fn forces_and_spin_bounds<const N: usize>(
        states: &[TireState; N],
        p: &TireParams,
        inputs: &[TireInput; N],
    ) -> [(TireForces, SpinBound); N] {
        // Divisions by the parameters are multiplications by their reciprocals, taken
        // once for the N tires.
        let per_sigma_long = 1.0 / p.relaxation_length_long_m;
        let per_sigma_lat = 1.0 / p.relaxation_length_lat_m;
        let fz = inputs.map(|i| i.fz_n);
        // The load change that every load-dependent coefficient takes, once a tire.
        let dfz = fz.map(|fz| p.load_change(fz));
        let friction_scale = inputs.map(|i| i.friction_scale);
        let slip = states.map(|s| s.deflection_long_m * per_sigma_long);
        let tan_alpha = states.map(|s| s.deflection_lat_m * per_sigma_lat);
        let (fx0, slip_stiffness_n) = p.longitudinal_forces_and_slip_stiffnesses_n(slip, fz, dfz, friction_scale);
        // Combined slip (PAC2002): each pure-slip force weighted by the other slip.
        let weight_x = p.longitudinal_weights(slip, tan_alpha);
        let fy0 = p.lateral_forces_n(tan_alpha, fz, dfz, friction_scale);
        let weight_y = p.lateral_weights(slip, tan_alpha);
        let mut out = [(TireForces::default(), SpinBound::default()); N];
        for (k, (input, out)) in inputs.iter().zip(&mut out).enumerate() {
            if input.fz_n <= 0.0 {
                continue;
            }
            let mut bound = SpinBound {
                stiffness_bound_npm: p.slope_bound_n(dfz[k], slip_stiffness_n[k]) * per_sigma_long,
                damping_nspm: 0.0,
            };
            let (mut fx, mut fy) = if tan_alpha[k] == 0.0 {
                (fx0[k], 0.0)
            } else {
                (fx0[k] * weight_x[k], fy0[k] * weight_y[k])
            };
            // Low-speed damper on the patch's slip velocity (Pacejka 2012, sec. 8.6).
            let fade = p.low_speed_fade(input.v_long_mps);
            if fade > 0.0 {
                // The same value as `p.slip_stiffness_n(input.fz_n)`, from the formula's evaluation.
                let kx = slip_stiffness_n[k] * per_sigma_long;
                let ky = p.cornering_stiffness_n(input.fz_n) * per_sigma_lat;
                let cx = p.low_speed_damping_nspm(kx, input.corner_mass_kg);
                let cy = p.low_speed_damping_nspm(ky, input.corner_mass_kg);
                fx += fade * cx * (input.omega_radps * input.radius_m - input.v_long_mps);
                fy += fade * cy * (-input.v_lat_mps);
                bound.damping_nspm = fade * cx;
            }
            // Friction ellipse: the resultant never exceeds the surface's peak friction;
            // longitudinal force has priority (the testbed's subject).
            let fx_max = p.longitudinal_friction_limit_n(dfz[k], input.fz_n, input.friction_scale);
            fx = fx.clamp(-fx_max, fx_max);
            let fy_max = p.lateral_friction_coefficient_at(dfz[k])
                * input.friction_scale
                * input.fz_n
                * (1.0 - (fx / fx_max).powi(2)).max(0.0).sqrt();
            fy = fy.clamp(-fy_max, fy_max);
            *out = (
                TireForces {
                    fx_n: fx,
                    fy_n: fy,
                    slip: slip[k],
                },
                bound,
            );
        }
        out
    }

    /// Advances the deflections over `dt_s` with the wheel's new spin; the relaxation is
    /// integrated exactly for constant slip velocity, so it is stable at any speed.
    pub fn advance(&mut self, p: &TireParams, input: &TireInput, dt_s: f64) {
        let mut state = [*self];
        Self::advance_all(&mut state, p, &[*input], dt_s);
        *self = state[0];
    }

    /// [`TireState::advance`] of `N` tires of the same parameters at once (a car's
    /// four wheels): their relaxations' `exp_m1` calls one after another, so that
    /// their latencies overlap; each tire's deflections are the bits of its own update.
    pub fn advance_all<const N: usize>(
        states: &mut [TireState; N],
        p: &TireParams,
        inputs: &[TireInput; N],
        dt_s: f64,
    ) {
        let speed = inputs.map(|i| i.v_long_mps.abs());
        let (per_sigma_long, per_sigma_lat) = (1.0 / p.relaxation_length_long_m, 1.0 / p.relaxation_length_lat_m);
        let long = lanes::<N, _>(|k| Relaxation::over(speed[k], per_sigma_long, dt_s));
        let lat = lanes::<N, _>(|k| Relaxation::over(speed[k], per_sigma_lat, dt_s));
        // The new deflection, within MAX_ABS_SLIP of the relaxation length.
        let relax = |u: f64, s: f64, r: Relaxation, sigma_m: f64| {
            r.relax(u, s, dt_s)
                .clamp(-MAX_ABS_SLIP * sigma_m, MAX_ABS_SLIP * sigma_m)
        };
        for (k, (state, input)) in states.iter_mut().zip(inputs).enumerate() {
            if input.fz_n <= 0.0 {
                // Airborne: the patch unloads.
                *state = Self::default();
                continue;
            }
            let slip_velocity_long = input.omega_radps * input.radius_m - input.v_long_mps;
            state.deflection_long_m = relax(
                state.deflection_long_m,
                slip_velocity_long,
                long[k],
                p.relaxation_length_long_m,
            );
            state.deflection_lat_m = relax(
                state.deflection_lat_m,
                -input.v_lat_mps,
                lat[k],
                p.relaxation_length_lat_m,
            );
        }
    }
}

/// Bounds of how stiffly a tire's longitudinal force answers its wheel's spin, from
/// [`TireState::forces_and_spin_bound`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpinBound {
    /// An upper bound of the force's slope over the patch deflection at any
    /// deflection, N/m: the Magic Formula's slope bound over sigma_x.
    pub stiffness_bound_npm: f64,
    /// The low-speed damper's coefficient on the slip velocity `omega R - v_x`, N s/m
    /// (zero at and above `low_speed_mps`).
    pub damping_nspm: f64,
}

/// How the longitudinal patch force answers the wheel's spin over one step
/// ([`TireState::spin_coupling`]), for the implicit wheel-spin update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpinCoupling {
    /// Slope of the (clamped) longitudinal force over the patch deflection at the
    /// current deflection, N/m: zero where the force falls or saturates (past the
    /// Magic Formula's peak, at the friction limit).
    pub stiffness_npm: f64,
    /// The low-speed damper's coefficient on the slip velocity, N s/m (zero above
    /// `low_speed_mps` and where the friction limit clamps the force).
    pub damping_nspm: f64,
    /// The deflection's response over the step to the slip velocity `s`, s: over a
    /// step of `dt` the relaxation ([`TireState::advance`]) moves `u` by
    /// `response_s (s - relaxation_rate_ps u)` (`dt` at rest, less at speed).
    pub response_s: f64,
    /// The patch's relaxation rate `|v_x| / sigma_x`, 1/s.
    pub relaxation_rate_ps: f64,
}

impl TireState {
    /// The force's linear response to the wheel's spin over a step of `dt_s`, at the
    /// current deflection and `input` (the step's load and contact speed): the patch
    /// stiffness (the Magic Formula's slope, by a central difference, over sigma_x;
    /// never negative) and the low-speed damper, both zero where the friction limit
    /// clamps the force; and the relaxation's response over the step.
    pub fn spin_coupling(&self, p: &TireParams, input: &TireInput, dt_s: f64) -> SpinCoupling {
        if input.fz_n <= 0.0 {
            return SpinCoupling::default();
        }
        let sigma = p.relaxation_length_long_m;
        let per_sigma = 1.0 / sigma;
        // The same relaxation, slip and damper as `advance` and the forces take.
        let relaxation = Relaxation::over(input.v_long_mps.abs(), per_sigma, dt_s);
        let slip = self.deflection_long_m * per_sigma;
        let (fx, slip_stiffness_n) = p.longitudinal_force_and_slip_stiffness_n(slip, input.fz_n, input.friction_scale);
        const DKAPPA: f64 = 1e-6;
        let slope_n = (p.longitudinal_force_n(slip + DKAPPA, input.fz_n, input.friction_scale)
            - p.longitudinal_force_n(slip - DKAPPA, input.fz_n, input.friction_scale))
            / (2.0 * DKAPPA);
        let fade = p.low_speed_fade(input.v_long_mps);
        let damping_nspm = if fade > 0.0 {
            fade * p.low_speed_damping_nspm(slip_stiffness_n * per_sigma, input.corner_mass_kg)
        } else {
            0.0
        };
        let unclamped_n = fx + damping_nspm * (input.omega_radps * input.radius_m - input.v_long_mps);
        let fx_max_n = p.longitudinal_friction_limit_n(p.load_change(input.fz_n), input.fz_n, input.friction_scale);
        let saturated = unclamped_n.abs() >= fx_max_n;
        SpinCoupling {
            stiffness_npm: if saturated { 0.0 } else { slope_n.max(0.0) * per_sigma },
            damping_nspm: if saturated { 0.0 } else { damping_nspm },
            response_s: relaxation.response_s(dt_s),
            relaxation_rate_ps: relaxation.rate_ps,
        }
    }
}

/// `cos(atan(x))`, as `1 / sqrt(1 + x^2)`.
#[inline]
fn cos_atan(x: f64) -> f64 {
    1.0 / (1.0 + x * x).sqrt()
}

/// Below this relaxation decay over a step (`|v| dt / sigma`), the patch is taken at
/// rest: its deflection integrates the slip velocity, `u + s dt` (the exponential's
/// limit, without dividing by a vanishing rate).
const RELAXATION_REST_LIMIT: f64 = 1e-9;

/// The patch's relaxation `du/dt = s - rate u` (`rate = |v_x| / sigma`) over one step
/// of `dt`: its rate and, away from rest ([`RELAXATION_REST_LIMIT`]), the decay
/// `exp(-rate dt) - 1`. One evaluation serves the deflection's update
/// ([`Relaxation::relax`]) and the spin coupling's response
/// ([`Relaxation::response_s`]).
#[derive(Debug, Clone, Copy, Default)]
struct Relaxation {
    rate_ps: f64,
    /// `None` at (near) rest.
    decay_m1: Option<f64>,
}

impl Relaxation {
    /// At contact speed `speed_mps` (not negative) and relaxation length `1 / per_sigma_pm`.
    #[inline]
    fn over(speed_mps: f64, per_sigma_pm: f64, dt_s: f64) -> Self {
        let rate_ps = speed_mps * per_sigma_pm;
        let at_rest = rate_ps * dt_s < RELAXATION_REST_LIMIT;
        Self {
            rate_ps,
            decay_m1: (!at_rest).then(|| expm1(-rate_ps * dt_s)),
        }
    }

    /// The deflection after the step from `u` under slip velocity `s`, exact for
    /// constant `s` (at rest, `u + s dt`).
    #[inline]
    fn relax(self, u: f64, s: f64, dt_s: f64) -> f64 {
        match self.decay_m1 {
            None => u + s * dt_s,
            Some(decay_m1) => u * (1.0 + decay_m1) - s / self.rate_ps * decay_m1,
        }
    }

    /// The deflection's response over the step to the slip velocity, s: `dt` at rest,
    /// else `(1 - exp(-rate dt)) / rate`.
    #[inline]
    fn response_s(self, dt_s: f64) -> f64 {
        match self.decay_m1 {
            None => dt_s,
            Some(decay_m1) => -decay_m1 / self.rate_ps,
        }
    }
}

// The plain PAC2002 evaluation the tests take as the reference.
#[cfg(test)]
mod textbook;

#[cfg(test)]
mod tests;
