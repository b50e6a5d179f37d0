//! hfsweep: dense sweeps of human-feedback actor-critic trials.
//!
//! Data flows one way: a sweep file ([`sweep`]) becomes trials, a
//! [`backend`] runs them on the model ([`model`]), and [`output`] writes
//! and reads the results.

pub mod analysis;
pub mod answers;
pub mod backend;
pub mod bench;
pub mod check;
pub mod cost;
pub mod error;
pub mod fit;
pub mod hold;
pub mod memory;
pub mod merge;
pub mod model;
pub mod output;
pub mod plan;
pub mod plot;
pub mod progress;
pub mod repair;
pub mod report;
pub mod run;
pub mod streams;
pub mod sweep;
pub mod table;
pub mod twin;
