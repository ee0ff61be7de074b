//! The league's modules import each other in one direction only, and the state (`core`) imports
//! none of the RPC edge.
//!
//! Reads `league/src/*.rs`: every `crate::NAME` outside comments is an edge from the file's
//! module to `NAME`. The graph must have no cycle.

use std::collections::{BTreeMap, BTreeSet};

/// The modules of the gRPC edge, which the league's state must not import.
const EDGE: [&str; 5] = ["service", "server", "workers", "learners", "gate"];

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let dir = manifest_dir().join("src");
    let mut g = BTreeMap::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_str().unwrap().to_string();
        if path.extension().is_none_or(|e| e != "rs") || name == "lib" {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let mut deps = BTreeSet::new();
        for line in text.lines() {
            let code = line.split("//").next().unwrap_or("");
            for (i, _) in code.match_indices("crate::") {
                let rest = &code[i + "crate::".len()..];
                let dep: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if !dep.is_empty() && dep != name {
                    deps.insert(dep);
                }
            }
            // `use crate::{a, b::C}` groups.
            if let Some(group) = code.trim_start().strip_prefix("use crate::{") {
                for part in group.split([',', '}']) {
                    let dep = part.trim().split("::").next().unwrap_or("").to_string();
                    if !dep.is_empty() && dep != name {
                        deps.insert(dep);
                    }
                }
            }
        }
        g.insert(name, deps);
    }
    g
}

/// A cycle through `at`, if the graph has one reachable from it.
fn cycle(
    g: &BTreeMap<String, BTreeSet<String>>,
    at: &str,
    path: &mut Vec<String>,
    done: &mut BTreeSet<String>,
) -> Option<Vec<String>> {
    if let Some(k) = path.iter().position(|m| m == at) {
        let mut c = path[k..].to_vec();
        c.push(at.to_string());
        return Some(c);
    }
    if done.contains(at) {
        return None;
    }
    path.push(at.to_string());
    for d in g.get(at).into_iter().flatten() {
        if let Some(c) = cycle(g, d, path, done) {
            return Some(c);
        }
    }
    path.pop();
    done.insert(at.to_string());
    None
}

#[test]
fn the_modules_import_each_other_one_way() {
    let g = graph();
    assert!(g.contains_key("core") && g.contains_key("service"), "{g:?}");
    let mut done = BTreeSet::new();
    for m in g.keys() {
        if let Some(c) = cycle(&g, m, &mut Vec::new(), &mut done) {
            panic!("import cycle: {}", c.join(" -> "));
        }
    }
    let core = &g["core"];
    for edge in EDGE {
        assert!(!core.contains(edge), "core imports {edge}: {core:?}");
    }
}

#[test]
fn the_cycle_check_finds_a_cycle() {
    let mut g = BTreeMap::new();
    for (a, b) in [("a", "b"), ("b", "c"), ("c", "a")] {
        g.entry(a.to_string())
            .or_insert_with(BTreeSet::new)
            .insert(b.to_string());
    }
    let c = cycle(&g, "a", &mut Vec::new(), &mut BTreeSet::new()).unwrap();
    assert_eq!(c, ["a", "b", "c", "a"]);
}

/// This package's folder: where `cargo test` runs the test from (its `CARGO_MANIFEST_DIR` at run
/// time), else where it was compiled (a test binary can outlive a moved checkout).
fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
}
