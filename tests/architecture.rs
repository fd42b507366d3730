//! The crate's layering: no cycle among the top-level modules of `src/`, nor among the
//! files of any folder of `src/terrain/`.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::Path;

/// The top-level module each file of `src/` belongs to, and the top-level modules its
/// text names through `crate::<module>` (uses, paths and doc links alike), outside its
/// `#[cfg(test)] mod tests` block.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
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

/// The text of `path` before its `#[cfg(test)] mod tests` block.
fn without_tests(path: &Path) -> String {
    let text = fs::read_to_string(path).unwrap();
    match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => text[..i].to_owned(),
        None => text,
    }
}

/// The identifiers a path names right after each `prefix` in `text`: `prefix::NAME`, or
/// each item's first name in a `prefix::{A, b::C}` list.
fn names_after(text: &str, prefix: &str) -> BTreeSet<String> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut names = BTreeSet::new();
    for (i, _) in text.match_indices(prefix) {
        let rest = &text[i + prefix.len()..];
        if let Some(list) = rest.strip_prefix('{') {
            let (mut depth, mut start) = (0, true);
            for (k, c) in list.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start = true,
                    c if c.is_whitespace() => {}
                    _ if start && depth == 0 => {
                        names.insert(ident(&list[k..]));
                        start = false;
                    }
                    _ => {}
                }
            }
        } else {
            names.insert(ident(rest));
        }
    }
    names
}

/// The modules of folder `dir` (of `src/`, at module path `crate::<module_path>`) and
/// the siblings each names outside its tests block (uses, paths and doc links alike):
/// `super::NAME` from its own file, `super::super::NAME` from a file of its folder of
/// submodules, `crate::<module_path>::NAME` from any. The folder's `mod.rs` is left
/// out (it declares them all).
fn folder_graph(dir: &Path, module_path: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut files: BTreeMap<String, Vec<(std::path::PathBuf, &str)>> = BTreeMap::new();
    for entry in fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            for inner in fs::read_dir(&path).unwrap().flatten() {
                if inner.path().extension().is_some_and(|e| e == "rs") {
                    files
                        .entry(name.clone())
                        .or_default()
                        .push((inner.path(), "super::super::"));
                }
            }
        } else if path.extension().is_some_and(|e| e == "rs") && name != "mod" {
            files.entry(name).or_default().push((path, "super::"));
        }
    }
    let modules: BTreeSet<String> = files.keys().cloned().collect();
    let absolute = format!("crate::{module_path}::");
    let mut graph = BTreeMap::new();
    for (module, paths) in &files {
        let mut named = BTreeSet::new();
        for (path, relative) in paths {
            let text = without_tests(path);
            named.extend(names_after(&text, relative));
            named.extend(names_after(&text, &absolute));
        }
        named.retain(|n| n != module && modules.contains(n));
        graph.insert(module.clone(), named);
    }
    graph
}

/// No file of `src/terrain/` or of a folder in it reaches, through the sibling files it
/// names, back to itself (the shared limits are a leaf, `limits`, that names none).
#[test]
fn terrain_folders_form_no_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut folders = vec![("terrain".to_owned(), src.join("terrain"))];
    for entry in fs::read_dir(src.join("terrain")).unwrap().flatten() {
        if entry.path().is_dir() {
            let name = entry.file_name().to_string_lossy().into_owned();
            folders.push((format!("terrain::{name}"), entry.path()));
        }
    }
    for (module_path, dir) in &folders {
        let graph = folder_graph(dir, module_path);
        if let Some(cycle) = find_cycle(&graph) {
            panic!("{module_path}: file cycle: {}", cycle.join(" -> "));
        }
    }
    let terrain = folder_graph(&src.join("terrain"), "terrain");
    assert!(
        terrain["file"].contains("survey"),
        "the walk found the edges: {terrain:?}"
    );
    assert!(terrain["limits"].is_empty(), "limits names {:?}", terrain["limits"]);
}

/// The sibling names are found in a path, a `use` list and a nested list.
#[test]
fn sibling_names_are_found() {
    let text = "use super::{a, b::{C, D}, e};\nfn f() { super::g::h(); }";
    let names: Vec<String> = names_after(text, "super::").into_iter().collect();
    assert_eq!(names, ["a", "b", "e", "g"]);
}
