//! A wheel's spin over one physics step: the update under a torque with Coulomb friction
//! torques (brakes, rolling resistance), and the stability number that decides whether
//! the explicit update may be taken or the linearly implicit one is needed.

/// The explicit wheel-spin update is stable while its stability number
/// ([`stability_number`]) is below 1; up to this fraction of that bound the step
/// takes it (as the default e2o at 1 kHz always does), past it the implicit update.
pub const EXPLICIT_SPIN_STABILITY_LIMIT: f64 = 0.75;

/// Spin update with Coulomb friction torques (brake, rolling resistance): the free
/// update under `torque_nm`, then up to `friction_nm` opposing the spin; a wheel that
/// the friction can stop within the step stops (and holds) instead of reversing.
/// Returns the new spin, rad/s.
pub fn spin(omega_radps: f64, torque_nm: f64, friction_nm: f64, inertia_kgm2: f64, dt_s: f64) -> f64 {
    // One division for both torques.
    let dt_per_inertia = dt_s / inertia_kgm2;
    let free = omega_radps + torque_nm * dt_per_inertia;
    let friction_dw = friction_nm * dt_per_inertia;
    if free.abs() <= friction_dw {
        0.0
    } else {
        free - friction_dw * free.signum()
    }
}

/// The wheel-spin update's stability number: the explicit update (the spin under the
/// torques at the step's start, then the patch deflection under the new spin) is
/// stable while this is below 1. For `J dw/dt = -b w - R K u`, `du/dt = R w - r u`
/// (`b`: the damping of the spin by the low-speed damper `R^2 c` and the motor's
/// slope, N m s/rad; `R^2 K`: the patch stiffness seen at the wheel, N m; the
/// relaxation `e = exp(-r dt)`, `phi = (1 - e) / r`) the step's map is stable iff
/// `(phi dt R^2 K / J + (1 + e) dt b / J) / (2 (1 + e)) < 1`; this bounds it from above
/// by `(response_bound_s dt R^2 K / J + dt b / J) / 2` (with `phi <= response_bound_s`).
pub fn stability_number(
    dt_s: f64,
    inertia_kgm2: f64,
    damping_nmspr: f64,
    stiffness_nm: f64,
    response_bound_s: f64,
) -> f64 {
    0.5 * dt_s * (response_bound_s * stiffness_nm + damping_nmspr) / inertia_kgm2
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without friction the update is explicit Euler, `w + T dt / J`.
    #[test]
    fn a_free_wheel_spins_up_at_torque_over_inertia() {
        let w = spin(10.0, 50.0, 0.0, 1.25, 1e-3);
        assert!((w - (10.0 + 50.0 * 1e-3 / 1.25)).abs() < 1e-15);
    }

    /// A friction torque slows the wheel by `F dt / J` and never reverses it: a wheel
    /// it could stop within the step stops and holds, either way round.
    #[test]
    fn friction_stops_a_wheel_and_never_reverses_it() {
        let (j, dt) = (1.0, 1e-3);
        assert!((spin(10.0, 0.0, 100.0, j, dt) - 9.9).abs() < 1e-12);
        assert!((spin(-10.0, 0.0, 100.0, j, dt) + 9.9).abs() < 1e-12);
        assert_eq!(spin(0.05, 0.0, 100.0, j, dt), 0.0);
        assert_eq!(spin(-0.05, 0.0, 100.0, j, dt), 0.0);
        // A torque the friction outweighs does not start a wheel at rest.
        assert_eq!(spin(0.0, 80.0, 100.0, j, dt), 0.0);
        assert!(spin(0.0, 120.0, 100.0, j, dt) > 0.0);
    }

    /// The stability number bounds the explicit map's spectral radius: for the wheel
    /// and its patch (`J dw/dt = -b w - R K u`, `du/dt = R w - r u`) stepped
    /// explicitly in the spin and exactly in the deflection, every case whose number
    /// is below 1 has both eigenvalues of the step's map within the unit circle, and
    /// cases far past 1 are unstable.
    #[test]
    fn the_stability_number_bounds_the_explicit_map() {
        let (j, radius, dt) = (1.0_f64, 0.3_f64, 1e-3_f64);
        let mut below = 0;
        let mut unstable_far_above = 0;
        for &k in &[1e3, 1e5, 1e6, 3e6, 1e7, 3e7, 1e8] {
            for &b in &[0.0, 10.0, 300.0, 1000.0, 3000.0, 10_000.0] {
                for &r in &[0.0, 10.0, 1e3, 1e4] {
                    let e = (-r * dt).exp();
                    let phi = if r > 0.0 { (1.0 - e) / r } else { dt };
                    // w' = w + dt/J (-b w - R K u); u' = e u + phi R w'.
                    let (a11, a12) = (1.0 - dt * b / j, -dt * radius * k / j);
                    let m = [[a11, a12], [phi * radius * a11, e + phi * radius * a12]];
                    let trace = m[0][0] + m[1][1];
                    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
                    let disc = trace * trace - 4.0 * det;
                    let rho = if disc >= 0.0 {
                        let s = disc.sqrt();
                        (0.5 * (trace + s)).abs().max((0.5 * (trace - s)).abs())
                    } else {
                        det.sqrt()
                    };
                    let number = stability_number(dt, j, b, radius * radius * k, phi);
                    if number < 1.0 {
                        below += 1;
                        assert!(rho <= 1.0 + 1e-12, "k {k} b {b} r {r}: number {number}, radius {rho}");
                    }
                    if number > 4.0 && rho > 1.0 {
                        unstable_far_above += 1;
                    }
                }
            }
        }
        assert!(below > 20, "{below} stable cases checked");
        assert!(
            unstable_far_above > 5,
            "{unstable_far_above} unstable cases far past the bound"
        );
    }
}
