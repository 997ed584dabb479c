//! The start and the two phases around the loop: a strictly feasible start by blending toward
//! zero, or phase 1 (feasibility) first; then phase 2 (optimality); then the returned command.

use crate::capacity::MAX_VARS;
use crate::problem::Problem;
use crate::screening::{self, Screen};
use crate::Real;

use super::engine::{coarse, LoopEnd};
use super::iterate::clamp;
use super::safeguards::Damping;
use super::settings::Settings;
use super::status::{Solution, SolveError, Status};
#[cfg(feature = "trace")]
use super::trace;
use super::warm::Start;
use super::Solver;

/// A start is taken as it is once every constraint is ≥ this; phase 1 stops at s ≤ −this.
pub(super) const INTERIOR_MARGIN: f64 = 1e-4;
/// ρ of phase 1's proximal term ρ/2·‖u − u₀‖².
pub(super) const PHASE1_PROX: f64 = 1e-3;
/// Phase 2 after a warm tick's phase 1 starts from this × `mu_warm` (measured on fig3 under
/// QEMU against 1 and 0.01: docs/PERFORMANCE.md, "Where a warm tick's iterations go").
const AFTER_WARM_PHASE1: f64 = 0.1;
/// The start's blends toward the rest command, θ (`Solver::choose_start`).
const BLENDS: [f64; 4] = [1.0, 0.75, 0.5, 0.0];
/// A warm tick's phase 1 starts with every constraint at least this inside g + s ≥ 0.
const WARM_PHASE1_SLACK: f64 = 1e-2;
/// Phase 1's tolerance is never below this.
const PHASE1_TOL: f64 = 1e-6;
/// Phase 1's tolerance under [`Settings::fast_warm`] (never under `formulation = "paper"`) in
/// an arithmetic as coarse as f32's (the floor rules' test, `engine::coarse`; the
/// host's f64 solves keep 10⁻⁶): the least violation needs no more. Phase 1 ends on its own as soon as s ≤ −10⁻⁴ (a strictly
/// feasible point, whatever the tolerance); it only converges when the tick is infeasible, and
/// then its answer goes to [`crate::infeasible::refine`], whose rounds fix the robots of the
/// constraints within 10⁻⁴ of the worst and solve the rest again. Near that answer the KKT
/// residual falls by halves (the Newton step overshoots the worst constraints' boundary by
/// about 2×, so α = ½ per iteration: the step's trial points are infeasible at α = 1), so
/// 10⁻⁶ cost 4–7 iterations more than 10⁻⁴ per infeasible tick. On fig3 seed 1 under QEMU
/// with the zone belief, the jamming onset's tick 55 went from the iteration cap (50) to 20
/// iterations on the host's replay (docs/PERFORMANCE.md, "The zone belief in the image"). The
/// cost: a tick whose least violation s* is in (−10⁻⁴, 0), barely feasible, can now end phase
/// 1 at s > 0 and be answered `Infeasible` (refined) where 10⁻⁶ would have reached s < 0. In
/// f64 it is not worth it: on the host, fig3 seed 20's tick 272 (after an Infeasible tick)
/// then went to the iteration cap, where 10⁻⁶ solves it.
const PHASE1_TOL_FAST: f64 = 1e-4;

/// Which problem the loop solves.
///
/// The discriminant is the number of slack variables (`n_total` adds it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub(super) enum Phase {
    /// Phase 1: `min s + ρ/2·‖u − u₀‖²  s.t. g_k(u) + s ≥ 0, u ∈ box`, over (u, s): a
    /// strictly feasible point, or the least-violation command.
    Feasibility = 1,
    /// Phase 2: `min f(u)  s.t. g_k(u) ≥ 0, u ∈ box` (eq. 14).
    Optimality = 0,
}

impl Phase {
    /// The phase's variables: the `n` commands, and in phase 1 the slack s after them.
    #[inline(always)]
    pub fn n_total(self, n: usize) -> usize {
        n + self as usize
    }

    /// The slack s of `z` (phase 1) or 0: each constraint of the phase is g_k + s ≥ 0.
    #[inline(always)]
    pub fn slack<F: Real>(self, z: &[F], n: usize) -> F {
        match self {
            Phase::Feasibility => z[n],
            Phase::Optimality => F::zero(),
        }
    }
}

impl<F: Real> Solver<F> {
    /// The start, phase 1 if it is not strictly feasible, phase 2, the command.
    pub(super) fn solve_phases(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        settings: &Settings<F>,
        start: Start<F>,
    ) -> Result<Solution<F>, SolveError> {
        debug_assert!(settings.validate().is_ok(), "{settings:?}");
        let n = p.n_vars();
        // The screening is paid from the work budget (`budget::screening`) when it fits.
        let screening = settings.screening && self.meter.try_charge_optional(self.costs.screening);
        self.work.bounds.set(p, screening);
        self.work.fast_warm = settings.fast_warm;
        trace!(trace::Event::Start {
            warm: start.reuse_duals,
            mu0: start.mu0.to_f64(),
        });
        // Under the warm-tick rules a warm start is taken as it is, or repaired (`repair`),
        // before any blend toward rest: phase 2 then keeps the previous multipliers, and the
        // blends are tried only when the repair fails.
        let warm_rules = settings.fast_warm && start.reuse_duals;
        let blends = if warm_rules { 0..1 } else { 0..BLENDS.len() };
        let mut best_min = self.choose_start(p, warm, start.push, blends, settings.fast_warm)?;
        self.damping = Damping::new();
        let mut iterations = 0u16;
        let (mut mu0, mut reuse_duals) = (start.mu0, start.reuse_duals);
        if warm_rules && !(best_min > F::zero()) {
            best_min = self.repair_start(p, best_min, start.push);
            trace!(trace::Event::Repair {
                min_g: best_min.to_f64(),
            });
            if !(best_min > F::zero()) {
                // The other blends (θ = 1, the repair's start, cannot beat the repaired point):
                // with θ = 1 before, the start's four value passes, which are always paid.
                let repaired = self.it.z;
                let blended =
                    self.choose_start(p, warm, start.push, 1..BLENDS.len(), settings.fast_warm)?;
                if blended > best_min {
                    best_min = blended;
                } else {
                    self.it.z = repaired;
                }
            }
        }
        // Phase 1 starts from the smallest of every constraint: the kept ones' smallest
        // (`choose_start`) is that only where it is positive.
        if settings.fast_warm
            && !(best_min > F::zero())
            && self.work.bounds.kept(Phase::Optimality).any()
        {
            // A pass beyond the start's four: charged as the loop's are (the answer's pass is
            // reserved), so that a budget of at least `WorkBudget::MIN_UNITS` still holds.
            if !self.meter.try_charge(self.costs.value) {
                let kkt = self.kkt_of_last;
                return self.finish(p, Status::BudgetExhausted, iterations, kkt);
            }
            best_min = p.min_constraint(&self.it.z[..n]);
        }

        if !(best_min > F::zero()) {
            let warm = settings.fast_warm && start.near;
            if let Some(status) =
                self.feasibility_phase(p, settings, best_min, warm, &mut iterations)
            {
                let kkt = self.kkt_of_last;
                return self.finish(p, status, iterations, kkt);
            }
            // Phase 2 from phase 1's point: fresh multipliers, the cold-start μ₀ (a start near
            // the optimum under `fast_warm`: a tenth of the warm μ₀).
            mu0 = if settings.fast_warm && start.near {
                settings.mu_warm * F::lit(AFTER_WARM_PHASE1)
            } else {
                settings.mu_init
            };
            reuse_duals = false;
        }

        let (tol, cap) = (settings.tolerance, settings.max_iterations);
        let end = self.run(
            p,
            Phase::Optimality,
            mu0,
            tol,
            reuse_duals,
            &mut iterations,
            cap,
            settings.floor_rules,
        );
        let kkt = self.kkt_of_last;
        let status = match end {
            LoopEnd::Converged => {
                let known = self.at_iterate;
                return self.finish_with(p, Status::Solved, iterations, kkt, Some(known));
            }
            LoopEnd::Stopped(status) => status,
            // Phase 2 has no slack to end on.
            LoopEnd::Feasible => Status::IterationLimit,
        };
        let best = self.work.best;
        self.it.z[..n].copy_from_slice(&best[..n]);
        self.finish(p, status, iterations, kkt)
    }

    /// The start into the iterate: `warm` (non-finite entries as 0) pushed `push` of the box
    /// width inside the box, blended toward the rest command (the `blends` of θ = 1, ¾, ½, 0;
    /// [`Problem::rest_command`]: 0, or the reported velocity under an acceleration bound)
    /// until every constraint is ≥ 10⁻⁴; the blend with the largest smallest constraint (the
    /// first one tried if none is larger). Returns that constraint value.
    ///
    /// `kept`: the smallest of the constraints phase 2 keeps ([`Bounds::kept`]), not of all of
    /// them. Where it is positive it is the smallest of all, or every dropped one is above it:
    /// the kept constraints include the discs of the screening's reachable set (the disc that
    /// defines a robot's ball is never dropped, `crate::screening`), so a point where they are
    /// all positive is inside the balls, where every dropped constraint is ≥ 10⁻³
    /// (`screening::MARGIN`) > 10⁻⁴. So the start taken, and whether it is taken, are the same;
    /// where it is not positive, the caller computes the smallest of all for phase 1.
    ///
    /// [`Bounds::kept`]: super::iterate::Bounds::kept
    fn choose_start(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        push: F,
        blends: core::ops::Range<usize>,
        kept: bool,
    ) -> Result<F, SolveError> {
        let n = p.n_vars();
        let inf = F::lit(f64::INFINITY);
        let margin = F::lit(INTERIOR_MARGIN);
        let (bounds, trial) = (&self.work.bounds, &mut self.work.trial);
        let screen = if kept {
            bounds.kept(Phase::Optimality)
        } else {
            &Screen::NONE
        };
        let mut best_min = -inf;
        // The blends in F before the loop: converting f64 literals inside it would be run-time
        // soft-float in f32 on the MCU.
        let thetas = BLENDS.map(F::lit);
        let first = blends.start;
        for (b, &th) in thetas.iter().enumerate().take(blends.end).skip(first) {
            for k in 0..n {
                let w = warm
                    .get(k)
                    .copied()
                    .filter(|v| v.finite())
                    .unwrap_or(F::zero());
                let inset = push * (bounds.hi[k] - bounds.lo[k]);
                let rest = p.rest_command(k);
                trial[k] = clamp(
                    rest + th * (w - rest),
                    bounds.lo[k] + inset,
                    bounds.hi[k] - inset,
                );
            }
            let m = p.min_kept_constraint(&trial[..n], screen);
            self.meter.charge(self.costs.value);
            if !m.finite() && m != inf {
                return Err(SolveError::NonFinite);
            }
            if m > best_min || b == first {
                best_min = m;
                self.it.z[..n].copy_from_slice(&trial[..n]);
                trace!(trace::Event::Blend {
                    blend: crate::capacity::index_u8(b),
                    min_g: m.to_f64(),
                    worst: trace::worst_constraint(p, &trial[..n]),
                });
            }
            if m >= margin {
                break;
            }
        }
        Ok(best_min)
    }

    /// Phase 1 from the start (whose smallest constraint is `best_min` ≤ 0), with
    /// s = 1 − `best_min` and μ₀ = `mu_init`; `warm` (a warm tick under
    /// [`Settings::fast_warm`]): s = 10⁻² − `best_min` and μ₀ = `mu_warm`, since the warm start
    /// is near a feasible point. `None`: a strictly feasible point, on to phase 2. Otherwise
    /// the status to return with phase 1's last iterate: `Infeasible` if phase 1 converged.
    fn feasibility_phase(
        &mut self,
        p: &Problem<F>,
        settings: &Settings<F>,
        best_min: F,
        warm: bool,
        iterations: &mut u16,
    ) -> Option<Status> {
        let n = p.n_vars();
        self.work.z_ref[..n].copy_from_slice(&self.it.z[..n]);
        let (s0, mu0) = if warm {
            (F::lit(WARM_PHASE1_SLACK), settings.mu_warm)
        } else {
            (F::one(), settings.mu_init)
        };
        self.it.z[n] = s0 - best_min;
        let coarse = settings.fast_warm && coarse::<F>();
        let tol1 =
            settings
                .tolerance
                .fmax(F::lit(if coarse { PHASE1_TOL_FAST } else { PHASE1_TOL }));
        let cap = settings.max_iterations;
        let end = self.run(
            p,
            Phase::Feasibility,
            mu0,
            tol1,
            false,
            iterations,
            cap,
            false,
        );
        let feasible = end == LoopEnd::Feasible || {
            // The check of phase 1's last point is a value pass like any other: a budget that
            // has no room for it ends the solve there (phase 1 stopped by the budget leaves
            // only the answer's reserved pass).
            if !self.meter.try_charge(self.costs.value) {
                return Some(Status::BudgetExhausted);
            }
            self.it.z[n] < F::zero() && p.min_constraint(&self.it.z[..n]) > F::zero()
        };
        if feasible {
            return None;
        }
        match end {
            LoopEnd::Converged => Some(Status::Infeasible),
            LoopEnd::Stopped(status) => Some(status),
            LoopEnd::Feasible => None,
        }
    }

    /// The solution at the iterate: its commands projected onto the box and the speed disc (a
    /// last safeguard, [`Problem::project_command`]), f and the smallest constraint there (the
    /// value pass reserved in the work budget). A non-finite command is the error `NonFinite`.
    fn finish(
        &mut self,
        p: &Problem<F>,
        status: Status,
        iterations: u16,
        kkt: F,
    ) -> Result<Solution<F>, SolveError> {
        self.finish_with(p, status, iterations, kkt, None)
    }

    /// [`Self::finish`], with `known` the objective and the smallest kept constraint at the
    /// iterate when phase 2's loop has them (its last merit there). When the projection leaves
    /// every command as it is, they are the answer's, bit for bit ([`Problem::objective`] and
    /// the same constraint values at the same point), and one objective evaluation is saved;
    /// the smallest kept constraint is the smallest of all when nothing is dropped, or when it
    /// is at most `screening::MARGIN`, below which no dropped constraint is at a point of
    /// phase 2 (`choose_start`'s argument), which saves the value pass over all constraints.
    fn finish_with(
        &mut self,
        p: &Problem<F>,
        status: Status,
        iterations: u16,
        kkt: F,
        known: Option<(F, F)>,
    ) -> Result<Solution<F>, SolveError> {
        let n = p.n_vars();
        let mut commands = [F::zero(); MAX_VARS];
        for k in 0..n {
            let v = self.it.z[k];
            if !v.finite() {
                return Err(SolveError::NonFinite);
            }
            commands[k] = v;
        }
        p.project_command(&mut commands[..n]);
        let known = known.filter(|_| commands[..n] == self.it.z[..n]);
        let objective = match known {
            Some((f, _)) => f,
            None => p.objective(&commands[..n]),
        };
        let dropped = self.work.bounds.kept(Phase::Optimality).any();
        let min_constraint = match known {
            Some((_, m)) if m.finite() && (!dropped || m <= F::lit(screening::MARGIN)) => m,
            _ => p.min_constraint(&commands[..n]),
        };
        trace!(trace::Event::End {
            iterations,
            u: trace::commands(&commands, n),
        });
        self.meter.charge(self.costs.value);
        Ok(Solution {
            commands,
            status,
            iterations,
            objective,
            kkt_residual: kkt,
            min_constraint,
            work: self.meter.used(),
        })
    }
}
