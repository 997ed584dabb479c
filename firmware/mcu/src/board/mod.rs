//! Board support, one module per board feature. Each exports the same names:
//!
//! - `Board::init() -> Board` with public fields `uart` (embedded-io `Read + Write`, error type
//!   `Infallible`: line noise is the protocol decoder's business) and `clock` (a
//!   [`planner::serve::CostClock`]);
//! - [`CostClock`], the clock's type, whose counts are what `Telemetry.cost` carries;
//! - `fail() -> !`: report and stop after the tick loop returned; `done() -> !`: stop after a
//!   program that finishes (QEMU exits with status 0).

#[cfg(feature = "nucleo-f446re")]
mod nucleo_f446re;
#[cfg(feature = "qemu")]
mod qemu;

#[cfg(feature = "nucleo-f446re")]
pub use nucleo_f446re::*;
#[cfg(feature = "qemu")]
pub use qemu::*;
