//! Loading and checking of the project's data files (vehicles, terrains).
//!
//! Raw TOML becomes typed, checked values once, here at the edge ("parse, don't
//! validate"). Every error names the file, the key and, for a value out of range, the
//! range that is allowed.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

mod locate;

use locate::{line_of, parse_error};

/// A data file that could not be read, parsed or accepted.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {error}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error (in the message, so not a chained source).
        error: std::io::Error,
    },
    /// The file is not valid TOML for its schema (unknown key, wrong type, missing key).
    #[error("{path}: {key_hint}{message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// `key `a.b`: ` when the key at the error could be located, else empty.
        key_hint: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A value parsed but lies outside what the model accepts.
    #[error("{path}: key `{key}` = {value}: {allowed}")]
    Value {
        /// The file.
        path: PathBuf,
        /// The dotted key, e.g. `chassis.mass_kg`.
        key: String,
        /// The offending value as written.
        value: String,
        /// What is allowed, e.g. `must be in [1, 100000] kg`.
        allowed: String,
    },
    /// A CSV data file (e.g. an elevation profile) is malformed.
    #[error("{path}: line {line}: {message}")]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number (0 when the file as a whole is at fault).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A GPX track file (an elevation profile) is malformed or unusable.
    #[error("{path}: {location}{message}")]
    Gpx {
        /// The GPX file.
        path: PathBuf,
        /// Where in the file, e.g. `track 0, segment 1, point 17: ` (indices from 0), or
        /// empty when the file as a whole is at fault.
        location: String,
        /// What is wrong.
        message: String,
    },
    /// A name did not resolve to a file.
    #[error("{what} `{name}` not found (looked for {path}); available: {available}")]
    NotFound {
        /// "vehicle" or "terrain".
        what: &'static str,
        /// The name given.
        name: String,
        /// The path tried.
        path: PathBuf,
        /// Names that exist in the directory.
        available: String,
    },
}

impl ConfigError {
    /// A value error with its allowed range rewritten by `f` (a hint or a unit
    /// added); any other error as it is.
    pub fn map_allowed(self, f: impl FnOnce(String) -> String) -> Self {
        match self {
            ConfigError::Value {
                path,
                key,
                value,
                allowed,
            } => ConfigError::Value {
                path,
                key,
                value,
                allowed: f(allowed),
            },
            other => other,
        }
    }
}

/// The largest input data file read, bytes (64 MiB): every TOML file (vehicle,
/// terrain, scenario, controller settings, sweep) and CSV or GPX elevation profile. The
/// largest real one is a few kB; the cap stops a special file (`/dev/zero`) or a
/// runaway file from being read until memory runs out.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// The whole of `path`, refused with an error naming the cap when it holds more than
/// `cap` bytes (reading stops just past the cap, so a never-ending file is fine).
pub fn read_capped(path: &Path, cap: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!("holds more than {}, the cap on input data files", human_bytes(cap)),
        ));
    }
    Ok(bytes)
}

/// `64 MiB`, `4 GiB`, or bytes when not a whole number of MiB.
pub fn human_bytes(n: u64) -> String {
    const MIB: u64 = 1 << 20;
    const GIB: u64 = 1 << 30;
    if n >= GIB && n.is_multiple_of(GIB) {
        format!("{} GiB", n / GIB)
    } else if n >= MIB && n.is_multiple_of(MIB) {
        format!("{} MiB", n / MIB)
    } else {
        format!("{n} bytes")
    }
}

/// [`read_capped`] to the input cap [`MAX_INPUT_BYTES`], as UTF-8 text.
pub fn read_input_text(path: &Path) -> Result<String, ConfigError> {
    let read_err = |error| ConfigError::Read {
        path: path.to_owned(),
        error,
    };
    let bytes = read_capped(path, MAX_INPUT_BYTES).map_err(read_err)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = line_of(e.as_bytes(), at);
        read_err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (line {line}, byte {at})"),
        ))
    })
}

/// Reads and deserializes a TOML file, naming the key at fault in parse errors. The
/// file may hold at most [`MAX_INPUT_BYTES`].
pub fn read_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = read_input_text(path)?;
    toml::from_str(&text).map_err(|err| parse_error(path, &text, &err))
}

/// The dotted key of a field, built from the field's own path so that the two cannot
/// drift apart: the path's first segment (the value holding the section, e.g. `self` or
/// `p`) is dropped and the rest joined with dots, after an optional prefix naming the
/// section the value lives in.
///
/// - `key!(self.chassis.mass_kg)` is `"chassis.mass_kg"`;
/// - `key!("sensors.imu.", self.rate_hz)` is `"sensors.imu.rate_hz"`;
/// - `key!(probability)`, a binding named after its field (`Dead { after_s, .. }`), is
///   `"probability"`;
/// - `key!(format!("segments[{i}]."), seg.until_s)` is the `String` `"segments[2].until_s"`
///   for `i = 2` (a prefix is a string literal or a `format!`).
///
/// The path itself is compiled (borrowed, then dropped), so renaming the field without
/// the key breaks the build. With a literal prefix or none the key is a `&'static str`.
macro_rules! key {
    ($root:ident . $first:ident $(. $rest:ident)*) => {{
        let _ = &$root.$first $(.$rest)*;
        concat!(stringify!($first) $(, ".", stringify!($rest))*)
    }};
    ($field:ident) => {{
        let _ = &$field;
        stringify!($field)
    }};
    ($prefix:literal, $root:ident . $first:ident $(. $rest:ident)*) => {{
        let _ = &$root.$first $(.$rest)*;
        concat!($prefix, stringify!($first) $(, ".", stringify!($rest))*)
    }};
    ($prefix:literal, $field:ident) => {{
        let _ = &$field;
        concat!($prefix, stringify!($field))
    }};
    (format!($($prefix:tt)+), $($path:tt)+) => {
        format!("{}{}", format!($($prefix)+), $crate::config::key!($($path)+))
    };
}
pub(crate) use key;

/// Calls the [`Checker`] method `$method` on a field, with the key made by [`key!`]
/// from the field's path: `check!(c, range, self.chassis.mass_kg, 50.0, 50_000.0, "kg")`
/// is `c.range("chassis.mass_kg", self.chassis.mass_kg, 50.0, 50_000.0, "kg")`.
///
/// An optional prefix (a string literal or a `format!`) comes before the path:
/// `check!(c, range_open_low, "sensors.imu.", self.rate_hz, 0.0, 2000.0, "Hz")`. A path
/// starting with `&` is passed by reference, for the methods that take a slice:
/// `check!(c, strictly_increasing, "brake.", &self.map_pedal, 2)`. The remaining
/// arguments are the method's own; the call evaluates to the method's result.
macro_rules! check {
    ($c:expr, $method:ident, & $root:ident $(. $field:ident)*, $($arg:expr),+ $(,)?) => {
        $c.$method(&$crate::config::key!($root $(. $field)*), &$root $(. $field)*, $($arg),+)
    };
    ($c:expr, $method:ident, $root:ident $(. $field:ident)*, $($arg:expr),+ $(,)?) => {
        $c.$method(&$crate::config::key!($root $(. $field)*), $root $(. $field)*, $($arg),+)
    };
    ($c:expr, $method:ident, $prefix:literal, & $root:ident $(. $field:ident)*, $($arg:expr),+ $(,)?) => {
        $c.$method(&$crate::config::key!($prefix, $root $(. $field)*), &$root $(. $field)*, $($arg),+)
    };
    ($c:expr, $method:ident, $prefix:literal, $root:ident $(. $field:ident)*, $($arg:expr),+ $(,)?) => {
        $c.$method(&$crate::config::key!($prefix, $root $(. $field)*), $root $(. $field)*, $($arg),+)
    };
    ($c:expr, $method:ident, format!($($prefix:tt)+), & $root:ident $(. $field:ident)*, $($arg:expr),+ $(,)?) => {
        $c.$method(&$crate::config::key!(format!($($prefix)+), $root $(. $field)*), &$root $(. $field)*, $($arg),+)
    };
    ($c:expr, $method:ident, format!($($prefix:tt)+), $root:ident $(. $field:ident)*, $($arg:expr),+ $(,)?) => {
        $c.$method(&$crate::config::key!(format!($($prefix)+), $root $(. $field)*), $root $(. $field)*, $($arg),+)
    };
}
pub(crate) use check;

/// Checks values of one file, producing [`ConfigError::Value`] errors that name it.
#[derive(Debug, Clone)]
pub struct Checker {
    path: PathBuf,
}

impl Checker {
    /// A checker for values read from `path`.
    pub fn new(path: &Path) -> Self {
        Self { path: path.to_owned() }
    }

    /// The file being checked.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// An error for `key` with the value shown as `value` and the rule `allowed`.
    pub fn error(&self, key: &str, value: impl fmt::Display, allowed: impl Into<String>) -> ConfigError {
        ConfigError::Value {
            path: self.path.clone(),
            key: key.to_owned(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// `value` must be finite and in `[lo, hi]`, measured in `unit` (may be empty).
    pub fn range(&self, key: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, ConfigError> {
        if value.is_finite() && (lo..=hi).contains(&value) {
            Ok(value)
        } else {
            Err(self.error(
                key,
                Number(value),
                format!("must be a finite number in [{lo}, {hi}]{}", unit_suffix(unit)),
            ))
        }
    }

    /// `value` must be finite and in `(lo, hi]` (strictly above `lo`).
    pub fn range_open_low(&self, key: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, ConfigError> {
        if value.is_finite() && value > lo && value <= hi {
            Ok(value)
        } else {
            Err(self.error(
                key,
                Number(value),
                format!("must be a finite number in ({lo}, {hi}]{}", unit_suffix(unit)),
            ))
        }
    }

    /// `value` must be an integer in `[lo, hi]`.
    pub fn int_range<T: PartialOrd + fmt::Display + Copy>(
        &self,
        key: &str,
        value: T,
        lo: T,
        hi: T,
    ) -> Result<T, ConfigError> {
        if lo <= value && value <= hi {
            Ok(value)
        } else {
            Err(self.error(key, value, format!("must be an integer in [{lo}, {hi}]")))
        }
    }

    /// Every element of `values` must be finite and in `[lo, hi]`.
    pub fn all_in_range(&self, key: &str, values: &[f64], lo: f64, hi: f64, unit: &str) -> Result<(), ConfigError> {
        for (i, &v) in values.iter().enumerate() {
            self.range(&format!("{key}[{i}]"), v, lo, hi, unit)?;
        }
        Ok(())
    }

    /// `values` must be strictly increasing with at least `min_len` elements.
    pub fn strictly_increasing(&self, key: &str, values: &[f64], min_len: usize) -> Result<(), ConfigError> {
        if values.len() < min_len {
            return Err(self.error(
                key,
                format!("{values:?}"),
                format!("must have at least {min_len} elements"),
            ));
        }
        for (i, w) in values.windows(2).enumerate() {
            if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
                return Err(self.error(
                    &format!("{key}[{}]", i + 1),
                    Number(w[1]),
                    format!("must be greater than the element before it ({})", w[0]),
                ));
            }
        }
        Ok(())
    }
}

/// A number as a message shows it: as written for everyday magnitudes (`1250`,
/// `0.004`), in exponent form beyond them (`1e308`, `1e-320`, not 309 digits).
#[derive(Debug, Clone, Copy)]
pub struct Number(pub f64);

impl fmt::Display for Number {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let magnitude = self.0.abs();
        if self.0.is_finite() && magnitude != 0.0 && !(1e-5..1e15).contains(&magnitude) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

fn unit_suffix(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

/// Resolves a NAME (`e2o`) to `<dir>/NAME.toml` (or, failing that, an OpenDRIVE road
/// `<dir>/NAME.xodr`), or takes a PATH (anything with a `/` or ending in `.toml` or
/// `.xodr`) as it is.
pub fn resolve(what: &'static str, dir: &Path, name_or_path: &str) -> Result<PathBuf, ConfigError> {
    let given = Path::new(name_or_path);
    if name_or_path.contains(std::path::MAIN_SEPARATOR)
        || name_or_path.contains('/')
        || name_or_path.ends_with(".toml")
        || name_or_path.ends_with(".xodr")
    {
        return Ok(given.to_owned());
    }
    let path = dir.join(format!("{name_or_path}.toml"));
    if path.is_file() {
        return Ok(path);
    }
    let xodr = dir.join(format!("{name_or_path}.xodr"));
    if xodr.is_file() {
        return Ok(xodr);
    }
    let names = file_stems(dir, "toml");
    Err(ConfigError::NotFound {
        what,
        name: name_or_path.to_owned(),
        path,
        available: if names.is_empty() {
            "none".into()
        } else {
            names.join(", ")
        },
    })
}

/// A CSV data file read whole (at most [`MAX_INPUT_BYTES`]): a header row, then
/// records with their 1-based lines; fields trimmed.
#[derive(Debug, Clone)]
pub struct CsvData {
    /// The file.
    pub path: PathBuf,
    /// The header row's line.
    pub header_line: usize,
    /// The header row's names.
    pub headers: Vec<String>,
    /// The records and their lines.
    pub rows: Vec<(usize, csv::StringRecord)>,
    /// The text of the file's first line when it is a `#` comment.
    pub first_comment: Option<String>,
}

impl CsvData {
    /// Reads `path`; with `comments`, lines starting with `#` are skipped.
    pub fn read(path: &Path, comments: bool) -> Result<Self, ConfigError> {
        let bytes = read_capped(path, MAX_INPUT_BYTES).map_err(|error| ConfigError::Read {
            path: path.to_owned(),
            error,
        })?;
        let mut data = Self {
            path: path.to_owned(),
            header_line: if comments { first_data_line(&bytes) } else { 1 },
            headers: Vec::new(),
            rows: Vec::new(),
            first_comment: bytes
                .split(|&b| b == b'\n')
                .next()
                .and_then(|l| l.strip_prefix(b"#"))
                .map(|l| String::from_utf8_lossy(l).trim().to_owned()),
        };
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(comments.then_some(b'#'))
            .from_reader(bytes.as_slice());
        data.headers = reader
            .headers()
            .map_err(|e| data.error(data.header_line, format!("cannot read the header row: {e}")))?
            .iter()
            .map(str::to_owned)
            .collect();
        for record in reader.records() {
            let record =
                record.map_err(|e| data.error(e.position().map_or(0, |p| p.line() as usize), e.to_string()))?;
            let line = record.position().map_or(0, |p| p.line() as usize);
            data.rows.push((line, record));
        }
        Ok(data)
    }

    /// An error at `line` of this file (0: the file as a whole).
    pub fn error(&self, line: usize, message: String) -> ConfigError {
        ConfigError::Csv {
            path: self.path.clone(),
            line,
            message,
        }
    }

    /// Field `k` of `record` (at `line`) as a finite number, or an error naming the column.
    pub fn number(&self, line: usize, record: &csv::StringRecord, k: usize) -> Result<f64, ConfigError> {
        let text = record.get(k).unwrap_or("");
        text.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
            let name = self.headers.get(k).map_or("?", String::as_str);
            self.error(line, format!("`{name}` = `{text}` is not a finite number"))
        })
    }
}

/// The 1-based line of the first line of `bytes` that is neither empty nor a `#`
/// comment (a CSV's header row).
pub fn first_data_line(bytes: &[u8]) -> usize {
    bytes
        .split(|&b| b == b'\n')
        .position(|l| {
            let l = l.trim_ascii();
            !l.is_empty() && !l.starts_with(b"#")
        })
        .map_or(1, |i| i + 1)
}

/// The stems of the files in `dir` ending in `.EXT`, sorted (none when `dir` cannot be
/// read).
pub fn file_stems(dir: &Path, ext: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (p.extension()? == ext).then(|| p.file_stem().map(|s| s.to_string_lossy().into_owned()))?
        })
        .collect();
    names.sort();
    names
}

/// [`resolve`] for a speed reference in `dir` (`scenarios/`): a NAME is `NAME.toml`,
/// else the shipped cycle `cycles/NAME.csv`; a PATH (with a `/`, or ending in `.toml`
/// or `.csv`) is taken as it is.
pub fn resolve_reference(dir: &Path, name_or_path: &str) -> Result<PathBuf, ConfigError> {
    if name_or_path.ends_with(".csv") {
        return Ok(PathBuf::from(name_or_path));
    }
    match resolve("scenario", dir, name_or_path) {
        Err(ConfigError::NotFound {
            what,
            name,
            path,
            available,
        }) => {
            let cycle = dir.join("cycles").join(format!("{name_or_path}.csv"));
            if cycle.is_file() {
                return Ok(cycle);
            }
            let cycles = file_stems(&dir.join("cycles"), "csv");
            Err(ConfigError::NotFound {
                what,
                name,
                path,
                available: if cycles.is_empty() {
                    available
                } else {
                    format!("{available}; cycles: {}", cycles.join(", "))
                },
            })
        }
        other => other,
    }
}

/// The directory that holds the project's data folders (`vehicles/`, `terrains/`).
///
/// The `GRADBED_DATA_DIR` environment variable wins; otherwise the current directory if
/// it has a `vehicles` folder; otherwise the directory this crate was built from.
pub fn data_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("GRADBED_DATA_DIR") {
        return PathBuf::from(dir);
    }
    let cwd = PathBuf::from(".");
    if cwd.join("vehicles").is_dir() {
        return cwd;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[cfg(test)]
mod tests {
    use super::locate::*;
    use super::*;

    #[test]
    fn key_at_finds_table_and_key() {
        let text = "name = \"x\"\n[chassis]\nmass_kg = \"heavy\"\n";
        let offset = text.find("\"heavy\"").unwrap();
        assert_eq!(key_at(text, offset, "").as_deref(), Some("chassis.mass_kg"));
    }

    fn message_xx() -> &'static str {
        "invalid value: string \"xx\", expected one of fl, fr, rl, rr"
    }

    #[test]
    fn key_at_finds_the_element_in_a_buffered_array() {
        let text = "[sensors.encoders]\nfaults = [\n  { kind = \"dead\", wheel = \"fl\" }, # one\n  # two\n  { kind = \"dead\", wheel = \"xx\", after_s = 1.0 },\n]\n";
        let offset = text.find('[').unwrap() + text[text.find('[').unwrap() + 1..].find('[').unwrap() + 1;
        let message = message_xx();
        assert_eq!(
            key_at(text, offset, message).as_deref(),
            Some("sensors.encoders.faults[1].wheel")
        );
        // A value found in two places names only the array.
        let message = "invalid type: string \"dead\", expected f64";
        assert_eq!(
            key_at(text, offset, message).as_deref(),
            Some("sensors.encoders.faults")
        );
        assert_eq!(
            key_at(text, offset, "missing field `after_s`").as_deref(),
            Some("sensors.encoders.faults[0].after_s")
        );
        let message = "invalid type: integer `3`, expected a string";
        assert_eq!(element_at_fault("[1, \"a,]\", 3]", message).as_deref(), Some("[2]"));
        let text = "[[f]]\nwheel = \"fl\"\n[other]\nx = 1\n[[f]]\nwheel = \"xx\"\n[[f]]\nn = 1\n";
        assert_eq!(key_at(text, 0, message_xx()).as_deref(), Some("f[1].wheel"));
        assert_eq!(key_at(text, 0, "missing field `wheel`").as_deref(), Some("f[2].wheel"));
        assert_eq!(key_at(text, 0, "missing field `n`").as_deref(), Some("f.n"));
        assert_eq!(
            items("{ a = [1, 2], b = 'x}' }", '{', '}'),
            Some(vec!["a = [1, 2]", "b = 'x}'"])
        );
        assert_eq!(items("[1, 2", '[', ']'), None);
    }

    struct Section {
        inner: Inner,
        rate_hz: f64,
        values: Vec<f64>,
    }

    struct Inner {
        mass_kg: f64,
    }

    #[test]
    fn keys_come_from_the_field_paths() {
        let s = Section {
            inner: Inner { mass_kg: 1.0 },
            rate_hz: 2.0,
            values: vec![1.0, 0.5],
        };
        let after_s = 3.0;
        let i = 4;
        assert_eq!(key!(s.inner.mass_kg), "inner.mass_kg");
        assert_eq!(key!("sensors.imu.", s.rate_hz), "sensors.imu.rate_hz");
        assert_eq!(key!(after_s), "after_s");
        assert_eq!(key!(format!("faults[{i}]."), after_s), "faults[4].after_s");
        let c = Checker::new(Path::new("f.toml"));
        let message = |r: Result<f64, ConfigError>| r.unwrap_err().to_string();
        assert_eq!(
            message(check!(c, range, s.inner.mass_kg, 5.0, 6.0, "kg")),
            "f.toml: key `inner.mass_kg` = 1: must be a finite number in [5, 6] kg"
        );
        assert_eq!(
            message(check!(c, range_open_low, "a.", s.rate_hz, 2.0, 6.0, "Hz")),
            "f.toml: key `a.rate_hz` = 2: must be a finite number in (2, 6] Hz"
        );
        assert_eq!(
            message(check!(c, range, format!("faults[{i}]."), after_s, 0.0, 1.0, "s")),
            "f.toml: key `faults[4].after_s` = 3: must be a finite number in [0, 1] s"
        );
        let err = check!(c, strictly_increasing, "b.", &s.values, 2)
            .unwrap_err()
            .to_string();
        assert!(err.contains("key `b.values[1]` = 0.5"), "{err}");
        let err = check!(c, int_range, "c.", i, 5, 9).unwrap_err().to_string();
        assert_eq!(err, "f.toml: key `c.i` = 4: must be an integer in [5, 9]");
        assert_eq!(check!(c, int_range, i, 1, 4).unwrap(), 4);
    }

    #[test]
    fn syntax_errors_name_the_header_or_the_key_of_their_line() {
        let text = "[a]\nx = 1\n[b\ny = 2\n";
        assert_eq!(
            syntax_hint(text, text.find("[b").unwrap() + 2).as_deref(),
            Some("table header `[b`: ")
        );
        let text = "[t]\nk = [\n  [1, 2],\n  [3 4],\n]\nm = 1 2\nno equals sign\n";
        assert_eq!(
            syntax_hint(text, text.find('4').unwrap()).as_deref(),
            Some("key `t.k`: ")
        );
        assert_eq!(
            syntax_hint(text, text.find(" 2\n").unwrap()).as_deref(),
            Some("key `t.m`: ")
        );
        assert_eq!(syntax_hint(text, text.find("equals").unwrap()), None);
        assert_eq!(outermost_open_bracket("a = [1, \"]\", # ]\n  {"), Some(4));
        assert_eq!(outermost_open_bracket("[a]\nb = [1]\n"), None);
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Doc {
        name: String,
        profile: Tagged,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(tag = "kind", deny_unknown_fields)]
    #[allow(dead_code)]
    enum Tagged {
        #[serde(rename = "sines")]
        Sines { parts: Vec<Part> },
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Part {
        a: f64,
        b: f64,
    }

    /// The message `read_toml` gives for `text`.
    fn parse_message(text: &str) -> String {
        let err = toml::from_str::<Doc>(text).unwrap_err();
        parse_error(Path::new("f.toml"), text, &err).to_string()
    }

    #[test]
    fn errors_in_buffered_tables_name_the_element_and_its_line() {
        let doc = |parts: &str| format!("name = \"x\"\n[profile]\nkind = \"sines\"\nparts = [\n{parts}]\n");
        let text = doc("  { a = 1.0, b = 2.0 },\n  { a = 'x', b = 2.0 },\n");
        assert_eq!(
            parse_message(&text),
            "f.toml: key `profile.parts[1].a`: invalid type: string \"x\", expected f64 (line 6)"
        );
        let text = doc("  { a = 1.0, b = 2.0 },\n  { a = 1.0 },\n");
        assert!(
            parse_message(&text).starts_with("f.toml: key `profile.parts[1].b`: missing field `b`"),
            "{}",
            parse_message(&text)
        );
        let text = doc("  { a = 1.0, b = 2.0, c = 3.0 },\n");
        assert!(
            parse_message(&text).starts_with("f.toml: key `profile.parts[0].c`: unknown field `c`"),
            "{}",
            parse_message(&text)
        );
        // The same offending value twice: the array, not a guess.
        let text = doc("  { a = true, b = 2.0 },\n  { a = true, b = 2.0 },\n");
        assert!(
            parse_message(&text).starts_with("f.toml: key `profile`: "),
            "{}",
            parse_message(&text)
        );
        // A value at its own span is named directly.
        let text = "name = 3\n[profile]\nkind = \"sines\"\nparts = []\n";
        assert!(
            parse_message(text).starts_with("f.toml: key `name`: invalid type"),
            "{}",
            parse_message(text)
        );
    }

    #[test]
    fn numbers_beyond_everyday_magnitudes_are_shown_in_exponent_form() {
        let shown = |v: f64| Number(v).to_string();
        assert_eq!(shown(1250.0), "1250");
        assert_eq!(shown(-0.5), "-0.5");
        assert_eq!(shown(0.0), "0");
        assert_eq!(shown(f64::NAN), "NaN");
        assert_eq!(shown(f64::NEG_INFINITY), "-inf");
        assert_eq!(shown(1e308), "1e308");
        assert_eq!(shown(1e-320), "1e-320");
        assert_eq!(shown(-9223372036854775808.0), "-9.223372036854776e18");
        let c = Checker::new(Path::new("f.toml"));
        let msg = c.range("a", 1e308, 0.0, 1.0, "").unwrap_err().to_string();
        assert_eq!(msg, "f.toml: key `a` = 1e308: must be a finite number in [0, 1]");
    }

    #[test]
    fn range_rejects_nan_and_outside() {
        let c = Checker::new(Path::new("f.toml"));
        assert!(c.range("a", f64::NAN, 0.0, 1.0, "").is_err());
        assert!(c.range("a", 2.0, 0.0, 1.0, "").is_err());
        assert!(c.range("a", 1.0, 0.0, 1.0, "").is_ok());
        let msg = c.range("a.b_kg", -1.0, 0.0, 1.0, "kg").unwrap_err().to_string();
        assert!(
            msg.contains("f.toml") && msg.contains("a.b_kg") && msg.contains("[0, 1] kg"),
            "{msg}"
        );
    }
}
