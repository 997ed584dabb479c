//! An infeasible tick: the least violation, refined robot by robot.
//!
//! When no command satisfies every constraint, the solver's phase 1 ends `Infeasible` at the
//! least-violation command u₁ of `min s + ρ/2·‖u − u₀‖²  s.t. g_k(u) + s ≥ 0` (solver module
//! docs). Its single slack makes u₁ the least *largest* violation s*, so every other
//! constraint is only held to g_k ≥ −s*: a robot whose own violation is smaller, or none, is
//! free to drift across its constraints by up to s*, and its command is whatever the proximal
//! term leaves it (its old one). Seen on two-jammers, seed 165: robot 0 inside a sensing disc
//! made every tick infeasible, and robot 2, whose own constraints could be met, kept its old
//! velocity for four ticks until its link was jammed (its jam probability 0.0095 → 0.026
//! against a bound of 0.01).
//!
//! [`refine`] makes it a lexicographic least violation, by rounds:
//! 1. the robots of the worst constraints at the current answer (g_k within 10⁻⁴ of the
//!    smallest, [`Problem::robots_below`]) keep their commands ([`Problem::fix_robots`]);
//!    their own constraints, and those between two fixed robots, are numbers and leave the
//!    problem, while a constraint between a fixed and a free robot stays, as a constraint on
//!    the free one;
//! 2. the free robots are solved again from there ([`Kernel::solve_warm`]): phase 1 if some
//!    of their constraints still cannot all be met (its answer is kept if its worst
//!    constraint is no worse than the last answer's, and the rounds go on), else phase 2, eq.
//!    14 with all their constraints, strictly feasible, which ends the rounds.
//!
//! Each round fixes at least one more robot, so there are at most M − 1; each is tried only
//! with at least [`WorkBudget::MIN_UNITS`] of the solve's work budget left, and gets what is
//! left. The worst violation is never larger than u₁'s, and a robot never fixed keeps every
//! constraint of its own when the last round ends in phase 2. The status stays `Infeasible`:
//! eq. 14 has no feasible point.

use crate::kernel::Kernel;
use crate::problem::Problem;
use crate::solver::{Settings, Solution, Solver, Status, WorkBudget};

/// The robots of the constraints within this of the smallest are fixed in a round (the
/// solver's interior margin: a start is strictly feasible above it).
const WORST_BAND: f64 = 1e-4;

/// The least violation `sol` (an `Infeasible` answer to `problem`), refined by rounds (module
/// docs) within `settings`' work budget. `problem` is left with the fixed robots of the last
/// round ([`Problem::fixed`]). The answer's status is `Infeasible`, its work and iterations
/// those of every round; its `min_constraint` that of the last problem solved.
#[inline(never)]
pub fn refine<F: Kernel>(
    solver: &mut Solver<F>,
    problem: &mut Problem<F>,
    sol: Solution<F>,
    settings: &Settings<F>,
) -> Solution<F> {
    let n = problem.n_robots;
    let nv = problem.n_vars();
    let all = (1u32 << n) - 1;
    let band = F::lit(WORST_BAND);
    let mut best = sol;
    let (mut work, mut iterations) = (sol.work, sol.iterations);
    loop {
        let u = &best.commands[..nv];
        let worst = problem.robots_below(u, best.min_constraint + band) & all;
        let rest = settings.work_budget.units.saturating_sub(work);
        if worst & !problem.fixed == 0
            || (problem.fixed | worst) == all
            || rest < WorkBudget::MIN_UNITS
        {
            break;
        }
        problem.fix_robots(worst, u);
        let round = Settings {
            work_budget: WorkBudget { units: rest },
            ..*settings
        };
        let Ok(re) = F::solve_warm(solver, problem, u, &round) else {
            break;
        };
        work = work.saturating_add(re.work);
        iterations = iterations.saturating_add(re.iterations);
        if re.min_constraint > F::zero() {
            best = re;
            break;
        }
        if re.status != Status::Infeasible || !(re.min_constraint >= best.min_constraint) {
            break;
        }
        best = re;
    }
    Solution {
        status: Status::Infeasible,
        iterations,
        work,
        ..best
    }
}
