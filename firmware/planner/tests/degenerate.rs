//! Solver failure paths: on random instances that include degenerate geometry — robots on top
//! of targets, robots on zone centres, coincident robots, robots deep inside zones, tiny and
//! huge weights — every solve returns finite commands inside their box (or a typed error for
//! non-finite data), whatever its status, and never panics.
//!
//! The default run solves 5 000 instances; `VIGIL_SOAK=1` runs the 10⁵ of the full check
//! (`VIGIL_SOAK=1 cargo test -p planner --release --test degenerate`).
#![allow(
    clippy::cast_possible_truncation,
    reason = "the f32 instances are the f64 ones rounded, on purpose"
)]

use nalgebra::Vector2;
use planner::problem::Problem;
use planner::solver::{Settings, Solver, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vigil_test_support::instances::{random_instance, random_size, Instance};

fn instances() -> usize {
    if std::env::var_os("VIGIL_SOAK").is_some() {
        100_000
    } else {
        5_000
    }
}

/// Rebuilds the instance with some robots moved onto a target, a zone centre or another robot.
fn degenerate(rng: &mut ChaCha8Rng, inst: &Instance) -> Problem<f64> {
    let mut positions = inst.positions.clone();
    let n = positions.len();
    for i in 0..n {
        match rng.random_range(0..6) {
            0 if !inst.terms.is_empty() => {
                positions[i] = inst.terms[rng.random_range(0..inst.terms.len())].mean
            }
            1 if !inst.cfg.sensing_zones.is_empty() => {
                positions[i] =
                    inst.cfg.sensing_zones[rng.random_range(0..inst.cfg.sensing_zones.len())].mean
            }
            2 if !inst.cfg.comm_zones.is_empty() => {
                positions[i] =
                    inst.cfg.comm_zones[rng.random_range(0..inst.cfg.comm_zones.len())].mean
            }
            3 if i > 0 => positions[i] = positions[rng.random_range(0..i)],
            _ => {}
        }
    }
    let mut cfg = inst.cfg.clone();
    if rng.random_bool(0.1) {
        cfg.w_control = 10f64.powf(rng.random_range(-12.0..3.0));
    }
    if rng.random_bool(0.1) {
        cfg.w_trace = 10f64.powf(rng.random_range(-6.0..4.0));
    }
    let mask = if rng.random_bool(0.1) {
        rng.random::<u32>()
    } else {
        u32::MAX
    };
    Problem::new(&cfg, &positions, mask, &inst.terms)
}

#[test]
fn every_solve_returns_finite_commands_inside_the_box() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xdead);
    let mut solver = Solver::<f64>::new();
    let mut solver32 = Solver::<f32>::new();
    let mut statuses = std::collections::HashMap::new();
    let settings = Settings {
        max_iterations: 30,
        ..Settings::default()
    };
    for case in 0..instances() {
        let size = random_size(&mut rng);
        let inst = random_instance(&mut rng, size);
        let p = degenerate(&mut rng, &inst);
        let n = p.n_vars();
        let warm: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        let sol = solver
            .solve_warm(&p, &warm, &settings)
            .expect("finite data");
        *statuses.entry(sol.status).or_insert(0usize) += 1;
        for k in 0..n {
            let u = sol.commands[k];
            assert!(
                u.is_finite() && u >= p.lower[k] && u <= p.upper[k],
                "case {case}: u[{k}] = {u}"
            );
        }
        assert!(
            sol.objective.is_finite(),
            "case {case}: objective {}",
            sol.objective
        );
        if sol.status != Status::Infeasible {
            // IterationLimit and Solved return a feasible iterate when one was found.
            assert!(sol.min_constraint.is_finite(), "case {case}");
        }
        // Every 10th instance also in f32, the MCU's type.
        if case % 10 == 0 {
            let p32 = inst_f32(&p);
            let s = solver32
                .solve_warm(&p32, &vec![0.0; n], &Settings::default())
                .expect("finite data");
            for k in 0..n {
                let u = s.commands[k];
                assert!(
                    u.is_finite() && u >= p32.lower[k] && u <= p32.upper[k],
                    "case {case} f32: u[{k}] = {u}"
                );
            }
        }
    }
    println!("{} instances: {statuses:?}", instances());
    assert!(
        statuses.contains_key(&Status::Infeasible),
        "the degenerate cases must include infeasible ones"
    );
}

/// The same problem in f32 (positions, zones and targets rounded).
fn inst_f32(p: &Problem<f64>) -> Problem<f32> {
    p.cast()
}

#[test]
fn non_finite_data_is_a_typed_error_not_a_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let size = random_size(&mut rng);
    let inst = random_instance(&mut rng, size);
    let mut positions = inst.positions.clone();
    positions[0] = Vector2::new(f64::NAN, 0.0);
    let p = Problem::new(&inst.cfg, &positions, u32::MAX, &inst.terms);
    let mut solver = Solver::<f64>::new();
    let r = solver.solve(&p, &vec![0.0; p.n_vars()], &Settings::default());
    assert!(
        matches!(r, Err(planner::solver::SolveError::NonFinite)),
        "{r:?}"
    );
}

/// An objective that is not finite at a strictly feasible start (a target whose information is
/// NaN, the constraints finite): φ_μ is not finite there, so no step can be tested. The solve
/// is `Stalled`, not `IterationLimit`, and still returns finite commands inside the box.
#[test]
fn a_non_finite_objective_is_a_stall_with_commands_in_the_box() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let size = random_size(&mut rng);
    let mut inst = random_instance(&mut rng, size);
    assert!(!inst.terms.is_empty());
    inst.terms[0].prior_info = nalgebra::Matrix2::repeat(f64::NAN);
    let p = Problem::new(&inst.cfg, &inst.positions, inst.mask, &inst.terms);
    let n = p.n_vars();
    let sol = Solver::<f64>::new()
        .solve(&p, &vec![0.0; n], &Settings::default())
        .expect("the start is finite");
    assert_eq!(sol.status, Status::Stalled, "{sol:?}");
    for k in 0..n {
        let u = sol.commands[k];
        assert!(
            u.is_finite() && u >= p.lower[k] && u <= p.upper[k],
            "u[{k}] = {u}"
        );
    }
}
