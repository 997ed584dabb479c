//! The KKT system: the condensed Newton matrix and the gradients at the iterate, the residuals
//! of the optimality conditions, and the regularised Cholesky solve for the direction.
//!
//! With Σ = diag(λ/g) and Σ_box = diag(ν_lo/(u − lo) + ν_hi/(hi − u)), the perturbed KKT
//! system with the multiplier steps eliminated is
//!
//! ```text
//! (∇²f − Σ λ_k ∇²g_k + Jᵀ Σ J + Σ_box + τI) d = −∇φ_μ,
//! ∇φ_μ = ∇f + μ·∇B,   ∇B = −Σ ∇g_k/g_k − 1/(u − lo) + 1/(hi − u)
//! ```
//!
//! The constraints of the problem are functions of the next positions y = x + dt·u (eq. 14b),
//! so ∇_u g = dt·∇_y g and ∇²_u g = dt²·∇²_y g.

use crate::capacity::{index_u16, index_u8, MAX_CONSTRAINTS, MAX_VARS_PHASE1 as NP};
use crate::linalg::{cholesky_in_place, cholesky_solve, SymMatrix};
use crate::problem::{LocalConstraint, Problem};
use crate::Real;

use super::budget::Meter;
use super::iterate::{clamp, Bounds, Iterate};
use super::phase::{Phase, PHASE1_PROX};

/// κ_Σ: each multiplier is kept within [μ/(κ_Σ g), κ_Σ μ/g] of the central path (IPOPT).
const KAPPA_SIGMA: f64 = 1e10;
/// Attempts at a factorisation, τ raised ×8 after each failure.
const MAX_FACTORISATIONS: usize = 40;
/// The kept constraints whose values and gradients the assembly keeps for the multiplier step
/// ([`KeptRows`]): fig3's phase 2 keeps at most 8 of its 34.
pub(super) const KEPT_ROWS: usize = 12;

/// `robots[1]` of a kept constraint on one robot ([`KeptRows`]).
const ONE_ROBOT: u8 = u8::MAX;

/// The kept constraints' values and gradients at the iterate, saved by the assembly for the
/// multiplier step ([`Iterate::step_duals`]), which needs `g_k` and `∇g_kᵀd` at the same point
/// for the same constraints: so its derivative pass (6.5 % of fig3's median tick under QEMU)
/// is not run again. Only when the phase keeps at most [`KEPT_ROWS`] constraints; otherwise
/// `complete` is false and the multiplier step runs its own pass, as before. The arithmetic is
/// the pass's own, so every multiplier is the same bit for bit.
///
/// Row r is constraint `k[r]` (its index in the order), its value (without the phase-1
/// slack) and its gradient with respect to its robots' next positions `robots[r]` (robot b
/// [`ONE_ROBOT`] for a constraint on one robot). 12 rows are 304 bytes of static RAM in f32:
/// fig3 keeps at most 8, two-jammers more (its median tick under QEMU: 310 640 instructions
/// with 8 rows, 291 600 with 16; with the cone tip's rest first, 289 360 with 12 and 289 720
/// with 16).
#[derive(Clone)]
pub(super) struct KeptRows<F> {
    pub values: [F; KEPT_ROWS],
    pub grads: [[F; 4]; KEPT_ROWS],
    pub k: [u16; KEPT_ROWS],
    pub robots: [[u8; 2]; KEPT_ROWS],
    pub len: usize,
    /// Every kept constraint of the last assembly is in the rows.
    pub complete: bool,
}

impl<F: Real> KeptRows<F> {
    fn new() -> Self {
        let zero = F::zero();
        Self {
            values: [zero; KEPT_ROWS],
            grads: [[zero; 4]; KEPT_ROWS],
            k: [0; KEPT_ROWS],
            robots: [[0; 2]; KEPT_ROWS],
            len: 0,
            complete: false,
        }
    }

    /// Row r's robots, `a` then `b`, and how many there are (as [`LocalConstraint`] has
    /// them).
    #[inline(always)]
    pub fn robots(&self, r: usize) -> ([usize; 2], usize) {
        let [a, b] = self.robots[r];
        if b == ONE_ROBOT {
            ([usize::from(a), 0], 1)
        } else {
            ([usize::from(a), usize::from(b)], 2)
        }
    }

    /// Saves constraint `k` as the derivative pass gave it; past the capacity, marks the rows
    /// incomplete.
    #[inline(always)]
    fn push(&mut self, k: usize, lc: &LocalConstraint<F>) {
        let r = self.len;
        if r >= KEPT_ROWS {
            self.complete = false;
            return;
        }
        self.values[r] = lc.value;
        self.grads[r] = lc.grad;
        self.k[r] = index_u16(k);
        self.robots[r] = [
            index_u8(lc.robots[0]),
            if lc.n_robots == 2 {
                index_u8(lc.robots[1])
            } else {
                ONE_ROBOT
            },
        ];
        self.len = r + 1;
    }
}

/// Residuals of the optimality conditions at the current iterate.
#[derive(Clone, Copy)]
pub(super) struct Residuals<F> {
    /// ‖∇_u L‖∞ over the free variables, divided by IPOPT's scale s_d.
    pub stationarity: F,
    /// Smallest and largest complementarity product.
    pub comp_min: F,
    pub comp_max: F,
}

impl<F: Real> Residuals<F> {
    /// The μ-subproblem's residual (μ = 0: the KKT residual).
    pub fn at(&self, mu: F) -> F {
        self.stationarity
            .fmax((self.comp_max - mu).abs())
            .fmax((mu - self.comp_min).abs())
    }
}

/// The complementarity products and the multipliers' sum, gathered while assembling.
struct Complementarity<F> {
    min: F,
    max: F,
    sum: F,
    count: usize,
}

/// The condensed Newton system at the iterate, and its solution.
///
/// `repr(C)` (see [`Iterate`](super::iterate::Iterate)): the vectors first, the matrices after.
#[derive(Clone)]
#[repr(C)]
pub(super) struct KktSystem<F: Real> {
    /// ∇f (phase 1: ∇ of s + ρ/2‖u − u₀‖²).
    grad_f: [F; NP],
    /// ∇B = −Σ ∇g_k/g_k − 1/(u − lo) + 1/(hi − u): ∇φ_μ = grad_f + μ·grad_b.
    grad_b: [F; NP],
    /// The Lagrangian gradient while assembling, then ∇φ_μ ([`KktSystem::barrier_gradient`]).
    pub grad: [F; NP],
    /// The Newton direction d.
    pub dir: [F; NP],
    /// The Newton matrix (lower triangle over all variables).
    pub hess: SymMatrix<F>,
    /// Its regularised Cholesky factor over the free variables.
    factor: SymMatrix<F>,
    /// The free variables, in order.
    free: [u8; NP],
    /// Largest diagonal entry of the objective's Hessian at the iterate: the scale of the
    /// damping.
    pub curvature_scale: F,
    /// The kept constraints of the last assembly, for the multiplier step. Last: between
    /// `free` and `curvature_scale` the MCU build no longer wrote the firmware's Server into
    /// its static at boot but built it on the stack and copied it (boot and Hello's stack
    /// 14 188 → 25 564 bytes, `qemu_session`).
    pub kept: KeptRows<F>,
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

impl<F: Real> KktSystem<F> {
    pub fn new() -> Self {
        let z = [F::zero(); NP];
        Self {
            hess: SymMatrix::zeros(),
            factor: SymMatrix::zeros(),
            grad_f: z,
            grad_b: z,
            grad: z,
            dir: z,
            free: [0; NP],
            kept: KeptRows::new(),
            curvature_scale: F::one(),
        }
    }

    /// Back to [`KktSystem::new`], in place.
    pub fn reset(&mut self) {
        self.hess.clear(NP);
        self.factor.clear(NP);
        for v in [
            &mut self.grad_f,
            &mut self.grad_b,
            &mut self.grad,
            &mut self.dir,
        ] {
            v.fill(F::zero());
        }
        self.free.fill(0);
        self.kept = KeptRows::new();
        self.curvature_scale = F::one();
    }

    /// At the iterate: ∇f, the condensed Newton matrix, the barrier gradient, and the
    /// residuals. Also pulls each multiplier back within [μ/(κ_Σ g), κ_Σ μ/g] of the central
    /// path.
    pub fn assemble(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        mu: F,
        it: &mut Iterate<F>,
        bounds: &Bounds<F>,
        z_ref: &[F; NP],
    ) -> Residuals<F> {
        let nn = phase.n_total(p.n_vars());
        self.objective_part(p, phase, &it.z, z_ref);
        let mut acc = Complementarity {
            min: F::lit(f64::INFINITY),
            max: F::zero(),
            sum: F::zero(),
            count: 0,
        };
        self.constraint_part(p, phase, mu, &it.z, &mut it.lam, bounds, &mut acc);
        self.box_part(p.n_vars(), mu, it, bounds, &mut acc);
        self.residuals(nn, bounds, acc)
    }

    /// ∇f and ∇²f into `grad_f` and `hess` (phase 1: s + ρ/2‖u − u₀‖², whose Hessian is ρI on
    /// u); the curvature scale; the Lagrangian gradient started at ∇f.
    fn objective_part(&mut self, p: &Problem<F>, phase: Phase, z: &[F; NP], z_ref: &[F; NP]) {
        let n = p.n_vars();
        let nn = phase.n_total(n);
        let rho = F::lit(PHASE1_PROX);
        match phase {
            Phase::Feasibility => {
                self.hess.clear(nn);
                for k in 0..n {
                    self.grad_f[k] = rho * (z[k] - z_ref[k]);
                    self.hess.set(k, k, rho);
                }
                self.grad_f[n] = F::one();
            }
            Phase::Optimality => {
                p.objective_derivatives(&z[..n], &mut self.grad_f, &mut self.hess);
            }
        }
        let mut scale = F::zero();
        for k in 0..n {
            scale = scale.fmax(self.hess.get(k, k).abs());
        }
        self.curvature_scale = scale.fmax(F::lit(1e-12));
        // grad accumulates the Lagrangian gradient ∇f − Σλ∇g − ν_lo + ν_hi.
        for k in 0..nn {
            self.grad_b[k] = F::zero();
            self.grad[k] = self.grad_f[k];
        }
    }

    /// Each constraint g_k + s (eqs. 11, 13, separation, workspace): its multiplier pulled
    /// toward the central path, its terms of ∇B and ∇L, and its `σ_k ∇g_k∇g_kᵀ − λ_k ∇²g_k`
    /// in the Newton matrix (phase 1: also the slack's row, ∂g/∂s = 1).
    #[allow(clippy::too_many_arguments)]
    fn constraint_part(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        mu: F,
        z: &[F; NP],
        lam: &mut [F; MAX_CONSTRAINTS],
        bounds: &Bounds<F>,
        acc: &mut Complementarity<F>,
    ) {
        let n = p.n_vars();
        let with_slack = phase == Phase::Feasibility;
        let s = phase.slack(z, n);
        let dt = p.dt;
        let dt2 = dt * dt;
        let ks = F::lit(KAPPA_SIGMA);
        let (grad_b, grad, hess) = (&mut self.grad_b, &mut self.grad, &mut self.hess);
        let kept = &mut self.kept;
        (kept.len, kept.complete) = (0, true);
        p.for_each_kept_derivative::<true>(&z[..n], bounds.kept(phase), |k, _, lc| {
            kept.push(k, lc);
            let g = lc.value + s;
            let l = lam[k];
            let l = clamp(l, mu / (ks * g), ks * mu / g);
            lam[k] = l;
            acc.count += 1;
            acc.sum += l;
            let c = l * g;
            acc.min = acc.min.fmin(c);
            acc.max = acc.max.fmax(c);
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
            if with_slack {
                grad_b[n] -= inv;
                grad[n] -= l;
                for r in 0..m {
                    hess.add(n, idx[r], sigma * gu[r]);
                }
                hess.add(n, n, sigma);
            }
        });
    }

    /// Each free command's box: ν_lo, ν_hi pulled toward the central path, Σ_box on the
    /// diagonal, the box terms of ∇B and ∇L.
    fn box_part(
        &mut self,
        n: usize,
        mu: F,
        it: &mut Iterate<F>,
        bounds: &Bounds<F>,
        acc: &mut Complementarity<F>,
    ) {
        let ks = F::lit(KAPPA_SIGMA);
        for i in 0..n {
            if !bounds.is_free(i) {
                continue;
            }
            let (a, b) = (it.z[i] - bounds.lo[i], bounds.hi[i] - it.z[i]);
            let (nl, nh) = (it.nu_lo[i], it.nu_hi[i]);
            let nl = clamp(nl, mu / (ks * a), ks * mu / a);
            let nh = clamp(nh, mu / (ks * b), ks * mu / b);
            it.nu_lo[i] = nl;
            it.nu_hi[i] = nh;
            acc.sum += nl + nh;
            acc.count += 2;
            for c in [nl * a, nh * b] {
                acc.min = acc.min.fmin(c);
                acc.max = acc.max.fmax(c);
            }
            self.hess.add(i, i, nl / a + nh / b);
            self.grad_b[i] += F::one() / b - F::one() / a;
            self.grad[i] += nh - nl;
        }
    }

    /// The residuals: ‖∇L‖∞ over the free variables, scaled by IPOPT's
    /// s_d = max(1, mean multiplier / 100) (large multipliers relax the stationarity test),
    /// and the extreme complementarity products.
    fn residuals(&self, nn: usize, bounds: &Bounds<F>, acc: Complementarity<F>) -> Residuals<F> {
        let mut stat = F::zero();
        for k in 0..nn {
            if bounds.is_free(k) {
                stat = stat.fmax(self.grad[k].abs());
            }
        }
        let s_max = F::lit(100.0);
        let s_d = if acc.count > 0 {
            (acc.sum / F::from_count(acc.count)).fmax(s_max) / s_max
        } else {
            F::one()
        };
        let comp_min = if acc.min == F::lit(f64::INFINITY) {
            F::zero()
        } else {
            acc.min
        };
        Residuals {
            stationarity: stat / s_d,
            comp_min,
            comp_max: acc.max,
        }
    }

    /// ‖∇f‖∞ at the iterate (the step record, feature `trace`).
    #[cfg(feature = "trace")]
    pub fn grad_f_norm(&self) -> F {
        self.grad_f.iter().fold(F::zero(), |m, g| m.fmax(g.abs()))
    }

    /// ∇φ_μ = ∇f + μ·∇B on the free variables (0 on the fixed ones) into `grad`.
    pub fn barrier_gradient(&mut self, nn: usize, mu: F, bounds: &Bounds<F>) {
        for k in 0..nn {
            self.grad[k] = if bounds.is_free(k) {
                self.grad_f[k] + mu * self.grad_b[k]
            } else {
                F::zero()
            };
        }
    }

    /// The Newton direction on the free variables into `dir` (0 on the fixed ones), raising
    /// τ from `damping` until the factorisation succeeds; `reg` is the last successful τ,
    /// from which a failed τ = 0 restarts (a third of it).
    /// `budget`: the meter and the units of one factorisation attempt, charged per attempt;
    /// one that does not fit leaves `dir` zero and `reg` as it was (the meter says why).
    pub fn newton_direction(
        &mut self,
        nn: usize,
        bounds: &Bounds<F>,
        damping: F,
        reg: &mut F,
        budget: (&mut Meter, u32),
    ) {
        let m = self.select_free(nn, bounds);
        if m == 0 {
            return;
        }
        let Some(tau) = self.factorise(m, nn, damping, *reg, budget) else {
            return;
        };
        *reg = tau;
        self.solve_direction(m);
    }

    /// The last factorisation's Newton direction into `dir` again, after a strategy of the
    /// line search overwrote it ([`ConeTipStrategy::Rest`](super::safeguards::ConeTipStrategy)):
    /// one solve with the factor, no factorisation.
    pub fn resolve_direction(&mut self, nn: usize, bounds: &Bounds<F>) {
        let m = self.select_free(nn, bounds);
        if m > 0 {
            self.solve_direction(m);
        }
    }

    /// `dir` on the `m` free variables from the factor: L·Lᵀ d = −∇φ_μ.
    fn solve_direction(&mut self, m: usize) {
        let mut rhs = [F::zero(); NP];
        for a in 0..m {
            rhs[a] = -self.grad[self.free[a] as usize];
        }
        cholesky_solve(&self.factor, m, &mut rhs);
        for a in 0..m {
            self.dir[self.free[a] as usize] = rhs[a];
        }
    }

    /// Zeroes `dir` and lists the free variables; returns their number.
    fn select_free(&mut self, nn: usize, bounds: &Bounds<F>) -> usize {
        let mut m = 0;
        for k in 0..nn {
            self.dir[k] = F::zero();
            if bounds.is_free(k) {
                self.free[m] = index_u8(k);
                m += 1;
            }
        }
        m
    }

    /// Cholesky of the free block + τI, from τ = `damping`, ×8 per failure (from 0: 10⁻⁴ × the
    /// largest diagonal entry, or a third of the last τ `reg`); returns the last τ tried, or
    /// `None` when an attempt did not fit the work budget.
    /// Not inlined: the factorisation's loops get the registers to themselves (fewer
    /// instructions per MCU tick).
    #[inline(never)]
    fn factorise(
        &mut self,
        m: usize,
        nn: usize,
        damping: F,
        reg: F,
        (meter, cost): (&mut Meter, u32),
    ) -> Option<F> {
        let mut tau = damping;
        // Usually every variable is free and the free block is the leading block.
        let all_free = m == nn;
        for _ in 0..MAX_FACTORISATIONS {
            if !meter.try_charge(cost) {
                return None;
            }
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
                if reg > F::zero() {
                    (reg / F::lit(3.0)).fmax(base * F::lit(1e-4))
                } else {
                    base
                }
            } else {
                tau * F::lit(8.0)
            };
        }
        Some(tau)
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
}
