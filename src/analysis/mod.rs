//! What a results directory says: per-cell summaries and their comparisons
//! (`summary/`), the statistics they rest on (`stats`), the share of the
//! variance each swept key explains (`importance`), and a tuned sweep's
//! ladder and searches (`ladder`, `search`), and a trained population's
//! lineage (`lineage`). Read through `output::Dataset`;
//! nothing here writes a results directory.

pub mod importance;
pub mod ladder;
pub mod lineage;
pub mod search;
pub mod stats;
pub mod summary;
pub mod within;

/// The tables `output::write_index` writes beside the manifests, from the
/// results directory `out` as it stands: the cells, each with its figures
/// over the trials written (null before any: a fresh run), and where the
/// sweep trains populations, their lineage.
pub fn index_tables(
    out: &std::path::Path,
    sweep: &crate::sweep::Sweep,
) -> Vec<(&'static str, arrow_array::RecordBatch)> {
    let data = crate::output::Dataset::open(out).ok();
    let figures = data
        .as_ref()
        .and_then(|d| summary::summarize(d, summary::Options::default()).ok());
    let mut tables = vec![(
        crate::output::CELLS,
        summary::cells_table(sweep, figures.as_ref()),
    )];
    if sweep.groups.iter().any(|g| g.pbt.is_some()) {
        let populations = data.as_ref().map(lineage::populations).unwrap_or_default();
        tables.push((
            crate::output::LINEAGE,
            lineage::table(&populations, sweep.steps),
        ));
    }
    tables
}
