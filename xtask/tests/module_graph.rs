//! Tidy: no import circles between the files of a crate (std only, a fraction of a second).
//!
//! Every `crates/*/src` and `xtask/src` tree is read file by file. A file is a module: its path
//! under `src` without `.rs` (`problem/check.rs` is `problem::check`, `factor/mod.rs` is
//! `factor`, `lib.rs` the crate root). Each `crate::…` and `super::…` path the file names, in a
//! `use` (braces expanded) or inline, points to the longest module that prefixes it
//! (`crate::problem::spec::ProblemSpec` → `problem::spec`; an item of a `mod.rs` → that
//! directory's module). A file's own descendants are not counted (a parent declares and
//! re-exports its children), nor is anything after the first `#[cfg(test)]` (unit tests may
//! reach anywhere) or in a `//` comment. The test fails when this graph has a cycle, naming
//! the modules of each: the shared piece belongs in a module of its own below both, so that
//! arrows only point one way.
//!
//! The check is textual (no macro expansion, no name resolution), which is enough for the
//! style of this workspace: paths are written out from `crate` or `super`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

fn repository_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives inside the repository")
        .to_path_buf()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The module a file under `src` is (`p/mod.rs` and `p.rs` are both `p`).
fn module_of(src: &Path, file: &Path) -> Module {
    let rel = file.strip_prefix(src).expect("the file is under src");
    let mut parts: Module = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let last = parts.last().cloned().unwrap_or_default();
    if matches!(last.as_str(), "mod" | "lib" | "main") {
        parts.pop();
    }
    parts
}

/// The code of a file without its `//` comments and its unit tests.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .map(|l| l.find("//").map_or(l, |at| &l[..at]))
        .collect::<Vec<_>>()
        .join("\n")
}

/// `a::{b, c::{d, e}}` as `a::b`, `a::c::d`, `a::c::e` (whitespace already removed).
fn expand(path: &str) -> Vec<String> {
    let Some(open) = path.find('{') else {
        return vec![path.to_string()];
    };
    let prefix = &path[..open];
    let body = path[open + 1..]
        .strip_suffix('}')
        .unwrap_or(&path[open + 1..]);
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0usize, 0usize);
    for (i, c) in body.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth = depth.saturating_sub(1),
            ',' if depth == 0 => {
                parts.push(&body[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&body[start..]);
    parts
        .into_iter()
        .filter(|p| !p.is_empty())
        .flat_map(|p| expand(&format!("{prefix}{p}")))
        .collect()
}

/// Every `crate::…` / `super::…` path of `code`: the `use` statements (braces expanded) and
/// the inline paths.
fn paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("use ") {
        let before = rest[..at].chars().next_back();
        rest = &rest[at + 4..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let Some(end) = rest.find(';') else { break };
        let statement: String = rest[..end].chars().filter(|c| !c.is_whitespace()).collect();
        out.extend(expand(&statement));
    }
    let text = code;
    for head in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(at) = text[from..].find(head) {
            let start = from + at;
            let before = text[..start].chars().next_back();
            from = start + head.len();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let path: String = text[start..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            let path = path.trim_end_matches(':');
            // `crate::{…}` is a use statement's group, read above.
            if path.len() > head.len() {
                out.push(path.to_string());
            }
        }
    }
    out
}

/// The module `path` (written in `module`) points to, if it is another module of the crate.
fn target(modules: &BTreeSet<Module>, module: &Module, path: &str) -> Option<Module> {
    let mut segments = path.split("::").filter(|s| !s.is_empty());
    let mut base: Module = match segments.next()? {
        "crate" => Vec::new(),
        "super" => {
            let mut base = module.clone();
            base.pop();
            base
        }
        _ => return None,
    };
    let mut rest: Vec<&str> = segments.collect();
    while rest.first() == Some(&"super") {
        base.pop();
        rest.remove(0);
    }
    let mut full = base;
    full.extend(rest.iter().map(|s| s.to_string()));
    while !full.is_empty() && !modules.contains(&full) {
        full.pop();
    }
    // A module's own descendants (and itself) are not an import between two files.
    (full.len() < module.len() || full[..module.len()] != module[..]).then_some(full)
}

/// The cycles of `graph` (its strongly connected components of more than one module).
fn cycles(graph: &BTreeMap<Module, BTreeSet<Module>>) -> Vec<Vec<Module>> {
    // Kosaraju: finishing order on the graph, then components on the reversed graph.
    fn visit(
        graph: &BTreeMap<Module, BTreeSet<Module>>,
        node: &Module,
        seen: &mut BTreeSet<Module>,
        order: &mut Vec<Module>,
    ) {
        if !seen.insert(node.clone()) {
            return;
        }
        for next in graph.get(node).into_iter().flatten() {
            visit(graph, next, seen, order);
        }
        order.push(node.clone());
    }
    let mut reversed: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (from, tos) in graph {
        for to in tos {
            reversed.entry(to.clone()).or_default().insert(from.clone());
        }
    }
    let (mut seen, mut order) = (BTreeSet::new(), Vec::new());
    for node in graph.keys() {
        visit(graph, node, &mut seen, &mut order);
    }
    let mut assigned = BTreeSet::new();
    let mut out = Vec::new();
    for node in order.iter().rev() {
        let mut component = Vec::new();
        visit(&reversed, node, &mut assigned, &mut component);
        if component.len() > 1 {
            component.sort();
            out.push(component);
        }
    }
    out
}

fn crate_graph(src: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let entries: Vec<(Module, String)> = files
        .iter()
        .map(|f| {
            let module = module_of(src, f);
            let text = std::fs::read_to_string(f).expect("a source file is readable");
            (module, code(&text))
        })
        .collect();
    let modules: BTreeSet<Module> = entries.iter().map(|(m, _)| m.clone()).collect();
    let mut graph: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (module, code) in &entries {
        let edges = graph.entry(module.clone()).or_default();
        for path in paths(code) {
            if let Some(to) = target(&modules, module, &path) {
                edges.insert(to);
            }
        }
    }
    graph
}

#[test]
fn no_crate_has_an_import_circle_between_its_files() {
    let root = repository_root();
    let mut sources: Vec<PathBuf> = std::fs::read_dir(root.join("crates"))
        .expect("crates/ exists")
        .flatten()
        .map(|e| e.path().join("src"))
        .filter(|p| p.is_dir())
        .collect();
    sources.push(root.join("xtask/src"));
    sources.sort();
    let mut offences = Vec::new();
    for src in &sources {
        for cycle in cycles(&crate_graph(src)) {
            let names: Vec<String> = cycle
                .iter()
                .map(|m| {
                    if m.is_empty() {
                        "(crate root)".to_string()
                    } else {
                        m.join("::")
                    }
                })
                .collect();
            offences.push(format!("{}: {}", src.display(), names.join(" ↔ ")));
        }
    }
    assert!(sources.len() > 5, "the crates were found: {sources:?}");
    assert!(
        offences.is_empty(),
        "import circles:\n{}",
        offences.join("\n")
    );
}

#[test]
fn the_graph_sees_a_circle_through_use_and_inline_paths() {
    let dir = std::env::temp_dir().join(format!("fwpi-module-graph-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("p")).unwrap();
    std::fs::write(src.join("lib.rs"), "mod a;\nmod p;\npub use a::A;\n").unwrap();
    std::fs::write(
        src.join("a.rs"),
        "use crate::{p::{b::B, c}};\npub struct A;\n",
    )
    .unwrap();
    std::fs::write(src.join("p/mod.rs"), "mod b;\nmod c;\npub use b::B;\n").unwrap();
    std::fs::write(src.join("p/b.rs"), "pub struct B(super::c::C);\n").unwrap();
    // c → a by an inline path; a comment and a unit test do not count.
    std::fs::write(
        src.join("p/c.rs"),
        "// use crate::p::b;\npub struct C(crate::a::A);\n#[cfg(test)]\nmod t { use super::super::b::B; }\n",
    )
    .unwrap();
    let graph = crate_graph(&src);
    let m = |s: &str| s.split("::").map(String::from).collect::<Module>();
    assert_eq!(graph[&m("a")], [m("p::b"), m("p::c")].into_iter().collect());
    assert_eq!(graph[&m("p::b")], [m("p::c")].into_iter().collect());
    assert_eq!(graph[&m("p::c")], [m("a")].into_iter().collect());
    assert_eq!(cycles(&graph), vec![vec![m("a"), m("p::b"), m("p::c")]]);
    // Breaking c → a leaves no cycle (the parent's re-export of its child is not one).
    std::fs::write(src.join("p/c.rs"), "pub struct C;\n").unwrap();
    assert!(cycles(&crate_graph(&src)).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
