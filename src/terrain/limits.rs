//! The limits every road file is checked against (cell size, width, wavelength,
//! slope): a leaf, so the file readers that share them (`file`, `relief_file`,
//! `survey`, `curved_file`, `heightmap`, `opendrive`) need not name each other.

/// Default heightfield cell size, m.
pub const DEFAULT_CELL_SIZE_M: f64 = 0.5;
/// Allowed heightfield cell sizes, m: finer costs memory for nothing, coarser than the
/// issue's 0.5 m makes the chord grade depart from the road's.
pub const CELL_SIZE_RANGE_M: (f64, f64) = (0.05, 0.5);
/// Default width of the heightfield across the road, m.
pub const DEFAULT_ROAD_WIDTH_M: f64 = 8.0;

/// Shortest wavelength a profile's component may have, in heightfield cells: a shorter
/// wave aliases on the grid (a 1 m wave on 0.5 m cells samples to a flat road), so the
/// surface the car drives on is not the profile the metrics' grade is computed from.
pub const MIN_WAVELENGTH_CELLS: f64 = 8.0;

/// Largest |slope| (rise over run) a profile may have anywhere: 100 % (45 degrees).
pub const MAX_ABS_SLOPE: f64 = 1.0;

/// Width of a road's modelled surface a road file may give, m.
pub const ROAD_WIDTH_RANGE_M: (f64, f64) = (3.0, 50.0);
