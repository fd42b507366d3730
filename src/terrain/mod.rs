//! Terrain: the road's analytic definition (ground truth) and the rapier heightfield
//! collider built from it.
//!
//! The simulator knows a road only through the [`Road`] trait. Like Chrono's terrain,
//! a road answers three questions at a world point (x, y): height, normal, friction;
//! it also gives its own frame (station along the road, lateral offset, tangent and
//! grade at a station) and how to build its collider. Controllers never ask it; tests,
//! metrics and the simulator's trace do.
//!
//! [`Terrain`], the terrain file's road, runs along world +x (station = x, lateral
//! offset = y): its centre line's elevation h(x) plus its reliefs ([`relief`]:
//! cross-fall, banking, potholes, bumps, washboard, kerbs, ISO 8608 roughness), which
//! may vary across the road.

pub mod ambient;
pub mod centerline;
pub mod curved;
mod curved_file;
mod file;
pub mod generated;
mod heightfield;
pub mod heightmap;
mod limits;
pub mod opendrive;
pub mod profile;
pub mod relief;
mod relief_file;
pub mod scaled;
pub mod smoothing;
pub mod survey;

pub use curved_file::{is_curved_road_file, MAX_ABS_SUPERELEVATION_RAD};
pub use file::fractal_components;
pub use heightfield::{build_heightfield, TerrainExtent};
pub use limits::{
    CELL_SIZE_RANGE_M, DEFAULT_CELL_SIZE_M, DEFAULT_ROAD_WIDTH_M, MAX_ABS_SLOPE, MIN_WAVELENGTH_CELLS,
    ROAD_WIDTH_RANGE_M,
};
pub use relief_file::{DEFAULT_WAVES_PER_OCTAVE, MAX_LATERAL_PCT, MIN_RAMP_CELLS};
pub use survey::{read_profile_csv, read_profile_csv_columns, read_profile_gpx};

use std::path::PathBuf;
use std::sync::Arc;

use profile::Profile;
use rapier3d::math::Vector;
use rapier3d::parry::utils::Array2;
use rapier3d::prelude::Collider;
use relief::Relief;

/// Length of road kept behind the car's start station, m.
pub const RUN_UP_M: f64 = 20.0;

/// A road the simulator can drive on: the ground truth at world points, the road's
/// own frame, and what its collider is built from.
///
/// Everything the simulator knows of the terrain goes through this trait, so a new
/// kind of road (a surface whose height varies across the road, a road that curves so
/// that its station is not x) is a new implementation, not a change to `sim`.
///
/// World frame: x, y horizontal (y to the left of a road running along +x), z up.
/// The road frame: the *station* is the distance along the road's centre line
/// (measured horizontally), the *lateral offset* the horizontal distance to its left.
pub trait Road {
    /// Human-readable name, e.g. the file stem `undulating`.
    fn name(&self) -> &str;

    /// Station where the car starts, m.
    fn start_station_m(&self) -> f64;

    /// Stations the road covers, or `None` when it extends without bound, m.
    fn domain_m(&self) -> Option<(f64, f64)>;

    /// Elevation of the surface at world (x, y), m.
    fn height_m(&self, x_m: f64, y_m: f64) -> f64;

    /// Unit surface normal (world frame, z up) at world (x, y).
    fn normal(&self, x_m: f64, y_m: f64) -> Vector;

    /// Scale of the tire's peak friction (PAC2002's lambda_mu) at world (x, y).
    fn friction_scale(&self, x_m: f64, y_m: f64) -> f64;

    /// The road frame's coordinates of world (x, y): (station, lateral offset), m.
    fn road_coordinates_m(&self, x_m: f64, y_m: f64) -> (f64, f64);

    /// The world (x, y) of the point at `station_m` and `lateral_m` (the inverse of
    /// [`Road::road_coordinates_m`]), m.
    fn world_xy_m(&self, station_m: f64, lateral_m: f64) -> (f64, f64);

    /// Unit tangent of the centre line at `station_m` (world frame, toward increasing
    /// station, climbing with the grade).
    fn tangent(&self, station_m: f64) -> Vector;

    /// Signed horizontal curvature of the centre line at `station_m`: positive when
    /// it turns left (counter-clockwise seen from above), 1/m. The default, 0, is a
    /// straight road's.
    fn curvature_1pm(&self, _station_m: f64) -> f64 {
        0.0
    }

    /// Grade of the centre line at `station_m`: the angle of [`Road::tangent`] above the
    /// horizontal, positive uphill toward increasing station, rad.
    fn grade_rad(&self, station_m: f64) -> f64;

    /// [`Road::tangent`] and [`Road::grade_rad`] at `station_m` together; an
    /// implementation may share the work.
    fn tangent_and_grade(&self, station_m: f64) -> (Vector, f64) {
        (self.tangent(station_m), self.grade_rad(station_m))
    }

    /// Grade of the surface the car drives on at `station_m`, on the collider built
    /// over `tile` ([`Road::collider`]), rad: the ground truth the trace and the
    /// metrics report. The default is the slope along the centre line of the
    /// heightfield cell that holds the station, the chord between its two nodes (as
    /// [`build_heightfield`] places them, from `tile.x_min_m` in whole cells); it
    /// differs from [`Road::grade_rad`] where the profile curves within a cell. A road
    /// with its own collider gives its own.
    fn surface_grade_rad(&self, station_m: f64, tile: TerrainExtent) -> f64 {
        let cell = self.cell_size_m();
        let last = ((tile.x_max_m - tile.x_min_m) / cell).round() - 1.0;
        let j = ((station_m - tile.x_min_m) / cell).floor().clamp(0.0, last.max(0.0));
        let x0_m = tile.x_min_m + j * cell;
        let (xa, ya) = self.world_xy_m(x0_m, 0.0);
        let (xb, yb) = self.world_xy_m(x0_m + cell, 0.0);
        ((self.height_m(xb, yb) - self.height_m(xa, ya)) / cell).atan()
    }

    /// Cell size of the road's heightfield, m.
    fn cell_size_m(&self) -> f64;

    /// Width of the modelled surface across the road (centred on the centre line), m.
    fn road_width_m(&self) -> f64;

    /// The air over the road (default: ISA sea level, 1.225 kg/m^3).
    fn ambient(&self) -> ambient::Ambient {
        ambient::Ambient::default()
    }

    /// Heights at the nodes of a grid: element (i, j) is `height_m(x_m[j], y_m[i])`.
    /// The default asks [`Road::height_m`] at every node; an implementation may answer
    /// the same numbers faster.
    fn grid_heights_m(&self, x_m: &[f64], y_m: &[f64]) -> Array2<f64> {
        Array2::from_fn(y_m.len(), x_m.len(), |i, j| self.height_m(x_m[j], y_m[i]))
    }

    /// The road's collider between stations `station_min_m` and `station_max_m`, and
    /// the stretch it covers. The default is [`build_heightfield`], a grid along world
    /// x: right for a road whose centre line is the x axis (station = x, lateral = y),
    /// whatever its surface; a road that curves gives its own.
    fn collider(&self, station_min_m: f64, station_max_m: f64) -> (Collider, TerrainExtent) {
        build_heightfield(self, station_min_m, station_max_m)
    }
}

/// A road shared between the simulation and its users (the recorder, tests).
pub type SharedRoad = Arc<dyn Road + Send + Sync>;

/// Where a road bends within a reach of its start ([`bend_within`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bend {
    /// The first station with a curvature, m.
    pub first_station_m: f64,
    /// The station of the largest |curvature|, m.
    pub tightest_station_m: f64,
    /// That curvature, 1/m (positive left).
    pub tightest_curvature_1pm: f64,
}

/// How `road` bends within `reach_m` past its start (sampled every metre, up to the end
/// of its domain); `None` for a road straight over that reach.
pub fn bend_within(road: &dyn Road, reach_m: f64) -> Option<Bend> {
    let start_m = road.start_station_m();
    let end_m = road.domain_m().map_or(f64::INFINITY, |d| d.1);
    let mut bend: Option<Bend> = None;
    for s in (0..=reach_m.max(0.0) as usize)
        .map(|k| start_m + k as f64)
        .take_while(|&s| s <= end_m)
    {
        let kappa = road.curvature_1pm(s);
        if kappa == 0.0 {
            continue;
        }
        let b = bend.get_or_insert(Bend {
            first_station_m: s,
            tightest_station_m: s,
            tightest_curvature_1pm: kappa,
        });
        if kappa.abs() > b.tightest_curvature_1pm.abs() {
            (b.tightest_station_m, b.tightest_curvature_1pm) = (s, kappa);
        }
    }
    bend
}

/// Loads any road file: the one entry point the experiment and the sweeps use, so a
/// new kind of road file is a new branch here, not a change to its users. Every
/// road file is a terrain file ([`Terrain::load`]), a height map (top-level `kind =
/// "height-map"`: [`heightmap::HeightMapRoad`]), a curved-road file (TOML with
/// `[[plan_view]]`: [`curved::CurvedRoad::load`]), an OpenDRIVE file (`.xodr`: its
/// first road, [`opendrive::load`]) or a road file that picks a road or route of one
/// (`kind = "opendrive"`: [`opendrive::load_road_file`]).
pub fn load_road(path: &std::path::Path) -> Result<SharedRoad, crate::config::ConfigError> {
    Ok(match load_road_file(path)? {
        LoadedRoad::Terrain(terrain) => Arc::new(terrain),
        LoadedRoad::Other { road, .. } => road,
    })
}

/// [`load_road`], with `selection` (when given) picking the road or route of an
/// OpenDRIVE map (`.xodr`) instead of its first road: the CLI's `--road-id`, `--route`
/// and `--route-length`. A selection is refused for any other kind of file (a road
/// file of `kind = "opendrive"` picks its own with `road_id` and `route`).
pub fn load_road_selected(
    path: &std::path::Path,
    selection: Option<&opendrive::Selection>,
) -> Result<SharedRoad, crate::config::ConfigError> {
    let Some(selection) = selection else {
        return load_road(path);
    };
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xodr")) {
        return Ok(Arc::new(opendrive::load_selection(path, selection)?));
    }
    let (key, value) = match (&selection.road_id, &selection.route) {
        (_, opendrive::RouteSpec::Roads(ids)) => ("route", format!("{ids:?}")),
        (_, opendrive::RouteSpec::Length(m)) => ("route_length_m", format!("{m}")),
        (Some(id), _) => ("road_id", format!("{id:?}")),
        (None, opendrive::RouteSpec::Single) => ("road_width_m", format!("{:?}", selection.road_width_m)),
    };
    Err(crate::config::ConfigError::Value {
        path: path.to_owned(),
        key: key.into(),
        value,
        allowed: "picks a road of an OpenDRIVE map: the terrain must be a .xodr file (a road file of \
                  kind = \"opendrive\" sets road_id and route in the file)"
            .into(),
    })
}

/// A road file as [`load_road_file`] read it.
#[derive(Clone)]
pub enum LoadedRoad {
    /// A terrain file's road (a value: a sweep sets its surface).
    Terrain(Terrain),
    /// Any other kind of road.
    Other {
        /// The road.
        road: SharedRoad,
        /// Everything it was built from, as text (its `Debug` form), so that a change
        /// in a file it reads (a height map's grid) changes a sweep's fingerprint.
        content: String,
    },
}

/// [`load_road`], keeping a terrain file's road as a [`Terrain`] value.
pub fn load_road_file(path: &std::path::Path) -> Result<LoadedRoad, crate::config::ConfigError> {
    let other = |road: SharedRoad, content: String| LoadedRoad::Other { road, content };
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xodr")) {
        let road = opendrive::load(path)?;
        let content = format!("{road:?}");
        return Ok(other(Arc::new(road), content));
    }
    if road_file_kind(path).as_deref() == Some(opendrive::OPENDRIVE_KIND) {
        let road = opendrive::load_road_file(path)?;
        let content = format!("{road:?}");
        return Ok(other(Arc::new(road), content));
    }
    if road_file_kind(path).as_deref() == Some(heightmap::HEIGHT_MAP_KIND) {
        let road = heightmap::HeightMapRoad::load(path)?;
        let content = format!("{road:?}");
        return Ok(other(Arc::new(road), content));
    }
    if is_curved_road_file(path) {
        let road = curved::CurvedRoad::load(path)?;
        let content = format!("{road:?}");
        return Ok(other(Arc::new(road), content));
    }
    Ok(LoadedRoad::Terrain(Terrain::load(path)?))
}

/// The top-level `kind` string of a road file, if it reads as TOML and has one (the
/// loader then reports any error in full).
fn road_file_kind(path: &std::path::Path) -> Option<String> {
    let text = crate::config::read_input_text(path).ok()?;
    let table: toml::Table = toml::from_str(&text).ok()?;
    table.get("kind")?.as_str().map(str::to_owned)
}

/// The road surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Human-readable name, e.g. "dry asphalt".
    pub name: String,
    /// Scales the tire's peak friction (PAC2002's lambda_mu): 1.0 on the dry asphalt
    /// the tire was characterised on, about 0.6-0.7 wet.
    pub friction_scale: f64,
}

/// A loaded, checked terrain.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// File stem, e.g. `undulating`.
    pub name: String,
    /// What the terrain is for.
    pub description: String,
    /// The file it came from.
    pub source: PathBuf,
    /// The analytic elevation profile.
    pub profile: Profile,
    /// The road surface.
    pub surface: Surface,
    /// Heightfield cell size, m.
    pub cell_size_m: f64,
    /// Heightfield width across the road, m.
    pub road_width_m: f64,
    /// Station where the car starts, m.
    pub start_station_m: f64,
    /// The air over it (the file's `[ambient]`; default ISA sea level).
    pub ambient: ambient::Ambient,
    /// What the surface adds to the profile's elevation, by station and lateral
    /// offset (the file's `[lateral_profile]`, `[[feature]]`s and `[roughness]`, in
    /// that order); none: the elevation is the profile's alone, the same across the
    /// road.
    pub reliefs: Vec<relief::ReliefKind>,
}

impl Terrain {
    /// A flat dry road, for tests and examples.
    pub fn flat() -> Self {
        Self::from_profile("flat", Profile::Flat)
    }

    /// A dry road with the given profile and default heightfield settings.
    pub fn from_profile(name: &str, profile: Profile) -> Self {
        Self {
            name: name.to_owned(),
            description: String::new(),
            source: PathBuf::new(),
            profile,
            surface: Surface {
                name: "dry asphalt".into(),
                friction_scale: 1.0,
            },
            cell_size_m: DEFAULT_CELL_SIZE_M,
            road_width_m: DEFAULT_ROAD_WIDTH_M,
            start_station_m: 0.0,
            ambient: ambient::Ambient::default(),
            reliefs: Vec::new(),
        }
    }

    /// The same terrain with `relief` added to its reliefs.
    pub fn with_relief(mut self, relief: relief::ReliefKind) -> Self {
        self.reliefs.push(relief);
        self
    }

    /// A sine road h = A sin(2 pi x / wavelength) whose peak slope (rise over run) is
    /// `peak_slope`, so A = peak_slope wavelength / (2 pi).
    pub fn sine_road(peak_slope: f64, wavelength_m: f64) -> Self {
        let amplitude_m = peak_slope * wavelength_m / std::f64::consts::TAU;
        let components = vec![profile::Sine {
            amplitude_m,
            wavelength_m,
            phase_rad: 0.0,
        }];
        let name = format!("sine-{}pct-{wavelength_m}m", 100.0 * peak_slope);
        Self::from_profile(&name, Profile::sines(components))
    }

    /// A seeded fractal road (as `random-road`: 4 octaves, persistence 0.4, lacunarity
    /// 2, longest wavelength `longest_wavelength_m`), scaled so that its components'
    /// peak slopes add up to `peak_slope`: the road's grade never exceeds it.
    pub fn fractal_road(seed: u64, peak_slope: f64, longest_wavelength_m: f64) -> Self {
        let mut components = fractal_components(seed, 4, longest_wavelength_m, 1.0, 0.4, 2.0);
        let bound: f64 = components
            .iter()
            .map(|c| c.amplitude_m * std::f64::consts::TAU / c.wavelength_m)
            .sum();
        for c in &mut components {
            c.amplitude_m *= peak_slope / bound;
        }
        let name = format!("fractal-{}pct-{longest_wavelength_m}m-seed{seed}", 100.0 * peak_slope);
        Self::from_profile(&name, Profile::sines(components))
    }

    /// Elevation of the road surface at world (x, y), m: the profile's plus the
    /// reliefs' (added in order).
    pub fn height_m(&self, x_m: f64, y_m: f64) -> f64 {
        let mut h = self.profile.height_m(x_m);
        for r in &self.reliefs {
            h += r.height_m(x_m, y_m);
        }
        h
    }

    /// Road grade at station `x_m`, positive uphill in +x, rad.
    pub fn grade_rad(&self, x_m: f64) -> f64 {
        self.profile.grade_rad(x_m)
    }

    /// Unit surface normal (world frame, z up) at world (x, y), from the profile's
    /// slope and the reliefs' slopes.
    pub fn normal(&self, x_m: f64, y_m: f64) -> Vector {
        if self.reliefs.is_empty() {
            return Vector::new(-self.profile.slope(x_m), 0.0, 1.0).normalize();
        }
        let (mut dx, mut dy) = (self.profile.slope(x_m), 0.0);
        for r in &self.reliefs {
            let (s, l) = r.slopes(x_m, y_m);
            dx += s;
            dy += l;
        }
        Vector::new(-dx, -dy, 1.0).normalize()
    }

    /// Friction scale of the surface at world (x, y).
    pub fn friction_scale(&self, _x_m: f64, _y_m: f64) -> f64 {
        self.surface.friction_scale
    }

    /// Stations the terrain can cover, or `None` when it extends without bound.
    pub fn domain_m(&self) -> Option<(f64, f64)> {
        self.profile.domain_m()
    }
}

/// The terrain file's road: a straight road along world +x (station = x, lateral
/// offset = y) whose elevation h(x) does not vary across it.
impl Road for Terrain {
    fn name(&self) -> &str {
        &self.name
    }

    fn start_station_m(&self) -> f64 {
        self.start_station_m
    }

    fn domain_m(&self) -> Option<(f64, f64)> {
        Terrain::domain_m(self)
    }

    fn height_m(&self, x_m: f64, y_m: f64) -> f64 {
        Terrain::height_m(self, x_m, y_m)
    }

    fn normal(&self, x_m: f64, y_m: f64) -> Vector {
        Terrain::normal(self, x_m, y_m)
    }

    fn friction_scale(&self, x_m: f64, y_m: f64) -> f64 {
        Terrain::friction_scale(self, x_m, y_m)
    }

    fn road_coordinates_m(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        (x_m, y_m)
    }

    fn world_xy_m(&self, station_m: f64, lateral_m: f64) -> (f64, f64) {
        (station_m, lateral_m)
    }

    fn tangent(&self, station_m: f64) -> Vector {
        let grade_rad = Terrain::grade_rad(self, station_m);
        Vector::new(grade_rad.cos(), 0.0, grade_rad.sin())
    }

    fn grade_rad(&self, station_m: f64) -> f64 {
        Terrain::grade_rad(self, station_m)
    }

    /// One evaluation of the profile for both.
    fn tangent_and_grade(&self, station_m: f64) -> (Vector, f64) {
        let grade_rad = Terrain::grade_rad(self, station_m);
        (Vector::new(grade_rad.cos(), 0.0, grade_rad.sin()), grade_rad)
    }

    fn cell_size_m(&self) -> f64 {
        self.cell_size_m
    }

    fn road_width_m(&self) -> f64 {
        self.road_width_m
    }

    fn ambient(&self) -> ambient::Ambient {
        self.ambient
    }

    /// The profile once per column (x), copied across the road, then each relief's
    /// grid added in order ([`relief::Relief::add_grid_heights_m`]): the same bits
    /// as [`Terrain::height_m`] node by node.
    fn grid_heights_m(&self, x_m: &[f64], y_m: &[f64]) -> Array2<f64> {
        let column: Vec<f64> = x_m.iter().map(|&x| self.profile.height_m(x)).collect();
        if self.reliefs.is_empty() {
            return Array2::from_fn(y_m.len(), x_m.len(), |_, j| column[j]);
        }
        let n = x_m.len();
        let mut heights: Vec<f64> = (0..y_m.len() * n).map(|k| column[k % n]).collect();
        for r in &self.reliefs {
            r.add_grid_heights_m(x_m, y_m, &mut heights);
        }
        Array2::from_fn(y_m.len(), n, |i, j| heights[i * n + j])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The terrain file's road as a [`Road`]: its grid heights (one profile sample per
    /// column) are exactly the per-node heights the trait's default would sample, its
    /// frame is the world's (station x, lateral y), and its tangent is the unit vector
    /// at the grade's angle.
    #[test]
    fn terrain_is_a_straight_road_along_x() {
        let terrain = Terrain::fractal_road(3, 0.08, 120.0);
        let road: &dyn Road = &terrain;
        let x_m: Vec<f64> = (0..200).map(|j| -20.0 + 0.37 * j as f64).collect();
        let y_m = [4.0, 1.5, 0.0, -2.25, -4.0];
        let grid = road.grid_heights_m(&x_m, &y_m);
        for (i, &y) in y_m.iter().enumerate() {
            for (j, &x) in x_m.iter().enumerate() {
                assert_eq!(grid[(i, j)].to_bits(), road.height_m(x, y).to_bits(), "({x}, {y})");
            }
        }
        for &x in &x_m {
            assert_eq!(road.road_coordinates_m(x, 1.25), (x, 1.25));
            assert_eq!(road.world_xy_m(x, -0.5), (x, -0.5));
            let t = road.tangent(x);
            assert_eq!(road.tangent_and_grade(x), (t, road.grade_rad(x)));
            assert!((t.length() - 1.0).abs() < 1e-15 && t.y == 0.0);
            assert!((t.z.atan2(t.x) - road.grade_rad(x)).abs() < 1e-15);
            assert!(
                road.normal(x, 0.0).dot(t).abs() < 1e-15,
                "the normal is normal to the road"
            );
        }
        assert_eq!(road.name(), terrain.name);
    }
}
