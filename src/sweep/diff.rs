//! What differs between two sweep files by meaning, one line per change:
//! comments, key order and formatting are not changes.

use toml::{Table, Value};

/// The changes from `old` to `new` (both valid sweep files), as lines such
/// as `  steps: 2000 → 3000` or `  group "control", replicates: 4 → 8`.
pub fn lines(old: &str, new: &str) -> Vec<String> {
    let parse = |text: &str| toml::from_str::<Table>(text).unwrap_or_default();
    let (old, new) = (parse(old), parse(new));
    let mut out = Vec::new();
    let skip = ["base", "group"];
    table(&mut out, "", &without(&old, &skip), &without(&new, &skip));
    table(
        &mut out,
        "[base] ",
        &section(&old, "base"),
        &section(&new, "base"),
    );
    let (old_groups, new_groups) = (groups(&old), groups(&new));
    for (name, g) in &old_groups {
        match new_groups.iter().find(|(n, _)| n == name) {
            Some((_, h)) => table(&mut out, &format!("group {name:?}, "), g, h),
            None => out.push(format!("  group {name:?}: removed")),
        }
    }
    for (name, _) in &new_groups {
        if !old_groups.iter().any(|(n, _)| n == name) {
            out.push(format!("  group {name:?}: added"));
        }
    }
    if out.is_empty() {
        out.push("  (nothing the trials depend on)".into());
    }
    out
}

/// Whether a sweep file has a group without a `name`.
pub fn unnamed_groups(text: &str) -> bool {
    let table = toml::from_str::<Table>(text).unwrap_or_default();
    let list = table.get("group").and_then(Value::as_array);
    list.into_iter()
        .flatten()
        .any(|g| g.as_table().is_some_and(|g| !g.contains_key("name")))
}

/// Key-by-key changes between two tables, each line led by `at`.
fn table(out: &mut Vec<String>, at: &str, old: &Table, new: &Table) {
    for (key, a) in old {
        match new.get(key) {
            Some(b) if same(a, b) => {}
            Some(b) => out.push(format!("  {at}{key}: {a} → {b}")),
            None => out.push(format!("  {at}{key}: {a} → (removed)")),
        }
    }
    for (key, b) in new {
        if !old.contains_key(key) {
            out.push(format!("  {at}{key}: (added) {b}"));
        }
    }
}

/// Equal as values: `1` and `1.0` are the same number.
fn same(a: &Value, b: &Value) -> bool {
    let number = |v: &Value| match v {
        Value::Integer(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        _ => None,
    };
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        (Value::Table(x), Value::Table(y)) => {
            x.len() == y.len() && x.iter().all(|(k, a)| y.get(k).is_some_and(|b| same(a, b)))
        }
        _ => match (number(a), number(b)) {
            (Some(x), Some(y)) => x == y,
            _ => a == b,
        },
    }
}

fn without(t: &Table, keys: &[&str]) -> Table {
    t.iter()
        .filter(|(k, _)| !keys.contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect()
}

fn section(t: &Table, key: &str) -> Table {
    t.get(key)
        .and_then(Value::as_table)
        .cloned()
        .unwrap_or_default()
}

/// The groups by name (an unnamed group is `group<N>`, as when expanded),
/// each without its name.
fn groups(t: &Table) -> Vec<(String, Table)> {
    let list = t.get("group").and_then(Value::as_array);
    list.into_iter()
        .flatten()
        .filter_map(Value::as_table)
        .enumerate()
        .map(|(i, g)| {
            let name = g
                .get("name")
                .and_then(Value::as_str)
                .map_or_else(|| format!("group{}", i + 1), String::from);
            (name, without(g, &["name"]))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_meaning_counts() {
        let old = "name = \"a\"\nseed = 1\nsteps = 100\n[[group]]\nname = \"g\"\nreplicates = 2\nsmear = [0.2, 0.5]\n";
        let new = "# a comment\nsteps = 100\nseed = 1\nname = \"a\"\n[[group]]\nsmear = [0.2, 0.5]\nname = \"g\"\nreplicates = 2\n";
        assert_eq!(lines(old, new), ["  (nothing the trials depend on)"]);
        let changed = "name = \"a\"\nseed = 1\nsteps = 200\n[base]\nsigma_min = 0.1\n[[group]]\nname = \"h\"\n";
        assert_eq!(
            lines(old, changed),
            [
                "  steps: 100 → 200",
                "  [base] sigma_min: (added) 0.1",
                "  group \"g\": removed",
                "  group \"h\": added"
            ]
        );
        let grown = old.replace("replicates = 2", "replicates = 3");
        assert_eq!(lines(old, &grown), ["  group \"g\", replicates: 2 → 3"]);
    }
}
