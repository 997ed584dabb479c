//! Serial wire protocol between the world and the planner (see `SPEC.md`).
#![no_std]
#![deny(unsafe_code)]
