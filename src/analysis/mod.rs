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

/// The tables `output::write_index` writes beside the manifests: the
/// cells, and where the sweep trains populations, their lineage.
pub fn index_tables(
    out: &std::path::Path,
    sweep: &crate::sweep::Sweep,
) -> Vec<(&'static str, arrow_array::RecordBatch)> {
    let mut tables = vec![(crate::output::CELLS, summary::cells_table_of(out, sweep))];
    if sweep.groups.iter().any(|g| g.pbt.is_some()) {
        let populations = crate::output::Dataset::open(out)
            .map(|data| lineage::populations(&data))
            .unwrap_or_default();
        tables.push((
            crate::output::LINEAGE,
            lineage::table(&populations, sweep.steps),
        ));
    }
    tables
}
