//! Results as Parquet datasets: `trials/part-NNNNN.parquet` and
//! `curves/part-NNNNN.parquet`, one part per batch, written so that a
//! reader never sees a half-written file.

pub mod manifest;
mod schema;
pub mod stats;
pub mod summary;

pub use schema::{curves_batch, trials_batch, CURVES, TRIALS};

use crate::sweep::InputError;
use anyhow::Context;
use arrow_array::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

/// What every part carries in its key-value metadata.
pub struct Provenance {
    pub sweep_source: String,
    pub backend: String,
}

fn properties(p: &Provenance) -> WriterProperties {
    let kv = |k: &str, v: &str| KeyValue::new(k.to_string(), v.to_string());
    WriterProperties::builder()
        .set_compression(Compression::ZSTD(
            ZstdLevel::try_new(3).expect("3 is a valid zstd level"),
        ))
        .set_key_value_metadata(Some(vec![
            kv("hfsweep.version", env!("CARGO_PKG_VERSION")),
            kv("hfsweep.backend", &p.backend),
            kv("hfsweep.sweep", &p.sweep_source),
        ]))
        .build()
}

/// Writes one part, `table/file`: to a hidden temporary name first, synced,
/// then renamed into place, so an interrupted run leaves only whole parts.
pub fn write_part(
    out: &Path,
    table: &str,
    file: &str,
    batch: &RecordBatch,
    p: &Provenance,
) -> anyhow::Result<()> {
    let dir = out.join(table);
    let path = dir.join(file);
    let tmp = dir.join(format!(".{file}.tmp"));
    let write = || -> anyhow::Result<()> {
        let f = File::create(&tmp)?;
        let mut writer = ArrowWriter::try_new(f, batch.schema(), Some(properties(p)))?;
        writer.write(batch)?;
        writer.into_inner()?.sync_all()?;
        fs::rename(&tmp, &path)?;
        File::open(&dir)?.sync_all()?;
        Ok(())
    };
    write().with_context(|| format!("writing {}", path.display()))
}

/// Writes a small file atomically (temporary name, sync, rename).
pub fn write_file_atomic(path: &Path, contents: &[u8]) -> anyhow::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.tmp"));
    let write = || -> anyhow::Result<()> {
        fs::write(&tmp, contents)?;
        File::open(&tmp)?.sync_all()?;
        fs::rename(&tmp, path)?;
        Ok(())
    };
    write().with_context(|| format!("writing {}", path.display()))
}

/// Reads every part of `table` under `dir`, in part order.
pub fn read_table(dir: &Path, table: &str) -> anyhow::Result<Vec<RecordBatch>> {
    let tdir = dir.join(table);
    let not_results = || {
        InputError::new(format!(
            "{} holds no `{table}/` of Parquet parts; is it an hfsweep output directory?",
            dir.display()
        ))
    };
    let mut parts: Vec<PathBuf> = fs::read_dir(&tdir)
        .map_err(|_| not_results())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|x| x == "parquet")
                && !p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        })
        .collect();
    parts.sort();
    if parts.is_empty() {
        return Err(not_results().into());
    }
    let mut batches = Vec::new();
    for part in parts {
        let file = File::open(&part).with_context(|| format!("opening {}", part.display()))?;
        let reader = ParquetRecordBatchReaderBuilder::try_new(file)
            .and_then(|b| b.build())
            .with_context(|| format!("reading {}", part.display()))?;
        for batch in reader {
            batches.push(batch.with_context(|| format!("reading {}", part.display()))?);
        }
    }
    Ok(batches)
}
