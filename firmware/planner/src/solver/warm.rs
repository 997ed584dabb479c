//! What survives from one solve to the next (besides the iterate's multipliers), and the
//! start it chooses: a tick that follows a `Solved` tick with the same constraint layout
//! reuses the multipliers, with a small μ₀ and a small push into the box.

use crate::problem::Problem;
use crate::Real;

use super::settings::Settings;
use super::status::{Solution, SolveError, Status};

/// A cold start pushes the start 1 % of the box width inside the box.
const BOUND_PUSH: f64 = 1e-2;
/// A warm start (reused multipliers) pushes it only 10⁻⁵ of the width.
const WARM_BOUND_PUSH: f64 = 1e-5;

/// How a solve starts.
#[derive(Clone, Copy)]
pub(super) struct Start<F> {
    /// The initial barrier parameter.
    pub mu0: F,
    /// The start's inset into the box, as a fraction of its width.
    pub push: F,
    /// Whether the iterate's multipliers (the previous solve's) are the start, instead of
    /// central ones.
    pub reuse_duals: bool,
}

impl<F: Real> Start<F> {
    /// From scratch: central multipliers, μ₀ = `mu_init`.
    pub fn cold(settings: &Settings<F>) -> Self {
        Self {
            mu0: settings.mu_init,
            push: F::lit(BOUND_PUSH),
            reuse_duals: false,
        }
    }

    /// From the previous solve's multipliers, μ₀ = `mu_warm`.
    fn warm(settings: &Settings<F>) -> Self {
        Self {
            mu0: settings.mu_warm,
            push: F::lit(WARM_BOUND_PUSH),
            reuse_duals: true,
        }
    }
}

/// The state a solve leaves for the next one.
#[derive(Clone)]
pub(super) struct WarmStart<F> {
    /// The previous solve ended `Solved`, with (variables, constraints) = `last_layout`.
    pub last_solved: bool,
    last_layout: (usize, usize),
    /// The last successful Hessian regularisation τ: a factorisation that fails at τ = 0
    /// restarts from a third of it.
    pub reg: F,
}

impl<F: Real> WarmStart<F> {
    pub fn new() -> Self {
        Self {
            last_solved: false,
            last_layout: (0, 0),
            reg: F::zero(),
        }
    }

    /// Back to [`WarmStart::new`].
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// The start for `p`, which has `m` constraints: warm if the previous solve ended
    /// `Solved` on the same layout.
    pub fn start_for(&self, p: &Problem<F>, m: usize, settings: &Settings<F>) -> Start<F> {
        if self.last_solved && self.last_layout == (p.n_vars(), m) {
            Start::warm(settings)
        } else {
            Start::cold(settings)
        }
    }

    /// After a solve of `p`, which has `m` constraints: what the next one may reuse.
    pub fn record(&mut self, p: &Problem<F>, m: usize, result: &Result<Solution<F>, SolveError>) {
        self.last_solved = matches!(
            result,
            Ok(Solution {
                status: Status::Solved,
                ..
            })
        );
        self.last_layout = (p.n_vars(), m);
    }
}
