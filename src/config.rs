//! Loading and checking of the project's data files (vehicles, terrains).
//!
//! Raw TOML becomes typed, checked values once, here at the edge ("parse, don't
//! validate"). Every error names the file, the key and, for a value out of range, the
//! range that is allowed.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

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

/// A [`ConfigError::Parse`] for `err`, naming what it is about and its line.
///
/// - Text that is not TOML (a syntax error): the table header on the error's line (an
///   unclosed `[profile` is about that header, not the key above it), the key on it,
///   or the key whose multi-line value is still open there; else the line alone.
/// - TOML that does not fit the schema: the key found in the parsed document
///   ([`key_in_document`]), with the line of its value; failing that, the text's
///   lines ([`key_at`]).
fn parse_error(path: &Path, text: &str, err: &toml::de::Error) -> ConfigError {
    let message = err.message();
    let mut span = err.span();
    let key_hint = match toml::de::DeTable::parse(text) {
        Err(_) => span.as_ref().and_then(|s| syntax_hint(text, s.start)),
        Ok(doc) => match span
            .clone()
            .and_then(|s| key_in_document(text, doc.get_ref(), s, message))
        {
            Some((key, at)) => {
                span = Some(at);
                Some(format!("key `{key}`: "))
            }
            None => span
                .as_ref()
                .and_then(|s| key_at(text, s.start, message))
                .map(|key| format!("key `{key}`: ")),
        },
    };
    ConfigError::Parse {
        path: path.to_owned(),
        key_hint: key_hint.unwrap_or_default(),
        message: message.to_owned() + &location(text, span),
    }
}

fn location(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    match span {
        Some(span) => format!(" (line {})", line_of(text.as_bytes(), span.start)),
        None => String::new(),
    }
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &[u8], offset: usize) -> usize {
    text[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// What a syntax error at byte `offset` is about: `table header `[x`: ` when its line
/// is a table header (outside any open array or inline table); `key `t.k`: ` for a key
/// `k` written on the line, or whose multi-line value opened above is still open
/// there, in the table `t` of the nearest header above; `None` when the line is neither
/// (the message then names the line alone).
fn syntax_hint(text: &str, offset: usize) -> Option<String> {
    let offset = floor_char_boundary(text, offset);
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = text[line_start..line_end].trim();
    let (key_line_start, key_line) = match outermost_open_bracket(&text[..line_start]) {
        // Inside a multi-line value: the line that opened it.
        Some(open) => {
            let start = text[..open].rfind('\n').map_or(0, |i| i + 1);
            (start, &text[start..open])
        }
        None if line.starts_with('[') => {
            let header = line.split('#').next().unwrap_or(line).trim_end();
            return Some(format!("table header `{header}`: "));
        }
        None => (line_start, line),
    };
    let (key, _) = key_line.split_once('=')?;
    let key = key.trim();
    if key.is_empty() || key.contains(['"', '\'', '#', '[', ']', '{', '}', ',']) {
        return None;
    }
    let table = text[..key_line_start]
        .lines()
        .rev()
        .find_map(|l| header_name(l.trim()))
        .unwrap_or_default();
    Some(format!("key `{}`: ", join(&table, key)))
}

/// The largest char boundary of `text` at or below `offset`.
fn floor_char_boundary(text: &str, offset: usize) -> usize {
    let mut at = offset.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// The byte offset of the outermost array or inline table still open at the end of
/// `text`, if any (strings and comments skipped; a table header opens and closes on
/// its line).
fn outermost_open_bracket(text: &str) -> Option<usize> {
    let (mut depth, mut outermost) = (0usize, None);
    let mut chars = text.char_indices();
    while let Some((i, ch)) = chars.next() {
        match ch {
            '"' | '\'' => {
                let mut escaped = false;
                for (_, c) in chars.by_ref() {
                    if (c == ch && !escaped) || c == '\n' {
                        break;
                    }
                    escaped = ch == '"' && c == '\\' && !escaped;
                }
            }
            '#' => {
                let _ = chars.by_ref().find(|&(_, c)| c == '\n');
            }
            '[' | '{' => {
                if depth == 0 {
                    outermost = Some(i);
                }
                depth += 1;
            }
            ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    outermost.filter(|_| depth > 0)
}

/// One value of a parsed document: its dotted path (`profile.components[2].phase_rad`),
/// the spans of its key and of its value, and the value.
struct Node<'a, 'i> {
    path: String,
    key_span: std::ops::Range<usize>,
    span: std::ops::Range<usize>,
    value: &'a toml::de::DeValue<'i>,
}

/// Every value under `table` (at `path`), depth first in document order.
fn nodes_of<'a, 'i>(table: &'a toml::de::DeTable<'i>, path: &str, out: &mut Vec<Node<'a, 'i>>) {
    for (k, v) in table.iter() {
        let key = join(path, k.get_ref());
        push_node(v.get_ref(), key, k.span(), v.span(), out);
    }
}

fn push_node<'a, 'i>(
    value: &'a toml::de::DeValue<'i>,
    path: String,
    key_span: std::ops::Range<usize>,
    span: std::ops::Range<usize>,
    out: &mut Vec<Node<'a, 'i>>,
) {
    use toml::de::DeValue;
    out.push(Node {
        path: path.clone(),
        key_span,
        span,
        value,
    });
    match value {
        DeValue::Table(t) => nodes_of(t, &path, out),
        DeValue::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                push_node(v.get_ref(), format!("{path}[{i}]"), v.span(), v.span(), out);
            }
        }
        _ => {}
    }
}

/// The key a schema error reported at `span` is about, found in the parsed document,
/// with the span of its value (or of the table it is missing from).
///
/// The error's span is a value, a key, or (when serde buffered the content: internally
/// tagged tables such as `[profile]` and `[motor]`, and their arrays) the table or
/// array that holds the fault. Within that value: a `missing field` is the deepest
/// table lacking it (`profile.components[1].phase_rad`), an `unknown field` the key of
/// that name, an invalid type or value the one element written as the offending value
/// (`profile.components[2].wavelength_m`); otherwise the value the error is at.
fn key_in_document(
    text: &str,
    doc: &toml::de::DeTable<'_>,
    span: std::ops::Range<usize>,
    message: &str,
) -> Option<(String, std::ops::Range<usize>)> {
    use toml::de::DeValue;
    let mut nodes = Vec::new();
    nodes_of(doc, "", &mut nodes);
    let (at, whole) = match nodes.iter().rposition(|n| n.span == span) {
        Some(at) => (at, nodes[at].path.clone()),
        None => match nodes.iter().rposition(|n| n.key_span == span) {
            Some(at) => (at, nodes[at].path.clone()),
            // At no value: the document itself (a missing top-level key).
            None => (nodes.len(), String::new()),
        },
    };
    // The value and everything in it (the nodes after it whose paths extend its own).
    let (in_table, in_array) = (format!("{whole}."), format!("{whole}["));
    let below: Vec<&Node> = nodes[at..]
        .iter()
        .take_while(|n| n.path == whole || n.path.starts_with(&in_table) || n.path.starts_with(&in_array))
        .collect();
    let only = |found: Vec<&Node>| match found.as_slice() {
        [n] => Some((n.path.clone(), n.span.clone())),
        _ => None,
    };
    if let Some(field) = backticked(message, "missing field ") {
        let lacks = |n: &&&Node| matches!(n.value, DeValue::Table(t) if !t.keys().any(|k| k.get_ref() == &field));
        let lacking: Vec<&Node> = below.iter().filter(lacks).copied().collect();
        // The deepest: a table that holds another lacking one is not the one at fault.
        let deepest: Vec<&Node> = lacking
            .iter()
            .filter(|n| {
                !lacking
                    .iter()
                    .any(|m| m.path.len() > n.path.len() && m.path.starts_with(&n.path))
            })
            .copied()
            .collect();
        if let Some((table, at)) = only(deepest) {
            return Some((join(&table, &field), at));
        }
        return Some((join(&whole, &field), span));
    }
    if let Some(field) = backticked(message, "unknown field ") {
        let named = below
            .iter()
            .filter(|n| n.path.rsplit('.').next() == Some(field.as_str()))
            .copied()
            .collect();
        if let Some((key, _)) = only(named) {
            let at = nodes
                .iter()
                .find(|n| n.path == key)
                .map_or(span, |n| n.key_span.clone());
            return Some((key, at));
        }
    } else if let Some(value) = offending_value(message) {
        let written = |n: &&&Node| match n.value {
            DeValue::Table(_) | DeValue::Array(_) => false,
            DeValue::String(s) => value == format!("\"{s}\""),
            _ => text
                .get(n.span.clone())
                .is_some_and(|t| same_number_or_text(t.trim(), &value)),
        };
        if let Some(found) = only(below.iter().filter(written).copied().collect()) {
            return Some(found);
        }
    }
    (!whole.is_empty()).then_some((whole, span))
}

/// `written` (a TOML scalar as written) is `shown` (serde's rendering of it): the same
/// text, or numbers that are equal (`1e3` and `1000`).
fn same_number_or_text(written: &str, shown: &str) -> bool {
    if written == shown {
        return true;
    }
    let number = |s: &str| s.replace('_', "").parse::<f64>().ok();
    matches!((number(written), number(shown)), (Some(a), Some(b)) if a == b)
}

/// The dotted key an error at byte `offset` is about, from the TOML text and the
/// parser's `message`.
///
/// - A value's own line, or the line that opens its multi-line array, gives `key =`;
///   the nearest `[table]` header above gives the table.
/// - An error spanning a table header (serde buffers internally tagged tables such as
///   `[profile]` and `[motor]`, and reports missing fields at the header) is resolved
///   from the message: `missing field `x`` names the field; an invalid value names the
///   offending text, which is looked up among the table's `key = value` lines. At an
///   array of tables' first `[[table]]` header the element `table[n]` is found the same
///   way.
/// - An error spanning a whole array (serde buffers internally tagged elements such as
///   encoder faults) names the element, and its key, that holds the offending value.
fn key_at(text: &str, offset: usize, message: &str) -> Option<String> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = text[line_start..line_end].trim();
    if let Some(table) = header_name(line) {
        if line.starts_with("[[") {
            return array_table_key(text, &table, message);
        }
        let field = backticked(message, "missing field ")
            .or_else(|| offending_value(message).and_then(|v| key_with_value(table_body(text, line_end), &v)))?;
        return Some(join(&table, &field));
    }
    // The key on this line, or on the line that opened the multi-line value.
    let key = text[..line_end].lines().rev().find_map(|l| {
        let l = l.trim();
        if header_name(l).is_some() {
            return Some(None);
        }
        let (k, _) = l.split_once('=')?;
        let k = k.trim();
        (!k.is_empty() && !k.starts_with('#')).then(|| Some(k.to_owned()))
    })??;
    let table = text[..line_start].lines().rev().find_map(|l| header_name(l.trim()));
    // An error spanning a whole array (serde buffers internally tagged elements such as
    // encoder faults): the element, and its key, at fault.
    let key = match element_at_fault(&text[offset..], message) {
        Some(element) => key + &element,
        None => key,
    };
    Some(match table {
        Some(table) => join(&table, &key),
        None => key,
    })
}

/// The text of a table from `start` (the end of its header line) to the next header.
fn table_body(text: &str, start: usize) -> &str {
    let rest = &text[start..];
    let end = rest
        .lines()
        .position(|l| header_name(l.trim()).is_some())
        .map_or(rest.len(), |n| rest.lines().take(n).map(|l| l.len() + 1).sum());
    &rest[..end]
}

/// The key an error at an array of tables' first `[[table]]` header is about (serde
/// buffers internally tagged elements and reports at the array's start): the element
/// `table[n]` that lacks the missing field or holds the offending value, when exactly
/// one does.
fn array_table_key(text: &str, table: &str, message: &str) -> Option<String> {
    let mut bodies = Vec::new();
    let mut at = 0;
    for l in text.split_inclusive('\n') {
        at += l.len();
        let l = l.trim();
        if l.starts_with("[[") && header_name(l).as_deref() == Some(table) {
            bodies.push(table_body(text, at));
        }
    }
    let only = |found: Vec<(usize, String)>| match found.as_slice() {
        [(n, key)] => Some(format!("{table}[{n}].{key}")),
        _ => None,
    };
    if let Some(field) = backticked(message, "missing field ") {
        let has = |body: &str| {
            body.lines()
                .any(|l| l.split_once('=').is_some_and(|(k, _)| k.trim() == field))
        };
        let lacking = bodies.iter().enumerate().filter(|(_, b)| !has(b));
        return only(lacking.map(|(n, _)| (n, field.clone())).collect()).or_else(|| Some(join(table, &field)));
    }
    let value = offending_value(message)?;
    only(
        bodies
            .iter()
            .enumerate()
            .filter_map(|(n, b)| Some((n, key_with_value(b, &value)?)))
            .collect(),
    )
}

/// The element of the array that `array` starts with that `message` is about: for an
/// offending value, `[1].wheel` for `wheel = "xx"` in the second element when the
/// elements are inline tables, `[1]` when the second element is that value; for a
/// missing field `f`, `[1].f` when the second element is the inline table without it.
/// `None` unless `array` starts with `[` and exactly one element fits.
fn element_at_fault(array: &str, message: &str) -> Option<String> {
    let elements = items(array, '[', ']')?;
    let pairs = |element: &str| -> Vec<(String, String)> {
        items(element, '{', '}')
            .into_iter()
            .flatten()
            .filter_map(|pair| {
                pair.split_once('=')
                    .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
            })
            .collect()
    };
    let mut found = Vec::new();
    if let Some(field) = backticked(message, "missing field ") {
        for (i, element) in elements.iter().enumerate() {
            if element.starts_with('{') && pairs(element).iter().all(|(k, _)| *k != field) {
                found.push(format!("[{i}].{field}"));
            }
        }
    } else {
        let value = offending_value(message)?;
        for (i, element) in elements.iter().enumerate() {
            if *element == value {
                found.push(format!("[{i}]"));
            } else if element.starts_with('{') {
                for (k, _) in pairs(element).into_iter().filter(|(_, v)| *v == value) {
                    found.push(format!("[{i}].{k}"));
                }
            }
        }
    }
    (found.len() == 1).then(|| found.remove(0))
}

/// The comma-separated items, trimmed, of the array or inline table that `text` starts
/// with (`open` ... its matching `close`); brackets and braces nest, strings and
/// comments are skipped. `None` if `text` does not start with `open` or never closes.
fn items(text: &str, open: char, close: char) -> Option<Vec<&str>> {
    let body = text.strip_prefix(open)?;
    let mut items = Vec::new();
    let (mut depth, mut start) = (0usize, 0);
    let mut chars = body.char_indices();
    while let Some((i, ch)) = chars.next() {
        match ch {
            '"' | '\'' => {
                let mut escaped = false;
                for (_, c) in chars.by_ref() {
                    if c == ch && !escaped {
                        break;
                    }
                    escaped = ch == '"' && c == '\\' && !escaped;
                }
            }
            '#' => {
                let _ = chars.by_ref().find(|&(_, c)| c == '\n');
            }
            '[' | '{' => depth += 1,
            ']' | '}' if depth > 0 => depth -= 1,
            c if c == close => {
                items.push(uncommented(&body[start..i]));
                items.retain(|item| !item.is_empty());
                return Some(items);
            }
            ',' if depth == 0 => {
                items.push(uncommented(&body[start..i]));
                start = i + 1;
            }
            _ => {}
        }
    }
    None
}

/// `item` trimmed, without the comment lines before it.
fn uncommented(mut item: &str) -> &str {
    loop {
        item = item.trim();
        match item.strip_prefix('#') {
            Some(comment) => item = comment.split_once('\n').map_or("", |(_, rest)| rest),
            None => return item,
        }
    }
}

/// `abc.def` for the header line `[abc.def]` (or `[[abc.def]]`).
fn header_name(line: &str) -> Option<String> {
    let double = line.starts_with("[[");
    let inner = line.strip_prefix(if double { "[[" } else { "[" })?;
    let close = if double { "]]" } else { "]" };
    let (name, after) = inner.split_once(close)?;
    let name = name.trim();
    let after = after.trim();
    let is_key = name.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | ' '));
    (is_key && (after.is_empty() || after.starts_with('#'))).then(|| name.to_owned())
}

fn join(table: &str, key: &str) -> String {
    if table.is_empty() {
        key.to_owned()
    } else {
        format!("{table}.{key}")
    }
}

/// The text in backticks after `prefix` in `message`.
fn backticked(message: &str, prefix: &str) -> Option<String> {
    let rest = &message[message.find(prefix)? + prefix.len()..];
    let rest = rest.strip_prefix('`')?;
    Some(rest[..rest.find('`')?].to_owned())
}

/// The value serde complains about: `string "ten"` -> `"ten"`, `integer `-4`` -> `-4`;
/// an enum's `unknown variant `yd`` -> `"yd"` (a string, as TOML writes it).
fn offending_value(message: &str) -> Option<String> {
    if let Some(variant) = backticked(message, "unknown variant ") {
        return Some(format!("\"{variant}\""));
    }
    let rest = message
        .split_once("invalid type: ")
        .or_else(|| message.split_once("invalid value: "))?
        .1;
    if let Some(s) = rest.strip_prefix("string \"") {
        return Some(format!("\"{}\"", &s[..s.find('"')?]));
    }
    let tick = rest.find('`')?;
    let value = &rest[tick + 1..];
    Some(value[..value.find('`')?].to_owned())
}

/// The single key in `table_text` whose value is written as `value`.
fn key_with_value(table_text: &str, value: &str) -> Option<String> {
    let mut found = table_text.lines().filter_map(|l| {
        let (k, v) = l.split_once('=')?;
        let v = v.split('#').next()?.trim();
        (v == value).then(|| k.trim().to_owned())
    });
    let first = found.next()?;
    found.next().is_none().then_some(first)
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
