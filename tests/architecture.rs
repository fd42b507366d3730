//! The crate's layering: no cycle among the top-level modules of `src/`.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::Path;

/// Every `.rs` file under `src`.
fn rust_files(src: &Path) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    files
}

/// The top-level module each file of `src/` belongs to, and the top-level modules its
/// text names through `crate::<module>` (uses, paths and doc links alike), outside its
/// `#[cfg(test)] mod tests` block.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for path in rust_files(src) {
        let rel = path.strip_prefix(src).unwrap();
        let first = rel.components().next().unwrap().as_os_str().to_string_lossy();
        let module = first.trim_end_matches(".rs").to_owned();
        if module == "main" || module == "lib" {
            continue;
        }
        let text = fs::read_to_string(&path).unwrap();
        let text = match text.find("#[cfg(test)]\nmod tests") {
            Some(i) => &text[..i],
            None => &text[..],
        };
        let edges = graph.entry(module.clone()).or_default();
        for (i, _) in text.match_indices("crate::") {
            let name: String = text[i + 7..]
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                .collect();
            if !name.is_empty() && name != module {
                edges.insert(name);
            }
        }
    }
    graph
}

/// A cycle in `graph`, as the path that closes it, if there is one.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_owned(), 1);
        path.push(node.to_owned());
        for next in graph.get(node).into_iter().flatten() {
            match state.get(next.as_str()) {
                Some(1) => {
                    let start = path.iter().position(|n| n == next).unwrap();
                    let mut cycle = path[start..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(next, graph, state, path) {
                        return Some(c);
                    }
                }
            }
        }
        path.pop();
        state.insert(node.to_owned(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if !state.contains_key(node.as_str()) {
            if let Some(c) = visit(node, graph, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// No top-level module of `src/` reaches, through the modules it names, back to itself:
/// the layers (types and config at the bottom; vehicle, terrain, sensors; sim;
/// estimation; platform, control, record; experiment; stress; cli) form a DAG.
#[test]
fn top_level_modules_form_no_cycle() {
    let graph = module_graph(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    assert!(graph.len() > 10, "the walk found the modules: {graph:?}");
    if let Some(cycle) = find_cycle(&graph) {
        panic!("module cycle: {}", cycle.join(" -> "));
    }
    // The leaf imports nothing; the lower layers do not reach the upper ones.
    assert!(graph["types"].is_empty(), "types imports {:?}", graph["types"]);
    for (low, high) in [
        ("control", "sim"),
        ("record", "run_loop"),
        ("vehicle", "sensors"),
        ("vehicle", "estimation"),
    ] {
        assert!(!graph[low].contains(high), "{low} imports {high}");
    }
}

/// The check itself finds a cycle when there is one.
#[test]
fn a_cycle_is_found() {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    graph.entry("a".into()).or_default().insert("b".into());
    graph.entry("b".into()).or_default().insert("c".into());
    graph.entry("c".into()).or_default().insert("a".into());
    assert_eq!(find_cycle(&graph).unwrap(), ["a", "b", "c", "a"]);
    graph.get_mut("c").unwrap().clear();
    assert!(find_cycle(&graph).is_none());
}

/// Every module of `src/` by its path (`["terrain", "opendrive"]`; the crate root is
/// `[]`), with its code outside its `#[cfg(test)] mod tests` block: comments (doc
/// comments and their links included) left out, since a link is not an import.
fn modules(src: &Path) -> BTreeMap<Vec<String>, String> {
    let mut out = BTreeMap::new();
    for path in rust_files(src) {
        let rel = path.strip_prefix(src).unwrap().with_extension("");
        let mut module: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
        if matches!(module.last().map(String::as_str), Some("mod" | "lib" | "main")) {
            module.pop();
        }
        let text = fs::read_to_string(&path).unwrap();
        let text = match text.find("#[cfg(test)]\nmod tests") {
            Some(i) => &text[..i],
            None => &text[..],
        };
        let code: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .flat_map(|l| [l, "\n"])
            .collect();
        out.entry(module).or_insert_with(String::new).push_str(&code);
    }
    out
}

/// The paths a module's text names through `crate::`, `super::` and `self::`, brace
/// groups expanded one level at a time (`super::{a, b::C}` names `super::a` and
/// `super::b::C`), resolved against the module's own path `at`.
fn named_paths(text: &str, at: &[String]) -> Vec<Vec<String>> {
    fn ident(s: &str) -> (&str, &str) {
        let end = s
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(s.len());
        (&s[..end], &s[end..])
    }
    /// The path segments after `base` in `rest` (which starts just after a `::`).
    fn expand(base: Vec<String>, rest: &str, out: &mut Vec<Vec<String>>) {
        let rest = rest.trim_start();
        if let Some(group) = rest.strip_prefix('{') {
            // Split the group at its top-level commas.
            let mut depth = 0;
            let mut start = 0;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        expand(base.clone(), &group[start..i], out);
                        return;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        expand(base.clone(), &group[start..i], out);
                        start = i + 1;
                    }
                    _ => {}
                }
            }
            return;
        }
        let (name, after) = ident(rest);
        if name.is_empty() || name == "self" {
            out.push(base);
            return;
        }
        let mut path = base;
        path.push(name.to_owned());
        match after.strip_prefix("::") {
            Some(more) => expand(path, more, out),
            None => out.push(path),
        }
    }
    let mut out = Vec::new();
    for start in ["crate::", "super::", "self::"] {
        for (i, _) in text.match_indices(start) {
            // Only a path's first segment: not the `super::` of `super::super::`, nor
            // `x::crate::`.
            let before = text[..i].chars().next_back();
            if before.is_some_and(|c| c == ':' || c.is_ascii_alphanumeric() || c == '_') {
                continue;
            }
            let mut base: Vec<String> = match start {
                "crate::" => Vec::new(),
                "self::" => at.to_vec(),
                _ => at[..at.len().saturating_sub(1)].to_vec(),
            };
            let mut rest = &text[i + start.len()..];
            while let Some(more) = rest.strip_prefix("super::") {
                base.pop();
                rest = more;
            }
            expand(base, rest, &mut out);
        }
    }
    out
}

/// For each folder of `src/` (each module with children), the graph of its children:
/// child `a` -> child `b` when something in `a` (or below it) names something in `b`
/// (or below it).
fn folder_graphs(src: &Path) -> BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> {
    let modules = modules(src);
    let known: BTreeSet<&Vec<String>> = modules.keys().collect();
    let mut graphs: BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for (at, text) in &modules {
        for path in named_paths(text, at) {
            // The module the path names: its longest prefix that is a module.
            let target = (0..=path.len())
                .rev()
                .map(|n| path[..n].to_vec())
                .find(|p| known.contains(p))
                .unwrap_or_default();
            // The deepest folder holding both, and the child of it each lies in.
            let common = at.iter().zip(&target).take_while(|(a, b)| a == b).count();
            if common >= at.len() || common >= target.len() {
                continue; // one is inside the other: a parent and its child
            }
            let folder = at[..common].to_vec();
            if folder.is_empty() {
                continue; // the top level: `top_level_modules_form_no_cycle`
            }
            graphs
                .entry(folder)
                .or_default()
                .entry(at[common].clone())
                .or_default()
                .insert(target[common].clone());
        }
    }
    graphs
}

/// Inside every folder of `src/` the files and sub-folders name one another without a
/// circle: within `sim/`, `terrain/`, `control/`, `stress/` and the rest, each module
/// of the folder depends on those below it only (a parent's `mod.rs` may name its
/// children and they it: that is the folder's front, not a circle among siblings).
#[test]
fn no_folder_has_an_import_circle() {
    let graphs = folder_graphs(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    assert!(
        graphs.contains_key(&vec!["sim".to_owned()]) && graphs.contains_key(&vec!["control".to_owned()]),
        "the walk found the folders: {:?}",
        graphs.keys().collect::<Vec<_>>()
    );
    let circles: Vec<String> = graphs
        .iter()
        .filter_map(|(folder, graph)| {
            find_cycle(graph).map(|c| format!("src/{}/: {}", folder.join("/"), c.join(" -> ")))
        })
        .collect();
    assert!(circles.is_empty(), "import circles:\n{}", circles.join("\n"));
}

/// The folder check resolves `super::`, `self::`, `crate::` and brace groups, and sees
/// a circle between two siblings.
#[test]
fn the_folder_check_resolves_paths() {
    let at = |p: &str| p.split('/').map(str::to_owned).collect::<Vec<_>>();
    let paths = named_paths(
        "use super::{a, b::{C, d::E}};\nuse crate::x::y;\nlet z = self::w::f();\nsuper::super::q::R",
        &at("m/n/o"),
    );
    let shown: Vec<String> = paths.iter().map(|p| p.join("::")).collect();
    assert_eq!(
        shown,
        [
            "x::y",
            "m::n::a",
            "m::n::b::C",
            "m::n::b::d::E",
            "m::q::R",
            "m::n::o::w::f"
        ],
        "{shown:?}"
    );
}
