//! The layout rules of `src/` (DEVELOPERS.md, issue 9), checked on the source text:
//! - no import cycle between the top-level modules, nor between the sibling modules of
//!   any folder (a parent and its own children may refer to each other);
//! - the experiments do not import each other;
//! - the input layer (`scenario`) imports from `experiments` only the `config` types,
//!   and neither it nor `description` imports an algorithm;
//! - no file over 800 lines but the design table `palletizer.rs`, and no function over
//!   120 lines.
//!
//! References are read from `crate::` and `super::` paths in code (comments and doc
//! links do not count), so a rule broken through a path this parser does not see
//! (a glob import re-exported under another name) is not caught.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A source file's module path (`src/a/b.rs` and `src/a/b/mod.rs` -> ["a", "b"]).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
        parts.pop();
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without comments (line comments and doc comments).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every `crate::a::b` or `super::...::a` path in `code`, resolved to absolute segments.
fn references(code: &str, here: &[String], is_mod_file: bool) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let bytes: Vec<char> = code.chars().collect();
    let text: String = bytes.iter().collect();
    for start in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = text[from..].find(start).map(|i| i + from) {
            from = i + start.len();
            if i > 0 && ident(bytes[i - 1]) {
                continue;
            }
            let mut segs: Vec<String> = Vec::new();
            let mut rest = &text[i..];
            let mut base: Vec<String> = if start == "crate::" {
                rest = &rest["crate::".len()..];
                Vec::new()
            } else {
                // `super` of a mod.rs / lib.rs file is the folder's parent
                let mut b = here.to_vec();
                if !is_mod_file || !b.is_empty() {
                    b.pop();
                }
                rest = &rest["super::".len()..];
                while let Some(r) = rest.strip_prefix("super::") {
                    b.pop();
                    rest = r;
                }
                b
            };
            loop {
                let n = rest.chars().take_while(|c| ident(*c)).count();
                if n == 0 {
                    break;
                }
                segs.push(rest[..n].to_string());
                match rest[n..].strip_prefix("::") {
                    Some(r) => rest = r,
                    None => break,
                }
            }
            base.extend(segs);
            out.push(base);
        }
    }
    out
}

struct Tree {
    /// Module path of every file.
    modules: BTreeSet<Vec<String>>,
    /// (file module, referenced module path) pairs, references cut to a known module.
    refs: Vec<(Vec<String>, Vec<String>)>,
}

fn tree() -> Tree {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.retain(|f| !f.starts_with(src.join("bin")));
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_path(&src, f)).collect();
    let mut refs = Vec::new();
    for f in &files {
        let here = module_path(&src, f);
        let is_mod = matches!(f.file_stem().and_then(|s| s.to_str()), Some("mod" | "lib"));
        let text = std::fs::read_to_string(f).unwrap();
        for mut r in references(&code(&text), &here, is_mod) {
            while !r.is_empty() && !modules.contains(&r) {
                r.pop();
            }
            if !r.is_empty() {
                refs.push((here.clone(), r));
            }
        }
    }
    Tree { modules, refs }
}

/// Edges between siblings: for a reference from `a` to `b`, the two children of their
/// deepest common ancestor that they descend from (none when one contains the other).
fn sibling_edges(t: &Tree) -> BTreeMap<Vec<String>, BTreeSet<(String, String)>> {
    let mut edges: BTreeMap<Vec<String>, BTreeSet<(String, String)>> = BTreeMap::new();
    for (a, b) in &t.refs {
        let common = a.iter().zip(b).take_while(|(x, y)| x == y).count();
        if common == a.len() || common == b.len() {
            continue;
        }
        edges
            .entry(a[..common].to_vec())
            .or_default()
            .insert((a[common].clone(), b[common].clone()));
    }
    edges
}

fn find_cycle(edges: &BTreeSet<(String, String)>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeSet<(String, String)>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = stack.iter().position(|s| s == n) {
            let mut c = stack[i..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        stack.push(n.to_string());
        for (_, b) in edges.iter().filter(|(a, _)| a == n) {
            if let Some(c) = visit(b, edges, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for (a, _) in edges {
        if let Some(c) = visit(a, edges, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_parser_sees_references() {
    // guard against a parser that finds nothing (every other rule would then pass)
    let t = tree();
    assert!(t.modules.len() > 20, "{} modules", t.modules.len());
    let top = |s: &str| vec![s.to_string()];
    assert!(
        t.refs
            .iter()
            .any(|(a, b)| a[0] == "experiments" && b[0] == "virtual_prototype"),
        "the experiments play trajectories through the prototype"
    );
    assert!(
        t.refs
            .iter()
            .any(|(a, b)| a == &top("scenario") && b[0] == "experiments")
    );
}

#[test]
fn no_import_cycles_between_modules() {
    let t = tree();
    for (parent, e) in sibling_edges(&t) {
        if let Some(c) = find_cycle(&e) {
            panic!(
                "import cycle under crate::{}: {}",
                parent.join("::"),
                c.join(" -> ")
            );
        }
    }
}

#[test]
fn experiments_do_not_import_each_other() {
    let t = tree();
    let exp = ["torque_validation", "energy_comparison", "pick_point"];
    for (a, b) in &t.refs {
        if a.len() >= 2 && b.len() >= 2 && a[0] == "experiments" && b[0] == "experiments" {
            let (x, y) = (a[1].as_str(), b[1].as_str());
            assert!(
                !(exp.contains(&x) && exp.contains(&y) && x != y),
                "experiments::{x} imports experiments::{y}"
            );
        }
    }
}

#[test]
fn the_input_layer_imports_no_algorithm() {
    let t = tree();
    let algorithms = [
        "dynamics",
        "rdm",
        "paper_model",
        "reduced_model",
        "rigid_core",
        "kinematics",
        "virtual_prototype",
        "energy_optimal",
        "rfcdm",
    ];
    for (a, b) in &t.refs {
        if a[0] == "scenario" || a[0] == "description" {
            assert!(
                !algorithms.contains(&b[0].as_str()),
                "crate::{} imports crate::{}",
                a.join("::"),
                b.join("::")
            );
        }
        if a[0] == "scenario" && b[0] == "experiments" {
            assert!(
                b.len() == 2 && b[1] == "config" || b.len() == 3 && b[2] == "config",
                "crate::{} imports crate::{}: only config types",
                a.join("::"),
                b.join("::")
            );
        }
    }
}

#[test]
fn files_and_functions_are_short() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut long = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let name = f.strip_prefix(&src).unwrap().display().to_string();
        if name == "palletizer.rs" {
            continue; // the design table (Table 1 and the stated design choices)
        }
        if lines.len() > 800 {
            long.push(format!("{name}: {} lines", lines.len()));
        }
        // rustfmt puts a function's closing brace at the indentation of its `fn` line
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let is_fn = ["fn ", "pub fn ", "pub(crate) fn ", "pub(super) fn "]
                .iter()
                .any(|p| t.starts_with(p));
            if !is_fn || t.ends_with(';') {
                continue;
            }
            let indent = &l[..l.len() - t.len()];
            let close = format!("{indent}}}");
            if let Some(n) = lines[i + 1..].iter().position(|x| *x == close) {
                if n + 2 > 120 {
                    long.push(format!("{name}:{}: a function of {} lines", i + 1, n + 2));
                }
            }
        }
    }
    assert!(long.is_empty(), "too long:\n{}", long.join("\n"));
}
