//! The hand-written solver: a primal-dual interior-point method (log barrier, condensed Newton
//! system, fraction-to-boundary steps) whose iterates never leave the command box.
//!
//! # The problem
//! ```text
//! min_u f(u)   s.t.  g_k(u) ≥ 0   (k = 1..m, the constraints of [`crate::problem`]),
//!                    lo ≤ u ≤ hi  (the command box)
//! ```
//! f is eq. 14a; the g_k are eqs. 11 and 13 (14c, 14d), the separation and the workspace.
//!
//! # Optimality (KKT) conditions
//! With multipliers λ ≥ 0 for g and ν_lo, ν_hi ≥ 0 for the box, the Lagrangian is
//! `L = f − Σ λ_k g_k − ν_loᵀ(u − lo) − ν_hiᵀ(hi − u)` and a KKT point satisfies
//!
//! ```text
//! stationarity       ∇f − Σ λ_k ∇g_k − ν_lo + ν_hi = 0
//! complementarity    λ_k g_k = 0,  ν_lo,i (u_i − lo_i) = 0,  ν_hi,i (hi_i − u_i) = 0
//! feasibility        g ≥ 0, lo ≤ u ≤ hi, λ, ν ≥ 0
//! ```
//!
//! The **KKT residual** (`kkt`) is the ∞-norm of the stationarity and complementarity terms
//! (the iterates are always feasible), with the stationarity divided by IPOPT's scale
//! `s_d = max(1, mean multiplier / 100)` so that large multipliers do not demand more digits
//! than the arithmetic has. `Solved` means KKT residual ≤ `tolerance` (default 1e-8 in f64,
//! 1e-6 in f32; a configured tolerance is never taken below 1e-6 in f32).
//!
//! # Barrier subproblems and the Newton step
//! For μ > 0 the method follows the central path, where the complementarity products equal μ
//! (`barrier`). Linearising the perturbed KKT system and eliminating the multiplier steps
//! gives the condensed system (`kkt`; Σ = diag(λ/g), Σ_box = diag(ν_lo/(u − lo) +
//! ν_hi/(hi − u)))
//!
//! ```text
//! (∇²f − Σ λ_k ∇²g_k + Jᵀ Σ J + Σ_box + τI) d = −∇φ_μ,
//! ∇φ_μ = ∇f − μ Σ ∇g_k/g_k − μ/(u − lo) + μ/(hi − u)       (gradient of the barrier function)
//! dλ_k = μ/g_k − λ_k − (λ_k/g_k)·∇g_kᵀ d,   dν_lo = μ/(u − lo) − ν_lo − ν_lo/(u − lo)·d, …
//! ```
//!
//! τ ≥ 0 is raised from 0 until the Cholesky factorisation succeeds (the trace objective is
//! not convex), which makes d a descent direction for φ_μ.
//!
//! # One iteration (`Solver::run` in `engine`, one named call per step)
//! 1. `assemble`: evaluate f, g and their exact derivatives (analytic, no finite differences)
//!    into the condensed Newton matrix, and the residuals;
//! 2. `check_termination`: a non-finite KKT residual is a `NumericalFault`; a residual
//!    ≤ tolerance is converged;
//! 3. `Barrier::update`: if the μ-subproblem's residual is ≤ 10·μ, lower
//!    μ ← max(μ_end, min(0.2·μ, μ^1.5)) (IPOPT's superlinear rule), as often as it holds, at no
//!    extra evaluation cost; then the barrier gradient ∇φ_μ and φ_μ at the new μ (a non-finite
//!    φ_μ is a stall);
//! 4. at the iteration cap, stop;
//! 5. `newton_direction`: solve the condensed system for d;
//! 6. `line_search`: fraction-to-boundary, the largest α ≤ 1 that keeps u at least 1 % of its
//!    distance inside each bound; the cone-tip strategy (below) if d crosses a cone's tip; then
//!    backtrack α ← α/2 until every g_k(u + αd) > 0 and Armijo holds:
//!    `φ_μ(u + αd) ≤ φ_μ(u) + 10⁻⁴·α·∇φ_μᵀd` (no such α in 30 halvings: `Stalled`);
//! 7. `Damping::after_step` (below);
//! 8. `step_duals`, `accept`: step the multipliers by the same α, each kept ≥ 1 % of its old
//!    value and within [μ/(10¹⁰ g), 10¹⁰ μ/g] of the central path; then the primal point;
//! 9. `track_progress`: phase 1 stops at a strictly feasible point; phase 2 keeps the best
//!    iterate.
//!
//! Two safeguards (`safeguards`) make the Newton model trustworthy on this problem:
//! - **The norm's cone.** Outside its core ‖u‖ < η the smoothed norm √(‖u‖² + η²) is nearly
//!   a cone with almost no curvature along u, so for a robot whose optimum is at rest the exact
//!   Newton step jumps across the tip (to the far side, by up to 10³ m/s). When a step reverses
//!   some robot's command from outside the core and fails the Armijo test, the solver first
//!   tries that robot at rest (d_i = −u_i); if that fails too, it re-solves with the norm's
//!   majoriser curvature w2·I/n for that robot (the IRLS step, which cannot overshoot). The
//!   chain is the named strategy `ConeTipStrategy`: Newton, Rest, Majorise.
//! - **Damping.** A step that had to be cut below α = ¼ means the quadratic model is poor
//!   there (the trace is not convex): the next factorisation starts from a Levenberg–Marquardt
//!   τ ≥ 10⁻⁴ × the objective's curvature, ×4 per further short step, ÷10 per full step
//!   (and, under [`Settings::fast_warm`], ÷2 per step of α in [¼, 1)).
//!
//! The box is never violated: steps are cut to stay strictly inside it, and the returned
//! command is projected onto it as a last safeguard.
//!
//! # Start, phase 1 and infeasibility (`phase`, `warm`)
//! [`Solver::solve`] starts from the given commands pushed 1 % of the box width inside the
//! box, with μ₀ = `mu_init` = 10⁻¹ and central multipliers. [`Solver::solve_warm`] (each tick
//! after the first) also reuses the previous tick's multipliers when the constraint layout is
//! unchanged and the previous solve ended `Solved`, with μ₀ = `mu_warm` = 10⁻³ and a push of
//! 10⁻⁵. The start is blended toward the rest command (0, or the reported velocity under an acceleration bound; θ = 1, ¾, ½, 0) until every constraint is ≥ 10⁻⁴.
//! If no blend is strictly feasible, `Phase::Feasibility` solves
//! `min s + ρ/2·‖u − u₀‖²  s.t. g_k(u) + s ≥ 0, u ∈ box` (ρ = 10⁻³) with the same machinery
//! from `s = 1 − min_k g_k`, and stops as soon as `s ≤ −10⁻⁴` (a strictly feasible point: on
//! to `Phase::Optimality`, with fresh multipliers and μ₀ = `mu_init`). If phase 1 converges
//! (residual ≤ max(tolerance, 10⁻⁶)) with `s ≥ 0`, no command satisfies every constraint,
//! locally: the status is `Infeasible` and the command is the phase-1 solution, which
//! minimises the largest violation.
//!
//! **The warm-tick rules** ([`Settings::fast_warm`], the planner's default under every limits
//! but the paper's; docs/PERFORMANCE.md, "Where a warm tick's iterations go" and "The start of
//! a tick, and the floor rules under every formulation"). A warm start that violates a
//! constraint is repaired by projection steps (`repair`) before any blend toward rest, which
//! runs only when the repair fails; the start's and the repair's passes see only the
//! constraints phase 2 keeps (the screening's), with the smallest of all computed for phase 1.
//! A solve whose previous one did not end `Solved` starts near: from the previous commands at
//! μ₀ = `mu_warm`, central multipliers. On such a start, when it is infeasible, phase 1 starts
//! from `s = 10⁻² − min_k g_k` at μ₀ = `mu_warm`, and phase 2 after it from `mu_warm`/10 (the
//! start is near the tick's optimum, and the violated constraint is the one active there).
//!
//! **The floor rules** ([`Settings::floor_rules`], the planner's default under every
//! formulation in f32, and in f64 under every limits but the paper's): the **floor stop**, a
//! line search that cuts the step to α ≤ 1/16 from an
//! iterate whose KKT residual is ≤ 10·tolerance, ends the solve `Solved` there; in f32 only,
//! three such short steps in a row otherwise end it `Stalled`, and the stagnation rule lowers
//! μ when a μ-subproblem's residual stops falling. In f32 a complementarity product that the
//! rounding of g_k holds at 1–2·10⁻⁶, or a stationarity the ill-conditioned Newton system
//! cannot resolve, and in f64 a residual held just above its 10⁻⁸, otherwise cost every
//! remaining iteration a dozen rejected trial points up to the cap.
//!
//! # Bounded work
//! At most `max_iterations` Newton iterations in total (phase 1 + phase 2; default 50). Each
//! does two passes over the constraints with derivatives, at most three Cholesky
//! factorisations of at most 2M + 1 = 33 variables (the cone safeguard re-solves), each retried
//! with a larger τ at most 40 times, and at most 32 value evaluations (two cone trials and 30
//! backtracking steps). On the cap the status is `IterationLimit` and the command is the best
//! feasible iterate seen (lowest f), or, if phase 1 never reached feasibility, the
//! least-violation iterate. A stalled line search (`Stalled`) and a non-finite KKT residual
//! (`NumericalFault`) return the same command; a problem that is not finite at the start is
//! the error [`SolveError::NonFinite`].
//!
//! **The work budget** (`budget`, [`WorkBudget`]): each solve also counts its work in
//! deterministic units (a value pass over the constraints, a derivative pass, a
//! factorisation, each weighted by the problem's size) and stops before a pass that would
//! not fit the budget, with the status `BudgetExhausted` and the same command as
//! `IterationLimit`. The tick's budget comes from dt and the board's instruction rate
//! ([`WorkBudget::for_tick`]), so no Config makes a tick run past its period.
//!
//! **What the returned command satisfies.** Every phase-2 iterate is strictly feasible for
//! the constraints as the barrier sees them: the start is kept only once every g_k ≥ 10⁻⁴
//! (or phase 1 ended at s ≤ −10⁻⁴), and the line search accepts a trial point only if every
//! g_k(u + αd) > 0 and it is strictly inside the box. For each family that is: the sensing
//! zones and eq. 13 in their barrier form (under an acceleration bound, the share 1 − γ
//! evaluated at the current positions too: `problem`, "The barrier form"), the standoffs with
//! their braking-aware recovery floor (so a feasible iterate may be below d_s while it
//! recovers, which the tick reports as `Infeasible` for a `Solved` answer), the speed and
//! acceleration discs, the separations and the workspace box. The best iterate is the lowest
//! f among them, starting with phase 2's first, so a stopped solve is never worse than its
//! start. If phase 1 never reached a strictly feasible point, the command is phase 1's last
//! iterate, the least violation found (as for `Infeasible`).
//!
//! # Layout
//! `settings` and `status` are the interface; `budget` the work count; `workspace` holds the scratch buffers,
//! `iterate` the primal-dual point and the box, `warm` what survives between solves;
//! `kkt` assembles and factors the Newton system, `barrier` is φ_μ and its μ rule,
//! `line_search` and `safeguards` choose the step, `engine` is the loop and `phase`
//! the start and the two phases around it.

/// Records a [`trace::Event`] (its expression is evaluated) with the planner's feature
/// `trace`; without it, expands to nothing.
macro_rules! trace {
    ($e:expr) => {
        #[cfg(feature = "trace")]
        $crate::solver::trace::record($e);
    };
}

mod barrier;
mod budget;
mod engine;
pub(crate) use engine::coarse;
mod iterate;
mod kkt;
mod line_search;
mod phase;
mod repair;
mod safeguards;
mod settings;
mod status;
#[cfg(feature = "trace")]
pub mod trace;
mod warm;
mod workspace;

use crate::model::ControlCost;
use crate::problem::Problem;
use crate::Real;

pub use budget::{
    WorkBudget, DERIVATIVE_WEIGHT, INSTRUCTIONS_PER_UNIT, MULADDS_PER_UNIT,
    REFERENCE_INSTRUCTIONS_PER_S, SOLVE_SHARE,
};
pub use settings::{Settings, SettingsError};
pub use status::{Solution, SolveError, Status};

use budget::Meter;
use iterate::Iterate;
use safeguards::Damping;
use warm::{Start, WarmStart};
use workspace::Workspace;

/// The solver: its workspace, its iterate and its warm-start state, allocated once and reused
/// every tick.
///
/// At full capacity: two packed symmetric 33 × 33 matrices (Newton matrix and its factor),
/// twelve vectors of 2M + 1 = 33 scalars and one multiplier per constraint
/// ([`crate::capacity::MAX_CONSTRAINTS`] = 1 304): 2·561 + 12·33 + 1 304 = 2 822 scalars
/// (11.0 KiB in f32).
#[derive(Clone)]
#[repr(C)]
pub struct Solver<F: Real> {
    /// The primal-dual point; its multipliers are the next solve's warm start.
    it: Iterate<F>,
    /// Scratch: the Newton system, the box, the trial and best points (rebuilt every solve).
    work: Workspace<F>,
    /// What else survives between solves: the last layout and status, the last τ.
    warm: WarmStart<F>,
    /// Levenberg–Marquardt damping: per solve, carried from phase 1 into phase 2.
    damping: Damping<F>,
    /// KKT residual at the last evaluated iterate (a solve that stalls before evaluating one
    /// reports the previous value).
    kkt_of_last: F,
    /// The objective and the smallest kept constraint at the iterate, from the merit the loop
    /// last evaluated there (phase 2's answer when the loop converged: the answer need not
    /// evaluate them again).
    at_iterate: (F, F),
    /// The work units of this solve against its budget ([`WorkBudget`]).
    meter: Meter,
    /// The units of a value pass, a derivative pass and a factorisation of this solve's
    /// problem (`budget`), computed once per solve.
    costs: budget::Costs,
}

impl<F: Real> Default for Solver<F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Real> Solver<F> {
    /// A solver with empty buffers and no warm start.
    pub fn new() -> Self {
        Self {
            work: Workspace::new(),
            it: Iterate::new(),
            warm: WarmStart::new(),
            damping: Damping::new(),
            kkt_of_last: F::zero(),
            at_iterate: (F::zero(), F::zero()),
            meter: Meter::new(WorkBudget::UNLIMITED, 0),
            costs: budget::Costs::ZERO,
        }
    }

    /// Back to the state of [`Solver::new`], in place (field by field, so that no temporary
    /// `Solver` is built on the stack).
    pub fn reset(&mut self) {
        self.work.reset();
        self.it.reset();
        self.warm.reset();
        self.damping = Damping::new();
        self.kkt_of_last = F::zero();
        self.at_iterate = (F::zero(), F::zero());
        self.meter = Meter::new(WorkBudget::UNLIMITED, 0);
    }

    /// Solves `problem` from scratch, starting from the commands `warm` (`2·n_robots`, e.g.
    /// zero), with multipliers on the central path of μ₀ = `mu_init`.
    ///
    /// **Second start** (`settings.second_start`). With the smoothed norm, a robot at rest sits
    /// in a bowl of width η whose curvature w2/η makes rest a strict local minimum whenever its
    /// trace gradient is below w2, even if moving would pay off. So when the first solve ends
    /// `Solved` with a robot at rest (‖u_i‖ < 10η), the solver also solves the same problem
    /// with the squared norm (no bowl) from the same start, then the original problem from
    /// that solution, and the same again with the norm smoothed by η = 0.1 m/s (a bowl 10³
    /// times wider and shallower), and returns the lowest `Solved` result. The iterations of
    /// all five solves are reported (at most 5 × `max_iterations`). [`Solver::solve_warm`]
    /// never does this: a tick starts from the previous tick's solution.
    pub fn solve(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        settings: &Settings<F>,
    ) -> Result<Solution<F>, SolveError> {
        let cold = Start::cold(settings);
        let m = p.n_constraints();
        let first = self.solve_inner(p, m, warm, settings, cold)?;
        if !settings.second_start
            || first.status != Status::Solved
            || !Self::has_robot_at_rest(p, &first.commands)
        {
            return Ok(first);
        }
        let n = p.n_vars();
        let mut best = first;
        let mut iterations = first.iterations;
        let mut work = first.work;
        let mut best_is_last = true;
        // Two bridges out of the bowl: the squared norm (no bowl at all), and a norm smoothed
        // 10³ times wider (η = 0.1 m/s), whose shallow bowl lets the trace pull robots out.
        for bridge_control in [ControlCost::Squared, ControlCost::Norm { eta: F::lit(0.1) }] {
            let mut smooth = p.clone();
            smooth.control = bridge_control;
            let bridge = self.solve_inner(&smooth, m, warm, settings, cold)?;
            let second = self.solve_inner(p, m, &bridge.commands[..n], settings, cold)?;
            iterations = iterations
                .saturating_add(bridge.iterations)
                .saturating_add(second.iterations);
            work = work.saturating_add(bridge.work).saturating_add(second.work);
            let better = second.status == Status::Solved
                && second.objective < best.objective - F::lit(1e-12) * best.objective.abs();
            if better {
                best = second;
            }
            best_is_last = better;
        }
        best.iterations = iterations;
        best.work = work;
        // The multipliers in the iterate are the last solve's: a warm start after this must
        // not reuse them unless the kept result is that solve's.
        self.warm.last_solved = best_is_last;
        Ok(best)
    }

    /// Whether some robot's command is inside the smoothed norm's bowl (‖u_i‖ < 10η).
    fn has_robot_at_rest(p: &Problem<F>, u: &[F]) -> bool {
        let Some(eta) = p.cone_core() else {
            return false;
        };
        let limit = F::lit(100.0) * eta * eta;
        (0..p.n_robots).any(|i| u[2 * i] * u[2 * i] + u[2 * i + 1] * u[2 * i + 1] < limit)
    }

    /// Solves a problem that follows the previous one (the next tick): starts from the
    /// previous commands `warm` and, when the previous solve ended `Solved` on a problem with
    /// the same constraints, from its multipliers, with the small μ₀ = `mu_warm`.
    pub fn solve_warm(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        settings: &Settings<F>,
    ) -> Result<Solution<F>, SolveError> {
        let m = p.n_constraints();
        let start = self.warm.start_for(p, m, settings);
        self.solve_inner(p, m, warm, settings, start)
    }

    /// Both phases from `start` on `p`, which has `m` constraints, then what the next warm
    /// start may reuse.
    fn solve_inner(
        &mut self,
        p: &Problem<F>,
        m: usize,
        warm: &[F],
        settings: &Settings<F>,
        start: Start<F>,
    ) -> Result<Solution<F>, SolveError> {
        // The answer's value pass (objective and smallest constraint) is reserved.
        self.costs = budget::Costs::of(p, m);
        self.meter = Meter::new(settings.work_budget, self.costs.value);
        let result = self.solve_phases(p, warm, settings, start);
        self.warm.record(p, m, &result);
        result
    }
}
