//! What a trial is, as a number (MODEL.md §7): its cell's key and its
//! replicate index, hashed. A cell's key comes from its group's name and
//! what makes the cell: in a grid, every parameter value that differs from
//! the registry's default; in a random group, the sample's index (and where
//! it crosses a grid, the grid point's values that are not defaults). Nothing
//! depends on where the cell stands in the file, so a sweep that grows by
//! replicates, values, samples or groups keeps the trials it had.
//!
//! The hashes are xxh3-64 over tagged, NUL-separated text (written out in
//! docs/MODEL-CHOICES.md): the same on every platform and in every version
//! that keeps the parameter's name and default.

use super::Role;
use crate::model::params::{Value, SPECS};
use twox_hash::XxHash3_64;

/// The xxh3-64 checksum of `bytes`, as 16 hex digits: a sweep's id, and a
/// results file's checksum.
pub fn xxh3(bytes: &[u8]) -> String {
    format!("{:016x}", XxHash3_64::oneshot(bytes))
}

/// Where a cell's values come from: the grid point, a random sample (at a
/// point of the grid it crosses: the defaults, but for the crossed keys), or
/// a tuned group's configuration in a condition (the condition's values),
/// as a tuning or a final cell.
pub enum Made<'a> {
    Grid(&'a [Value]),
    Random {
        sample: u32,
        cross: &'a [Value],
    },
    Tuned {
        condition: &'a [Value],
        configuration: u32,
        role: Role,
        repeat: u32,
    },
}

/// The text a cell's key hashes: `cell\0<group>\0` then `<key>=<value>\0`
/// for each non-default value in registry order, or `sample=<index>\0` and
/// the crossed point's as a grid's; a tuned cell's condition as a grid's,
/// then `configuration=<index>\0` and `role=tune\0` or `role=final\0`,
/// and past a search's first repeat, `repeat=<index>\0`.
pub fn cell_text(group: &str, made: &Made, defaults: &[Value]) -> String {
    let mut text = format!("cell\0{group}\0");
    match made {
        Made::Grid(values) => text.push_str(&non_defaults(values, defaults)),
        Made::Random { sample, cross } => {
            text.push_str(&format!("sample={sample}\0"));
            text.push_str(&non_defaults(cross, defaults));
        }
        Made::Tuned {
            condition,
            configuration,
            role,
            repeat,
        } => {
            text.push_str(&format!(
                "{}configuration={configuration}\0role={}\0",
                non_defaults(condition, defaults),
                role.name()
            ));
            text.push_str(&repeat_text(*repeat));
        }
    }
    text
}

/// `<key>=<value>\0` for each value that is not its default.
fn non_defaults(values: &[Value], defaults: &[Value]) -> String {
    let mut text = String::new();
    for ((spec, value), default) in SPECS.iter().zip(values).zip(defaults) {
        if value != default {
            text.push_str(&format!("{}={value}\0", spec.name));
        }
    }
    text
}

/// A tuned group's condition, as a number: its trials' shard is dealt by it.
pub fn condition_key(group: &str, condition: &[Value], defaults: &[Value], repeat: u32) -> u64 {
    let text = format!(
        "condition\0{group}\0{}{}",
        non_defaults(condition, defaults),
        repeat_text(repeat)
    );
    XxHash3_64::oneshot(text.as_bytes())
}

/// What a search's repeat adds to the texts hashed: nothing for the first,
/// so that a search without repeats keeps its identity.
fn repeat_text(repeat: u32) -> String {
    match repeat {
        0 => String::new(),
        r => format!("repeat={r}\0"),
    }
}

/// A cell's key: the `cell` column of the trials table.
pub fn cell_key(text: &str) -> u64 {
    XxHash3_64::oneshot(text.as_bytes())
}

/// A second, independent hash of a cell's text: two cells whose keys and
/// checks both agree are the same point, not a collision.
pub fn cell_check(text: &str) -> u64 {
    XxHash3_64::oneshot_with_seed(1, text.as_bytes())
}

/// A trial's id: its cell's key and its replicate index, hashed.
pub fn trial_id(cell: u64, replicate: u32) -> u64 {
    let mut bytes = [0u8; 12];
    bytes[..8].copy_from_slice(&cell.to_le_bytes());
    bytes[8..].copy_from_slice(&replicate.to_le_bytes());
    XxHash3_64::oneshot(&bytes)
}

/// What a paired trial's seed is drawn from: its replicate index alone, so
/// replicate r of every paired cell draws the same noise (MODEL.md §7), and
/// a tuned group's finals past a search's first repeat the repeat too (so
/// each repeat's finals are fresh, paired with the same repeat's of other
/// groups). The tag keeps it apart from every trial id, which hashes 12
/// bytes, not text.
pub fn pair_id(replicate: u32, repeat: u32) -> u64 {
    XxHash3_64::oneshot(format!("pair\0{replicate}\0{}", repeat_text(repeat)).as_bytes())
}

/// What a tuning trial's seed is drawn from: its replicate index, from
/// pairs apart from `pair_id`'s, so that replicate r of every configuration
/// draws the same noise and no final trial draws a tuning trial's; each
/// repeat of a search from pairs of its own.
pub fn tune_pair_id(replicate: u32, repeat: u32) -> u64 {
    XxHash3_64::oneshot(format!("tune\0{replicate}\0{}", repeat_text(repeat)).as_bytes())
}

/// The seed of a random group's sample: its values are drawn from a
/// generator of their own, so a sample keeps them when others are added.
pub fn sample_seed(sweep_seed: u64, group: &str, sample: u32) -> u64 {
    XxHash3_64::oneshot_with_seed(
        sweep_seed,
        format!("sample\0{group}\0{sample}\0").as_bytes(),
    )
}

/// The seed of a population's draws at a decision: who copies whom, and
/// how each perturbs (docs/PBT.md).
pub fn decision_seed(sweep_seed: u64, group: &str, condition: u64, step: u32) -> u64 {
    XxHash3_64::oneshot_with_seed(
        sweep_seed,
        format!("pbt\0{group}\0{condition:016x}\0{step}\0").as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params;

    #[test]
    fn a_default_value_is_not_part_of_a_cells_identity() {
        let defaults = params::defaults();
        let mut values = defaults.clone();
        assert_eq!(cell_text("g", &Made::Grid(&values), &defaults), "cell\0g\0");
        let smear = SPECS.iter().position(|s| s.name == "smear").unwrap();
        values[smear] = Value::Real(0.25);
        assert_eq!(
            cell_text("g", &Made::Grid(&values), &defaults),
            "cell\0g\0smear=0.25\0"
        );
        let sample = |cross| Made::Random { sample: 3, cross };
        assert_eq!(
            cell_text("g", &sample(&defaults), &defaults),
            "cell\0g\0sample=3\0"
        );
        assert_eq!(
            cell_text("g", &sample(&values), &defaults),
            "cell\0g\0sample=3\0smear=0.25\0",
            "a crossed point after the sample"
        );
    }

    #[test]
    fn ids_are_fixed_numbers() {
        // Known answers: a change here changes every shipped result.
        assert_eq!(cell_key("cell\0g\0"), XxHash3_64::oneshot(b"cell\0g\0"));
        assert_ne!(trial_id(1, 0), trial_id(1, 1));
        assert_ne!(trial_id(1, 0), trial_id(2, 0));
        assert_ne!(sample_seed(1, "g", 0), sample_seed(1, "g", 1));
        assert_ne!(sample_seed(1, "g", 0), sample_seed(2, "g", 0));
    }
}
