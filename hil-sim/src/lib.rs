//! # hil-sim — the world and the host side of the planner link (std)
//!
//! ```text
//! scenario (TOML) ─▶ World ─ observe ─▶ TickInput ─▶ Link ─▶ planner (own process, board, or
//!                      ▲                                      in-process Server)
//!                      └──── advance ◀── commands ◀── TickOutput ◀┘
//! ```
//!
//! Modules by role, bottom up; each uses only those above it in this list:
//! - [`stats`]: streaming statistics in bounded memory (percentiles, means), for the session's
//!   pacing and the reports;
//! - [`mission`]: the mission's fields as written in scenario and problem files, one serde type;
//! - [`scenario`]: scenario files, their validation, the built-in scenarios;
//! - [`world`]: targets, robots, sensors, the zones' attacks (the truth the planner never sees);
//! - [`risk`]: the planner variants judged ([`risk::baseline`]: risk-aware, risk-neutral,
//!   worst-case) and the exact probability of each robot's move being attacked
//!   ([`risk::exact`], quadrature);
//! - [`link`]: links to the planner (in-process, pty, serial device, QEMU), all through
//!   `protocol`, their byte ports and the fault injector on them;
//! - [`session`]: the session with the planner (Hello, Config), the tick loop, its failsafe, the
//!   host-side EKF mirror, and the run's log;
//! - [`report`]: summary.json, ticks.csv, targets.csv, events.csv ([`report::output`]), the
//!   figures that compare runs ([`report::metrics`]), the figures, PNG, SVG and GIF
//!   ([`report::plot`]), and a run folder read back for them ([`report::run_folder`]);
//! - [`study`]: the paper's Fig. 2 and 3 as rows of runs ([`study::experiment`]), Monte Carlo
//!   over seeds ([`study::sweep`]).
#![deny(unsafe_code)]

pub mod link;
pub mod mission;
pub mod report;
pub mod risk;
pub mod scenario;
pub mod session;
pub mod stats;
pub mod study;
pub mod world;
