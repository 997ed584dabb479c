mod common;
use common::{random_instance, random_size};
use planner::solver::{Settings, Solver, Status};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
#[ignore]
fn explore() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut s64 = Solver::<f64>::new();
    let mut s32 = Solver::<f32>::new();
    let mut diffs = Vec::new();
    for case in 0..300 {
        let size = random_size(&mut rng);
        let inst = random_instance(&mut rng, size);
        let p = &inst.problem;
        let n = p.n_vars();
        let a = s64.solve(p, &vec![0.0; n], &Settings::default()).unwrap();
        let b = s32
            .solve(&inst.problem_f32(), &vec![0.0; n], &Settings::default())
            .unwrap();
        let ub: Vec<f64> = b.commands[..n].iter().map(|&x| x as f64).collect();
        let d = (0..n)
            .map(|k| (a.commands[k] - ub[k]).abs())
            .fold(0.0, f64::max);
        if d > 1e-3 {
            println!("case {case} {size:?} w2 {:e} 64: {:?} it {} f {:.9} | 32: {:?} it {} f64eval {:.9} kkt {:e} | diff {d:e}",
                inst.cfg.w_control, a.status, a.iterations, a.objective, b.status, b.iterations, p.objective(&ub), b.kkt_residual);
        }
        if a.status == Status::Solved && b.status == Status::Solved {
            diffs.push(d);
        }
    }
    diffs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let l = diffs.len();
    println!(
        "n {l} p50 {:e} p90 {:e} p99 {:e} max {:e} over1e-3 {}",
        diffs[l / 2],
        diffs[l * 9 / 10],
        diffs[l * 99 / 100],
        diffs[l - 1],
        diffs.iter().filter(|d| **d > 1e-3).count()
    );
}
