//! # hil-sim — the world and the host side of the planner link (std)
//!
//! ```text
//! scenario (TOML) ─▶ World ─ observe ─▶ TickInput ─▶ Link ─▶ planner (own process, board, or
//!                      ▲                                      in-process Server)
//!                      └──── advance ◀── commands ◀── TickOutput ◀┘
//! ```
//!
//! - [`mission`]: the mission's fields as written in scenario and problem files, one serde type;
//! - [`scenario`]: scenario files, their validation, the built-in scenarios;
//! - [`baseline`]: the planner variants (risk-aware, risk-neutral, worst-case);
//! - [`exact_risk`]: the exact probability of each robot's move being attacked (quadrature);
//! - [`world`]: targets, robots, sensors, the zones' attacks (the truth the planner never sees).
//! - [`fault`]: fault injection (drop, corrupt, duplicate, delay, outage) on a link's bytes;
//! - [`link`]: links to the planner (in-process, pty, serial device), all through `protocol`;
//! - [`run`]: the session and the tick loop, faults and failsafes, the host-side EKF mirror;
//! - [`metrics`]: the figures that compare runs; [`experiment`]: the paper's Fig. 2 and 3 as
//!   rows of runs; [`sweep`]: Monte Carlo over seeds;
//! - [`output`]: summary.json, ticks.csv, targets.csv, events.csv; [`plot`]: the PNGs.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod baseline;
pub mod exact_risk;
pub mod experiment;
pub mod fault;
pub mod link;
pub mod metrics;
pub mod mission;
pub mod output;
pub mod plot;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod world;
