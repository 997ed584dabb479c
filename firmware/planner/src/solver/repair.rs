//! The warm start's repair ([`Settings::fast_warm`](super::Settings::fast_warm)): a warm tick
//! whose start violates a few constraints is pushed back inside them by projection steps,
//! instead of running phase 1, which would overwrite the previous tick's multipliers.
//!
//! # Why
//! On a warm tick the last command is near the new optimum, but the tick's new estimate can
//! move a target toward a robot held at its standoff, or a neighbour can move so that eq. 13's
//! c* shrinks: one or two constraints of one or two robots are then slightly violated (down to
//! −0.18 on fig3), and every blend toward rest too. Phase 1 finds a strictly feasible point in
//! about two iterations, but phase 2 then restarts from central multipliers and needs six or
//! seven more, against four for a warm start taken as it is (docs/PERFORMANCE.md, "Where a
//! warm tick's iterations go").
//!
//! # The step (simultaneous projection, Cimmino's form of Kaczmarz's method)
//! With z the start and V = {k : g_k(z) < η} the constraints below the target margin η, each
//! one's linearisation `g_k(z) + ∇g_kᵀ Δ ≥ η` is met with the least change by its own
//! projection `Δ_k = (η − g_k(z)) / ‖∇g_k‖² · ∇g_k` (∇g_k = dt·∇_y g_k with respect to the
//! commands of the one or two robots it involves, eq. 14b). The step is their sum,
//! `z ← clamp(z + Σ_{k∈V} Δ_k)` into the box (the start's inset kept); then the constraints are
//! evaluated again. The sum, rather than the average, is what a single violated constraint needs
//! (one exact projection when it is linear), and the violated constraints of a warm tick are few
//! and rarely share a robot. At most [`REPAIR_ROUNDS`] rounds: the repair succeeds when every
//! constraint is ≥ 10⁻⁴ (the start's own test, [`INTERIOR_MARGIN`]); otherwise the point with
//! the largest smallest constraint so far goes on to phase 1.
//!
//! Nothing else changes: the repaired point is strictly feasible and inside the box, and phase
//! 2 runs from it exactly as from a warm start taken as it is (the previous multipliers,
//! μ₀ = `mu_warm`), so every iterate stays strictly feasible.
//!
//! # The constraints it sees
//! Those phase 2 keeps (the constraint screening's, `crate::screening`): the dropped ones are
//! ≥ 10⁻³ wherever the kept discs hold, so a repaired point whose kept constraints are all
//! ≥ 10⁻⁴ satisfies every constraint by that margin (`Solver::choose_start`, `kept`). A round
//! cannot lower a dropped constraint below its margin without leaving a kept disc, which the
//! round's smallest kept constraint then shows.
//!
//! # Its work
//! Each round is one gradient pass (charged as a derivative pass) and one value pass; a round
//! that does not fit the work budget is not taken.

use crate::capacity::MAX_VARS;
use crate::problem::Problem;
use crate::Real;

use super::iterate::clamp;
use super::phase::{Phase, INTERIOR_MARGIN};
use super::Solver;

/// Rounds of projection steps before the repair gives up.
pub(super) const REPAIR_ROUNDS: usize = 3;
/// The margin η each violated constraint is projected to (as a warm phase 1's slack).
const REPAIR_TARGET: f64 = 1e-2;

impl<F: Real> Solver<F> {
    /// Projection steps from the iterate's commands, whose smallest constraint is `min_g`
    /// (≤ 0), inset `push` of the box width inside the box. Leaves in the iterate the point with
    /// the largest smallest constraint seen (the start if no round improved it) and returns that
    /// constraint: ≥ 10⁻⁴ when the repair succeeded.
    pub(super) fn repair_start(&mut self, p: &Problem<F>, mut min_g: F, push: F) -> F {
        let n = p.n_vars();
        let (dt, eta) = (p.dt, F::lit(REPAIR_TARGET));
        let margin = F::lit(INTERIOR_MARGIN);
        for _ in 0..REPAIR_ROUNDS {
            if !self
                .meter
                .try_charge(self.costs.derivatives + self.costs.value)
            {
                break;
            }
            let mut delta = [F::zero(); MAX_VARS];
            let screen = self.work.bounds.kept(Phase::Optimality);
            p.for_each_kept_gradient(&self.it.z[..n], screen, &mut |_, _, lc| {
                if !(lc.value < eta) {
                    return;
                }
                let m = 2 * lc.n_robots;
                let mut norm2 = F::zero();
                for r in 0..m {
                    norm2 += lc.grad[r] * lc.grad[r];
                }
                if !(norm2 > F::zero()) {
                    return;
                }
                // Δ_k on u: (η − g)/(dt²‖∇_y g‖²) · dt·∇_y g.
                let coef = (eta - lc.value) / (dt * norm2);
                for r in 0..m {
                    let k = 2 * lc.robots[r / 2] + r % 2;
                    delta[k] += coef * lc.grad[r];
                }
            });
            let bounds = &self.work.bounds;
            let trial = &mut self.work.trial;
            for k in 0..n {
                let inset = push * (bounds.hi[k] - bounds.lo[k]);
                trial[k] = clamp(
                    self.it.z[k] + delta[k],
                    bounds.lo[k] + inset,
                    bounds.hi[k] - inset,
                );
            }
            let m = p.min_kept_constraint(&trial[..n], bounds.kept(Phase::Optimality));
            if !(m > min_g) {
                break;
            }
            min_g = m;
            self.it.z[..n].copy_from_slice(&trial[..n]);
            if m >= margin {
                break;
            }
        }
        min_g
    }
}
