//! docs/ARCHITECTURE.md's recipes kept true: a feedback-use rule lives in
//! its two files, one line of the rules' table and its parameters' lines,
//! and nowhere else in the code; no two modules of `src/` import each
//! other, directly or through others; and its module table is the tree.

use hfsweep::model::rules::NAMES;
use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Every file under `dir` ending in one of `exts`.
fn files(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files(&path, exts, out);
        } else if exts
            .iter()
            .any(|e| path.extension().is_some_and(|x| x == *e))
        {
            out.push(path);
        }
    }
}

/// A file's code: a Rust file without its unit tests (which may use any
/// rule as an example of a `feedback_model` value).
fn code(path: &Path) -> String {
    let text = fs::read_to_string(path).unwrap();
    let tests = ["#[cfg(test)]", "#[cfg(all(test"]
        .iter()
        .filter_map(|m| text.find(m))
        .min();
    match tests {
        Some(i) if path.extension().is_some_and(|e| e == "rs") => text[..i].to_string(),
        _ => text,
    }
}

/// Whether `text` has `word` starting a word (followed by anything but a
/// letter or digit, or by `_`: `coach`, `coach_lambda`, `COACH`).
fn names(text: &str, word: &str) -> bool {
    let (text, word) = (text.to_ascii_lowercase(), word.to_ascii_lowercase());
    text.match_indices(&word).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + word.len()..].chars().next();
        !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
            && !after.is_some_and(|c| c.is_ascii_alphanumeric())
    })
}

/// Whether `text` refers to the code of rule `name` in any of the forms
/// the code gives it: its module, its type, its WGSL functions and
/// constants, its `feedback_model` value.
fn refers_to_code(text: &str, name: &str) -> bool {
    let ty = name[..1].to_uppercase() + &name[1..];
    let upper = name.to_uppercase();
    [
        format!("rules::{name}"),
        format!("{name}_of("),
        format!("\"{name}\""),
        format!("RULE_{upper}"),
        format!("{upper}_"),
    ]
    .iter()
    .any(|form| text.contains(form.as_str()))
        || text.match_indices(&ty).any(|(i, _)| {
            let after = text[i + ty.len()..].chars().next();
            let before = text[..i].chars().next_back();
            !after.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
                && !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}

#[test]
fn a_rule_lives_in_its_own_files_and_the_table() {
    let mut all = Vec::new();
    files(Path::new("src"), &["rs"], &mut all);
    files(Path::new("shaders"), &["wgsl"], &mut all);
    // Where any rule may be named: the table and the parameters' table.
    let shared = ["src/model/rules/mod.rs", "src/model/params.rs"];
    let mut strays = Vec::new();
    for &name in NAMES {
        let own = [
            format!("src/model/rules/{name}.rs"),
            format!("shaders/rules/{name}.wgsl"),
        ];
        for file in &own {
            assert!(Path::new(file).exists(), "rule {name} lacks {file}");
        }
        for path in &all {
            let shown = path.to_string_lossy().replace('\\', "/");
            if own.contains(&shown) || shared.contains(&shown.as_str()) {
                continue;
            }
            let text = code(path);
            // `reward` is also the model's word for r_{t+1}: for it only the
            // code's forms count; every other rule's name counts in any form.
            let found = refers_to_code(&text, name) || (name != "reward" && names(&text, name));
            if found {
                strays.push(format!("{shown} names rule {name}"));
            }
        }
    }
    assert!(strays.is_empty(), "{}", strays.join("\n"));
}

/// The paths a `use` or a path expression names from the start of `text`:
/// `a::b` gives `a::b`; `a::{b, c::{d, e}}` gives `a::b`, `a::c::d`, `a::c::e`.
fn paths(text: &str) -> Vec<String> {
    let head: String = text
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == ':')
        .collect();
    let rest = &text[head.len()..];
    if !(head.is_empty() || head.ends_with("::")) || !rest.starts_with('{') {
        return vec![head];
    }
    // The brace group's items, split at its top-level commas.
    let (mut depth, mut items, mut start) = (0, Vec::new(), 1);
    for (i, c) in rest.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    items.push(&rest[start..i]);
                    break;
                }
            }
            ',' if depth == 1 => {
                items.push(&rest[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items
        .iter()
        .flat_map(|item| paths(item.trim()))
        .map(|p| format!("{head}{p}"))
        .collect()
}

/// The modules each module of `src/` imports (`crate::a::b` counts as
/// `a::b` and every module above it that is a file or directory).
fn imports() -> BTreeMap<String, BTreeSet<String>> {
    let mut all = Vec::new();
    files(Path::new("src"), &["rs"], &mut all);
    let module_of = |path: &Path| -> String {
        let rel = path.strip_prefix("src").unwrap().with_extension("");
        let parts: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().to_string())
            .filter(|c| c != "mod")
            .collect();
        parts.join("::")
    };
    let known: BTreeSet<String> = all.iter().map(|p| module_of(p)).collect();
    let mut graph = BTreeMap::new();
    for path in &all {
        let me = module_of(path);
        if me == "main" || me == "lib" || me.starts_with("cli") {
            continue;
        }
        let text = code(path);
        let mut uses = BTreeSet::new();
        // `super::` is the module above this one, `self::` this one.
        let above = me.rsplit_once("::").map_or("", |(a, _)| a).to_string();
        for (prefix, base) in [
            ("crate::", String::new()),
            ("super::", above),
            ("self::", me.clone()),
        ] {
            for (i, _) in text.match_indices(prefix) {
                if prefix != "crate::" && text[..i].ends_with("::") {
                    continue;
                }
                for rest in paths(&text[i + prefix.len()..]) {
                    let rest = if base.is_empty() {
                        rest
                    } else {
                        format!("{base}::{rest}")
                    };
                    // The longest known module the path starts with.
                    let segments: Vec<&str> = rest.split("::").filter(|s| !s.is_empty()).collect();
                    let target = (1..=segments.len())
                        .rev()
                        .map(|n| segments[..n].join("::"))
                        .find(|m| known.contains(m));
                    if let Some(t) = target {
                        uses.insert(t);
                    }
                }
            }
        }
        graph.insert(me, uses);
    }
    graph
}

/// The edge between the two siblings under the deepest module two modules
/// share (`analysis::stats` → `analysis::summary`, `backend` → `output`), or
/// none when one is inside the other.
fn siblings(from: &str, to: &str) -> Option<(String, String)> {
    let (f, t): (Vec<&str>, Vec<&str>) = (from.split("::").collect(), to.split("::").collect());
    let shared = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    (shared < f.len() && shared < t.len())
        .then(|| (f[..=shared].join("::"), t[..=shared].join("::")))
}

/// The cycles in `edges`, one through each module on any, as the paths that
/// close them.
fn cycles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    edges
        .keys()
        .filter_map(|start| cycle_from(edges, start))
        .collect()
}

/// A cycle through `start`, as the path that closes it.
fn cycle_from(edges: &BTreeMap<String, BTreeSet<String>>, start: &String) -> Option<Vec<String>> {
    {
        let mut seen = BTreeSet::new();
        let mut stack = vec![vec![start.clone()]];
        while let Some(path) = stack.pop() {
            for next in edges.get(path.last().unwrap()).into_iter().flatten() {
                let mut p = path.clone();
                p.push(next.clone());
                if next == start {
                    return Some(p);
                }
                if seen.insert(next.clone()) {
                    stack.push(p);
                }
            }
        }
    }
    None
}

/// The one edge allowed to close a circle: the parameters' table takes the
/// values of `feedback_model` from the rules' table, whose rules read their
/// parameters. Each table stays one place to edit.
const ALLOWED: (&str, &str) = ("model::params", "model::rules");

#[test]
fn no_two_modules_import_each_other() {
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, tos) in imports() {
        for to in tos {
            if let Some((a, b)) = siblings(&from, &to) {
                if (a.as_str(), b.as_str()) != ALLOWED {
                    edges.entry(a).or_default().insert(b);
                }
            }
        }
    }
    let found: Vec<String> = cycles(&edges).iter().map(|p| p.join(" → ")).collect();
    assert!(
        found.is_empty(),
        "modules import each other:\n{}",
        found.join("\n")
    );
    // The check itself: a made-up circle is found.
    let mut circle = edges.clone();
    circle.entry("x".into()).or_default().insert("y".into());
    circle.entry("y".into()).or_default().insert("x".into());
    assert!(!cycles(&circle).is_empty());
}

/// `output` is storage alone: it imports no backend and nothing that reads
/// what it stores (analysis, figures, the report), so that those depend on
/// it and never the other way.
#[test]
fn storage_imports_no_backend_and_no_analysis() {
    let readers = ["backend", "analysis", "plot", "report", "answers", "run"];
    let wrong: Vec<String> = imports()
        .iter()
        .filter(|(from, _)| *from == "output" || from.starts_with("output::"))
        .flat_map(|(from, to)| {
            to.iter()
                .filter(|t| {
                    readers
                        .iter()
                        .any(|r| *t == r || t.starts_with(&format!("{r}::")))
                })
                .map(move |t| format!("{from} imports {t}"))
        })
        .collect();
    assert!(wrong.is_empty(), "{wrong:?}");
}

/// No test waits a fixed time for a run to reach a state, which a faster or
/// busier machine than its author's reaches at another moment: tests wait
/// for what they must see (`common::wait_until`, `Stderr::wait_for`) or
/// hold the run at a point (`common::hold`). Only tests/common sleeps, in
/// those waits and in the kills at random moments.
#[test]
fn no_test_sleeps_for_a_state() {
    let mut found = Vec::new();
    files(Path::new("tests"), &["rs"], &mut found);
    files(Path::new("python/tests"), &["py"], &mut found);
    files(Path::new("src"), &["rs"], &mut found);
    let sleeps: Vec<String> = found
        .iter()
        .filter(|p| !p.starts_with("tests/common") && !p.ends_with("tests/architecture.rs"))
        .filter(|p| {
            let text = fs::read_to_string(p).unwrap();
            // A unit test's sleep in src/ counts; the code's own waits do not.
            let text = match p.starts_with("src") {
                true => text
                    .find("#[cfg(test)]")
                    .map_or("", |i| &text[i..])
                    .to_string(),
                false => text,
            };
            text.contains("sleep(")
        })
        .map(|p| p.display().to_string())
        .collect();
    assert!(sleeps.is_empty(), "tests that sleep: {sleeps:?}");
}

/// The kernels' bindings are declared once, in src/backend/gpu/bindings.rs,
/// and generated into each module: no shader writes its own.
#[test]
fn no_shader_writes_a_binding() {
    let mut found = Vec::new();
    files(Path::new("shaders"), &["wgsl"], &mut found);
    assert!(!found.is_empty());
    let written: Vec<String> = found
        .iter()
        .filter(|p| fs::read_to_string(p).unwrap().contains("@binding"))
        .map(|p| p.display().to_string())
        .collect();
    assert!(
        written.is_empty(),
        "shaders that write a binding: {written:?}"
    );
}

/// docs/ARCHITECTURE.md's module table is the tree: every module under
/// src/ has a row (a directory by its `mod.rs`, as `dir/`), and every path
/// a row names in its first column is a module (or a folder of the
/// repository, as `shaders/`).
#[test]
fn the_module_table_is_the_tree() {
    let doc = fs::read_to_string("docs/ARCHITECTURE.md").unwrap();
    let (_, table) = doc
        .split_once("## Modules, one line each")
        .expect("the module table");
    let table = table.split("\n## ").next().unwrap();
    let mut named = BTreeSet::new();
    for row in table.lines().filter(|l| l.starts_with("| `")) {
        let first = row.split('|').nth(1).unwrap();
        for token in first.split('`').skip(1).step_by(2) {
            named.extend(expanded(token));
        }
    }
    let mut found = Vec::new();
    files(Path::new("src"), &["rs"], &mut found);
    let tree: BTreeSet<String> = found
        .iter()
        .map(|p| {
            let p = p
                .strip_prefix("src")
                .unwrap()
                .to_str()
                .unwrap()
                .trim_start_matches('/');
            p.strip_suffix("mod.rs").unwrap_or(p).to_string()
        })
        .collect();
    let missing: Vec<&String> = tree.difference(&named).collect();
    let stale: Vec<&String> = named
        .difference(&tree)
        .filter(|n| !Path::new(n.as_str()).is_dir())
        .collect();
    assert!(
        missing.is_empty(),
        "modules without a row in docs/ARCHITECTURE.md: {missing:?}"
    );
    assert!(
        stale.is_empty(),
        "rows of docs/ARCHITECTURE.md that name no module: {stale:?}"
    );
}

/// `a/{b,c}.rs` as `a/b.rs` and `a/c.rs`.
fn expanded(token: &str) -> Vec<String> {
    let Some((head, rest)) = token.split_once('{') else {
        return vec![token.to_string()];
    };
    let (inside, tail) = rest.split_once('}').expect("a closed brace");
    inside
        .split(',')
        .map(|item| format!("{head}{item}{tail}"))
        .collect()
}
