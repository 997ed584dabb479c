//! # planner — the risk-aware multi-robot tracking planner (no_std, no alloc)
//!
//! Every tick it chooses each robot's next velocity command so that the targets' estimation
//! uncertainty after the next measurement is small, the control effort is small, and the
//! probability that a robot is attacked in an uncertain danger zone stays below ε. The method is
//! Liu et al., "Risk-Aware Multi-Robot Target Tracking with Dangerous Zones"; equation numbers
//! in the docs refer to it.
//!
//! ```text
//! min_u  w1·Σ_j tr P_j⁺(y) + w2·Σ_i ‖u_i‖                       (eq. 14a)
//! s.t.   y_i = x_i + dt·u_i,  |u_ik| ≤ u_max                     (eq. 14b)
//!        g_l(y_i) ≥ 0   sensing zones, chance ≤ ε₁               (eq. 11, 14c)
//!        h_k(y_i) ≥ 0   communication zones, chance ≤ 1 − ε₂     (eq. 13, 14d)
//!        ‖y_i − y_j‖ ≥ d_min,  y in the workspace
//! ```
//!
//! Modules, bottom up (each uses only those above it, but for [`kernel`], see there):
//! - [`capacity`] and the scalar trait [`Real`]: the ground floor, depending on nothing;
//! - [`linalg`]: packed symmetric matrices and their Cholesky factorisation;
//! - [`model`]: the configuration (robots, sensor, targets, zones, weights) and its validation;
//! - [`retreat`]: a robot's own failsafe without a command (hold, or retreat from the zones),
//!   and how a robot applies a command within its limits;
//! - [`measurement`]: the range–bearing sensor, its information and derivatives;
//! - [`ekf`]: one extended Kalman filter per target;
//! - [`estimate`]: the filter bank of a tick (predict to the input's time, apply the
//!   measurements that pass the entry checks), shared by the planner and the host's mirror;
//! - [`belief`]: each zone's centre conditioned on the reported attacks (`belief =
//!   "posterior"`, feature `belief`), which [`risk`] plans with beside the prior;
//! - [`erfinv`] and [`risk`]: the chance constraints (eqs. 8–13);
//! - [`problem`]: one tick's problem: objective, constraints, exact derivatives;
//! - [`screening`]: the constraints a solve can leave out (they cannot become active);
//! - [`solver`]: the primal-dual interior-point solver (iterates strictly feasible and inside
//!   the command box);
//! - [`infeasible`]: an infeasible tick's least violation, refined robot by robot;
//! - [`tick`]: the planner state and the tick (`inputs → commands + telemetry`);
//! - [`wire`]: the Config and the tick input parsed from, and emitted to, the wire protocol;
//! - [`kernel`]: the f32 entry points of the solve and the tick (compiled in this crate; the
//!   tick calls the solve through it, the server the tick);
//! - [`serve`]: the firmware's tick loop over the wire protocol, shared by host, QEMU and boards.
//!
//! Generic over [`Real`]: `f32` on the MCU, `f64` on the host ([`Kernel`] where it solves).
//! Capacities are compile-time ([`capacity`]); no function allocates, and no function panics on
//! any input (bad input is a typed error or a status).
#![no_std]
#![deny(unsafe_code)]
// The firmware path: no unwrap, expect or panic in library code (tests may).
#![cfg_attr(
    not(test),
    warn(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]
// Dense linear algebra reads best with explicit indices.
#![allow(clippy::needless_range_loop)]
// `!(x > 0)` is deliberate throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod belief;
pub mod capacity;
pub mod ekf;
pub mod erfinv;
pub mod estimate;
pub mod infeasible;
pub mod kernel;
pub mod linalg;
pub mod measurement;
pub mod model;
pub mod problem;
mod real;
#[cfg(feature = "rescue")]
pub mod rescue;
pub mod retreat;
pub mod risk;
pub mod screening;
pub mod serve;
pub mod solver;
pub mod tick;
pub mod wire;

pub use kernel::Kernel;
pub use real::Real;
