//! Which trials a results directory holds: one manifest per shard, rewritten
//! atomically after each batch's parts are in place. The manifest is the
//! truth: a part it does not list is not a result, and a listed part counts
//! only while its size and checksum are those the manifest recorded.

use crate::sweep::InputError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The manifest format this version writes and reads. Format 3 keys trials
/// by what they are (their ids and seeds changed); formats 1 and 2 keyed
/// them by their place in the sweep, and are refused with what to do.
pub const FORMAT: u32 = 3;

/// One of N shards of a sweep, K from 1 to N.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: u32,
    pub n: u32,
}

/// `K/N`, as `--shard` takes it.
impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("{s:?} is not a shard K/N with 1 ≤ K ≤ N, such as 2/8");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (u32, u32) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    /// Whether a trial belongs to this shard by its `deal` (its id, a hash,
    /// so that every cell's replicates spread over the shards, evenly on
    /// average; a tuned trial's condition's key, likewise).
    pub fn holds(&self, deal: u64) -> bool {
        deal % u64::from(self.n) == u64::from(self.k - 1)
    }

    /// The prefix of this shard's file names, e.g. `s03of08-`.
    fn tag(shard: Option<Shard>) -> String {
        match shard {
            None => String::new(),
            Some(s) => format!("s{:02}of{:02}-", s.k, s.n),
        }
    }

    /// The shard of a Slurm job array's task, from the variables Slurm sets
    /// (`var` reads one): task ID among MIN..=MAX by STEP is shard
    /// (ID − MIN) / STEP + 1 of COUNT, so `--array=0-14:2` runs shards 1 to 8.
    /// `None` outside an array; an error naming the variable where one is
    /// missing or the array is not evenly spaced.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, InputError> {
        const VARS: [&str; 5] = [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_MIN",
            "SLURM_ARRAY_TASK_MAX",
            "SLURM_ARRAY_TASK_STEP",
            "SLURM_ARRAY_TASK_COUNT",
        ];
        if VARS.iter().all(|v| var(v).is_none()) {
            return Ok(None);
        }
        let mut values = [0u64; 5];
        for (value, name) in values.iter_mut().zip(VARS) {
            let text = var(name).ok_or_else(|| {
                InputError::new(format!(
                    "environment: {name} is not set, though other SLURM_ARRAY_TASK_* variables are; run inside a Slurm job array, or pass --shard K/N"
                ))
            })?;
            *value = text.trim().parse().map_err(|_| {
                InputError::new(format!(
                    "environment: {name}={text:?} is not a whole number"
                ))
            })?;
        }
        let [id, min, max, step, count] = values;
        let spaced = step >= 1 && min <= max && count == (max - min) / step + 1;
        if !spaced || count > u64::from(u32::MAX) {
            return Err(InputError::new(format!(
                "environment: a job array of SLURM_ARRAY_TASK_COUNT={count} tasks from SLURM_ARRAY_TASK_MIN={min} to SLURM_ARRAY_TASK_MAX={max} by SLURM_ARRAY_TASK_STEP={step} is not evenly spaced; use a range such as --array=0-{} (a step is fine), or pass --shard K/N",
                count.saturating_sub(1)
            )));
        }
        if id < min || id > max || (id - min) % step != 0 {
            return Err(InputError::new(format!(
                "environment: SLURM_ARRAY_TASK_ID={id} is not one of the array's tasks {min}-{max}:{step}"
            )));
        }
        Ok(Some(Shard {
            k: ((id - min) / step + 1) as u32,
            n: count as u32,
        }))
    }

    /// How a directory's manifests split the sweep, for messages.
    pub fn describe(shard: Option<Shard>) -> String {
        match shard {
            None => "unsharded".into(),
            Some(s) => format!("{} shards", s.n),
        }
    }
}

/// A file's size and xxh3-64 checksum, as written.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileSum {
    pub bytes: u64,
    pub xxh3: String,
}

impl FileSum {
    pub fn of(contents: &[u8]) -> FileSum {
        FileSum {
            bytes: contents.len() as u64,
            xxh3: xxh3(contents),
        }
    }
}

pub use super::decisions::{Copied, Decision, Lineage, Rung, Stretch, Trained};
pub use crate::sweep::xxh3;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Part {
    /// The part's file name in `trials/` and in `curves/`.
    pub file: String,
    pub backend: String,
    pub trial_ids: Vec<u64>,
    /// Wall-clock seconds the batch took to run and write.
    #[serde(default)]
    pub seconds: f64,
    /// The size and checksum of `trials/<file>` and `curves/<file>`.
    pub trials_sum: FileSum,
    pub curves_sum: FileSum,
    /// Those of `feedback/<file>` and `paths/<file>`, where its trials
    /// record their feedback (output/feedback.rs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feedback_sums: Option<[FileSum; 2]>,
    /// Where, when (Unix seconds) and by which engine version it was
    /// written; empty in manifests from before they were recorded.
    #[serde(default)]
    pub host: String,
    #[serde(default)]
    pub written: u64,
    #[serde(default)]
    pub engine: String,
    /// The trace cutoff its backend ran at (`--trace-cutoff`); none for the
    /// dense reference, and in manifests from before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_cutoff: Option<f64>,
}

/// The one trace cutoff `parts` were run at, if any records one; why not,
/// where they were run at several: results at two cutoffs differ, so
/// they are never pooled. (A part that records none, of the dense
/// reference or from before parts recorded it, mixes with any, as
/// another backend's does.)
pub fn one_cutoff<'a>(parts: impl IntoIterator<Item = &'a Part>) -> Result<Option<f64>, String> {
    let mut counts: std::collections::BTreeMap<u64, usize> = Default::default();
    for c in parts.into_iter().filter_map(|p| p.trace_cutoff) {
        *counts.entry(c.to_bits()).or_default() += 1;
    }
    match counts.len() {
        0 => Ok(None),
        1 => Ok(counts.keys().next().map(|&b| f64::from_bits(b))),
        _ => Err(format!(
            "its parts were run at {} trace cutoffs, {}; results at two cutoffs differ, so they are not read together: run each --trace-cutoff into a directory of its own",
            counts.len(),
            counts
                .iter()
                .map(|(&b, &n)| format!("{:e} ({})", f64::from_bits(b), super::plural(n, "part")))
                .collect::<Vec<_>>()
                .join(" and ")
        )),
    }
}

/// Why `manifest` lists tuned trial `t` of the sweep that its shard does
/// not hold now: an earlier version dealt tuned conditions by their place
/// in the sweep, this one by their key.
pub fn dealt_by_place(manifest: &Path, t: u64) -> String {
    format!(
        "{}: lists tuned trial {t}, which this hfsweep deals to another shard: an earlier one dealt tuned conditions to shards by their place in the sweep, this one by their key, so that a sharded sweep can grow. Nothing is lost: merge the shards' directories with the hfsweep that ran them, then read or grow the merged (unsharded) directory with this one",
        manifest.display()
    )
}

/// This machine's name, as a part records it.
pub fn host() -> String {
    #[cfg(unix)]
    let name = {
        let mut buf = [0u8; 256];
        // SAFETY: gethostname writes at most `len` bytes into the buffer.
        let ok = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } == 0;
        let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
        ok.then(|| String::from_utf8_lossy(&buf[..end]).into_owned())
    };
    #[cfg(not(unix))]
    let name: Option<String> = None;
    name.or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// Now, in Unix seconds.
pub fn now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

impl Part {
    /// The recorded size and checksum of this part's file in `table`.
    pub fn sum(&self, table: &str) -> &FileSum {
        match (table, &self.feedback_sums) {
            (super::TRIALS, _) => &self.trials_sum,
            (super::FEEDBACK, Some([sum, _])) => sum,
            (super::PATHS, Some([_, sum])) => sum,
            _ => &self.curves_sum,
        }
    }

    /// The tables this part has a file in.
    pub fn tables(&self) -> &'static [&'static str] {
        super::tables(self.feedback_sums.is_some())
    }

    /// Checks this part's file of `table` under `dir` against the manifest:
    /// present and of the recorded size. `contents`, when the
    /// caller has read the file, is checked against the checksum too.
    /// The error says what is wrong with the file.
    pub fn check(&self, dir: &Path, table: &str, contents: Option<&[u8]>) -> Result<(), String> {
        let path = dir.join(table).join(&self.file);
        let meta = match std::fs::metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(format!(
                    "{}: listed in the manifest but missing",
                    path.display()
                ))
            }
            Err(e) => return Err(format!("{}: cannot read: {e}", path.display())),
        };
        let sum = self.sum(table);
        if meta.len() != sum.bytes {
            return Err(format!(
                "{}: {} bytes where the manifest recorded {} (truncated or changed since it was written)",
                path.display(),
                meta.len(),
                sum.bytes
            ));
        }
        if let Some(bytes) = contents {
            if xxh3(bytes) != sum.xxh3 {
                return Err(format!(
                    "{}: its checksum is not the one the manifest recorded (changed since it was written)",
                    path.display()
                ));
            }
        }
        Ok(())
    }

    /// This part's index among its shard's parts (from its file name).
    fn index(&self) -> Option<usize> {
        let stem = self.file.strip_prefix("part-")?.strip_suffix(".parquet")?;
        stem.rsplit('-').next()?.parse().ok()
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub sweep: String,
    /// What the parts' trials share (`Sweep::id`): name, seed, steps, bins.
    pub sweep_xxh3: String,
    pub shard: Option<Shard>,
    /// Trials this shard (or the whole sweep) holds.
    pub trials: usize,
    pub parts: Vec<Part>,
    /// A tuned group's decisions, rung by rung, each saved with the part
    /// of the trials it stopped (docs/TUNING.md).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ladder: Vec<Rung>,
    /// The population-trained groups' decisions, saved with the part of
    /// the population they decided for (docs/PBT.md).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pbt: Vec<Decision>,
    /// Each trained population's outcome, saved with its members.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trained: Vec<Trained>,
    /// The trace cutoff the shard's runs ran at, recorded as it is claimed
    /// (before any part is): a shard at another is refused beside it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_cutoff: Option<f64>,
}

/// The key of a manifest's own checksum: the last, over the text before it.
const SEAL: &str = ",\"checksum\":\"";

/// A manifest's JSON object with its checksum appended as a last key: the
/// xxh3 of the text as it would read without it.
pub fn seal(json: String) -> String {
    let sum = xxh3(json.as_bytes());
    let open = json.strip_suffix('}').unwrap_or(&json);
    format!("{open}{SEAL}{sum}\"}}")
}

/// Whether a manifest's checksum, where it has one, is that of its text.
/// (A manifest written before manifests carried one has none.)
fn sealed(bytes: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return false;
    };
    let text = text.trim_end();
    let Some((open, tail)) = text.rsplit_once(SEAL) else {
        // Sealed in another form (spaces, another place) is not ours: damaged.
        let keyed = text
            .match_indices("\"checksum\"")
            .any(|(at, key)| text[at + key.len()..].trim_start().starts_with(':'));
        return !keyed;
    };
    match tail.strip_suffix("\"}") {
        Some(sum) => xxh3(format!("{open}}}").as_bytes()) == sum,
        None => false,
    }
}

/// Just a manifest's format, read before the rest.
#[derive(Deserialize)]
struct Format {
    #[serde(default = "format_one")]
    format: u32,
}

fn format_one() -> u32 {
    1
}

impl Manifest {
    /// The ids of the trials its parts list.
    pub fn written(&self) -> std::collections::HashSet<u64> {
        self.parts
            .iter()
            .flat_map(|p| p.trial_ids.iter().copied())
            .collect()
    }

    /// An empty manifest of `shard` of a sweep.
    pub fn new(name: &str, sweep_xxh3: String, shard: Option<Shard>, trials: usize) -> Manifest {
        Manifest {
            format: FORMAT,
            sweep: name.to_string(),
            sweep_xxh3,
            shard,
            trials,
            parts: Vec::new(),
            ladder: Vec::new(),
            pbt: Vec::new(),
            trained: Vec::new(),
            trace_cutoff: None,
        }
    }

    pub fn file_name(shard: Option<Shard>) -> String {
        match shard {
            None => "manifest.json".into(),
            Some(s) => format!("manifest-{}json", Shard::tag(Some(s)).replace('-', ".")),
        }
    }

    pub fn path(out: &Path, shard: Option<Shard>) -> PathBuf {
        out.join(Manifest::file_name(shard))
    }

    /// The lock a writer of this shard's manifest holds for its whole run.
    pub fn lock_path(out: &Path, shard: Option<Shard>) -> PathBuf {
        out.join(format!(".{}.lock", Manifest::file_name(shard)))
    }

    /// Whether a file name in a results directory is a manifest, of any
    /// shard: `manifest.json` or `manifest-sKKofNN.json` (no other name).
    pub fn is_manifest(name: &str) -> bool {
        Manifest::shard_of(name).is_some()
    }

    /// The manifest of `shard` under `out`, if one was written.
    pub fn load(out: &Path, shard: Option<Shard>) -> anyhow::Result<Option<Manifest>> {
        Manifest::read(&Manifest::path(out, shard))
    }

    /// The manifest at `path`, if there is a file.
    /// It must be of the shard its file name says, and list each part once,
    /// by a name its shard writes (never a path elsewhere).
    pub fn read(path: &Path) -> anyhow::Result<Option<Manifest>> {
        Manifest::read_or_damage(path)?.map_err(|why| {
            InputError::in_origin(path.display(), format!("{why}; the manifest is damaged: run `hfsweep repair {}` to rebuild it from the parts that verify (or resume that shard's run, which does the same)",
                super::parent(path).display()
            ))
            .into()
        })
    }

    /// As [`Manifest::read`], but a damaged manifest is `Ok(Err(why))`.
    pub fn read_or_damage(path: &Path) -> anyhow::Result<Result<Option<Manifest>, String>> {
        let bytes = match super::read_file(path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Ok(None)),
            Err(e) => {
                return Err(InputError::in_origin(
                    path.display(),
                    format!(
                        "cannot read the manifest: {e}; {}, then run again",
                        super::unreadable_remedy(&e)
                    ),
                )
                .into())
            }
        };
        // The checksum first: a damaged format number is damage, not a version.
        if !sealed(&bytes) {
            return Ok(Err(
                "its checksum is not that of its contents (changed or damaged since it was written)".into(),
            ));
        }
        let format = match serde_json::from_slice::<Format>(&bytes) {
            Ok(f) => f.format,
            Err(e) => return Ok(Err(format!("not a valid manifest ({e})"))),
        };
        if format != FORMAT {
            return Err(InputError::in_origin(path.display(), format!("written by {} hfsweep (manifest format {format}; this one reads {FORMAT}), whose trials have other ids and seeds; its Parquet files stay readable by any tool, but to continue or summarise the sweep here rerun it into another --out",
                if format < FORMAT { "an earlier" } else { "a later" }
            ))
            .into());
        }
        let m: Manifest = match serde_json::from_slice(&bytes) {
            Ok(m) => m,
            Err(e) => return Ok(Err(format!("not a valid manifest ({e})"))),
        };
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        if name.as_deref() != Some(Manifest::file_name(m.shard).as_str()) {
            return Ok(Err(format!(
                "holds the manifest of {}, whose file is named {}",
                m.shard.map_or("the unsharded run".into(), |s| format!(
                    "shard {}/{}",
                    s.k, s.n
                )),
                Manifest::file_name(m.shard)
            )));
        }
        let mut files = std::collections::HashSet::new();
        for part in &m.parts {
            if part.file.starts_with('.') || !Manifest::owns(m.shard, &part.file) {
                return Ok(Err(format!(
                    "lists a part named {:?}, not a name its shard writes",
                    part.file
                )));
            }
            if !files.insert(part.file.as_str()) {
                return Ok(Err(format!("lists the part {} twice", part.file)));
            }
        }
        Ok(Ok(Some(m)))
    }

    /// Every manifest in `dir`, with its file name, in name order.
    pub fn all(dir: &Path) -> anyhow::Result<Vec<(String, Manifest)>> {
        let entries = std::fs::read_dir(dir).map_err(|e| {
            InputError::in_origin(dir.display(), format!("cannot read the directory: {e}"))
        })?;
        let mut names: Vec<String> = entries
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| Manifest::is_manifest(n))
            .collect();
        names.sort();
        let mut manifests = Vec::new();
        for name in names {
            let path = dir.join(&name);
            if let Some(m) = Manifest::read(&path)? {
                manifests.push((name, m));
            }
        }
        Ok(manifests)
    }

    /// Writes the manifest atomically, sealed with its own checksum.
    pub fn save(&self, out: &Path) -> anyhow::Result<()> {
        let text = seal(serde_json::to_string(self)?);
        super::write_file_atomic(&Manifest::path(out, self.shard), text.as_bytes())
    }

    /// The shard whose manifest a file name is: `Some(None)` for
    /// `manifest.json`, `Some(Some(shard))` for `manifest-sKKofNN.json`.
    pub fn shard_of(name: &str) -> Option<Option<Shard>> {
        if name == "manifest.json" {
            return Some(None);
        }
        let tag = name.strip_prefix("manifest-s")?.strip_suffix(".json")?;
        let (k, n) = tag.split_once("of")?;
        let shard = Shard {
            k: k.parse().ok()?,
            n: n.parse().ok()?,
        };
        (shard.k >= 1 && shard.k <= shard.n && Manifest::file_name(Some(shard)) == name)
            .then_some(Some(shard))
    }

    /// The shard whose part a file name is, as [`Manifest::shard_of`].
    pub fn shard_of_part(name: &str) -> Option<Option<Shard>> {
        let rest = name.strip_prefix("part-")?;
        let shard = match rest.strip_prefix('s') {
            Some(tag) => {
                let (k, rest) = tag.split_once("of")?;
                let n = rest.split_once('-')?.0;
                Some(Shard {
                    k: k.parse().ok()?,
                    n: n.parse().ok()?,
                })
            }
            None => None,
        };
        let sane = shard.is_none_or(|s| s.k >= 1 && s.k <= s.n);
        (sane && Manifest::owns(shard, name)).then_some(shard)
    }

    /// The name of this shard's part number `index`.
    pub fn part_file(shard: Option<Shard>, index: usize) -> String {
        format!("part-{}{index:05}.parquet", Shard::tag(shard))
    }

    /// The name of the next part: after every part listed, so that no
    /// listed part is ever overwritten.
    pub fn next_part_file(&self) -> String {
        Manifest::part_file(self.shard, self.next_index())
    }

    /// The index after every part listed.
    fn next_index(&self) -> usize {
        self.parts
            .iter()
            .map(|p| p.index().map_or(self.parts.len(), |i| i + 1))
            .max()
            .unwrap_or(0)
            .max(self.parts.len())
    }

    /// The next part's name that no file in `out`'s tables has: a file
    /// left there that hfsweep did not write is never overwritten.
    pub fn next_free_part_file(&self, out: &Path) -> String {
        let taken = |f: &str| super::TABLES.iter().any(|t| out.join(t).join(f).exists());
        (self.next_index()..)
            .map(|i| Manifest::part_file(self.shard, i))
            .find(|f| !taken(f))
            .expect("a free index")
    }

    /// Whether a file name in a table directory is one this shard writes:
    /// `part-<tag>NNNNN.parquet` or a temporary of it (`super::temporary_name`).
    pub fn owns(shard: Option<Shard>, file: &str) -> bool {
        let name = match file.starts_with('.') {
            true => match super::temporary_of(file) {
                Some(n) => n,
                None => return false,
            },
            false => file,
        };
        let digits = name
            .strip_prefix("part-")
            .and_then(|r| r.strip_prefix(&Shard::tag(shard)))
            .and_then(|r| r.strip_suffix(".parquet"));
        digits.is_some_and(|d| d.len() >= 5 && d.bytes().all(|b| b.is_ascii_digit()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_are_owned_by_their_shard_alone() {
        let s = Some(Shard { k: 2, n: 3 });
        assert!(Manifest::owns(None, "part-00012.parquet"));
        assert!(Manifest::owns(
            None,
            ".part-00012.parquet.00c0ffee00c0ffee-3.tmp"
        ));
        // As earlier versions named them.
        assert!(Manifest::owns(None, ".part-00012.parquet.tmp"));
        assert!(!Manifest::owns(None, ".notes.tmp"));
        assert!(!Manifest::owns(None, "part-00012 (copy).parquet"));
        assert!(!Manifest::owns(None, "part-s02of03-00001.parquet"));
        assert!(Manifest::owns(s, "part-s02of03-00001.parquet"));
        assert!(!Manifest::owns(s, "part-s01of03-00001.parquet"));
        assert!(!Manifest::owns(s, "notes.parquet"));
        assert_eq!(
            Manifest::shard_of_part("part-s02of03-00001.parquet"),
            Some(s)
        );
        assert_eq!(Manifest::shard_of_part("part-00001.parquet"), Some(None));
        assert_eq!(Manifest::shard_of_part("part-s04of03-00001.parquet"), None);
        assert_eq!(
            Manifest::shard_of_part(".part-00001.parquet.00c0ffee00c0ffee-2.tmp"),
            None
        );
    }

    #[test]
    fn a_slurm_array_with_a_step_or_an_offset_maps_onto_every_shard() {
        let shard = |vars: [(&str, u64); 5]| {
            Shard::from_slurm(|name| {
                vars.iter()
                    .find(|(v, _)| name.ends_with(v))
                    .map(|(_, x)| x.to_string())
            })
        };
        let array = |id, min, max, step, count| {
            shard([
                ("ID", id),
                ("MIN", min),
                ("MAX", max),
                ("STEP", step),
                ("COUNT", count),
            ])
        };
        // --array=0-14:2: eight tasks, shards 1 to 8, each once.
        let ks: Vec<u32> = (0..=14)
            .step_by(2)
            .map(|id| array(id, 0, 14, 2, 8).unwrap().unwrap())
            .inspect(|s| assert_eq!(s.n, 8))
            .map(|s| s.k)
            .collect();
        assert_eq!(ks, (1..=8).collect::<Vec<_>>());
        // --array=5-7: an offset.
        assert_eq!(array(7, 5, 7, 1, 3).unwrap(), Some(Shard { k: 3, n: 3 }));
        // Not a task of the array, an uneven list, a missing variable.
        assert!(array(3, 0, 14, 2, 8).is_err());
        assert!(array(1, 1, 7, 1, 3).is_err(), "--array=1,3,7");
        let e = Shard::from_slurm(|name| (name == "SLURM_ARRAY_TASK_ID").then(|| "2".into()));
        assert!(e
            .unwrap_err()
            .to_string()
            .contains("SLURM_ARRAY_TASK_MIN is not set"));
        assert_eq!(Shard::from_slurm(|_| None).unwrap(), None);
    }

    #[test]
    fn the_next_part_never_reuses_a_listed_name() {
        let mut m = Manifest::new("x", "0".into(), None, 10);
        assert_eq!(m.next_part_file(), "part-00000.parquet");
        for i in [1, 2] {
            m.parts.push(Part {
                file: Manifest::part_file(None, i),
                ..Part::default()
            });
        }
        // Part 0 lost from the manifest: the next is 3, not 2.
        assert_eq!(m.next_part_file(), "part-00003.parquet");
        let s = Some(Shard { k: 1, n: 2 });
        let mut m = Manifest::new("x", "0".into(), s, 5);
        m.parts.push(Part {
            file: Manifest::part_file(s, 7),
            ..Part::default()
        });
        assert_eq!(m.next_part_file(), "part-s01of02-00008.parquet");
    }
}
