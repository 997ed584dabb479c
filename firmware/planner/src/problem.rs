//! One tick's optimisation problem (eq. 14) over the robots' commands.
//!
//! # Decision variables and dynamics (eq. 14b)
//! `u = [u_0x, u_0y, u_1x, …]` (m/s); robot i's next position is `y_i = x_i + dt·u_i`
//! (single integrator). Box: `|u_ik| ≤ u_max` (the speed limit's per-axis half-width: u_max of
//! the paper's box, or v_max of the norm bound), intersected with the workspace box
//! `(ws_min − x_i)/dt ≤ u_i ≤ (ws_max − x_i)/dt`, both clamped to [−u_max, u_max] so the box is
//! never empty. The solver keeps `u` strictly inside this box (fraction-to-the-boundary steps)
//! and clamps the returned command into it as a last safeguard (and, for the norm bound, into
//! the disc ‖u‖ ≤ v_max: [`Problem::project_command`]).
//!
//! # Objective (eq. 14a)
//! ```text
//! f(u) = w1·Σ_j tr(P_j⁺) + w2·Σ_i c(u_i)
//! P_j⁺ = (A_j⁻¹ + Σ_{i senses} S(y_i − μ_j))⁻¹           (information form of the EKF update)
//! c(u) = √(‖u‖² + η²)   or   ‖u‖²
//! ```
//! `A_j` is the position block of target j's predicted covariance and `μ_j` its predicted mean;
//! the measurement Jacobian touches only the position, so the position block of the posterior
//! is exactly `(A_j⁻¹ + S)⁻¹` and the velocity block never enters.
//!
//! With `J = A⁻¹ + Σ S_i`, `P = J⁻¹`, `M = P²` and `S` from [`crate::measurement`]:
//!
//! ```text
//! ∂ tr P / ∂y_ik           = −tr(M ∂_k S_i)
//! ∂² tr P / ∂y_ik ∂y_jl    = 2·tr(P ∂_k S_i P ∂_l S_j P) − δ_ij·tr(M ∂_k∂_l S_i)
//! ```
//!
//! (from `dP = −P dJ P`), and `∂/∂u = dt·∂/∂y`, `∂²/∂u² = dt²·∂²/∂y²`. The first term couples
//! every pair of robots that see the same target, so the Hessian is dense.
//!
//! ## The smoothing terms (flyable only; issue #12)
//! The flyable formulation adds, per robot, with u⁻_i the velocity it reported:
//!
//! ```text
//! w3·‖u_i − u⁻_i‖² + w4·b_i²,   b_i = (−u_i·n_i)₊,   n_i = u⁻_i/√(‖u⁻_i‖² + v_r²)
//! ∇ = 2·w3·(u_i − u⁻_i) − 2·w4·b_i·n_i,   ∇² = 2·w3·I + [b_i > 0]·2·w4·n_i·n_iᵀ
//! ```
//!
//! (v_r = 1 cm/s: n_i is the unit direction of travel for a moving robot and shrinks to 0 at
//! rest; b_i is the part of the command that points back against it, so (b₊)² is C¹, its
//! second derivative jumps at b = 0.) Why: the one-step objective's optimum and the standoff's
//! edge are both pinned to the target's estimate, which jumps by 0.18 m per tick (median, fig3
//! seed 1; the target itself moves 0.03 m), six times the target's own motion. A robot parked
//! at the standoff's edge chases those jumps radially within its acceleration bound: it is
//! pushed out when the estimate jumps toward it and follows it back in when it jumps away, and
//! a slow robot so reverses (93 % of the reversals' Δu is radial to the nearest estimate;
//! docs/EXPERIMENTS.md, "Robot limits"). The w4 term takes the voluntary reversals: a robot
//! moving at more than v_r comes to rest before it turns back, which costs it one tick of the
//! chase and no measurable trace. The w3 term slows the chase itself (a velocity-change
//! penalty), which also takes the forced reversals but keeps the robot farther out on average:
//! it is the one that costs trace. Both are convex in u (w3's strictly), both are 0 at
//! u_i = u⁻_i when the robot keeps going, and w3 = w4 = 0 is the paper's objective.
//!
//! # Constraints (eqs. 14c, 14d, the team's own and the robots' limits)
//! Enumerated in this order, which is the order of [`ConstraintId`] everywhere: for each robot
//! i:
//! 1. its sensing zones l (eq. 11);
//! 2. with a standoff, each target j: eq. 11's form with the target's predicted position
//!    N(μ_j, A_j) as the centre and d_s as the radius, so `P(‖y_i − x_j‖ ≤ d_s) ≤ ε_s`
//!    (Lemma 1 with the same tangent half-plane); under an acceleration bound with the
//!    robot's stopping distance added to the radius ("The braking-aware standoff" below);
//! 3. with the norm speed bound, `1 − ‖y_i − x_i‖²/(v_max·dt)² ≥ 0`, i.e. ‖u_i‖ ≤ v_max;
//! 4. with an acceleration bound, `1 − ‖y_i − x_i − dt·u⁻_i‖²/(a_max·dt²)² ≥ 0`, i.e.
//!    ‖u_i − u⁻_i‖ ≤ a_max·dt, with u⁻_i the velocity the robot reported;
//! 5. for each communication zone k, its neighbours j in increasing order (eq. 13, one per
//!    neighbour, see [`crate::risk`]);
//!
//! then the separations `‖y_i − y_j‖² − d_min² ≥ 0` for i < j. Neighbours are fixed from the
//! current positions (`‖x_i − x_j‖ ≤ comm_range`).
//!
//! ## The barrier form (items 1 and 5, under an acceleration bound)
//! A robot that may change its velocity by only a_max·dt per tick cannot stop at a zone's edge
//! from full speed, so a one-step constraint alone lets it arrive where no command is feasible.
//! Under an acceleration bound, the sensing zones and eq. 13 are written as a discrete-time
//! control barrier function (Agrawal & Sreenath, RSS 2017): with `h(y) = m(y) − r` the chance
//! constraint's margin (r = the zone's radius),
//!
//! ```text
//! sensing zone:  h(y_i) ≥ (1 − γ)·max(h(x_i), 0)
//! γ = min(1, a_max·dt / v_max)
//! ```
//!
//! with `h(x_i)` the same margin at the robot's current position (a number for the tick), and
//! `v_max` the speed limit's value, the norm bound's v_max or the box's u_max (the box's
//! per-axis half-width, `SpeedLimit::per_axis`), whichever bound is set.
//!
//! i.e. the zone's radius grows by `(1 − γ)·max(h(x_i), 0)` for the tick
//! (`Problem::shaped_zone`). The margin may shrink by at most the fraction γ per tick, so a
//! robot approaching a zone slows down geometrically: from v_max the approach starts to slow
//! where `γ·h/dt = v_max`, and each tick then asks for `Δv ≤ γ·v_max = a_max·dt`, which the
//! acceleration bound allows. A sensing zone's bound is never below `h(y) ≥ 0`, so a Solved
//! tick keeps eq. 11. Eq. 13 takes the same form, `h(y_i, y_j) ≥ (1 − γ)·max(h(x_i, x_j), 0)`
//! (`Problem::comm_barrier`: without it, 28 of the 300 fig3 ticks are Infeasible, with it
//! none); the separations keep their one-step form. Without an acceleration bound γ = 1: the
//! plain constraints.
//!
//! ## The braking-aware standoff (item 2, under an acceleration bound)
//! The standoff's centre is a moving target whose estimate jumps with every measurement, so the
//! barrier form's geometric decay (which holds the robot's state only through its position) is
//! not enough: with it, 109 of the 300 fig3 ticks were Infeasible (docs/EXPERIMENTS.md, "Robot
//! limits"). Instead the standoff is a viability constraint: the next position keeps d_s plus
//! the distance the robot needs to stop its closing speed under a_max, added to the radius of
//! eq. 11's form (Lemma 1, eq. 8; the margin factor c of eq. 9):
//!
//! ```text
//! m_j(y_i) − d_s − k(s_ij) ≥ 0,   m_j(y) = D − c·σ  on N(μ_j, A_j)  (eq. 11's form)
//! s_ij = (u_i − v_j)·â_ij + c·√(tr V_j)                  (closing speed, m/s)
//! â_ij = (μ_j − dt·v_j − x_i)/‖·‖                          (toward the current estimate)
//! k(s) = s̃²/(2·a_max),  s̃ = (s + √(s² + η²))/2,  η = a_max·dt   (stopping distance, m)
//! ```
//!
//! with `v_j`, `V_j` the target's estimated velocity and its covariance (the constant-velocity
//! EKF's; zero for a random walk), so `c·√(tr V)` bounds the excess of the closing speed's
//! one-sided 1 − ε_s quantile (`âᵀVâ ≤ tr V`: one root, no direction, for the flash). â is
//! fixed for the tick (from the current positions), so `s` is affine in y
//! (`u_i = (y_i − x_i)/dt`) and the stopping term's derivatives are those of a scalar function
//! of a linear form ([`RiskZone::stopping`], in units of √(2·a_max)):
//!
//! ```text
//! ∇_y k = k'(s)·â/dt,   ∇²_y k = k''(s)·ââᵀ/dt²,
//! k' = s̃·s̃'/a_max = s̃²/(a_max·R),   k'' = (s̃'² + s̃·s̃'')/a_max,   R = √(s² + η²).
//! ```
//!
//! s̃ is a smoothed positive part (s̃ ≥ max(s, 0), s̃·s̃' ≥ s, C^∞), so k is smooth, convex and
//! increasing in s, and at rest it costs `η²/(8·a_max)` = 2.5 mm at the defaults.
//!
//! **Why the next tick stays feasible** (when the estimate moves as predicted, σ does not grow,
//! and no other constraint binds). Relative to the target, r = x − μ, w = u − v, and
//! `s = w·â = −d‖r + τw‖/dτ` at τ = 0. ‖·‖ is convex, so along the tick's straight relative
//! path the closing speed at the next position, `s₁ = w·â(r₁)`, is ≤ s. Next tick, brake:
//! `u' = u − a_max·dt·â(r₁)`, which the acceleration bound allows, so `s' = s₁ − a_max·dt ≤
//! s − a_max·dt`. By convexity again `D(r₁ + w'·dt) ≥ D(r₁) − s'·dt`, so the next margin is
//!
//! ```text
//! h(y') ≥ h(y) − s'·dt ≥ k(s) − s'·dt ≥ k(s' + a·dt) − s'·dt = k(s') + a·dt²/2   (s' ≥ 0)
//! ```
//!
//! for the exact `k = s₊²/(2a)` (the smoothed k keeps the inequality: `k(s) − k(s − a·dt) ≥
//! a·dt·k'(s − a·dt) ≥ dt·(s − a·dt)₊` by convexity and `s̃·s̃' ≥ s`), and for s' < 0 the
//! margin grows. The brake keeps a feasible command with `a·dt²/2` = 1 cm to spare for σ's
//! change and the estimate's error. (The continuous `s²/(2a)` over-counts the discrete
//! stopping distance `dt·Σ_k (s − k·a·dt)₊` by about `s·dt/2`: that is the spare.)
//!
//! **When it is violated anyway** (a measurement moves the estimate toward the robot by more
//! than the spare, or the target turns), no command may restore it in one tick. The bound is
//! then floored at what κ = ¾ of the full escape achieves, `u_esc = u⁻ − κ·a_max·dt·â` (scaled
//! into the speed disc): the radius is `min(d_s, m̃(x + dt·u_esc))`, with m̃ = m − k the
//! constraint's term, so the violation must shrink at least as fast as braking at κ·a_max away
//! from the target (any command between that and the full escape is strictly feasible),
//! instead of asking for the jump back across the edge that the acceleration bound forbids.
//! The floor is inactive (the plain bound) whenever the κ-escape restores the bound; after a
//! tight tick it does for closing speeds `s' ≤ κ²·a_max·dt/(2(1 − κ))` (from the chain above
//! with the brake κ·a_max·dt: `κ·s'·dt + κ²·a·dt²/2 ≥ s'·dt`), 0.225 m/s at the defaults, and
//! the continuous k's over-count covers the rest in the closed-loop tests (the planner's
//! tests/standoff.rs; a floor at ½·a_max failed them by 2 cm).
//! Solved ticks with an active floor are the only ones whose standoff bound exceeds ε_s.
//!
//! **What it costs**: per robot and target, one more zone-term evaluation (the floor) and one
//! square root (k) per evaluation, about 1.6× the firmware's instructions per fig3 tick and
//! 724 B of flash (docs/PERFORMANCE.md); approaching a target at v_max the robot starts to
//! brake `v_max²/(2·a_max)` = 0.25 m before the standoff's edge (at the defaults), and it keeps
//! `c·√(tr V)` of closing speed in reserve, which with the margin c·σ of eq. 11 costs 9 % more
//! trace on fig3 than no standoff (docs/EXPERIMENTS.md, "Robot limits"). Without an
//! acceleration bound: the plain eq. 11 form.
//!
//! Items 3 and 4 are discs in y, `1 − ‖y − c‖²·ρ ≥ 0` with `ρ = 1/R²`: gradient `−2ρ(y − c)`,
//! Hessian `−2ρI`. Written relative to the disc (value 1 at the centre), they are scaled like
//! the other constraints whatever dt is, and their feasible sets are convex.
//!
//! # A jammed robot (`jammed = "rescue"`, issue #13 item 2)
//! The world jams robot i when `a_i/c*_i < δ₂` (eqs. 3, 6; a_i its distance to the true
//! jammer, c*_i to its farthest neighbour) and reports it the tick after (`link_ok = false`).
//! A jammed robot loses its command and falls back on its failsafe (it stops, or retreats:
//! [`crate::retreat`]), so on the next tick it will most likely lose that command too and move
//! as its failsafe says. Under `Jammed::Rescue` ([`Problem::fix_jammed`]):
//!
//! - **It is planned as its failsafe moves it**: its box is the point u_i = u_f, the failsafe's
//!   velocity ([`crate::retreat::failsafe_velocity`] at its reported position and velocity, on
//!   its next tick without a command; 0 for a robot that holds). The solver fixes variables
//!   whose box is a point, so y_i = x_i + dt·u_f, written x̂_i below; its own constraints (eq. 11, the standoff,
//!   the speed and acceleration discs, its eq. 13 with each neighbour) are then numbers the
//!   plan cannot change and are left out (one violated there would make every robot's plan a
//!   least-violation one); its measurement is lost while it is jammed, so it leaves the
//!   objective's sum over sensing robots (eq. 14a). The separations with it and its
//!   neighbours' eq. 13 with it (their c* still includes it: the world's does) stay; a
//!   separation between two jammed robots is a number too and is left out (kept, one below
//!   d_min made a fig3 run Infeasible for 180 ticks, both robots jammed to the end).
//! - **Its neighbours are pulled in**: it is freed when c*_i, a function of its neighbours'
//!   next positions, shrinks below a_i/δ₂. That it is jammed now says a_i < δ₂·c*_i with c*_i at
//!   the current positions, so what frees it is a c* below the current one; eq. 13 at x̂_i says
//!   neighbours within m_k(x̂_i)/δ₂ keep P(jammed) ≤ 1 − ε₂ under the prior (Lemma 1, eq. 8).
//!   The rescue radius is the smaller of the two:
//!
//!   ```text
//!   ρ_i = max(0, min(½·c*_i, min_k m_k(x̂_i)/δ₂,k))         (c*_i from x̂_i to the current positions)
//!   ```
//!
//!   and the objective (eq. 14a) gains, per neighbour j of i (`‖x̂_i − x_j‖ ≤ comm_range`),
//!
//!   ```text
//!   f_r = ½·w_r·Σ_j (d_ij − ρ_i)₊²,   d_ij = ‖y_j − x̂_i‖,   w_r = W_RESCUE·(w1 + w2)
//!   ∇_{y_j} f_r  = w_r·(d − ρ)₊·ŵ,    ŵ = (y_j − x̂_i)/d
//!   ∇²_{y_j} f_r = w_r·[(d − ρ)₊/d·I + 1{d > ρ}·(ρ/d)·ŵŵᵀ]      (positive semidefinite)
//!   ```
//!
//!   and in u, `∂/∂u_j = dt·∂/∂y_j`, `∂²/∂u_j² = dt²·∂²/∂y_j²`. The pull is a term rather
//!   than a constraint on the jammed robot's eq. 13 because that constraint is infeasible
//!   whenever m_k(x̂_i) < δ₂·d_min (a robot jammed deep inside the keep-out), which would hand
//!   the whole team phase 1's least-violation command every tick of the jam. Each jammed tick
//!   asks for the farthest neighbour at half the current c*, so c* shrinks geometrically (at
//!   the neighbours' speed and acceleration) down to d_min, until the robot is freed; the
//!   neighbours' own eq. 11 and 13 constraints keep holding while they come.
//!
//! Under `Jammed::Ignore` (the paper's) none of this happens: the mask is 0.
//!
//! # A parked robot (`parked = "pull"`, issue #13 item 4)
//! The smoothed norm `w2·√(‖u‖² + η²)` has a cone tip at rest: a robot at rest moves only when
//! the trace's gradient (eq. 14a) beats w2, and a robot whose teammate already measures its
//! target gains too little from its own measurement to beat it. So it parks while the target
//! leaves (the host's `stuck` event; fig3, 200 seeds: a robot parked in 189 runs). Under
//! `Parked::Pull` the planner ([`crate::tick::Planner`]) leashes a robot that came to rest
//! (reported speed below 0.05 m/s) to the nearest target's predicted estimate μ_j, with the
//! radius its distance d₀ to it then plus 0.25 m, until it is nearer than d₀ again:
//!
//! ```text
//! f_p = ½·w_r·(‖y_i − μ_j‖ − d₀ − 0.25)₊²
//! ```
//!
//! the same term as the rescue pull, with the same gradient and Hessian ([`Problem::leash`]).
//! Off under `Parked::Stay` (the paper's).

use heapless::Vec;
use nalgebra::{Matrix2, Vector2};

use crate::capacity::{
    index_u8, MAX_COMM_ZONES, MAX_ROBOTS, MAX_SENSING_ZONES, MAX_TARGETS, MAX_VARS,
};
use crate::measurement::{information_coefficients, information_matrix, InformationCoefficients};
use crate::model::{Config, ControlCost, SensorModel, SpeedLimit};
use crate::risk::{RiskZone, ZoneSet};
use crate::screening::Screen;
use crate::Real;

pub use crate::linalg::SymMatrix;

/// A target as the objective sees it: predicted position mean and prior position information.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetTerm<F> {
    /// μ_j, predicted position (m).
    pub mean: Vector2<F>,
    /// A_j, the predicted position covariance (m²), symmetrised: the standoff's Σ.
    pub position_cov: Matrix2<F>,
    /// A_j⁻¹, inverse of the predicted position covariance (1/m²).
    pub prior_info: Matrix2<F>,
    /// The target's estimated velocity (m/s), for the braking-aware standoff; zero unless set
    /// ([`Self::with_velocity`]).
    pub velocity: Vector2<F>,
    /// tr V of that velocity's covariance V (m²/s²), whose root bounds the velocity's standard
    /// deviation along any direction; zero unless set.
    pub velocity_var: F,
}

impl<F: Real> TargetTerm<F> {
    /// From a predicted position covariance; `None` if it is not invertible.
    pub fn new(mean: Vector2<F>, position_cov: Matrix2<F>) -> Option<Self> {
        let position_cov = position_cov.symmetric_part();
        let prior_info = inverse2(&position_cov)?;
        Some(Self {
            mean,
            position_cov,
            prior_info,
            velocity: Vector2::zeros(),
            velocity_var: F::zero(),
        })
    }

    /// The same target with its estimated velocity and the trace of that velocity's
    /// covariance.
    pub fn with_velocity(self, velocity: Vector2<F>, velocity_var: F) -> Self {
        Self {
            velocity,
            velocity_var,
            ..self
        }
    }
}

/// Which constraint a value belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConstraintId {
    /// Eq. 11: robot × sensing zone.
    Sensing {
        /// The robot whose next position is constrained.
        robot: u8,
        /// The sensing zone's index in the Config.
        zone: u8,
    },
    /// Eq. 13: robot × communication zone × neighbour.
    Comm {
        /// The robot whose next position is constrained.
        robot: u8,
        /// The communication zone's index in the Config.
        zone: u8,
        /// The neighbour whose link the constraint protects.
        neighbour: u8,
    },
    /// The standoff: robot × target (eq. 11's form on the target's estimate).
    Standoff {
        /// The robot whose next position is constrained.
        robot: u8,
        /// The target's index in the Config.
        target: u8,
    },
    /// The norm speed bound ‖u_i‖ ≤ v_max.
    Speed {
        /// The robot whose command is constrained.
        robot: u8,
    },
    /// The acceleration bound ‖u_i − u⁻_i‖ ≤ a_max·dt.
    Accel {
        /// The robot whose command is constrained.
        robot: u8,
    },
    /// `‖y_a − y_b‖² ≥ d_min²`, a < b.
    Separation {
        /// The first robot (the lower index).
        a: u8,
        /// The second robot.
        b: u8,
    },
}

impl ConstraintId {
    /// The robots whose next positions the constraint involves (bit i: robot i): the robot,
    /// and for eq. 13 its neighbour, for a separation both.
    pub fn robots(&self) -> u32 {
        match *self {
            ConstraintId::Sensing { robot, .. }
            | ConstraintId::Standoff { robot, .. }
            | ConstraintId::Speed { robot }
            | ConstraintId::Accel { robot } => 1 << robot,
            ConstraintId::Comm {
                robot, neighbour, ..
            } => (1 << robot) | (1 << neighbour),
            ConstraintId::Separation { a, b } => (1 << a) | (1 << b),
        }
    }
}

/// A constraint's value and its derivatives with respect to the next positions of the one or
/// two robots it involves (`y_a` then `y_b`).
#[derive(Clone, Copy, Debug)]
pub struct LocalConstraint<F> {
    /// The constraint's value; ≥ 0 is satisfied.
    pub value: F,
    /// The robots involved, `a` then `b` (only the first `n_robots` are meaningful).
    pub robots: [usize; 2],
    /// 1 or 2.
    pub n_robots: usize,
    /// Gradient with respect to `[y_a, y_b]` (the first `2·n_robots` entries).
    pub grad: [F; 4],
    /// Hessian with respect to `[y_a, y_b]` (the leading `2·n_robots` block).
    pub hess: [[F; 4]; 4],
}

/// One tick's problem: everything the solver needs, owned, with fixed capacity.
#[derive(Clone, Debug)]
pub struct Problem<F: Real> {
    /// Robots in the team (the first `n_robots` entries of each per-robot array).
    pub n_robots: usize,
    /// dt (s).
    pub dt: F,
    /// x_i, current positions (m).
    pub positions: [Vector2<F>; MAX_ROBOTS],
    /// Lower end of the command box (m/s), per variable.
    pub lower: [F; MAX_VARS],
    /// Upper end of the command box (m/s), per variable.
    pub upper: [F; MAX_VARS],
    /// Bit i set: robot i's sensor works, so its measurement enters the objective.
    pub sensing_mask: u32,
    /// Each target's predicted position and prior information, in target order.
    pub targets: Vec<TargetTerm<F>, MAX_TARGETS>,
    /// The sensor's information model.
    pub sensor: SensorModel<F>,
    /// w1, weight of the trace.
    pub w_trace: F,
    /// w2, weight of the control effort.
    pub w_control: F,
    /// The control-effort term.
    pub control: ControlCost<F>,
    /// w3, weight of the velocity change (module docs, "The smoothing terms"); 0 for none.
    pub w_smooth: F,
    /// w4, weight of the reversal (module docs, "The smoothing terms"); 0 for none.
    pub w_reverse: F,
    /// The sensing zones as the constraints see them (eq. 11).
    pub sensing: Vec<RiskZone<F>, MAX_SENSING_ZONES>,
    /// The communication zones as the constraints see them (eq. 13).
    pub comm: Vec<RiskZone<F>, MAX_COMM_ZONES>,
    /// Bit j of `neighbours[i]`: j is a neighbour of i.
    pub neighbours: [u32; MAX_ROBOTS],
    /// d_min (m).
    pub min_separation: F,
    /// u⁻_i, the velocity each robot reported (m/s): the acceleration bound's centre, and the
    /// solver's rest point when there is one ([`Self::rest_command`]). Zero unless set
    /// ([`Self::set_velocities`]).
    pub velocities: [Vector2<F>; MAX_ROBOTS],
    /// 1/(v_max·dt)² of the norm speed bound in y (1/m²); `None` for the paper's box.
    pub speed_inv_r2: Option<F>,
    /// v_max of the norm speed bound (m/s), for [`Self::project_command`].
    pub speed_norm: Option<F>,
    /// 1/(a_max·dt²)² of the acceleration bound in y (1/m²); `None` without one.
    pub accel_inv_r2: Option<F>,
    /// a_max·dt, the velocity change a tick allows (m/s); 0 without an acceleration bound.
    /// The braking-aware standoff's a_max.
    pub accel_step: F,
    /// The standoff as a zone without its centre ([`RiskZone::standoff`]): each target's
    /// constraint centres it on the target's predicted estimate ([`RiskZone::centred`]).
    /// `None` without a standoff.
    pub standoff: Option<RiskZone<F>>,
    /// 1 − γ of the barrier form of the sensing-zone and eq. 13 constraints under an
    /// acceleration bound (module docs, "The barrier form"); 0 without one.
    pub barrier_keep: F,
    /// Bit i: robot i is reported jammed and planned at its failsafe's fixed command (module docs, "A jammed
    /// robot"); 0 unless set ([`Self::fix_jammed`]).
    pub jammed: u32,
    /// Bit i: robot i's command is fixed (its box a point), so its own constraints and the
    /// separations between two fixed robots are numbers, left out of the enumeration: the
    /// jammed robots ([`Self::fix_jammed`]) and the robots an infeasible tick cannot bring
    /// within their constraints ([`Self::fix_robots`]).
    pub fixed: u32,
    /// ρ_i, the rescue radius of each jammed robot (m). This field and the next four are the
    /// pulls' ([`Self::fix_jammed`], [`Self::leash`]): only with the feature `rescue`, so that a
    /// build without it (the MCU image) does not carry their 324 bytes (f32) on its tick's stack.
    #[cfg(feature = "rescue")]
    pub rescue_radius: [F; MAX_ROBOTS],
    /// `min_k m_k(x̂_i)/δ₂,k` of each jammed robot at its planned position x̂_i (m; +∞ without a communication zone): the
    /// c* below which its eq. 13 holds ([`Self::keeps_jammed_links`]).
    #[cfg(feature = "rescue")]
    pub link_radius: [F; MAX_ROBOTS],
    /// Per robot, the point a pull draws toward (m): a parked robot's leash anchor
    /// ([`Self::leash`], module docs, "A parked robot"), or a jammed robot's planned next
    /// position, toward which its neighbours are pulled ([`Self::fix_jammed`]). A jammed robot
    /// is never leashed, so one entry serves both.
    #[cfg(feature = "rescue")]
    pub anchor: [Vector2<F>; MAX_ROBOTS],
    /// Per robot, its leash's radius (m).
    #[cfg(feature = "rescue")]
    pub leash_radius: [F; MAX_ROBOTS],
    /// Bit i: robot i is leashed.
    #[cfg(feature = "rescue")]
    pub leashed: u32,
    /// The tick's constants of the shaped constraints, derived from the fields above
    /// ([`Shapes`]; recomputed by [`Self::set_velocities`]).
    shapes: Shapes<F>,
}

/// The per-tick constants of the shaped constraints (module docs, "The barrier form", "The
/// braking-aware standoff"): what depends on the current positions, the targets' predictions
/// and the reported velocities only, so it is the same at every point the solver evaluates.
/// Computed once per problem instead of at every evaluation: at full capacity (128
/// braking-aware standoffs, 960 eq. 13 constraints in the barrier form) rebuilding the
/// recovery floor and the barrier's `h(x)` at each evaluation cost more than the constraints'
/// own terms (docs/PERFORMANCE.md, "Standoffs built once per tick").
#[derive(Clone, Debug)]
struct Shapes<F> {
    /// Robot i, then the sensing zones, the standoffs in target order and the communication
    /// zones: each zone constraint's radius for the tick, then each communication zone's
    /// `m(x_i)` ([`Problem::constant_for_tick`]).
    at: [[F; ZONES_PER_ROBOT]; MAX_ROBOTS],
}

/// The most zones a robot's constraints are on: sensing zones, standoffs, communication zones.
const ZONES_PER_ROBOT: usize = MAX_SENSING_ZONES + MAX_TARGETS + MAX_COMM_ZONES;

/// W_RESCUE, the rescue pull's weight relative to w1 + w2 (module docs, "A jammed robot"):
/// 1 m beyond the rescue radius pulls with a gradient of w1 + w2 per metre, an order of
/// magnitude above the trace's own gradient on fig3 (docs/EXPERIMENTS.md, "Freeing a jammed
/// robot").
#[cfg(feature = "rescue")]
const W_RESCUE: f64 = 1.0;

/// κ, the share of the full escape `a_max·dt` (away from the target) at which the braking-aware
/// standoff's recovery floor is evaluated (module docs, "The braking-aware standoff"): the floor
/// leaves the plain bound alone while braking at κ·a_max restores it, which it does from a
/// tight tick for closing speeds up to `κ²·a_max·dt/(2(1 − κ))` (0.225 m/s at the defaults).
/// ½ let the floor start too early: a robot flying at a target that comes at it broke the
/// standoff by 2 cm (tests/standoff.rs); ¾ and above do not, and 0.9 doubles fig3's
/// Infeasible ticks (thinner recovery sets).
const ESCAPE_SHARE: f64 = 0.75;

/// v_r (m/s): below about this reported speed a robot is at rest for the reversal term, whose
/// direction of travel `u⁻/√(‖u⁻‖² + v_r²)` shrinks to 0 there (module docs, "The smoothing
/// terms"); 10× the 1 mm/s below which summary.json counts a robot as at rest.
const REVERSE_REST_MPS: f64 = 0.01;

/// Inverse of a 2×2 matrix, `None` when singular or not finite.
#[inline]
pub fn inverse2<F: Real>(m: &Matrix2<F>) -> Option<Matrix2<F>> {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    if !(det.abs() > F::zero()) || !det.finite() {
        return None;
    }
    Some(Matrix2::new(m[(1, 1)], -m[(0, 1)], -m[(1, 0)], m[(0, 0)]) / det)
}

/// Trace of the inverse of a symmetric 2×2 matrix: (J00 + J11)/det J.
#[inline]
fn trace_of_inverse<F: Real>(j: &Matrix2<F>) -> F {
    let det = j[(0, 0)] * j[(1, 1)] - j[(0, 1)] * j[(1, 0)];
    (j[(0, 0)] + j[(1, 1)]) / det
}

/// tr(A·B) for symmetric B: Σ A∘B.
#[inline]
fn trace_product<F: Real>(a: &Matrix2<F>, b: &Matrix2<F>) -> F {
    a[(0, 0)] * b[(0, 0)] + a[(0, 1)] * b[(1, 0)] + a[(1, 0)] * b[(0, 1)] + a[(1, 1)] * b[(1, 1)]
}

/// A copy of a list of zones. Out of line: one loop for the sensing and the communication
/// zones (inlined, each clone of a list of zones costs 370 bytes of the MCU's flash).
#[inline(never)]
fn copied<F: Real, const N: usize>(zones: &Vec<RiskZone<F>, N>) -> Vec<RiskZone<F>, N> {
    let mut copy = Vec::new();
    // Of the same capacity: it fits.
    let _ = copy.extend_from_slice(zones);
    copy
}

impl<F: Real> Problem<F> {
    /// The problem for one tick, from a validated config, the current positions, which robots'
    /// sensors work, and the targets' predicted means and position covariances. Zones and
    /// neighbours are computed here; `targets` whose covariance is singular are skipped.
    pub fn new(
        config: &Config<F>,
        positions: &[Vector2<F>],
        sensing_mask: u32,
        targets: &[TargetTerm<F>],
    ) -> Self {
        Self::with_zones(
            config,
            &ZoneSet::of(config),
            positions,
            sensing_mask,
            targets.iter().copied(),
        )
    }

    /// As [`Self::new`] with the Config's zones already built ([`ZoneSet::of`]), as the
    /// planner keeps them from one tick to the next, and the targets' terms given one by one
    /// (the first [`MAX_TARGETS`] are kept): the planner's tick builds each from its filter's
    /// prediction straight into the problem, not into a list on its stack first (416 bytes
    /// in f32: docs/PERFORMANCE.md, "Safe constraint screening in the image").
    pub fn with_zones(
        config: &Config<F>,
        zones: &ZoneSet<F>,
        positions: &[Vector2<F>],
        sensing_mask: u32,
        targets: impl IntoIterator<Item = TargetTerm<F>>,
    ) -> Self {
        let n = positions.len().min(MAX_ROBOTS);
        let mut p = Self {
            n_robots: n,
            dt: config.dt,
            positions: [Vector2::zeros(); MAX_ROBOTS],
            lower: [F::zero(); MAX_VARS],
            upper: [F::zero(); MAX_VARS],
            sensing_mask,
            targets: Vec::new(),
            sensor: config.sensor,
            w_trace: config.w_trace,
            w_control: config.w_control,
            control: config.control,
            w_smooth: config.w_smooth,
            w_reverse: config.w_reverse,
            sensing: copied(&zones.sensing),
            comm: copied(&zones.comm),
            neighbours: [0; MAX_ROBOTS],
            min_separation: config.min_separation,
            velocities: [Vector2::zeros(); MAX_ROBOTS],
            speed_inv_r2: None,
            speed_norm: None,
            accel_inv_r2: None,
            accel_step: F::zero(),
            standoff: zones.standoff,
            barrier_keep: F::zero(),
            jammed: 0,
            fixed: 0,
            #[cfg(feature = "rescue")]
            rescue_radius: [F::zero(); MAX_ROBOTS],
            #[cfg(feature = "rescue")]
            link_radius: [F::zero(); MAX_ROBOTS],
            #[cfg(feature = "rescue")]
            anchor: [Vector2::zeros(); MAX_ROBOTS],
            #[cfg(feature = "rescue")]
            leash_radius: [F::zero(); MAX_ROBOTS],
            #[cfg(feature = "rescue")]
            leashed: 0,
            shapes: Shapes {
                at: [[F::zero(); ZONES_PER_ROBOT]; MAX_ROBOTS],
            },
        };
        p.positions[..n].copy_from_slice(&positions[..n]);
        for t in targets.into_iter().take(MAX_TARGETS) {
            // Capacity is MAX_TARGETS, so this cannot fail.
            let _ = p.targets.push(t);
        }
        let dt = config.dt;
        if let SpeedLimit::Norm(v) = config.limits.speed {
            let r = v * dt;
            p.speed_inv_r2 = Some(F::one() / (r * r));
            p.speed_norm = Some(v);
        }
        if let Some(a) = config.limits.accel {
            let r = a * dt * dt;
            p.accel_inv_r2 = Some(F::one() / (r * r));
            p.accel_step = a * dt;
            let gamma = (a * dt / config.limits.speed.per_axis()).fmin_outlined(F::one());
            p.barrier_keep = F::one() - gamma;
        }
        let u_max = config.limits.speed.per_axis();
        for i in 0..n {
            for k in 0..2 {
                let (mut lo, mut hi) = (-u_max, u_max);
                if let Some(ws) = &config.workspace {
                    let x = positions[i][k];
                    lo = ((ws.min[k] - x) / config.dt)
                        .fmax_outlined(-u_max)
                        .fmin_outlined(u_max);
                    hi = ((ws.max[k] - x) / config.dt)
                        .fmax_outlined(-u_max)
                        .fmin_outlined(u_max);
                }
                p.lower[2 * i + k] = lo;
                p.upper[2 * i + k] = hi;
            }
        }
        let range2 = config.comm_range * config.comm_range;
        for i in 0..n {
            for j in 0..n {
                if i != j && (positions[i] - positions[j]).norm_squared() <= range2 {
                    p.neighbours[i] |= 1 << j;
                }
            }
        }
        p.shape();
        p
    }

    /// The same problem in another precision (each number rounded to nearest), its tick's
    /// constants (`Shapes`) computed anew in `G`, as the solver of that precision would
    /// compute them (the tests compare f32 and f64 solves of one problem this way).
    pub fn cast<G: Real>(&self) -> Problem<G> {
        let c = |x: F| G::lit(x.to_f64());
        let v2 = |v: &Vector2<F>| Vector2::new(c(v.x), c(v.y));
        let mut p = Problem {
            n_robots: self.n_robots,
            dt: c(self.dt),
            positions: self.positions.map(|v| v2(&v)),
            lower: self.lower.map(c),
            upper: self.upper.map(c),
            sensing_mask: self.sensing_mask,
            targets: self
                .targets
                .iter()
                .map(|t| TargetTerm {
                    mean: v2(&t.mean),
                    position_cov: t.position_cov.map(c),
                    prior_info: t.prior_info.map(c),
                    velocity: v2(&t.velocity),
                    velocity_var: c(t.velocity_var),
                })
                .collect(),
            sensor: self.sensor.cast(),
            w_trace: c(self.w_trace),
            w_control: c(self.w_control),
            w_smooth: c(self.w_smooth),
            w_reverse: c(self.w_reverse),
            control: self.control.cast(),
            sensing: self.sensing.iter().map(RiskZone::cast).collect(),
            comm: self.comm.iter().map(RiskZone::cast).collect(),
            neighbours: self.neighbours,
            min_separation: c(self.min_separation),
            velocities: self.velocities.map(|v| v2(&v)),
            speed_inv_r2: self.speed_inv_r2.map(c),
            speed_norm: self.speed_norm.map(c),
            accel_inv_r2: self.accel_inv_r2.map(c),
            accel_step: c(self.accel_step),
            standoff: self.standoff.as_ref().map(RiskZone::cast),
            barrier_keep: c(self.barrier_keep),
            jammed: self.jammed,
            fixed: self.fixed,
            #[cfg(feature = "rescue")]
            rescue_radius: self.rescue_radius.map(c),
            #[cfg(feature = "rescue")]
            link_radius: self.link_radius.map(c),
            #[cfg(feature = "rescue")]
            anchor: self.anchor.map(|v| v2(&v)),
            #[cfg(feature = "rescue")]
            leash_radius: self.leash_radius.map(c),
            #[cfg(feature = "rescue")]
            leashed: self.leashed,
            shapes: Shapes {
                at: [[G::zero(); ZONES_PER_ROBOT]; MAX_ROBOTS],
            },
        };
        p.shape();
        p
    }

    /// Plans the robots of `mask` (bit i: robot i reported jammed) as moving at the fixed
    /// command `commands[i]` (zero for a robot that holds; its failsafe's retreat for one that
    /// retreats, [`crate::retreat::failsafe_velocity`]), out of the objective's measurements,
    /// with their neighbours pulled toward the point it will reach (module docs, "A jammed
    /// robot"). `commands` has an entry per robot of the team; one that is missing is zero.
    #[cfg(feature = "rescue")]
    pub fn fix_jammed(&mut self, mask: u32, commands: &[Vector2<F>]) {
        let half = F::lit(0.5);
        let mask = mask & ((1u32 << self.n_robots) - 1);
        self.jammed = mask;
        self.sensing_mask &= !mask;
        let mut flat = [F::zero(); MAX_VARS];
        for (i, c) in commands.iter().enumerate().take(self.n_robots) {
            flat[2 * i] = c.x;
            flat[2 * i + 1] = c.y;
        }
        self.fix_robots(mask, &flat);
        for i in 0..self.n_robots {
            if mask & (1 << i) == 0 {
                continue;
            }
            let u = Vector2::new(flat[2 * i], flat[2 * i + 1]);
            let x = self.positions[i] + u * self.dt;
            self.anchor[i] = x;
            let mut r = F::lit(f64::INFINITY);
            for z in self.comm.iter() {
                r = r.fmin_outlined(z.term(&x) / z.delta);
            }
            self.link_radius[i] = r;
            let mut c_star = F::zero();
            for j in 0..self.n_robots {
                if self.neighbours[i] & (1 << j) != 0 {
                    c_star = c_star.fmax_outlined(guarded_distance(&(x - self.positions[j])));
                }
            }
            self.rescue_radius[i] = (half * c_star).fmin_outlined(r).fmax_outlined(F::zero());
        }
    }

    /// Fixes the commands of the robots of `mask` (bit i: robot i) at their entries of `u`
    /// (`[u_0x, u_0y, …]`, all robots): their boxes become points, and their own constraints
    /// and the separations between two of them leave the enumeration, being numbers
    /// ([`Self::fixed`]).
    pub fn fix_robots(&mut self, mask: u32, u: &[F]) {
        let mask = mask & ((1u32 << self.n_robots) - 1);
        self.fixed |= mask;
        for k in 0..self.n_vars().min(u.len()) {
            if mask & (1 << (k / 2)) != 0 {
                self.lower[k] = u[k];
                self.upper[k] = u[k];
            }
        }
    }

    /// The robots (bit i: robot i) of every constraint below `margin` at the commands `u`:
    /// the robots an infeasible tick leaves at their least-violation command
    /// ([`crate::tick`], "An infeasible tick").
    pub fn robots_below(&self, u: &[F], margin: F) -> u32 {
        let mut mask = 0u32;
        self.for_each_constraint(u, |id, g| {
            if !(g >= margin) {
                mask |= id.robots();
            }
        });
        mask
    }

    /// Leashes robot `i` to `anchor`: the objective gains `½·w_r·(‖y_i − anchor‖ − radius)₊²`
    /// (module docs, "A parked robot").
    /// A robot index beyond the team is ignored.
    #[cfg(feature = "rescue")]
    pub fn leash(&mut self, i: usize, anchor: Vector2<F>, radius: F) {
        if i < self.n_robots {
            self.leashed |= 1 << i;
            self.anchor[i] = anchor;
            self.leash_radius[i] = radius;
        }
    }

    /// Without the `rescue` feature no robot is fixed or leashed ([`crate::rescue`]): no pull,
    /// and no jammed robot whose links to check.
    #[cfg(not(feature = "rescue"))]
    #[inline(always)]
    fn pulls(&self, _u: &[F], _d: Option<(&mut [F], &mut SymMatrix<F>)>) -> (F, bool) {
        (F::zero(), true)
    }

    /// The pulls at `u` (module docs, "A jammed robot" and "A parked robot"): per robot j,
    /// `½·w_r·(‖y_j − a‖ − ρ)₊²` toward each jammed neighbour (a = x_i, ρ = ρ_i) and toward its
    /// leash, if it has one; with `d`, their gradient and Hessian in u are added to
    /// `d`'s. Also whether every jammed robot keeps eq. 13, `‖y_j − x̂_i‖ ≤ min_k m_k(x̂_i)/δ₂,k`
    /// for each neighbour j ([`Self::keeps_jammed_links`]).
    #[cfg(feature = "rescue")]
    #[inline(never)]
    fn pulls(&self, u: &[F], mut d: Option<(&mut [F], &mut SymMatrix<F>)>) -> (F, bool) {
        let (mut f, mut links) = (F::zero(), true);
        let w_r = F::lit(W_RESCUE) * (self.w_trace + self.w_control);
        let n = self.n_robots;
        for j in 0..n {
            let y = self.next_position(u, j);
            // i < n: jammed robot i's pull on its neighbour j; i = n: j's leash.
            for i in 0..=n {
                let (anchor, rho) = if i == n && self.leashed & (1 << j) != 0 {
                    (self.anchor[j], self.leash_radius[j])
                } else if i < n && self.jammed & (1 << i) != 0 && self.neighbours[i] & (1 << j) != 0
                {
                    (self.anchor[i], self.rescue_radius[i])
                } else {
                    continue;
                };
                let w = y - anchor;
                let dist = guarded_distance(&w);
                if i < n && dist > self.link_radius[i] {
                    links = false;
                }
                let e = dist - rho;
                if !(e > F::zero()) {
                    continue;
                }
                f += F::lit(0.5) * w_r * e * e;
                if let Some((grad, hess)) = d.as_mut() {
                    let dt = self.dt;
                    let g = w * (w_r * e / dist * dt);
                    let a = w_r * e / dist * dt * dt;
                    let b = w_r * rho / (dist * dist * dist) * dt * dt;
                    let (c0, c1) = (2 * j, 2 * j + 1);
                    grad[c0] += g.x;
                    grad[c1] += g.y;
                    hess.add(c0, c0, a + b * w.x * w.x);
                    hess.add(c1, c0, b * w.x * w.y);
                    hess.add(c1, c1, a + b * w.y * w.y);
                }
            }
        }
        (f, links)
    }

    /// Sets u⁻_i, the velocity each robot reported (the first `n_robots` entries of `v`).
    pub fn set_velocities(&mut self, v: &[Vector2<F>]) {
        let n = self.n_robots.min(v.len());
        self.velocities[..n].copy_from_slice(&v[..n]);
        // The standoffs' recovery floors start from the reported velocity.
        self.shape();
    }

    /// n_i = u⁻_i/√(‖u⁻_i‖² + v_r²), robot i's direction of travel for the reversal term,
    /// shrunk to 0 at rest (module docs, "The smoothing terms").
    #[inline]
    fn travel_direction(&self, i: usize) -> Vector2<F> {
        let v = self.velocities[i];
        let vr = F::lit(REVERSE_REST_MPS);
        v / (v.norm_squared() + vr * vr).root()
    }

    /// Robot i's smoothing terms at its command `ui`: the value
    /// `w3·‖u_i − u⁻_i‖² + w4·b_i²`, b_i = (−u_i·n_i)₊, and with `grad`, the gradient into
    /// `grad[..2]` and the Hessian's lower triangle `[h00, h10, h11]` (added).
    #[inline]
    fn smoothing(&self, i: usize, ui: Vector2<F>, grad: Option<(&mut [F], &mut [F; 3])>) -> F {
        let two = F::lit(2.0);
        let du = ui - self.velocities[i];
        let n = self.travel_direction(i);
        let b = (-ui.dot(&n)).fmax(F::zero());
        let (w3, w4) = (self.w_smooth, self.w_reverse);
        if let Some((g, h)) = grad {
            g[0] += two * (w3 * du.x - w4 * b * n.x);
            g[1] += two * (w3 * du.y - w4 * b * n.y);
            // (b₊)² is C¹ with a jump in its second derivative at b = 0: the Hessian of the
            // side the point is on.
            let c = if b > F::zero() { two * w4 } else { F::zero() };
            h[0] += two * w3 + c * n.x * n.x;
            h[1] += c * n.x * n.y;
            h[2] += two * w3 + c * n.y * n.y;
        }
        w3 * du.norm_squared() + w4 * b * b
    }

    /// The command the solver's start blends toward, entry k: with an acceleration bound,
    /// the reported velocity (where that bound's disc is centred, so the blend stays inside
    /// it); without one, 0 (stay put).
    #[inline]
    pub fn rest_command(&self, k: usize) -> F {
        if self.accel_inv_r2.is_some() {
            self.velocities[k / 2][k % 2]
        } else {
            F::zero()
        }
    }

    /// The last safeguard on a returned command: into the box, then, for the norm speed
    /// bound, scaled into the disc ‖u_i‖ ≤ v_max (a feasible iterate is already inside both).
    pub fn project_command(&self, u: &mut [F]) {
        for k in 0..self.n_vars() {
            u[k] = u[k]
                .fmax_outlined(self.lower[k])
                .fmin_outlined(self.upper[k]);
        }
        if let Some(v) = self.speed_norm {
            for i in 0..self.n_robots {
                let n2 = u[2 * i] * u[2 * i] + u[2 * i + 1] * u[2 * i + 1];
                if n2 > v * v {
                    // Scaling toward 0 keeps the box (it contains 0 or shrinks toward it). A
                    // few roundings short of the disc's edge, so the scaled norm is ≤ v_max
                    // whatever the rounding of the product.
                    let s = v / n2.root() * (F::one() - F::lit(4.0) * F::default_epsilon());
                    u[2 * i] *= s;
                    u[2 * i + 1] *= s;
                }
            }
        }
    }

    /// The disc bounds on a robot's next position: the norm speed bound, then the
    /// acceleration bound, those that are set.
    #[inline(always)]
    pub(crate) fn n_discs(&self) -> usize {
        usize::from(self.speed_inv_r2.is_some()) + usize::from(self.accel_inv_r2.is_some())
    }

    /// Disc `k` of robot `i` (see [`Self::n_discs`]): its id, centre and ρ = 1/R², so the
    /// constraint is `1 − ρ·‖y_i − centre‖² ≥ 0`. Out of line (one copy for every visitor).
    #[inline(never)]
    pub(crate) fn disc(&self, i: usize, k: usize) -> (ConstraintId, Vector2<F>, F) {
        let robot = index_u8(i);
        let x = self.positions[i];
        match (k, self.speed_inv_r2, self.accel_inv_r2) {
            (0, Some(rho), _) => (ConstraintId::Speed { robot }, x, rho),
            (_, _, Some(rho)) => (
                ConstraintId::Accel { robot },
                x + self.velocities[i] * self.dt,
                rho,
            ),
            // Unreachable for k < n_discs(); a disc that always holds.
            _ => (ConstraintId::Speed { robot }, x, F::zero()),
        }
    }

    /// The floor of robot i's eq. 13 constraint with neighbour j on communication zone `z`
    /// (index `zk`) in the barrier form, `(1 − γ)·max(h(x), 0)` with `h(x) = m(x_i) −
    /// δ₂·‖x_i − x_j‖` at the current positions, which the constraint's value subtracts (the
    /// `radius` the visitor's [`ConstraintVisitor::comm`] gets; the zone's own, 0, otherwise);
    /// `m(x_i)` comes from the tick's [`Shapes`]. Out of line: only the barrier form calls it.
    #[inline(never)]
    fn comm_floor(&self, z: &RiskZone<F>, zk: usize, i: usize, j: usize) -> F {
        let x = self.positions[i];
        let h = self.shapes.at[i][self.n_zones() + zk]
            - z.delta * guarded_distance(&(x - self.positions[j]));
        self.barrier_keep * h.fmax(F::zero())
    }

    /// Recomputes the tick's [`Shapes`] from the positions, targets, velocities and zones
    /// (the problem's constructor and [`Self::set_velocities`] call it): each zone
    /// constraint's radius ([`Self::shaped_zone`] with `fresh`), and in the barrier form each
    /// communication zone's `m(x_i)`, the barrier's `h(x)` before the neighbour's term
    /// ([`Self::comm_barrier`]).
    fn shape(&mut self) {
        let n_zones = self.n_zones();
        let n_comm = if self.barrier_keep > F::zero() {
            self.comm.len()
        } else {
            0
        };
        for i in 0..self.n_robots {
            for l in 0..n_zones + n_comm {
                let v = self.constant_for_tick(i, l, n_zones);
                // In range: i < MAX_ROBOTS, l < ZONES_PER_ROBOT.
                if let Some(slot) = self.shapes.at.get_mut(i).and_then(|row| row.get_mut(l)) {
                    *slot = v;
                }
            }
        }
    }

    /// Robot `i`'s constant for the tick on zone `l` ([`Shapes`]; `n_zones` =
    /// [`Self::n_zones`]): below `n_zones`, the radius its constraint subtracts (a sensing
    /// zone's in the barrier form, `r + (1 − γ)·max(h(x_i), 0)`; a braking-aware standoff's
    /// recovery floor `min(d_s, m̃(x + dt·u_esc))`, module docs; otherwise the zone's own);
    /// from `n_zones` on, communication zone `l − n_zones`'s `m(x_i)`. Out of line: the
    /// paper's formulation never calls it.
    #[inline(never)]
    fn constant_for_tick(&self, i: usize, l: usize, n_zones: usize) -> F {
        let x = self.positions[i];
        if let Some(k) = l.checked_sub(n_zones) {
            return self.comm[k].term(&x);
        }
        let keep = self.barrier_keep;
        let (z, id) = self.shaped_zone(i, l);
        let r = match (id, &self.standoff) {
            (ConstraintId::Standoff { .. }, Some(s)) => s.radius,
            _ => self.sensing[l].radius,
        };
        if !(keep > F::zero()) {
            return r;
        }
        if matches!(id, ConstraintId::Standoff { .. }) {
            // The recovery floor's point: ¾ of the full escape, inside the speed disc; â is
            // the stopping term's direction (`closing` = â·q/dt, q = √(dt/(2·a_max·dt))).
            let q = (self.dt * F::lit(0.5) / self.accel_step).root();
            let dir = z.closing * (self.dt / q);
            let mut esc = self.velocities[i] - dir * (F::lit(ESCAPE_SHARE) * self.accel_step);
            if let Some(v) = self.speed_norm {
                let n = esc.norm_squared().root();
                if n > v {
                    esc *= v / n;
                }
            }
            r.fmin(z.term(&(x + esc * self.dt)))
        } else {
            r + keep * (z.term(&x) - r).fmax(F::zero())
        }
    }

    /// The sensing zones and, with a standoff, one standoff per target: the zones each robot's
    /// eq. 11-form constraints are on.
    #[inline(always)]
    fn n_zones(&self) -> usize {
        self.sensing.len()
            + if self.standoff.is_some() {
                self.targets.len()
            } else {
                0
            }
    }

    /// Zone `l` of robot `i` as its constraint sees it, with the constraint's id: a sensing
    /// zone (`l` < the number of sensing zones) or the standoff on target `l − n_sensing`,
    /// centred on its predicted estimate, under an acceleration bound with its stopping term
    /// (module docs, "The braking-aware standoff"); with the tick's radius from [`Shapes`]
    /// ([`Self::constant_for_tick`]: the barrier form's, the recovery floor). Out of line: the
    /// paper's formulation never calls it, and its callers are every constraint visitor.
    #[inline(never)]
    pub(crate) fn shaped_zone(&self, i: usize, l: usize) -> (RiskZone<F>, ConstraintId) {
        let n_sensing = self.sensing.len();
        let robot = index_u8(i);
        let (mut z, id) = match (l.checked_sub(n_sensing), &self.standoff) {
            (Some(j), Some(s)) => {
                let id = ConstraintId::Standoff {
                    robot,
                    target: index_u8(j),
                };
                let t = &self.targets[j];
                let z = s.centred(t.mean, t.position_cov);
                let (a_dt, dt) = (self.accel_step, self.dt);
                if a_dt > F::zero() {
                    let x = self.positions[i];
                    let half = F::lit(0.5);
                    // â, toward the target's current estimate μ_j − dt·v_j.
                    let d = t.mean - t.velocity * dt - x;
                    let dir = d / guarded_distance(&d);
                    // σ_v ≤ √(tr V) along any direction.
                    let sigma_v = t.velocity_var.fmax(F::zero()).root();
                    // 1/√(2·a_max) = √(dt/(2·a_max·dt)).
                    let q = (dt * half / a_dt).root();
                    let z = RiskZone {
                        closing: dir * (q / dt),
                        closing_at: q * (z.c * sigma_v - dir.dot(&(x / dt + t.velocity))),
                        closing_core: half * a_dt * dt,
                        ..z
                    };
                    (z, id)
                } else {
                    (z, id)
                }
            }
            _ => (
                self.sensing[l.min(n_sensing.saturating_sub(1))],
                ConstraintId::Sensing {
                    robot,
                    zone: index_u8(l),
                },
            ),
        };
        if let Some(r) = self.shapes.at.get(i).and_then(|row| row.get(l)) {
            z.radius = *r;
        }
        (z, id)
    }

    /// Whether the commands `u` keep every standoff's own bound, eq. 11's form without the
    /// stopping term or a recovery floor: `m_j(y_i) ≥ d_s` for every robot and target. Under
    /// an acceleration bound the constraint the solver sees is the braking-aware one, which
    /// implies this unless its recovery floor is below d_s (module docs, "When it is violated
    /// anyway"); the planner reports a Solved answer that misses it `Infeasible`
    /// ([`crate::tick::Planner::tick`]).
    #[inline(never)]
    pub fn keeps_standoff(&self, u: &[F]) -> bool {
        let Some(s) = &self.standoff else {
            return true;
        };
        (0..self.n_robots).all(|i| {
            let y = self.next_position(u, i);
            self.targets
                .iter()
                .all(|t| !(s.centred(t.mean, t.position_cov).term(&y) < s.radius))
        })
    }

    /// Whether every jammed robot keeps eq. 13 at the plan: `m_k(x̂_i) − δ₂·c*_i(y) ≥ 0` for
    /// every communication zone k, with x̂_i its planned position and `c*_i(y) = max_j ‖x̂_i −
    /// y_j‖` over its neighbours, i.e. `c*_i(y) ≤ min_k m_k(x̂_i)/δ₂,k` (δ₂ > 0), the link radius [`Self::fix_jammed`] keeps
    /// (module docs, "A jammed robot": its own eq. 13 is left out of the solve, so a Solved
    /// answer need not keep it). The planner reports a Solved answer that misses it `Infeasible`
    /// ([`crate::tick::reported_status`]): Solved keeps its meaning, every chance constraint
    /// holds at the planned positions.
    pub fn keeps_jammed_links(&self, u: &[F]) -> bool {
        self.pulls(u, None).1
    }

    /// Number of decision variables, 2·n_robots.
    #[inline]
    pub fn n_vars(&self) -> usize {
        2 * self.n_robots
    }

    /// y_i = x_i + dt·u_i. (u_i as one slice: one bounds check, not two, so that it stays
    /// cheap enough to inline on the MCU.)
    #[inline]
    pub fn next_position(&self, u: &[F], i: usize) -> Vector2<F> {
        let ui = &u[2 * i..2 * i + 2];
        self.positions[i] + Vector2::new(ui[0], ui[1]) * self.dt
    }

    /// Every robot's y_i (the first `n_robots` entries), computed once for a pass over the
    /// constraints instead of once per constraint and neighbour. Out of line: once per pass,
    /// one copy for every pass (flash on the MCU).
    #[inline(never)]
    pub(crate) fn next_positions(&self, u: &[F]) -> [Vector2<F>; MAX_ROBOTS] {
        let mut ys = [Vector2::zeros(); MAX_ROBOTS];
        self.fill_next_positions(u, &mut ys);
        ys
    }

    /// [`Self::next_positions`] into `ys` (its first `n_robots` entries; the rest as they
    /// were): the solver's passes fill a table of their own frame, without the 128-byte copy
    /// of a returned one (about 70 instructions a pass in the MCU's f32 tick).
    #[inline(never)]
    fn fill_next_positions(&self, u: &[F], ys: &mut [Vector2<F>; MAX_ROBOTS]) {
        for (i, y) in ys.iter_mut().enumerate().take(self.n_robots) {
            *y = self.next_position(u, i);
        }
    }

    #[inline]
    fn senses(&self, i: usize) -> bool {
        self.sensing_mask & (1 << i) != 0
    }

    /// J_j = A_j⁻¹ + Σ_i S(y_i − μ_j), the posterior position information of target j.
    fn posterior_information(&self, u: &[F], j: usize) -> Matrix2<F> {
        let t = &self.targets[j];
        let mut info = t.prior_info;
        for i in 0..self.n_robots {
            if self.senses(i) {
                info += information_matrix(&self.sensor, &(self.next_position(u, i) - t.mean));
            }
        }
        info
    }

    /// tr(P_j⁺) for each target (m²), written into `out`.
    pub fn target_traces(&self, u: &[F], out: &mut [F]) {
        for (j, o) in out.iter_mut().enumerate().take(self.targets.len()) {
            *o = trace_of_inverse(&self.posterior_information(u, j));
        }
    }

    /// The control-effort term for one robot.
    #[inline]
    fn control_cost(&self, ux: F, uy: F) -> F {
        let n2 = ux * ux + uy * uy;
        match self.control {
            ControlCost::Norm { eta } => (n2 + eta * eta).root(),
            ControlCost::Squared => n2,
        }
    }

    /// f(u), eq. 14a.
    pub fn objective(&self, u: &[F]) -> F {
        let mut trace = F::zero();
        for j in 0..self.targets.len() {
            trace += trace_of_inverse(&self.posterior_information(u, j));
        }
        let mut effort = F::zero();
        let mut smooth = F::zero();
        for i in 0..self.n_robots {
            effort += self.control_cost(u[2 * i], u[2 * i + 1]);
            smooth += self.smoothing(i, Vector2::new(u[2 * i], u[2 * i + 1]), None);
        }
        self.w_trace * trace + self.w_control * effort + smooth + self.pulls(u, None).0
    }

    /// f(u), with ∇f into `grad[..n]` and ∇²f into `hess[..n, ..n]` (both overwritten).
    pub fn objective_derivatives(&self, u: &[F], grad: &mut [F], hess: &mut SymMatrix<F>) -> F {
        self.objective_parts::<true>(u, grad, hess)
    }

    /// f(u) with ∇f into `grad[..n]` only (the first-order solvers of the peer bench,
    /// bench/open-peer): [`Self::objective_derivatives`] without the Hessian.
    pub fn objective_gradient(&self, u: &[F], grad: &mut [F]) -> F {
        let mut unused = SymMatrix::zeros();
        self.objective_parts::<false>(u, grad, &mut unused)
    }

    /// f(u), ∇f and, when `HESS`, ∇²f into `hess` (otherwise `hess` is left as it was).
    #[inline(always)]
    fn objective_parts<const HESS: bool>(
        &self,
        u: &[F],
        grad: &mut [F],
        hess: &mut SymMatrix<F>,
    ) -> F {
        let n = self.n_vars();
        let dt = self.dt;
        let two = F::lit(2.0);
        grad[..n].fill(F::zero());
        if HESS {
            hess.clear(n);
        }
        let mut trace = F::zero();
        // Per sensing robot, for the current target: (index, ∂S/∂y_x, ∂S/∂y_y), its
        // information coefficients, then Z_a = M·∂_a S·P. Not initialised past the robots in
        // use.
        let mut firsts: Vec<(usize, [Matrix2<F>; 2]), MAX_ROBOTS> = Vec::new();
        let mut coefs: Vec<InformationCoefficients<F>, MAX_ROBOTS> = Vec::new();
        let mut zs: Vec<[Matrix2<F>; 2], MAX_ROBOTS> = Vec::new();
        let gw = self.w_trace * dt;
        let hw = self.w_trace * dt * dt;
        for t in self.targets.iter() {
            firsts.clear();
            coefs.clear();
            zs.clear();
            let mut info = t.prior_info;
            for i in 0..self.n_robots {
                if self.senses(i) {
                    let c = information_coefficients(
                        &self.sensor,
                        &(self.next_position(u, i) - t.mean),
                    );
                    info += c.s();
                    // Capacity MAX_ROBOTS: these pushes cannot fail.
                    let _ = firsts.push((i, [c.first(0), c.first(1)]));
                    let _ = coefs.push(c);
                }
            }
            let Some(p) = inverse2(&info) else { continue };
            trace += p[(0, 0)] + p[(1, 1)];
            let m = p * p;
            for ((i, d), c) in firsts.iter().zip(coefs.iter()) {
                let i = *i;
                for k in 0..2 {
                    grad[2 * i + k] -= gw * trace_product(&m, &d[k]);
                }
                if !HESS {
                    continue;
                }
                let _ = zs.push([m * d[0] * p, m * d[1] * p]);
                // Same-robot curvature of S: −tr(M ∂_k∂_l S_i).
                let dd = c.trace_second(&m);
                hess.add(2 * i, 2 * i, -hw * dd[0]);
                hess.add(2 * i + 1, 2 * i, -hw * dd[1]);
                hess.add(2 * i + 1, 2 * i + 1, -hw * dd[2]);
            }
            // Coupling: 2·tr(P D_a P D_b P) = 2·tr(Z_a D_b), Z_a = M D_a P.
            for (ai, ((i, _), z)) in firsts.iter().zip(zs.iter()).enumerate() {
                for k in 0..2 {
                    let a = 2 * i + k;
                    for (j, dj) in firsts[ai..].iter() {
                        for l in 0..2 {
                            let b = 2 * j + l;
                            if b < a {
                                continue;
                            }
                            let v = hw * two * trace_product(&z[k], &dj[l]);
                            hess.add(a, b, v);
                        }
                    }
                }
            }
        }
        let mut effort = F::zero();
        let mut smooth = F::zero();
        let w2 = self.w_control;
        for i in 0..self.n_robots {
            let (ux, uy) = (u[2 * i], u[2 * i + 1]);
            let mut h = [F::zero(); 3];
            smooth += self.smoothing(
                i,
                Vector2::new(ux, uy),
                Some((&mut grad[2 * i..2 * i + 2], &mut h)),
            );
            hess.add(2 * i, 2 * i, h[0]);
            hess.add(2 * i + 1, 2 * i, h[1]);
            hess.add(2 * i + 1, 2 * i + 1, h[2]);
            match self.control {
                ControlCost::Norm { eta } => {
                    let nrm = (ux * ux + uy * uy + eta * eta).root();
                    effort += nrm;
                    grad[2 * i] += w2 * ux / nrm;
                    grad[2 * i + 1] += w2 * uy / nrm;
                    if !HESS {
                        continue;
                    }
                    let n3 = nrm * nrm * nrm;
                    hess.add(2 * i, 2 * i, w2 * (F::one() / nrm - ux * ux / n3));
                    hess.add(2 * i + 1, 2 * i + 1, w2 * (F::one() / nrm - uy * uy / n3));
                    let c = -w2 * ux * uy / n3;
                    hess.add(2 * i + 1, 2 * i, c);
                }
                ControlCost::Squared => {
                    effort += ux * ux + uy * uy;
                    grad[2 * i] += two * w2 * ux;
                    grad[2 * i + 1] += two * w2 * uy;
                    if !HESS {
                        continue;
                    }
                    hess.add(2 * i, 2 * i, two * w2);
                    hess.add(2 * i + 1, 2 * i + 1, two * w2);
                }
            }
        }
        self.w_trace * trace + w2 * effort + smooth + self.pulls(u, Some((grad, hess))).0
    }

    /// η of the smoothed norm, or `None` for the squared norm: inside ‖u‖ < η the control
    /// cost is a smooth quadratic bowl, outside it is nearly a cone.
    pub fn cone_core(&self) -> Option<F> {
        match self.control {
            ControlCost::Norm { eta } => Some(eta),
            ControlCost::Squared => None,
        }
    }

    /// The difference between the smoothed norm's majoriser curvature `w2·I/n` and its exact
    /// Hessian `w2·(I/n − uuᵀ/n³)` for robot i: `w2·uuᵀ/n³` (zero for the squared norm).
    ///
    /// Away from u = 0 the smoothed norm is nearly a cone, with almost no curvature along u, so
    /// an exact Newton step for a robot whose optimum is at rest jumps across the tip. The
    /// solver adds this term for such a robot, which turns its step into the IRLS step of the
    /// quadratic upper bound: it cannot overshoot the tip.
    pub fn cone_tip_correction(&self, u: &[F], i: usize) -> Matrix2<F> {
        match self.control {
            ControlCost::Norm { eta } => {
                let v = Vector2::new(u[2 * i], u[2 * i + 1]);
                let n = (v.norm_squared() + eta * eta).root();
                v * v.transpose() * (self.w_control / (n * n * n))
            }
            ControlCost::Squared => Matrix2::zeros(),
        }
    }

    /// Walks every constraint once, in the documented order, at the next positions `ys`
    /// (the first `n_robots` entries): the one enumeration of eq. 11, eq. 13 and the
    /// separations, which the values, the derivatives, the count and the zone reports all go
    /// through (see [`ConstraintVisitor`]).
    #[inline(always)]
    pub fn visit_constraints<V: ConstraintVisitor<F>>(
        &self,
        ys: &[Vector2<F>; MAX_ROBOTS],
        v: &mut V,
    ) {
        self.visit_kept(ys, &Screen::NONE, v);
    }

    /// [`Self::visit_constraints`] without the constraints `screen` drops: for each of those
    /// the visitor's [`ConstraintVisitor::skip`] instead (and a zone's term is not evaluated
    /// when every constraint that shares it is dropped).
    #[inline(always)]
    pub(crate) fn visit_kept<V: ConstraintVisitor<F>>(
        &self,
        ys: &[Vector2<F>; MAX_ROBOTS],
        screen: &Screen,
        v: &mut V,
    ) {
        let mut k = 0;
        let n = self.n_robots;
        let keep = self.barrier_keep;
        let barrier = keep > F::zero();
        let n_sensing = self.sensing.len();
        let n_zones = self.n_zones();
        for i in 0..n {
            // A jammed robot's constraints are left out (module docs, "A jammed robot"); a
            // robot at a fixed command has constraints of its own that are numbers, and keeps
            // eq. 13 with a neighbour that is not fixed, a constraint on that neighbour.
            if self.jammed & (1 << i) != 0 {
                continue;
            }
            let fixed = self.fixed & (1 << i) != 0;
            let y = ys[i];
            // The sensing zones then the standoffs, through one call of the visitor's
            // `sensing` (one inlined copy of it per visitor, not two).
            for l in 0..if fixed { 0 } else { n_zones } {
                k += 1;
                if screen.drops(k - 1) {
                    v.skip();
                    continue;
                }
                let shaped;
                let (z, id) = if l < n_sensing && !barrier {
                    let id = ConstraintId::Sensing {
                        robot: index_u8(i),
                        zone: index_u8(l),
                    };
                    (&self.sensing[l], id)
                } else {
                    shaped = self.shaped_zone(i, l);
                    (&shaped.0, shaped.1)
                };
                let term = v.term(z, &y);
                v.sensing(id, i, z, &term);
            }
            // The speed and acceleration discs through one call of the visitor's `disc`.
            for d in 0..if fixed { 0 } else { self.n_discs() } {
                k += 1;
                if screen.drops(k - 1) {
                    v.skip();
                    continue;
                }
                let (id, centre, rho) = self.disc(i, d);
                v.disc(id, i, y - centre, rho);
            }
            let linked = if fixed {
                self.neighbours[i] & !self.fixed
            } else {
                self.neighbours[i]
            };
            if linked == 0 {
                continue;
            }
            for (zk, z) in self.comm.iter().enumerate() {
                // m_k(y_i) once, shared by the robot's constraint with each neighbour (with the
                // screening, only once one of them is kept).
                #[cfg(feature = "screening")]
                let mut lazy = None;
                #[cfg(not(feature = "screening"))]
                let term = v.term(z, &y);
                for j in 0..n {
                    if linked & (1 << j) == 0 {
                        continue;
                    }
                    k += 1;
                    if screen.drops(k - 1) {
                        v.skip();
                        continue;
                    }
                    #[cfg(feature = "screening")]
                    let term = &*lazy.get_or_insert_with(|| v.term(z, &y));
                    #[cfg(not(feature = "screening"))]
                    let term = &term;
                    let id = ConstraintId::Comm {
                        robot: index_u8(i),
                        zone: index_u8(zk),
                        neighbour: index_u8(j),
                    };
                    let radius = if barrier {
                        self.comm_floor(z, zk, i, j)
                    } else {
                        z.radius
                    };
                    v.comm(id, i, j, z, radius, term, y - ys[j]);
                }
            }
        }
        for a in 0..n {
            let ya = ys[a];
            for b in a + 1..n {
                // Between two robots planned at fixed commands: a number (module docs, "A jammed
                // robot").
                if self.fixed & (1 << a) != 0 && self.fixed & (1 << b) != 0 {
                    continue;
                }
                k += 1;
                if screen.drops(k - 1) {
                    v.skip();
                    continue;
                }
                let id = ConstraintId::Separation {
                    a: index_u8(a),
                    b: index_u8(b),
                };
                v.separation(id, a, b, ya - ys[b]);
            }
        }
    }

    /// Number of constraints (the length of [`Self::for_each_constraint`]'s sequence).
    pub fn n_constraints(&self) -> usize {
        struct Count(usize);
        impl<F: Real> ConstraintVisitor<F> for Count {
            type Term = ();
            fn term(&mut self, _: &RiskZone<F>, _: &Vector2<F>) {}
            fn sensing(&mut self, _: ConstraintId, _: usize, _: &RiskZone<F>, _: &()) {
                self.0 += 1;
            }
            fn comm(
                &mut self,
                _: ConstraintId,
                _: usize,
                _: usize,
                _: &RiskZone<F>,
                _: F,
                _: &(),
                _: Vector2<F>,
            ) {
                self.0 += 1;
            }
            fn disc(&mut self, _: ConstraintId, _: usize, _: Vector2<F>, _: F) {
                self.0 += 1;
            }
            fn separation(&mut self, _: ConstraintId, _: usize, _: usize, _: Vector2<F>) {
                self.0 += 1;
            }
        }
        let mut count = Count(0);
        self.visit_constraints(&self.positions, &mut count);
        count.0
    }

    /// Calls `f(id, value)` for every constraint, in the documented order.
    #[inline(always)]
    pub fn for_each_constraint(&self, u: &[F], mut f: impl FnMut(ConstraintId, F)) {
        self.for_each_constraint_value(u, &Screen::NONE, &mut |_, id, v| f(id, v));
    }

    /// Calls `f(k, id, value)` for every constraint k (its index in the documented order) that
    /// `screen` keeps. Out of line: every value pass (the merit, the central multipliers, the
    /// smallest constraint, the screening) shares one copy of the enumeration instead of one
    /// inlined copy each (flash on the MCU: docs/PERFORMANCE.md), for an indirect call per
    /// constraint.
    #[inline(never)]
    pub(crate) fn for_each_constraint_value(
        &self,
        u: &[F],
        screen: &Screen,
        f: &mut dyn FnMut(usize, ConstraintId, F),
    ) {
        let mut ys = [Vector2::zeros(); MAX_ROBOTS];
        self.fill_next_positions(u, &mut ys);
        self.visit_kept(
            &ys,
            screen,
            &mut Values {
                f,
                min_separation: self.min_separation,
                k: 0,
            },
        );
    }

    /// The smallest constraint value (+∞ when there are none, −∞ if one is not finite).
    pub fn min_constraint(&self, u: &[F]) -> F {
        self.min_kept_constraint(u, &Screen::NONE)
    }

    /// [`Self::min_constraint`] over the constraints `screen` keeps.
    pub(crate) fn min_kept_constraint(&self, u: &[F], screen: &Screen) -> F {
        let inf = F::lit(f64::INFINITY);
        let mut m = inf;
        self.for_each_constraint_value(u, screen, &mut |_, _, v| {
            m = if v.finite() { m.fmin(v) } else { -inf }
        });
        m
    }

    /// Calls `f(id, local)` for every constraint with its derivatives with respect to the
    /// involved robots' next positions, in the documented order.
    pub fn for_each_constraint_derivative(
        &self,
        u: &[F],
        mut f: impl FnMut(ConstraintId, &LocalConstraint<F>),
    ) {
        self.for_each_kept_derivative::<true>(u, &Screen::NONE, |_, id, lc| f(id, lc));
    }

    /// As [`Self::for_each_constraint_derivative`] without the Hessians (left zero): for the
    /// multiplier step, which needs ∇g only.
    pub fn for_each_constraint_gradient(
        &self,
        u: &[F],
        mut f: impl FnMut(ConstraintId, &LocalConstraint<F>),
    ) {
        self.for_each_kept_derivative::<false>(u, &Screen::NONE, |_, id, lc| f(id, lc));
    }

    /// [`Self::for_each_kept_derivative`] without Hessians, out of line: the multiplier step
    /// and the warm start's repair ([`crate::solver`]) share one copy of the enumeration (flash
    /// on the MCU), for an indirect call per constraint.
    #[inline(never)]
    pub(crate) fn for_each_kept_gradient(
        &self,
        u: &[F],
        screen: &Screen,
        f: &mut dyn FnMut(usize, ConstraintId, &LocalConstraint<F>),
    ) {
        self.for_each_kept_derivative::<false>(u, screen, f);
    }

    /// `f(k, id, local)` for every constraint k that `screen` keeps, with its gradient and,
    /// when `HESS`, its Hessian (otherwise left zero): the solver's derivative passes.
    #[inline(always)]
    pub(crate) fn for_each_kept_derivative<const HESS: bool>(
        &self,
        u: &[F],
        screen: &Screen,
        f: impl FnMut(usize, ConstraintId, &LocalConstraint<F>),
    ) {
        let mut ys = [Vector2::zeros(); MAX_ROBOTS];
        self.fill_next_positions(u, &mut ys);
        self.visit_kept(
            &ys,
            screen,
            &mut Derivatives::<F, _, HESS>::new(f, self.min_separation),
        );
    }
}

/// A user of [`Problem::visit_constraints`]: what to do at each constraint.
///
/// The constraints, with `y_i = x_i + dt·u_i` and `m(y)` the zone term of [`crate::risk`]:
/// - eq. 11, robot i, sensing zone l: `m_l(y_i) − r_l ≥ 0` ([`Self::sensing`]);
/// - eq. 13, robot i, comm zone k, neighbour j: `m_k(y_i) − δ₂·‖y_i − y_j‖ ≥ 0`
///   ([`Self::comm`], with `w = y_i − y_j`);
/// - the standoff, robot i, target j: eq. 11's form on the target's estimate, through
///   [`Self::sensing`] with a [`ConstraintId::Standoff`] id;
/// - the norm speed and the acceleration bounds, robot i: `1 − ρ·‖w‖² ≥ 0` with `w = y_i − c`
///   ([`Self::disc`]);
/// - separation, robots a < b: `‖y_a − y_b‖² − d_min² ≥ 0` ([`Self::separation`], with
///   `w = y_a − y_b`).
pub trait ConstraintVisitor<F: Real> {
    /// A zone's term at a robot's next position, as this visitor needs it (the value, or the
    /// value with its derivatives), evaluated once per robot and zone.
    type Term;
    /// Evaluates `zone`'s term at `y`.
    fn term(&mut self, zone: &RiskZone<F>, y: &Vector2<F>) -> Self::Term;
    /// Eq. 11 for `robot` and `zone`, whose term at the robot's next position is `term`.
    fn sensing(&mut self, id: ConstraintId, robot: usize, zone: &RiskZone<F>, term: &Self::Term);
    /// Eq. 13 for `robot`, `zone` and `neighbour`, `m(y_robot) − δ₂·‖w‖ − radius ≥ 0` with
    /// `w = y_robot − y_neighbour`; `radius` is the zone's (0), or the barrier form's floor.
    #[allow(clippy::too_many_arguments)]
    fn comm(
        &mut self,
        id: ConstraintId,
        robot: usize,
        neighbour: usize,
        zone: &RiskZone<F>,
        radius: F,
        term: &Self::Term,
        w: Vector2<F>,
    );
    /// A disc bound on `robot`'s next position, `1 − ρ·‖w‖² ≥ 0`, `w = y_robot − c`.
    fn disc(&mut self, id: ConstraintId, robot: usize, w: Vector2<F>, rho: F);
    /// The separation of robots `a < b`; `w = y_a − y_b`.
    fn separation(&mut self, id: ConstraintId, a: usize, b: usize, w: Vector2<F>);
    /// A constraint that a [`Screen`] drops, in its place in the order (by default nothing).
    #[inline(always)]
    fn skip(&mut self) {}
}

/// ‖w‖ guarded so that coincident robots stay finite: √(‖w‖² + γ).
#[inline(always)]
pub fn guarded_distance<F: Real>(w: &Vector2<F>) -> F {
    (w.norm_squared() + F::lit(crate::risk::CENTRE_GUARD)).root()
}

/// The constraint values, with each constraint's index in the order.
struct Values<F, G> {
    f: G,
    min_separation: F,
    k: usize,
}

impl<F: Real, G: FnMut(usize, ConstraintId, F)> Values<F, G> {
    #[inline(always)]
    fn put(&mut self, id: ConstraintId, value: F) {
        (self.f)(self.k, id, value);
        self.k += 1;
    }
}

impl<F: Real, G: FnMut(usize, ConstraintId, F)> ConstraintVisitor<F> for Values<F, G> {
    type Term = F;
    #[inline(always)]
    fn term(&mut self, zone: &RiskZone<F>, y: &Vector2<F>) -> F {
        zone.term(y)
    }
    #[inline(always)]
    fn sensing(&mut self, id: ConstraintId, _: usize, zone: &RiskZone<F>, m: &F) {
        self.put(id, *m - zone.radius);
    }
    #[inline(always)]
    fn comm(
        &mut self,
        id: ConstraintId,
        _: usize,
        _: usize,
        z: &RiskZone<F>,
        radius: F,
        m: &F,
        w: Vector2<F>,
    ) {
        self.put(id, *m - z.delta * guarded_distance(&w) - radius);
    }
    #[inline(always)]
    fn disc(&mut self, id: ConstraintId, _: usize, w: Vector2<F>, rho: F) {
        self.put(id, F::one() - rho * w.norm_squared());
    }
    #[inline(always)]
    fn separation(&mut self, id: ConstraintId, _: usize, _: usize, w: Vector2<F>) {
        let d2 = self.min_separation * self.min_separation;
        self.put(id, w.norm_squared() - d2);
    }
    #[inline(always)]
    fn skip(&mut self) {
        self.k += 1;
    }
}

/// Each constraint's value and derivatives with respect to the involved robots' next
/// positions (with the Hessians when `HESS`).
struct Derivatives<F: Real, G, const HESS: bool> {
    f: G,
    min_separation: F,
    /// The next constraint's index in the order.
    k: usize,
    /// Without Hessians, one constraint record reused (its Hessian stays zero), instead of a
    /// new one with a zeroed 4×4 Hessian per constraint.
    grad_only: LocalConstraint<F>,
}

impl<F: Real, G, const HESS: bool> Derivatives<F, G, HESS> {
    fn new(f: G, min_separation: F) -> Self {
        let zero = F::zero();
        Self {
            f,
            min_separation,
            k: 0,
            grad_only: LocalConstraint {
                value: zero,
                robots: [0, 0],
                n_robots: 1,
                grad: [zero; 4],
                hess: [[zero; 4]; 4],
            },
        }
    }
}

impl<F: Real, G: FnMut(usize, ConstraintId, &LocalConstraint<F>), const HESS: bool>
    Derivatives<F, G, HESS>
{
    /// Hands on a constraint without its Hessian, in the one reused record.
    #[inline(always)]
    fn gradient_only(
        &mut self,
        id: ConstraintId,
        value: F,
        robots: [usize; 2],
        n_robots: usize,
        grad: [F; 4],
    ) {
        let g = &mut self.grad_only;
        g.value = value;
        g.robots = robots;
        g.n_robots = n_robots;
        g.grad = grad;
        (self.f)(self.k, id, g);
        self.k += 1;
    }

    /// Hands on a constraint with its Hessian.
    #[inline(always)]
    fn put(&mut self, id: ConstraintId, local: &LocalConstraint<F>) {
        (self.f)(self.k, id, local);
        self.k += 1;
    }
}

impl<F: Real, G: FnMut(usize, ConstraintId, &LocalConstraint<F>), const HESS: bool>
    ConstraintVisitor<F> for Derivatives<F, G, HESS>
{
    /// m, ∇m and ∇²m (zero without HESS) with respect to y.
    type Term = (F, Vector2<F>, Matrix2<F>);

    #[inline(always)]
    fn term(&mut self, z: &RiskZone<F>, y: &Vector2<F>) -> Self::Term {
        if HESS {
            z.term_derivatives(y)
        } else {
            let (m, g) = z.term_gradient(y);
            (m, g, Matrix2::zeros())
        }
    }

    #[inline(always)]
    fn sensing(&mut self, id: ConstraintId, i: usize, z: &RiskZone<F>, t: &Self::Term) {
        let zero = F::zero();
        let (m, g, h) = *t;
        if HESS {
            let local = LocalConstraint {
                value: m - z.radius,
                robots: [i, i],
                n_robots: 1,
                grad: [g.x, g.y, zero, zero],
                hess: [
                    [h[(0, 0)], h[(0, 1)], zero, zero],
                    [h[(1, 0)], h[(1, 1)], zero, zero],
                    [zero; 4],
                    [zero; 4],
                ],
            };
            self.put(id, &local);
        } else {
            self.gradient_only(id, m - z.radius, [i, i], 1, [g.x, g.y, zero, zero]);
        }
    }

    #[inline(always)]
    fn comm(
        &mut self,
        id: ConstraintId,
        i: usize,
        j: usize,
        z: &RiskZone<F>,
        radius: F,
        t: &Self::Term,
        w: Vector2<F>,
    ) {
        let zero = F::zero();
        let (m, g, h) = *t;
        // −δ·‖w‖, w = y_i − y_j (guarded so coincident robots stay finite).
        let c = guarded_distance(&w);
        let gw = w / c;
        let d = z.delta;
        // radius is 0, or the barrier form's floor (Problem::comm_floor).
        let value = m - d * c - radius;
        let grad = [g.x - d * gw.x, g.y - d * gw.y, d * gw.x, d * gw.y];
        if !HESS {
            self.gradient_only(id, value, [i, j], 2, grad);
            return;
        }
        let mut local = LocalConstraint {
            value,
            robots: [i, j],
            n_robots: 2,
            grad,
            hess: [[zero; 4]; 4],
        };
        // ∇²‖w‖ = (I − wwᵀ/‖w‖²)/‖w‖, entering with −δ for y_i, y_i and y_j, y_j, +δ across.
        let hw = (Matrix2::identity() - w * w.transpose() / (c * c)) / c;
        for r in 0..2 {
            for s in 0..2 {
                let q = d * hw[(r, s)];
                local.hess[r][s] = h[(r, s)] - q;
                local.hess[r][s + 2] = q;
                local.hess[r + 2][s] = q;
                local.hess[r + 2][s + 2] = -q;
            }
        }
        self.put(id, &local);
    }

    #[inline(always)]
    fn disc(&mut self, id: ConstraintId, i: usize, w: Vector2<F>, rho: F) {
        let zero = F::zero();
        let k = F::lit(-2.0) * rho;
        let value = F::one() - rho * w.norm_squared();
        let grad = [k * w.x, k * w.y, zero, zero];
        if !HESS {
            self.gradient_only(id, value, [i, i], 1, grad);
            return;
        }
        let local = LocalConstraint {
            value,
            robots: [i, i],
            n_robots: 1,
            grad,
            hess: [
                [k, zero, zero, zero],
                [zero, k, zero, zero],
                [zero; 4],
                [zero; 4],
            ],
        };
        self.put(id, &local);
    }

    #[inline(always)]
    fn separation(&mut self, id: ConstraintId, a: usize, b: usize, w: Vector2<F>) {
        let zero = F::zero();
        let two = F::lit(2.0);
        let d2 = self.min_separation * self.min_separation;
        let value = w.norm_squared() - d2;
        let grad = [two * w.x, two * w.y, -two * w.x, -two * w.y];
        if !HESS {
            self.gradient_only(id, value, [a, b], 2, grad);
            return;
        }
        let mut local = LocalConstraint {
            value,
            robots: [a, b],
            n_robots: 2,
            grad,
            hess: [[zero; 4]; 4],
        };
        for r in 0..2 {
            local.hess[r][r] = two;
            local.hess[r + 2][r + 2] = two;
            local.hess[r][r + 2] = -two;
            local.hess[r + 2][r] = -two;
        }
        self.put(id, &local);
    }

    #[inline(always)]
    fn skip(&mut self) {
        self.k += 1;
    }
}
