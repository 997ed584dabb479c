//! The planner's f32 code-generation entry points: the top floor, above the solver and the
//! tick.
//!
//! A per-package opt-level does not reach generic code, which is compiled in the crate that
//! instantiates it (the firmware, built for size). So [`Kernel`]'s f32 methods are
//! non-generic, `#[inline(never)]` functions of this crate: the firmware's
//! `[profile.release.package.planner] opt-level = 2` (firmware/mcu/Cargo.toml) compiles the
//! solve, the EKF and the problem build for speed and nothing else. The f64 methods are
//! `#[inline(always)]`: on the host everything is built alike.
//!
//! [`Planner`] and [`Server`](crate::serve::Server) call the solve and the tick through this
//! trait; the scalar trait [`Real`] below depends on nothing in the crate.

use crate::problem::Problem;
use crate::solver::{Settings, Solution, SolveError, Solver};
use crate::tick::{Planner, TickError, TickOutput};
use crate::Real;

/// A scalar type with the planner's entry points compiled for it ([`Real`] plus the solve
/// and the wire tick).
pub trait Kernel: Real {
    /// [`Solver::solve_warm`] for this type (what [`Planner::tick_from`] calls).
    #[doc(hidden)]
    fn solve_warm(
        solver: &mut Solver<Self>,
        p: &Problem<Self>,
        warm: &[Self],
        settings: &Settings<Self>,
    ) -> Result<Solution<Self>, SolveError>;

    /// [`Planner::tick_from`] on a wire TickInput, converted entry by entry (what
    /// [`Server`](crate::serve::Server) calls).
    #[doc(hidden)]
    fn tick_wire(
        planner: &mut Planner<Self>,
        seq: u32,
        t: &protocol::TickInput,
    ) -> Result<TickOutput<Self>, TickError>;
}

/// The two implementations differ only in their inline attribute (module docs).
macro_rules! kernel {
    ($t:ty, $inline:meta) => {
        impl Kernel for $t {
            #[$inline]
            fn solve_warm(
                solver: &mut Solver<Self>,
                p: &Problem<Self>,
                warm: &[Self],
                settings: &Settings<Self>,
            ) -> Result<Solution<Self>, SolveError> {
                solver.solve_warm(p, warm, settings)
            }

            #[$inline]
            fn tick_wire(
                planner: &mut Planner<Self>,
                seq: u32,
                t: &protocol::TickInput,
            ) -> Result<TickOutput<Self>, TickError> {
                crate::wire::tick_on_wire_input(planner, seq, t)
            }
        }
    };
}

kernel!(f64, inline(always));
kernel!(f32, inline(never));
