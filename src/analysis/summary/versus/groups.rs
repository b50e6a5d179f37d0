//! Which groups `--compare` names, and the keys that tell their
//! conditions apart.

use super::super::{CellSummary, Summary};
use crate::model::params::SPECS;
use crate::output::quoted;
use crate::sweep::InputError;

/// Each condition's values of the keys, and each group's trials there.
pub(super) type Samples = Vec<(Vec<String>, Vec<CellSummary>)>;

impl Summary {
    /// Each group's cells, refused where a name is not a group with cells,
    /// is given twice, or fewer than two are given.
    pub(super) fn compared(&self, names: &[String]) -> Result<Vec<Vec<&CellSummary>>, InputError> {
        let known: Vec<String> = self.groups.iter().map(|g| g.name.clone()).collect();
        if names.len() < 2 {
            return Err(InputError::new(format!(
                "--compare: {} given; give two groups or more, as --compare A,B or --compare all (the groups: {})",
                match names.first() {
                    Some(one) => format!("only `{one}`"),
                    None => "no group".into(),
                },
                quoted(&known)
            )));
        }
        for (i, name) in names.iter().enumerate() {
            if names[..i].contains(name) {
                return Err(InputError::new(format!(
                    "--compare: `{name}` twice; name each group once"
                )));
            }
        }
        names
            .iter()
            .map(|g| {
                let cells: Vec<&CellSummary> =
                    self.cells.iter().filter(|c| &c.group == g).collect();
                match cells.is_empty() {
                    true => Err(InputError::new(format!(
                        "--compare: no cells of a group `{g}` (the groups: {})",
                        quoted(&known)
                    ))),
                    false => Ok(cells),
                }
            })
            .collect()
    }

    /// The registry indices of the keys that tell conditions apart: those
    /// that vary inside a compared group of several cells, its tuned or
    /// learned keys aside; refused where two such groups vary different keys.
    pub(super) fn condition_keys(
        &self,
        names: &[String],
        cells: &[Vec<&CellSummary>],
    ) -> Result<Vec<usize>, InputError> {
        let tuned: Vec<&str> = self
            .groups
            .iter()
            .filter(|g| names.contains(&g.name))
            .flat_map(|g| g.chosen_keys())
            .collect();
        let varying = |cells: &[&CellSummary]| -> Vec<usize> {
            (0..SPECS.len())
                .filter(|&i| !tuned.contains(&SPECS[i].name))
                .filter(|&i| cells.iter().any(|c| c.values[i] != cells[0].values[i]))
                .collect()
        };
        let mut keys: Option<(usize, Vec<usize>)> = None;
        for (g, cells) in cells.iter().enumerate().filter(|(_, c)| c.len() > 1) {
            let own = varying(cells);
            match &keys {
                None => keys = Some((g, own)),
                Some((first, k)) if *k != own => {
                    let named = |k: &[usize]| match k.is_empty() {
                        true => "no key".to_string(),
                        false => k
                            .iter()
                            .map(|&i| SPECS[i].name)
                            .collect::<Vec<_>>()
                            .join(", "),
                    };
                    return Err(InputError::new(format!(
                        "--compare: `{}` varies {} and `{}` varies {}; compare groups whose conditions are the same keys",
                        names[*first],
                        named(k),
                        names[g],
                        named(&own)
                    )));
                }
                Some(_) => {}
            }
        }
        Ok(keys.map(|k| k.1).unwrap_or_default())
    }

    /// Each condition the groups `names` (of `cells`) share, by its values
    /// of `keys`, with each group's trials there pooled, in the sweep's
    /// order; and, named, the conditions left out where a group has none.
    pub(super) fn samples(
        &self,
        names: &[String],
        cells: &[Vec<&CellSummary>],
        keys: &[usize],
    ) -> Result<(Samples, Vec<String>), InputError> {
        let key_of = |c: &CellSummary| -> Vec<String> {
            keys.iter().map(|&i| c.values[i].clone()).collect()
        };
        // Every condition a group of several cells has, in the sweep's order.
        let mut found: Vec<Vec<String>> = Vec::new();
        for c in cells.iter().filter(|g| g.len() > 1).flatten() {
            let at = key_of(c);
            if !found.contains(&at) {
                found.push(at);
            }
        }
        if found.is_empty() {
            found.push(Vec::new());
        }
        // Each group's trials at each condition, pooled.
        let sample = |g: usize, at: &[String]| -> CellSummary {
            let mut pooled = CellSummary::empty(0, &names[g], Vec::new());
            let own = cells[g]
                .iter()
                .filter(|c| cells[g].len() == 1 || key_of(c) == at);
            for c in own {
                pooled.pool(c);
            }
            pooled
        };
        let mut kept = Vec::new();
        let mut missing = Vec::new();
        for at in found {
            let samples: Vec<CellSummary> = (0..names.len()).map(|g| sample(g, &at)).collect();
            match samples.iter().find(|s| s.errors.is_empty()) {
                Some(s) => missing.push(format!("{} (no `{}`)", self.named(keys, &at), s.group)),
                None => kept.push((at, samples)),
            }
        }
        if kept.is_empty() {
            return Err(InputError::new(format!(
                "--compare: {} share no condition with trials in every one of them",
                quoted(names)
            )));
        }
        Ok((kept, missing))
    }

    /// A condition by its keys' names and values, as notes name it.
    pub(super) fn named(&self, keys: &[usize], at: &[String]) -> String {
        match keys.is_empty() {
            true => "the one condition".into(),
            false => keys
                .iter()
                .zip(at)
                .map(|(&i, v)| format!("{}={v}", SPECS[i].name))
                .collect::<Vec<_>>()
                .join(" "),
        }
    }
}

impl Summary {
    /// The groups `--compare` names: `all` (where no group has that name)
    /// for every group with cells, in the sweep's order; else `given` read
    /// again as the sweep's group names joined by commas (`--compare`'s
    /// words are split at every comma), so that a name that holds a comma
    /// can be given, refused where that reading is not the only one. Words
    /// no reading makes group names are left as given, for `compared` to
    /// name.
    pub(super) fn group_names(&self, given: &[String]) -> Result<Vec<String>, InputError> {
        let known: Vec<&str> = self.groups.iter().map(|g| g.name.as_str()).collect();
        if given == ["all"] && !known.contains(&"all") {
            let with = |g: &&str| self.cells.iter().any(|c| c.group == *g);
            return Ok(known.into_iter().filter(with).map(String::from).collect());
        }
        group_names(given, &known)
    }
}

/// `given` read as the group names `known` joined by commas.
fn group_names(given: &[String], known: &[&str]) -> Result<Vec<String>, InputError> {
    fn readings<'a>(
        rest: &str,
        known: &[&'a str],
        so_far: &mut Vec<&'a str>,
        out: &mut Vec<Vec<&'a str>>,
    ) {
        for &name in known {
            let Some(after) = rest.strip_prefix(name) else {
                continue;
            };
            so_far.push(name);
            match after.strip_prefix(',') {
                _ if after.is_empty() => out.push(so_far.clone()),
                Some(next) if out.len() < 2 => readings(next, known, so_far, out),
                _ => {}
            }
            so_far.pop();
        }
    }
    let text = given.join(",");
    let mut found = Vec::new();
    readings(&text, known, &mut Vec::new(), &mut found);
    match found.as_slice() {
        [] => Ok(given.to_vec()),
        [one] => Ok(one.iter().map(|s| s.to_string()).collect()),
        [a, b, ..] => Err(InputError::new(format!(
            "--compare {text}: reads as the groups {} or as {}; rename a group so that the commas between names are the only ones",
            a.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", "),
            b.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
        ))),
    }
}
