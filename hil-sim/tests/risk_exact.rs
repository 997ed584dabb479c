//! The risk guarantee on random solver instances, checked by an independent method: for the
//! commands the solver returns, the exact probability that a sensing zone's centre lies within
//! r of the robot's next position is ≤ ε₁, and that a jammer lies within δ₂·c* is ≤ 1 − ε₂.
//! The probability is [`hil_sim::risk::exact`]'s quadrature, the same that fills `ticks.csv`
//! (its accuracy is tested in that module). The instances are the planner's random test
//! instances (`vigil_test_support::instances`).
#![allow(clippy::needless_range_loop)]

use hil_sim::risk::exact::DiscProbability;
use nalgebra::{Matrix2, Vector2};
use planner::solver::{Settings, Solver, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vigil_test_support::instances::{random_instance, Instance, Size};

/// Moves robots to just outside a zone's margin with a target on the far side, so that the
/// risk constraints are active at the solution. Keeps the instance only if zero is still
/// strictly feasible.
fn near_zones(rng: &mut ChaCha8Rng, inst: Instance) -> Instance {
    loop {
        let mut positions = inst.positions.clone();
        let mut terms = inst.terms.clone();
        for (i, pos) in positions.iter_mut().enumerate() {
            let zones: Vec<(Vector2<f64>, Matrix2<f64>, f64)> = inst
                .cfg
                .sensing_zones
                .iter()
                .map(|z| (z.mean, z.cov, z.radius))
                .chain(inst.cfg.comm_zones.iter().map(|z| (z.mean, z.cov, 1.0)))
                .collect();
            let (mean, cov, r) = zones[rng.random_range(0..zones.len())];
            let th: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let dir = Vector2::new(th.cos(), th.sin());
            let sigma = cov.symmetric_eigenvalues().max().sqrt();
            *pos = mean + dir * (r + 3.0 * sigma + rng.random_range(0.02..0.3));
            if i < terms.len() {
                terms[i].mean = mean - dir * 2.5;
            }
        }
        let cand = Instance::new(inst.cfg.clone(), positions, inst.mask, terms);
        if cand
            .problem
            .min_constraint(&vec![0.0; cand.problem.n_vars()])
            >= 0.005
        {
            return cand;
        }
    }
}

#[test]
fn exact_risk_of_returned_commands_is_below_epsilon() {
    let q = DiscProbability::default();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut solver = Solver::<f64>::new();
    let (mut checked, mut tight) = (0, 0);
    let mut worst_ratio: f64 = 0.0;
    let mut statuses = std::collections::HashMap::new();
    for case in 0..600 {
        let size = Size {
            robots: rng.random_range(2..=8),
            targets: rng.random_range(1..=4),
            sensing: rng.random_range(1..=3),
            comm: rng.random_range(0..=2),
        };
        let base = random_instance(&mut rng, size);
        let inst = near_zones(&mut rng, base);
        let p = &inst.problem;
        let n = p.n_vars();
        let sol = solver
            .solve(p, &vec![0.0; n], &Settings::default())
            .unwrap();
        *statuses.entry(sol.status).or_insert(0) += 1;
        if sol.status != Status::Solved {
            continue;
        }
        let u = &sol.commands[..n];
        let y: Vec<Vector2<f64>> = (0..p.n_robots).map(|i| p.next_position(u, i)).collect();
        for i in 0..p.n_robots {
            for (l, z) in inst.cfg.sensing_zones.iter().enumerate() {
                let margin = p.sensing[l].term(&y[i]) - z.radius;
                if margin > 0.5 {
                    continue; // far away: the probability is negligible, skip the quadrature
                }
                let exact = q.probability(&z.mean, &z.cov, &y[i], z.radius);
                checked += 1;
                tight += (margin < 1e-4) as usize;
                worst_ratio = worst_ratio.max(exact / z.eps);
                assert!(
                    exact <= z.eps + 1e-9,
                    "case {case}: robot {i} sensing zone {l}: {exact} > ε₁ = {}",
                    z.eps
                );
            }
            let c_star = (0..p.n_robots)
                .filter(|&j| p.neighbours[i] & (1 << j) != 0)
                .map(|j| (y[i] - y[j]).norm())
                .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.max(c))));
            let Some(c_star) = c_star else { continue };
            for (k, z) in inst.cfg.comm_zones.iter().enumerate() {
                let b = z.delta * c_star;
                let margin = p.comm[k].term(&y[i]) - b;
                if margin > 0.5 {
                    continue;
                }
                let exact = q.probability(&z.mean, &z.cov, &y[i], b);
                checked += 1;
                tight += (margin < 1e-4) as usize;
                worst_ratio = worst_ratio.max(exact / (1.0 - z.eps));
                assert!(
                    exact <= 1.0 - z.eps + 1e-9,
                    "case {case}: robot {i} comm zone {k}: {exact} > 1 − ε₂"
                );
            }
        }
    }
    println!("{statuses:?}");
    println!("checked {checked} robot-zone pairs, {tight} with an active constraint; worst exact/ε = {worst_ratio:.3}");
    assert!(
        checked >= 250 && tight >= 30,
        "too few near or active constraints: {checked}, {tight}"
    );
}
