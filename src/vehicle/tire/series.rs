//! The tire's elementary functions `atan`, `sin`, `cos`, `expm1` and `exp`: the `libm`
//! crate's (Rust's port of musl's), not the platform's, except for small arguments,
//! where a truncated Taylor series takes libm's place. The `libm` crate is within an ulp
//! like glibc, without glibc's save and restore of the rounding mode around each call (a
//! fifth of its instructions), and gives the same bits on every machine rather than
//! glibc's choice of code by processor.

/// Below this magnitude [`atan`], [`sin`] and [`cos`] take their Taylor series (to
/// x^13, x^9 and x^8), whose first term left out is under 1e-18 of the value (a
/// hundredth of an f64's rounding): the same value as libm's to rounding, within an ulp
/// (a unit test checks), in a dozen multiplications instead of a call. The lateral
/// terms of a car running straight (slip angles of 1e-9 and less) and an undriven
/// wheel's longitudinal ones (slip ratios near 1e-3) take them.
pub(super) const SERIES_BOUND: f64 = 1.0 / 16.0;

/// Below this magnitude the series stop after their first two coefficients (at x^5,
/// x^4 for [`cos`]), their first term left out again under 1e-18 of the value: a
/// straight run's lateral terms.
const SHORT_SERIES_BOUND: f64 = 1e-3;

/// `atan(x) = x - x tail(x^2)`: the tail's coefficients, 1/3, -1/5, ..., -1/13.
const ATAN_TAIL: [f64; 6] = [1.0 / 3.0, -1.0 / 5.0, 1.0 / 7.0, -1.0 / 9.0, 1.0 / 11.0, -1.0 / 13.0];
/// `sin(x) = x - x tail(x^2)`: 1/3!, -1/5!, 1/7!, -1/9!.
const SIN_TAIL: [f64; 4] = [1.0 / 6.0, -1.0 / 120.0, 1.0 / 5040.0, -1.0 / 362_880.0];
/// `cos(x) = 1 - tail(x^2)`, the tail over x^2: 1/2!, -1/4!, 1/6!, -1/8!.
const COS_TAIL: [f64; 4] = [0.5, -1.0 / 24.0, 1.0 / 720.0, -1.0 / 40_320.0];
/// `expm1(x) = x + x (x p(x))`: p's coefficients, 1/2!, 1/3!, ..., 1/11!.
const EXPM1_TAIL: [f64; 10] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
];

/// The polynomial `c[0] + y (c[1] + y (c[2] + ...))`, by Horner's scheme.
#[inline(always)]
fn horner(y: f64, c: &[f64]) -> f64 {
    let (&last, rest) = c.split_last().expect("a polynomial has a coefficient");
    rest.iter().rev().fold(last, |p, &ck| ck + y * p)
}

/// A [`SERIES_BOUND`] series' tail at `x`: its table `c` evaluated in `x^2`, short
/// below [`SHORT_SERIES_BOUND`]; `None` at and past the bound (libm's turn).
#[inline(always)]
fn series_tail(x: f64, c: &[f64]) -> Option<f64> {
    let x2 = x * x;
    if x.abs() < SHORT_SERIES_BOUND {
        Some(x2 * horner(x2, &c[..2]))
    } else if x.abs() < SERIES_BOUND {
        Some(x2 * horner(x2, c))
    } else {
        None
    }
}

/// `atan(x)` (the `libm` crate's), by its series below [`SERIES_BOUND`].
#[inline]
pub(super) fn atan(x: f64) -> f64 {
    series_tail(x, &ATAN_TAIL).map_or_else(|| libm::atan(x), |tail| x - x * tail)
}

/// `sin(x)` (the `libm` crate's), by its series below [`SERIES_BOUND`].
#[inline]
pub(super) fn sin(x: f64) -> f64 {
    series_tail(x, &SIN_TAIL).map_or_else(|| libm::sin(x), |tail| x - x * tail)
}

/// `cos(x)` (the `libm` crate's), by its series below [`SERIES_BOUND`].
#[inline]
pub(super) fn cos(x: f64) -> f64 {
    series_tail(x, &COS_TAIL).map_or_else(|| libm::cos(x), |tail| 1.0 - tail)
}

/// Below this magnitude [`expm1`] takes its Taylor series (to x^11), whose first term
/// left out is under 1e-18 of the value: a relaxation's decay over a step up to
/// `|v| dt / sigma = 1/8` (a 0.25 m relaxation length at 31 m/s and 1 kHz).
const EXPM1_SERIES_BOUND: f64 = 1.0 / 8.0;

/// `exp(x) - 1` (the `libm` crate's), by its series below [`EXPM1_SERIES_BOUND`]: the
/// same value to rounding, within an ulp (a unit test checks).
#[inline]
pub(super) fn expm1(x: f64) -> f64 {
    if x.abs() < EXPM1_SERIES_BOUND {
        x + x * (x * horner(x, &EXPM1_TAIL))
    } else {
        libm::expm1(x)
    }
}

/// `exp(x)` (the `libm` crate's), as `1 + expm1(x)` by [`expm1`]'s series below
/// [`EXPM1_SERIES_BOUND`] (the load decay of the slip stiffness near the nominal load).
#[inline]
pub(super) fn exp(x: f64) -> f64 {
    if x.abs() < EXPM1_SERIES_BOUND {
        1.0 + expm1(x)
    } else {
        libm::exp(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series of `atan`, `sin` and `cos` below SERIES_BOUND (and below
    /// SHORT_SERIES_BOUND) and of `expm1` and `exp` below EXPM1_SERIES_BOUND are libm's
    /// values to rounding: within one ulp at every one of 600,003 points across the
    /// bounds.
    #[test]
    fn series_match_libm_within_an_ulp() {
        let ulps = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).abs();
        let n = 100_000;
        for k in -n..=n {
            // Up to just under the bound, and the tiny arguments of a straight run.
            let x = SERIES_BOUND * (k as f64 / (n as f64 + 1.0));
            for x in [x, x * (2.0 * SHORT_SERIES_BOUND / SERIES_BOUND), x * 1e-7] {
                assert!(ulps(atan(x), libm::atan(x)) <= 1, "atan({x})");
                assert!(ulps(sin(x), libm::sin(x)) <= 1, "sin({x})");
                assert!(ulps(cos(x), libm::cos(x)) <= 1, "cos({x})");
                let y = x * (EXPM1_SERIES_BOUND / SERIES_BOUND);
                assert!(ulps(expm1(y), libm::expm1(y)) <= 1, "expm1({y})");
                assert!(ulps(exp(y), libm::exp(y)) <= 1, "exp({y})");
            }
        }
    }
}
