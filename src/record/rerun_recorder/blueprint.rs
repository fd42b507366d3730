//! The blueprints: one run's layout, and the overlay of many runs' ([`RunsRecording`]).

use rerun::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial2DView, Spatial3DView, Tabs, TextDocumentView, TextLogView,
    TimeSeriesView, Vertical,
};
use rerun::{Boxes3D, LineStrips3D, Points2D, SeriesLines};

use super::events::event_styles;
use super::{RunsRecording, RUNS_ROOT};

/// The layout of one run's recording whose entity paths start with `prefix`.
pub(super) fn single_run_layout(prefix: &str) -> ContainerLike {
    let root = if prefix.is_empty() {
        "/".to_owned()
    } else {
        format!("/{}", prefix.trim_end_matches('/'))
    };
    let abs = |rel: &str| format!("/{prefix}{rel}");
    let series = |title: &str, paths: &[&str]| {
        TimeSeriesView::new(title)
            .with_origin(abs("signals"))
            .with_contents(paths.iter().map(|p| abs(&format!("signals/{p}"))))
    };
    let mut speed = TimeSeriesView::new("speed (true, measured, reference, plan target; events)")
        .with_origin(root.as_str())
        .with_contents(
            ["v_mps", "v_meas_mps", "v_ref_mps", "plan_target_mps"]
                .iter()
                .map(|p| abs(&format!("signals/{p}")))
                .chain(event_styles().iter().map(|(e, _)| abs(e))),
        );
    for (entity, style) in event_styles() {
        speed = speed.with_override(abs(entity), &style);
    }
    Horizontal::new([
        Vertical::new([
            Tabs::new([
                // Origin at the car: the view's frame is the chassis's, so the camera
                // rides with the car; the road around it is drawn through the inverse
                // of the car's transform.
                Spatial3DView::new("following the car")
                    .with_origin(abs("world/vehicle"))
                    .with_contents([format!("+ {}", abs("world/**"))])
                    .into(),
                Spatial3DView::new("the whole road").with_origin(abs("world")).into(),
                Spatial2DView::new("map (top down; the road's left up)")
                    .with_origin(abs("map"))
                    .with_contents([format!("+ {}", abs("map/**"))])
                    .into(),
            ])
            .into(),
            Tabs::new([
                TextLogView::new("log").with_origin(abs("log")).into(),
                TextDocumentView::new("metrics").with_origin(abs("metrics")).into(),
            ])
            .into(),
        ])
        .with_row_shares([3.0, 1.0])
        .into(),
        Vertical::new([
            speed.into(),
            series(
                "actuators (pedal, brake, motor torque)",
                &["pedal", "brake", "motor_torque_nm"],
            )
            .into(),
            Horizontal::new([
                series(
                    "grade, rad (true, estimated, pitch)",
                    &["grade_rad", "grade_est_rad", "pitch_rad"],
                )
                .into(),
                series("grade, % (true, estimated)", &["grade_pct", "grade_est_pct"]).into(),
            ])
            .into(),
            series("slip", &["slip_fl", "slip_fr", "slip_rl", "slip_rr"]).into(),
        ])
        .into(),
    ])
    .into()
}

/// Colours of the overlaid runs' lines, in the order the runs of a group came.
const RUN_COLORS: [[u8; 4]; 8] = [
    [230, 25, 75, 255],
    [60, 180, 75, 255],
    [0, 130, 200, 255],
    [245, 130, 48, 255],
    [145, 30, 180, 255],
    [70, 240, 240, 255],
    [240, 50, 230, 255],
    [210, 245, 60, 255],
];

/// The blueprint over the runs of a [`RunsRecording`] whose keys are `keys`, in the
/// order they were opened.
pub(super) fn runs_blueprint(keys: &[Vec<String>]) -> Blueprint {
    // Groups: the keys without their last part, in the order they first came.
    let mut groups: Vec<(Vec<String>, Vec<String>)> = Vec::new();
    for key in keys {
        let (last, group) = match key.split_last() {
            Some((last, group)) => (last.clone(), group.to_vec()),
            None => (String::new(), Vec::new()),
        };
        match groups.iter_mut().find(|(g, _)| *g == group) {
            Some((_, members)) => members.push(last),
            None => groups.push((group, vec![last])),
        }
    }
    let mut tabs: Vec<ContainerLike> = groups
        .iter()
        .map(|(group, members)| overlay_tab(group, members))
        .collect();
    tabs.push(
        TextLogView::new("every run's log")
            .with_origin(format!("/{RUNS_ROOT}"))
            .with_contents([format!("+ /{RUNS_ROOT}/**/log")])
            .into(),
    );
    Blueprint::new(Tabs::new(tabs))
}

/// The tab of the runs `group/<member>` of a [`RunsRecording`]: their cars on the
/// road (the first run's road, once; each car in its run's colour), and time series with a line per run (speed with
/// the first run's reference and plan target, pedal, brake, the grade estimates in
/// percent with the road's true grade).
fn overlay_tab(group: &[String], members: &[String]) -> ContainerLike {
    let group_refs: Vec<&str> = group.iter().map(String::as_str).collect();
    let root = |member: &str| {
        let mut key = group_refs.clone();
        key.push(member);
        format!("/{}", RunsRecording::root(&key))
    };
    let group_root = format!("/{}", RunsRecording::root(&group_refs));
    let title = if group.is_empty() {
        "runs".to_owned()
    } else {
        group.join(" / ")
    };
    let mut scene = vec![format!("+ {group_root}/**")];
    for member in members.iter().skip(1) {
        for shared in ["world/terrain", "world/centre_line"] {
            scene.push(format!("- {}/{shared}", root(member)));
        }
    }
    let overlay = |title: &str, column: &str, extra: &[(&str, &str)]| {
        let mut contents: Vec<String> = members
            .iter()
            .map(|m| format!("+ {}/signals/{column}", root(m)))
            .collect();
        if let Some(first) = members.first() {
            contents.extend(extra.iter().map(|(c, _)| format!("+ {}/signals/{c}", root(first))));
        }
        let mut view = TimeSeriesView::new(title)
            .with_origin(group_root.as_str())
            .with_contents(contents);
        for (i, m) in members.iter().enumerate() {
            view = view.with_override(
                format!("{}/signals/{column}", root(m)),
                &SeriesLines::new()
                    .with_names([m.as_str()])
                    .with_colors([RUN_COLORS[i % RUN_COLORS.len()]]),
            );
        }
        if let Some(first) = members.first() {
            for (c, name) in extra {
                view = view.with_override(
                    format!("{}/signals/{c}", root(first)),
                    &SeriesLines::new()
                        .with_names([*name])
                        .with_colors([[255, 255, 255, 255]]),
                );
            }
        }
        view
    };
    // Each run's car and trail in its lines' colour.
    let mut cars = Spatial3DView::new(format!("{title}: the cars"))
        .with_origin(group_root.as_str())
        .with_contents(scene);
    for (i, m) in members.iter().enumerate() {
        let color = RUN_COLORS[i % RUN_COLORS.len()];
        cars = cars
            .with_override(
                format!("{}/world/vehicle/chassis", root(m)),
                &Boxes3D::update_fields().with_colors([color]),
            )
            .with_override(
                format!("{}/world/trail", root(m)),
                &LineStrips3D::update_fields().with_colors([color]),
            );
    }
    // The top-down map: the first run's road, every run's car in its colour.
    let mut map_contents: Vec<String> = members.iter().map(|m| format!("+ {}/map/car", root(m))).collect();
    map_contents.extend(members.first().map(|m| format!("+ {}/map/road", root(m))));
    let mut map = Spatial2DView::new(format!("{title}: map (top down)"))
        .with_origin(group_root.as_str())
        .with_contents(map_contents);
    for (i, m) in members.iter().enumerate() {
        map = map.with_override(
            format!("{}/map/car", root(m)),
            &Points2D::update_fields().with_colors([RUN_COLORS[i % RUN_COLORS.len()]]),
        );
    }
    Horizontal::new([
        Vertical::new([cars.into(), map.into()])
            .with_row_shares([3.0, 1.0])
            .into(),
        Vertical::new([
            overlay(
                "speed v_mps [m/s]",
                "v_mps",
                &[("v_ref_mps", "reference"), ("plan_target_mps", "plan target")],
            )
            .into(),
            overlay("pedal", "pedal", &[]).into(),
            overlay("brake", "brake", &[]).into(),
            overlay("grade estimate [%]", "grade_est_pct", &[("grade_pct", "true grade")]).into(),
        ])
        .into(),
    ])
    .with_name(title)
    .into()
}
