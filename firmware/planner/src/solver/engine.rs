//! The interior-point loop shared by both phases: one iteration is the handful of named steps
//! of the module doc ("One iteration").

use crate::problem::Problem;
use crate::Real;

use super::barrier::{merit, Barrier, Merit};
use super::kkt::Residuals;
use super::line_search::fraction_to_boundary;
use super::phase::{Phase, INTERIOR_MARGIN};
use super::status::Status;
#[cfg(feature = "trace")]
use super::trace;
use super::Solver;

/// The floor stop ([`Settings::floor_rules`](super::Settings::floor_rules)): a step cut to at
/// most this α …
const FLOOR_STEP: f64 = 1.0 / 16.0;
/// … from an iterate whose KKT residual is at most this × tolerance ends the loop converged;
const FLOOR_KKT: f64 = 10.0;
/// … and, in an arithmetic whose machine epsilon exceeds [`FLOOR_EPSILON`], this many such
/// steps in a row end it `Stalled`.
const FLOOR_SHORT_STEPS: u8 = 3;
/// The stall and the stagnation rule act only in an arithmetic whose machine epsilon exceeds
/// this (f32's 1.2·10⁻⁷, not f64's).
const FLOOR_EPSILON: f64 = 1e-10;

/// Whether `F` is an arithmetic as coarse as f32's ([`FLOOR_EPSILON`]): where the floor
/// rules' stall and stagnation rule
/// ([`Settings::floor_rules`](super::Settings::floor_rules)) and phase 1's looser tolerance of
/// [`Settings::fast_warm`](super::Settings::fast_warm) apply.
#[inline(always)]
pub(crate) fn coarse<F: Real>() -> bool {
    F::default_epsilon() > F::lit(FLOOR_EPSILON)
}
/// The stagnation rule (same settings and arithmetic as the floor stop): this many iterations
/// in a row at one μ without the μ-subproblem's residual falling below
/// [`STAGNATION_PROGRESS`] × its best at that μ lower μ by one step of the rule, or, at μ_end,
/// end the loop (converged if the KKT residual is within the floor's 10·tol, else `Stalled`).
const STAGNATION_ITERATIONS: u8 = 8;
/// The progress that resets the stagnation count.
const STAGNATION_PROGRESS: f64 = 0.5;

/// How the loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum LoopEnd {
    /// KKT residual ≤ tolerance (phase 1: the least violation, which may still be > 0).
    Converged,
    /// Phase 1 reached a strictly feasible point (s ≤ −10⁻⁴).
    Feasible,
    /// Stopped short: `IterationLimit`, `Stalled`, `NumericalFault` or `BudgetExhausted`.
    Stopped(Status),
}

impl<F: Real> Solver<F> {
    /// The interior-point loop of `phase` on the iterate, from μ₀ = `mu0`, counting into
    /// `iterations` up to `cap`. `reuse_duals`: the iterate's multipliers are the start
    /// (otherwise central ones). In phase 2 the workspace's `best` is the best iterate seen.
    /// `floor_rules`: the floor stop and the stagnation rule of
    /// [`Settings::floor_rules`](super::Settings::floor_rules).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        mu0: F,
        tol: F,
        reuse_duals: bool,
        iterations: &mut u16,
        cap: u16,
        floor_rules: bool,
    ) -> LoopEnd {
        let nn = phase.n_total(p.n_vars());
        let mut barrier = Barrier::new(mu0, tol);
        // The iterate is the best so far until a step improves on it (phase 2's answer when
        // the budget stops the loop before its first step).
        self.work.best = self.it.z;
        // The central multipliers and φ_μ at the start: two value passes.
        if !self.meter.try_charge(2 * self.costs.value) {
            return LoopEnd::Stopped(Status::BudgetExhausted);
        }
        if !reuse_duals {
            let bounds = &self.work.bounds;
            self.it.init_duals(p, phase, barrier.mu(), bounds);
        }
        let Some(mut at) = self.merit_at_iterate(p, phase, barrier.mu()) else {
            return LoopEnd::Stopped(Status::Stalled);
        };
        self.at_iterate = (at.f, at.min_g);
        let mut best_f = at.f;
        // The floor stop: its converged end in any arithmetic, its stall and the stagnation
        // rule in one as coarse as f32's only (in f64 they stopped an instance of the IPOPT
        // check early); the steps in a row cut to FLOOR_STEP or less.
        let floor_stop = floor_rules && coarse::<F>();
        let mut short_steps = 0u8;
        // The stagnation rule: the μ of the last iteration, the best μ-subproblem residual at
        // it, and the iterations since that residual last halved.
        let (mut last_mu, mut best_sub, mut stagnant) = (F::zero(), F::zero(), 0u8);
        loop {
            if !self.meter.try_charge(self.costs.derivatives) {
                return LoopEnd::Stopped(Status::BudgetExhausted);
            }
            let res = self.assemble(p, phase, barrier.mu());
            if let Some(end) = self.check_termination(&res, tol) {
                return end;
            }
            barrier.update(&res);
            if floor_stop {
                // In f32 the μ-subproblem's residual can stop falling above 10·μ (the
                // arithmetic's floor at that μ): then the subproblem is solved as well as it can
                // be, and μ moves on (iterates stay strictly feasible: only μ changes).
                let sub = res.at(barrier.mu());
                if barrier.mu() != last_mu || sub < F::lit(STAGNATION_PROGRESS) * best_sub {
                    (last_mu, best_sub, stagnant) = (barrier.mu(), sub, 0);
                } else {
                    stagnant += 1;
                    if stagnant >= STAGNATION_ITERATIONS {
                        if !barrier.lower() {
                            return if self.kkt_of_last <= F::lit(FLOOR_KKT) * tol {
                                LoopEnd::Converged
                            } else {
                                LoopEnd::Stopped(Status::Stalled)
                            };
                        }
                        (last_mu, best_sub, stagnant) = (barrier.mu(), res.at(barrier.mu()), 0);
                    }
                }
            }
            let mu = barrier.mu();
            self.work.kkt.barrier_gradient(nn, mu, &self.work.bounds);
            if !at.rebase(mu) {
                return LoopEnd::Stopped(Status::Stalled);
            }
            if *iterations >= cap {
                return LoopEnd::Stopped(Status::IterationLimit);
            }
            *iterations += 1;
            trace!(trace::Event::Iteration {
                phase: if phase == Phase::Feasibility { 1 } else { 2 },
                mu: mu.to_f64(),
                kkt: self.kkt_of_last.to_f64(),
                stationarity: res.stationarity.to_f64(),
                comp_max: res.comp_max.to_f64(),
                grad_f: self.work.kkt.grad_f_norm().to_f64(),
                damping: self.damping.tau().to_f64(),
                u: trace::commands(&self.it.z, p.n_vars()),
                n: crate::capacity::index_u8(p.n_vars()),
            });
            let tau = fraction_to_boundary(mu);
            self.newton_direction(nn);
            let step = match self.line_search(p, phase, &at, tau) {
                _ if self.meter.exhausted => return LoopEnd::Stopped(Status::BudgetExhausted),
                Some(step) => step,
                None => return LoopEnd::Stopped(Status::Stalled),
            };
            if floor_rules && step.alpha <= F::lit(FLOOR_STEP) {
                // At the arithmetic's floor (`Settings::floor_rules`): an iterate whose KKT
                // residual (at μ = 0) is within 10·tol and whose Newton step can no longer be
                // taken is converged; otherwise (in f32) the third such short step in a row is
                // a stall.
                short_steps += 1;
                if self.kkt_of_last <= F::lit(FLOOR_KKT) * tol {
                    return LoopEnd::Converged;
                }
                if floor_stop && short_steps >= FLOOR_SHORT_STEPS {
                    return LoopEnd::Stopped(Status::Stalled);
                }
            } else {
                short_steps = 0;
            }
            self.damping.after_step(
                step.alpha,
                self.work.kkt.curvature_scale,
                self.work.fast_warm,
            );
            self.step_to_trial(p, phase, mu, step.alpha, tau);
            at = step.merit;
            self.at_iterate = (at.f, at.min_g);
            if let Some(end) = self.track_progress(p, phase, at.f, &mut best_f) {
                return end;
            }
        }
    }

    /// φ_μ at the iterate; `None` if it is not strictly feasible or φ_μ is not finite.
    fn merit_at_iterate(&self, p: &Problem<F>, phase: Phase, mu: F) -> Option<Merit<F>> {
        let w = &self.work;
        merit(p, phase, &self.it.z, &w.z_ref, &w.bounds, mu)
    }

    /// The KKT system and the residuals at the iterate (the multipliers pulled toward the
    /// central path).
    fn assemble(&mut self, p: &Problem<F>, phase: Phase, mu: F) -> Residuals<F> {
        let w = &mut self.work;
        w.kkt
            .assemble(p, phase, mu, &mut self.it, &w.bounds, &w.z_ref)
    }

    /// Records the KKT residual; a non-finite one is a numerical fault, one ≤ `tol` is
    /// convergence.
    fn check_termination(&mut self, res: &Residuals<F>, tol: F) -> Option<LoopEnd> {
        self.kkt_of_last = res.at(F::zero());
        if !self.kkt_of_last.finite() {
            return Some(LoopEnd::Stopped(Status::NumericalFault));
        }
        (self.kkt_of_last <= tol).then_some(LoopEnd::Converged)
    }

    /// The Newton direction of the assembled system, from the damping's τ. Each
    /// factorisation attempt is charged to the work budget; when one does not fit, the meter
    /// is exhausted and the direction is not computed (the caller stops).
    pub(super) fn newton_direction(&mut self, nn: usize) {
        let w = &mut self.work;
        let cost = (&mut self.meter, self.costs.factorisation);
        w.kkt
            .newton_direction(nn, &w.bounds, self.damping.tau(), &mut self.warm.reg, cost);
    }

    /// The multipliers by α along their Newton directions (from the old point), then the
    /// primal point to the accepted trial point.
    fn step_to_trial(&mut self, p: &Problem<F>, phase: Phase, mu: F, alpha: F, tau: F) {
        let w = &self.work;
        self.it
            .step_duals(p, phase, mu, alpha, tau, &w.kkt.dir, &w.kkt.kept, &w.bounds);
        self.it.accept(&w.trial, phase.n_total(p.n_vars()));
    }

    /// After a step to an iterate of objective `f`: phase 1 ends at a strictly feasible
    /// point (s ≤ −10⁻⁴); phase 2 keeps the lowest-f iterate in the workspace's `best`.
    fn track_progress(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        f: F,
        best_f: &mut F,
    ) -> Option<LoopEnd> {
        match phase {
            Phase::Feasibility => {
                let s = self.it.z[p.n_vars()];
                (s <= -F::lit(INTERIOR_MARGIN)).then_some(LoopEnd::Feasible)
            }
            Phase::Optimality => {
                if f < *best_f {
                    *best_f = f;
                    self.work.best = self.it.z;
                }
                None
            }
        }
    }
}
