//! # hil-sim — the world and the host side of the planner link (std)
//!
//! ```text
//! scenario (TOML) ─▶ World ─ observe ─▶ TickInput ─▶ Link ─▶ planner (own process, board, or
//!                      ▲                                      in-process Server)
//!                      └──── advance ◀── commands ◀── TickOutput ◀┘
//! ```
//!
//! - [`scenario`]: scenario files, their validation, the built-in scenarios;
//! - [`world`]: targets, robots, sensors, the zones' attacks (the truth the planner never sees).
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod scenario;
pub mod world;
