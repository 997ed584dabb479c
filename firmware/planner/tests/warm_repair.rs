//! The warm start's repair (`planner::solver`, `Settings::fast_warm`): a warm tick whose last
//! command and every blend of it toward rest violate a constraint is pushed back inside by
//! projection steps and solved from the previous multipliers, instead of through phase 1.

use nalgebra::{Matrix2, Vector2};
use planner::model::{Config, RobotLimits, Standoff};
use planner::problem::{Problem, TargetTerm};
use planner::solver::{Settings, Solver, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What a closed loop did: Newton iterations, ticks whose warm start and rest command both
/// violated a constraint, and the smallest standoff constraint at an answer.
struct Run {
    iterations: u32,
    violated_starts: u32,
    least: f64,
}

/// One robot holds its standoff from a target that comes at it at 0.3 m/s and then circles
/// it, the target's estimate jittering by up to 8 cm a tick (as an EKF's does): the last
/// command often breaks the new tick's standoff. 120 warm ticks, with `settings`.
fn chase(settings: &Settings<f64>, seed: u64) -> Run {
    let dt = 0.1;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cfg = Config::<f64>::new(1, dt, 1.0);
    cfg.w_control = 1e-3;
    cfg.limits = RobotLimits::flyable();
    cfg.limits.standoff = Some(Standoff {
        distance: 0.5,
        eps: 0.05,
    });
    let cov = Matrix2::identity() * 0.02;
    let (mut x, mut v) = (Vector2::zeros(), Vector2::zeros());
    let mut t = Vector2::new(2.0, 0.0);
    let mut solver = Solver::<f64>::new();
    let mut warm = [0.0, 0.0];
    let mut run = Run {
        iterations: 0,
        violated_starts: 0,
        least: f64::INFINITY,
    };
    for tick in 0..120 {
        let heading = if tick < 40 {
            Vector2::new(-1.0, 0.0)
        } else {
            let a = 0.05 * f64::from(tick);
            Vector2::new(-a.sin(), a.cos())
        };
        let vt = heading * 0.3;
        t += vt * dt;
        let jitter = Vector2::new(rng.random_range(-0.08..0.08), rng.random_range(-0.08..0.08));
        let term = TargetTerm::new(t + jitter, cov)
            .unwrap()
            .with_velocity(vt, 0.0);
        let mut p = Problem::new(&cfg, &[x], u32::MAX, &[term]);
        p.set_velocities(&[v]);
        if p.min_constraint(&warm) < 0.0 && p.min_constraint(&[v.x, v.y]) < 0.0 {
            run.violated_starts += 1;
        }
        let sol = solver.solve_warm(&p, &warm, settings).unwrap();
        assert_eq!(sol.status, Status::Solved, "seed {seed} tick {tick}");
        run.iterations += u32::from(sol.iterations);
        run.least = run.least.min(p.min_constraint(&sol.commands[..2]));
        let u = Vector2::new(sol.commands[0], sol.commands[1]);
        (x, v, warm) = (x + u * dt, u, [u.x, u.y]);
    }
    run
}

/// Over 10 chases, the warm ticks whose start violates the standoff (every blend toward rest
/// too) end `Solved` and feasible under `fast_warm` (the repair) as under `Settings::default()`
/// (phase 1, then phase 2 from central multipliers), in fewer Newton iterations in all.
#[test]
fn a_violated_warm_start_is_repaired_and_solved_in_fewer_iterations_than_phase_1() {
    let repair = Settings::<f64> {
        fast_warm: true,
        ..Settings::default()
    };
    let phase1 = Settings::<f64>::default();
    let (mut with, mut without, mut violated) = (0, 0, 0);
    for seed in 0..10 {
        let a = chase(&repair, seed);
        let b = chase(&phase1, seed);
        assert!(
            a.least >= 0.0 && b.least >= 0.0,
            "seed {seed}: {} {}",
            a.least,
            b.least
        );
        with += a.iterations;
        without += b.iterations;
        violated += a.violated_starts;
    }
    println!(
        "{violated} warm ticks started violated; iterations {with} with the repair, {without} \
         through phase 1"
    );
    assert!(
        violated >= 20,
        "only {violated} violated warm starts: the test misses the repair"
    );
    assert!(
        with < without,
        "repair {with} iterations, phase 1 {without}"
    );
}
