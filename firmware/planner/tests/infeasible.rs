//! An infeasible tick's least violation, refined robot by robot (`planner::infeasible`).

use nalgebra::Vector2;
use planner::infeasible::refine;
use planner::problem::Problem;
use planner::solver::{Settings, Solver, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vigil_test_support::instances::{random_instance, Instance, Size};

/// Every constraint of `p` at `u`, with the robots it involves.
fn constraints(p: &Problem<f64>, u: &[f64]) -> Vec<(u32, f64)> {
    let mut v = Vec::new();
    p.for_each_constraint(u, |id, g| v.push((id.robots(), g)));
    v
}

/// Robots with every constraint that involves them ≥ 0.
fn satisfied_robots(p: &Problem<f64>, u: &[f64]) -> u32 {
    let all = (1u32 << p.n_robots) - 1;
    let violated = constraints(p, u)
        .iter()
        .filter(|(_, g)| *g < 0.0)
        .fold(0, |m, (r, _)| m | r);
    all & !violated
}

/// Robot `i`'s smallest constraint at zero command.
fn own_margin(p: &Problem<f64>, i: usize) -> f64 {
    constraints(p, &vec![0.0; p.n_vars()])
        .iter()
        .filter(|(r, _)| *r == 1 << i)
        .fold(f64::INFINITY, |m, (_, g)| m.min(*g))
}

/// A random instance that no command can make feasible: robot 0 starts at the centre of a
/// sensing zone's disc, its speed too small to leave it within the tick; robot 1 sits just
/// outside the same disc (its own smallest constraint 0.01–0.03 at rest), so that a command
/// toward the centre, its warm start, violates it.
fn infeasible_instance(rng: &mut ChaCha8Rng) -> Instance {
    loop {
        let size = Size {
            robots: rng.random_range(3..=8),
            targets: rng.random_range(1..=4),
            sensing: rng.random_range(1..=3),
            comm: rng.random_range(0..=2),
        };
        let inst = random_instance(rng, size);
        let mut positions = inst.positions.clone();
        let centre = inst.cfg.sensing_zones[0].mean;
        positions[0] = centre + Vector2::new(rng.random_range(-0.1..0.1), 0.0);
        let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let dir = Vector2::new(a.cos(), a.sin());
        let (mut lo, mut hi) = (0.0, 10.0);
        for _ in 0..40 {
            let r = 0.5 * (lo + hi);
            positions[1] = centre + dir * r;
            let p = Instance::new(
                inst.cfg.clone(),
                positions.clone(),
                inst.mask,
                inst.terms.clone(),
            );
            if own_margin(&p.problem, 1) < 0.02 {
                lo = r;
            } else {
                hi = r;
            }
        }
        positions[1] = centre + dir * hi;
        let fresh = Instance::new(inst.cfg, positions, inst.mask, inst.terms);
        let p = &fresh.problem;
        let m1 = own_margin(p, 1);
        if p.min_constraint(&vec![0.0; p.n_vars()]) < -0.05 && (0.01..0.03).contains(&m1) {
            return fresh;
        }
    }
}

/// On 300 infeasible instances, the refined answer keeps the least violation's worst
/// constraint (no constraint ends below it), leaves every violated constraint to robots it
/// fixed when its last round is feasible, stays in the box, and satisfies every constraint of
/// more robots than phase 1's answer on some instances (never fewer).
#[test]
fn the_refined_least_violation_keeps_the_worst_and_frees_the_rest() {
    let mut rng = ChaCha8Rng::seed_from_u64(165);
    let settings = Settings::<f64>::default();
    let (mut infeasible, mut improved, mut ended_feasible) = (0, 0, 0);
    for case in 0..300 {
        let inst = infeasible_instance(&mut rng);
        let p = &inst.problem;
        let n = p.n_vars();
        // Phase 1 starts from the tick's warm start, the last commands: random here, robot 1's
        // toward the disc's centre at full speed.
        let mut warm: Vec<f64> = (0..n)
            .map(|k| rng.random_range(p.lower[k]..=p.upper[k]))
            .collect();
        let inward = (inst.cfg.sensing_zones[0].mean - inst.positions[1]).normalize() * p.upper[2];
        warm[2] = inward.x.clamp(p.lower[2], p.upper[2]);
        warm[3] = inward.y.clamp(p.lower[3], p.upper[3]);
        let mut solver = Solver::new();
        let sol = solver.solve(p, &warm, &settings).unwrap();
        if sol.status != Status::Infeasible {
            continue;
        }
        infeasible += 1;
        let u1 = sol.commands;
        let worst1 = p.min_constraint(&u1[..n]);
        let mut reduced = p.clone();
        let out = refine(&mut solver, &mut reduced, sol, &settings);
        let u = &out.commands[..n];
        assert_eq!(out.status, Status::Infeasible, "case {case}");
        for (k, &v) in u.iter().enumerate() {
            assert!(
                v.is_finite() && p.lower[k] <= v && v <= p.upper[k],
                "case {case}: command {k} = {v} outside [{}, {}]",
                p.lower[k],
                p.upper[k]
            );
        }
        let worst = p.min_constraint(u);
        assert!(
            worst >= worst1 - 1e-9,
            "case {case}: the worst constraint fell from {worst1} to {worst}"
        );
        if out.min_constraint > 0.0 {
            ended_feasible += 1;
            for (robots, g) in constraints(p, u) {
                assert!(
                    g >= 0.0 || robots & !reduced.fixed == 0,
                    "case {case}: constraint of robots {robots:b} at {g} with robots {:b} fixed",
                    reduced.fixed
                );
            }
        }
        let (before, after) = (satisfied_robots(p, &u1[..n]), satisfied_robots(p, u));
        assert!(
            after.count_ones() >= before.count_ones(),
            "case {case}: satisfied robots {before:b} → {after:b}"
        );
        improved += usize::from(after.count_ones() > before.count_ones());
    }
    println!("{infeasible} infeasible, {ended_feasible} ended in phase 2, {improved} improved");
    assert!(
        infeasible >= 200,
        "only {infeasible} of 300 instances infeasible"
    );
    assert!(
        improved * 4 >= infeasible,
        "{improved} of {infeasible} improved"
    );
}
