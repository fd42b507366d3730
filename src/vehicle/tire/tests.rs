//! The tire's unit tests: its slopes, peaks, combined-slip weights and transient slip.

use super::*;

pub(crate) fn params() -> TireParams {
    TireParams {
        nominal_load_n: 3000.0,
        p_cx1: 1.65,
        p_dx1: 1.0,
        p_dx2: 0.0,
        p_ex1: -0.5,
        p_ex2: 0.0,
        p_ex3: 0.0,
        p_ex4: 0.0,
        p_kx1: 12.0,
        p_kx2: 10.0,
        p_kx3: -0.6,
        p_hx1: 0.0,
        p_hx2: 0.0,
        p_vx1: 0.0,
        p_vx2: 0.0,
        relaxation_length_long_m: 0.25,
        relaxation_length_lat_m: 0.5,
        p_cy1: defaults::p_cy1(),
        p_dy1: defaults::p_dy1(),
        p_dy2: defaults::p_dy2(),
        p_ey1: defaults::p_ey1(),
        p_ey2: defaults::p_ey2(),
        p_ey3: defaults::p_ey3(),
        p_ky1: defaults::p_ky1(),
        p_ky2: defaults::p_ky2(),
        p_hy1: 0.0,
        p_hy2: 0.0,
        p_vy1: 0.0,
        p_vy2: 0.0,
        r_bx1: defaults::r_bx1(),
        r_bx2: defaults::r_bx2(),
        r_cx1: defaults::r_cx1(),
        r_by1: defaults::r_by1(),
        r_by2: defaults::r_by2(),
        r_by3: defaults::r_by3(),
        r_cy1: defaults::r_cy1(),
        low_speed_mps: 1.0,
        low_speed_damping_ratio: 0.5,
    }
}

/// Near zero slip the Magic Formula's slope equals the slip stiffness Kx = B C D.
#[test]
fn small_slip_slope_is_slip_stiffness() {
    let p = params();
    for fz in [1500.0, 3000.0, 4500.0] {
        let k = 1e-6;
        let slope = (p.longitudinal_force_n(k, fz, 1.0) - p.longitudinal_force_n(-k, fz, 1.0)) / (2.0 * k);
        let kx = p.slip_stiffness_n(fz);
        assert!((slope - kx).abs() / kx < 1e-4, "{slope} vs {kx}");
    }
}

/// The peak force is mu Fz, scaled by the surface.
#[test]
fn peak_force_is_friction_times_load() {
    let p = params();
    let peak = (0..2000)
        .map(|i| p.longitudinal_force_n(i as f64 * 1e-3, 3000.0, 0.6))
        .fold(0.0, f64::max);
    assert!((peak - 0.6 * 3000.0).abs() < 1.0, "{peak}");
}

/// Near zero slip angle the lateral Magic Formula's slope equals the cornering
/// stiffness Ky = B C D = p_ky1 Fz0 sin(2 atan(Fz / (p_ky2 Fz0))), which peaks at
/// Fz = p_ky2 Fz0.
#[test]
fn small_slip_angle_slope_is_cornering_stiffness() {
    let p = params();
    for fz in [1500.0, 3000.0, 4500.0] {
        let a = 1e-6;
        let slope = (p.lateral_force_n(a, fz, 1.0) - p.lateral_force_n(-a, fz, 1.0)) / (2.0 * a);
        let ky = p.cornering_stiffness_n(fz);
        let expected = p.p_ky1 * 3000.0 * (2.0 * (fz / (p.p_ky2 * 3000.0)).atan()).sin();
        assert!((slope - ky).abs() / ky < 1e-4, "{slope} vs {ky}");
        assert!((ky - expected).abs() < 1e-9);
    }
    let peak_load = p.p_ky2 * p.nominal_load_n;
    let at_peak = p.cornering_stiffness_n(peak_load);
    assert!((at_peak - p.p_ky1 * p.nominal_load_n).abs() < 1e-6);
    assert!(p.cornering_stiffness_n(0.9 * peak_load) < at_peak && p.cornering_stiffness_n(1.1 * peak_load) < at_peak);
}

/// The lateral force is odd in the slip angle (no shifts), and its peak is
/// mu_y Fz (mu_y = p_dy1 + p_dy2 dfz), scaled by the surface.
#[test]
fn lateral_peak_is_friction_times_load() {
    let p = params();
    for fz in [2000.0, 3000.0, 4000.0] {
        let peak = (0..3000)
            .map(|i| p.lateral_force_n(i as f64 * 1e-3, fz, 0.7))
            .fold(0.0, f64::max);
        let mu = p.p_dy1 + p.p_dy2 * (fz - 3000.0) / 3000.0;
        assert!((peak - 0.7 * mu * fz).abs() < 1e-3 * fz, "{peak} vs {}", 0.7 * mu * fz);
        assert_eq!(p.lateral_force_n(0.05, fz, 1.0), -p.lateral_force_n(-0.05, fz, 1.0));
    }
}

/// Combined slip: each weighting is 1 without the other slip and falls as the
/// other slip grows, so side slip lowers the longitudinal force and longitudinal
/// slip the lateral force.
#[test]
fn combined_slip_weights_fall_with_the_other_slip() {
    let p = params();
    assert_eq!(p.longitudinal_weight(0.05, 0.0), 1.0);
    assert_eq!(p.lateral_weight(0.0, 0.05), 1.0);
    let mut last = (1.0, 1.0);
    for k in 1..20 {
        let s = 0.01 * k as f64;
        let gx = p.longitudinal_weight(0.05, s);
        let gy = p.lateral_weight(s, 0.05);
        assert!(gx < last.0 && gx > 0.0, "G_x_alpha at {s}: {gx}");
        assert!(gy < last.1 && gy > 0.0, "G_y_kappa at {s}: {gy}");
        last = (gx, gy);
    }
    // Through the state: a patch deflected both ways gives less of each force than
    // either pure slip.
    let input = TireInput {
        omega_radps: 10.0 / 0.3,
        radius_m: 0.3,
        v_long_mps: 10.0,
        v_lat_mps: 0.0,
        fz_n: 3000.0,
        friction_scale: 1.0,
        corner_mass_kg: 300.0,
    };
    let both = TireState {
        deflection_long_m: 0.05 * p.relaxation_length_long_m,
        deflection_lat_m: 0.05 * p.relaxation_length_lat_m,
    }
    .forces(&p, &input);
    assert!(both.fx_n < p.longitudinal_force_n(0.05, 3000.0, 1.0));
    assert!(both.fy_n < p.lateral_force_n(0.05, 3000.0, 1.0));
    assert!(both.fx_n > 0.0 && both.fy_n > 0.0);
}

/// In steady rolling at speed the transient slip converges to the slip ratio.
#[test]
fn transient_slip_converges_to_slip_ratio() {
    let p = params();
    let mut s = TireState::default();
    let input = TireInput {
        omega_radps: 10.2 / 0.3,
        radius_m: 0.3,
        v_long_mps: 10.0,
        v_lat_mps: 0.0,
        fz_n: 3000.0,
        friction_scale: 1.0,
        corner_mass_kg: 300.0,
    };
    for _ in 0..1000 {
        s.advance(&p, &input, 1e-3);
    }
    let f = s.forces(&p, &input);
    assert!((f.slip - 0.02).abs() < 1e-9, "{}", f.slip);
}
