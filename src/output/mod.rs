//! Results as Parquet datasets: `trials/part-NNNNN.parquet` and
//! `curves/part-NNNNN.parquet`, one part per batch, written so that a
//! reader never sees a half-written file.

mod dataset;
mod decisions;
pub mod dir;
pub mod feedback;
pub mod lock;
pub mod manifest;
mod schema;

pub use dataset::{check_values, held_trials, holds_listed, plural, quoted, Dataset};
pub use feedback::{FEEDBACK, PATHS};
pub use manifest::FileSum;
pub(crate) use schema::text_value;
pub use schema::{
    cells_batch, curves_batch, curves_markdown, trials_batch, CELLS, CURVES, SCHEMA_VERSION, TRIALS,
};

use crate::sweep::{InputError, Sweep};
use anyhow::Context;
use arrow_array::{ArrayRef, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use std::fs::{self, File};
use std::path::Path;

/// Every table a part may have a file in: the trials and curves always,
/// the feedback log's two where its trials record their feedback.
pub const TABLES: [&str; 4] = [TRIALS, CURVES, FEEDBACK, PATHS];

/// The tables a part has a file in, a run writes or a merge writes: all of
/// `TABLES` where there is a feedback log (`logs`), else the first two.
pub fn tables(logs: bool) -> &'static [&'static str] {
    match logs {
        true => &TABLES,
        false => &TABLES[..2],
    }
}

/// What every part carries in its key-value metadata. The sweep's text is
/// kept once, in `sweep.toml`; a part carries what its trials share (`Sweep::id`).
pub struct Provenance {
    pub sweep_xxh3: String,
    pub backend: String,
    /// The keys the sweep varies, comma-separated.
    pub varying: String,
    /// The backend's trace cutoff, where its results depend on one.
    pub trace_cutoff: Option<f64>,
}

impl Provenance {
    pub fn new(sweep: &Sweep, backend: String, trace_cutoff: Option<f64>) -> Provenance {
        Provenance {
            sweep_xxh3: sweep.id(),
            backend,
            varying: sweep.varying().join(","),
            trace_cutoff,
        }
    }
}

/// The key of a part's metadata that holds its trace cutoff, if it has one.
pub const CUTOFF_KEY: &str = "hfsweep.trace_cutoff";

/// The key of a part's metadata that names its sweep.
pub const SWEEP_KEY: &str = "hfsweep.sweep_xxh3";

fn properties(p: &Provenance) -> WriterProperties {
    let kv = |k: &str, v: &str| KeyValue::new(k.to_string(), v.to_string());
    let mut keys = vec![
        kv("hfsweep.version", env!("CARGO_PKG_VERSION")),
        kv("hfsweep.backend", &p.backend),
        kv(SWEEP_KEY, &p.sweep_xxh3),
        kv("hfsweep.varying", &p.varying),
        kv("hfsweep.schema_version", &SCHEMA_VERSION.to_string()),
    ];
    keys.extend(p.trace_cutoff.map(|c| kv(CUTOFF_KEY, &c.to_string())));
    WriterProperties::builder()
        .set_compression(Compression::ZSTD(
            ZstdLevel::try_new(3).expect("3 is a valid zstd level"),
        ))
        .set_key_value_metadata(Some(keys))
        .build()
}

/// The hidden temporary name under which `name` is written: unique to this
/// writer (a random number drawn once per process, as pids repeat across
/// hosts and containers, and a count of its writes), so that writers of one
/// file in one directory (shards writing `cells.parquet`, two reports) never
/// rename each other's.
pub fn temporary_name(name: &str) -> String {
    static WRITER: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let writer = WRITER.get_or_init(rand::random::<u64>);
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!(".{name}.{writer:016x}-{n}.tmp")
}

/// The directory a file of a results directory is in, for messages (`.` for
/// a bare name).
pub(crate) fn parent(path: &Path) -> std::path::PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    }
}

/// The longest temporary name of `name`, for the checks of path lengths.
pub fn longest_temporary(name: &str) -> String {
    format!(".{name}.{:016x}-{}.tmp", u64::MAX, u64::MAX)
}

/// The name a temporary file stands in for: one of [`temporary_name`]'s, or
/// `.NAME.tmp` as earlier versions wrote them.
pub fn temporary_of(file: &str) -> Option<&str> {
    let inner = file.strip_prefix('.')?.strip_suffix(".tmp")?;
    let ours = inner.rsplit_once('.').filter(|(_, writer)| {
        writer.split_once('-').is_some_and(|(w, n)| {
            w.len() == 16
                && w.bytes().all(|b| b.is_ascii_hexdigit())
                && !n.is_empty()
                && n.bytes().all(|b| b.is_ascii_digit())
        })
    });
    Some(ours.map_or(inner, |(name, _)| name)).filter(|name| !name.is_empty())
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
    let tmp = dir.join(temporary_name(name));
    let replace = || -> anyhow::Result<()> {
        let file = File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        write(file)?
            .sync_all()
            .with_context(|| format!("syncing {}", tmp.display()))?;
        fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        File::open(dir)
            .and_then(|d| d.sync_all())
            .with_context(|| format!("syncing the directory {}", dir.display()))
    };
    let result = replace();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// Writes one part, `table/file`, atomically; returns its size and checksum
/// for the manifest.
pub fn write_part(
    out: &Path,
    table: &str,
    file: &str,
    batch: &RecordBatch,
    p: &Provenance,
) -> anyhow::Result<FileSum> {
    let bytes = parquet_bytes(batch, Some(properties(p)))?;
    write_file_atomic(&out.join(table).join(file), &bytes)?;
    Ok(FileSum::of(&bytes))
}

/// The file beside the manifest that says, for any reader, what the
/// directory holds: its sweep, engine and schema version.
pub const DATASET_JSON: &str = "dataset.json";

/// What a reader is told where `write_index` failed: the results stand.
pub fn index_warning(out: &Path, e: &anyhow::Error) -> String {
    format!(
        "{}: the trials are written, but {CELLS} (or {LINEAGE}) and {DATASET_JSON} could not be updated ({e:#}); `hfsweep summarize` reads the trials themselves",
        out.display()
    )
}

/// Writes what describes the directory as a whole, each file atomically:
/// `dataset.json`, the metadata each part carries, then the tables
/// `tables` makes once it is written (`analysis::index_tables`): the cells
/// table, `cells.parquet` (the sweep's cells as they stand, a grown sweep
/// rewrites it, with each one's figures over the trials written when it is
/// written: a run writes it as it starts and ends, a merge as it ends), and
/// for a sweep that trains populations, `lineage.parquet`, made from the
/// decisions the manifests keep.
pub fn write_index(
    out: &Path,
    sweep: &Sweep,
    p: &Provenance,
    tables: impl FnOnce() -> Vec<(&'static str, RecordBatch)>,
) -> anyhow::Result<()> {
    let mut listed = serde_json::json!({"trials": "trials/*.parquet", "curves": "curves/*.parquet", "cells": CELLS});
    if sweep.groups.iter().any(|g| g.pbt.is_some()) {
        listed["lineage"] = LINEAGE.into();
    }
    if sweep.records() {
        listed["feedback"] = "feedback/*.parquet".into();
        listed["paths"] = "paths/*.parquet".into();
    }
    let about = serde_json::json!({
        "sweep": sweep.name,
        "sweep_xxh3": p.sweep_xxh3,
        "seed": sweep.seed,
        "steps": sweep.steps,
        "bin_steps": sweep.bin_steps,
        "varying": sweep.varying(),
        "engine": env!("CARGO_PKG_VERSION"),
        "schema_version": SCHEMA_VERSION,
        "tables": listed,
    });
    let text = serde_json::to_string_pretty(&about).expect("JSON of strings and numbers") + "\n";
    write_file_atomic(&out.join(DATASET_JSON), text.as_bytes())?;
    // The tables come last: as a run starts, its batches follow at once.
    for (name, batch) in tables() {
        write_file_atomic(
            &out.join(name),
            &parquet_bytes(&batch, Some(properties(p)))?,
        )?;
    }
    Ok(())
}

/// `batch` as a Parquet file's bytes, written with `properties` (or the
/// writer's defaults).
pub(crate) fn parquet_bytes(
    batch: &RecordBatch,
    properties: Option<WriterProperties>,
) -> anyhow::Result<Vec<u8>> {
    let mut writer = ArrowWriter::try_new(Vec::new(), batch.schema(), properties)?;
    writer.write(batch)?;
    Ok(writer.into_inner()?)
}

/// The lineage of a sweep's populations, beside `cells.parquet`.
pub const LINEAGE: &str = "lineage.parquet";

/// Writes a small file atomically.
pub fn write_file_atomic(path: &Path, contents: &[u8]) -> anyhow::Result<()> {
    replace_atomically(path, |mut f| {
        std::io::Write::write_all(&mut f, contents)
            .with_context(|| format!("writing {}", path.display()))?;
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

/// Reads every listed part of `table` under `dir` (see [`Dataset`]).
pub fn read_table(dir: &Path, table: &str) -> anyhow::Result<Vec<RecordBatch>> {
    Dataset::open(dir)?.read(table)
}

/// Reads one Parquet file already in memory; `path` names it in errors.
pub fn read_parquet(path: &Path, bytes: &bytes::Bytes) -> anyhow::Result<Vec<RecordBatch>> {
    let reader = ParquetRecordBatchReaderBuilder::try_new(bytes.clone())
        .and_then(|b| b.build())
        .map_err(|e| {
            InputError::in_origin(path.display(), format!("not a readable Parquet file ({e})"))
        })?;
    reader
        .map(|b| {
            b.map_err(|e| {
                InputError::in_origin(path.display(), format!("not a readable Parquet file ({e})"))
                    .into()
            })
        })
        .collect()
}

/// The sweep checksum in a Parquet file's metadata: `hfsweep.sweep_xxh3`.
pub fn part_sweep_id(bytes: &bytes::Bytes) -> Option<String> {
    key_of(
        ParquetRecordBatchReaderBuilder::try_new(bytes.clone()).ok()?,
        SWEEP_KEY,
    )
}

/// As [`part_sweep_id`], of a file, reading only its footer; `None` if it
/// is not a Parquet file hfsweep wrote (or cannot be read).
pub fn file_sweep_id(path: &Path) -> Option<String> {
    file_key(path, SWEEP_KEY)
}

/// A float as the JSON answers write it: a number where finite, else the
/// string `"inf"`, `"-inf"` or `"nan"` (docs/OUTPUT.md). JSON has no such
/// numbers, and `null` would read as a missing value, which a mean then
/// drops: `--failures worst` gives infinite errors that must count.
pub fn json_float(x: f64) -> serde_json::Value {
    match serde_json::Number::from_f64(x) {
        Some(n) => serde_json::Value::Number(n),
        None if x.is_nan() => "nan".into(),
        None if x > 0.0 => "inf".into(),
        None => "-inf".into(),
    }
}

/// A key of a Parquet file's key-value metadata, reading only its footer.
pub fn file_key(path: &Path, key: &str) -> Option<String> {
    key_of(
        ParquetRecordBatchReaderBuilder::try_new(open_file(path).ok()?).ok()?,
        key,
    )
}

/// Whether `path` is a regular file that is not whole Parquet: a part cut
/// short as it was written (or anything else in its place).
pub fn is_cut_short(path: &Path) -> bool {
    open_file(path).is_ok_and(|f| ParquetRecordBatchReaderBuilder::try_new(f).is_err())
}

/// Opens `path` if it is a regular file (or a link to one). A directory, a
/// FIFO or a socket in the place of a part or a manifest is an error of
/// kind `InvalidInput` that names it, never opened: a FIFO would block.
pub fn open_file(path: &Path) -> std::io::Result<File> {
    let kind = fs::metadata(path)?.file_type();
    if !kind.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} is in its place, not a file", kind_name(kind)),
        ));
    }
    File::open(path)
}

/// As `std::fs::read`, of a regular file only ([`open_file`]).
pub fn read_file(path: &Path) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut open_file(path)?, &mut bytes)?;
    Ok(bytes)
}

/// What a user does about a part or manifest that [`read_file`] could not
/// read with `e` (other than its being missing).
pub fn unreadable_remedy(e: &std::io::Error) -> &'static str {
    match e.kind() {
        std::io::ErrorKind::InvalidInput => "move it out of the results directory",
        std::io::ErrorKind::PermissionDenied => "give this user permission to read it",
        _ => "check the disk it is on",
    }
}

fn kind_name(kind: fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return "a FIFO";
        }
        if kind.is_socket() {
            return "a socket";
        }
        if kind.is_block_device() || kind.is_char_device() {
            return "a device";
        }
    }
    match kind.is_dir() {
        true => "a directory",
        false => "something other than a file",
    }
}

fn key_of<T: parquet::file::reader::ChunkReader>(
    reader: ParquetRecordBatchReaderBuilder<T>,
    key: &str,
) -> Option<String> {
    let kv = reader.metadata().file_metadata().key_value_metadata()?;
    kv.iter().find(|e| e.key == key)?.value.clone()
}
