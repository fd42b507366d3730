//! A road's centre line in the horizontal plane: a sequence of OpenDRIVE planView
//! geometries (line, arc, spiral, parametric cubic), the pose at a station and the
//! projection of a world point onto the line.
//!
//! Each geometry starts at a station `s`, a world point (x, y) and a heading, and runs
//! for a length; its curvature is 0 (line), constant (arc) or linear in the station
//! (spiral, the clothoid). Lines and arcs are evaluated in closed form; a spiral's
//! heading is the closed-form integral of its curvature and its position the integral
//! of (cos, sin) of the heading by 8-point Gauss-Legendre quadrature from knots stored
//! at most [`SPIRAL_KNOT_SPACING_M`] apart (and at most 0.05 rad of heading apart), so
//! a pose costs one 8-point rule: the Fresnel integrals to about 1e-15 relative (the
//! tests check C(1) and S(1)).
//!
//! A parametric cubic (OpenDRIVE's paramPoly3, and poly3 as the parametric cubic
//! u = p, v = poly3(p)) is a point (u(p), v(p)) of the geometry's local frame, p from
//! 0 to its end. Its arc length is tabulated by the 8-point rule over knots of p at
//! most [`PARAM_KNOT_SPACING_M`] of arc apart; the station's p is found by Newton's
//! method on the arc length from the knot below it. The station scales to the arc
//! length so that the geometry's end is at its stated length (the file's `length`),
//! whatever the polynomial's own arc length (a paramPoly3 with `pRange="arcLength"`
//! is rarely parametrised by arc length exactly).
//!
//! Past the line's ends the centre line goes on straight along its end tangents, so
//! every world point has road coordinates and every station a pose.
//!
//! The projection of a point (its station and lateral offset) splits every geometry
//! into pieces of at most [`PIECE_MAX_HEADING_RAD`] of heading change and
//! [`PIECE_MAX_LENGTH_M`] of length, each with a bounding circle; it takes the piece
//! whose circle is nearest, projects onto it exactly (lines and arcs in closed form, a
//! spiral piece by a bracketed Newton iteration on the tangent condition), and then
//! only the pieces whose circles come closer than that distance.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Largest spacing of a spiral's quadrature knots, m.
pub const SPIRAL_KNOT_SPACING_M: f64 = 2.0;
/// Largest heading change between a spiral's quadrature knots, rad.
const SPIRAL_KNOT_HEADING_RAD: f64 = 0.05;
/// Largest arc length between a parametric cubic's knots, m.
pub const PARAM_KNOT_SPACING_M: f64 = 1.0;
/// Most quadrature knots of one geometry (a spiral's or a parametric cubic's): a
/// geometry at most 1e5 m long needs 1e5 at 1 m spacing; the cap keeps a bad number
/// from taking the memory.
const MAX_KNOTS: usize = 1_000_000;
/// Convergence of the parametric cubic's arc-length inversion, m.
const PARAM_TOLERANCE_M: f64 = 1e-12;
/// Largest heading change of a projection piece, rad.
pub const PIECE_MAX_HEADING_RAD: f64 = PI / 8.0;
/// Largest length of a projection piece, m.
pub const PIECE_MAX_LENGTH_M: f64 = 50.0;
/// Convergence of the spiral projection's Newton iteration on the station, m.
const PROJECTION_TOLERANCE_M: f64 = 1e-12;

/// How close to an end of the line a projection must fall for a point to lie on that
/// end's straight extension, m (a projection clamped to an end lands on it to
/// rounding).
const END_MATCH_M: f64 = 1e-6;

/// Nodes and weights of the 8-point Gauss-Legendre rule on [-1, 1].
const GAUSS_LEGENDRE_8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_2, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_2, 0.101_228_536_290_376_26),
];

/// How a geometry's curvature varies along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Curve {
    /// Straight: curvature 0.
    Line,
    /// Constant curvature (positive: turning left), 1/m.
    Arc {
        /// The curvature, 1/m.
        curvature_1pm: f64,
    },
    /// Curvature linear in the station from `start_curvature_1pm` to
    /// `end_curvature_1pm` over the geometry's length (a clothoid when one is 0).
    Spiral {
        /// Curvature at the geometry's start, 1/m.
        start_curvature_1pm: f64,
        /// Curvature at its end, 1/m.
        end_curvature_1pm: f64,
    },
    /// A parametric cubic in the geometry's local frame (u along its start heading,
    /// v to the left): u(p) = u\[0\] + u\[1\] p + u\[2\] p^2 + u\[3\] p^3, v(p) likewise, for
    /// p from 0 to `p_end` (OpenDRIVE's paramPoly3: `p_end` 1 for `pRange =
    /// "normalized"`, the geometry's length for `"arcLength"`).
    ParamPoly3 {
        /// u's coefficients, constant term first, m per unit of p^k.
        u: [f64; 4],
        /// v's coefficients, constant term first.
        v: [f64; 4],
        /// The parameter at the geometry's end.
        p_end: f64,
    },
}

impl Curve {
    /// OpenDRIVE's poly3 (v = a + b u + c u^2 + d u^3 in the local frame, over a
    /// length of arc `length_m`) as the parametric cubic u = p, v = poly3(p): `p_end`
    /// is the u at which the arc length reaches `length_m` (Newton's method on the
    /// 8-point rule's arc length). `None` when the numbers are not finite or the length
    /// not positive.
    pub fn poly3(a: f64, b: f64, c: f64, d: f64, length_m: f64) -> Option<Curve> {
        let (u, v) = ([0.0, 1.0, 0.0, 0.0], [a, b, c, d]);
        if ![a, b, c, d, length_m].iter().all(|x| x.is_finite()) || length_m <= 0.0 {
            return None;
        }
        // Arc length of [0, p] by the 8-point rule over pieces of at most 1 m of u.
        let arc = |p: f64| {
            let n = (p.abs() / PARAM_KNOT_SPACING_M).ceil().max(1.0) as usize;
            let h = p / n as f64;
            (0..n)
                .map(|k| param_arc(&u, &v, k as f64 * h, (k + 1) as f64 * h))
                .sum::<f64>()
        };
        let mut p = length_m / param_speed(&u, &v, 0.0);
        for _ in 0..100 {
            let f = arc(p) - length_m;
            let step = f / param_speed(&u, &v, p);
            p -= step;
            if !p.is_finite() {
                return None;
            }
            if step.abs() <= PARAM_TOLERANCE_M {
                break;
            }
        }
        Some(Curve::ParamPoly3 { u, v, p_end: p })
    }
}

/// c[0] + c[1] p + c[2] p^2 + c[3] p^3.
fn cubic(c: &[f64; 4], p: f64) -> f64 {
    c[0] + p * (c[1] + p * (c[2] + p * c[3]))
}

/// The cubic's first derivative.
fn cubic_d1(c: &[f64; 4], p: f64) -> f64 {
    c[1] + p * (2.0 * c[2] + 3.0 * c[3] * p)
}

/// The cubic's second derivative.
fn cubic_d2(c: &[f64; 4], p: f64) -> f64 {
    2.0 * c[2] + 6.0 * c[3] * p
}

/// |d(u, v)/dp| at p.
fn param_speed(u: &[f64; 4], v: &[f64; 4], p: f64) -> f64 {
    cubic_d1(u, p).hypot(cubic_d1(v, p))
}

/// The arc length of (u, v) from p0 to p1 (one 8-point rule).
fn param_arc(u: &[f64; 4], v: &[f64; 4], p0: f64, p1: f64) -> f64 {
    let half = 0.5 * (p1 - p0);
    let mid = 0.5 * (p0 + p1);
    half * GAUSS_LEGENDRE_8
        .iter()
        .map(|&(t, w)| w * param_speed(u, v, mid + half * t))
        .sum::<f64>()
}

/// The coefficients of q(t) = c(w - t): the cubic run backwards from p = w.
fn cubic_reversed(c: &[f64; 4], w: f64) -> [f64; 4] {
    [cubic(c, w), -cubic_d1(c, w), c[2] + 3.0 * c[3] * w, -c[3]]
}

/// One planView geometry: where it starts, how long it is and how it curves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Station of its start, m.
    pub start_station_m: f64,
    /// World x of its start, m.
    pub x_m: f64,
    /// World y of its start, m.
    pub y_m: f64,
    /// Heading at its start, from world +x toward +y, rad.
    pub heading_rad: f64,
    /// Length along the line, m.
    pub length_m: f64,
    /// Its curvature.
    pub curve: Curve,
}

impl Geometry {
    /// The pose at the geometry's start (a parametric cubic's first point, which its
    /// constant terms may move off (x, y)).
    pub fn start_pose(&self) -> Pose2 {
        Segment::new(*self).pose_at(0.0)
    }

    /// The pose at the geometry's end.
    pub fn end_pose(&self) -> Pose2 {
        Segment::new(*self).pose_at(self.length_m)
    }

    /// The same geometry driven the other way, from its end to its start, starting at
    /// station `start_station_m`: a line or arc or spiral starts at the end pose turned
    /// about (its curvatures negated, a spiral's swapped); a parametric cubic keeps
    /// its local frame and runs its polynomials backwards (p' = p_end - p).
    pub fn reversed(&self, start_station_m: f64) -> Geometry {
        let curve = match self.curve {
            Curve::Line => Curve::Line,
            Curve::Arc { curvature_1pm } => Curve::Arc {
                curvature_1pm: -curvature_1pm,
            },
            Curve::Spiral {
                start_curvature_1pm,
                end_curvature_1pm,
            } => Curve::Spiral {
                start_curvature_1pm: -end_curvature_1pm,
                end_curvature_1pm: -start_curvature_1pm,
            },
            Curve::ParamPoly3 { u, v, p_end } => {
                return Geometry {
                    start_station_m,
                    curve: Curve::ParamPoly3 {
                        u: cubic_reversed(&u, p_end),
                        v: cubic_reversed(&v, p_end),
                        p_end,
                    },
                    ..*self
                };
            }
        };
        let end = self.end_pose();
        Geometry {
            start_station_m,
            x_m: end.x_m,
            y_m: end.y_m,
            heading_rad: wrap_angle(end.heading_rad + PI),
            length_m: self.length_m,
            curve,
        }
    }
}

/// A point of the centre line: position, heading and curvature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    /// World x, m.
    pub x_m: f64,
    /// World y, m.
    pub y_m: f64,
    /// Heading, from world +x toward +y, rad.
    pub heading_rad: f64,
    /// Signed curvature (positive: turning left), 1/m.
    pub curvature_1pm: f64,
}

/// Why a list of geometries is not a centre line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CenterlineError {
    /// There are no geometries.
    #[error("the centre line has no geometries")]
    Empty,
    /// A geometry's number is not finite or out of range.
    #[error("geometry {index}: {what}")]
    Invalid {
        /// Its index, from 0.
        index: usize,
        /// What is wrong.
        what: String,
    },
    /// A geometry does not start where the one before it ends.
    #[error("geometry {index} does not continue geometry {}: {what}", index - 1)]
    Discontinuous {
        /// Its index, from 0.
        index: usize,
        /// The gap found.
        what: String,
    },
}

/// How far a parametric cubic's arc length may differ from its geometry's `length`,
/// as a fraction (OpenDRIVE gives both; a larger mismatch means the file's
/// coefficients or length are wrong, and its stations would be stretched to fit).
pub const PARAM_LENGTH_TOLERANCE: f64 = 1e-3;

/// Largest gap in position allowed between a geometry's end and the next one's start
/// ([`Centerline::new`]), m.
pub const CONTINUITY_TOLERANCE_M: f64 = 1e-3;
/// Largest gap in heading allowed there, rad.
pub const CONTINUITY_TOLERANCE_RAD: f64 = 1e-3;
/// Largest |curvature| of a geometry, 1/m (a 1 m radius).
pub const MAX_ABS_CURVATURE_1PM: f64 = 1.0;

/// A geometry with its precomputed quadrature knots (spirals).
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    geometry: Geometry,
    /// A spiral's knots: (local station, x, y), the first at 0.
    knots: Vec<(f64, f64, f64)>,
    knot_spacing_m: f64,
    /// A parametric cubic's knots: (arc length, p), the first (0, 0).
    arc_knots: Vec<(f64, f64)>,
    /// A parametric cubic's arc length per unit of station (its arc length over its
    /// stated length); 1 otherwise.
    arc_per_station: f64,
}

impl Segment {
    fn new(geometry: Geometry) -> Self {
        let mut segment = Segment {
            geometry,
            knots: Vec::new(),
            knot_spacing_m: geometry.length_m.max(f64::MIN_POSITIVE),
            arc_knots: Vec::new(),
            arc_per_station: 1.0,
        };
        if let Curve::ParamPoly3 { u, v, p_end } = geometry.curve {
            let n = ((geometry.length_m / PARAM_KNOT_SPACING_M).ceil().max(4.0) as usize).min(MAX_KNOTS);
            let h = p_end / n as f64;
            let mut arc = 0.0;
            segment.arc_knots.push((0.0, 0.0));
            for k in 0..n {
                arc += param_arc(&u, &v, k as f64 * h, (k + 1) as f64 * h);
                segment.arc_knots.push((arc, (k + 1) as f64 * h));
            }
            if arc > 0.0 && geometry.length_m > 0.0 {
                segment.arc_per_station = arc / geometry.length_m;
            }
        }
        if let Curve::Spiral {
            start_curvature_1pm,
            end_curvature_1pm,
        } = geometry.curve
        {
            let max_k = start_curvature_1pm.abs().max(end_curvature_1pm.abs());
            let spacing = SPIRAL_KNOT_SPACING_M.min(if max_k > 0.0 {
                SPIRAL_KNOT_HEADING_RAD / max_k
            } else {
                f64::INFINITY
            });
            let n = ((geometry.length_m / spacing).ceil().max(1.0) as usize).min(MAX_KNOTS);
            let h = geometry.length_m / n as f64;
            segment.knot_spacing_m = h;
            let (mut x, mut y) = (geometry.x_m, geometry.y_m);
            segment.knots.push((0.0, x, y));
            for k in 0..n {
                let u0 = k as f64 * h;
                let (dx, dy) = segment.spiral_chord(u0, u0 + h);
                x += dx;
                y += dy;
                segment.knots.push((u0 + h, x, y));
            }
        }
        segment
    }

    fn curvature_at(&self, u: f64) -> f64 {
        match self.geometry.curve {
            Curve::Line => 0.0,
            Curve::Arc { curvature_1pm } => curvature_1pm,
            Curve::Spiral {
                start_curvature_1pm,
                end_curvature_1pm,
            } => start_curvature_1pm + (end_curvature_1pm - start_curvature_1pm) * u / self.geometry.length_m,
            Curve::ParamPoly3 { u: cu, v: cv, .. } => {
                let p = self.param_at(u);
                let (du, dv) = (cubic_d1(&cu, p), cubic_d1(&cv, p));
                (du * cubic_d2(&cv, p) - dv * cubic_d2(&cu, p)) / du.hypot(dv).powi(3)
            }
        }
    }

    /// A parametric cubic's p at local station `u`: Newton's method on the arc length
    /// from the knot below (past the ends: from the end knot, on the polynomial).
    fn param_at(&self, u: f64) -> f64 {
        let Curve::ParamPoly3 { u: cu, v: cv, .. } = self.geometry.curve else {
            return u;
        };
        let target = u * self.arc_per_station;
        let last = self.arc_knots.len() - 2;
        let k = self
            .arc_knots
            .partition_point(|&(a, _)| a <= target)
            .saturating_sub(1)
            .min(last);
        let (arc_k, p_k) = self.arc_knots[k];
        let mut p = p_k + (target - arc_k) / param_speed(&cu, &cv, p_k);
        for _ in 0..50 {
            let f = arc_k + param_arc(&cu, &cv, p_k, p) - target;
            let step = f / param_speed(&cu, &cv, p);
            p -= step;
            if step.abs() <= PARAM_TOLERANCE_M || !p.is_finite() {
                break;
            }
        }
        p
    }

    fn heading_at(&self, u: f64) -> f64 {
        let g = &self.geometry;
        match g.curve {
            Curve::Line => g.heading_rad,
            Curve::Arc { curvature_1pm } => g.heading_rad + curvature_1pm * u,
            Curve::Spiral {
                start_curvature_1pm,
                end_curvature_1pm,
            } => {
                let rate = (end_curvature_1pm - start_curvature_1pm) / g.length_m;
                g.heading_rad + start_curvature_1pm * u + 0.5 * rate * u * u
            }
            Curve::ParamPoly3 { u: cu, v: cv, .. } => {
                let p = self.param_at(u);
                g.heading_rad + cubic_d1(&cv, p).atan2(cubic_d1(&cu, p))
            }
        }
    }

    /// The largest |curvature| over the geometry, 1/m (a parametric cubic's at its
    /// knots and their mid points).
    fn max_abs_curvature_1pm(&self) -> f64 {
        match self.geometry.curve {
            Curve::ParamPoly3 { .. } => {
                let n = 2 * (self.arc_knots.len() - 1);
                (0..=n)
                    .map(|k| self.curvature_at(self.geometry.length_m * k as f64 / n as f64).abs())
                    .fold(0.0, max_or_nan)
            }
            _ => self
                .curvature_at(0.0)
                .abs()
                .max(self.curvature_at(self.geometry.length_m).abs()),
        }
    }

    /// The total heading change along the geometry, rad (a parametric cubic's summed
    /// over its knots, so an S-bend counts both turns).
    fn total_turn_rad(&self) -> f64 {
        match self.geometry.curve {
            Curve::ParamPoly3 { .. } => {
                let n = self.arc_knots.len() - 1;
                let at = |k: usize| self.heading_at(self.geometry.length_m * k as f64 / n as f64);
                (0..n).map(|k| wrap_angle(at(k + 1) - at(k)).abs()).sum()
            }
            _ => (self.heading_at(self.geometry.length_m) - self.geometry.heading_rad).abs(),
        }
    }

    /// The spiral's displacement from local station `u0` to `u1` (one 8-point rule).
    fn spiral_chord(&self, u0: f64, u1: f64) -> (f64, f64) {
        let half = 0.5 * (u1 - u0);
        let mid = 0.5 * (u0 + u1);
        let (mut dx, mut dy) = (0.0, 0.0);
        for (t, w) in GAUSS_LEGENDRE_8 {
            let (s, c) = self.heading_at(mid + half * t).sin_cos();
            dx += w * c;
            dy += w * s;
        }
        (half * dx, half * dy)
    }

    /// The pose at local station `u` (within [0, length], or past its ends along the
    /// same curve).
    fn pose_at(&self, u: f64) -> Pose2 {
        let g = &self.geometry;
        let heading_rad = self.heading_at(u);
        let (x_m, y_m) = match g.curve {
            Curve::Line => (g.x_m + u * g.heading_rad.cos(), g.y_m + u * g.heading_rad.sin()),
            Curve::Arc { curvature_1pm } => {
                // Chord of length u sinc(k u / 2) at the mean heading.
                let half_turn = 0.5 * curvature_1pm * u;
                let chord = u * sinc(half_turn);
                let (s, c) = (g.heading_rad + half_turn).sin_cos();
                (g.x_m + chord * c, g.y_m + chord * s)
            }
            Curve::Spiral { .. } => {
                let last = self.knots.len() - 2;
                let k = ((u / self.knot_spacing_m).floor().max(0.0) as usize).min(last);
                let (u0, x0, y0) = self.knots[k];
                let (dx, dy) = self.spiral_chord(u0, u);
                (x0 + dx, y0 + dy)
            }
            Curve::ParamPoly3 { u: cu, v: cv, .. } => {
                let p = self.param_at(u);
                let (lu, lv) = (cubic(&cu, p), cubic(&cv, p));
                let (s, c) = g.heading_rad.sin_cos();
                (g.x_m + lu * c - lv * s, g.y_m + lu * s + lv * c)
            }
        };
        Pose2 {
            x_m,
            y_m,
            heading_rad,
            curvature_1pm: self.curvature_at(u),
        }
    }
}

/// sin(t) / t, 1 at 0.
fn sinc(t: f64) -> f64 {
    if t.abs() < 1e-4 {
        1.0 - t * t / 6.0
    } else {
        t.sin() / t
    }
}

/// A piece of a segment for the projection, with its bounding circle.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    segment: usize,
    /// Local stations of its ends.
    u0: f64,
    u1: f64,
    /// Bounding circle: the piece's mid point, and half its length.
    centre: (f64, f64),
    radius_m: f64,
}

/// A checked centre line: geometries continuous in position and heading, ordered by
/// station without gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct Centerline {
    segments: Vec<Segment>,
    pieces: Vec<Piece>,
}

impl Centerline {
    /// A centre line from geometries, each with its own start pose (as an OpenDRIVE
    /// planView gives them). Each must start where the one before ends, within
    /// [`CONTINUITY_TOLERANCE_M`] in station and position and
    /// [`CONTINUITY_TOLERANCE_RAD`] in heading; lengths must be positive and
    /// curvatures within [`MAX_ABS_CURVATURE_1PM`].
    pub fn new(geometries: Vec<Geometry>) -> Result<Self, CenterlineError> {
        Self::with_tolerance(geometries, CONTINUITY_TOLERANCE_M, CONTINUITY_TOLERANCE_RAD)
    }

    /// [`Centerline::new`] with other continuity tolerances: in station and position
    /// `tolerance_m`, in heading `tolerance_rad`.
    pub fn with_tolerance(
        geometries: Vec<Geometry>,
        tolerance_m: f64,
        tolerance_rad: f64,
    ) -> Result<Self, CenterlineError> {
        if geometries.is_empty() {
            return Err(CenterlineError::Empty);
        }
        let mut segments: Vec<Segment> = Vec::with_capacity(geometries.len());
        for (index, g) in geometries.into_iter().enumerate() {
            let invalid = |what: String| CenterlineError::Invalid { index, what };
            let numbers = [g.start_station_m, g.x_m, g.y_m, g.heading_rad, g.length_m];
            if numbers.iter().any(|v| !v.is_finite()) {
                return Err(invalid(format!("its start and length must be finite: {g:?}")));
            }
            if !(g.length_m > 0.0 && g.length_m <= 1e6) {
                return Err(invalid(format!("length {} m must be in (0, 1e6] m", g.length_m)));
            }
            let curvatures = match g.curve {
                Curve::Line => vec![],
                Curve::Arc { curvature_1pm } => vec![curvature_1pm],
                Curve::Spiral {
                    start_curvature_1pm,
                    end_curvature_1pm,
                } => vec![start_curvature_1pm, end_curvature_1pm],
                Curve::ParamPoly3 { u, v, p_end } => {
                    if !u.iter().chain(&v).chain([&p_end]).all(|x| x.is_finite()) || p_end <= 0.0 {
                        return Err(invalid(format!(
                            "a parametric cubic's coefficients must be finite and its end parameter positive: {g:?}"
                        )));
                    }
                    // A cusp (d(u, v)/dp = 0) has no heading.
                    let seg = Segment::new(g);
                    let n = seg.arc_knots.len() - 1;
                    if let Some(k) = (0..=n).find(|&k| {
                        param_speed(&u, &v, p_end * k as f64 / n as f64).partial_cmp(&0.0)
                            != Some(std::cmp::Ordering::Greater)
                    }) {
                        return Err(invalid(format!(
                            "the parametric cubic stops (d(u, v)/dp = 0) at p = {}",
                            p_end * k as f64 / n as f64
                        )));
                    }
                    let arc_m = seg.arc_per_station * g.length_m;
                    if (seg.arc_per_station - 1.0).abs() > PARAM_LENGTH_TOLERANCE {
                        return Err(invalid(format!(
                            "the parametric cubic is {arc_m:.3} m long, but its length is {} m (they may differ by {} %)",
                            g.length_m,
                            100.0 * PARAM_LENGTH_TOLERANCE
                        )));
                    }
                    vec![seg.max_abs_curvature_1pm()]
                }
            };
            if let Some(k) = curvatures
                .iter()
                .find(|k| !(k.is_finite() && k.abs() <= MAX_ABS_CURVATURE_1PM))
            {
                return Err(invalid(format!(
                    "curvature {k} 1/m must be in [-{MAX_ABS_CURVATURE_1PM}, {MAX_ABS_CURVATURE_1PM}] 1/m"
                )));
            }
            let segment = Segment::new(g);
            if let Some(prev) = segments.last() {
                let end_u = prev.geometry.length_m;
                let end = prev.pose_at(end_u);
                let start = segment.pose_at(0.0);
                let ds = g.start_station_m - (prev.geometry.start_station_m + end_u);
                let dp = (start.x_m - end.x_m).hypot(start.y_m - end.y_m);
                let dh = wrap_angle(start.heading_rad - end.heading_rad);
                if ds.abs() > tolerance_m || dp > tolerance_m || dh.abs() > tolerance_rad {
                    return Err(CenterlineError::Discontinuous {
                        index,
                        what: format!(
                            "the previous one ends at station {:.6} m, ({:.6}, {:.6}) m, heading {:.6} rad; this one starts at station {:.6} m, ({:.6}, {:.6}) m, heading {:.6} rad (allowed gaps: {tolerance_m} m, {tolerance_rad} rad)",
                            prev.geometry.start_station_m + end_u,
                            end.x_m,
                            end.y_m,
                            end.heading_rad,
                            g.start_station_m,
                            start.x_m,
                            start.y_m,
                            start.heading_rad
                        ),
                    });
                }
            }
            segments.push(segment);
        }
        let mut pieces = Vec::new();
        for (i, seg) in segments.iter().enumerate() {
            let g = &seg.geometry;
            let turn = seg.total_turn_rad();
            let n = ((turn / PIECE_MAX_HEADING_RAD).ceil())
                .max((g.length_m / PIECE_MAX_LENGTH_M).ceil())
                .max(1.0) as usize;
            let h = g.length_m / n as f64;
            for k in 0..n {
                let (u0, u1) = (k as f64 * h, if k + 1 == n { g.length_m } else { (k + 1) as f64 * h });
                let mid = seg.pose_at(0.5 * (u0 + u1));
                pieces.push(Piece {
                    segment: i,
                    u0,
                    u1,
                    centre: (mid.x_m, mid.y_m),
                    radius_m: 0.5 * (u1 - u0),
                });
            }
        }
        Ok(Self { segments, pieces })
    }

    /// A centre line that starts at station `start_station_m`, world (`x_m`, `y_m`) and
    /// `heading_rad` and chains `(length_m, curve)` pieces, each starting where the one
    /// before ends (continuous by construction).
    pub fn chained(
        start_station_m: f64,
        x_m: f64,
        y_m: f64,
        heading_rad: f64,
        pieces: &[(f64, Curve)],
    ) -> Result<Self, CenterlineError> {
        let mut geometries = Vec::with_capacity(pieces.len());
        let (mut s, mut x, mut y, mut h) = (start_station_m, x_m, y_m, heading_rad);
        for &(length_m, curve) in pieces {
            let g = Geometry {
                start_station_m: s,
                x_m: x,
                y_m: y,
                heading_rad: h,
                length_m,
                curve,
            };
            geometries.push(g);
            if length_m.is_finite() && length_m > 0.0 {
                let end = Segment::new(g).pose_at(length_m);
                (s, x, y, h) = (s + length_m, end.x_m, end.y_m, end.heading_rad);
            }
        }
        Self::new(geometries)
    }

    /// The geometries, in order.
    pub fn geometries(&self) -> impl Iterator<Item = &Geometry> {
        self.segments.iter().map(|s| &s.geometry)
    }

    /// First and last stations, m.
    pub fn station_range_m(&self) -> (f64, f64) {
        let first = &self.segments[0].geometry;
        let last = &self.segments[self.segments.len() - 1].geometry;
        (first.start_station_m, last.start_station_m + last.length_m)
    }

    /// The largest |curvature| anywhere on the line, 1/m.
    pub fn max_abs_curvature_1pm(&self) -> f64 {
        self.segments
            .iter()
            .map(Segment::max_abs_curvature_1pm)
            .fold(0.0, max_or_nan)
    }

    /// The segment holding `station_m` and the local station in it (past the ends:
    /// the first or last segment, with the local station outside its range).
    fn locate(&self, station_m: f64) -> (usize, f64) {
        let i = self
            .segments
            .partition_point(|s| s.geometry.start_station_m <= station_m)
            .saturating_sub(1);
        (i, station_m - self.segments[i].geometry.start_station_m)
    }

    /// The pose at `station_m`; past the ends, on the straight extensions of the end
    /// tangents (curvature 0).
    pub fn pose(&self, station_m: f64) -> Pose2 {
        let (i, u) = self.locate(station_m);
        let seg = &self.segments[i];
        let end_u = if u < 0.0 {
            Some(0.0)
        } else if i + 1 == self.segments.len() && u > seg.geometry.length_m {
            Some(seg.geometry.length_m)
        } else {
            None
        };
        match end_u {
            None => seg.pose_at(u),
            Some(e) => {
                let p = seg.pose_at(e);
                let (sin, cos) = p.heading_rad.sin_cos();
                Pose2 {
                    x_m: p.x_m + (u - e) * cos,
                    y_m: p.y_m + (u - e) * sin,
                    heading_rad: p.heading_rad,
                    curvature_1pm: 0.0,
                }
            }
        }
    }

    /// The world (x, y) at `station_m` and `lateral_m` (to the left), m.
    pub fn world_xy_m(&self, station_m: f64, lateral_m: f64) -> (f64, f64) {
        let p = self.pose(station_m);
        let (sin, cos) = p.heading_rad.sin_cos();
        (p.x_m - lateral_m * sin, p.y_m + lateral_m * cos)
    }

    /// The road coordinates (station, lateral offset to the left) of world (x, y): the
    /// nearest point of the centre line (or of its straight extensions past the ends).
    pub fn road_coordinates_m(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        let bound = |p: &Piece| (x_m - p.centre.0).hypot(y_m - p.centre.1) - p.radius_m;
        let nearest = (0..self.pieces.len())
            .min_by(|&a, &b| bound(&self.pieces[a]).total_cmp(&bound(&self.pieces[b])))
            .expect("a centre line has a piece");
        let mut best = self.project_on_piece(nearest, x_m, y_m);
        for (k, piece) in self.pieces.iter().enumerate() {
            if k != nearest && bound(piece) < best.2 {
                let candidate = self.project_on_piece(k, x_m, y_m);
                if candidate.2 < best.2 {
                    best = candidate;
                }
            }
        }
        // Past the ends: the straight extensions, for a point whose nearest point of
        // the line is that end (not for one beside another part of the line: a route
        // that closes a loop ends where it began, and its extension must not take the
        // car off its first road).
        let (s_first, s_last) = self.station_range_m();
        for (station_m, sign) in [(s_first, -1.0), (s_last, 1.0)] {
            if (best.0 - station_m).abs() > END_MATCH_M {
                continue;
            }
            let p = self.pose(station_m);
            let (sin, cos) = p.heading_rad.sin_cos();
            let (dx, dy) = (x_m - p.x_m, y_m - p.y_m);
            let along = dx * cos + dy * sin;
            if along * sign > 0.0 {
                let lateral = -dx * sin + dy * cos;
                if lateral.abs() < best.2 {
                    best = (station_m + along, lateral, lateral.abs());
                }
            }
        }
        (best.0, best.1)
    }

    /// The nearest point of piece `k` to (x, y): (station, lateral offset, distance).
    fn project_on_piece(&self, k: usize, x_m: f64, y_m: f64) -> (f64, f64, f64) {
        let piece = &self.pieces[k];
        let seg = &self.segments[piece.segment];
        let g = &seg.geometry;
        let u = match g.curve {
            Curve::Line => {
                let (sin, cos) = g.heading_rad.sin_cos();
                ((x_m - g.x_m) * cos + (y_m - g.y_m) * sin).clamp(piece.u0, piece.u1)
            }
            Curve::Arc { curvature_1pm } => {
                let k = curvature_1pm;
                let (sin, cos) = g.heading_rad.sin_cos();
                // The centre of the circle, 1/k to the left of the start.
                let (cx, cy) = (g.x_m - sin / k, g.y_m + cos / k);
                // The heading at the circle's point nearest to (x, y): the radius
                // toward it is at heading - pi/2 (turning left) or + pi/2 (right).
                let heading = (y_m - cy).atan2(x_m - cx) + k.signum() * FRAC_PI_2;
                let u_mid = 0.5 * (piece.u0 + piece.u1);
                let u = u_mid + wrap_angle(heading - seg.heading_at(u_mid)) / k;
                u.clamp(piece.u0, piece.u1)
            }
            Curve::Spiral { .. } | Curve::ParamPoly3 { .. } => self.project_on_curve(seg, piece, x_m, y_m),
        };
        let p = seg.pose_at(u);
        let (sin, cos) = p.heading_rad.sin_cos();
        let (dx, dy) = (x_m - p.x_m, y_m - p.y_m);
        let lateral = -dx * sin + dy * cos;
        (g.start_station_m + u, lateral, dx.hypot(dy))
    }

    /// The local station of a spiral's or a parametric cubic's piece's point nearest to
    /// (x, y): the root of
    /// f(u) = (p - P(u)) . T(u) (positive while p lies ahead), by Newton's method kept
    /// within a shrinking bracket (bisection when a step would leave it); an end of the
    /// piece when f does not change sign over it.
    fn project_on_curve(&self, seg: &Segment, piece: &Piece, x_m: f64, y_m: f64) -> f64 {
        let f_and_slope = |u: f64| {
            let p = seg.pose_at(u);
            let (sin, cos) = p.heading_rad.sin_cos();
            let (dx, dy) = (x_m - p.x_m, y_m - p.y_m);
            let along = dx * cos + dy * sin;
            let lateral = -dx * sin + dy * cos;
            (along, -1.0 + p.curvature_1pm * lateral)
        };
        let (mut lo, mut hi) = (piece.u0, piece.u1);
        let (f_lo, _) = f_and_slope(lo);
        if f_lo <= 0.0 {
            return lo;
        }
        let (f_hi, _) = f_and_slope(hi);
        if f_hi >= 0.0 {
            return hi;
        }
        let mut u = lo + (hi - lo) * f_lo / (f_lo - f_hi);
        for _ in 0..100 {
            let (f, slope) = f_and_slope(u);
            if f > 0.0 {
                lo = u;
            } else {
                hi = u;
            }
            let newton = if slope < 0.0 { u - f / slope } else { f64::NAN };
            let next = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            let done = (next - u).abs() <= PROJECTION_TOLERANCE_M || hi - lo <= PROJECTION_TOLERANCE_M;
            u = next;
            if done {
                break;
            }
        }
        u
    }
}

/// The larger of `a` and `b`, NaN when either is (`f64::max` drops a NaN, which would
/// hide a curvature that could not be computed).
fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// `angle` wrapped into (-pi, pi], rad.
pub fn wrap_angle(angle: f64) -> f64 {
    let a = angle.rem_euclid(TAU);
    if a > PI {
        a - TAU
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A circle's arc of length 2 pi R returns to its start with its heading turned by
    /// 2 pi (the arc is closed form: exact to rounding).
    #[test]
    fn a_full_circle_returns_to_its_start() {
        for radius_m in [60.0_f64, -25.0, 1000.0] {
            let length_m = TAU * radius_m.abs();
            let line = Centerline::chained(
                10.0,
                3.0,
                -4.0,
                0.7,
                &[(
                    length_m,
                    Curve::Arc {
                        curvature_1pm: 1.0 / radius_m,
                    },
                )],
            )
            .unwrap();
            let end = line.pose(10.0 + length_m);
            assert!((end.x_m - 3.0).abs() < 1e-12 * radius_m.abs(), "{end:?}");
            assert!((end.y_m + 4.0).abs() < 1e-12 * radius_m.abs(), "{end:?}");
            assert!((end.heading_rad - 0.7 - TAU * radius_m.signum()).abs() < 1e-12);
            // A quarter turn lies at the circle's radius from its centre.
            let q = line.pose(10.0 + 0.25 * length_m);
            let (cx, cy) = (3.0 - 0.7f64.sin() * radius_m, -4.0 + 0.7f64.cos() * radius_m);
            assert!(((q.x_m - cx).hypot(q.y_m - cy) - radius_m.abs()).abs() < 1e-9);
        }
    }

    /// A loop that ends beside its own start (a racetrack whose last bend is 1 mm
    /// tighter, so it ends 2 mm left of where it began): a point on its first straight
    /// has the first straight's station, not a station on the straight extension past
    /// the loop's end (which passes 1 mm from it); past an open line's ends, points
    /// are on its extensions.
    #[test]
    fn a_loop_closing_beside_its_start_keeps_the_start_road() {
        let half_turn = |r: f64| (PI * r, Curve::Arc { curvature_1pm: 1.0 / r });
        let line = Centerline::chained(
            0.0,
            0.0,
            -0.003,
            0.0,
            &[
                (20.0, Curve::Line),
                half_turn(10.0),
                (20.0, Curve::Line),
                half_turn(9.999),
            ],
        )
        .unwrap();
        let (_, s_last) = line.station_range_m();
        let end = line.pose(s_last);
        assert!((end.y_m + 0.001).abs() < 1e-9 && end.x_m.abs() < 1e-9, "{end:?}");
        let (station_m, lateral_m) = line.road_coordinates_m(5.0, 0.0);
        assert!(
            (station_m - 5.0).abs() < 1e-9 && (lateral_m - 0.003).abs() < 1e-9,
            "{station_m} {lateral_m}"
        );
        // An open line's end still extends straight: the first 20 m alone.
        let open = Centerline::chained(0.0, 0.0, -0.003, 0.0, &[(20.0, Curve::Line)]).unwrap();
        let (station_m, lateral_m) = open.road_coordinates_m(25.0, 0.0);
        assert!(
            (station_m - 25.0).abs() < 1e-9 && (lateral_m - 0.003).abs() < 1e-9,
            "{station_m} {lateral_m}"
        );
        let (station_m, _) = open.road_coordinates_m(-2.0, 0.0);
        assert!((station_m + 2.0).abs() < 1e-9, "{station_m}");
    }

    /// A clothoid from curvature 0 with rate pi / L^2 over L ends at
    /// (L C(1), L S(1)) with C, S the Fresnel integrals (C(1) = 0.7798934003768228,
    /// S(1) = 0.4382591473903548, Abramowitz and Stegun table 7.7), heading pi/2 (the
    /// integral of its curvature, pi/L * L / 2).
    #[test]
    fn a_clothoid_ends_at_the_fresnel_integrals() {
        const C1: f64 = 0.779_893_400_376_822_8;
        const S1: f64 = 0.438_259_147_390_354_8;
        for length_m in [100.0, 7.0] {
            let line = Centerline::chained(
                0.0,
                0.0,
                0.0,
                0.0,
                &[(
                    length_m,
                    Curve::Spiral {
                        start_curvature_1pm: 0.0,
                        end_curvature_1pm: PI / length_m,
                    },
                )],
            )
            .unwrap();
            let end = line.pose(length_m);
            assert!((end.x_m - length_m * C1).abs() < 1e-13 * length_m, "{end:?}");
            assert!((end.y_m - length_m * S1).abs() < 1e-13 * length_m, "{end:?}");
            assert!((end.heading_rad - FRAC_PI_2).abs() < 1e-15);
            assert!((end.curvature_1pm - PI / length_m).abs() < 1e-15);
        }
    }

    /// A spiral between two curvatures turns by their mean times its length, and its
    /// end point matches a fine Simpson's rule of (cos, sin) of the heading to 1e-10 m.
    #[test]
    fn a_general_spiral_matches_quadrature() {
        let (k0, k1, len) = (0.01, -0.03, 150.0);
        let line = Centerline::chained(
            0.0,
            1.0,
            2.0,
            -0.3,
            &[(
                len,
                Curve::Spiral {
                    start_curvature_1pm: k0,
                    end_curvature_1pm: k1,
                },
            )],
        )
        .unwrap();
        let end = line.pose(len);
        assert!((end.heading_rad - (-0.3 + 0.5 * (k0 + k1) * len)).abs() < 1e-14);
        let n = 200_000;
        let h = len / n as f64;
        let heading = |u: f64| -0.3 + k0 * u + 0.5 * (k1 - k0) / len * u * u;
        let (mut x, mut y) = (0.0, 0.0);
        for i in 0..=n {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            x += w * heading(i as f64 * h).cos();
            y += w * heading(i as f64 * h).sin();
        }
        let (x, y) = (1.0 + x * h / 3.0, 2.0 + y * h / 3.0);
        assert!(
            (end.x_m - x).abs() < 1e-10 && (end.y_m - y).abs() < 1e-10,
            "{end:?} vs ({x}, {y})"
        );
    }

    fn test_line() -> Centerline {
        let r = 60.0;
        Centerline::chained(
            -5.0,
            100.0,
            50.0,
            0.4,
            &[
                (30.0, Curve::Line),
                (
                    40.0,
                    Curve::Spiral {
                        start_curvature_1pm: 0.0,
                        end_curvature_1pm: 1.0 / r,
                    },
                ),
                (120.0, Curve::Arc { curvature_1pm: 1.0 / r }),
                (
                    40.0,
                    Curve::Spiral {
                        start_curvature_1pm: 1.0 / r,
                        end_curvature_1pm: -1.0 / 200.0,
                    },
                ),
                (
                    25.0,
                    Curve::Arc {
                        curvature_1pm: -1.0 / 200.0,
                    },
                ),
                (50.0, Curve::Line),
            ],
        )
        .unwrap()
    }

    /// Projection inverts the map from road coordinates to world points to 1e-9 m over
    /// every kind of geometry, across the road and past both ends.
    #[test]
    fn projection_round_trips() {
        let line = test_line();
        let (s0, s1) = line.station_range_m();
        let mut worst: f64 = 0.0;
        let mut k = 0;
        let mut s = s0 - 20.0;
        while s < s1 + 20.0 {
            for l in [-5.0, -1.3, 0.0, 0.7, 4.0, 9.0] {
                let (x, y) = line.world_xy_m(s, l);
                let (s2, l2) = line.road_coordinates_m(x, y);
                let (x2, y2) = line.world_xy_m(s2, l2);
                worst = worst.max((x2 - x).hypot(y2 - y));
                assert!(
                    (s2 - s).abs() < 1e-9 && (l2 - l).abs() < 1e-9,
                    "({s}, {l}) -> ({s2}, {l2})"
                );
                k += 1;
            }
            s += 0.173;
        }
        assert!(worst < 1e-9, "worst {worst} m over {k} points");
    }

    /// The pose is continuous in position and heading at every geometry joint, and
    /// the curvature is each geometry's at its ends.
    #[test]
    fn the_line_is_continuous_at_joints() {
        let line = test_line();
        let joints: Vec<f64> = line.geometries().skip(1).map(|g| g.start_station_m).collect();
        for s in joints {
            let (a, b) = (line.pose(s - 1e-9), line.pose(s));
            assert!((a.x_m - b.x_m).hypot(a.y_m - b.y_m) < 2e-9, "{s}: {a:?} {b:?}");
            assert!((a.heading_rad - b.heading_rad).abs() < 1e-9);
        }
        assert!((line.max_abs_curvature_1pm() - 1.0 / 60.0).abs() < 1e-15);
    }

    /// Geometries that do not join, empty lists and bad numbers are refused with the
    /// geometry's index.
    #[test]
    fn bad_geometries_are_refused() {
        assert_eq!(Centerline::new(vec![]), Err(CenterlineError::Empty));
        let g = Geometry {
            start_station_m: 0.0,
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: 0.0,
            length_m: 10.0,
            curve: Curve::Line,
        };
        let gap = Geometry {
            start_station_m: 10.0,
            x_m: 10.0,
            y_m: 0.01,
            ..g
        };
        let e = Centerline::new(vec![g, gap]).unwrap_err();
        assert!(matches!(e, CenterlineError::Discontinuous { index: 1, .. }), "{e}");
        let bad = Geometry { length_m: -1.0, ..g };
        assert!(matches!(
            Centerline::new(vec![bad]),
            Err(CenterlineError::Invalid { index: 0, .. })
        ));
        let tight = Geometry {
            curve: Curve::Arc { curvature_1pm: 2.0 },
            ..g
        };
        assert!(Centerline::new(vec![tight]).is_err());
        let nan = Geometry { x_m: f64::NAN, ..g };
        assert!(Centerline::new(vec![nan]).is_err());
        // A normalised parametric line of 10.02 m in a geometry of length 10 m is
        // refused (0.2 %); one of 10.005 m (0.05 %) is taken.
        let param = |arc_m: f64| Geometry {
            curve: Curve::ParamPoly3 {
                u: [0.0, arc_m, 0.0, 0.0],
                v: [0.0; 4],
                p_end: 1.0,
            },
            ..g
        };
        let e = Centerline::new(vec![param(10.02)]).unwrap_err().to_string();
        assert!(e.contains("10.020 m long, but its length is 10 m"), "{e}");
        assert!(Centerline::new(vec![param(10.005)]).is_ok());
    }

    fn at(geometry: Geometry, u: f64) -> Pose2 {
        Segment::new(geometry).pose_at(u)
    }

    /// A parametric cubic u = p, v = 0 over p in [0, L] is the line of length L: the
    /// same point, heading and zero curvature at every station.
    #[test]
    fn a_straight_param_poly3_is_the_line() {
        let line = Geometry {
            start_station_m: 0.0,
            x_m: 3.0,
            y_m: -2.0,
            heading_rad: 0.7,
            length_m: 40.0,
            curve: Curve::Line,
        };
        let param = Geometry {
            curve: Curve::ParamPoly3 {
                u: [0.0, 1.0, 0.0, 0.0],
                v: [0.0; 4],
                p_end: 40.0,
            },
            ..line
        };
        for k in 0..=40 {
            let (a, b) = (at(line, k as f64), at(param, k as f64));
            assert!(
                (a.x_m - b.x_m).abs() < 1e-12 && (a.y_m - b.y_m).abs() < 1e-12,
                "{a:?} {b:?}"
            );
            assert!((a.heading_rad - b.heading_rad).abs() < 1e-15 && b.curvature_1pm == 0.0);
        }
    }

    /// A poly3 v = c u^2 of arc length L ends at the u where the parabola's arc length
    /// (u/2) sqrt(1 + 4c^2u^2) + asinh(2cu)/(4c) is L, at (u, c u^2); its curvature at
    /// u is 2c / (1 + 4c^2u^2)^(3/2).
    #[test]
    fn a_poly3_parabola_matches_its_arc_length_and_curvature() {
        let (c, length_m) = (0.01, 80.0);
        let arc = |u: f64| 0.5 * u * (1.0 + 4.0 * c * c * u * u).sqrt() + (2.0 * c * u).asinh() / (4.0 * c);
        let (mut lo, mut hi) = (0.0, length_m);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if arc(mid) < length_m {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let u_end = 0.5 * (lo + hi);
        let curve = Curve::poly3(0.0, 0.0, c, 0.0, length_m).unwrap();
        let Curve::ParamPoly3 { p_end, .. } = curve else {
            panic!("{curve:?}")
        };
        assert!((p_end - u_end).abs() < 1e-9, "{p_end} vs {u_end}");
        let g = Geometry {
            start_station_m: 0.0,
            x_m: 0.0,
            y_m: 0.0,
            heading_rad: 0.0,
            length_m,
            curve,
        };
        let end = at(g, length_m);
        assert!(
            (end.x_m - u_end).abs() < 1e-9 && (end.y_m - c * u_end * u_end).abs() < 1e-9,
            "{end:?}"
        );
        for k in 0..=8 {
            let s = length_m * k as f64 / 8.0;
            let u = {
                let (mut lo, mut hi) = (0.0, u_end);
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if arc(mid) < s {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                0.5 * (lo + hi)
            };
            let p = at(g, s);
            assert!((p.x_m - u).abs() < 1e-9, "station {s}: x {} vs {u}", p.x_m);
            let kappa = 2.0 * c / (1.0 + 4.0 * c * c * u * u).powf(1.5);
            assert!(
                (p.curvature_1pm - kappa).abs() < 1e-12,
                "station {s}: {} vs {kappa}",
                p.curvature_1pm
            );
            assert!((p.heading_rad - (2.0 * c * u).atan()).abs() < 1e-12);
        }
    }

    /// A paramPoly3 given over p in [0, 1] (`pRange = "normalized"`) and the same
    /// curve over p in [0, L] (`"arcLength"`, its coefficients scaled by L^-k) are the
    /// same points at the same stations.
    #[test]
    fn normalized_and_arc_length_param_poly3_agree() {
        let length_m = 50.0;
        let (u, v) = ([0.0, 48.0, 3.0, -1.0], [0.0, 0.0, 6.0, -2.5]);
        let scale = |c: [f64; 4]| [c[0], c[1] / length_m, c[2] / length_m.powi(2), c[3] / length_m.powi(3)];
        let g = |curve| Geometry {
            start_station_m: 0.0,
            x_m: 1.0,
            y_m: 2.0,
            heading_rad: -0.3,
            length_m,
            curve,
        };
        let normalized = g(Curve::ParamPoly3 { u, v, p_end: 1.0 });
        let arc_length = g(Curve::ParamPoly3 {
            u: scale(u),
            v: scale(v),
            p_end: length_m,
        });
        for k in 0..=25 {
            let (a, b) = (at(normalized, 2.0 * k as f64), at(arc_length, 2.0 * k as f64));
            assert!((a.x_m - b.x_m).hypot(a.y_m - b.y_m) < 1e-9, "{a:?} {b:?}");
            assert!((a.heading_rad - b.heading_rad).abs() < 1e-12);
        }
        // The end is where the polynomial ends, whatever its own arc length.
        let end = at(normalized, length_m);
        let (s, c) = (-0.3f64).sin_cos();
        let (lu, lv) = (u.iter().sum::<f64>(), v.iter().sum::<f64>());
        assert!((end.x_m - (1.0 + lu * c - lv * s)).abs() < 1e-9 && (end.y_m - (2.0 + lu * s + lv * c)).abs() < 1e-9);
    }

    /// Every kind of geometry driven backwards passes the same points in the opposite
    /// order: the reversed geometry's pose at u is the original's at L - u, heading
    /// turned by pi and curvature negated.
    #[test]
    fn reversed_geometries_retrace_their_points() {
        let base = Geometry {
            start_station_m: 5.0,
            x_m: 10.0,
            y_m: -4.0,
            heading_rad: 1.2,
            length_m: 60.0,
            curve: Curve::Line,
        };
        let curves = [
            Curve::Line,
            Curve::Arc { curvature_1pm: 0.02 },
            Curve::Spiral {
                start_curvature_1pm: -0.01,
                end_curvature_1pm: 0.03,
            },
            Curve::ParamPoly3 {
                u: [0.0, 55.0, 4.0, -1.0],
                v: [0.0, 0.0, 9.0, -4.0],
                p_end: 1.0,
            },
        ];
        for curve in curves {
            let g = Geometry { curve, ..base };
            let r = g.reversed(100.0);
            assert_eq!(r.start_station_m, 100.0);
            for k in 0..=12 {
                let u = base.length_m * k as f64 / 12.0;
                let (a, b) = (at(g, base.length_m - u), at(r, u));
                assert!(
                    (a.x_m - b.x_m).hypot(a.y_m - b.y_m) < 1e-9,
                    "{curve:?} at {u}: {a:?} {b:?}"
                );
                assert!(
                    wrap_angle(a.heading_rad + PI - b.heading_rad).abs() < 1e-9,
                    "{curve:?} at {u}"
                );
                assert!((a.curvature_1pm + b.curvature_1pm).abs() < 1e-9, "{curve:?} at {u}");
            }
        }
    }
}
