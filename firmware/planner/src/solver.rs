//! The hand-written solver: a primal-dual interior-point method (log barrier, condensed Newton
//! system, fraction-to-boundary steps) whose iterates never leave the command box.
//!
//! # The problem
//! ```text
//! min_u f(u)   s.t.  g_k(u) ≥ 0   (k = 1..m, the constraints of [`crate::problem`]),
//!                    lo ≤ u ≤ hi  (the command box)
//! ```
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
//! The **KKT residual** is the ∞-norm of the stationarity and complementarity terms (the
//! iterates are always feasible), with the stationarity divided by IPOPT's scale
//! `s_d = max(1, mean multiplier / 100)` so that large multipliers do not demand more digits
//! than the arithmetic has. `Solved` means KKT residual ≤ `tolerance` (default 1e-8
//! in f64, 1e-6 in f32; a configured tolerance is never taken below 1e-6 in f32).
//!
//! # Barrier subproblems and the Newton step
//! For μ > 0 the method follows the central path, where the complementarity products equal μ.
//! Linearising the perturbed KKT system and eliminating the multiplier steps gives the
//! condensed system (Σ = diag(λ/g), Σ_box = diag(ν_lo/(u − lo) + ν_hi/(hi − u)))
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
//! # One iteration
//! 1. evaluate f, g and their exact derivatives (analytic, no finite differences);
//! 2. if the μ-subproblem's residual is ≤ 10·μ, lower μ ← max(μ_end, min(0.2·μ, μ^1.5))
//!    (IPOPT's superlinear rule), as often as it holds, at no extra evaluation cost;
//! 3. solve the condensed system for d;
//! 4. fraction-to-boundary: the largest α ≤ 1 that keeps u at least 1 % of its distance inside
//!    each bound; then backtrack α ← α/2 until every g_k(u + αd) > 0 and Armijo holds:
//!    `φ_μ(u + αd) ≤ φ_μ(u) + 10⁻⁴·α·∇φ_μᵀd`;
//! 5. step the multipliers by the same α, each kept ≥ 1 % of its old value and within
//!    [μ/(10¹⁰ g), 10¹⁰ μ/g] of the central path.
//!
//! Two safeguards make the Newton model trustworthy on this problem:
//! - **The norm's cone.** Outside its core ‖u‖ < η the smoothed norm √(‖u‖² + η²) is nearly
//!   a cone with almost no curvature along u, so for a robot whose optimum is at rest the exact
//!   Newton step jumps across the tip (to the far side, by up to 10³ m/s). When a step reverses
//!   some robot's command from outside the core and fails the Armijo test, the solver first
//!   tries that robot at rest (d_i = −u_i); if that fails too, it re-solves with the norm's
//!   majoriser curvature w2·I/n for that robot (the IRLS step, which cannot overshoot).
//! - **Damping.** A step that had to be cut below α = ¼ means the quadratic model is poor
//!   there (the trace is not convex): the next factorisation starts from a Levenberg–Marquardt
//!   τ ≥ 10⁻⁴ × the objective's curvature, ×4 per further short step, ÷10 per full step.
//!
//! The box is never violated: steps are cut to stay strictly inside it, and the returned
//! command is projected onto it as a last safeguard.
//!
//! # Start, phase 1 and infeasibility
//! [`Solver::solve`] starts from the given commands pushed 1 % of the box width inside the
//! box, with μ₀ = 10⁻² and central multipliers. [`Solver::solve_warm`] (each tick after the
//! first) also reuses the previous tick's multipliers when the constraint layout is unchanged,
//! with μ₀ = 10⁻³ and a push of 10⁻⁵. The start is blended toward zero (θ = 1, ¾, ½, 0) until
//! every constraint is ≥ 10⁻⁴. If no blend
//! is strictly feasible, phase 1 solves `min s + ρ/2·‖u − u₀‖²  s.t. g_k(u) + s ≥ 0, u ∈ box`
//! (ρ = 10⁻³) with the same machinery from `s = 1 − min_k g_k`, and stops as soon as
//! `s ≤ −10⁻⁴` (a strictly feasible point: on to phase 2). If phase 1 converges (residual
//! ≤ max(tolerance, 10⁻⁶)) with `s ≥ 0`, no command satisfies every constraint, locally: the
//! status is `Infeasible` and the command is the phase-1 solution, which minimises the largest
//! violation.
//!
//! # Bounded work
//! At most `max_iterations` Newton iterations in total (phase 1 + phase 2; default 50). Each
//! does two passes over the constraints with derivatives, at most three Cholesky
//! factorisations of at most (2M + 1)² = 33² (the cone safeguard re-solves), each retried with a
//! larger τ at most 40 times, and at most 32 value evaluations (two cone trials and 30
//! backtracking steps). On the cap
//! the status is `IterationLimit` and the command is the best feasible iterate seen (lowest f),
//! or, if phase 1 never reached feasibility, the least-violation iterate.

use crate::capacity::{MAX_CONSTRAINTS, MAX_VARS, MAX_VARS_PHASE1};
use crate::linalg::SymMatrix;
use crate::linalg::{cholesky_in_place, cholesky_solve};
use crate::model::ControlCost;
use crate::problem::Problem;
use crate::Real;

const NP: usize = MAX_VARS_PHASE1;

/// How a solve ended. Not converging is a status, not an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// KKT residual ≤ tolerance.
    Solved,
    /// The iteration cap (or a line search that could make no progress at this precision)
    /// stopped the solver first; the command is the best feasible iterate seen.
    IterationLimit,
    /// No command satisfies every constraint; the command minimises the largest violation.
    Infeasible,
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Solved => "Solved",
            Status::IterationLimit => "IterationLimit",
            Status::Infeasible => "Infeasible",
        }
    }
}

/// A fault in the computation itself (non-finite data), as opposed to a [`Status`].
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

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings<F> {
    /// KKT-residual tolerance.
    pub tolerance: F,
    /// Newton-iteration cap per solve.
    pub max_iterations: u16,
    /// Initial barrier parameter μ₀ of a cold start.
    pub mu_init: F,
    /// μ₀ of a warm start ([`Solver::solve_warm`]), where the previous solution and its
    /// multipliers are close to the new optimum.
    pub mu_warm: F,
    /// [`Solver::solve`] tries a second start when a robot ends at rest (see there). Off by
    /// default; `host solve` turns it on. At most triples the work of a cold solve.
    pub second_start: bool,
}

impl<F: Real> Default for Settings<F> {
    fn default() -> Self {
        Self {
            tolerance: F::default_tolerance(),
            max_iterations: 50,
            mu_init: F::lit(1e-1),
            mu_warm: F::lit(1e-3),
            second_start: false,
        }
    }
}

/// The result of a solve.
#[derive(Clone, Copy, Debug)]
pub struct Solution<F> {
    /// Commands `[u_0x, u_0y, u_1x, …]` (m/s); the first `2·n_robots` are meaningful. Always
    /// finite and inside the box.
    pub commands: [F; MAX_VARS],
    pub status: Status,
    /// Newton iterations used (phase 1 + phase 2).
    pub iterations: u16,
    /// f(u) at the returned commands.
    pub objective: F,
    /// KKT residual at the last iterate.
    pub kkt_residual: F,
    /// The smallest constraint value at the returned commands.
    pub min_constraint: F,
}

const INTERIOR_MARGIN: f64 = 1e-4;
const BOUND_PUSH: f64 = 1e-2;
const WARM_BOUND_PUSH: f64 = 1e-5;
const PHASE1_PROX: f64 = 1e-3;
const PHASE1_TOL: f64 = 1e-6;
const MAX_BACKTRACKS: usize = 30;
const ARMIJO: f64 = 1e-4;
const KAPPA_EPS: f64 = 10.0;
const KAPPA_MU: f64 = 0.2;
const KAPPA_SIGMA: f64 = 1e10;
const TAU_MIN: f64 = 0.99;

enum LoopEnd {
    Converged,
    Cap,
    Stall,
    Phase1Feasible,
}

/// Residuals at the current iterate.
#[derive(Clone, Copy)]
struct Residuals<F> {
    /// ‖∇_u L‖∞.
    stationarity: F,
    /// Smallest and largest complementarity product.
    comp_min: F,
    comp_max: F,
}

impl<F: Real> Residuals<F> {
    /// The μ-subproblem's residual.
    fn at(&self, mu: F) -> F {
        self.stationarity
            .fmax((self.comp_max - mu).abs())
            .fmax((mu - self.comp_min).abs())
    }
}

/// The solver's workspace: every buffer, allocated once and reused every tick.
///
/// Two packed symmetric `(2M+1)²` matrices (Newton matrix and its factor), twelve vectors of
/// `2M+1` scalars and one multiplier per constraint: 2·561 + 12·33 + 2 168 = 3 686 scalars at
/// full capacity (14.4 KiB in f32).
#[derive(Clone)]
pub struct Solver<F: Real> {
    hess: SymMatrix<F>,
    factor: SymMatrix<F>,
    grad_f: [F; NP],
    /// −Σ ∇g_k/g_k − 1/(u − lo) + 1/(hi − u): ∇φ_μ = grad_f + μ·grad_b.
    grad_b: [F; NP],
    grad: [F; NP],
    dir: [F; NP],
    z: [F; NP],
    trial: [F; NP],
    best: [F; NP],
    lo: [F; NP],
    hi: [F; NP],
    nu_lo: [F; NP],
    nu_hi: [F; NP],
    lam: [F; MAX_CONSTRAINTS],
    z_ref: [F; NP],
    free: [u8; NP],
    /// Last successful Hessian regularisation τ.
    reg: F,
    /// Levenberg–Marquardt damping: the τ each factorisation starts from. Raised when the
    /// line search had to cut a step short, lowered after full steps.
    damping: F,
    /// KKT residual at the last evaluated iterate.
    kkt_of_last: F,
    /// Whether the multipliers in `lam`, `nu_lo`, `nu_hi` are reused as the start.
    warm_duals: bool,
    /// The previous solve ended Solved, with (variables, constraints) = `last_layout`.
    last_solved: bool,
    last_layout: (usize, usize),
    /// Largest diagonal entry of the objective's Hessian at the last iterate: the scale of
    /// the regularisation τ.
    curvature_scale: F,
}

impl<F: Real> Default for Solver<F> {
    fn default() -> Self {
        Self::new()
    }
}

/// Adds one constraint's `σ·∇g∇gᵀ − λ·dt²·∇²g` to the Newton matrix over its `M` variables
/// `idx` (each pair once, at the entry whose row is the larger index).
#[inline(always)]
fn add_curvature<F: Real, const M: usize>(
    hess: &mut SymMatrix<F>,
    idx: &[usize; 4],
    gu: &[F; 4],
    sigma: F,
    l_dt2: F,
    lhess: &[[F; 4]; 4],
) {
    for r in 0..M {
        for c in 0..M {
            if idx[r] >= idx[c] {
                hess.add_lower(idx[r], idx[c], sigma * gu[r] * gu[c] - l_dt2 * lhess[r][c]);
            }
        }
    }
}

/// The barrier sum −Σ ln x over positive x. For f64, term by term. For f32
/// ([`Real::LN_OF_PRODUCT`]) as −ln Π x: the product is kept as mantissa × 2^exponent and
/// takes one logarithm at the end (libm's `logf` was 8 % of the instructions of an MCU tick;
/// the product is at least as accurate as the f32 sum of the terms' logarithms). A factor
/// outside [2⁻⁶⁰, 2⁶⁰] takes its own logarithm, so that the product cannot leave f32's range.
struct NegLnSum<F> {
    sum: F,
    prod: F,
    exp2: i32,
}

impl<F: Real> NegLnSum<F> {
    #[inline(always)]
    fn new() -> Self {
        Self {
            sum: F::zero(),
            prod: F::one(),
            exp2: 0,
        }
    }

    #[inline(always)]
    fn add(&mut self, x: F) {
        if F::LN_OF_PRODUCT && x >= F::lit(TWO_M60) && x <= F::lit(TWO_P60) {
            self.prod *= x;
            if !(self.prod >= F::lit(TWO_M60) && self.prod <= F::lit(TWO_P60)) {
                let (m, e) = self.prod.frexp();
                self.prod = m;
                self.exp2 += e;
            }
        } else {
            self.sum -= x.ln();
        }
    }

    /// −ln a − ln b (in f64 as −(ln a + ln b), as the barrier always added them).
    #[inline(always)]
    fn add_pair(&mut self, a: F, b: F) {
        if F::LN_OF_PRODUCT {
            self.add(a);
            self.add(b);
        } else {
            self.sum -= a.ln() + b.ln();
        }
    }

    #[inline(always)]
    fn value(&self) -> F {
        if F::LN_OF_PRODUCT {
            let e = F::from_count(self.exp2.unsigned_abs() as usize);
            let e = if self.exp2 < 0 { -e } else { e };
            self.sum - (self.prod.ln() + e * F::lit(core::f64::consts::LN_2))
        } else {
            self.sum
        }
    }
}

/// 2⁻⁶⁰ and 2⁶⁰: the range of the product in [`NegLnSum`].
const TWO_M60: f64 = 8.673_617_379_884_035e-19;
const TWO_P60: f64 = 1.152_921_504_606_847e18;

fn clamp<F: Real>(x: F, lo: F, hi: F) -> F {
    x.fmax(lo).fmin(hi)
}

impl<F: Real> Solver<F> {
    pub fn new() -> Self {
        let z = [F::zero(); NP];
        Self {
            hess: SymMatrix::zeros(),
            factor: SymMatrix::zeros(),
            grad_f: z,
            grad_b: z,
            grad: z,
            dir: z,
            z,
            trial: z,
            best: z,
            lo: z,
            hi: z,
            nu_lo: z,
            nu_hi: z,
            lam: [F::zero(); MAX_CONSTRAINTS],
            z_ref: z,
            free: [0; NP],
            reg: F::zero(),
            damping: F::zero(),
            kkt_of_last: F::zero(),
            warm_duals: false,
            last_solved: false,
            last_layout: (0, 0),
            curvature_scale: F::one(),
        }
    }

    /// Back to the state of [`Solver::new`], in place (field by field, so that no temporary
    /// `Solver` is built on the stack).
    pub fn reset(&mut self) {
        let zero = F::zero();
        self.hess.clear(MAX_VARS_PHASE1);
        self.factor.clear(MAX_VARS_PHASE1);
        for v in [
            &mut self.grad_f,
            &mut self.grad_b,
            &mut self.grad,
            &mut self.dir,
            &mut self.z,
            &mut self.trial,
            &mut self.best,
            &mut self.lo,
            &mut self.hi,
            &mut self.nu_lo,
            &mut self.nu_hi,
            &mut self.z_ref,
        ] {
            v.fill(zero);
        }
        self.lam.fill(zero);
        self.free.fill(0);
        self.reg = zero;
        self.damping = zero;
        self.kkt_of_last = zero;
        self.warm_duals = false;
        self.last_solved = false;
        self.last_layout = (0, 0);
        self.curvature_scale = F::one();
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
    /// all five solves are reported (at most 5 × `max_iterations`). [`Solver::solve_warm`] never does this: a tick
    /// starts from the previous tick's solution.
    pub fn solve(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        settings: &Settings<F>,
    ) -> Result<Solution<F>, SolveError> {
        self.warm_duals = false;
        let push = F::lit(BOUND_PUSH);
        let first = self.solve_inner(p, warm, settings, settings.mu_init, push)?;
        if !settings.second_start
            || first.status != Status::Solved
            || !Self::has_robot_at_rest(p, &first.commands)
        {
            return Ok(first);
        }
        let n = p.n_vars();
        let mut best = first;
        let mut iterations = first.iterations;
        let mut best_is_last = true;
        // Two bridges out of the bowl: the squared norm (no bowl at all), and a norm smoothed
        // 10³ times wider (η = 0.1 m/s), whose shallow bowl lets the trace pull robots out.
        for bridge_control in [ControlCost::Squared, ControlCost::Norm { eta: F::lit(0.1) }] {
            let mut smooth = p.clone();
            smooth.control = bridge_control;
            let bridge = self.solve_inner(&smooth, warm, settings, settings.mu_init, push)?;
            let second =
                self.solve_inner(p, &bridge.commands[..n], settings, settings.mu_init, push)?;
            iterations = iterations
                .saturating_add(bridge.iterations)
                .saturating_add(second.iterations);
            let better = second.status == Status::Solved
                && second.objective < best.objective - F::lit(1e-12) * best.objective.abs();
            if better {
                best = second;
            }
            best_is_last = better;
        }
        best.iterations = iterations;
        // The multipliers in the workspace are the last solve's: a warm start after this must
        // not reuse them unless the kept result is that solve's.
        self.last_solved = best_is_last;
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
        self.warm_duals = self.last_solved && self.last_layout == (p.n_vars(), m);
        let (mu, push) = if self.warm_duals {
            (settings.mu_warm, F::lit(WARM_BOUND_PUSH))
        } else {
            (settings.mu_init, F::lit(BOUND_PUSH))
        };
        self.solve_inner(p, warm, settings, mu, push)
    }

    fn solve_inner(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        settings: &Settings<F>,
        mu0: F,
        push: F,
    ) -> Result<Solution<F>, SolveError> {
        let result = self.solve_phases(p, warm, settings, mu0, push);
        self.last_solved = matches!(
            result,
            Ok(Solution {
                status: Status::Solved,
                ..
            })
        );
        self.last_layout = (p.n_vars(), p.n_constraints());
        result
    }

    fn solve_phases(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        settings: &Settings<F>,
        mu0: F,
        push: F,
    ) -> Result<Solution<F>, SolveError> {
        let n = p.n_vars();
        let inf = F::lit(f64::INFINITY);
        for k in 0..n {
            self.lo[k] = p.lower[k];
            self.hi[k] = p.upper[k];
        }
        self.lo[n] = -inf;
        self.hi[n] = inf;
        let margin = F::lit(INTERIOR_MARGIN);
        let tol = settings.tolerance;
        let cap = settings.max_iterations;

        // Start: the warm start pushed inside the box, blended toward zero until strictly
        // feasible.
        let mut best_min = -inf;
        let mut start = [F::zero(); NP];
        // The blends in F before the loop: converting f64 literals inside it would be run-time
        // soft-float in f32 on the MCU.
        let blends = [F::one(), F::lit(0.75), F::lit(0.5), F::zero()];
        for (b, &th) in blends.iter().enumerate() {
            for k in 0..n {
                let w = warm
                    .get(k)
                    .copied()
                    .filter(|v| v.finite())
                    .unwrap_or(F::zero());
                let inset = push * (self.hi[k] - self.lo[k]);
                self.trial[k] = clamp(th * w, self.lo[k] + inset, self.hi[k] - inset);
            }
            let m = p.min_constraint(&self.trial[..n]);
            if !m.finite() && m != inf {
                return Err(SolveError::NonFinite);
            }
            if m > best_min || b == 0 {
                best_min = m;
                start[..n].copy_from_slice(&self.trial[..n]);
            }
            if m >= margin {
                break;
            }
        }
        self.z[..n].copy_from_slice(&start[..n]);
        self.damping = F::zero();
        let mut iterations = 0u16;
        let mut mu0 = mu0;

        if !(best_min > F::zero()) {
            // Phase 1: a strictly feasible point, or the least-violation command.
            self.z_ref[..n].copy_from_slice(&start[..n]);
            self.z[n] = F::one() - best_min;
            let tol1 = tol.fmax(F::lit(PHASE1_TOL));
            self.warm_duals = false;
            let end = self.run(p, true, settings.mu_init, tol1, &mut iterations, cap);
            let feasible = matches!(end, LoopEnd::Phase1Feasible)
                || (self.z[n] < F::zero() && p.min_constraint(&self.z[..n]) > F::zero());
            if !feasible {
                let status = match end {
                    LoopEnd::Converged => Status::Infeasible,
                    _ => Status::IterationLimit,
                };
                let kkt = self.kkt_of_last;
                return self.finish(p, status, iterations, kkt);
            }
            // Phase 2 from phase 1's point: fresh multipliers, the cold-start μ₀.
            mu0 = settings.mu_init;
        }

        let end = self.run(p, false, mu0, tol, &mut iterations, cap);
        let kkt = self.kkt_of_last;
        match end {
            LoopEnd::Converged => self.finish(p, Status::Solved, iterations, kkt),
            _ => {
                let best = self.best;
                self.z[..n].copy_from_slice(&best[..n]);
                self.finish(p, Status::IterationLimit, iterations, kkt)
            }
        }
    }

    fn finish(
        &self,
        p: &Problem<F>,
        status: Status,
        iterations: u16,
        kkt: F,
    ) -> Result<Solution<F>, SolveError> {
        let n = p.n_vars();
        let mut commands = [F::zero(); MAX_VARS];
        for k in 0..n {
            let v = self.z[k];
            if !v.finite() {
                return Err(SolveError::NonFinite);
            }
            commands[k] = clamp(v, p.lower[k], p.upper[k]);
        }
        Ok(Solution {
            commands,
            status,
            iterations,
            objective: p.objective(&commands[..n]),
            kkt_residual: kkt,
            min_constraint: p.min_constraint(&commands[..n]),
        })
    }

    #[inline]
    fn is_free(&self, k: usize) -> bool {
        self.hi[k] > self.lo[k]
    }

    /// φ_μ, f and the barrier sum B (φ_μ = f + μ·B) at `z` (phase 1: f = s + ρ/2‖u − u₀‖²);
    /// `None` unless strictly feasible.
    fn barrier_value(&self, p: &Problem<F>, z: &[F], phase1: bool, mu: F) -> Option<(F, F, F)> {
        let n = p.n_vars();
        let s = if phase1 { z[n] } else { F::zero() };
        let f = if phase1 {
            let mut q = F::zero();
            for k in 0..n {
                let d = z[k] - self.z_ref[k];
                q += d * d;
            }
            s + F::lit(0.5 * PHASE1_PROX) * q
        } else {
            p.objective(&z[..n])
        };
        let mut barrier = NegLnSum::new();
        let mut ok = true;
        p.for_each_constraint(&z[..n], |_, g| {
            let g = g + s;
            if g > F::zero() {
                barrier.add(g);
            } else {
                ok = false;
            }
        });
        for k in 0..n {
            if self.is_free(k) {
                let (a, b) = (z[k] - self.lo[k], self.hi[k] - z[k]);
                if a > F::zero() && b > F::zero() {
                    barrier.add_pair(a, b);
                } else {
                    ok = false;
                }
            }
        }
        let barrier = barrier.value();
        let phi = f + mu * barrier;
        (ok && phi.finite()).then_some((phi, f, barrier))
    }

    /// Central-path multipliers for the current point: λ_k = μ/g_k, ν = μ/distance.
    fn init_duals(&mut self, p: &Problem<F>, phase1: bool, mu: F) {
        let n = p.n_vars();
        let s = if phase1 { self.z[n] } else { F::zero() };
        let lam = &mut self.lam;
        let mut k = 0;
        p.for_each_constraint(&self.z[..n], |_, g| {
            lam[k] = mu / (g + s);
            k += 1;
        });
        for i in 0..n {
            if self.is_free(i) {
                self.nu_lo[i] = mu / (self.z[i] - self.lo[i]);
                self.nu_hi[i] = mu / (self.hi[i] - self.z[i]);
            } else {
                self.nu_lo[i] = F::zero();
                self.nu_hi[i] = F::zero();
            }
        }
        self.nu_lo[n] = F::zero();
        self.nu_hi[n] = F::zero();
    }

    /// At self.z: ∇f, the condensed Newton matrix, the barrier gradient, and the residuals.
    /// Also pulls each multiplier back within [μ/(κΣ g), κΣ μ/g] of the central path.
    fn derivatives(&mut self, p: &Problem<F>, phase1: bool, mu: F) -> Residuals<F> {
        let n = p.n_vars();
        let nn = n + phase1 as usize;
        let rho = F::lit(PHASE1_PROX);
        if phase1 {
            self.hess.clear(nn);
            for k in 0..n {
                self.grad_f[k] = rho * (self.z[k] - self.z_ref[k]);
                self.hess.set(k, k, rho);
            }
            self.grad_f[n] = F::one();
        } else {
            p.objective_derivatives(&self.z[..n], &mut self.grad_f, &mut self.hess);
        }
        let mut scale = F::zero();
        for k in 0..n {
            scale = scale.fmax(self.hess.get(k, k).abs());
        }
        self.curvature_scale = scale.fmax(F::lit(1e-12));
        // self.grad accumulates the Lagrangian gradient ∇f − Σλ∇g − ν_lo + ν_hi.
        for k in 0..nn {
            self.grad_b[k] = F::zero();
            self.grad[k] = self.grad_f[k];
        }
        let s = if phase1 { self.z[n] } else { F::zero() };
        let dt = p.dt;
        let dt2 = dt * dt;
        let ks = F::lit(KAPPA_SIGMA);
        let inf = F::lit(f64::INFINITY);
        let (mut comp_min, mut comp_max) = (inf, F::zero());
        let mut lam_sum = F::zero();
        let mut count = 0usize;
        {
            let (grad_b, grad, hess, lam) = (
                &mut self.grad_b,
                &mut self.grad,
                &mut self.hess,
                &mut self.lam,
            );
            p.for_each_constraint_derivative(&self.z[..n], |_, lc| {
                let g = lc.value + s;
                let l = lam[count];
                let l = clamp(l, mu / (ks * g), ks * mu / g);
                lam[count] = l;
                count += 1;
                lam_sum += l;
                let c = l * g;
                comp_min = comp_min.fmin(c);
                comp_max = comp_max.fmax(c);
                let inv = F::one() / g;
                let sigma = l * inv;
                let m = 2 * lc.n_robots;
                let idx = [
                    2 * lc.robots[0],
                    2 * lc.robots[0] + 1,
                    2 * lc.robots[1],
                    2 * lc.robots[1] + 1,
                ];
                let mut gu = [F::zero(); 4];
                for r in 0..m {
                    gu[r] = dt * lc.grad[r];
                    grad_b[idx[r]] -= gu[r] * inv;
                    grad[idx[r]] -= l * gu[r];
                }
                // A constant trip count (2 or 4 variables) lets the compiler unroll these loops.
                if m == 2 {
                    add_curvature::<F, 2>(hess, &idx, &gu, sigma, l * dt2, &lc.hess);
                } else {
                    add_curvature::<F, 4>(hess, &idx, &gu, sigma, l * dt2, &lc.hess);
                }
                if phase1 {
                    grad_b[n] -= inv;
                    grad[n] -= l;
                    for r in 0..m {
                        hess.add(n, idx[r], sigma * gu[r]);
                    }
                    hess.add(n, n, sigma);
                }
            });
        }
        for i in 0..n {
            if !self.is_free(i) {
                continue;
            }
            let (a, b) = (self.z[i] - self.lo[i], self.hi[i] - self.z[i]);
            let (nl, nh) = (self.nu_lo[i], self.nu_hi[i]);
            let nl = clamp(nl, mu / (ks * a), ks * mu / a);
            let nh = clamp(nh, mu / (ks * b), ks * mu / b);
            self.nu_lo[i] = nl;
            self.nu_hi[i] = nh;
            lam_sum += nl + nh;
            count += 2;
            for c in [nl * a, nh * b] {
                comp_min = comp_min.fmin(c);
                comp_max = comp_max.fmax(c);
            }
            self.hess.add(i, i, nl / a + nh / b);
            self.grad_b[i] += F::one() / b - F::one() / a;
            self.grad[i] += nh - nl;
        }
        let mut stat = F::zero();
        for k in 0..nn {
            if self.is_free(k) {
                stat = stat.fmax(self.grad[k].abs());
            }
        }
        // IPOPT's scaling: large multipliers relax the stationarity test.
        let s_max = F::lit(100.0);
        let s_d = if count > 0 {
            (lam_sum / F::from_count(count)).fmax(s_max) / s_max
        } else {
            F::one()
        };
        if comp_min == inf {
            comp_min = F::zero();
        }
        Residuals {
            stationarity: stat / s_d,
            comp_min,
            comp_max,
        }
    }

    /// Steps every multiplier by α along its Newton direction, computed at self.z (the old
    /// point) with the primal direction self.dir, keeping each ≥ (1 − τ) of its old value.
    fn step_duals(&mut self, p: &Problem<F>, phase1: bool, mu: F, alpha: F, tau: F) {
        let n = p.n_vars();
        let s = if phase1 { self.z[n] } else { F::zero() };
        let ds = if phase1 { self.dir[n] } else { F::zero() };
        let dt = p.dt;
        let floor = F::one() - tau;
        let (lam, dir) = (&mut self.lam, &self.dir);
        let mut k = 0;
        p.for_each_constraint_gradient(&self.z[..n], |_, lc| {
            let g = lc.value + s;
            let mut jd = ds;
            for r in 0..lc.n_robots {
                let i = lc.robots[r];
                jd += dt * (lc.grad[2 * r] * dir[2 * i] + lc.grad[2 * r + 1] * dir[2 * i + 1]);
            }
            let l = lam[k];
            let dl = mu / g - l - l / g * jd;
            lam[k] = (l + alpha * dl).fmax(floor * l);
            k += 1;
        });
        for i in 0..n {
            if !self.is_free(i) {
                continue;
            }
            let (a, b) = (self.z[i] - self.lo[i], self.hi[i] - self.z[i]);
            let (nl, nh, d) = (self.nu_lo[i], self.nu_hi[i], self.dir[i]);
            self.nu_lo[i] = (nl + alpha * (mu / a - nl - nl / a * d)).fmax(floor * nl);
            self.nu_hi[i] = (nh + alpha * (mu / b - nh + nh / b * d)).fmax(floor * nh);
        }
    }

    /// The interior-point loop shared by both phases. Works on self.z.
    fn run(
        &mut self,
        p: &Problem<F>,
        phase1: bool,
        mu0: F,
        tol: F,
        iterations: &mut u16,
        cap: u16,
    ) -> LoopEnd {
        let n = p.n_vars();
        let nn = n + phase1 as usize;
        let margin = F::lit(INTERIOR_MARGIN);
        let mu_end = tol * F::lit(0.1);
        let mut mu = mu0.fmax(mu_end);
        if !self.warm_duals {
            self.init_duals(p, phase1, mu);
        }
        let Some((mut phi, f0, b0)) = self.barrier_value(p, &self.z, phase1, mu) else {
            return LoopEnd::Stall;
        };
        // f and B at self.z: when μ changes, φ_μ there is f + μ·B, without evaluating again.
        let (mut f_z, mut b_z) = (f0, b0);
        let mut phi_mu = mu;
        let mut best_f = f0;
        self.best = self.z;
        loop {
            let res = self.derivatives(p, phase1, mu);
            loop {
                self.kkt_of_last = res.at(F::zero());
                if !self.kkt_of_last.finite() {
                    return LoopEnd::Stall;
                }
                if self.kkt_of_last <= tol {
                    return LoopEnd::Converged;
                }
                if mu > mu_end && res.at(mu) <= F::lit(KAPPA_EPS) * mu {
                    mu = mu_end.fmax((F::lit(KAPPA_MU) * mu).fmin(mu * mu.root()));
                    continue;
                }
                break;
            }
            for k in 0..nn {
                self.grad[k] = if self.is_free(k) {
                    self.grad_f[k] + mu * self.grad_b[k]
                } else {
                    F::zero()
                };
            }
            if phi_mu != mu {
                // What barrier_value(z) would give: the same f and B, the new μ.
                phi = f_z + mu * b_z;
                if !phi.finite() {
                    return LoopEnd::Stall;
                }
                phi_mu = mu;
            }
            if *iterations >= cap {
                return LoopEnd::Cap;
            }
            *iterations += 1;
            let tau = F::lit(TAU_MIN).fmax(F::one() - mu);
            self.newton_direction(nn);
            let (mut alpha, mut slope) = self.step_bounds(nn, tau);
            // An exact Newton step that carries a robot across the tip of its norm's cone and
            // fails the sufficient-decrease test is replaced by the safeguarded step.
            let mut accepted = None;
            if !phase1 && self.crosses_cone_tip(p) {
                accepted = self.try_step(p, phase1, mu, phi, alpha, slope);
                if accepted.is_none() {
                    // First guess that those robots come to rest at the tip, then fall back
                    // to the majorised (IRLS) step for them.
                    self.aim_at_cone_tip(p);
                    (alpha, slope) = self.step_bounds(nn, tau);
                    if slope < F::zero() {
                        accepted = self.try_step(p, phase1, mu, phi, alpha, slope);
                    }
                    if accepted.is_none() {
                        self.newton_direction(nn);
                        self.cone_tip_safeguard(p);
                        self.newton_direction(nn);
                        (alpha, slope) = self.step_bounds(nn, tau);
                    }
                }
            }
            for _ in 0..MAX_BACKTRACKS {
                if accepted.is_some() {
                    break;
                }
                accepted = self.try_step(p, phase1, mu, phi, alpha, slope);
                if accepted.is_none() {
                    alpha *= F::lit(0.5);
                }
            }
            let Some((v, f, b)) = accepted else {
                return LoopEnd::Stall;
            };
            (f_z, b_z) = (f, b);
            // Short steps mean the quadratic model is poor here (negative curvature, the
            // norm's cone): damp the next Newton step, as a trust region would.
            if alpha < F::lit(0.25) {
                let floor = F::lit(1e-4) * self.curvature_scale;
                self.damping = (self.damping * F::lit(4.0)).fmax(floor);
            } else if alpha == F::one() {
                self.damping /= F::lit(10.0);
                if self.damping < F::lit(1e-8) * self.curvature_scale {
                    self.damping = F::zero();
                }
            }
            self.step_duals(p, phase1, mu, alpha, tau);
            self.z[..nn].copy_from_slice(&self.trial[..nn]);
            phi = v;
            if phase1 {
                if self.z[n] <= -margin {
                    return LoopEnd::Phase1Feasible;
                }
            } else if f < best_f {
                best_f = f;
                self.best = self.z;
            }
        }
    }

    /// The fraction-to-boundary step bound for the box and the directional derivative ∇φᵀd.
    fn step_bounds(&self, nn: usize, tau: F) -> (F, F) {
        let inf = F::lit(f64::INFINITY);
        let mut alpha = F::one();
        let mut slope = F::zero();
        for k in 0..nn {
            let d = self.dir[k];
            slope += self.grad[k] * d;
            if d < F::zero() && self.lo[k] > -inf {
                alpha = alpha.fmin(tau * (self.z[k] - self.lo[k]) / -d);
            } else if d > F::zero() && self.hi[k] < inf {
                alpha = alpha.fmin(tau * (self.hi[k] - self.z[k]) / d);
            }
        }
        (alpha, slope)
    }

    /// Evaluates z + α·d into self.trial; returns (φ, f, B) there if it is strictly feasible and
    /// satisfies Armijo (with a rounding allowance of 10 ulp of φ).
    fn try_step(
        &mut self,
        p: &Problem<F>,
        phase1: bool,
        mu: F,
        phi: F,
        alpha: F,
        slope: F,
    ) -> Option<(F, F, F)> {
        let nn = p.n_vars() + phase1 as usize;
        for k in 0..nn {
            self.trial[k] = self.z[k] + alpha * self.dir[k];
        }
        let eps_f = F::lit(10.0) * F::default_epsilon() * phi.abs();
        let (v, f, b) = self.barrier_value(p, &self.trial, phase1, mu)?;
        (v <= phi + F::lit(ARMIJO) * alpha * slope + eps_f).then_some((v, f, b))
    }

    /// Largest diagonal entry of the Newton matrix over the free variables (≥ 1e-8).
    fn newton_diagonal_scale(&self, m: usize) -> F {
        let mut max_diag = F::zero();
        for a in 0..m {
            let i = self.free[a] as usize;
            max_diag = max_diag.fmax(self.hess.get(i, i).abs());
        }
        max_diag.fmax(F::lit(1e-8))
    }

    /// For every robot whose step reverses its command, replace its step by −u_i: the
    /// step that brings it to rest at the tip of its norm's cone.
    fn aim_at_cone_tip(&mut self, p: &Problem<F>) {
        for i in 0..p.n_robots {
            let (a, b) = (2 * i, 2 * i + 1);
            if self.z[a] * (self.z[a] + self.dir[a]) + self.z[b] * (self.z[b] + self.dir[b])
                < F::zero()
            {
                self.dir[a] = -self.z[a];
                self.dir[b] = -self.z[b];
            }
        }
    }

    /// Whether robot i's step reverses its command from outside the smoothed norm's quadratic
    /// core (‖u_i‖ > 10η): there the norm is a cone and an exact Newton step jumps its tip.
    /// Inside the core the norm is smooth and crossing zero is an ordinary step.
    fn crosses_tip(&self, p: &Problem<F>, i: usize) -> bool {
        let Some(eta) = p.cone_core() else {
            return false;
        };
        let (a, b) = (2 * i, 2 * i + 1);
        let outside = self.z[a] * self.z[a] + self.z[b] * self.z[b] > F::lit(100.0) * eta * eta;
        outside
            && self.z[a] * (self.z[a] + self.dir[a]) + self.z[b] * (self.z[b] + self.dir[b])
                < F::zero()
    }

    /// Whether the current direction carries some robot across its cone's tip.
    fn crosses_cone_tip(&self, p: &Problem<F>) -> bool {
        (0..p.n_robots).any(|i| self.crosses_tip(p, i))
    }

    /// A robot whose Newton step would reverse its command crossed the tip of the smoothed
    /// norm's cone (see [`Problem::cone_tip_correction`]): give it the majoriser's curvature.
    fn cone_tip_safeguard(&mut self, p: &Problem<F>) {
        for i in 0..p.n_robots {
            if self.crosses_tip(p, i) {
                let (a, b) = (2 * i, 2 * i + 1);
                let c = p.cone_tip_correction(&self.z, i);
                self.hess.add(a, a, c[(0, 0)]);
                self.hess.add(b, a, c[(1, 0)]);
                self.hess.add(b, b, c[(1, 1)]);
            }
        }
    }

    /// Newton direction on the free variables into self.dir, raising τ until the
    /// factorisation succeeds.
    fn newton_direction(&mut self, nn: usize) {
        let mut m = 0;
        for k in 0..nn {
            self.dir[k] = F::zero();
            if self.is_free(k) {
                self.free[m] = k as u8;
                m += 1;
            }
        }
        if m == 0 {
            return;
        }
        let mut tau = self.damping;
        // Usually every variable is free and the free block is the leading block.
        let all_free = m == nn;
        for _ in 0..40 {
            if all_free {
                self.factor.copy_leading(&self.hess, m);
                for a in 0..m {
                    self.factor.add(a, a, tau);
                }
            } else {
                for a in 0..m {
                    let i = self.free[a] as usize;
                    for b in 0..=a {
                        self.factor
                            .set(a, b, self.hess.get(i, self.free[b] as usize));
                    }
                    self.factor.add(a, a, tau);
                }
            }
            if cholesky_in_place(&mut self.factor, m).is_ok() {
                break;
            }
            tau = if tau == F::zero() {
                let base = F::lit(1e-4) * self.newton_diagonal_scale(m);
                if self.reg > F::zero() {
                    (self.reg / F::lit(3.0)).fmax(base * F::lit(1e-4))
                } else {
                    base
                }
            } else {
                tau * F::lit(8.0)
            };
        }
        self.reg = tau;
        let mut rhs = [F::zero(); NP];
        for a in 0..m {
            rhs[a] = -self.grad[self.free[a] as usize];
        }
        cholesky_solve(&self.factor, m, &mut rhs);
        for a in 0..m {
            self.dir[self.free[a] as usize] = rhs[a];
        }
    }
}

impl core::error::Error for SolveError {}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The f32 barrier sum as ln of a product agrees with the f64 sum of logarithms to f32
    /// rounding, over factors from 10⁻³⁰ to 10³⁰ (beyond the product's renormalised range).
    #[test]
    fn f32_barrier_sum_as_log_of_product_matches_the_f64_sum() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for len in [1usize, 2, 10, 100, 2000] {
            for _ in 0..200 {
                let mut buf = [0f32; 2000];
                for x in buf.iter_mut() {
                    *x = libm::powf(10.0, rng.random_range(-30.0..30.0));
                }
                let xs = &buf[..len];
                let mut acc32 = NegLnSum::<f32>::new();
                let mut acc64 = NegLnSum::<f64>::new();
                let mut want = 0.0f64;
                for &x in xs {
                    acc32.add(x);
                    acc64.add(f64::from(x));
                    want -= f64::from(x).ln();
                }
                assert_eq!(acc64.value(), want, "f64 sums term by term");
                let got = f64::from(acc32.value());
                let scale = xs.iter().map(|&x| f64::from(x).ln().abs()).sum::<f64>();
                assert!(
                    (got - want).abs() <= 1e-6 * scale.max(1.0),
                    "len {len}: {got} vs {want}"
                );
            }
        }
    }
}
