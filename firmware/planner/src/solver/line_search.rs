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
            let chain = if self.work.fast_warm {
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
                if self.work.fast_warm {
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
                None
            }
        }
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
        let (z, kkt, bounds) = (&self.it.z, &self.work.kkt, &self.work.bounds);
        let inf = F::lit(f64::INFINITY);
        let mut alpha = F::one();
        let mut slope = F::zero();
        for k in 0..nn {
            let d = kkt.dir[k];
            slope += kkt.grad[k] * d;
            if d < F::zero() && bounds.lo[k] > -inf {
                alpha = alpha.fmin(tau * (z[k] - bounds.lo[k]) / -d);
            } else if d > F::zero() && bounds.hi[k] < inf {
                alpha = alpha.fmin(tau * (bounds.hi[k] - z[k]) / d);
            }
        }
        Trial { alpha, slope }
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
