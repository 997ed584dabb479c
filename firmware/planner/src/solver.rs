//! The hand-written solver: a primal log-barrier interior-point method with projected Newton
//! steps on the command box.
//!
//! # The problem
//! ```text
//! min_u f(u)   s.t.  g_k(u) ≥ 0  (k = 1..m, the constraints of [`crate::problem`]),
//!                    u ∈ B = [lo, hi]  (the command box)
//! ```
//!
//! # Barrier subproblems
//! For μ > 0 the solver minimises `φ_μ(u) = f(u) − μ·Σ_k ln g_k(u)` over `B`. Its gradient is
//! `∇f − Σ_k λ_k ∇g_k` with `λ_k = μ/g_k`, which is the gradient of the Lagrangian
//! `L = f − Σ λ_k g_k` at those multipliers. So at every iterate:
//!
//! ```text
//! primal feasibility   g_k(u) > 0, u ∈ B            (always: iterates stay strictly inside)
//! dual feasibility     λ_k = μ/g_k > 0              (always)
//! complementarity      λ_k·g_k = μ                  (exactly)
//! stationarity         r(u) = ‖u − P_B(u − ∇_u L)‖_∞   (the projected gradient; it carries
//!                                                     the box multipliers implicitly)
//! ```
//!
//! and the **KKT residual** is `max(r(u), μ)`. The solver reports `Solved` when it is
//! ≤ `tolerance` (default 1e-8 in f64, 2e-4 in f32). No per-constraint multiplier is stored,
//! so memory does not grow with the number of constraints (up to 2 000 at full capacity).
//!
//! # Iteration
//! Each Newton iteration:
//! 1. evaluates `∇f, ∇²f` and the barrier's `∇B = −Σ ∇g/g`, `∇²B = Σ (∇g∇gᵀ/g² − ∇²g/g)`
//!    analytically (no finite differences);
//! 2. if `r(u) ≤ 10·μ` lowers `μ ← max(μ_end, min(0.2·μ, μ^1.5))` (IPOPT's superlinear rule),
//!    repeatedly, at no extra evaluation cost (`∇B`, `∇²B` are kept separately);
//! 3. finds the ε-active set of the box, `A = {i : u_i within ε of a bound and ∇φ_i points
//!    out}`, `ε = min(r(u), 10⁻³·(hi − lo))` (Bertsekas' projected Newton);
//! 4. solves `(∇²f + μ∇²B + τI)_FF d_F = −∇φ_F` on the free variables by Cholesky, raising τ
//!    from 0 until the factorisation succeeds (a non-convex f makes the Hessian indefinite);
//! 5. backtracks `u(α) = P_B(u + α d)`, α = 1, ½, …, until `u(α)` is strictly feasible and
//!    satisfies Armijo `φ(u(α)) ≤ φ(u) + 10⁻⁴·∇φᵀ(u(α) − u)`.
//!
//! # Start, phase 1 and infeasibility
//! The start is the warm start (last tick's commands) clamped to the box, blended toward zero
//! (θ = 1, ¾, ½, 0) until every constraint is ≥ 10⁻⁴. If no blend is strictly feasible, phase 1
//! solves `min s + ρ/2·‖u − u₀‖²  s.t. g_k(u) + s ≥ 0, u ∈ B` (ρ = 10⁻³) with the same barrier
//! machinery, starting at `s = 1 − min_k g_k`. It stops as soon as `s ≤ −10⁻⁴` (a strictly
//! feasible point: go to phase 2). If it converges with `s ≥ 0` there is no command that
//! satisfies every constraint (to this tolerance, locally): the status is `Infeasible` and the
//! command is the phase-1 minimiser, which minimises the largest violation.
//!
//! # Bounded work
//! At most `max_iterations` Newton iterations in total (phase 1 + phase 2; default 60), each
//! with one derivative evaluation, one Cholesky of at most (2M+1)² and at most 30 backtracking
//! steps of one value evaluation each. On the cap the status is `IterationLimit` and the command
//! is the best feasible iterate seen (lowest f), or, if phase 1 never reached feasibility, the
//! least-violation iterate.

use crate::capacity::{MAX_VARS, MAX_VARS_PHASE1};
use crate::linalg::{cholesky_in_place, cholesky_solve};
use crate::problem::{DenseMatrix, Problem};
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
    /// The problem produced a NaN or infinity at the start point.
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
    /// Initial barrier parameter μ₀.
    pub mu_init: F,
}

impl<F: Real> Default for Settings<F> {
    fn default() -> Self {
        Self {
            tolerance: F::default_tolerance(),
            max_iterations: 60,
            mu_init: F::lit(1e-2),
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
    /// max(projected Lagrangian gradient, μ) at the last iterate.
    pub kkt_residual: F,
    /// The smallest constraint value at the returned commands.
    pub min_constraint: F,
}

/// Tunables that are not user settings.
const INTERIOR_MARGIN: f64 = 1e-4;
const PHASE1_PROX: f64 = 1e-3;
const MAX_BACKTRACKS: usize = 30;
const ARMIJO: f64 = 1e-4;
const KAPPA_EPS: f64 = 10.0;
const KAPPA_MU: f64 = 0.2;

enum LoopEnd {
    Converged,
    Cap,
    Stall,
    Phase1Feasible,
}

/// The solver's workspace: every buffer, allocated once and reused every tick.
///
/// Holds three dense `(2M+1)²` matrices (objective Hessian, barrier Hessian, factor) and nine
/// vectors of `2M+1` scalars: 3·33² + 9·33 = 3 564 scalars at M = 16 (14 KiB in f32).
#[derive(Clone)]
pub struct Solver<F: Real> {
    hess_f: DenseMatrix<F>,
    hess_b: DenseMatrix<F>,
    factor: DenseMatrix<F>,
    grad_f: [F; NP],
    grad_b: [F; NP],
    grad: [F; NP],
    dir: [F; NP],
    z: [F; NP],
    trial: [F; NP],
    best: [F; NP],
    lo: [F; NP],
    hi: [F; NP],
    free: [u8; NP],
    z_ref: [F; NP],
    /// Last successful Hessian regularisation τ.
    reg: F,
}

impl<F: Real> Default for Solver<F> {
    fn default() -> Self {
        Self::new()
    }
}

fn clamp<F: Real>(x: F, lo: F, hi: F) -> F {
    x.max(lo).min(hi)
}

impl<F: Real> Solver<F> {
    pub fn new() -> Self {
        let z = [F::zero(); NP];
        Self {
            hess_f: DenseMatrix::zeros(),
            hess_b: DenseMatrix::zeros(),
            factor: DenseMatrix::zeros(),
            grad_f: z,
            grad_b: z,
            grad: z,
            dir: z,
            z,
            trial: z,
            best: z,
            lo: z,
            hi: z,
            free: [0; NP],
            z_ref: z,
            reg: F::zero(),
        }
    }

    /// Solves `problem` from the warm start `warm` (`2·n_robots` commands, e.g. last tick's).
    pub fn solve(
        &mut self,
        p: &Problem<F>,
        warm: &[F],
        settings: &Settings<F>,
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
        let mu_end = tol * F::lit(0.1);
        let cap = settings.max_iterations;

        // Start: blend the clamped warm start toward zero until strictly inside.
        let mut best_min = -inf;
        let mut start = [F::zero(); NP];
        for theta in [1.0, 0.75, 0.5, 0.0] {
            let th = F::lit(theta);
            for k in 0..n {
                let w = warm
                    .get(k)
                    .copied()
                    .filter(|v| v.finite())
                    .unwrap_or(F::zero());
                let w = clamp(w, self.lo[k], self.hi[k]);
                self.trial[k] = clamp(th * w, self.lo[k], self.hi[k]);
            }
            let m = p.min_constraint(&self.trial[..n]);
            if m > best_min || theta == 1.0 {
                best_min = m;
                start[..n].copy_from_slice(&self.trial[..n]);
            }
            if m >= margin {
                break;
            }
        }
        if !best_min.finite() && best_min != inf {
            return Err(SolveError::NonFinite);
        }
        self.z[..n].copy_from_slice(&start[..n]);
        let mut iterations = 0u16;

        if !(best_min > F::zero()) {
            // Phase 1: find a strictly feasible point, or the least-violation command.
            self.z_ref[..n].copy_from_slice(&start[..n]);
            self.z[n] = F::one() - best_min;
            let end = self.run(p, true, settings.mu_init, tol, mu_end, &mut iterations, cap);
            let s = self.z[n];
            let feasible = matches!(end, LoopEnd::Phase1Feasible) || s < F::zero();
            if !feasible || p.min_constraint(&self.z[..n]) <= F::zero() {
                let status = match end {
                    LoopEnd::Converged => Status::Infeasible,
                    _ => Status::IterationLimit,
                };
                let kkt = self.residual(n + 1);
                return self.finish(p, status, iterations, kkt);
            }
        }

        // Phase 2.
        let end = self.run(
            p,
            false,
            settings.mu_init,
            tol,
            mu_end,
            &mut iterations,
            cap,
        );
        let kkt = self.residual(n);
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

    /// r(z) for the current gradient: ‖z − P(z − ∇φ)‖_∞ over `nn` variables.
    fn residual(&self, nn: usize) -> F {
        let mut r = F::zero();
        for k in 0..nn {
            let proj = clamp(self.z[k] - self.grad[k], self.lo[k], self.hi[k]);
            r = r.max((self.z[k] - proj).abs());
        }
        r
    }

    /// φ_μ and f at `z` (phase 1: f = s + ρ/2‖u − u₀‖²); `None` if not strictly feasible.
    fn barrier_value(&self, p: &Problem<F>, z: &[F], phase1: bool, mu: F) -> Option<(F, F)> {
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
        let mut barrier = F::zero();
        let mut ok = true;
        p.for_each_constraint(&z[..n], |_, g| {
            let g = g + s;
            if g > F::zero() {
                barrier -= g.ln();
            } else {
                ok = false;
            }
        });
        let phi = f + mu * barrier;
        (ok && phi.finite()).then_some((phi, f))
    }

    /// ∇f, ∇²f, ∇B, ∇²B at self.z.
    fn derivatives(&mut self, p: &Problem<F>, phase1: bool) {
        let n = p.n_vars();
        let nn = n + phase1 as usize;
        let rho = F::lit(PHASE1_PROX);
        if phase1 {
            for r in 0..nn {
                for c in 0..nn {
                    self.hess_f[(r, c)] = F::zero();
                }
            }
            for k in 0..n {
                self.grad_f[k] = rho * (self.z[k] - self.z_ref[k]);
                self.hess_f[(k, k)] = rho;
            }
            self.grad_f[n] = F::one();
        } else {
            p.objective_derivatives(&self.z[..n], &mut self.grad_f, &mut self.hess_f);
        }
        for k in 0..nn {
            self.grad_b[k] = F::zero();
            for c in 0..nn {
                self.hess_b[(k, c)] = F::zero();
            }
        }
        let s = if phase1 { self.z[n] } else { F::zero() };
        let dt = p.dt;
        let dt2 = dt * dt;
        let (grad_b, hess_b) = (&mut self.grad_b, &mut self.hess_b);
        p.for_each_constraint_derivative(&self.z[..n], |_, lc| {
            let g = lc.value + s;
            let inv = F::one() / g;
            let inv2 = inv * inv;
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
            }
            for r in 0..m {
                for c in 0..m {
                    hess_b[(idx[r], idx[c])] += gu[r] * gu[c] * inv2 - dt2 * lc.hess[r][c] * inv;
                }
            }
            if phase1 {
                grad_b[n] -= inv;
                for r in 0..m {
                    hess_b[(idx[r], n)] += gu[r] * inv2;
                    hess_b[(n, idx[r])] += gu[r] * inv2;
                }
                hess_b[(n, n)] += inv2;
            }
        });
    }

    /// The barrier loop shared by both phases. Works on self.z; updates `iterations`.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        p: &Problem<F>,
        phase1: bool,
        mu0: F,
        tol: F,
        mu_end: F,
        iterations: &mut u16,
        cap: u16,
    ) -> LoopEnd {
        let n = p.n_vars();
        let nn = n + phase1 as usize;
        let margin = F::lit(INTERIOR_MARGIN);
        let mut mu = mu0.max(mu_end);
        let Some((mut phi, f0)) = self.barrier_value(p, &self.z, phase1, mu) else {
            return LoopEnd::Stall;
        };
        let mut phi_mu = mu;
        let mut best_f = f0;
        self.best = self.z;
        loop {
            self.derivatives(p, phase1);
            // Lower μ while the subproblem is solved well enough at this point.
            let mut r;
            loop {
                for k in 0..nn {
                    self.grad[k] = self.grad_f[k] + mu * self.grad_b[k];
                }
                r = self.residual(nn);
                if !r.finite() {
                    return LoopEnd::Stall;
                }
                if mu <= mu_end && r <= tol {
                    return LoopEnd::Converged;
                }
                if mu > mu_end && r <= F::lit(KAPPA_EPS) * mu {
                    mu = mu_end.max((F::lit(KAPPA_MU) * mu).min(mu * mu.sqrt()));
                    continue;
                }
                break;
            }
            // φ at this point depends on μ: re-evaluate it only if μ moved.
            if phi_mu != mu {
                match self.barrier_value(p, &self.z, phase1, mu) {
                    Some((v, _)) => phi = v,
                    None => return LoopEnd::Stall,
                }
                phi_mu = mu;
            }
            if *iterations >= cap {
                return LoopEnd::Cap;
            }
            *iterations += 1;
            self.newton_direction(nn, mu, r);
            // Projected backtracking line search.
            let mut alpha = F::one();
            let mut accepted = false;
            let eps_f = F::lit(10.0) * F::default_epsilon() * phi.abs();
            for _ in 0..MAX_BACKTRACKS {
                let mut decrease = F::zero();
                for k in 0..nn {
                    self.trial[k] = clamp(self.z[k] + alpha * self.dir[k], self.lo[k], self.hi[k]);
                    decrease += self.grad[k] * (self.trial[k] - self.z[k]);
                }
                if let Some((v, f)) = self.barrier_value(p, &self.trial, phase1, mu) {
                    if v <= phi + F::lit(ARMIJO) * decrease + eps_f {
                        phi = v;
                        self.z[..nn].copy_from_slice(&self.trial[..nn]);
                        if !phase1 && f < best_f {
                            best_f = f;
                            self.best = self.z;
                        }
                        accepted = true;
                        break;
                    }
                }
                alpha *= F::lit(0.5);
            }
            if phase1 && self.z[n] <= -margin {
                return LoopEnd::Phase1Feasible;
            }
            if !accepted {
                if mu > mu_end {
                    mu = mu_end.max(F::lit(KAPPA_MU) * mu);
                    continue;
                }
                return LoopEnd::Stall;
            }
        }
    }

    /// Projected-Newton direction into self.dir (zero on the ε-active set).
    fn newton_direction(&mut self, nn: usize, mu: F, r: F) {
        let mut m = 0;
        for k in 0..nn {
            let width = self.hi[k] - self.lo[k];
            let eps = r.min(F::lit(1e-3) * width);
            let at_lo = self.z[k] <= self.lo[k] + eps && self.grad[k] > F::zero();
            let at_hi = self.z[k] >= self.hi[k] - eps && self.grad[k] < F::zero();
            self.dir[k] = F::zero();
            if !(at_lo || at_hi) && width > F::zero() {
                self.free[m] = k as u8;
                m += 1;
            }
        }
        if m == 0 {
            return;
        }
        let mut max_diag = F::zero();
        for a in 0..m {
            let i = self.free[a] as usize;
            max_diag = max_diag.max((self.hess_f[(i, i)] + mu * self.hess_b[(i, i)]).abs());
        }
        let mut tau = F::zero();
        let mut rhs = [F::zero(); NP];
        for _ in 0..40 {
            for a in 0..m {
                let i = self.free[a] as usize;
                for b in 0..=a {
                    let j = self.free[b] as usize;
                    self.factor[(a, b)] = self.hess_f[(i, j)] + mu * self.hess_b[(i, j)];
                }
                self.factor[(a, a)] += tau;
            }
            if cholesky_in_place(&mut self.factor, m).is_ok() {
                break;
            }
            tau = if tau == F::zero() {
                let base = F::lit(1e-4) * max_diag.max(F::lit(1e-8));
                if self.reg > F::zero() {
                    (self.reg / F::lit(3.0)).max(base * F::lit(1e-4))
                } else {
                    base
                }
            } else {
                tau * F::lit(8.0)
            };
        }
        self.reg = tau;
        for a in 0..m {
            rhs[a] = -self.grad[self.free[a] as usize];
        }
        cholesky_solve(&self.factor, m, &mut rhs);
        for a in 0..m {
            self.dir[self.free[a] as usize] = rhs[a];
        }
    }
}
