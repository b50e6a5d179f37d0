//! Which trials a results directory holds: one manifest per shard, rewritten
//! atomically after each batch's parts are in place. A part the manifest does
//! not list (a crash between the part and the manifest) is not a result: a
//! resumed run deletes it and runs its trials again.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    pub sweep: String,
    pub shard: Option<Shard>,
    /// Trials this shard (or the whole sweep) holds.
    pub trials: usize,
    pub parts: Vec<Part>,
}

impl Manifest {
    pub fn path(out: &Path, shard: Option<Shard>) -> PathBuf {
        match shard {
            None => out.join("manifest.json"),
            Some(s) => out.join(format!(
                "manifest-{}json",
                Shard::tag(Some(s)).replace('-', ".")
            )),
        }
    }

    /// Whether a file name in a results directory is a manifest, of any shard.
    pub fn is_manifest(name: &str) -> bool {
        name.starts_with("manifest") && name.ends_with(".json")
    }

    /// The manifest of `shard` under `out`, if one was written.
    pub fn load(out: &Path, shard: Option<Shard>) -> anyhow::Result<Option<Manifest>> {
        let path = Manifest::path(out, shard);
        match std::fs::read(&path) {
            Ok(bytes) => Ok(Some(serde_json::from_slice(&bytes).map_err(|e| {
                anyhow::anyhow!(
                    "{}: not a valid manifest ({e}); rerun with --force",
                    path.display()
                )
            })?)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(anyhow::anyhow!("{}: {e}", path.display())),
        }
    }

    pub fn save(&self, out: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string(self)?;
        super::write_file_atomic(&Manifest::path(out, self.shard), text.as_bytes())
    }

    /// The name of this shard's part number `index`.
    pub fn part_file(shard: Option<Shard>, index: usize) -> String {
        format!("part-{}{index:05}.parquet", Shard::tag(shard))
    }

    /// Whether a file name in a table directory is one of this shard's parts
    /// (or their temporary files).
    pub fn owns(shard: Option<Shard>, file: &str) -> bool {
        let name = file.trim_start_matches('.');
        let rest = match name.strip_prefix("part-") {
            Some(r) => r,
            None => return false,
        };
        match shard {
            None => rest.starts_with(|c: char| c.is_ascii_digit()),
            Some(s) => rest.starts_with(&Shard::tag(Some(s))),
        }
    }
}
