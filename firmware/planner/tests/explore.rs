mod common;
use common::{random_instance, random_size};
use planner::solver::{Settings, Solver};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
#[ignore]
fn explore() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut s64 = Solver::<f64>::new();
    let mut s32 = Solver::<f32>::new();
    for case in 0..4 {
        let size = random_size(&mut rng);
        let inst = random_instance(&mut rng, size);
        let p = &inst.problem;
        let n = p.n_vars();
        let a = s64.solve(p, &vec![0.0; n], &Settings::default()).unwrap();
        if case != 3 {
            continue;
        }
        let b = s32
            .solve(&inst.problem_f32(), &vec![0.0; n], &Settings::default())
            .unwrap();
        let ub: Vec<f64> = b.commands[..n].iter().map(|&x| x as f64).collect();
        let d = (0..n)
            .map(|k| (a.commands[k] - ub[k]).abs())
            .fold(0.0, f64::max);
        println!("case {case} {size:?} 64: {:?} it {} f {:.9} kkt {:e} | 32: {:?} it {} f {:.9} (f64 eval {:.9}) kkt {:e} | diff {d:e}",
            a.status, a.iterations, a.objective, a.kkt_residual, b.status, b.iterations, b.objective, p.objective(&ub), b.kkt_residual);
    }
}
