//! Terrain: the road's analytic definition (ground truth) and the rapier heightfield
//! collider built from it.
//!
//! The road runs along world +x; its elevation h(x) does not vary across the road (y).
//! Like Chrono's terrain, it answers three questions at a point: height, normal,
//! friction. Controllers never ask it; tests, metrics and the simulator's trace do.

mod file;
mod heightfield;
pub mod profile;

pub use file::{
    fractal_components, read_profile_csv, CELL_SIZE_RANGE_M, DEFAULT_CELL_SIZE_M, DEFAULT_ROAD_WIDTH_M, MAX_ABS_SLOPE,
};
pub use heightfield::{build_heightfield, TerrainExtent};

use std::path::PathBuf;

use profile::Profile;
use rapier3d::math::Vector;

/// Length of road kept behind the car's start station, m.
pub const RUN_UP_M: f64 = 20.0;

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
        }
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

    /// Elevation of the road surface at world (x, y), m.
    pub fn height_m(&self, x_m: f64, _y_m: f64) -> f64 {
        self.profile.height_m(x_m)
    }

    /// Road grade at station `x_m`, positive uphill in +x, rad.
    pub fn grade_rad(&self, x_m: f64) -> f64 {
        self.profile.grade_rad(x_m)
    }

    /// Unit surface normal (world frame, z up) at world (x, y).
    pub fn normal(&self, x_m: f64, _y_m: f64) -> Vector {
        Vector::new(-self.profile.slope(x_m), 0.0, 1.0).normalize()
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
