//! Where a TOML error is: the key and the line a parse error is about, for
//! [`super::read_toml`]'s messages. A schema error is placed in the parsed document
//! through the toml crate's spans ([`key_in_document`]); a syntax error, which leaves no
//! document, and the few schema errors the spans do not place (serde's buffered
//! content reports the table, not the key) are placed from the text's lines
//! ([`syntax_hint`], [`key_at`]).

use std::path::Path;

use super::ConfigError;

/// A [`ConfigError::Parse`] for `err`, naming what it is about and its line.
///
/// - Text that is not TOML (a syntax error): the table header on the error's line (an
///   unclosed `[profile` is about that header, not the key above it), the key on it,
///   or the key whose multi-line value is still open there; else the line alone.
/// - TOML that does not fit the schema: the key found in the parsed document
///   ([`key_in_document`]), with the line of its value; failing that, the text's
///   lines ([`key_at`]).
pub(super) fn parse_error(path: &Path, text: &str, err: &toml::de::Error) -> ConfigError {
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
pub(super) fn line_of(text: &[u8], offset: usize) -> usize {
    text[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// What a syntax error at byte `offset` is about: `table header `[x`: ` when its line
/// is a table header (outside any open array or inline table); `key `t.k`: ` for a key
/// `k` written on the line, or whose multi-line value opened above is still open
/// there, in the table `t` of the nearest header above; `None` when the line is neither
/// (the message then names the line alone).
pub(super) fn syntax_hint(text: &str, offset: usize) -> Option<String> {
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
pub(super) fn outermost_open_bracket(text: &str) -> Option<usize> {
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
pub(super) fn key_at(text: &str, offset: usize, message: &str) -> Option<String> {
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
pub(super) fn element_at_fault(array: &str, message: &str) -> Option<String> {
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
pub(super) fn items(text: &str, open: char, close: char) -> Option<Vec<&str>> {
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
