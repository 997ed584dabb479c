//! Studies made of many runs.
//!
//! - [`experiment`]: the paper's Fig. 2 and 3 as rows of runs, and their tables;
//! - [`sweep`]: Monte Carlo over seeds, per planner variant, with paired differences.

pub mod experiment;
pub mod sweep;
