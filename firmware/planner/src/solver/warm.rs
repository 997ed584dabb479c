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
    /// Whether the start is an earlier answer near this problem's optimum (the previous
    /// solve's commands), under [`Settings::fast_warm`]: phase 1, when needed, and phase 2
    /// then start from the warm μ₀ (`solve_phases`).
    pub near: bool,
}

impl<F: Real> Start<F> {
    /// From scratch: central multipliers, μ₀ = `mu_init`.
    pub fn cold(settings: &Settings<F>) -> Self {
        Self {
            mu0: settings.mu_init,
            push: F::lit(BOUND_PUSH),
            reuse_duals: false,
            near: false,
        }
    }

    /// Under [`Settings::fast_warm`], from the previous solve's commands when its multipliers
    /// cannot be reused (it did not end `Solved`, or on another constraint layout: the tick
    /// after an `Infeasible` one, a round of `crate::infeasible::refine`): central
    /// multipliers and the cold inset, but μ₀ = `mu_warm`, since those commands are near the
    /// optimum. From μ₀ = `mu_init` = 10⁻¹ the barrier walks down through two more stages
    /// (10⁻¹ → 2·10⁻² → 3·10⁻³) before it reaches the warm start's (docs/PERFORMANCE.md,
    /// "The start of a tick, and the floor rules under every formulation").
    fn near(settings: &Settings<F>) -> Self {
        Self {
            mu0: settings.mu_warm,
            near: true,
            ..Self::cold(settings)
        }
    }

    /// From the previous solve's multipliers, μ₀ = `mu_warm`.
    fn warm(settings: &Settings<F>) -> Self {
        Self {
            mu0: settings.mu_warm,
            push: F::lit(WARM_BOUND_PUSH),
            reuse_duals: true,
            near: true,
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
    /// A solve has run since [`WarmStart::new`] (the Config): its commands are the next
    /// solve's start.
    solved_before: bool,
}

impl<F: Real> WarmStart<F> {
    pub fn new() -> Self {
        Self {
            last_solved: false,
            last_layout: (0, 0),
            reg: F::zero(),
            solved_before: false,
        }
    }

    /// Back to [`WarmStart::new`].
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// The start for `p`, which has `m` constraints: warm if the previous solve ended
    /// `Solved` on the same layout; otherwise, under [`Settings::fast_warm`] after any
    /// earlier solve, near ([`Start::near`]); else cold.
    pub fn start_for(&self, p: &Problem<F>, m: usize, settings: &Settings<F>) -> Start<F> {
        if self.last_solved && self.last_layout == (p.n_vars(), m) {
            Start::warm(settings)
        } else if settings.fast_warm && self.solved_before {
            Start::near(settings)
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
        self.solved_before = true;
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector2;

    use super::*;
    use crate::capacity::MAX_VARS;
    use crate::model::Config;

    fn problem() -> Problem<f64> {
        let cfg = Config::<f64>::new(2, 0.1, 1.0);
        Problem::new(
            &cfg,
            &[Vector2::new(0.0, 0.0), Vector2::new(3.0, 0.0)],
            0b11,
            &[],
        )
    }

    fn solution(status: Status) -> Result<Solution<f64>, SolveError> {
        Ok(Solution {
            commands: [0.0; MAX_VARS],
            status,
            iterations: 3,
            objective: 0.0,
            kkt_residual: 0.0,
            min_constraint: 1.0,
            work: 0,
        })
    }

    /// (μ₀, inset, reused multipliers, near) of a start.
    fn parts(s: Start<f64>) -> (f64, f64, bool, bool) {
        (s.mu0, s.push, s.reuse_duals, s.near)
    }

    #[test]
    fn an_unsolved_solve_leaves_a_near_start_under_fast_warm_only() {
        let p = problem();
        let m = p.n_constraints();
        let paper = Settings::<f64>::default();
        let fast = Settings {
            fast_warm: true,
            ..paper
        };
        let cold = (paper.mu_init, BOUND_PUSH, false, false);
        let near = (paper.mu_warm, BOUND_PUSH, false, true);
        let warm = (paper.mu_warm, WARM_BOUND_PUSH, true, true);
        let mut w = WarmStart::new();
        // Nothing solved since the Config: cold, whatever the settings.
        assert_eq!(parts(w.start_for(&p, m, &fast)), cold);
        assert_eq!(parts(w.start_for(&p, m, &paper)), cold);
        // After an Infeasible tick: near under fast_warm (the warm μ₀, central multipliers),
        // cold without it (the paper's solver path).
        w.record(&p, m, &solution(Status::Infeasible));
        assert_eq!(parts(w.start_for(&p, m, &fast)), near);
        assert_eq!(parts(w.start_for(&p, m, &paper)), cold);
        // A failed solve and another layout too.
        w.record(&p, m, &Err(SolveError::NonFinite));
        assert_eq!(parts(w.start_for(&p, m, &fast)), near);
        w.record(&p, m, &solution(Status::Solved));
        assert_eq!(parts(w.start_for(&p, m + 1, &fast)), near);
        assert_eq!(parts(w.start_for(&p, m + 1, &paper)), cold);
        // After a Solved one on the same layout: warm either way.
        assert_eq!(parts(w.start_for(&p, m, &fast)), warm);
        assert_eq!(parts(w.start_for(&p, m, &paper)), warm);
        // A new Config starts cold again.
        w.reset();
        assert_eq!(parts(w.start_for(&p, m, &fast)), cold);
    }
}
