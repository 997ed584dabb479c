mod common;
use common::{random_instance, random_size};
use planner::solver::{Settings, Solver, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
#[ignore]
fn stats() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut solver = Solver::<f64>::new();
    let mut counts = std::collections::HashMap::new();
    let mut iters = Vec::new();
    let only: Option<usize> = std::env::var("CASE").ok().map(|s| s.parse().unwrap());
    for case in 0..1000 {
        let size = random_size(&mut rng);
        let inst = random_instance(&mut rng, size);
        let p = &inst.problem;
        let n = p.n_vars();
        let warm: Vec<f64> = (0..n)
            .map(|k| rng.random_range(p.lower[k]..=p.upper[k]))
            .collect();
        if only.is_some_and(|c| c != case) {
            continue;
        }
        let sol = solver.solve(p, &warm, &Settings::default()).unwrap();
        *counts.entry(sol.status).or_insert(0) += 1;
        iters.push(sol.iterations);
        if sol.status != Status::Solved && only.is_none() {
            println!(
                "case {case} {size:?} {:?} kkt {:e}",
                sol.status, sol.kkt_residual
            );
        }
    }
    iters.sort();
    let l = iters.len();
    println!(
        "{counts:?} p50 {} p90 {} p99 {} max {}",
        iters[l / 2],
        iters[l * 9 / 10],
        iters[l * 99 / 100],
        iters[l - 1]
    );
}
