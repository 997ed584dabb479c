//! What a run leaves behind: its files, its figures of merit, its plots.
//!
//! - [`output`]: summary.json, ticks.csv, targets.csv, events.csv;
//! - [`stream`]: every output written as the run goes, in flat memory;
//! - [`foxglove`]: run.mcap, for Foxglove; [`live`]: its channels served over Foxglove's
//!   WebSocket protocol while the run goes on (`--live`);
//! - [`metrics`]: the figures that compare runs (clearances, in-zone fractions, traces);
//! - [`motion`]: motion quality (turns, accelerations, distances to targets, path lengths);
//! - [`plot`]: the figures (PNG and SVG) and the animated GIF;
//! - [`run_folder`]: a run folder read back for its figures (`vigil plot`);
//! - [`belief_plot`]: `belief.png`, each zone's belief ellipse over the run;
//! - [`run_risk`]: run-level risk (jam spells, the chance of being jammed again).

pub mod belief_plot;
pub mod foxglove;
pub mod live;
pub mod metrics;
pub mod motion;
pub mod output;
pub mod plot;
pub mod run_folder;
pub mod run_risk;
pub mod stream;

/// A count (ticks, robots, panels) as the `u32` the reports carry, saturating at `u32::MAX`
/// (about 13.6 years of 0.1 s ticks: never reached).
pub(crate) fn count_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}
