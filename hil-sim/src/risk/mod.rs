//! The planner variants a run can use, and the exact risk every run is judged by.
//!
//! - [`baseline`]: the paper's risk-aware planner and the baselines it is compared with
//!   (risk-neutral, worst-case), as changes to the mission's Config;
//! - [`exact`]: the exact probability of each robot's planned move being attacked, under the
//!   scenario's zone distributions (quadrature), recorded every tick.

pub mod baseline;
pub mod exact;
