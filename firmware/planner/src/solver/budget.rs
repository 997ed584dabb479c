//! The work budget of a solve: a deterministic count of the solver's work, so that a tick
//! ends within its period whatever the Config and the inputs.
//!
//! # The unit
//! One **work unit** is one constraint row evaluated by value (a zone, standoff, speed,
//! acceleration, separation or workspace term of [`Problem`]), or one robot–target trace term of
//! the objective, or one box term. The solver charges its three kinds of work in it, from the
//! problem's size alone (never from wall time, so the count is the same on every machine and in
//! f32 and f64):
//!
//! - a **value pass** (φ_μ of a trial point, the smallest constraint of a start, the central
//!   multipliers) costs [`value_pass`] = constraints + robots × targets + variables + 1, plus,
//!   under an acceleration bound (the shaped constraints of `crate::problem`), one unit per
//!   braking-aware standoff and a third of a unit per eq. 13 constraint in the barrier form
//!   ([`shaped_extra`]);
//! - a **derivative pass** (`assemble`: every constraint's gradient and Hessian, the
//!   objective's, the condensed Newton matrix) costs [`DERIVATIVE_WEIGHT`] value passes;
//! - a **factorisation** attempt of the n × n Newton matrix (and its solve) costs
//!   [`factorisation`] = ⌈n³ / 6⌉ multiply-adds at [`MULADDS_PER_UNIT`] per unit, plus n;
//! - the **constraint screening** of a solve ([`crate::screening`], when the settings ask for
//!   it) costs [`screening`] = a value pass plus one unit per constraint (each one's lower
//!   bound over the reachable set). It is paid before the start, when it fits (at any budget
//!   of at least [`WorkBudget::MIN_UNITS`] it does: it is below two value passes); a solve
//!   that cannot pay for it screens nothing, which changes no answer (the screening is safe).
//!   The passes after it are charged as if no constraint were dropped: what the screening
//!   saves is margin under the budget, not units.
//!
//! Before each pass or factorisation the solver checks that it still fits the budget (less
//! what returning the answer costs, which is reserved); when it does not, the solve stops with
//! [`Status::BudgetExhausted`](super::Status::BudgetExhausted) and the best feasible iterate.
//! So the units used never exceed the budget, except that the start (at most four value passes
//! to blend the warm start toward rest) is always paid: a budget of at least
//! [`WorkBudget::MIN_UNITS`] covers it, and the screening, at full capacity. (The check of phase 1's last point
//! was paid unconditionally too, which let a solve stopped in phase 1 end one value pass over
//! its budget: seen on the flyable full-capacity ticks of `qemu_budget.rs`.)
//!
//! # From units to instructions
//! [`INSTRUCTIONS_PER_UNIT`] is the measured worst ratio of Cortex-M4F instructions to units of
//! whole ticks under QEMU (docs/PERFORMANCE.md, "The work budget"), so a tick whose solve is
//! given `B` units took at most `B ×` [`INSTRUCTIONS_PER_UNIT`] instructions in every
//! measured full-capacity tick at the 100 ms budget. [`WorkBudget::for_tick`] turns a tick period and a board's instruction rate into
//! units: [`SOLVE_SHARE`] of the period's instructions, the rest left to the EKF, the wire and
//! the margin.
#![allow(
    clippy::cast_possible_truncation,
    reason = "counts below the capacities (at most 1 466 a pass, 33 variables) fit u32; a budget \
              in f32 saturates on purpose (`as`)"
)]

use crate::capacity::{MAX_COMM_ZONES, MAX_CONSTRAINTS, MAX_ROBOTS, MAX_TARGETS, MAX_VARS_PHASE1};
use crate::problem::Problem;
use crate::Real;

/// A derivative pass costs this many value passes: the gradient and the 2×2 (4×4 for a pair)
/// Hessian of each term, and its rank-one update of the Newton matrix, on top of its value.
pub const DERIVATIVE_WEIGHT: u32 = 4;
/// Cholesky multiply-adds per work unit: one unit (a zone term's value: a 2×2 quadratic form,
/// a square root, erf⁻¹ kept per Config) is worth about as many instructions as this many
/// multiply-add steps of the factorisation's inner loop (two loads, one fused multiply-add).
pub const MULADDS_PER_UNIT: u32 = 32;
/// The measured worst Cortex-M4F instructions per work unit of a tick (the whole tick's
/// SysTick cost × 40, its EKF update and problem set-up included, over the solver's units),
/// under QEMU `mps2-an386` with `-icount shift=0`, over the full-capacity ticks of
/// `firmware/qemu/tests/qemu_budget.rs` (cold and warm, at the 100 ms tick's budget), under
/// the paper's limits (156.1) and the flyable ones (168.0, with `shaped_extra`), rounded
/// up; the test fails above it. (It was 160 from the paper's limits alone, which the flyable
/// limits' ticks broke at 191.8 to 227 before their standoffs were built once per tick and
/// counted.) A tick also spends about 1.3·10⁶ instructions outside its solve at full
/// capacity, so at budgets much smaller than the 100 ms tick's the ratio of the whole tick is
/// higher. docs/PERFORMANCE.md, "The work budget", has the measurement.
pub const INSTRUCTIONS_PER_UNIT: u32 = 170;
/// The instruction rate the planner's tick budget assumes unless told otherwise
/// ([`crate::tick::Planner::set_instruction_rate`]): the reference Cortex-M4F at 168 MHz,
/// at one instruction per cycle (the M4F issues at most one). The host planner (`host
/// planner`, `host sil`) uses it too, so that it gives the answers a reference board would; the
/// QEMU image too (its emulated clock is the instruction count, not a board's speed).
pub const REFERENCE_INSTRUCTIONS_PER_S: u32 = 168_000_000;
/// The share of a tick period the solver may use: the rest is the EKF, the conversion of the
/// wire input, the UART and a margin for the instructions-per-unit spread.
pub const SOLVE_SHARE: f32 = 0.5;

/// The eq. 13 constraints at full capacity: every robot, every comm zone, every other robot.
const FULL_COMM_ROWS: usize = MAX_ROBOTS * (MAX_ROBOTS - 1) * MAX_COMM_ZONES;

/// A value pass at full capacity, the shaped constraints' extra units included.
const FULL_VALUE_PASS: u32 = (MAX_CONSTRAINTS
    + MAX_ROBOTS * MAX_TARGETS
    + MAX_VARS_PHASE1
    + 1
    + MAX_ROBOTS * MAX_TARGETS
    + FULL_COMM_ROWS.div_ceil(3)) as u32;

/// The units of one value pass over `p`, which has `m` constraints: its constraints, its
/// robot–target trace terms, its box terms, one for the pass itself, and [`shaped_extra`].
pub fn value_pass<F: Real>(p: &Problem<F>, m: usize) -> u32 {
    // All are below the capacities (≤ 1 304 + 128 + 33 + 128 + 320), so the sum cannot
    // overflow.
    (m + p.n_robots * p.targets.len() + p.n_vars() + 1 + shaped_extra(p, m)) as u32
}

/// The extra units of the shaped constraints in a value pass over `p`, which has `m`
/// constraints (`crate::problem`, "The barrier form", "The braking-aware standoff"): under an
/// acceleration bound, each standoff builds its zone at every evaluation (its centre, the
/// stopping term's direction and a square root, then the stopping term inside the zone term),
/// about one plain row's work more, and each eq. 13 constraint builds its barrier floor (a
/// copy of the zone and the neighbour's distance), about a third of one. Measured under QEMU
/// at full capacity (`qemu_budget.rs`): without these, the flyable limits' ticks took 191.8
/// instructions per unit against the paper's 150.9 (docs/PERFORMANCE.md, "Standoffs built once
/// per tick"). 0 without an acceleration bound. The eq. 13 constraints are counted as what m
/// leaves after the other rows of every robot (a jammed robot's rows, which are not
/// evaluated, are counted as standoffs and left out of the rest: a few units either way).
pub fn shaped_extra<F: Real>(p: &Problem<F>, m: usize) -> usize {
    if p.accel_inv_r2.is_none() {
        return 0;
    }
    let n = p.n_robots;
    let standoffs = if p.standoff.is_some() {
        n * p.targets.len()
    } else {
        0
    };
    // The eq. 13 constraints are what the rest of the order leaves of m.
    let others = n * (p.sensing.len() + p.n_discs()) + standoffs + n * n.saturating_sub(1) / 2;
    standoffs + m.saturating_sub(others).div_ceil(3)
}

/// The units of the constraint screening of a solve over `p`, which has `m` constraints
/// ([`crate::screening::Screen::set`]): one value pass at the reachable balls' centres
/// ([`value_pass`]) and one unit per constraint for its lower bound (a zone's distance to the
/// ball's centre, a square root and a division; a standoff's stopping term at two points; a
/// disc's or separation's few products), as a row's value costs one.
pub fn screening<F: Real>(p: &Problem<F>, m: usize) -> u32 {
    // ≤ 1 914 + 1 304: no overflow.
    value_pass(p, m) + m as u32
}

/// The units of one factorisation attempt of an `n` × `n` Newton matrix and its solve.
pub const fn factorisation(n: usize) -> u32 {
    let n = n as u32;
    (n * n * n).div_ceil(6 * MULADDS_PER_UNIT) + n
}

/// A solve's work budget in work units (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WorkBudget {
    /// The units the solve may use.
    pub units: u32,
}

impl WorkBudget {
    /// No limit (the iteration cap alone bounds the work): `host solve` and the tests that
    /// study convergence.
    pub const UNLIMITED: WorkBudget = WorkBudget { units: u32::MAX };

    /// The smallest budget [`WorkBudget::for_tick`] gives, so that every tick gets at least
    /// one Newton step at full capacity (`MAX_CONSTRAINTS` = 1 304 constraints, 16 × 8 trace
    /// terms, 33 variables with phase 1's slack, 128 standoffs and 960 eq. 13 constraints'
    /// extra units: 1 914 units a value pass; 30 677 units in all): the screening (a value
    /// pass and 1 304 bounds), the start's forced value passes (four blends, the check of
    /// phase 1's point), the reserve for the answer (one), a loop's start (φ_μ and the central
    /// multipliers: two), one iteration (a derivative pass, three factorisations, two trial
    /// points). (27 459 before the screening was charged.)
    pub const MIN_UNITS: u32 = FULL_VALUE_PASS * (1 + 4 + 1 + 1 + 2 + DERIVATIVE_WEIGHT + 2)
        + MAX_CONSTRAINTS as u32
        + 3 * factorisation(MAX_VARS_PHASE1);

    /// The budget of a tick of `dt_s` seconds on a board that executes `instructions_per_s`
    /// instructions per second: [`SOLVE_SHARE`] of the period's instructions, over
    /// [`INSTRUCTIONS_PER_UNIT`], at least [`WorkBudget::MIN_UNITS`]. Computed in f32 from the
    /// Config's dt (an f32 on the wire), so f32 and f64 planners get the same budget.
    pub fn for_tick(dt_s: f32, instructions_per_s: u32) -> WorkBudget {
        let per_unit = INSTRUCTIONS_PER_UNIT as f32;
        let units = dt_s * SOLVE_SHARE * (instructions_per_s as f32 / per_unit);
        // `as` saturates (and maps NaN to 0); validation keeps dt finite and positive anyway.
        let units = if units.is_finite() { units as u32 } else { 0 };
        WorkBudget {
            units: units.max(Self::MIN_UNITS),
        }
    }
}

impl Default for WorkBudget {
    fn default() -> Self {
        Self::UNLIMITED
    }
}

/// The units used so far in one solve, against its limit.
#[derive(Clone, Copy, Debug)]
pub(super) struct Meter {
    used: u32,
    /// A charge did not fit: the solve stops with `BudgetExhausted`.
    pub exhausted: bool,
    /// The budget less the reserve for returning the answer.
    limit: u32,
}

impl Meter {
    /// A meter for a solve of `budget`, reserving `reserve` units for the answer.
    pub fn new(budget: WorkBudget, reserve: u32) -> Self {
        Self {
            used: 0,
            exhausted: false,
            limit: budget.units.saturating_sub(reserve),
        }
    }

    /// Charges `units` if they fit the limit; `false` (nothing charged, and the meter marked
    /// exhausted) if they do not. Out of line: a call per pass costs nothing next to the pass,
    /// and one copy saves flash on the MCU.
    #[inline(never)]
    pub fn try_charge(&mut self, units: u32) -> bool {
        match self.used.checked_add(units) {
            Some(u) if u <= self.limit => {
                self.used = u;
                true
            }
            _ => {
                self.exhausted = true;
                false
            }
        }
    }

    /// Charges `units` of optional work (the screening) if they fit the limit, and says
    /// whether they did; unlike [`Self::try_charge`], work that does not fit leaves the meter
    /// as it was (not exhausted): the solve goes on without it.
    pub fn try_charge_optional(&mut self, units: u32) -> bool {
        match self.used.checked_add(units) {
            Some(u) if u <= self.limit => {
                self.used = u;
                true
            }
            _ => false,
        }
    }

    /// Charges `units` that must be paid whatever the budget (the start, the answer).
    #[inline]
    pub fn charge(&mut self, units: u32) {
        self.used = self.used.saturating_add(units);
    }

    /// The units used so far.
    pub fn used(&self) -> u32 {
        self.used
    }
}

/// The units of one solve's three kinds of work.
#[derive(Clone, Copy, Debug)]
pub(super) struct Costs {
    /// A value pass ([`value_pass`]).
    pub value: u32,
    /// A derivative pass ([`DERIVATIVE_WEIGHT`] value passes).
    pub derivatives: u32,
    /// A factorisation attempt of phase 1's size (n + 1: the larger phase).
    pub factorisation: u32,
    /// The constraint screening ([`screening`]).
    pub screening: u32,
}

impl Costs {
    /// Nothing (before the first solve).
    pub const ZERO: Costs = Costs {
        value: 0,
        derivatives: 0,
        factorisation: 0,
        screening: 0,
    };

    /// The costs of solving `p`, which has `m` constraints.
    pub fn of<F: Real>(p: &Problem<F>, m: usize) -> Costs {
        let value = value_pass(p, m);
        Costs {
            value,
            derivatives: DERIVATIVE_WEIGHT * value,
            factorisation: factorisation(p.n_vars() + 1),
            screening: screening(p, m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_budget_is_half_the_period_at_the_rate_and_never_below_the_floor() {
        // 0.1 s × ½ × 168·10⁶ / 170 = 49 411.8.
        let b = WorkBudget::for_tick(0.1, REFERENCE_INSTRUCTIONS_PER_S);
        assert_eq!(b.units, 49_411);
        assert_eq!(WorkBudget::MIN_UNITS, 30_677);
        // A slow board, a tiny or a non-finite period: the floor.
        assert_eq!(WorkBudget::for_tick(0.1, 1).units, WorkBudget::MIN_UNITS);
        assert_eq!(
            WorkBudget::for_tick(f32::NAN, u32::MAX).units,
            WorkBudget::MIN_UNITS
        );
        // The longest tick on the fastest rate saturates, without wrapping.
        // 1 s × ½ × 4.29·10⁹ / 170 = 12.6·10⁶.
        assert!(WorkBudget::for_tick(1.0, u32::MAX).units > 12_000_000);
    }

    #[test]
    fn the_meter_refuses_what_does_not_fit_and_reserves_the_answer() {
        let mut m = Meter::new(WorkBudget { units: 100 }, 30);
        assert!(m.try_charge(60));
        assert!(!m.try_charge(11), "60 + 11 > 100 − 30");
        assert!(m.exhausted);
        assert_eq!(m.used(), 60);
        assert!(m.try_charge(10));
        m.charge(30);
        assert_eq!(m.used(), 100);
        // Optional work that does not fit is left out without exhausting the meter.
        let mut m = Meter::new(WorkBudget { units: 100 }, 30);
        assert!(!m.try_charge_optional(71));
        assert!(!m.exhausted);
        assert_eq!(m.used(), 0);
        assert!(m.try_charge_optional(70));
        assert_eq!(m.used(), 70);
        assert!(!m.try_charge(1) && m.exhausted);
        let mut unlimited = Meter::new(WorkBudget::UNLIMITED, 30);
        assert!(unlimited.try_charge(u32::MAX - 30));
        assert!(!unlimited.try_charge(1));
    }

    #[test]
    fn a_factorisation_costs_its_multiply_adds() {
        // 33³/6 = 5 989.5 multiply-adds at 32 a unit: 188 units, plus 33.
        assert_eq!(factorisation(33), 221);
        assert_eq!(factorisation(0), 0);
    }
}
