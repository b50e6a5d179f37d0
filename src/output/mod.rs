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
use arrow_array::{ArrayRef, RecordBatch};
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

/// Writes `path` whole or not at all: `write` fills a hidden temporary file
/// beside it, which is synced, renamed into place, and its directory synced,
/// so an interrupted run leaves only whole files.
fn replace_atomically(
    path: &Path,
    write: impl FnOnce(File) -> anyhow::Result<File>,
) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.tmp"));
    let replace = || -> anyhow::Result<()> {
        write(File::create(&tmp)?)?.sync_all()?;
        fs::rename(&tmp, path)?;
        File::open(dir)?.sync_all()?;
        Ok(())
    };
    replace().with_context(|| format!("writing {}", path.display()))
}

/// Writes one part, `table/file`, atomically.
pub fn write_part(
    out: &Path,
    table: &str,
    file: &str,
    batch: &RecordBatch,
    p: &Provenance,
) -> anyhow::Result<()> {
    replace_atomically(&out.join(table).join(file), |f| {
        let mut writer = ArrowWriter::try_new(f, batch.schema(), Some(properties(p)))?;
        writer.write(batch)?;
        Ok(writer.into_inner()?)
    })
}

/// Writes a small file atomically.
pub fn write_file_atomic(path: &Path, contents: &[u8]) -> anyhow::Result<()> {
    replace_atomically(path, |mut f| {
        std::io::Write::write_all(&mut f, contents)?;
        Ok(f)
    })
}

/// Column `name` of a batch of `table`, or an error naming both.
pub fn named<'a>(batch: &'a RecordBatch, table: &str, name: &str) -> anyhow::Result<&'a ArrayRef> {
    batch
        .column_by_name(name)
        .with_context(|| format!("the {table} table has no `{name}` column"))
}

/// Column `name` of a batch of `table`, as the array type hfsweep writes.
pub fn column<'a, T: 'static>(
    batch: &'a RecordBatch,
    table: &str,
    name: &str,
) -> anyhow::Result<&'a T> {
    let col = named(batch, table, name)?;
    col.as_any().downcast_ref::<T>().with_context(|| {
        format!(
            "the {table} table's column `{name}` has type {}, not the one hfsweep writes",
            col.data_type()
        )
    })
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
