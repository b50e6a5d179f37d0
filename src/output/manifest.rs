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

impl Shard {
    /// Whether a trial belongs to this shard: trial ids are dealt round-robin,
    /// so every cell's replicates spread evenly over the shards.
    pub fn holds(&self, trial_id: u64) -> bool {
        trial_id % u64::from(self.n) == u64::from(self.k - 1)
    }

    /// The prefix of this shard's file names, e.g. `s03of08-`.
    fn tag(shard: Option<Shard>) -> String {
        match shard {
            None => String::new(),
            Some(s) => format!("s{:02}of{:02}-", s.k, s.n),
        }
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

/// The xxh3-64 checksum of `bytes`, as 16 hex digits.
pub fn xxh3(bytes: &[u8]) -> String {
    format!("{:016x}", twox_hash::XxHash3_64::oneshot(bytes))
}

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
    /// Where, when (Unix seconds) and by which engine version it was
    /// written; empty in manifests from before they were recorded.
    #[serde(default)]
    pub host: String,
    #[serde(default)]
    pub written: u64,
    #[serde(default)]
    pub engine: String,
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
        if table == super::TRIALS {
            &self.trials_sum
        } else {
            &self.curves_sum
        }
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
    /// An empty manifest of `shard` of a sweep.
    pub fn new(name: &str, sweep_xxh3: String, shard: Option<Shard>, trials: usize) -> Manifest {
        Manifest {
            format: FORMAT,
            sweep: name.to_string(),
            sweep_xxh3,
            shard,
            trials,
            parts: Vec::new(),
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

    /// Whether a file name in a results directory is a manifest, of any shard.
    pub fn is_manifest(name: &str) -> bool {
        name.starts_with("manifest") && name.ends_with(".json")
    }

    /// The manifest of `shard` under `out`, if one was written.
    pub fn load(out: &Path, shard: Option<Shard>) -> anyhow::Result<Option<Manifest>> {
        Manifest::read(&Manifest::path(out, shard))
    }

    /// The manifest at `path`, if there is a file.
    /// It must be of the shard its file name says, and list each part once,
    /// by a name its shard writes (never a path elsewhere).
    pub fn read(path: &Path) -> anyhow::Result<Option<Manifest>> {
        let damaged = |why: String| -> anyhow::Error {
            InputError::new(format!(
                "{}: {why}; the manifest is damaged: rerun that shard with --force",
                path.display()
            ))
            .into()
        };
        match std::fs::read(path) {
            Ok(bytes) => {
                let format = serde_json::from_slice::<Format>(&bytes)
                    .map_err(|e| damaged(format!("not a valid manifest ({e})")))?
                    .format;
                if format != FORMAT {
                    return Err(InputError::new(format!(
                        "{}: written by {} hfsweep (manifest format {format}; this one reads {FORMAT}), whose trials have other ids and seeds; its Parquet files stay readable by any tool, but to continue or summarise the sweep here rerun it into another --out",
                        path.display(),
                        if format < FORMAT { "an earlier" } else { "a later" }
                    ))
                    .into());
                }
                let m: Manifest = serde_json::from_slice(&bytes)
                    .map_err(|e| damaged(format!("not a valid manifest ({e})")))?;
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
                if name.as_deref() != Some(Manifest::file_name(m.shard).as_str()) {
                    return Err(damaged(format!(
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
                        return Err(damaged(format!(
                            "lists a part named {:?}, not a name its shard writes",
                            part.file
                        )));
                    }
                    if !files.insert(part.file.as_str()) {
                        return Err(damaged(format!("lists the part {} twice", part.file)));
                    }
                }
                Ok(Some(m))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(InputError::new(format!(
                "{}: cannot read the manifest: {e}",
                path.display()
            ))
            .into()),
        }
    }

    /// Every manifest in `dir`, with its file name, in name order.
    pub fn all(dir: &Path) -> anyhow::Result<Vec<(String, Manifest)>> {
        let entries = std::fs::read_dir(dir).map_err(|e| {
            InputError::new(format!("{}: cannot read the directory: {e}", dir.display()))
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

    pub fn save(&self, out: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string(self)?;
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

    /// The name of this shard's part number `index`.
    pub fn part_file(shard: Option<Shard>, index: usize) -> String {
        format!("part-{}{index:05}.parquet", Shard::tag(shard))
    }

    /// The name of the next part: after every part listed, so that no
    /// listed part is ever overwritten.
    pub fn next_part_file(&self) -> String {
        let next = self
            .parts
            .iter()
            .map(|p| p.index().map_or(self.parts.len(), |i| i + 1))
            .max()
            .unwrap_or(0)
            .max(self.parts.len());
        Manifest::part_file(self.shard, next)
    }

    /// Whether a file name in a table directory is one this shard writes:
    /// `part-<tag>NNNNN.parquet` or its temporary `.part-<tag>NNNNN.parquet.tmp`.
    pub fn owns(shard: Option<Shard>, file: &str) -> bool {
        let name = match file.strip_prefix('.') {
            Some(hidden) => match hidden.strip_suffix(".tmp") {
                Some(n) => n,
                None => return false,
            },
            None => file,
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
        assert!(Manifest::owns(None, ".part-00012.parquet.tmp"));
        assert!(!Manifest::owns(None, "part-00012 (copy).parquet"));
        assert!(!Manifest::owns(None, "part-s02of03-00001.parquet"));
        assert!(Manifest::owns(s, "part-s02of03-00001.parquet"));
        assert!(!Manifest::owns(s, "part-s01of03-00001.parquet"));
        assert!(!Manifest::owns(s, "notes.parquet"));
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
