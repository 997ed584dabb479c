//! Safe constraint screening: per solve, the constraints that provably cannot become active
//! anywhere a phase-2 iterate can be, which the solver then leaves out of its passes.
//!
//! # The reachable set
//! Robot i's next position is `y_i = x_i + dt·u_i` (eq. 14b). Every phase-2 iterate, every
//! accepted trial point and the returned command lie in the command box `lo ≤ u ≤ hi` and
//! strictly satisfy every constraint the solver keeps (`solver`, "What the returned command
//! satisfies"). So y_i lies in each of
//!
//! ```text
//! the box's disc:          ‖y_i − (x_i + dt·(lo_i + hi_i)/2)‖ ≤ dt·‖hi_i − lo_i‖/2
//! the speed disc (kept):   ‖y_i − x_i‖ ≤ v_max·dt                 = 1/√ρ_v
//! the acceleration disc:   ‖y_i − x_i − dt·u⁻_i‖ ≤ a_max·dt²      = 1/√ρ_a
//! ```
//!
//! and the screening uses the smallest of them, the ball `B_i = {‖y − c_i‖ ≤ R_i}`. A disc
//! constraint is only a valid ball while it is kept; the disc that defines `B_i` has the lower
//! bound `1 − ρ·R_i² = 0` below (it is on its own ball's boundary), so it is never dropped.
//!
//! # Lower bounds over the reachable set
//! A constraint is dropped when a lower bound of its value over `B_a × B_b` (its one or two
//! robots) exceeds [`MARGIN`]. The bound is the constraint's value `g(c)` at the balls'
//! centres (one value pass) less how far it can fall within the balls. Then the constraint is
//! strictly positive at every point the solver can visit, so its multiplier is 0 at every
//! KKT point of the problem (complementarity), the KKT conditions with and without it are the
//! same, and a point that is `Solved` without it is `Solved` for the full problem (λ = 0 for
//! it). The barrier path itself moves by its term μ·∇g/g, which vanishes with μ (μ ends at a
//! tenth of the tolerance). With `D = ‖μ_Z − c_i‖` the distance of the ball's centre to the
//! zone's mean:
//!
//! - **The zone term** `m(y) = D_γ(y) − c·σ_γ(y)` ([`crate::risk`]) is Lipschitz on `B_i`
//!   when `D > R_i`, with `L = 1 + |c|·√tr Σ/(D − R_i)`, so `m(y) ≥ m(c_i) − L·R_i`.
//!   *Proof.* `∇D_γ = v/D_γ` has norm ≤ 1. With `ψ = Q/N` (`Q = vᵀΣv + γ·tr Σ/2`,
//!   `N = vᵀv + γ`) and λ₁ the largest eigenvalue of Σ (≥ 0): `ψ ≤ λ₁` (as `tr Σ/2 ≤ λ₁`),
//!   `∇σ = (Σv − ψv)/(N·σ)` and
//!   `‖Σv − ψv‖² = vᵀΣ²v − 2ψ·vᵀΣv + ψ²·vᵀv ≤ vᵀΣv·(λ₁ − 2ψ) + ψ²·N`. If `λ₁ ≥ 2ψ` this is
//!   `≤ ψN(λ₁ − 2ψ) + ψ²N ≤ ψNλ₁` (`vᵀΣv ≤ Q = ψN`); otherwise `≤ ψ²N ≤ ψNλ₁`. So
//!   `‖∇σ‖ ≤ √(λ₁ψN)/(N√ψ) = √λ₁/√N ≤ √tr Σ/‖v‖`, and on `B_i` (convex) `‖v‖ ≥ D − R_i`; the
//!   mean value theorem along the segment from c_i gives the bound.
//! - **The braking-aware standoff** subtracts `k(y) = s̃(s(y))²` with `s` affine in y
//!   (`s = closing·y + closing_at`) and s̃ increasing and ≥ 0, so k is increasing in s and on
//!   `B_i` `k(y) − k(c_i) ≤ k(y*) − k(c_i)`, `y* = c_i + R_i·closing/‖closing‖` (where s is
//!   largest).
//! - **Eq. 13** subtracts `δ·√(‖y_i − y_j‖² + γ)`, which is 1-Lipschitz in `w = y_i − y_j`,
//!   and `‖w − w_c‖ ≤ R_i + R_j` on `B_i × B_j` (`w_c = c_i − c_j`): it is at most its value
//!   at the centres plus `δ·(R_i + R_j)`.
//! - **The speed and acceleration discs** `1 − ρ·‖y − e‖² ≥ 1 − ρ·(‖c_i − e‖ + R_i)²`
//!   (e the disc's centre).
//! - **The separation** `‖y_a − y_b‖² − d² ≥ t² − d²` with `t = ‖c_a − c_b‖ − R_a − R_b > 0`.
//!
//! The radii and thresholds of the barrier form and the standoff's recovery floor are
//! computed from the current positions x (constants of the tick), so they enter as they are.
//!
//! # What it leaves alone
//! Phase 1 (whose iterates need not satisfy the discs) sees every constraint. The zone
//! reports, the start's and the answer's smallest constraint ([`Problem::min_constraint`]) and
//! every public pass of [`Problem`] see every constraint: only the solver's phase-2 passes
//! skip the dropped ones. A dropped constraint keeps its multiplier slot (the warm start's
//! layout is the full problem's).

use nalgebra::Vector2;

use crate::capacity::{MAX_CONSTRAINTS, MAX_ROBOTS, MAX_VARS};
use crate::problem::{ConstraintId, Problem};
use crate::risk::RiskZone;
use crate::Real;

/// A constraint is dropped when its lower bound over the reachable set exceeds this (in the
/// constraint's own units: metres for the zones, 1 for the discs, m² for the separations): a
/// margin far above the rounding of the bounds in f32.
pub const MARGIN: f64 = 1e-3;

/// Words of the bit set: the fewest that hold [`MAX_CONSTRAINTS`] bits (41 for 1 304; an
/// index past them reads as kept), one without the feature (nothing is dropped). Not rounded
/// up to a power of two for a masked index: 64 words cost the MCU image 92 bytes of static
/// RAM more, which its 32 KiB could not spare (docs/PERFORMANCE.md, "Safe constraint screening
/// in the image").
const WORDS: usize = if cfg!(feature = "screening") {
    MAX_CONSTRAINTS.div_ceil(32)
} else {
    1
};

/// The dropped constraints of one problem, one bit per constraint in the problem's order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Screen {
    dropped: [u32; WORDS],
    /// Whether any bit of `dropped` is set: a pass over a screen that drops nothing (the
    /// paper's limits, phase 1) tests this flag, not a word per constraint.
    any: bool,
}

impl Default for Screen {
    fn default() -> Self {
        Self::NONE
    }
}

impl Screen {
    /// Nothing dropped: every constraint is visited.
    pub const NONE: Screen = Screen {
        dropped: [0; WORDS],
        any: false,
    };

    /// Whether constraint `k` (in the problem's order) is dropped.
    #[inline(always)]
    pub fn drops(&self, k: usize) -> bool {
        cfg!(feature = "screening")
            && self.any
            && self
                .dropped
                .get(k / 32)
                .is_some_and(|w| w >> (k % 32) & 1 != 0)
    }

    /// Whether any constraint is dropped.
    #[inline(always)]
    pub fn any(&self) -> bool {
        cfg!(feature = "screening") && self.any
    }

    /// How many constraints are dropped.
    pub fn count(&self) -> usize {
        self.dropped.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Drops nothing, in place.
    pub fn clear(&mut self) {
        self.dropped.fill(0);
        self.any = false;
    }

    /// The constraints of `p` that cannot become active in the reachable set (module docs),
    /// into `self`: one value pass at the balls' centres, then each constraint's bound from
    /// its value there.
    /// Without the crate's feature `screening`, nothing (the firmware image: docs/PERFORMANCE.md).
    pub fn set<F: Real>(&mut self, p: &Problem<F>) {
        self.clear();
        if !cfg!(feature = "screening") {
            return;
        }
        let mut centres = [Vector2::zeros(); MAX_ROBOTS];
        let mut radii = [F::zero(); MAX_ROBOTS];
        // The centres as commands: y = x + dt·u is the centre (to rounding, far below the
        // margin).
        let mut u = [F::zero(); MAX_VARS];
        for i in 0..p.n_robots {
            let (c, r) = reachable_ball(p, i);
            (centres[i], radii[i]) = (c, r);
            let v = (c - p.positions[i]) / p.dt;
            (u[2 * i], u[2 * i + 1]) = (v.x, v.y);
        }
        let margin = F::lit(MARGIN);
        let dropped = &mut self.dropped;
        p.for_each_constraint_value(&u[..p.n_vars()], &Screen::NONE, &mut |k, id, g| {
            if lower_bound(p, &centres, &radii, id, g) > margin {
                if let Some(w) = dropped.get_mut(k / 32) {
                    *w |= 1 << (k % 32);
                }
            }
        });
        self.any = self.dropped.iter().any(|&w| w != 0);
    }
}

/// The smallest of the three discs that contain robot i's next position (module docs).
fn reachable_ball<F: Real>(p: &Problem<F>, i: usize) -> (Vector2<F>, F) {
    let half_dt = p.dt * F::lit(0.5);
    let lo = Vector2::new(p.lower[2 * i], p.lower[2 * i + 1]);
    let hi = Vector2::new(p.upper[2 * i], p.upper[2 * i + 1]);
    let mut c = p.positions[i] + (lo + hi) * half_dt;
    let mut r = ((hi - lo) * half_dt).norm_squared().root();
    for k in 0..p.n_discs() {
        let (_, centre, rho) = p.disc(i, k);
        if rho > F::zero() {
            let rk = F::one() / rho.root();
            if rk < r {
                (c, r) = (centre, rk);
            }
        }
    }
    (c, r)
}

/// A lower bound of constraint `id` over its robots' balls (`centres`, `radii`), from its
/// value `g` at the centres (module docs); −∞ when none is known.
#[inline(never)]
fn lower_bound<F: Real>(
    p: &Problem<F>,
    centres: &[Vector2<F>; MAX_ROBOTS],
    radii: &[F; MAX_ROBOTS],
    id: ConstraintId,
    g: F,
) -> F {
    let none = F::lit(f64::NEG_INFINITY);
    let ball = |i: u8| (centres[usize::from(i)], radii[usize::from(i)]);
    match id {
        ConstraintId::Sensing { robot, zone } => {
            let (c, r) = ball(robot);
            g - zone_drop(&p.sensing[usize::from(zone)], c, r)
        }
        ConstraintId::Standoff { robot, target } => {
            let (c, r) = ball(robot);
            let i = usize::from(robot);
            let l = p.sensing.len() + usize::from(target);
            let (z, _) = p.shaped_zone(i, l);
            // k is largest where s is: at y* = c + r·closing/‖closing‖.
            let cn = z.closing.norm_squared().root();
            let y_star = if cn > F::zero() {
                c + z.closing * (r / cn)
            } else {
                c
            };
            g - zone_drop(&z, c, r) - (z.stopping(&y_star).0 - z.stopping(&c).0)
        }
        ConstraintId::Comm {
            robot,
            zone,
            neighbour,
        } => {
            let (c, r) = ball(robot);
            let z = &p.comm[usize::from(zone)];
            g - zone_drop(z, c, r) - z.delta * (r + radii[usize::from(neighbour)])
        }
        ConstraintId::Speed { robot } | ConstraintId::Accel { robot } => {
            let (c, r) = ball(robot);
            let i = usize::from(robot);
            let d = if matches!(id, ConstraintId::Speed { .. }) {
                0
            } else {
                p.n_discs() - 1
            };
            let (_, centre, rho) = p.disc(i, d);
            // 1 − ρ(‖w_c‖ + r)² = g − ρ·r·(2‖w_c‖ + r).
            let wc = (c - centre).norm_squared().root();
            g - rho * r * (F::lit(2.0) * wc + r)
        }
        ConstraintId::Separation { a, b } => {
            let ((ca, ra), (cb, rb)) = (ball(a), ball(b));
            let t = (ca - cb).norm_squared().root() - ra - rb;
            let d = p.min_separation;
            if t > F::zero() {
                t * t - d * d
            } else {
                none
            }
        }
    }
}

/// How far the zone term m can fall below its value at `c` within distance `r` of it:
/// `L·r` with `L = 1 + |c|·√tr Σ/(D − r)`, `D = ‖μ_Z − c‖` (module docs); +∞ when the ball
/// reaches the zone's mean.
#[inline(never)]
fn zone_drop<F: Real>(z: &RiskZone<F>, c: Vector2<F>, r: F) -> F {
    let d = (z.mean - c).norm_squared().root();
    if !(d > r) {
        return F::lit(f64::INFINITY);
    }
    let spread = z.c.abs() * (z.cov[(0, 0)] + z.cov[(1, 1)]).fmax(F::zero()).root();
    (F::one() + spread / (d - r)) * r
}
