//! Test helpers shared across the vigil crates. Dev-only: members take it as a
//! dev-dependency, the cargo-fuzz crates (`firmware/planner/fuzz`, `protocol/fuzz`) by path.
//!
//! - [`protocol_fuzz`], [`planner_fuzz`]: the fuzz targets' properties, one `check_…` function
//!   per target. The fuzz targets and their proptest equivalents (`protocol/tests/fuzz_props.rs`,
//!   `firmware/planner/tests/fuzz_props.rs`) call the same functions (docs/FUZZING.md).
//! - [`seeds`]: the fuzz seed corpora as a regression test.
//! - [`splitmix`]: a tiny seeded generator for the corruption and forgery tests.
//! - [`session`]: a TickInput for the wire-session tests.
//! - [`scenario`]: closed-loop tick sequences (the planner's benches, example and tick tests,
//!   the soak test, the firmware's QEMU session test).
//! - [`instances`]: random solver instances (the planner's solver tests, hil-sim's exact-risk
//!   test).
//! - [`derivatives`]: the objective's derivatives against central differences.
//!
//! Features: `planner` (default) enables [`planner_fuzz`]; `random` (default) enables
//! [`scenario`] and [`instances`]. The protocol fuzz crate takes neither, the planner fuzz crate
//! only `planner`, so neither builds more than its properties need.

pub mod protocol_fuzz;
pub mod seeds;
pub mod session;
pub mod splitmix;

#[cfg(feature = "planner")]
pub mod derivatives;
#[cfg(feature = "planner")]
pub mod planner_fuzz;

#[cfg(feature = "random")]
pub mod instances;
#[cfg(feature = "random")]
pub mod scenario;
