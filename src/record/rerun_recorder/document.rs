//! JSON documents (the run's summary at `metrics`, the provenance) as static fields and
//! a Markdown table.

use rerun::{AnyValues, RecordingStream, TextDocument};

/// A JSON object's fields, flattened (`a.b`), as static `AnyValues` at `path` (numbers
/// as scalars, the rest as text) and as a Markdown table titled `title` beside them.
pub(super) fn log_document(rec: &RecordingStream, path: &str, title: &str, doc: &serde_json::Value) {
    let mut fields = Vec::new();
    flatten("", doc, &mut fields);
    let mut values = AnyValues::default();
    let mut table = String::from("| field | value |\n|---|---|\n");
    for (name, value) in &fields {
        // Empty names cannot be components (a summary's fields all have one).
        let Ok(id) = rerun::ComponentIdentifier::try_new(name) else {
            continue;
        };
        match value {
            serde_json::Value::Number(x) => {
                if let Some(x) = x.as_f64() {
                    values = values.with_component::<rerun::components::Scalar>(id, [x]);
                }
                table.push_str(&format!("| {name} | {x} |\n"));
            }
            serde_json::Value::String(text) => {
                values = values.with_component::<rerun::components::Text>(id, [text.as_str()]);
                table.push_str(&format!("| {name} | {} |\n", text.replace('|', "\\|")));
            }
            serde_json::Value::Bool(b) => {
                values = values.with_component::<rerun::components::Text>(id, [b.to_string()]);
                table.push_str(&format!("| {name} | {b} |\n"));
            }
            _ => table.push_str(&format!("| {name} | n/a |\n")),
        }
    }
    let _ = rec.log_static(path, &values);
    let _ = rec.log_static(path, &TextDocument::from_markdown(format!("# {title}\n\n{table}")));
}

/// The leaves of a JSON document with their dotted paths (`metrics.rms_error_kmh`),
/// in document order; arrays' items are `name.0`, `name.1`, ...
fn flatten(name: &str, value: &serde_json::Value, out: &mut Vec<(String, serde_json::Value)>) {
    let join = |key: &str| {
        if name.is_empty() {
            key.to_owned()
        } else {
            format!("{name}.{key}")
        }
    };
    match value {
        serde_json::Value::Object(map) => {
            for (key, v) in map {
                flatten(&join(key), v, out);
            }
        }
        serde_json::Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                flatten(&join(&i.to_string()), v, out);
            }
        }
        leaf => out.push((name.to_owned(), leaf.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The summary's leaves get dotted names in document order.
    #[test]
    fn a_summary_flattens_to_dotted_names() {
        let doc = serde_json::json!({"a": 1.5, "m": {"x_s": null, "y": [2, "t"]}});
        let mut out = Vec::new();
        flatten("", &doc, &mut out);
        let names: Vec<&str> = out.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["a", "m.x_s", "m.y.0", "m.y.1"]);
    }
}
