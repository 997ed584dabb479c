//! Deterministic work counts per tick, per benchmark size: Newton iterations in the
//! closed-loop benchmark runs (warm-started ticks) and on random instances of each size
//! (cold starts). The solver's work is bounded by its iteration cap; these tests pin how far
//! the worst case sits from the median.

use planner::solver::{Settings, Solver};
use planner::tick::Planner;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vigil_test_support::instances::{random_instance, Size as InstanceSize};
use vigil_test_support::scenario::{record, SIZES};

fn median_and_max(mut v: Vec<u16>) -> (u16, u16) {
    v.sort_unstable();
    (v[v.len() / 2], v[v.len() - 1])
}

#[test]
fn closed_loop_worst_tick_is_within_5x_the_median() {
    for size in SIZES {
        let (cfg, inputs) = record(size, 1, 200);
        let mut planner = Planner::new(cfg).unwrap();
        let its: Vec<u16> = inputs
            .iter()
            .map(|i| planner.tick(i).unwrap().iterations)
            .collect();
        let (p50, max) = median_and_max(its);
        println!("{size} closed loop: iterations p50 {p50} max {max}");
        assert!(
            max <= 5 * p50.max(1),
            "{size}: worst {max} > 5 × median {p50}"
        );
    }
}

#[test]
fn random_instances_worst_case_is_within_5x_the_median() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut solver = Solver::<f64>::new();
    for size in SIZES {
        let s = InstanceSize {
            robots: size.0,
            targets: size.1,
            sensing: size.2,
            comm: size.3,
        };
        let its: Vec<u16> = (0..200)
            .map(|_| {
                let inst = random_instance(&mut rng, s);
                let p = &inst.problem;
                solver
                    .solve(p, &vec![0.0; p.n_vars()], &Settings::default())
                    .unwrap()
                    .iterations
            })
            .collect();
        let (p50, max) = median_and_max(its);
        println!("{size} random: iterations p50 {p50} max {max}");
        assert!(
            max <= 5 * p50.max(1),
            "{size}: worst {max} > 5 × median {p50}"
        );
    }
}

/// The work budget on full-capacity cold problems (16 robots, 8 targets, 4 + 4 zones), in f64
/// and in f32: at every budget from the smallest a tick gets up to the reference board's
/// 100 ms tick, the units used never exceed the budget (a count, not a time); a stopped solve
/// returns finite commands inside the box that are strictly feasible (these instances start
/// feasible, so every iterate is) and no worse than the first iterate, which is what a solve
/// with no budget for any step returns.
#[test]
fn full_capacity_cold_solves_keep_to_their_work_budget() {
    use planner::solver::{Solution, Status, WorkBudget, REFERENCE_INSTRUCTIONS_PER_S};
    use planner::Real;

    fn check<F: Real>(
        p: &planner::problem::Problem<F>,
        budgets: &[u32],
        stopped: &mut u32,
        improved: &mut u32,
    ) {
        let mut solver = Solver::<F>::new();
        let zero = vec![F::zero(); p.n_vars()];
        let solve = |solver: &mut Solver<F>, units: u32| -> Solution<F> {
            let settings = Settings {
                work_budget: WorkBudget { units },
                ..Settings::default()
            };
            solver.solve(p, &zero, &settings).unwrap()
        };
        let first = solve(&mut solver, 0);
        assert_eq!(first.status, Status::BudgetExhausted);
        assert_eq!(first.iterations, 0);
        assert!(
            first.min_constraint > F::zero(),
            "these instances start feasible"
        );
        for &units in budgets {
            let sol = solve(&mut solver, units);
            assert!(sol.work <= units, "{} units used of {units}", sol.work);
            let u = &sol.commands[..p.n_vars()];
            for (k, v) in u.iter().enumerate() {
                assert!(
                    v.finite() && *v >= p.lower[k] && *v <= p.upper[k],
                    "command {k}"
                );
            }
            if sol.status == Status::BudgetExhausted {
                *stopped += 1;
                assert!(
                    sol.min_constraint > F::zero(),
                    "a stopped solve's answer is feasible"
                );
                assert!(
                    sol.objective <= first.objective,
                    "{:?} worse than the first iterate {:?}",
                    sol.objective,
                    first.objective
                );
                if sol.objective < first.objective {
                    *improved += 1;
                }
            }
        }
    }

    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let size = InstanceSize {
        robots: 16,
        targets: 8,
        sensing: 4,
        comm: 4,
    };
    let tick = WorkBudget::for_tick(0.1, REFERENCE_INSTRUCTIONS_PER_S).units;
    let min = WorkBudget::MIN_UNITS;
    let budgets = [min, min + min / 2, 2 * min, 3 * min, tick];
    let (mut stopped, mut improved) = (0, 0);
    for _ in 0..12 {
        let inst = random_instance(&mut rng, size);
        check::<f64>(&inst.problem, &budgets, &mut stopped, &mut improved);
        check::<f32>(&inst.problem_f32(), &budgets, &mut stopped, &mut improved);
    }
    println!("full capacity: {stopped} solves stopped by the budget, {improved} below the start");
    // Not vacuous: the small budgets stop solves, and the stopped answers moved. (16 of the
    // 120 solves stop since MIN_UNITS counts the shaped rows' extra units, 27 459; 33 did at
    // 21 187.)
    assert!(stopped >= 12, "{stopped}");
    assert!(improved >= stopped / 2, "{improved} of {stopped}");
}
