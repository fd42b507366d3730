//! Plots of a sweep, PNG and SVG (plotters), written beside the result file:
//! - `STEM-METRIC-vs-AXIS`: the metric against an axis, per controller: median line
//!   with the 5-95 % range as a bar, the controllers side by side at each value;
//! - `STEM-heatmap-CONTROLLER`: the metric's median over two axes, on one colour scale
//!   for all the sweep's controllers, with its colour bar (the controller's name
//!   made a safe part of a file name by [`file_name_parts`]: `exec:python3 c.py` gives
//!   `exec_python3_c.py`).
//!
//! Text needs a TrueType font: `GRADBED_FONT` names one, else the first DejaVu Sans
//! (or any `.ttf`) under the system's font folders is used.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::report::{clean_stats, groups};
use super::results::RunRecord;
use super::{AxisKind, AxisName, Sweep};
use crate::metrics::MetricName;
use crate::types::file_safe;

/// Pixel size of the plots.
pub const PLOT_SIZE_PX: (u32, u32) = (960, 600);

const FONT_DIRS: [&str; 3] = ["/usr/share/fonts", "/usr/local/share/fonts", "/System/Library/Fonts"];

fn find_font() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("GRADBED_FONT") {
        return Some(PathBuf::from(p));
    }
    let mut found: Vec<PathBuf> = Vec::new();
    let mut stack: Vec<PathBuf> = FONT_DIRS.iter().map(PathBuf::from).collect();
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("ttf")) {
                found.push(p);
            }
        }
    }
    found.sort();
    let named = |n: &str| found.iter().find(|p| p.file_name().is_some_and(|f| f == n)).cloned();
    named("DejaVuSans.ttf")
        .or_else(|| named("LiberationSans-Regular.ttf"))
        .or_else(|| found.first().cloned())
}

/// Registers the plots' font once; the error says why plots cannot have text.
fn ensure_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = find_font().ok_or_else(|| {
            format!(
                "no TrueType font found under {}: set GRADBED_FONT to a .ttf file",
                FONT_DIRS.join(", ")
            )
        })?;
        let bytes = std::fs::read(&path).map_err(|e| format!("cannot read font {}: {e}", path.display()))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{} is not a usable TrueType font", path.display()))
    })
    .clone()
}

const SERIES_COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// One controller's curve: (x, p5, p50, p95) per group.
type Curve = (String, Vec<(f64, f64, f64, f64)>);

fn curves(sweep: &Sweep, records: &[&RunRecord], x: AxisName, metric_name: MetricName) -> Vec<Curve> {
    sweep
        .names(AxisName::CONTROLLER)
        .into_iter()
        .map(|c| {
            let mine: Vec<&RunRecord> = records.iter().copied().filter(|r| r.params.controller == c).collect();
            let points = groups(sweep, x, &mine)
                .into_iter()
                .filter_map(|g| {
                    let s = clean_stats(&g.runs, metric_name)?;
                    Some((g.x?, s.p5, s.p50, s.p95))
                })
                .collect();
            (c, points)
        })
        .filter(|(_, p): &Curve| !p.is_empty())
        .collect()
}

/// The share of the smallest gap between axis values the controllers' dodged points
/// spread over.
const DODGE_SHARE: f64 = 0.3;
/// A range bar's cap, each side, as a share of the dodge.
const CAP_SHARE: f64 = 0.3;
/// The gap taken, as a share of the axis' span, when the axis has one value.
const LONE_VALUE_GAP_SHARE: f64 = 0.1;

/// How far apart neighbouring controllers' points are drawn at one axis value: the
/// controllers share [`DODGE_SHARE`] of the smallest gap between axis values.
fn dodge_width(curves: &[Curve], span: f64) -> f64 {
    let mut xs: Vec<f64> = curves.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let gap = xs.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    let gap = if gap.is_finite() {
        gap
    } else {
        LONE_VALUE_GAP_SHARE * span
    };
    DODGE_SHARE * gap / curves.len().max(1) as f64
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if hi > lo {
        let pad = 0.04 * (hi - lo);
        (lo - pad, hi + pad)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn draw_curves<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    curves: &[Curve],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let xs = curves.iter().flat_map(|(_, p)| p.iter().map(|q| q.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let y1 = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.3))
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max);
    // Each controller's points sit a little to the side of the axis value (dodged), with
    // their 5-95 % range as a bar: overlapping filled bands could not be told apart.
    let dodge = dodge_width(curves, x1 - x0);
    let spread = 0.5 * (curves.len() as f64 - 1.0).max(0.0) * dodge + CAP_SHARE * dodge;
    let (x0, x1) = padded(x0 - spread, x1 + spread);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, 0.0..(y1 * 1.08).max(1e-6))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    let n = curves.len() as f64;
    for (k, (name, points)) in curves.iter().enumerate() {
        let color = SERIES_COLORS[k % SERIES_COLORS.len()];
        let dx = (k as f64 - 0.5 * (n - 1.0)) * dodge;
        let cap = CAP_SHARE * dodge;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|q| (q.0 + dx, q.2)),
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("{name} (median; bar: 5-95 %)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart
            .draw_series(points.iter().flat_map(|q| {
                let x = q.0 + dx;
                [
                    PathElement::new(vec![(x, q.1), (x, q.3)], color.stroke_width(2)),
                    PathElement::new(vec![(x - cap, q.1), (x + cap, q.1)], color.stroke_width(2)),
                    PathElement::new(vec![(x - cap, q.3), (x + cap, q.3)], color.stroke_width(2)),
                ]
            }))
            .map_err(err)?;
        chart
            .draw_series(points.iter().map(|q| Circle::new((q.0 + dx, q.2), 4, color.filled())))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// A heatmap's cells: x labels, y labels, medians by (i, j).
type Grid = (Vec<String>, Vec<String>, BTreeMap<(usize, usize), f64>);

fn grid(sweep: &Sweep, runs: &[&RunRecord], a: AxisName, b: AxisName, metric_name: MetricName) -> Grid {
    let ga = groups(sweep, a, runs);
    let xs: Vec<String> = ga.iter().map(|g| g.label.clone()).collect();
    let mut ys: Vec<String> = Vec::new();
    let mut cells = BTreeMap::new();
    for gb in groups(sweep, b, runs) {
        ys.push(gb.label.clone());
    }
    for (i, g) in ga.iter().enumerate() {
        for gb in groups(sweep, b, &g.runs) {
            let Some(j) = ys.iter().position(|y| *y == gb.label) else {
                continue;
            };
            if let Some(s) = clean_stats(&gb.runs, metric_name) {
                cells.insert((i, j), s.p50);
            }
        }
    }
    (xs, ys, cells)
}

/// The colour scale every heatmap of a sweep shares: the lowest and highest median of
/// any controller's cells (a flat scale is widened so it has a span).
fn shared_scale(grids: &[Grid]) -> (f64, f64) {
    let (lo, hi) = grids
        .iter()
        .flat_map(|g| g.2.values())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    (lo, if hi > lo { hi } else { lo + 1e-9 })
}

/// Width of a heatmap's colour bar area (bar, ticks and the metric's name), px.
const COLOR_BAR_AREA_PX: u32 = 130;
/// Steps the colour bar is drawn in.
const COLOR_BAR_STEPS: u32 = 120;

/// The colour bar: the scale from `lo` (bottom) to `hi`, ticks in the metric's unit.
fn draw_color_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (lo, hi): (f64, f64),
    desc: &str,
) -> Result<(), String> {
    let mut bar = ChartBuilder::on(area)
        .margin_top(54)
        .margin_bottom(64)
        .margin_right(8)
        .y_label_area_size(0)
        .right_y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(err)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(desc)
        .y_labels(12)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    let step = (hi - lo) / f64::from(COLOR_BAR_STEPS);
    bar.draw_series((0..COLOR_BAR_STEPS).map(|k| {
        let v0 = lo + step * f64::from(k);
        let color = ViridisRGB::get_color_normalized(v0 + 0.5 * step, lo, hi);
        Rectangle::new([(0.0, v0), (1.0, v0 + step)], color.filled())
    }))
    .map_err(err)?;
    Ok(())
}

fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    (xs, ys, cells): &Grid,
    scale: (f64, f64),
    value_desc: &str,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let (lo, hi) = scale;
    let (width, _) = root.dim_in_pixel();
    let (main, bar_area) = root.split_horizontally(width.saturating_sub(COLOR_BAR_AREA_PX));
    draw_color_bar(&bar_area, scale, value_desc)?;
    let (nx, ny) = (xs.len() as u32, ys.len() as u32);
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(90)
        // An integer range's segments include its end: 0..n-1 has n (one row of cells has
        // an empty second segment, as plotters has no one-segment range).
        .build_cartesian_2d((0..nx.max(2) - 1).into_segmented(), (0..ny.max(2) - 1).into_segmented())
        .map_err(err)?;
    let centre = |labels: &[String], v: &SegmentValue<u32>| match v {
        SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(xs.len())
        .y_labels(ys.len())
        .x_label_formatter(&|v| centre(xs, v))
        .y_label_formatter(&|v| centre(ys, v))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(cells.iter().map(|(&(i, j), &v)| {
            let (i, j) = (i as u32, j as u32);
            let color = ViridisRGB::get_color_normalized(v, lo, hi);
            Rectangle::new(
                [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                ],
                color.filled(),
            )
        }))
        .map_err(err)?;
    chart
        .draw_series(cells.iter().map(|(&(i, j), &v)| {
            let color = if (v - lo) / (hi - lo) > 0.6 { BLACK } else { WHITE };
            let style = ("sans-serif", 14)
                .into_font()
                .color(&color)
                .pos(Pos::new(HPos::Center, VPos::Center));
            Text::new(
                format!("{v:.2}"),
                (SegmentValue::CenterOf(i as u32), SegmentValue::CenterOf(j as u32)),
                style,
            )
        }))
        .map_err(err)?;
    root.present().map_err(err)
}

fn axis_desc(a: AxisName) -> String {
    match *a.kind() {
        AxisKind::Number { unit, .. } if !unit.is_empty() => format!("{} ({unit})", a.key()),
        _ => a.key().to_owned(),
    }
}

/// The longest a name is kept as part of a file name, in bytes.
const FILE_NAME_PART_MAX: usize = 64;

/// Each of `names` as a part of a file name, distinct from the others: the name made
/// safe by [`file_safe`] (letters, digits, `-`, `_` and `.` kept, any other character
/// `_`), cut at `FILE_NAME_PART_MAX` bytes, dots trimmed from its ends; a part that an
/// earlier name already gave takes `-2`, `-3`, ... (so `exec:a b` and `exec:a/b` are
/// `exec_a_b` and `exec_a_b-2`). A name that is already safe is kept as it is.
pub fn file_name_parts(names: &[String]) -> Vec<String> {
    let mut taken = std::collections::BTreeSet::new();
    names
        .iter()
        .map(|name| {
            let mut part = file_safe(name);
            part.truncate(FILE_NAME_PART_MAX);
            let part = part.trim_matches('.');
            let base = if part.is_empty() { "controller" } else { part };
            let mut unique = base.to_owned();
            let mut k = 2;
            while !taken.insert(unique.clone()) {
                unique = format!("{base}-{k}");
                k += 1;
            }
            unique
        })
        .collect()
}

/// Writes an 8-bit RGB image (rows top to bottom) as a PNG file (the `png` crate, which
/// the height maps are read with; plotters' own encoder would bring a second image
/// library into the build).
fn write_png(path: &Path, rgb: &[u8], (width, height): (u32, u32)) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())
}

/// Draws with `$draw(root, args..)` beside the result file `$base` as
/// `STEM$suffix.png` and `STEM$suffix.svg`, pushing both paths to `$written`.
macro_rules! png_and_svg {
    ($base:expr, $suffix:expr, $written:expr, $draw:ident($($arg:expr),*)) => {{
        let png = super::results::beside($base, &format!("{}.png", $suffix));
        let svg = super::results::beside($base, &format!("{}.svg", $suffix));
        let mut rgb = vec![0u8; 3 * PLOT_SIZE_PX.0 as usize * PLOT_SIZE_PX.1 as usize];
        $draw(BitMapBackend::with_buffer(&mut rgb, PLOT_SIZE_PX).into_drawing_area(), $($arg),*)
            .map_err(|e| format!("{}: {e}", png.display()))?;
        write_png(&png, &rgb, PLOT_SIZE_PX).map_err(|e| format!("{}: {e}", png.display()))?;
        $draw(SVGBackend::new(&svg, PLOT_SIZE_PX).into_drawing_area(), $($arg),*)
            .map_err(|e| format!("{}: {e}", svg.display()))?;
        $written.extend([png, svg]);
    }};
}

/// Why no (or not every) plot was written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No usable TrueType font: plots cannot be drawn on this machine.
    #[error("{0}")]
    NoFont(String),
    /// A plot file could not be drawn or written (the message names it).
    #[error("cannot write a plot: {0}")]
    Write(String),
}

/// Writes the sweep's plots beside `results` (same folder, the file's stem first);
/// returns the files written.
pub fn write(sweep: &Sweep, records: &BTreeMap<u64, RunRecord>, results: &Path) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font().map_err(PlotError::NoFont)?;
    write_plots(sweep, records, results).map_err(PlotError::Write)
}

fn write_plots(sweep: &Sweep, records: &BTreeMap<u64, RunRecord>, results: &Path) -> Result<Vec<PathBuf>, String> {
    let all: Vec<&RunRecord> = records.values().collect();
    let spec = &sweep.plots;
    let mut written = Vec::new();
    if spec.x.is_numeric() {
        let c = curves(sweep, &all, spec.x, spec.metric);
        if !c.is_empty() {
            let title = format!("{} against {}", spec.metric, spec.x.key());
            let name = format!("-{}-vs-{}", spec.metric, spec.x.key());
            let (xd, yd) = (axis_desc(spec.x), format!("{} ({})", spec.metric, spec.metric.unit()));
            png_and_svg!(results, name, written, draw_curves(&title, &xd, &yd, &c));
        }
    }
    if let Some((a, b)) = spec.heatmap {
        let controllers = sweep.names(AxisName::CONTROLLER);
        let grids: Vec<Grid> = controllers
            .iter()
            .map(|c| {
                let mine: Vec<&RunRecord> = all.iter().copied().filter(|r| r.params.controller == *c).collect();
                grid(sweep, &mine, a, b, spec.metric)
            })
            .collect();
        // One colour scale for the metric across the controllers' heatmaps, so the same
        // colour is the same value in each.
        let scale = shared_scale(&grids);
        let value_desc = format!("median {} ({})", spec.metric, spec.metric.unit());
        for ((c, stem), g) in controllers.iter().zip(file_name_parts(&controllers)).zip(&grids) {
            if g.2.is_empty() {
                continue;
            }
            let title = format!("{c}: median {} over {} and {}", spec.metric, a.key(), b.key());
            let name = format!("-heatmap-{stem}");
            let (xd, yd) = (axis_desc(a), axis_desc(b));
            png_and_svg!(
                results,
                name,
                written,
                draw_heatmap(&title, &xd, &yd, g, scale, &value_desc)
            );
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every heatmap of a sweep shares one scale, the lowest to the highest median of
    /// any controller's cells; a flat one is widened to have a span.
    #[test]
    fn heatmaps_share_one_colour_scale() {
        let grid = |cells: &[((usize, usize), f64)]| -> Grid {
            (vec!["0".into()], vec!["0".into()], cells.iter().copied().collect())
        };
        let ga = grid(&[((0, 0), 0.18), ((0, 1), 0.95)]);
        let pid = grid(&[((0, 0), 0.85), ((0, 1), 1.48)]);
        assert_eq!(shared_scale(&[ga.clone(), pid]), (0.18, 1.48));
        let flat = grid(&[((0, 0), 2.0)]);
        let (lo, hi) = shared_scale(&[flat]);
        assert!(lo == 2.0 && hi > lo);
    }

    #[test]
    fn controller_names_become_safe_distinct_file_name_parts() {
        let names: Vec<String> = [
            "ga-sdc",
            "exec:python3 examples/controllers/pi_controller.py",
            "fmu:target/fmu/pi3.fmu",
            "exec:python3 examples/controllers/pi_controller.py ",
            "smooth:ga-sdc",
            "..",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        assert_eq!(
            file_name_parts(&names),
            [
                "ga-sdc",
                "exec_python3_examples_controllers_pi_controller.py",
                "fmu_target_fmu_pi3.fmu",
                "exec_python3_examples_controllers_pi_controller.py_",
                "smooth_ga-sdc",
                "controller",
            ]
        );
        let long = vec!["x".repeat(100), format!("{}y", "x".repeat(100))];
        assert_eq!(
            file_name_parts(&long),
            ["x".repeat(64), format!("{}-2", "x".repeat(64))]
        );
    }
}
