//! OpenDRIVE maps (1.1 to 1.8) as curved roads: one road of a map, or a route over
//! several roads that follows the map's road links and junction connections.
//!
//! The reader is tolerant in the way the standard allows: it reads only the elements
//! and attributes gradbed uses, wherever it finds them, and ignores the rest (headers,
//! `userData` and `include` anywhere, road marks, objects and signals of any type,
//! vendor elements). What it reads it checks, and a refusal names the element, the
//! road's id and the line. Read, per road of the route:
//!
//! - `road@id`, `@length`, `@junction`, `link/predecessor` and `link/successor`;
//! - `planView/geometry` (`s`, `x`, `y`, `hdg`, `length`) with a `line`, `arc`
//!   (`curvature`), `spiral` (`curvStart`, `curvEnd`), `poly3` (`a`..`d`) or
//!   `paramPoly3` (`aU`..`dV`, `pRange` "arcLength" or "normalized");
//! - `elevationProfile/elevation` and `lateralProfile/superelevation` (`s`, `a`..`d`;
//!   superelevation in rad, positive falling to the right); a `lateralProfile/shape`
//!   is refused (a cross section is read from superelevation alone);
//! - the first `lanes/laneSection`'s lanes (`@id`, `@type`, the first `width`'s `a`):
//!   the road's width is that of its driving lanes, [`DRIVING_LANE_TYPES`], the same
//!   on both sides of the reference line (twice the wider side), so the strip under
//!   the car covers every driving lane whichever side the route takes. The lanes
//!   outside them (sidewalks, shoulders, borders, parking) are built as a shoulder on
//!   each side, up to [`MAX_SHOULDER_M`] and as wide as the tightest bend allows.
//! - `junction/connection` (`incomingRoad`, `connectingRoad` or a direct junction's
//!   `linkedRoad`, `contactPoint`).
//!
//! Which road: the file's first road, or the one a road file names (`kind =
//! "opendrive"`: [`OpenDriveRoadFile`]). A route is a list of road ids, each linked to
//! the one before (directly, or through a junction: a connecting road the list leaves
//! out is put in), or a start road and a length, followed through the successor links
//! and, at a junction, the connection that turns least. Each road is driven forward
//! or backward as its link's contact point says; a backward road's geometries,
//! elevation and superelevation are run in reverse.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use roxmltree::{Document, Node, ParsingOptions};
use serde::Deserialize;

use super::centerline::{Centerline, CenterlineError, Curve, Geometry, MAX_ABS_CURVATURE_1PM};
use super::curved::{CubicProfile, CubicSection, CurvedRoad};
use super::curved_file::{
    check_curve, check_profile_values, check_profiles, cubic_profile, max_curvature_1pm, rekey, stem, widest_strip_m,
    Keys, MAX_ABS_ELEVATION_M, MAX_ABS_SUPERELEVATION_RAD, XODR_KEYS,
};
use super::file::ROAD_WIDTH_RANGE_M;
use super::{Surface, RUN_UP_M};
use crate::config::{read_input_text, read_toml, Checker, ConfigError};

/// The top-level `kind` of a road file that takes a road or a route from an OpenDRIVE
/// map.
pub const OPENDRIVE_KIND: &str = "opendrive";

/// The lane types (OpenDRIVE 1.4 to 1.8) whose width is the road's: lanes a car
/// drives in.
pub const DRIVING_LANE_TYPES: [&str; 8] = [
    "driving",
    "bidirectional",
    "entry",
    "exit",
    "onRamp",
    "offRamp",
    "connectingRamp",
    "slipLane",
];

/// Largest gap in position between two geometries of a map, or between one road's end
/// and the next road's start on a route, m: maps exported by tools join their pieces
/// to about a millimetre (RoadRunner's to 1.1 mm), a little over the centre line's
/// own default ([`super::centerline::CONTINUITY_TOLERANCE_M`]).
pub const MAP_CONTINUITY_TOLERANCE_M: f64 = 0.005;
/// Largest gap in heading there, rad.
pub const MAP_CONTINUITY_TOLERANCE_RAD: f64 = 0.005;

/// Longest geometry, m (as the curved-road file's).
pub const MAX_GEOMETRY_LENGTH_M: f64 = 1e5;

/// The width each geometry's curvature is first checked against, m: 1 m, so the check
/// is the centre line's own limit (a 1 m radius); the road's real width is checked
/// once the route is built, against its tightest bend.
const CURVE_CHECK_WIDTH_M: f64 = 1.0;

/// The widest shoulder (the lanes outside the driving lanes) the road's surface
/// takes on each side, m.
pub const MAX_SHOULDER_M: f64 = 3.0;

/// A lane section's widths: the driving lanes' and the shoulder each side.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LaneWidths {
    /// Twice the wider side's driving lanes, m.
    driving_m: f64,
    /// The lanes outside the driving lanes on the wider side (shoulders, sidewalks,
    /// borders, parking), at most [`MAX_SHOULDER_M`], m.
    shoulder_m: f64,
}

/// Longest route, m.
pub const MAX_ROUTE_LENGTH_M: f64 = 100_000.0;

/// Which part of an OpenDRIVE map to drive.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selection {
    /// The road to start on (the file's first road when `None`).
    pub road_id: Option<String>,
    /// What follows it.
    pub route: RouteSpec,
    /// The strip's width, m, instead of the driving lanes' and their shoulders' (a
    /// road file's `road_width_m`, the CLI's `--road-width`).
    pub road_width_m: Option<f64>,
}

impl Selection {
    /// The selection that loose settings make (the CLI's `--road-id`, `--route`,
    /// `--route-length`, `--road-width`; Python's keywords): `None` when none is given.
    /// Both a route and a route length, or a length outside (0, [`MAX_ROUTE_LENGTH_M`]],
    /// is an error naming the setting (the road width is checked when the map is read).
    pub fn from_parts(
        road_id: Option<String>,
        route: Option<Vec<String>>,
        route_length_m: Option<f64>,
        road_width_m: Option<f64>,
    ) -> Result<Option<Self>, String> {
        let route = match (route, route_length_m) {
            (Some(_), Some(_)) => return Err("route and route_length_m: give one of them, not both".into()),
            (Some(ids), None) => RouteSpec::Roads(ids),
            (None, Some(m)) if !(m > 0.0 && m <= MAX_ROUTE_LENGTH_M) => {
                return Err(format!("route_length_m = {m}: must be in (0, {MAX_ROUTE_LENGTH_M}] m"))
            }
            (None, Some(m)) => RouteSpec::Length(m),
            (None, None) if road_id.is_none() && road_width_m.is_none() => return Ok(None),
            (None, None) => RouteSpec::Single,
        };
        Ok(Some(Self {
            road_id,
            route,
            road_width_m,
        }))
    }
}

/// How a route goes on from its first road.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum RouteSpec {
    /// The first road alone.
    #[default]
    Single,
    /// These roads in this order (the first is the start road), each linked to the one
    /// before.
    Roads(Vec<String>),
    /// From the start road through successor links, turning least at junctions, until
    /// at least this length, m.
    Length(f64),
}

/// A road file that takes a road or route from an OpenDRIVE map:
///
/// ```toml
/// kind = "opendrive"
/// description = "Town04's highway loop"
/// opendrive = "maps/Town04.xodr"   # relative to this file
/// road_id = "35"                   # optional: the start road (default: the first)
/// route = ["35", "36", "37"]       # optional: roads in order (junctions' connecting
///                                  #   roads may be left out), or
/// route_length_m = 1500.0          # follow the links for at least this length
/// start_station_m = 20.0           # optional: default the first station + 20 m
/// cell_size_m = 0.5                # optional, as a terrain file's
/// road_width_m = 8.0               # optional: default the driving lanes and shoulders
/// [surface]                        # optional: default dry asphalt
/// name = "dry asphalt"
/// friction_scale = 1.0
/// ```
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenDriveRoadFile {
    /// Must be [`OPENDRIVE_KIND`].
    pub kind: String,
    /// What the road is for.
    #[serde(default)]
    pub description: String,
    /// The map, relative to the road file.
    pub opendrive: PathBuf,
    /// The start road's id.
    #[serde(default)]
    pub road_id: Option<String>,
    /// The route's road ids, in order.
    #[serde(default)]
    pub route: Option<Vec<String>>,
    /// The route's least length, m.
    #[serde(default)]
    pub route_length_m: Option<f64>,
    /// Where the car starts, m.
    #[serde(default)]
    pub start_station_m: Option<f64>,
    /// Heightfield cell size, m.
    #[serde(default)]
    pub cell_size_m: Option<f64>,
    /// The strip's width, m.
    #[serde(default)]
    pub road_width_m: Option<f64>,
    /// The road surface.
    #[serde(default)]
    pub surface: Option<SurfaceKeys>,
}

/// A road file's `[surface]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceKeys {
    /// Its name.
    pub name: String,
    /// Scales the tire's peak friction.
    pub friction_scale: f64,
}

/// Loads an OpenDRIVE file's first road (what [`super::load_road_file`] does with a
/// `.xodr`).
pub fn load(path: &Path) -> Result<CurvedRoad, ConfigError> {
    load_selection(path, &Selection::default())
}

/// Loads a road file of [`OPENDRIVE_KIND`]: the map it names, the road or route it
/// picks, its surface and start.
pub fn load_road_file(path: &Path) -> Result<CurvedRoad, ConfigError> {
    let file: OpenDriveRoadFile = read_toml(path)?;
    let c = Checker::new(path);
    if file.kind != OPENDRIVE_KIND {
        return Err(c.error(
            "kind",
            format!("\"{}\"", file.kind),
            format!("must be \"{OPENDRIVE_KIND}\""),
        ));
    }
    let route = match (&file.route, file.route_length_m) {
        (Some(_), Some(_)) => {
            return Err(c.error(
                "route_length_m",
                "given with `route`",
                "give either `route` (road ids) or `route_length_m`, not both",
            ))
        }
        (Some(ids), None) => {
            if ids.is_empty() {
                return Err(c.error("route", "[]", "must list at least one road id"));
            }
            if let Some(first) = &file.road_id {
                if first != &ids[0] {
                    return Err(c.error(
                        "road_id",
                        format!("\"{first}\""),
                        format!("must be the route's first road (\"{}\") or left out", ids[0]),
                    ));
                }
            }
            RouteSpec::Roads(ids.clone())
        }
        (None, Some(length_m)) => {
            RouteSpec::Length(c.range_open_low("route_length_m", length_m, 0.0, MAX_ROUTE_LENGTH_M, "m")?)
        }
        (None, None) => RouteSpec::Single,
    };
    let road_id = file
        .road_id
        .clone()
        .or_else(|| file.route.as_ref().and_then(|r| r.first().cloned()));
    let (cell_size_m, road_width_m, friction_scale) = super::file::check_surface_keys(
        &c,
        file.cell_size_m,
        file.road_width_m,
        file.surface.as_ref().map_or(1.0, |s| s.friction_scale),
    )?;
    let map = path.parent().unwrap_or(Path::new(".")).join(&file.opendrive);
    let selection = Selection {
        road_id,
        route,
        road_width_m: file.road_width_m.map(|_| road_width_m),
    };
    let mut road = load_selection(&map, &selection)?;
    if let Some(s) = &file.surface {
        road.surface = Surface {
            name: s.name.clone(),
            friction_scale,
        };
    }
    road.cell_size_m = cell_size_m;
    let (s0, s1) = road.centerline.station_range_m();
    road.start_station_m = c.range(
        "start_station_m",
        file.start_station_m.unwrap_or(road.start_station_m),
        s0,
        s1,
        "m (the route's stations)",
    )?;
    if !file.description.is_empty() {
        road.description = format!("{} ({})", file.description, road.description);
    }
    road.name = stem(path);
    road.source = path.to_owned();
    Ok(road)
}

/// Loads the road or route `selection` picks from the OpenDRIVE file at `path`.
pub fn load_selection(path: &Path, selection: &Selection) -> Result<CurvedRoad, ConfigError> {
    let text = read_input_text(path)?;
    let options = ParsingOptions {
        allow_dtd: true,
        ..ParsingOptions::default()
    };
    let doc = Document::parse_with_options(&text, options).map_err(|e| ConfigError::Parse {
        path: path.to_owned(),
        key_hint: String::new(),
        message: format!("not well-formed XML: {e}"),
    })?;
    let map = Map::new(path, &doc)?;
    let route = map.route(selection)?;
    map.curved_road(&route, selection.road_width_m)
}

/// Which end of a road.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Start,
    End,
}

/// One road of a route and the way it is driven.
#[derive(Debug, Clone, PartialEq)]
struct Leg {
    id: String,
    forward: bool,
}

/// A link's target.
#[derive(Debug, Clone, PartialEq)]
enum Link {
    Road { id: String, contact: Option<End> },
    Junction { id: String },
}

/// The map: its roads and junctions by id (their elements, read as the route needs
/// them).
struct Map<'a, 'input> {
    path: &'a Path,
    doc: &'a Document<'input>,
    roads: Vec<Node<'a, 'input>>,
    by_id: HashMap<&'a str, Node<'a, 'input>>,
    junctions: HashMap<&'a str, Node<'a, 'input>>,
}

/// A road's plan view, profiles and width as read.
struct RoadData {
    geometries: Vec<Geometry>,
    /// Where the geometries' elements start in the text (bytes; the line is worked out
    /// only for an error: it costs a scan of the text before it).
    offsets: Vec<usize>,
    elevation: Vec<CubicSection>,
    superelevation: Vec<CubicSection>,
    /// Twice the wider side's driving lanes, m (`None`: no driving lane).
    driving_width_m: Option<LaneWidths>,
    length_m: f64,
}

impl<'a, 'input> Map<'a, 'input> {
    fn new(path: &'a Path, doc: &'a Document<'input>) -> Result<Self, ConfigError> {
        let root = doc.root_element();
        if !root.has_tag_name("OpenDRIVE") {
            return Err(ConfigError::Parse {
                path: path.to_owned(),
                key_hint: String::new(),
                message: format!(
                    "line {}: the root element is <{}>, not <OpenDRIVE>: not an OpenDRIVE file",
                    doc.text_pos_at(root.range().start).row,
                    root.tag_name().name()
                ),
            });
        }
        let roads: Vec<Node> = root.children().filter(|n| n.has_tag_name("road")).collect();
        let mut map = Map {
            path,
            doc,
            roads: roads.clone(),
            by_id: HashMap::new(),
            junctions: HashMap::new(),
        };
        for road in roads {
            let id = map.attr(road, "id", None)?;
            if map.by_id.insert(id, road).is_some() {
                return Err(map.error(road, Some(id), "a second <road> with this id: road ids must be unique"));
            }
        }
        for junction in root.children().filter(|n| n.has_tag_name("junction")) {
            let id = map.attr(junction, "id", None)?;
            map.junctions.insert(id, junction);
        }
        Ok(map)
    }

    /// The line of `node`'s start.
    fn line(&self, node: Node) -> u32 {
        self.line_at(node.range().start)
    }

    /// The line of byte `offset` of the text (a scan from the start: for errors only).
    fn line_at(&self, offset: usize) -> u32 {
        self.doc.text_pos_at(offset).row
    }

    /// An error at `node` (of road `road`, if any).
    fn error(&self, node: Node, road: Option<&str>, message: impl std::fmt::Display) -> ConfigError {
        ConfigError::Parse {
            path: self.path.to_owned(),
            key_hint: format!(
                "line {}: <{}>{}: ",
                self.line(node),
                node.tag_name().name(),
                road.map_or(String::new(), |id| format!(" of road id=\"{id}\""))
            ),
            message: message.to_string(),
        }
    }

    /// A required attribute.
    fn attr(&self, node: Node<'a, 'input>, name: &str, road: Option<&str>) -> Result<&'a str, ConfigError> {
        node.attribute(name).ok_or_else(|| {
            self.error(
                node,
                road,
                format!("the attribute `{name}` is missing (OpenDRIVE requires it)"),
            )
        })
    }

    /// A required number attribute, finite.
    fn num(&self, node: Node<'a, 'input>, name: &str, road: Option<&str>) -> Result<f64, ConfigError> {
        let text = self.attr(node, name, road)?;
        self.parse_num(node, name, text, road)
    }

    /// A number attribute, `default` when absent.
    fn num_or(&self, node: Node<'a, 'input>, name: &str, default: f64, road: Option<&str>) -> Result<f64, ConfigError> {
        match node.attribute(name) {
            Some(text) => self.parse_num(node, name, text, road),
            None => Ok(default),
        }
    }

    /// A curvature attribute, within [`MAX_ABS_CURVATURE_1PM`].
    fn curvature(&self, node: Node<'a, 'input>, name: &str, road: Option<&str>) -> Result<f64, ConfigError> {
        let k = self.num(node, name, road)?;
        if k.abs() > MAX_ABS_CURVATURE_1PM {
            return Err(self.error(
                node,
                road,
                format!("`{name}` = {k} must be in [-{MAX_ABS_CURVATURE_1PM}, {MAX_ABS_CURVATURE_1PM}] 1/m (a radius of at least 1 m)"),
            ));
        }
        Ok(k)
    }

    fn parse_num(&self, node: Node, name: &str, text: &str, road: Option<&str>) -> Result<f64, ConfigError> {
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(node, road, format!("`{name}` = \"{text}\" must be a finite number"))),
        }
    }

    /// The child elements of `node` named `name`.
    fn children(node: Node<'a, 'input>, name: &'static str) -> impl Iterator<Item = Node<'a, 'input>> {
        node.children().filter(move |n| n.has_tag_name(name))
    }

    fn child(node: Node<'a, 'input>, name: &'static str) -> Option<Node<'a, 'input>> {
        Self::children(node, name).next()
    }

    fn road(&self, id: &str) -> Result<Node<'a, 'input>, ConfigError> {
        self.by_id.get(id).copied().ok_or_else(|| {
            let ids: Vec<&str> = self.roads.iter().take(12).filter_map(|r| r.attribute("id")).collect();
            ConfigError::Parse {
                path: self.path.to_owned(),
                key_hint: String::new(),
                message: format!(
                    "no <road> with id=\"{id}\": the file has {} roads ({}{})",
                    self.roads.len(),
                    ids.join(", "),
                    if self.roads.len() > ids.len() { ", ..." } else { "" }
                ),
            }
        })
    }

    /// A road's link at one end.
    fn link(&self, road: Node<'a, 'input>, end: End) -> Result<Option<Link>, ConfigError> {
        let id = road.attribute("id");
        let Some(link) = Self::child(road, "link") else {
            return Ok(None);
        };
        let name = if end == End::End { "successor" } else { "predecessor" };
        let Some(node) = Self::children(link, name).next() else {
            return Ok(None);
        };
        let kind = node.attribute("elementType").unwrap_or("road");
        let target = self.attr(node, "elementId", id)?.to_owned();
        Ok(Some(match kind {
            "junction" => Link::Junction { id: target },
            "road" => Link::Road {
                id: target,
                contact: match node.attribute("contactPoint") {
                    Some("start") => Some(End::Start),
                    Some("end") => Some(End::End),
                    None => None,
                    Some(other) => {
                        return Err(self.error(
                            node,
                            id,
                            format!("`contactPoint` = \"{other}\" must be \"start\" or \"end\""),
                        ))
                    }
                },
            },
            other => {
                return Err(self.error(
                    node,
                    id,
                    format!("`elementType` = \"{other}\" must be \"road\" or \"junction\""),
                ))
            }
        }))
    }

    /// The legs that may follow `leg`: (the next road, driven forward?), the first
    /// being the one that turns least at a junction.
    fn next_legs(&self, leg: &Leg) -> Result<Vec<Leg>, ConfigError> {
        let road = self.road(&leg.id)?;
        let exit = if leg.forward { End::End } else { End::Start };
        let Some(link) = self.link(road, exit)? else {
            return Ok(Vec::new());
        };
        match link {
            Link::Road { id, contact } => {
                let next = self.road(&id)?;
                let contact = match contact {
                    Some(c) => c,
                    // Without a contact point: the end of the next road that links back.
                    None => self.linking_end(next, &leg.id)?.unwrap_or(End::Start),
                };
                Ok(vec![Leg {
                    id,
                    forward: contact == End::Start,
                }])
            }
            Link::Junction { id } => {
                let Some(junction) = self.junctions.get(id.as_str()).copied() else {
                    return Err(self.error(
                        road,
                        Some(&leg.id),
                        format!("links to junction id=\"{id}\", which the file does not have"),
                    ));
                };
                let heading_out = self.heading_at_exit(leg)?;
                let mut legs = Vec::new();
                for connection in Self::children(junction, "connection") {
                    if connection.attribute("incomingRoad") != Some(leg.id.as_str()) {
                        continue;
                    }
                    // A direct junction (OpenDRIVE 1.7) links the incoming road to the
                    // next one itself: `linkedRoad` instead of `connectingRoad`.
                    let connecting = match (
                        connection.attribute("connectingRoad"),
                        connection.attribute("linkedRoad"),
                    ) {
                        (Some(id), _) | (None, Some(id)) => id.to_owned(),
                        (None, None) => {
                            return Err(self.error(
                                connection,
                                Some(&leg.id),
                                "has neither `connectingRoad` nor `linkedRoad` (a direct junction's)",
                            ))
                        }
                    };
                    let forward = match connection.attribute("contactPoint") {
                        Some("end") => false,
                        Some("start") | None => true,
                        Some(other) => {
                            return Err(self.error(
                                connection,
                                None,
                                format!("`contactPoint` = \"{other}\" must be \"start\" or \"end\""),
                            ))
                        }
                    };
                    let next = Leg {
                        id: connecting,
                        forward,
                    };
                    if !self.enters_from(&next, &leg.id, exit)? {
                        continue;
                    }
                    // A road the reader refuses comes last (a route list that names
                    // it gets the refusal when the road is read).
                    let turn = self.turn_rad(&next, heading_out).unwrap_or(f64::INFINITY);
                    legs.push((turn, next));
                }
                legs.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut out: Vec<Leg> = Vec::new();
                for (_, l) in legs {
                    if !out.contains(&l) {
                        out.push(l);
                    }
                }
                Ok(out)
            }
        }
    }

    /// Whether `next` may be entered from road `from` at its end `exit`: its entry
    /// end's link, when it names a road, names `from` (and that end, when it gives a
    /// contact point). A junction's connection from a road whose two ends are in the
    /// same junction is tied this way to the end it leaves from.
    fn enters_from(&self, next: &Leg, from: &str, exit: End) -> Result<bool, ConfigError> {
        let entry = if next.forward { End::Start } else { End::End };
        Ok(match self.link(self.road(&next.id)?, entry)? {
            Some(Link::Road { id, contact }) => id == from && contact.is_none_or(|c| c == exit),
            _ => true,
        })
    }

    /// Which end of `road` links to the road `other`, if one does.
    fn linking_end(&self, road: Node<'a, 'input>, other: &str) -> Result<Option<End>, ConfigError> {
        for end in [End::Start, End::End] {
            if let Some(Link::Road { id, .. }) = self.link(road, end)? {
                if id == other {
                    return Ok(Some(end));
                }
            }
        }
        Ok(None)
    }

    /// Whether `next` starts where `leg` ends, within the map's tolerances.
    fn joins(&self, leg: &Leg, next: &Leg) -> Result<bool, ConfigError> {
        let exit = self.pose_at_end(leg, true)?;
        let entry = self.pose_at_end(next, false)?;
        Ok(
            (exit.x_m - entry.x_m).hypot(exit.y_m - entry.y_m) <= MAP_CONTINUITY_TOLERANCE_M
                && super::centerline::wrap_angle(exit.heading_rad - entry.heading_rad).abs()
                    <= MAP_CONTINUITY_TOLERANCE_RAD,
        )
    }

    /// The pose where `leg` leaves its road (`exit`) or enters it, heading in the
    /// direction of travel.
    fn pose_at_end(&self, leg: &Leg, exit: bool) -> Result<super::centerline::Pose2, ConfigError> {
        let data = self.road_data(&leg.id)?;
        let last = data.geometries.last().expect("a road has geometries");
        Ok(match (leg.forward, exit) {
            (true, true) => last.end_pose(),
            (true, false) => data.geometries[0].start_pose(),
            (false, true) => turned(data.geometries[0].start_pose()),
            (false, false) => turned(last.end_pose()),
        })
    }

    /// The heading at the end where `leg` leaves its road, rad.
    fn heading_at_exit(&self, leg: &Leg) -> Result<f64, ConfigError> {
        Ok(self.pose_at_end(leg, true)?.heading_rad)
    }

    /// How much `leg` turns over its road from `heading_in`, |rad| (its exit heading
    /// against the heading it is entered with).
    fn turn_rad(&self, leg: &Leg, heading_in: f64) -> Result<f64, ConfigError> {
        let out = self.heading_at_exit(leg)?;
        Ok(super::centerline::wrap_angle(out - heading_in).abs())
    }

    /// The route `selection` picks.
    fn route(&self, selection: &Selection) -> Result<Vec<Leg>, ConfigError> {
        let listed_first = match &selection.route {
            RouteSpec::Roads(ids) => Some(ids.first().ok_or_else(|| ConfigError::Parse {
                path: self.path.to_owned(),
                key_hint: String::new(),
                message: "the route lists no road: it must list at least one road id".into(),
            })?),
            _ => None,
        };
        if let (Some(id), Some(listed)) = (&selection.road_id, listed_first) {
            if id != listed {
                return Err(ConfigError::Parse {
                    path: self.path.to_owned(),
                    key_hint: String::new(),
                    message: format!(
                        "the start road \"{id}\" is not the route's first road (\"{listed}\"): name the same road or leave the start road out"
                    ),
                });
            }
        }
        let first = match selection.road_id.as_ref().or(listed_first) {
            Some(id) => self.road(id)?,
            None => *self.roads.first().ok_or_else(|| ConfigError::Parse {
                path: self.path.to_owned(),
                key_hint: String::new(),
                message: "the file holds no <road>: an OpenDRIVE file must hold at least one".into(),
            })?,
        };
        let first_id = self.attr(first, "id", None)?.to_owned();
        match &selection.route {
            RouteSpec::Single => Ok(vec![Leg {
                id: first_id,
                forward: true,
            }]),
            RouteSpec::Roads(ids) => {
                // The first road's direction: the one from which the second follows.
                let mut start = Leg {
                    id: first_id.clone(),
                    forward: true,
                };
                if let Some(second) = ids.get(1) {
                    let reaches = |leg: &Leg| -> Result<bool, ConfigError> { Ok(self.step_to(leg, second)?.is_some()) };
                    if !reaches(&start)? {
                        start.forward = false;
                        if !reaches(&start)? {
                            return Err(self.error(
                                first,
                                Some(&first_id),
                                format!(
                                    "the route's next road, \"{second}\", is linked to neither end of this road (directly or through a junction)"
                                ),
                            ));
                        }
                    }
                }
                if let Some((i, id)) = ids.iter().enumerate().find(|(i, id)| ids[..*i].contains(id)) {
                    return Err(ConfigError::Parse {
                        path: self.path.to_owned(),
                        key_hint: String::new(),
                        message: format!(
                            "the route names road \"{id}\" twice (at {i} and before): a route may not come back to a road"
                        ),
                    });
                }
                let mut legs = vec![start];
                for next in &ids[1..] {
                    let last = legs.last().expect("a route has a first road").clone();
                    let Some(steps) = self.step_to(&last, next)? else {
                        let road = self.road(&last.id)?;
                        let options: Vec<String> = self.next_legs(&last)?.into_iter().map(|l| l.id).collect();
                        return Err(self.error(
                            road,
                            Some(&last.id),
                            format!(
                                "the route's next road, \"{next}\", does not follow this road where the route leaves it (its {}); what follows there: {}",
                                if last.forward { "successor" } else { "predecessor" },
                                if options.is_empty() { "nothing".to_owned() } else { options.join(", ") }
                            ),
                        ));
                    };
                    legs.extend(steps);
                }
                Ok(legs)
            }
            RouteSpec::Length(length_m) => {
                let mut legs = vec![Leg {
                    id: first_id,
                    forward: true,
                }];
                let mut total_m = self.road_data(&legs[0].id)?.length_m;
                while total_m < *length_m {
                    let last = legs.last().expect("a route has a first road");
                    // The first road that goes on where this one ends and is not on
                    // the route yet (a route that came back would be two roads in one
                    // place).
                    // A candidate the reader cannot take (a road it refuses) is passed
                    // over, as one that does not join; links it cannot follow end the
                    // route there.
                    let mut next = None;
                    for candidate in self.next_legs(last).unwrap_or_default() {
                        if !legs.iter().any(|l| l.id == candidate.id)
                            && matches!(self.joins(last, &candidate), Ok(true))
                        {
                            next = Some(candidate);
                            break;
                        }
                    }
                    let Some(next) = next else {
                        break;
                    };
                    total_m += self.road_data(&next.id)?.length_m;
                    legs.push(next);
                }
                Ok(legs)
            }
        }
    }

    /// The legs from `leg` to road `next`: `[next]` when it follows directly, `[the
    /// junction's connecting road, next]` when a connecting road (a road of a
    /// junction: `junction` other than -1) leads to it; `None` when neither (an
    /// ordinary road between two listed ones is not put in: the list must name it).
    fn step_to(&self, leg: &Leg, next: &str) -> Result<Option<Vec<Leg>>, ConfigError> {
        let candidates = self.next_legs(leg)?;
        if let Some(l) = candidates.iter().find(|l| l.id == next) {
            return Ok(Some(vec![l.clone()]));
        }
        for c in candidates {
            let in_junction = self
                .road(&c.id)?
                .attribute("junction")
                .is_some_and(|j| !j.trim().is_empty() && j.trim() != "-1");
            if !in_junction {
                continue;
            }
            if let Some(l) = self.next_legs(&c)?.into_iter().find(|l| l.id == next) {
                return Ok(Some(vec![c, l]));
            }
        }
        Ok(None)
    }

    /// Reads road `id`'s plan view, profiles and driving width.
    fn road_data(&self, id: &str) -> Result<RoadData, ConfigError> {
        let road = self.road(id)?;
        let rid = Some(id);
        let Some(plan_view) = Self::child(road, "planView") else {
            return Err(self.error(road, rid, "has no <planView> (OpenDRIVE requires one)"));
        };
        let mut geometries = Vec::new();
        let mut offsets = Vec::new();
        for g in Self::children(plan_view, "geometry") {
            let length_m = self.num(g, "length", rid)?;
            if !(length_m > 0.0 && length_m <= MAX_GEOMETRY_LENGTH_M) {
                return Err(self.error(
                    g,
                    rid,
                    format!("`length` = {length_m} must be in (0, {MAX_GEOMETRY_LENGTH_M}] m"),
                ));
            }
            let shape = g
                .children()
                .find(|n| n.is_element())
                .ok_or_else(|| self.error(g, rid, "holds no <line>, <arc>, <spiral>, <poly3> or <paramPoly3>"))?;
            let curve = match shape.tag_name().name() {
                "line" => Curve::Line,
                "arc" => Curve::Arc {
                    curvature_1pm: self.curvature(shape, "curvature", rid)?,
                },
                "spiral" => Curve::Spiral {
                    start_curvature_1pm: self.curvature(shape, "curvStart", rid)?,
                    end_curvature_1pm: self.curvature(shape, "curvEnd", rid)?,
                },
                "poly3" => {
                    let [a, b, c, d] = self.coefficients(shape, ["a", "b", "c", "d"], rid)?;
                    Curve::poly3(a, b, c, d, length_m)
                        .ok_or_else(|| self.error(shape, rid, "is not a curve of the geometry's length"))?
                }
                "paramPoly3" => {
                    let u = self.coefficients(shape, ["aU", "bU", "cU", "dU"], rid)?;
                    let v = self.coefficients(shape, ["aV", "bV", "cV", "dV"], rid)?;
                    let p_end = match shape.attribute("pRange").unwrap_or("normalized") {
                        "normalized" => 1.0,
                        "arcLength" => length_m,
                        other => {
                            return Err(self.error(
                                shape,
                                rid,
                                format!("`pRange` = \"{other}\" must be \"arcLength\" or \"normalized\""),
                            ))
                        }
                    };
                    Curve::ParamPoly3 { u, v, p_end }
                }
                other => {
                    return Err(self.error(
                        shape,
                        rid,
                        format!(
                        "<{other}> is not a planView geometry: a geometry is a line, arc, spiral, poly3 or paramPoly3"
                    ),
                    ))
                }
            };
            geometries.push(Geometry {
                start_station_m: self.num(g, "s", rid)?,
                x_m: self.num(g, "x", rid)?,
                y_m: self.num(g, "y", rid)?,
                heading_rad: self.num(g, "hdg", rid)?,
                length_m,
                curve,
            });
            offsets.push(g.range().start);
        }
        if geometries.is_empty() {
            return Err(self.error(plan_view, rid, "holds no <geometry>: a road needs at least one"));
        }
        let sections =
            |parent: Option<Node<'a, 'input>>, name: &'static str| -> Result<Vec<CubicSection>, ConfigError> {
                let mut out = Vec::new();
                for e in parent.into_iter().flat_map(|p| Self::children(p, name)) {
                    let [a, b, c, d] = self.coefficients(e, ["a", "b", "c", "d"], rid)?;
                    out.push(CubicSection::new(self.num(e, "s", rid)?, a, b, c, d));
                }
                Ok(out)
            };
        let elevation = sections(Self::child(road, "elevationProfile"), "elevation")?;
        let lateral = Self::child(road, "lateralProfile");
        if let Some(shape) = lateral.and_then(|l| Self::child(l, "shape")) {
            return Err(self.error(
                shape,
                rid,
                "is not supported: a cross section is read from superelevation alone (remove the lateralProfile's <shape>s, or pick another road)",
            ));
        }
        let superelevation = sections(lateral, "superelevation")?;
        let Some(lanes) = Self::child(road, "lanes") else {
            return Err(self.error(road, rid, "has no <lanes> (OpenDRIVE requires them)"));
        };
        let driving_width_m = match Self::child(lanes, "laneSection") {
            Some(section) => self.driving_width_m(section, rid)?,
            None => return Err(self.error(lanes, rid, "holds no <laneSection> (OpenDRIVE requires one)")),
        };
        let last = geometries.last().expect("checked above");
        let length_m = last.start_station_m + last.length_m - geometries[0].start_station_m;
        Ok(RoadData {
            geometries,
            offsets,
            elevation,
            superelevation,
            driving_width_m,
            length_m,
        })
    }

    fn coefficients(
        &self,
        node: Node<'a, 'input>,
        names: [&str; 4],
        road: Option<&str>,
    ) -> Result<[f64; 4], ConfigError> {
        Ok([
            self.num_or(node, names[0], 0.0, road)?,
            self.num_or(node, names[1], 0.0, road)?,
            self.num_or(node, names[2], 0.0, road)?,
            self.num_or(node, names[3], 0.0, road)?,
        ])
    }

    /// Twice the wider side's driving lanes' width at the lane section's start, from
    /// the reference line out to the outermost driving lane (any lane between counts);
    /// `None` when the section has no driving lane or one gives its border, not its
    /// width.
    fn driving_width_m(
        &self,
        section: Node<'a, 'input>,
        road: Option<&str>,
    ) -> Result<Option<LaneWidths>, ConfigError> {
        let mut widest_m: Option<f64> = None;
        let mut outer_m: f64 = 0.0;
        for side in ["left", "right"] {
            let Some(side) = section.children().find(|n| n.has_tag_name(side)) else {
                continue;
            };
            let mut lanes = Vec::new();
            for lane in Self::children(side, "lane") {
                let id: i64 = self
                    .attr(lane, "id", road)?
                    .trim()
                    .parse()
                    .map_err(|_| self.error(lane, road, "`id` must be an integer"))?;
                let driving = DRIVING_LANE_TYPES.contains(&lane.attribute("type").unwrap_or("none"));
                let width_m = match Self::child(lane, "width") {
                    Some(w) => Some(self.num_or(w, "a", 0.0, road)?),
                    None => None,
                };
                lanes.push((id.unsigned_abs(), driving, width_m));
            }
            lanes.sort_by_key(|l| l.0);
            let Some(outermost) = lanes.iter().rposition(|l| l.1) else {
                continue;
            };
            let mut side_m = 0.0;
            for l in &lanes[..=outermost] {
                match l.2 {
                    Some(w) => side_m += w.max(0.0),
                    None => return Ok(None),
                }
            }
            widest_m = Some(widest_m.unwrap_or(0.0).max(side_m));
            // The lanes outside: shoulders, sidewalks, borders, parking.
            let outside_m: f64 = lanes[outermost + 1..].iter().map(|l| l.2.unwrap_or(0.0).max(0.0)).sum();
            outer_m = outer_m.max(side_m + outside_m);
        }
        Ok(widest_m.map(|w| LaneWidths {
            driving_m: 2.0 * w,
            shoulder_m: (outer_m - w).clamp(0.0, MAX_SHOULDER_M),
        }))
    }

    /// The curved road over `route`.
    fn curved_road(&self, route: &[Leg], road_width_m: Option<f64>) -> Result<CurvedRoad, ConfigError> {
        let c = Checker::new(self.path);
        let mut geometries: Vec<Geometry> = Vec::new();
        let mut owners: Vec<(usize, usize)> = Vec::new();
        let mut elevation = Vec::new();
        let mut superelevation = Vec::new();
        let mut station_m = 0.0;
        let mut width_m = None;
        for (k, leg) in route.iter().enumerate() {
            let data = self.road_data(&leg.id)?;
            let road_key = format!("road[id={}].", leg.id);
            let s_first = data.geometries[0].start_station_m;
            let keys = Keys {
                geometry: "planView.geometry",
                ..XODR_KEYS
            };
            for (i, g) in data.geometries.iter().enumerate() {
                check_curve(&c, &keys, i, g.length_m, g.curve, CURVE_CHECK_WIDTH_M)
                    .map_err(|e| rekey(e, &format!("line {}: {road_key}", self.line_at(data.offsets[i]))))?;
            }
            let length_m = data.length_m;
            // Each road's profiles are checked on its own stations (an error names the
            // road and its `s`, not the route's).
            let road_elevation = cubic_profile(
                &c,
                XODR_KEYS.elevation,
                "s",
                data.elevation.clone(),
                MAX_ABS_ELEVATION_M,
            )
            .map_err(|e| rekey(e, &road_key))?;
            let road_superelevation =
                superelevation_profile(&c, data.superelevation.clone()).map_err(|e| rekey(e, &road_key))?;
            check_profile_values(
                &c,
                &XODR_KEYS,
                (&road_elevation, &road_superelevation),
                (s_first, s_first + length_m),
                super::DEFAULT_CELL_SIZE_M,
            )
            .map_err(|e| rekey(e, &road_key))?;
            if leg.forward {
                for (i, g) in data.geometries.iter().enumerate() {
                    geometries.push(Geometry {
                        start_station_m: station_m + g.start_station_m - s_first,
                        ..*g
                    });
                    owners.push((k, data.offsets[i]));
                }
            } else {
                for (i, g) in data.geometries.iter().enumerate().rev() {
                    let end = g.start_station_m - s_first + g.length_m;
                    geometries.push(g.reversed(station_m + length_m - end));
                    owners.push((k, data.offsets[i]));
                }
            }
            let place = |sections: &[CubicSection], negate: bool| -> Vec<CubicSection> {
                placed_sections(sections, s_first, length_m, station_m, leg.forward, negate)
            };
            elevation.extend(place(&data.elevation, false));
            superelevation.extend(place(&data.superelevation, !leg.forward));
            if k == 0 {
                width_m = data.driving_width_m;
            }
            station_m += length_m;
        }
        let centerline =
            Centerline::with_tolerance(geometries, MAP_CONTINUITY_TOLERANCE_M, MAP_CONTINUITY_TOLERANCE_RAD).map_err(
                |e| match &e {
                    CenterlineError::Invalid { index, .. } | CenterlineError::Discontinuous { index, .. } => {
                        let (k, offset) = owners[*index];
                        let line = self.line_at(offset);
                        let joint = matches!(e, CenterlineError::Discontinuous { .. }) && owners[*index - 1].0 != k;
                        ConfigError::Parse {
                            path: self.path.to_owned(),
                            key_hint: format!("line {line}: <geometry> of road id=\"{}\": ", route[k].id),
                            message: if joint {
                                format!(
                                    "the route's road \"{}\" does not start where road \"{}\" ends: {e}",
                                    route[k].id,
                                    route[k - 1].id
                                )
                            } else {
                                e.to_string()
                            },
                        }
                    }
                    CenterlineError::Empty => c.error("planView", "[]", "must list at least one geometry"),
                },
            )?;
        let elevation = cubic_profile(&c, "elevationProfile.elevation", "s", elevation, MAX_ABS_ELEVATION_M)?;
        let superelevation = superelevation_profile(&c, superelevation)?;
        let mut road = CurvedRoad::new(&stem(self.path), centerline);
        let first = &route[0].id;
        let name = self
            .road(first)?
            .attribute("name")
            .filter(|n| !n.is_empty())
            .map_or(String::new(), |n| format!(" `{n}`"));
        let (s0, s1) = road.centerline.station_range_m();
        road.description = if route.len() == 1 {
            format!(
                "OpenDRIVE road id {first}{name} ({:.1} m; {} of the file's {} road{})",
                s1 - s0,
                if self.roads.first().and_then(|r| r.attribute("id")) == Some(first.as_str()) {
                    "the first"
                } else {
                    "one"
                },
                self.roads.len(),
                if self.roads.len() == 1 { "" } else { "s" }
            )
        } else {
            let legs: Vec<String> = route
                .iter()
                .map(|l| {
                    if l.forward {
                        l.id.clone()
                    } else {
                        format!("{} (backward)", l.id)
                    }
                })
                .collect();
            format!(
                "OpenDRIVE route of {} roads, {:.1} m, from road {first}{name}: {} (of the file's {} roads)",
                route.len(),
                s1 - s0,
                legs.join(", "),
                self.roads.len()
            )
        };
        road.source = self.path.to_owned();
        road.elevation = elevation;
        road.superelevation = superelevation;
        road.start_station_m = s0 + RUN_UP_M.min(0.5 * (s1 - s0));
        if let Some(width_m) = road_width_m {
            road.road_width_m = c.range("road_width_m", width_m, ROAD_WIDTH_RANGE_M.0, ROAD_WIDTH_RANGE_M.1, "m")?;
        } else if let Some(widths) = width_m {
            let key = format!("road[id={first}].lanes.laneSection[0]");
            road.road_width_m = c.range(
                &key,
                widths.driving_m,
                ROAD_WIDTH_RANGE_M.0,
                ROAD_WIDTH_RANGE_M.1,
                "m (twice the wider side's driving lanes at its start)",
            )?;
        }
        let k_max = max_curvature_1pm(road.road_width_m);
        let k = road.centerline.max_abs_curvature_1pm();
        if k.is_nan() || k > k_max {
            let (index, _) = road
                .centerline
                .geometries()
                .enumerate()
                .map(|(i, g)| {
                    let seg = Centerline::new(vec![*g]).map_or(0.0, |c| c.max_abs_curvature_1pm());
                    (i, seg)
                })
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .expect("a centre line has geometries");
            let (leg, offset) = owners[index];
            let line = self.line_at(offset);
            return Err(ConfigError::Parse {
                path: self.path.to_owned(),
                key_hint: format!("line {line}: <geometry> of road id=\"{}\": ", route[leg].id),
                message: format!(
                    "a radius of {:.2} m is tighter than the road's width ({:.1} m, {}); the strip under the car would fold (give a narrower `road_width_m` in a road file or `--road-width`, or pick another road)",
                    1.0 / k,
                    road.road_width_m,
                    if road_width_m.is_some() {
                        "as given".to_owned()
                    } else {
                        format!("from road {first}'s driving lanes")
                    }
                ),
            });
        }
        // The lanes outside the driving ones as shoulders, as wide as the bends let the
        // strip be (a given width is taken as it is).
        if let (None, Some(widths)) = (road_width_m, width_m) {
            let room_m = 0.5 * (widest_strip_m(k).min(ROAD_WIDTH_RANGE_M.1) - road.road_width_m);
            let shoulder_m = widths.shoulder_m.min(room_m).max(0.0);
            if shoulder_m > 0.0 {
                road.description.push_str(&format!(
                    "; {:.1} m of driving lanes and {shoulder_m:.1} m of shoulder each side",
                    road.road_width_m
                ));
                road.road_width_m += 2.0 * shoulder_m;
            }
        }
        let keys = Keys {
            elevation: "elevationProfile",
            superelevation: "lateralProfile",
            ..XODR_KEYS
        };
        check_profiles(&c, &keys, &road)?;
        Ok(road)
    }
}

/// `pose` facing the other way.
fn turned(pose: super::centerline::Pose2) -> super::centerline::Pose2 {
    super::centerline::Pose2 {
        heading_rad: super::centerline::wrap_angle(pose.heading_rad + std::f64::consts::PI),
        curvature_1pm: -pose.curvature_1pm,
        ..pose
    }
}

/// The superelevation sections as a profile, checked (an error says the unit:
/// OpenDRIVE's superelevation is an angle in radians).
fn superelevation_profile(c: &Checker, sections: Vec<CubicSection>) -> Result<CubicProfile, ConfigError> {
    cubic_profile(c, XODR_KEYS.superelevation, "s", sections, MAX_ABS_SUPERELEVATION_RAD).map_err(|e| {
        e.map_allowed(|allowed| format!("{allowed} rad (OpenDRIVE's superelevation is an angle in radians)"))
    })
}

/// A road's profile sections placed on the route: stations from the road's first
/// geometry's (`s_first`) shifted to the route's `station_m`; a backward road's run in
/// reverse over its `length_m` (and negated, for a superelevation). A road without
/// sections gets one of zeros, so the road before's last polynomial does not go on.
fn placed_sections(
    sections: &[CubicSection],
    s_first: f64,
    length_m: f64,
    station_m: f64,
    forward: bool,
    negate: bool,
) -> Vec<CubicSection> {
    let sign = if negate { -1.0 } else { 1.0 };
    // Local sections from 0, the first one reaching back to the road's start.
    let mut local: Vec<CubicSection> = sections
        .iter()
        .map(|s| CubicSection {
            start_station_m: s.start_station_m - s_first,
            ..*s
        })
        .filter(|s| s.start_station_m < length_m)
        .collect();
    match local.first_mut() {
        None => local.push(CubicSection::new(0.0, 0.0, 0.0, 0.0, 0.0)),
        Some(first) if first.start_station_m != 0.0 => *first = shifted(first, -first.start_station_m),
        Some(_) => {}
    }
    let placed: Vec<CubicSection> = if forward {
        local
    } else {
        (0..local.len())
            .rev()
            .map(|i| {
                let s = &local[i];
                let end = local.get(i + 1).map_or(length_m, |n| n.start_station_m);
                let w = end - s.start_station_m;
                let c = [s.a, s.b, s.c, s.d];
                let value = |p: f64| c[0] + p * (c[1] + p * (c[2] + p * c[3]));
                let slope = |p: f64| c[1] + p * (2.0 * c[2] + 3.0 * c[3] * p);
                CubicSection::new(length_m - end, value(w), -slope(w), c[2] + 3.0 * c[3] * w, -c[3])
            })
            .collect()
    };
    placed
        .into_iter()
        .map(|s| CubicSection {
            start_station_m: station_m + s.start_station_m,
            a: sign * s.a,
            b: sign * s.b,
            c: sign * s.c,
            d: sign * s.d,
        })
        .collect()
}

/// The section re-expanded to start `delta` m later (its polynomial unchanged), at
/// its start station + `delta`.
fn shifted(s: &CubicSection, delta: f64) -> CubicSection {
    let (a, b, c, d) = (s.a, s.b, s.c, s.d);
    CubicSection {
        start_station_m: s.start_station_m + delta,
        a: a + delta * (b + delta * (c + delta * d)),
        b: b + delta * (2.0 * c + 3.0 * d * delta),
        c: c + 3.0 * d * delta,
        d,
    }
}

impl CurvedRoad {
    /// Loads an OpenDRIVE file's first road ([`load`]).
    pub fn load_opendrive(path: &Path) -> Result<Self, ConfigError> {
        load(path)
    }
}

#[cfg(test)]
mod tests {
    use super::super::curved::CubicProfile;
    use super::*;

    /// A profile placed backward is the same function of position: at route station
    /// S + t it has the forward value at road station L - t, for sections that do and
    /// do not start at the road's first station.
    #[test]
    fn backward_sections_are_the_same_profile_reversed() {
        let sections = [
            CubicSection::new(5.0, 1.0, 0.02, 0.001, -1e-5),
            // Continuous with the first at s = 40 (a profile is): 1 + 0.7 + 1.225 -
            // 0.42875, and its slope 0.02 + 0.07 - 0.03675.
            CubicSection::new(40.0, 2.49625, 0.05325, 0.0, 2e-6),
        ];
        let (s_first, length_m, at) = (3.0, 90.0, 100.0);
        let forward = CubicProfile::new(placed_sections(&sections, s_first, length_m, at, true, false));
        let backward = CubicProfile::new(placed_sections(&sections, s_first, length_m, at, false, false));
        let negated = CubicProfile::new(placed_sections(&sections, s_first, length_m, at, false, true));
        for k in 0..=90 {
            let t = k as f64;
            let (f, b) = (forward.value(at + length_m - t), backward.value(at + t));
            assert!((f - b).abs() < 1e-9, "t = {t}: {f} vs {b}");
            assert!((forward.slope(at + length_m - t) + backward.slope(at + t)).abs() < 1e-9);
            assert!((negated.value(at + t) + b).abs() < 1e-12);
        }
    }
}
