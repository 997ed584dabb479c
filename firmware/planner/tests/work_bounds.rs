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
