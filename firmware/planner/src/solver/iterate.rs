//! The primal-dual iterate (commands, slack and multipliers) and the box it lives in.

use crate::capacity::{MAX_CONSTRAINTS, MAX_VARS_PHASE1 as NP};
use crate::problem::Problem;
use crate::screening::Screen;
use crate::Real;

use super::kkt::KeptRows;
use super::phase::Phase;

/// The command box of one solve, with the phase-1 slack's (unbounded) entry after the
/// commands, and the constraints phase 2 leaves out ([`crate::screening`]).
#[derive(Clone)]
#[repr(C)]
pub(super) struct Bounds<F> {
    pub lo: [F; NP],
    pub hi: [F; NP],
    /// The constraints that cannot become active at a phase-2 iterate of this solve (not
    /// there without the feature, so that the MCU's workspace keeps its layout).
    #[cfg(feature = "screening")]
    screen: Screen,
}

impl<F: Real> Bounds<F> {
    pub fn new() -> Self {
        Self {
            lo: [F::zero(); NP],
            hi: [F::zero(); NP],
            #[cfg(feature = "screening")]
            screen: Screen::NONE,
        }
    }

    pub fn reset(&mut self) {
        self.lo.fill(F::zero());
        self.hi.fill(F::zero());
        #[cfg(feature = "screening")]
        self.screen.clear();
    }

    /// The constraints `phase`'s passes visit: phase 2 leaves out the screened ones; phase 1,
    /// whose iterates need not keep the discs the screening's reachable set rests on, none.
    #[inline(always)]
    pub fn kept(&self, phase: Phase) -> &Screen {
        match phase {
            #[cfg(feature = "screening")]
            Phase::Optimality => &self.screen,
            _ => &Screen::NONE,
        }
    }

    /// The problem's box for the commands; the slack (entry n) is unbounded. With
    /// `screening`, the constraints of `p` that cannot become active in phase 2
    /// ([`Screen::set`]); otherwise none are left out.
    pub fn set(&mut self, p: &Problem<F>, screening: bool) {
        #[cfg(feature = "screening")]
        if screening {
            self.screen.set(p);
        } else {
            self.screen.clear();
        }
        #[cfg(not(feature = "screening"))]
        let _ = screening;
        let n = p.n_vars();
        let inf = F::lit(f64::INFINITY);
        for k in 0..n {
            self.lo[k] = p.lower[k];
            self.hi[k] = p.upper[k];
        }
        self.lo[n] = -inf;
        self.hi[n] = inf;
    }

    /// Whether variable k can move (a robot with u_max = 0 cannot: its box is a point).
    #[inline]
    pub fn is_free(&self, k: usize) -> bool {
        self.hi[k] > self.lo[k]
    }
}

/// The primal-dual point: z = (u, s) (s only in phase 1), λ for the constraints, ν_lo and ν_hi
/// for the box. Always strictly feasible: g_k(u) + s > 0 and lo < u < hi.
///
/// `repr(C)`, the layout as declared, with [`Solver`](super::Solver)'s and the workspace's: the
/// vectors of a per-variable loop stay close together (the M4F's `vldr` reaches ±1 KiB from a
/// base register), which the f32 MCU tick's instruction count depends on.
#[derive(Clone)]
#[repr(C)]
pub(super) struct Iterate<F> {
    /// One multiplier per constraint, in the problem's constraint order.
    pub lam: [F; MAX_CONSTRAINTS],
    pub nu_lo: [F; NP],
    pub nu_hi: [F; NP],
    /// Commands `[u_0x, u_0y, …]` then, in phase 1, the slack s.
    pub z: [F; NP],
}

impl<F: Real> Iterate<F> {
    pub fn new() -> Self {
        Self {
            z: [F::zero(); NP],
            lam: [F::zero(); MAX_CONSTRAINTS],
            nu_lo: [F::zero(); NP],
            nu_hi: [F::zero(); NP],
        }
    }

    pub fn reset(&mut self) {
        let zero = F::zero();
        self.z.fill(zero);
        self.lam.fill(zero);
        self.nu_lo.fill(zero);
        self.nu_hi.fill(zero);
    }

    /// Central-path multipliers for the current point: λ_k = μ/g_k, ν = μ/distance.
    pub fn init_duals(&mut self, p: &Problem<F>, phase: Phase, mu: F, bounds: &Bounds<F>) {
        let n = p.n_vars();
        let s = phase.slack(&self.z, n);
        let lam = &mut self.lam;
        p.for_each_constraint_value(&self.z[..n], bounds.kept(phase), &mut |k, _, g| {
            lam[k] = mu / (g + s);
        });
        for i in 0..n {
            if bounds.is_free(i) {
                self.nu_lo[i] = mu / (self.z[i] - bounds.lo[i]);
                self.nu_hi[i] = mu / (bounds.hi[i] - self.z[i]);
            } else {
                self.nu_lo[i] = F::zero();
                self.nu_hi[i] = F::zero();
            }
        }
        self.nu_lo[n] = F::zero();
        self.nu_hi[n] = F::zero();
    }

    /// Steps every multiplier by α along its Newton direction, computed at z (the old point)
    /// with the primal direction `dir`, keeping each ≥ (1 − τ) of its old value:
    /// `dλ_k = μ/g_k − λ_k − (λ_k/g_k)·∇g_kᵀ d`, `dν_lo = μ/(u − lo) − ν_lo − ν_lo/(u − lo)·d`,
    /// `dν_hi = μ/(hi − u) − ν_hi + ν_hi/(hi − u)·d`.
    #[allow(clippy::too_many_arguments)]
    pub fn step_duals(
        &mut self,
        p: &Problem<F>,
        phase: Phase,
        mu: F,
        alpha: F,
        tau: F,
        dir: &[F; NP],
        kept: &KeptRows<F>,
        bounds: &Bounds<F>,
    ) {
        let n = p.n_vars();
        let s = phase.slack(&self.z, n);
        let ds = phase.slack(dir, n);
        let dt = p.dt;
        let floor = F::one() - tau;
        let lam = &mut self.lam;
        let at = MultiplierStep {
            s,
            ds,
            dt,
            mu,
            alpha,
            floor,
            dir,
        };
        if kept.complete {
            // The assembly's values and gradients at this point (`KeptRows`).
            for r in 0..kept.len {
                let (robots, n_robots) = kept.robots(r);
                let lam = &mut lam[usize::from(kept.k[r])];
                at.step(lam, kept.values[r], &kept.grads[r], robots, n_robots);
            }
        } else {
            p.for_each_kept_gradient(&self.z[..n], bounds.kept(phase), &mut |k, _, lc| {
                at.step(&mut lam[k], lc.value, &lc.grad, lc.robots, lc.n_robots);
            });
        }
        for i in 0..n {
            if !bounds.is_free(i) {
                continue;
            }
            let (a, b) = (self.z[i] - bounds.lo[i], bounds.hi[i] - self.z[i]);
            let (nl, nh, d) = (self.nu_lo[i], self.nu_hi[i], dir[i]);
            self.nu_lo[i] = (nl + alpha * (mu / a - nl - nl / a * d)).fmax(floor * nl);
            self.nu_hi[i] = (nh + alpha * (mu / b - nh + nh / b * d)).fmax(floor * nh);
        }
    }

    /// Moves the primal point to the accepted trial point (its first `nn` entries).
    #[inline]
    pub fn accept(&mut self, trial: &[F; NP], nn: usize) {
        self.z[..nn].copy_from_slice(&trial[..nn]);
    }
}

/// x clamped into [lo, hi] (maxNum then minNum: NaN goes to lo).
#[inline]
pub(super) fn clamp<F: Real>(x: F, lo: F, hi: F) -> F {
    x.fmax(lo).fmin(hi)
}

/// What one constraint's multiplier step needs besides the constraint itself
/// ([`Iterate::step_duals`]).
struct MultiplierStep<'a, F> {
    s: F,
    ds: F,
    dt: F,
    mu: F,
    alpha: F,
    floor: F,
    dir: &'a [F; NP],
}

impl<F: Real> MultiplierStep<'_, F> {
    /// `λ ← max(λ + α·dλ, (1 − τ)·λ)`, `dλ = μ/g − λ − (λ/g)·∇gᵀd`, for the constraint of
    /// value `value` (g = value + s) and gradient `grad` with respect to its robots' next
    /// positions. Out of line: the assembly's rows and the pass share one copy.
    #[inline(never)]
    fn step(&self, lam: &mut F, value: F, grad: &[F; 4], robots: [usize; 2], n_robots: usize) {
        let (dir, dt) = (self.dir, self.dt);
        let g = value + self.s;
        let mut jd = self.ds;
        for r in 0..n_robots {
            let i = robots[r];
            jd += dt * (grad[2 * r] * dir[2 * i] + grad[2 * r + 1] * dir[2 * i + 1]);
        }
        let l = *lam;
        let dl = self.mu / g - l - l / g * jd;
        *lam = (l + self.alpha * dl).fmax(self.floor * l);
    }
}
