//! The step: fraction to boundary, the cone-tip strategy, and Armijo backtracking on φ_μ.

use crate::problem::Problem;
use crate::Real;

use super::barrier::{merit, Merit};
use super::phase::Phase;
use super::safeguards::{aim_at_cone_tip, crosses_cone_tip, majorise_cone_tips, ConeTipStrategy};
#[cfg(feature = "trace")]
use super::trace;
use super::Solver;

/// Halvings of α before the line search gives up (`Stalled`).
const MAX_BACKTRACKS: usize = 30;
/// Doublings of the majorised step's α ([`Solver::extrapolate`]).
const MAX_EXTRAPOLATIONS: usize = 6;
/// Armijo's sufficient-decrease constant.
const ARMIJO: f64 = 1e-4;
/// The smallest fraction-to-boundary parameter τ.
const TAU_MIN: f64 = 0.99;

/// The fraction-to-boundary parameter τ = max(0.99, 1 − μ): a step keeps every distance to
/// the box, and every multiplier, at least 1 − τ of its old value.
#[inline]
pub(super) fn fraction_to_boundary<F: Real>(mu: F) -> F {
    F::lit(TAU_MIN).fmax(F::one() - mu)
}

/// A step length to try along the direction, and φ_μ's directional derivative ∇φ_μᵀd.
#[derive(Clone, Copy)]
struct Trial<F> {
    alpha: F,
    slope: F,
}

/// An accepted step: its length and φ_μ at the new point.
pub(super) struct Step<F> {
    pub alpha: F,
    pub merit: Merit<F>,
}

impl<F: Real> Solver<F> {
    /// A step along the Newton direction from the iterate, at `merit`: the cone-tip strategy
    /// if the direction crosses a cone's tip (phase 2), then backtracking from the
    /// fraction-to-boundary α. The accepted point is in the workspace's `trial`. `None`: no
    /// acceptable step (a stall).
    pub(super) fn line_search(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        merit: &Merit<F>,
        tau: F,
    ) -> Option<Step<F>> {
        let mut trial = self.fraction_to_boundary_step(phase.n_total(p.n_vars()), tau);
        if phase == Phase::Optimality && crosses_cone_tip(p, &self.it.z, &self.work.kkt.dir) {
            trace!(trace::Event::ConeTip);
            let chain = if self.work.rest_first {
                ConeTipStrategy::REST_FIRST
            } else {
                ConeTipStrategy::CHAIN
            };
            for strategy in chain {
                if let Some(step) = self.cone_tip_step(strategy, p, phase, merit, tau, &mut trial) {
                    return Some(step);
                }
            }
        }
        self.backtrack(p, phase, merit, trial)
    }

    /// One strategy of the cone-tip chain; it may change the direction and `trial`.
    fn cone_tip_step(
        &mut self,
        strategy: ConeTipStrategy,
        p: &Problem<F>,
        phase: Phase,
        merit: &Merit<F>,
        tau: F,
        trial: &mut Trial<F>,
    ) -> Option<Step<F>> {
        let nn = phase.n_total(p.n_vars());
        match strategy {
            ConeTipStrategy::Newton => {
                if self.work.rest_first {
                    // After Rest (first in this chain), which overwrote the direction.
                    self.work.kkt.resolve_direction(nn, &self.work.bounds);
                    *trial = self.fraction_to_boundary_step(nn, tau);
                }
                self.try_step(p, phase, merit, *trial)
            }
            ConeTipStrategy::Rest => {
                aim_at_cone_tip(p, &self.it.z, &mut self.work.kkt.dir);
                *trial = self.fraction_to_boundary_step(nn, tau);
                if trial.slope < F::zero() {
                    self.try_step(p, phase, merit, *trial)
                } else {
                    None
                }
            }
            ConeTipStrategy::Majorise => {
                // The Newton direction again (Rest overwrote it), to find the crossing robots.
                self.newton_direction(nn);
                majorise_cone_tips(p, &self.it.z, &mut self.work.kkt);
                self.newton_direction(nn);
                *trial = self.fraction_to_boundary_step(nn, tau);
                let step = self.backtrack(p, phase, merit, *trial)?;
                if step.alpha < trial.alpha {
                    return Some(step);
                }
                Some(self.extrapolate(p, phase, merit, tau, step, trial.slope))
            }
        }
    }

    /// The majorised step taken in full, then 2α, 4α, … (at most [`MAX_EXTRAPOLATIONS`]
    /// doublings, within the box's fraction to the boundary) while each point passes Armijo
    /// and lowers φ_μ below the last: the best of them, as the direction scaled by its α and
    /// a step of 1, also when that α is the full step's (at most 1, the box's fraction to the
    /// boundary): the multipliers then step to their linearised central values at the new
    /// point, and the damping takes it as a full step. (Keeping the full step's own α there
    /// measured the same at the cap, 159 against 161 of fig3-paper's 60 000 ticks, and did not
    /// fit the image's flash.) The majoriser's curvature w2/‖u_i‖ exceeds the norm's along u_i, so its
    /// step toward the tip is short by that ratio: a robot near the tip held by a constraint
    /// closes a few percent of its distance to the optimum per iteration (fig3-paper in f64,
    /// seed 1, tick 47: 4 % per iteration, to the iteration cap).
    fn extrapolate(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        merit: &Merit<F>,
        tau: F,
        full: Step<F>,
        slope: F,
    ) -> Step<F> {
        let nn = phase.n_total(p.n_vars());
        let limit = self.box_limit(nn, tau);
        let mut best = full;
        for _ in 0..MAX_EXTRAPOLATIONS {
            let alpha = best.alpha * F::lit(2.0);
            if alpha > limit {
                break;
            }
            match self.try_step(p, phase, merit, Trial { alpha, slope }) {
                Some(step) if step.merit.phi < best.merit.phi => best = step,
                _ => break,
            }
        }
        let a = best.alpha;
        for k in 0..nn {
            self.work.kkt.dir[k] *= a;
            self.work.trial[k] = self.it.z[k] + self.work.kkt.dir[k];
        }
        Step {
            alpha: F::one(),
            merit: best.merit,
        }
    }

    /// The largest α (unbounded: +∞ if none) that keeps every free variable 1 − τ of its
    /// distance inside each bound of the box.
    fn box_limit(&self, nn: usize, tau: F) -> F {
        let (z, kkt, bounds) = (&self.it.z, &self.work.kkt, &self.work.bounds);
        let inf = F::lit(f64::INFINITY);
        let mut alpha = inf;
        for k in 0..nn {
            let d = kkt.dir[k];
            if d < F::zero() && bounds.lo[k] > -inf {
                alpha = alpha.fmin(tau * (z[k] - bounds.lo[k]) / -d);
            } else if d > F::zero() && bounds.hi[k] < inf {
                alpha = alpha.fmin(tau * (bounds.hi[k] - z[k]) / d);
            }
        }
        alpha
    }

    /// Armijo backtracking: α, α/2, α/4, … at most [`MAX_BACKTRACKS`] times.
    fn backtrack(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        merit: &Merit<F>,
        mut trial: Trial<F>,
    ) -> Option<Step<F>> {
        for _ in 0..MAX_BACKTRACKS {
            if let Some(step) = self.try_step(p, phase, merit, trial) {
                return Some(step);
            }
            trial.alpha *= F::lit(0.5);
        }
        None
    }

    /// The fraction-to-boundary step bound for the box (the largest α ≤ 1 that keeps every
    /// variable 1 − τ of its distance inside each bound) and the directional derivative
    /// ∇φ_μᵀd.
    fn fraction_to_boundary_step(&self, nn: usize, tau: F) -> Trial<F> {
        let kkt = &self.work.kkt;
        let mut slope = F::zero();
        for k in 0..nn {
            slope += kkt.grad[k] * kkt.dir[k];
        }
        Trial {
            alpha: self.box_limit(nn, tau).fmin(F::one()),
            slope,
        }
    }

    /// Evaluates z + α·d into the workspace's `trial`; the step if it is strictly feasible and
    /// satisfies Armijo, `φ_μ(z + αd) ≤ φ_μ(z) + 10⁻⁴·α·∇φ_μᵀd` (with a rounding allowance of
    /// 10 ulp of φ).
    fn try_step(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        at: &Merit<F>,
        trial: Trial<F>,
    ) -> Option<Step<F>> {
        let nn = phase.n_total(p.n_vars());
        // A trial point is a value pass: none once the budget is out.
        if !self.meter.try_charge(self.costs.value) {
            return None;
        }
        let Trial { alpha, slope } = trial;
        for k in 0..nn {
            self.work.trial[k] = self.it.z[k] + alpha * self.work.kkt.dir[k];
        }
        let phi = at.phi;
        let eps_f = F::lit(10.0) * F::default_epsilon() * phi.abs();
        let w = &self.work;
        let next = merit(p, phase, &w.trial, &w.z_ref, &w.bounds, at.mu);
        #[cfg(feature = "trace")]
        let feasible = next.is_some();
        let next = next.filter(|next| next.phi <= phi + F::lit(ARMIJO) * alpha * slope + eps_f);
        trace!(trace::Event::Trial {
            alpha: alpha.to_f64(),
            accepted: next.is_some(),
            feasible,
        });
        next.map(|merit| Step { alpha, merit })
    }
}
