//! What a run leaves behind: its files, its figures of merit, its plots.
//!
//! - [`output`]: summary.json, ticks.csv, targets.csv, events.csv;
//! - [`metrics`]: the figures that compare runs (clearances, in-zone fractions, traces);
//! - [`plot`]: the PNGs.

pub mod metrics;
pub mod output;
pub mod plot;
