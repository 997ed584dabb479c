//! A step-by-step record of each solve (the planner's feature `trace`, host only, needs std):
//! which start it took, and per Newton iteration the barrier parameter, the residual, the
//! step lengths tried and the iterate's commands. It is the input of the replay example
//! `tests/examples/solve_trace.rs`, which says where a warm tick's iterations go
//! (docs/PERFORMANCE.md, "Where a warm tick's iterations go").
//!
//! Without the feature nothing is recorded and nothing is compiled: the solver's calls are
//! its `trace!` macro (solver/mod.rs), which then expands to nothing.

use crate::capacity::MAX_VARS;

/// One recorded step of a solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// A solve starts: `warm` if it reuses the previous solve's multipliers, with μ₀ `mu0`.
    Start {
        /// The previous tick's multipliers are reused.
        warm: bool,
        /// μ₀.
        mu0: f64,
    },
    /// The warm start's repair ran (`repair`): the smallest constraint it left.
    Repair {
        /// That constraint's value (≥ 10⁻⁴: repaired, phase 1 skipped).
        min_g: f64,
    },
    /// The start's blend toward rest: `blend` = 0 for θ = 1 (the warm command as it is), 1,
    /// 2, 3 for θ = ¾, ½, 0; `min_g` its smallest constraint (≤ 0: phase 1 follows).
    Blend {
        /// Index of the blend taken.
        blend: u8,
        /// Its smallest constraint value.
        min_g: f64,
        /// Which constraint that is.
        worst: Option<crate::problem::ConstraintId>,
    },
    /// One Newton iteration: its phase (1 or 2), μ after the update, the KKT residual at the
    /// iterate, the damping τ the factorisation started from, and the commands at the
    /// iterate (before the step).
    Iteration {
        /// 1: feasibility, 2: optimality.
        phase: u8,
        /// μ of the iteration.
        mu: f64,
        /// The KKT residual (μ = 0) at the iterate.
        kkt: f64,
        /// Its stationarity part (scaled).
        stationarity: f64,
        /// The largest complementarity product.
        comp_max: f64,
        /// ‖∇f‖∞ at the iterate.
        grad_f: f64,
        /// The Levenberg–Marquardt τ the factorisation started from.
        damping: f64,
        /// The first `n` commands of the iterate.
        u: [f64; MAX_VARS],
        /// Their number.
        n: u8,
    },
    /// The direction crossed a cone's tip: the chain of
    /// [`ConeTipStrategy`](super::safeguards::ConeTipStrategy) was entered.
    ConeTip,
    /// A trial point of the line search at step length `alpha`: accepted or not.
    Trial {
        /// The step length.
        alpha: f64,
        /// Whether it was strictly feasible and passed Armijo.
        accepted: bool,
        /// Whether it was strictly feasible (a rejected one failed Armijo if so).
        feasible: bool,
    },
    /// The solve ended after `iterations` with the commands `u`.
    End {
        /// Newton iterations of the solve.
        iterations: u16,
        /// The returned commands.
        u: [f64; MAX_VARS],
    },
}

std::thread_local! {
    static LOG: core::cell::RefCell<std::vec::Vec<Event>> =
        const { core::cell::RefCell::new(std::vec::Vec::new()) };
}

/// Appends `e` to this thread's record.
pub fn record(e: Event) {
    LOG.with(|l| l.borrow_mut().push(e));
}

/// This thread's record since the last call, emptied.
pub fn take() -> std::vec::Vec<Event> {
    LOG.with(|l| core::mem::take(&mut *l.borrow_mut()))
}

/// The first `n` entries of `z` in f64, for an event.
pub fn commands<F: crate::Real>(z: &[F], n: usize) -> [f64; MAX_VARS] {
    let mut u = [0.0; MAX_VARS];
    for (o, v) in u.iter_mut().zip(&z[..n.min(MAX_VARS)]) {
        *o = v.to_f64();
    }
    u
}

/// The constraint of `p` with the smallest value at `u`.
pub fn worst_constraint<F: crate::Real>(
    p: &crate::problem::Problem<F>,
    u: &[F],
) -> Option<crate::problem::ConstraintId> {
    let mut worst = None;
    let mut m = f64::INFINITY;
    p.for_each_constraint(u, |id, v| {
        if v.to_f64() < m {
            m = v.to_f64();
            worst = Some(id);
        }
    });
    worst
}
