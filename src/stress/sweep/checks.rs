//! Small checks that loading the axes and the rules share: the axes' key list for
//! messages, and the error for an array element of the wrong kind.

use super::AxisName;
use crate::config::{Checker, ConfigError};

/// The keys of every axis, comma-separated, for messages.
pub(super) fn axis_keys() -> String {
    AxisName::all().map(AxisName::key).collect::<Vec<_>>().join(", ")
}

/// The error for an array that serde could not read as a list because an element is
/// not of the kind `ok` accepts: names the first such element.
pub(super) fn bad_element(
    c: &Checker,
    key: &str,
    a: &[toml::Value],
    ok: fn(&toml::Value) -> bool,
    allowed: &str,
) -> ConfigError {
    match a.iter().position(|v| !ok(v)) {
        Some(i) => c.error(&format!("{key}[{i}]"), &a[i], allowed),
        None => c.error(key, toml::Value::Array(a.to_vec()), allowed),
    }
}

/// Whether a TOML value is a number (float or integer).
pub(super) fn is_number(v: &toml::Value) -> bool {
    matches!(v, toml::Value::Float(_) | toml::Value::Integer(_))
}
