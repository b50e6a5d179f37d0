//! A results directory as every reader (summarize, plot, report, merge) sees
//! it: the parts its manifests list, each checked against its size and
//! checksum, and nothing else. Files no manifest lists are ignored and named;
//! a trial listed twice, manifests of different shard counts, or a listed
//! part that changed are refused with what to do about it.

use super::manifest::{Manifest, Part, Shard};
use super::{read_parquet, TABLES, TRIALS};
use crate::model::params::SPECS;
use crate::sweep::{InputError, Sweep};
use arrow_array::RecordBatch;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// A results directory, opened through its manifests.
pub struct Dataset {
    pub dir: PathBuf,
    /// The text of `sweep.toml`.
    pub source: String,
    pub sweep: Sweep,
    /// Every manifest, with its file name, in name order.
    pub manifests: Vec<(String, Manifest)>,
    /// What a reader should be told: ignored files, and last, if any are
    /// missing, how many trials are (`missing`).
    pub warnings: Vec<String>,
    /// How many of the sweep's trials no manifest lists.
    pub missing: usize,
    /// Held while the dataset is read: no writer replaces its files meanwhile.
    _reading: Option<super::lock::Lock>,
}

fn refuse(message: String) -> anyhow::Error {
    InputError::new(message).into()
}

impl Dataset {
    /// Opens `dir`, checking that its manifests agree with each other, with
    /// `sweep.toml` and with the files present.
    pub fn open(dir: &Path) -> anyhow::Result<Dataset> {
        let reading = super::lock::Lock::read(dir);
        let (source, sweep) = read_sweep(dir)?;
        let manifests = Manifest::all(dir)?;
        if manifests.is_empty() {
            return Err(refuse(format!(
                "{}: no manifest, so no results: the run wrote no batch yet, or a merge into it did not finish (run that `hfsweep merge` again, with --force)",
                dir.display()
            )));
        }
        one_split(dir, &manifests)?;
        let held = verify_parts(dir, &sweep, &manifests)? as u64;
        super::manifest::one_cutoff(manifests.iter().flat_map(|(_, m)| &m.parts))
            .map_err(|why| refuse(format!("{}: {why}", dir.display())))?;
        // A shard may hold no trial at all (more shards than trials).
        let share: usize = manifests.iter().map(|(_, m)| m.trials).sum();
        if held == 0 && share > 0 {
            return Err(refuse(format!(
                "{}: no trial written yet (its run has not finished a batch)",
                dir.display()
            )));
        }
        let mut warnings: Vec<String> = unlisted_files(dir, &manifests).into_iter().collect();
        let total = sweep.planned() as u64;
        if held < total {
            warnings.push(format!(
                "{}: holds {held} of the sweep's {total} trials; {} not yet run (run the sweep again with --resume, every shard for a sharded run)",
                dir.display(),
                plural((total - held) as usize, "trial")
            ));
        }
        Ok(Dataset {
            dir: dir.to_path_buf(),
            source,
            sweep,
            manifests,
            warnings,
            missing: (total - held) as usize,
            _reading: reading,
        })
    }

    /// Lets writers at the directory again, once its tables are read.
    pub fn done_reading(&mut self) {
        self._reading = None;
    }

    /// Every listed part, manifest by manifest, in the order written.
    pub fn parts(&self) -> impl Iterator<Item = &Part> {
        self.manifests.iter().flat_map(|(_, m)| m.parts.iter())
    }

    /// The tuned groups' decisions, every shard's.
    pub fn ladder(&self) -> impl Iterator<Item = &crate::output::manifest::Rung> {
        self.manifests.iter().flat_map(|(_, m)| m.ladder.iter())
    }

    /// The population-trained groups' decisions, every shard's.
    pub fn decisions(&self) -> impl Iterator<Item = &crate::output::manifest::Decision> {
        self.manifests.iter().flat_map(|(_, m)| m.pbt.iter())
    }

    /// The trials the listed parts hold.
    pub fn trials(&self) -> usize {
        self.parts().map(|p| p.trial_ids.len()).sum()
    }

    /// Every listed part of `table`, each checked against its checksum as
    /// it is read, all with the columns of the first.
    pub fn read(&self, table: &str) -> anyhow::Result<Vec<RecordBatch>> {
        let mut batches: Vec<RecordBatch> = Vec::new();
        let id = self.sweep.id();
        // Only the trials table holds each trial's parameters.
        let mut cells = (table == TRIALS).then(|| Cells::new(&self.sweep));
        for part in self.parts().filter(|p| p.tables().contains(&table)) {
            let path = self.dir.join(table).join(&part.file);
            let bytes = super::read_file(&path).map_err(|e| {
                let remedy = super::unreadable_remedy(&e);
                refuse(format!("{}: cannot read: {e}; {remedy}", path.display()))
            })?;
            part.check(&self.dir, table, Some(&bytes))
                .map_err(|e| refuse(format!("{e}; rerun with --resume to run its trials again")))?;
            let bytes = bytes::Bytes::from(bytes);
            if super::part_sweep_id(&bytes).as_deref() != Some(id.as_str()) {
                return Err(refuse(format!(
                    "{}: not a part of the directory's sweep (its own metadata names another, or none); it was copied there by hand or written by a run of another sweep: move it away, then run `hfsweep repair {}`",
                    path.display(),
                    self.dir.display()
                )));
            }
            let part_batches = read_parquet(&path, &bytes)?;
            if !holds_listed(table, &held_trials(&part_batches, table)?, &part.trial_ids) {
                return Err(refuse(format!(
                    "{}: does not hold the trials its manifest lists; the manifest is damaged: run `hfsweep repair {}` to rebuild it from the parts that verify",
                    path.display(),
                    self.dir.display()
                )));
            }
            for batch in part_batches {
                let batch = match table {
                    TRIALS => super::schema::upgrade(batch, &self.sweep)?,
                    _ => batch,
                };
                if let Some(cells) = cells.as_mut() {
                    cells.check(&batch).map_err(|e| {
                        refuse(format!(
                            "{}: {e}; the trial ran with other values than the directory's sweep.toml gives its cell (the sweep file was changed while a shard ran): its results cannot be pooled with the cell's others. Rerun that part's trials into another --out",
                            path.display()
                        ))
                    })?;
                }
                if let Some(first) = batches.first() {
                    if first.schema() != batch.schema() {
                        return Err(refuse(format!(
                            "{}: its columns differ from those of the directory's first part; it was not written by this sweep's run",
                            path.display()
                        )));
                    }
                }
                batches.push(batch);
            }
        }
        Ok(batches)
    }
}

/// Each cell's values as the trials table writes them, for checking that
/// every row of a cell has its cell's values.
struct Cells<'a> {
    sweep: &'a Sweep,
    cell_of: HashMap<u64, u32>,
    text: HashMap<u32, Vec<String>>,
}

impl<'a> Cells<'a> {
    fn new(sweep: &'a Sweep) -> Cells<'a> {
        Cells {
            sweep,
            cell_of: sweep.trials.iter().map(|t| (t.trial_id, t.cell)).collect(),
            text: HashMap::new(),
        }
    }

    /// Refuses, naming the first, a row whose parameters are not its cell's.
    fn check(&mut self, batch: &RecordBatch) -> anyhow::Result<()> {
        let ids: &arrow_array::UInt64Array = super::column(batch, TRIALS, "trial_id")?;
        let columns = SPECS
            .iter()
            .map(|s| super::named(batch, TRIALS, s.name))
            .collect::<anyhow::Result<Vec<_>>>()?;
        for r in 0..batch.num_rows() {
            let trial = ids.value(r);
            // (Every listed trial is in the sweep: `Dataset::open` checked.)
            let Some(&cell) = self.cell_of.get(&trial) else {
                continue;
            };
            let sweep = self.sweep;
            let expected = self.text.entry(cell).or_insert_with(|| {
                sweep.cells[cell as usize]
                    .values
                    .iter()
                    .map(|v| v.to_string())
                    .collect()
            });
            for ((spec, column), want) in SPECS.iter().zip(&columns).zip(expected.iter()) {
                let got = super::schema::text_value(column.as_ref(), spec.name, r)?;
                if &got != want {
                    let c = &sweep.cells[cell as usize];
                    anyhow::bail!(
                        "trial {trial} of cell {} (group `{}`) has {} = {got} where sweep.toml gives {want}",
                        c.key,
                        sweep.groups[c.group].name,
                        spec.name
                    );
                }
            }
        }
        Ok(())
    }
}

/// Refuses, naming the first, a row of trials-table `batches` whose
/// parameters are not those `sweep` gives its cell.
pub fn check_values(sweep: &Sweep, batches: &[RecordBatch]) -> anyhow::Result<()> {
    let mut cells = Cells::new(sweep);
    for batch in batches {
        cells.check(&super::schema::upgrade(batch.clone(), sweep)?)?;
    }
    Ok(())
}

/// The trials a part's rows hold, in order: each row's `trial_id`; outside
/// the trials table a trial's consecutive rows (its curve's bins, its
/// events, its path's steps) count once.
pub fn held_trials(batches: &[RecordBatch], table: &str) -> anyhow::Result<Vec<u64>> {
    let mut ids: Vec<u64> = Vec::new();
    for batch in batches {
        let col: &arrow_array::UInt64Array = super::column(batch, table, "trial_id")?;
        for &id in col.values() {
            if table == TRIALS || ids.last() != Some(&id) {
                ids.push(id);
            }
        }
    }
    Ok(ids)
}

/// Whether `held`, the trials a part's file of `table` holds, are those
/// its manifest lists (`listed`): all of them in order, but in the
/// feedback log, which holds only the part's recording trials, some.
pub fn holds_listed(table: &str, held: &[u64], listed: &[u64]) -> bool {
    match table {
        super::FEEDBACK | super::PATHS => {
            let listed: std::collections::HashSet<&u64> = listed.iter().collect();
            held.iter().all(|t| listed.contains(t))
        }
        _ => held == listed,
    }
}

/// "1 file", "3 files", "2 directories", "4 batches".
/// Names in backticks, joined by commas: how messages list groups.
pub fn quoted(names: &[String]) -> String {
    let each: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    each.join(", ")
}

pub fn plural(n: usize, noun: &str) -> String {
    let sibilant = ["ch", "sh", "s", "x"].iter().any(|end| noun.ends_with(end));
    match (n, noun.strip_suffix('y')) {
        (1, _) => format!("1 {noun}"),
        (_, Some(stem)) => format!("{n} {stem}ies"),
        _ if sibilant => format!("{n} {noun}es"),
        _ => format!("{n} {noun}s"),
    }
}

/// The directory's `sweep.toml`, as text and parsed.
fn read_sweep(dir: &Path) -> anyhow::Result<(String, Sweep)> {
    let sweep_path = dir.join("sweep.toml");
    let source = std::fs::read_to_string(&sweep_path).map_err(|e| {
        refuse(if e.kind() == std::io::ErrorKind::NotFound {
            format!(
                "{}: no sweep.toml; is it an hfsweep results directory?",
                dir.display()
            )
        } else {
            format!("{}: cannot read: {e}", sweep_path.display())
        })
    })?;
    let sweep = Sweep::parse(&source, &sweep_path.display().to_string())?;
    Ok((source, sweep))
}

/// Refuses manifests that split the sweep into different shard counts.
fn one_split(dir: &Path, manifests: &[(String, Manifest)]) -> anyhow::Result<()> {
    let splits: BTreeSet<Option<u32>> = manifests
        .iter()
        .map(|(_, m)| m.shard.map(|s| s.n))
        .collect();
    if splits.len() > 1 {
        let names: Vec<&str> = manifests.iter().map(|(n, _)| n.as_str()).collect();
        return Err(refuse(format!(
            "{}: holds manifests that split the sweep differently ({}); their trials overlap. Keep each shard count in a directory of its own",
            dir.display(),
            names.join(", ")
        )));
    }
    Ok(())
}

/// Checks that every listed trial is the sweep's and its shard's, listed
/// once, and that every listed part verifies; the number of trials held.
fn verify_parts(
    dir: &Path,
    sweep: &Sweep,
    manifests: &[(String, Manifest)],
) -> anyhow::Result<usize> {
    let id = sweep.id();
    let total = sweep.trials.len();
    // Each trial's id, and what it is dealt to a shard by.
    let in_sweep: HashMap<u64, &crate::sweep::Trial> = sweep.by_id();
    let mut owner: HashMap<u64, &str> = HashMap::new();
    for (name, m) in manifests {
        if m.sweep_xxh3 != id {
            return Err(refuse(format!(
                "{}: was written for another sweep than its sweep.toml; the directory mixes two sweeps",
                dir.join(name).display()
            )));
        }
        for part in &m.parts {
            for &t in &part.trial_ids {
                let trial = in_sweep.get(&t);
                if let (Some(shard), Some(trial)) = (m.shard, trial) {
                    if !shard.holds(trial.deal) && sweep.cells[trial.cell as usize].tuned.is_some()
                    {
                        return Err(refuse(super::manifest::dealt_by_place(&dir.join(name), t)));
                    }
                }
                if trial.is_none_or(|t| m.shard.is_some_and(|s: Shard| !s.holds(t.deal))) {
                    return Err(refuse(format!(
                        "{}: lists trial {t}, which is not in {} of the directory's sweep.toml (the sweep has {total} trials): the sweep was changed after that trial was written. Run the shard again with --resume and a sweep file that holds it (the one it was run with; a sweep may grow back)",
                        dir.join(name).display(),
                        m.shard.map_or("the sweep".into(), |s| format!("shard {}/{}", s.k, s.n)),
                    )));
                }
                if let Some(first) = owner.insert(t, &part.file) {
                    return Err(refuse(format!(
                        "{}: trial {t} is listed twice ({first} and {}); the manifests are damaged",
                        dir.display(),
                        part.file
                    )));
                }
            }
            for table in part.tables() {
                part.check(dir, table, None).map_err(|e| {
                    refuse(format!("{e}; rerun with --resume to run its trials again"))
                })?;
            }
        }
    }
    Ok(owner.len())
}

/// A warning naming the part files no manifest lists, if any.
fn unlisted_files(dir: &Path, manifests: &[(String, Manifest)]) -> Option<String> {
    let listed: BTreeSet<&str> = manifests
        .iter()
        .flat_map(|(_, m)| m.parts.iter().map(|p| p.file.as_str()))
        .collect();
    let mut ignored = Vec::new();
    for table in TABLES {
        for entry in std::fs::read_dir(dir.join(table))
            .into_iter()
            .flatten()
            .flatten()
        {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !name.starts_with('.') && !listed.contains(name.as_str()) {
                ignored.push(format!("{table}/{name}"));
            }
        }
    }
    if ignored.is_empty() {
        return None;
    }
    ignored.sort();
    Some(format!(
        "{}: ignored {} not listed in any manifest: {}",
        dir.display(),
        plural(ignored.len(), "file"),
        ignored.join(", ")
    ))
}
