//! What a results directory says: per-cell summaries and their comparisons
//! (`summary/`), the statistics they rest on (`stats`), the share of the
//! variance each swept key explains (`importance`), and a tuned sweep's
//! ladder and searches (`ladder`, `search`). Read through `output::Dataset`;
//! nothing here writes a results directory.

pub mod importance;
pub mod ladder;
pub mod search;
pub mod stats;
pub mod summary;
pub mod within;
