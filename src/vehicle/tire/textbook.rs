//! PAC2002 as the textbook writes it: one plain scalar function per force and weight,
//! each formula as in Pacejka (2012), "Tire and Vehicle Dynamics", 3rd ed., sec. 4.3.2,
//! with its equation numbers there, evaluated with f64's std `atan`, `sin`, `cos` and
//! `exp`. The tests take it as the reference for the fast evaluation of [`super`]
//! (stage by stage across tires, the `libm` crate's functions and their series, and
//! algebraic shortcuts such as `cos(atan(x)) = 1 / sqrt(1 + x^2)`).
//!
//! The book's equations are MF-Tyre 6.1's; for the terms here they are PAC2002's but
//! for the cornering stiffness, which is given in PAC2002's form. What this crate does
//! not model is taken at its neutral value: camber zero (`gamma = 0`, so every camber
//! term vanishes), no inflation-pressure terms (`dp_i = 0`), no turn slip
//! (`zeta_i = 1`), every scaling factor `lambda` 1 but the friction scales
//! `lambda_mu_x` and `lambda_mu_y` (`friction_scale`), the book's small `epsilon` in
//! `B = K / (C D + epsilon)` zero (PAC2002 has none), the forward speed positive (so
//! `alpha* = tan(alpha)`, eq. 4.E3), and the coefficients [`TireParams`] leaves out
//! zero, each named where it would enter.
//!
//! The sign function `sgn` is `f64::signum` (1 at +0); where it matters, at a shifted
//! slip of exactly zero, its argument is multiplied by zero.

use super::TireParams;

/// The normalised change of load `df_z = (F_z - F_z0) / F_z0` (4.E2a, `lambda_Fz0` = 1).
pub fn load_change(p: &TireParams, fz_n: f64) -> f64 {
    let fz0 = p.nominal_load_n; // F'_z0 = lambda_Fz0 F_z0 (4.E1)
    (fz_n - fz0) / fz0
}

/// The longitudinal slip stiffness
/// `K_xkappa = F_z (p_Kx1 + p_Kx2 df_z) exp(p_Kx3 df_z)` (4.E15), N per unit slip.
pub fn slip_stiffness(p: &TireParams, fz_n: f64) -> f64 {
    let dfz = load_change(p, fz_n);
    fz_n * (p.p_kx1 + p.p_kx2 * dfz) * (p.p_kx3 * dfz).exp()
}

/// The longitudinal force at pure slip, `F_x0 = D_x sin(C_x atan(B_x kappa_x - E_x
/// (B_x kappa_x - atan(B_x kappa_x)))) + S_Vx` (4.E9 to 4.E18), N, at slip ratio
/// `kappa`, load `fz_n` and friction scale `lambda_mu_x`.
pub fn longitudinal_force_pure(p: &TireParams, kappa: f64, fz_n: f64, lambda_mu_x: f64) -> f64 {
    let dfz = load_change(p, fz_n);
    let s_hx = p.p_hx1 + p.p_hx2 * dfz; // S_Hx (4.E17)
    let kappa_x = kappa + s_hx; // kappa_x (4.E10)
    let c_x = p.p_cx1; // C_x (4.E11)
    let mu_x = (p.p_dx1 + p.p_dx2 * dfz) * lambda_mu_x; // mu_x (4.E13), p_Dx3 gamma^2 = 0
    let d_x = mu_x * fz_n; // D_x (4.E12)
    let e_x = ((p.p_ex1 + p.p_ex2 * dfz + p.p_ex3 * dfz * dfz) * (1.0 - p.p_ex4 * kappa_x.signum())).min(1.0); // E_x <= 1 (4.E14)
    let k_x = slip_stiffness(p, fz_n); // K_xkappa (4.E15)
    let b_x = k_x / (c_x * d_x); // B_x (4.E16)
    let s_vx = fz_n * (p.p_vx1 + p.p_vx2 * dfz) * lambda_mu_x; // S_Vx (4.E18)
    let bk = b_x * kappa_x;
    d_x * (c_x * (bk - e_x * (bk - bk.atan())).atan()).sin() + s_vx // F_x0 (4.E9)
}

/// The cornering stiffness `K_yalpha = p_Ky1 F_z0 sin(2 atan(F_z / (p_Ky2 F_z0)))`
/// (PAC2002's form of 4.E25, its camber factor `1 - p_Ky3 |gamma|` 1), N/rad.
pub fn cornering_stiffness(p: &TireParams, fz_n: f64) -> f64 {
    let fz0 = p.nominal_load_n;
    p.p_ky1 * fz0 * (2.0 * (fz_n / (p.p_ky2 * fz0)).atan()).sin()
}

/// The lateral force at pure side slip, `F_y0 = D_y sin(C_y atan(B_y alpha_y - E_y
/// (B_y alpha_y - atan(B_y alpha_y)))) + S_Vy` (4.E19 to 4.E29), N, at slip-angle
/// tangent `tan_alpha`, load `fz_n` and friction scale `lambda_mu_y`.
pub fn lateral_force_pure(p: &TireParams, tan_alpha: f64, fz_n: f64, lambda_mu_y: f64) -> f64 {
    let dfz = load_change(p, fz_n);
    let s_hy = p.p_hy1 + p.p_hy2 * dfz; // S_Hy (4.E27), p_Hy3 gamma = 0
    let alpha_y = tan_alpha + s_hy; // alpha_y (4.E20)
    let c_y = p.p_cy1; // C_y (4.E21)
    let mu_y = (p.p_dy1 + p.p_dy2 * dfz) * lambda_mu_y; // mu_y (4.E23), p_Dy3 gamma^2 = 0
    let d_y = mu_y * fz_n; // D_y (4.E22)
    let e_y = ((p.p_ey1 + p.p_ey2 * dfz) * (1.0 - p.p_ey3 * alpha_y.signum())).min(1.0); // E_y <= 1 (4.E24), p_Ey4 gamma = 0
    let k_y = cornering_stiffness(p, fz_n); // K_yalpha (4.E25)
    let b_y = k_y / (c_y * d_y); // B_y (4.E26)
    let s_vy = fz_n * (p.p_vy1 + p.p_vy2 * dfz) * lambda_mu_y; // S_Vy (4.E29), S_Vygamma = 0 (4.E28)
    let ba = b_y * alpha_y;
    d_y * (c_y * (ba - e_y * (ba - ba.atan())).atan()).sin() + s_vy // F_y0 (4.E19)
}

/// The combined-slip weighting `cos(C atan(B x - E (B x - atan(B x))))` of PAC2002's
/// `G_xalpha` and `G_ykappa` (4.E51, 4.E52, 4.E59, 4.E60) at `x`.
fn weighting_cosine(b: f64, c: f64, e: f64, x: f64) -> f64 {
    let bx = b * x;
    (c * (bx - e * (bx - bx.atan())).atan()).cos()
}

/// The weighting of the longitudinal force by side slip,
/// `G_xalpha = cos(C_xalpha atan(B_xalpha alpha_S - ...)) / G_xalpha0`
/// (4.E51 to 4.E57), at slip ratio `kappa` and slip-angle tangent `tan_alpha`.
pub fn longitudinal_weight(p: &TireParams, kappa: f64, tan_alpha: f64) -> f64 {
    let e_xa = 0.0; // E_xalpha = r_Ex1 + r_Ex2 df_z (4.E56): not modelled
    let s_hxa = 0.0; // S_Hxalpha = r_Hx1 (4.E57): not modelled
    let c_xa = p.r_cx1; // C_xalpha (4.E55)
    let b_xa = p.r_bx1 * (p.r_bx2 * kappa).atan().cos(); // B_xalpha (4.E54), r_Bx3 gamma^2 = 0
    let alpha_s = tan_alpha + s_hxa; // alpha_S (4.E53)
    let g_xa0 = weighting_cosine(b_xa, c_xa, e_xa, s_hxa); // G_xalpha0 (4.E52)
    weighting_cosine(b_xa, c_xa, e_xa, alpha_s) / g_xa0 // G_xalpha (4.E51)
}

/// The weighting of the lateral force by longitudinal slip,
/// `G_ykappa = cos(C_ykappa atan(B_ykappa kappa_S - ...)) / G_ykappa0`
/// (4.E59 to 4.E65), at slip ratio `kappa` and slip-angle tangent `tan_alpha`.
pub fn lateral_weight(p: &TireParams, kappa: f64, tan_alpha: f64) -> f64 {
    let e_yk = 0.0; // E_ykappa = r_Ey1 + r_Ey2 df_z (4.E64): not modelled
    let s_hyk = 0.0; // S_Hykappa = r_Hy1 + r_Hy2 df_z (4.E65): not modelled
    let c_yk = p.r_cy1; // C_ykappa (4.E63)
    let b_yk = p.r_by1 * (p.r_by2 * (tan_alpha - p.r_by3)).atan().cos(); // B_ykappa (4.E62), r_By4 gamma^2 = 0
    let kappa_s = kappa + s_hyk; // kappa_S (4.E61)
    let g_yk0 = weighting_cosine(b_yk, c_yk, e_yk, s_hyk); // G_ykappa0 (4.E60)
    weighting_cosine(b_yk, c_yk, e_yk, kappa_s) / g_yk0 // G_ykappa (4.E59)
}

/// The longitudinal force at combined slip, `F_x = G_xalpha F_x0` (4.E50), N.
pub fn longitudinal_force(p: &TireParams, kappa: f64, tan_alpha: f64, fz_n: f64, lambda_mu_x: f64) -> f64 {
    longitudinal_weight(p, kappa, tan_alpha) * longitudinal_force_pure(p, kappa, fz_n, lambda_mu_x)
}

/// The lateral force at combined slip, `F_y = G_ykappa F_y0 + S_Vykappa` (4.E58), N,
/// the slip-induced side force `S_Vykappa` (4.E66, 4.E67) not modelled.
pub fn lateral_force(p: &TireParams, kappa: f64, tan_alpha: f64, fz_n: f64, lambda_mu_y: f64) -> f64 {
    let s_vyk = 0.0; // S_Vykappa (4.E66): not modelled
    lateral_weight(p, kappa, tan_alpha) * lateral_force_pure(p, tan_alpha, fz_n, lambda_mu_y) + s_vyk
}

/// The fast evaluation checked against this one over a grid.
mod tests {
    use super::super::tests::params;
    use super::super::{TireInput, TireParams, TireState};

    /// How far a fast value lies from the textbook's: the difference relative to
    /// `max(|reference|, 1)` (relative for forces in N and stiffnesses, absolute for
    /// the weights, which are at most 1).
    fn deviation(fast: f64, reference: f64) -> f64 {
        (fast - reference).abs() / reference.abs().max(1.0)
    }

    /// The agreement claimed: the largest [`deviation`] over the grid.
    const TOLERANCE: f64 = 1e-12;

    /// The worst deviation of a family of values, and where it happened.
    #[derive(Debug, Default)]
    struct Worst {
        deviation: f64,
        at: String,
        count: usize,
    }

    impl Worst {
        fn add(&mut self, fast: f64, reference: f64, at: impl FnOnce() -> String) {
            assert!(
                fast.is_finite() && reference.is_finite(),
                "{} vs {reference}: {}",
                fast,
                at()
            );
            self.count += 1;
            let d = deviation(fast, reference);
            if d > self.deviation || self.at.is_empty() {
                self.deviation = self.deviation.max(d);
                self.at = at();
            }
        }

        fn check(&self, what: &str) -> f64 {
            eprintln!(
                "{what}: worst deviation {:e} of {} values, at {}",
                self.deviation, self.count, self.at
            );
            assert!(
                self.deviation <= TOLERANCE,
                "{what}: {:e} at {}",
                self.deviation,
                self.at
            );
            self.deviation
        }
    }

    /// Slip ratios and slip-angle tangents, both signs: zero; `log_per_decade` a decade
    /// from 1e-12 to 1 (a straight run's slip angles take the short series); equal
    /// steps, `linear_steps` of them, up to the patch's limit 1; and either side of the
    /// series' bounds.
    fn slips(log_per_decade: usize, linear_steps: usize) -> Vec<f64> {
        let mut out = vec![0.0];
        for i in 0..=12 * log_per_decade {
            out.push(10f64.powf(-12.0 + i as f64 / log_per_decade as f64));
        }
        for i in 1..=linear_steps {
            out.push(i as f64 / linear_steps as f64);
        }
        // Either side of the series' bounds, 1e-3 and 1/16.
        out.extend([0.999e-3, 1.001e-3, 0.0624, 0.0626]);
        let negative: Vec<f64> = out.iter().skip(1).map(|s| -s).collect();
        out.extend(negative);
        out
    }

    /// Loads from a hundredth of the nominal load to three times it, N.
    const LOAD_FACTORS: [f64; 8] = [0.01, 0.1, 0.5, 0.9, 1.0, 1.3, 2.0, 3.0];

    /// Friction scales (`lambda_mu`): ice to a grippy surface.
    const FRICTION_SCALES: [f64; 4] = [0.1, 0.5, 1.0, 1.2];

    /// The parameter sets: the unit tests', the three vehicles' files, and one with
    /// every shift, load and asymmetry term this crate models set (so that each term
    /// of the formulas is exercised).
    fn parameter_sets() -> Vec<(&'static str, TireParams)> {
        let from_file = |text: &str| -> TireParams {
            let doc: toml::Value = toml::from_str(text).expect("a vehicle file");
            doc["tire"].clone().try_into().expect("its tire table")
        };
        let mut every_term = params();
        every_term.p_dx2 = -0.05;
        every_term.p_ex2 = 0.3;
        every_term.p_ex3 = -0.2;
        every_term.p_ex4 = 0.1;
        every_term.p_hx1 = 0.002;
        every_term.p_hx2 = -0.001;
        every_term.p_vx1 = 0.01;
        every_term.p_vx2 = -0.005;
        every_term.p_ey3 = 0.2;
        every_term.p_hy1 = 0.003;
        every_term.p_hy2 = 0.002;
        every_term.p_vy1 = 0.02;
        every_term.p_vy2 = -0.01;
        vec![
            ("unit tests'", params()),
            ("e2o", from_file(include_str!("../../../vehicles/e2o.toml"))),
            ("leaf-2016", from_file(include_str!("../../../vehicles/leaf-2016.toml"))),
            ("e-van", from_file(include_str!("../../../vehicles/e-van.toml"))),
            ("every term", every_term),
        ]
    }

    /// The pure-slip forces `F_x0`, `F_y0`, the stiffnesses `K_x`, `K_y` and the
    /// combined-slip weights `G_xalpha`, `G_ykappa` of the fast evaluation
    /// ([`TireParams::longitudinal_force_n`] and its siblings) agree with the
    /// textbook's within [`TOLERANCE`] of `max(|textbook|, 1)` at every point of a
    /// grid of slips (zero, 1e-12 to 1, both signs), loads (0.01 to 3 times nominal),
    /// friction scales (0.1 to 1.2) and five parameter sets (camber is not modelled).
    #[test]
    fn pure_slip_and_weights_agree_with_the_textbook() {
        let slips = slips(10, 200);
        let (mut fx0, mut fy0, mut kx, mut ky, mut gx, mut gy) = Default::default();
        for (name, p) in parameter_sets() {
            for load in LOAD_FACTORS {
                let fz = load * p.nominal_load_n;
                kx_ky(&p, fz, &mut kx, &mut ky, name);
                for &s in &slips {
                    for mu in FRICTION_SCALES {
                        let at = || format!("{name}, slip {s:e}, Fz {fz} N, scale {mu}");
                        Worst::add(
                            &mut fx0,
                            p.longitudinal_force_n(s, fz, mu),
                            super::longitudinal_force_pure(&p, s, fz, mu),
                            at,
                        );
                        Worst::add(
                            &mut fy0,
                            p.lateral_force_n(s, fz, mu),
                            super::lateral_force_pure(&p, s, fz, mu),
                            at,
                        );
                    }
                }
            }
            let coarse = self::slips(3, 40);
            for &kappa in &coarse {
                for &tan_alpha in &coarse {
                    let at = || format!("{name}, kappa {kappa:e}, tan alpha {tan_alpha:e}");
                    Worst::add(
                        &mut gx,
                        p.longitudinal_weight(kappa, tan_alpha),
                        super::longitudinal_weight(&p, kappa, tan_alpha),
                        at,
                    );
                    Worst::add(
                        &mut gy,
                        p.lateral_weight(kappa, tan_alpha),
                        super::lateral_weight(&p, kappa, tan_alpha),
                        at,
                    );
                }
            }
        }
        fx0.check("F_x0");
        fy0.check("F_y0");
        kx.check("K_x");
        ky.check("K_y");
        gx.check("G_xalpha");
        gy.check("G_ykappa");
    }

    /// The crate's friction ellipse (not PAC2002's), as [`TireState::forces`] applies
    /// it to the weighted forces: `|F_x|` within `mu_x F_z`, `|F_y|` within what the
    /// ellipse leaves of `mu_y F_z`.
    fn friction_ellipse(p: &TireParams, fx: f64, fy: f64, fz: f64, scale: f64) -> (f64, f64) {
        let dfz = super::load_change(p, fz);
        let fx_max = (p.p_dx1 + p.p_dx2 * dfz).max(0.0) * scale * fz;
        let fx = fx.clamp(-fx_max, fx_max);
        let fy_max = (p.p_dy1 + p.p_dy2 * dfz).max(0.0) * scale * fz * (1.0 - (fx / fx_max).powi(2)).max(0.0).sqrt();
        (fx, fy.clamp(-fy_max, fy_max))
    }

    /// Through the tire's state: the forces of [`TireState::forces_and_spin_bounds`]
    /// (four tires at once, each at its own load) at speed (no low-speed damper) are
    /// the textbook's combined-slip forces `G_xalpha F_x0` and `G_ykappa F_y0` within
    /// the crate's friction ellipse, within [`TOLERANCE`] of `max(|textbook|, 1)`,
    /// over a grid of slip ratios and slip-angle tangents (zero, 1e-12 to 1, both
    /// signs), eight loads, four friction scales and five parameter sets; and
    /// [`TireState::forces`] of each tire alone gives the same bits. At a slip angle
    /// of exactly zero the crate takes no lateral force even with conicity or ply
    /// steer (`p_hy1`, `p_vy1`; zero in every vehicle file), where PAC2002 gives
    /// `G_ykappa F_y0` at the shift.
    #[test]
    fn combined_forces_agree_with_the_textbook() {
        let grid = slips(2, 20);
        let (mut fx, mut fy) = (Worst::default(), Worst::default());
        for (name, p) in parameter_sets() {
            for &kappa in &grid {
                for &tan_alpha in &grid {
                    let state = TireState {
                        deflection_long_m: kappa * p.relaxation_length_long_m,
                        deflection_lat_m: tan_alpha * p.relaxation_length_lat_m,
                    };
                    // The slips the state stands for, as the fast evaluation takes them.
                    let kappa = state.deflection_long_m * (1.0 / p.relaxation_length_long_m);
                    let tan_alpha = state.deflection_lat_m * (1.0 / p.relaxation_length_lat_m);
                    for mu in FRICTION_SCALES {
                        for loads in LOAD_FACTORS.chunks_exact(4) {
                            let inputs: [TireInput; 4] = std::array::from_fn(|k| TireInput {
                                omega_radps: 20.0 / 0.3,
                                radius_m: 0.3,
                                v_long_mps: 20.0,
                                v_lat_mps: 0.0,
                                fz_n: loads[k] * p.nominal_load_n,
                                friction_scale: mu,
                                corner_mass_kg: 300.0,
                            });
                            let together = TireState::forces_and_spin_bounds(&[state; 4], &p, &inputs);
                            for (input, (forces, _)) in inputs.iter().zip(together) {
                                assert_eq!(forces, state.forces(&p, input), "one tire alone");
                                assert_eq!(forces.slip.to_bits(), kappa.to_bits());
                                let fz = input.fz_n;
                                let mut reference_fy = super::lateral_force(&p, kappa, tan_alpha, fz, mu);
                                if tan_alpha == 0.0 {
                                    assert_eq!(forces.fy_n, 0.0);
                                    reference_fy = 0.0;
                                }
                                let (rx, ry) = friction_ellipse(
                                    &p,
                                    super::longitudinal_force(&p, kappa, tan_alpha, fz, mu),
                                    reference_fy,
                                    fz,
                                    mu,
                                );
                                let at = || {
                                    format!("{name}, kappa {kappa:e}, tan alpha {tan_alpha:e}, Fz {fz} N, scale {mu}")
                                };
                                fx.add(forces.fx_n, rx, at);
                                fy.add(forces.fy_n, ry, at);
                            }
                        }
                    }
                }
            }
        }
        fx.check("F_x");
        fy.check("F_y");
    }

    fn kx_ky(p: &TireParams, fz: f64, kx: &mut Worst, ky: &mut Worst, name: &str) {
        kx.add(p.slip_stiffness_n(fz), super::slip_stiffness(p, fz), || {
            format!("{name}, Fz {fz} N")
        });
        ky.add(p.cornering_stiffness_n(fz), super::cornering_stiffness(p, fz), || {
            format!("{name}, Fz {fz} N")
        });
    }
}
