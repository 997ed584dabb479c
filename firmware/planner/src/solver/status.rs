//! What a solve returns: the commands and a [`Status`] that says how the solve ended, or a
//! [`SolveError`] when the problem itself is not finite.

use crate::capacity::MAX_VARS;

/// How a solve ended. Not converging is a status, not an error.
///
/// Every status returns finite commands inside the box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// KKT residual ≤ tolerance.
    Solved,
    /// The iteration cap stopped the solver first; the command is the best feasible iterate
    /// seen (phase 1: the last, least-violation, iterate).
    IterationLimit,
    /// No command satisfies every constraint; the command minimises the largest violation.
    Infeasible,
    /// No progress at this precision: the line search found no acceptable step in 30
    /// halvings, or the barrier value φ_μ was not finite (at the start, or at a new μ). The
    /// command is as for `IterationLimit`.
    Stalled,
    /// The KKT residual was not finite at a strictly feasible iterate (the problem's
    /// derivatives overflowed there). The command is as for `IterationLimit`.
    NumericalFault,
    /// The solve's work budget ([`WorkBudget`](super::WorkBudget), from the tick period) ran
    /// out first; the command is as for `IterationLimit`: the best feasible iterate seen, or
    /// phase 1's least-violation iterate if no feasible one was reached.
    BudgetExhausted,
}

impl Status {
    /// The status's name as it appears in JSON and logs (`"Solved"`, …).
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Solved => "Solved",
            Status::IterationLimit => "IterationLimit",
            Status::Infeasible => "Infeasible",
            Status::Stalled => "Stalled",
            Status::NumericalFault => "NumericalFault",
            Status::BudgetExhausted => "BudgetExhausted",
        }
    }
}

/// A fault in the problem itself (non-finite data where no feasible iterate exists yet, or a
/// non-finite command), as opposed to a [`Status`]: there is no command to return.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveError {
    /// The problem produced a NaN or infinity.
    NonFinite,
}

impl core::fmt::Display for SolveError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SolveError::NonFinite => f.write_str("non-finite value in the problem"),
        }
    }
}

impl core::error::Error for SolveError {}

/// The result of a solve.
#[derive(Clone, Copy, Debug)]
pub struct Solution<F> {
    /// Commands `[u_0x, u_0y, u_1x, …]` (m/s); the first `2·n_robots` are meaningful. Always
    /// finite and inside the box.
    pub commands: [F; MAX_VARS],
    /// How the solve ended.
    pub status: Status,
    /// Newton iterations used (phase 1 + phase 2).
    pub iterations: u16,
    /// f(u) at the returned commands.
    pub objective: F,
    /// KKT residual at the last iterate.
    pub kkt_residual: F,
    /// The smallest constraint value at the returned commands.
    pub min_constraint: F,
    /// Work units used ([`WorkBudget`](super::WorkBudget)); never more than the budget when
    /// the budget is at least [`WorkBudget::MIN_UNITS`](super::WorkBudget::MIN_UNITS).
    pub work: u32,
}
