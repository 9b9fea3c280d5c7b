//! The shape of the code stays as docs/runtime.md's "Code layout" says:
//! no function of the workspace's crates longer than [`LONGEST_FUNCTION`]
//! lines (the test suites under `tests/tests` left out: their tables of
//! cases are data), and no import circle among the modules of any crate
//! of the workspace (each member the root `Cargo.toml` lists).
//!
//! Both checks read the sources as rustfmt writes them: a function runs
//! from its `fn` line to the first line after it that is its indentation
//! and `}`; a module's imports are the paths it names (`crate::a::b`,
//! `super::b`, a child `b::` it declares), test modules (`#[cfg(test)]`
//! to the end of the file, where this code base keeps them) and comments
//! left out.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The longest a function may be, in lines from its `fn` line to its
/// closing brace.
const LONGEST_FUNCTION: usize = 120;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The workspace's members, as the root `Cargo.toml` lists them.
fn members() -> Vec<String> {
    let text = std::fs::read_to_string(repo().join("Cargo.toml")).unwrap();
    let start = text.find("members = [").expect("the workspace lists its members") + "members = [".len();
    let list = &text[start..start + text[start..].find(']').unwrap()];
    let members: Vec<String> =
        list.split(',').map(|m| m.trim().trim_matches('"').to_string()).filter(|m| !m.is_empty()).collect();
    assert!(members.len() >= 5 && members.iter().all(|m| repo().join(m).join("Cargo.toml").is_file()), "{members:?}");
    members
}

/// Every `.rs` file under `dir`, sorted.
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                todo.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The name of the function a line starts, and its indentation.
fn function_start(line: &str) -> Option<(usize, String)> {
    let indent = line.len() - line.trim_start().len();
    let mut words = line.split_whitespace();
    while let Some(w) = words.next() {
        match w {
            "fn" => {
                let name = words.next()?;
                let name: String = name.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                return (!line.trim_end().ends_with(';')).then_some((indent, name));
            }
            w if w == "pub"
                || w.starts_with("pub(")
                || ["const", "async", "unsafe", "extern", "\"C\""].contains(&w) => {}
            _ => return None,
        }
    }
    None
}

/// Every function of `text` longer than `limit` lines: (name, first line, lines).
fn long_functions(text: &str, limit: usize) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let Some((indent, name)) = function_start(line) else { continue };
        if line.trim_end().ends_with('}') {
            continue;
        }
        let close = format!("{}}}", " ".repeat(indent));
        if let Some(end) = lines[i..].iter().position(|l| *l == close)
            && end + 1 > limit
        {
            out.push((name, i + 1, end + 1));
        }
    }
    out
}

#[test]
fn no_function_is_longer_than_the_limit() {
    let mut long = Vec::new();
    let suites = repo().join("tests").join("tests");
    for krate in members() {
        for file in sources(&repo().join(krate)).into_iter().filter(|f| !f.starts_with(&suites)) {
            let text = std::fs::read_to_string(&file).unwrap();
            for (name, line, n) in long_functions(&text, LONGEST_FUNCTION) {
                long.push(format!("{}:{line} {name}: {n} lines", file.strip_prefix(repo()).unwrap().display()));
            }
        }
    }
    assert!(long.is_empty(), "functions longer than {LONGEST_FUNCTION} lines:\n{}", long.join("\n"));
}

#[test]
fn the_length_check_measures_functions() {
    let text = "fn short() {\n    1\n}\n\npub(crate) fn long(\n    a: u8,\n) -> u8 {\n    a\n        + 1\n}\n";
    assert_eq!(long_functions(text, 3), vec![("long".to_string(), 5, 6)]);
    assert!(long_functions(text, 6).is_empty());
}

/// The module a source file is, as a path below its crate's root
/// (`report::summary`); `None` for the root itself.
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    if parts == ["lib"] || parts == ["main"] || parts.first().is_some_and(|p| p == "bin") {
        return None;
    }
    Some(parts.join("::"))
}

/// The code of `text`: without its comments and its test module.
fn code_of(text: &str) -> String {
    let code = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    code.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

/// The paths a module's code names: every `crate::a::b`, `super::b` and
/// `child::b`, each with the `{a, b::c}` groups spelt out.
fn named_paths(module: &str, text: &str, children: &BTreeSet<String>) -> Vec<Vec<String>> {
    let parent: Vec<&str> = module.rsplit_once("::").map_or(vec![], |(p, _)| p.split("::").collect());
    let here: Vec<&str> = module.split("::").collect();
    let mut out = Vec::new();
    let words = |from: &str| -> Vec<String> {
        from.split("::").map(|w| w.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect()).collect()
    };
    let bytes = text.as_bytes();
    for (i, _) in text.match_indices("::") {
        let start = text[..i].rfind(|c: char| !(c.is_alphanumeric() || c == '_')).map_or(0, |s| s + 1);
        if start > 0 && (bytes[start - 1] == b':' || bytes[start - 1] == b'.') {
            continue;
        }
        let head = &text[start..i];
        let base: Vec<String> = match head {
            "crate" => vec![],
            "super" => parent.iter().map(|s| s.to_string()).collect(),
            "self" => here.iter().map(|s| s.to_string()).collect(),
            h if children.contains(h) => here.iter().map(|s| s.to_string()).chain([h.to_string()]).collect(),
            _ => continue,
        };
        let rest = &text[i + 2..];
        let groups: Vec<String> = if let Some(inner) = rest.strip_prefix('{') {
            let end = inner.find('}').unwrap_or(inner.len());
            inner[..end].split(',').map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect()
        } else {
            let end = rest.find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':')).unwrap_or(rest.len());
            vec![rest[..end].to_string()]
        };
        for g in groups {
            out.push(base.iter().cloned().chain(words(&g)).filter(|w| !w.is_empty()).collect());
        }
    }
    out
}

/// The import graph of the crate whose sources are in `src`: each module
/// with the modules it names (its own ancestors and descendants by
/// declaration left out).
fn import_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let files: Vec<(String, String)> = sources(src)
        .into_iter()
        .filter_map(|f| Some((module_of(src, &f)?, std::fs::read_to_string(&f).unwrap())))
        .collect();
    let modules: BTreeSet<String> = files.iter().map(|(m, _)| m.clone()).collect();
    let mut graph = BTreeMap::new();
    for (module, text) in &files {
        let children: BTreeSet<String> = modules
            .iter()
            .filter_map(|m| m.strip_prefix(&format!("{module}::")).filter(|c| !c.contains("::")).map(String::from))
            .collect();
        let mut deps = BTreeSet::new();
        for path in named_paths(module, &code_of(text), &children) {
            // The deepest module the path reaches.
            let target = (1..=path.len()).rev().map(|n| path[..n].join("::")).find(|m| modules.contains(m));
            if let Some(t) = target.filter(|t| t != module) {
                deps.insert(t);
            }
        }
        graph.insert(module.clone(), deps);
    }
    graph
}

/// A circle of `graph`, if it has one.
fn circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == m) {
            return Some(path[i..].iter().cloned().chain([m.to_string()]).collect());
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for d in graph.get(m).into_iter().flatten() {
            if let Some(c) = visit(d, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph.keys().find_map(|m| visit(m, graph, &mut Vec::new(), &mut done))
}

#[test]
fn the_modules_of_every_crate_import_in_one_direction() {
    let mut checked = BTreeMap::new();
    for krate in members() {
        let src = repo().join(&krate).join("src");
        if !src.is_dir() {
            continue;
        }
        let graph = import_graph(&src);
        if let Some(c) = circle(&graph) {
            panic!("{krate}/src has an import circle: {}", c.join(" -> "));
        }
        checked.insert(krate, graph.len());
    }
    for krate in ["core", "arena", "robot-agent", "monitor", "runner", "bench", "fleet"] {
        assert!(checked.get(krate).is_some_and(|&n| n > 5), "{krate}: too few modules found: {checked:?}");
    }
}

#[test]
fn the_circle_check_finds_a_circle() {
    let text = |deps: &[&str]| -> BTreeSet<String> { deps.iter().map(|d| d.to_string()).collect() };
    let mut graph = BTreeMap::from([
        ("a".to_string(), text(&["b"])),
        ("b".to_string(), text(&["c"])),
        ("c".to_string(), text(&[])),
    ]);
    assert_eq!(circle(&graph), None);
    graph.insert("c".to_string(), text(&["a"]));
    assert_eq!(circle(&graph).unwrap(), ["a", "b", "c", "a"]);
    let children = BTreeSet::from(["table".to_string()]);
    let paths = named_paths("bench", "use crate::{sim::Sim, launch};\nuse super::x;\ntable::text()", &children);
    assert_eq!(
        paths,
        vec![
            vec!["sim".to_string(), "Sim".to_string()],
            vec!["launch".to_string()],
            vec!["x".to_string()],
            vec!["bench".to_string(), "table".to_string(), "text".to_string()],
        ]
    );
}

/// Every process of a fleet writes to one stderr, and `eprintln!` writes a
/// line in pieces that another process's line can cut (a CI run read
/// "monitor: … sent a world staterobot-agent 0: …"): the product's code
/// writes its lines with `fleet_core::say!`, in one piece.
#[test]
fn every_line_on_stderr_is_written_in_one_piece() {
    let suites = repo().join("tests").join("tests");
    let mut found = Vec::new();
    for krate in members() {
        for file in sources(&repo().join(krate)).into_iter().filter(|f| !f.starts_with(&suites)) {
            let code = code_of(&std::fs::read_to_string(&file).unwrap());
            for (n, line) in
                code.lines().enumerate().filter(|(_, l)| l.contains("eprintln!(") || l.contains("eprint!("))
            {
                found.push(format!("{}: {}: {}", file.strip_prefix(repo()).unwrap().display(), n + 1, line.trim()));
            }
        }
    }
    assert!(found.is_empty(), "lines written in pieces (use fleet_core::say!):\n{}", found.join("\n"));
}
