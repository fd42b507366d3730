//! The sweep file's thresholds and plots, checked against its axes.

use super::checks::{axis_keys, bad_element, is_number};
use super::file::{FilterFile, PlotsFile, RangeFile, Table, ThresholdFile};
use super::{Axis, AxisName, AxisValues, Filter, PlotSpec, Threshold};
use crate::config::{Checker, ConfigError};
use crate::control::KnownControllers;
use crate::metrics::MetricName;

fn axis_key(c: &Checker, key: &str, name: &str) -> Result<AxisName, ConfigError> {
    AxisName::from_key(name)
        .ok_or_else(|| c.error(key, format!("\"{name}\""), format!("must be an axis: {}", axis_keys())))
}

fn metric_name(c: &Checker, key: &str, metric: &str) -> Result<MetricName, ConfigError> {
    MetricName::from_name(metric).ok_or_else(|| {
        let names: Vec<&str> = MetricName::ALL.iter().map(|m| m.name()).collect();
        c.error(
            key,
            format!("\"{metric}\""),
            format!("must be one of {}", names.join(", ")),
        )
    })
}

fn parse_filter(c: &Checker, k: &str, name: AxisName, rule: &FilterFile) -> Result<Filter, ConfigError> {
    Ok(match (name.is_numeric(), rule) {
        (false, FilterFile::Names(v)) if v.is_empty() => {
            return Err(c.error(k, "[]", "must list at least one name"));
        }
        (false, FilterFile::Names(v)) => Filter::Names(v.clone()),
        (false, FilterFile::Name(s)) => Filter::Names(vec![s.clone()]),
        (false, FilterFile::Other(toml::Value::Array(a))) => {
            return Err(bad_element(c, k, a, toml::Value::is_str, "must list names"));
        }
        (false, other) => return Err(c.error(k, other, "must be a name or a list of names")),
        (true, FilterFile::Range(Table(RangeFile { min, max }))) => {
            for (b, v) in [("min", min), ("max", max)] {
                if v.is_some_and(|x| !x.is_finite()) {
                    return Err(c.error(&format!("{k}.{b}"), v.unwrap_or_default(), "must be a finite number"));
                }
            }
            if let (Some(lo), Some(hi)) = (min, max) {
                if hi < lo {
                    return Err(c.error(k, format!("min {lo} max {hi}"), "is an inverted range"));
                }
            }
            Filter::Range { min: *min, max: *max }
        }
        (true, FilterFile::Other(toml::Value::Table(r))) => {
            if let Some(extra) = r.keys().find(|b| *b != "min" && *b != "max") {
                return Err(c.error(
                    &format!("{k}.{extra}"),
                    "(a key)",
                    "unknown: a range filter has `min` and `max`",
                ));
            }
            match r.iter().find(|(_, v)| !is_number(v)) {
                Some((b, v)) => return Err(c.error(&format!("{k}.{b}"), v, "must be a number")),
                None => return Err(c.error(k, r, "must be { min = .., max = .. }")),
            }
        }
        (true, other) => return Err(c.error(k, other, "must be { min = .., max = .. }")),
    })
}

pub(super) fn parse_threshold(
    c: &Checker,
    i: usize,
    t: &ThresholdFile,
    controllers: &KnownControllers,
) -> Result<Threshold, ConfigError> {
    let key = |k: &str| format!("thresholds[{i}].{k}");
    if let Some(ctrl) = &t.controller {
        if !controllers.knows(ctrl) {
            return Err(c.error(
                &key("controller"),
                format!("\"{ctrl}\""),
                format!("must be one of {}", controllers.names().join(", ")),
            ));
        }
    }
    let metric = metric_name(c, &key("metric"), &t.metric)?;
    let max = c.range(&key("max"), t.max, 0.0, 1e9, "")?;
    let per = t
        .per
        .iter()
        .enumerate()
        .map(|(j, p)| axis_key(c, &format!("{}[{j}]", key("per")), p))
        .collect::<Result<Vec<_>, _>>()?;
    let mut filters = Vec::new();
    for (axis, rule) in &t.filters {
        let k = format!("{}.{axis}", key("where"));
        let name = axis_key(c, &k, axis)?;
        filters.push((name, parse_filter(c, &k, name, rule)?));
    }
    let name = t.name.clone().unwrap_or_else(|| {
        format!(
            "{} {} {} <= {}",
            t.controller.as_deref().unwrap_or("every controller"),
            metric,
            t.statistic.name(),
            max
        )
    });
    Ok(Threshold {
        name,
        controller: t.controller.clone(),
        metric,
        statistic: t.statistic,
        max,
        per,
        filters,
    })
}

/// A threshold may only name controllers and text values the sweep runs, so a typo is
/// bad input, not a threshold that matches nothing.
pub(super) fn check_threshold_names(c: &Checker, i: usize, t: &Threshold, axes: &[Axis]) -> Result<(), ConfigError> {
    let values = |name: AxisName| -> Vec<String> {
        match &axes[name.index()].values {
            AxisValues::Text(v) => v.clone(),
            _ => Vec::new(),
        }
    };
    if let Some(ctrl) = &t.controller {
        let swept = values(AxisName::CONTROLLER);
        if !swept.contains(ctrl) {
            return Err(c.error(
                &format!("thresholds[{i}].controller"),
                format!("\"{ctrl}\""),
                format!("is not in the sweep's controllers ({})", swept.join(", ")),
            ));
        }
    }
    for (axis, filter) in &t.filters {
        if let Filter::Names(names) = filter {
            let swept = values(*axis);
            if let Some(bad) = names.iter().find(|n| !swept.contains(n)) {
                return Err(c.error(
                    &format!("thresholds[{i}].where.{}", axis.key()),
                    format!("\"{bad}\""),
                    format!("is not a value the sweep runs ({})", swept.join(", ")),
                ));
            }
        }
    }
    Ok(())
}

pub(super) fn parse_plots(c: &Checker, p: Option<&PlotsFile>, axes: &[Axis]) -> Result<PlotSpec, ConfigError> {
    let metric = match p.and_then(|p| p.metric.as_deref()) {
        Some(m) => metric_name(c, "plots.metric", m)?,
        None => MetricName::RMS_ERROR_KMH,
    };
    let x = match p.and_then(|p| p.x.as_deref()) {
        Some(x) => {
            let a = axis_key(c, "plots.x", x)?;
            if !a.is_numeric() {
                return Err(c.error(
                    "plots.x",
                    format!("\"{x}\""),
                    "must be a numeric axis (the plot's x axis)",
                ));
            }
            a
        }
        None => AxisName::GRADE_AMPLITUDE_PCT,
    };
    let swept_numeric: Vec<AxisName> = axes
        .iter()
        .filter(|a| a.is_swept() && a.name.is_numeric())
        .map(|a| a.name)
        .collect();
    let heatmap = match p.and_then(|p| p.heatmap.as_ref()) {
        Some(h) if h.len() == 2 => {
            let a = axis_key(c, "plots.heatmap[0]", &h[0])?;
            let b = axis_key(c, "plots.heatmap[1]", &h[1])?;
            if a == b {
                return Err(c.error("plots.heatmap", format!("{h:?}"), "must name two different axes"));
            }
            Some((a, b))
        }
        Some(h) => return Err(c.error("plots.heatmap", format!("{h:?}"), "must name exactly two axes")),
        None => (swept_numeric.len() >= 2).then(|| (swept_numeric[0], swept_numeric[1])),
    };
    Ok(PlotSpec { metric, x, heatmap })
}

#[cfg(test)]
mod tests {
    use super::super::Sweep;
    use super::*;
    use std::io::Write;

    const HEAD: &str = "description = \"t\"\nseed = 1\nsamples = 2\nfailure_rms_error_kmh = 1.0\n";

    fn load(text: &str, controllers: &[&str]) -> Result<Sweep, String> {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(format!("{HEAD}{text}").as_bytes()).unwrap();
        Sweep::load(f.path(), controllers).map_err(|e| e.to_string())
    }

    /// Threshold filters: names on text axes, `{ min, max }` on numeric ones.
    #[test]
    fn threshold_filters_parse_and_are_checked() {
        let t = |rule: &str| {
            format!(
                "[axes]\nroad = [\"sine\", \"fractal\"]\n[[thresholds]]\nmetric = \"energy_wh\"\nstatistic = \"p50\"\nmax = 1\nwhere = {{ {rule} }}\n"
            )
        };
        let s = load(&t("road = \"sine\", wavelength_m = { min = 10 }"), &["pid"]).unwrap();
        assert_eq!(s.thresholds[0].metric, MetricName::ENERGY_WH);
        assert_eq!(s.thresholds[0].name, "every controller energy_wh p50 <= 1");
        assert_eq!(
            s.thresholds[0].filters,
            [
                (AxisName::ROAD, Filter::Names(vec!["sine".into()])),
                (
                    AxisName::from_key("wavelength_m").unwrap(),
                    Filter::Range {
                        min: Some(10.0),
                        max: None
                    }
                ),
            ]
        );
        for (rule, key, allowed) in [
            ("road = []", "thresholds[0].where.road", "at least one name"),
            ("road = [\"sine\", 1]", "thresholds[0].where.road[1]", "must list names"),
            (
                "road = { min = 1 }",
                "thresholds[0].where.road",
                "a name or a list of names",
            ),
            (
                "road = [\"gravel\"]",
                "thresholds[0].where.road",
                "not a value the sweep runs",
            ),
            (
                "wavelength_m = [10, 20]",
                "thresholds[0].where.wavelength_m",
                "{ min = .., max = .. }",
            ),
            (
                "wavelength_m = { min = 20, max = 10 }",
                "thresholds[0].where.wavelength_m",
                "inverted",
            ),
            (
                "wavelength_m = { min = \"a\" }",
                "thresholds[0].where.wavelength_m.min",
                "must be a number",
            ),
            (
                "wavelength_m = { least = 1 }",
                "thresholds[0].where.wavelength_m.least",
                "`min` and `max`",
            ),
            (
                "wavelength_m = { max = inf }",
                "thresholds[0].where.wavelength_m.max",
                "finite",
            ),
            ("slope = 1", "thresholds[0].where.slope", "must be an axis"),
        ] {
            let e = load(&t(rule), &["pid"]).unwrap_err();
            assert!(
                e.contains(&format!("key `{key}`")) && e.contains(allowed),
                "{rule}: {e}"
            );
        }
    }
}
