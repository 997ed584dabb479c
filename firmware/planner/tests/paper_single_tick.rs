//! Single ticks show what the paper reports (Sec. IV): a larger Σ gives a larger clearance from
//! the zone mean, a smaller ε₁ gives a larger clearance, a larger ε₂ keeps robots farther from
//! the jammer. In each case the robots want to move toward a target behind the zone, so the
//! risk constraint is what stops them; the tests check that it is active.

use nalgebra::{Matrix2, Vector2};
use planner::model::{CommZone, Config, SensingZone};
use planner::problem::{Problem, TargetTerm};
use planner::solver::{Settings, Solver, Status};

/// One tick of a robot at (−2.3, 0.05) heading for a target at (3, 0) behind a sensing zone
/// at the origin. Returns (distance of the next position to the zone mean, constraint margin).
fn sensing_clearance(sigma2: f64, eps: f64) -> (f64, f64) {
    let mut cfg = Config::<f64>::new(1, 0.5, 4.0);
    cfg.w_control = 1e-4;
    cfg.sensing_zones
        .push(SensingZone {
            mean: Vector2::zeros(),
            cov: Matrix2::identity() * sigma2,
            radius: 1.0,
            eps,
        })
        .unwrap();
    let target = TargetTerm::new(Vector2::new(3.0, 0.0), Matrix2::identity() * 2.0).unwrap();
    let p = Problem::new(&cfg, &[Vector2::new(-2.3, 0.05)], u32::MAX, &[target]);
    let sol = Solver::new()
        .solve(&p, &[0.0, 0.0], &Settings::default())
        .unwrap();
    assert_eq!(sol.status, Status::Solved);
    let y = p.next_position(&sol.commands, 0);
    println!(
        "sensing σ² {sigma2} ε {eps}: y {:?} u {:?} margin {:e}",
        y,
        &sol.commands[..2],
        sol.min_constraint
    );
    (y.norm(), sol.min_constraint)
}

#[test]
fn larger_sigma_and_smaller_eps1_keep_a_larger_clearance() {
    let (base, m0) = sensing_clearance(0.05, 0.1);
    let (wide, m1) = sensing_clearance(0.2, 0.1);
    let (strict, m2) = sensing_clearance(0.05, 0.01);
    for m in [m0, m1, m2] {
        assert!(
            m.abs() < 1e-6,
            "the risk constraint must be active, margin {m}"
        );
    }
    assert!(
        wide > base + 0.2,
        "Σ 0.05 → 0.2: clearance {base:.3} → {wide:.3}"
    );
    assert!(
        strict > base + 0.2,
        "ε₁ 0.1 → 0.01: clearance {base:.3} → {strict:.3}"
    );
}

/// Two neighbouring robots at (−2.3, ±0.3) heading for a target at (3, 0) behind a jammer at
/// the origin. Returns the smaller distance of their next positions to the jammer's mean.
fn jammer_distance(sigma2: f64, eps: f64) -> (f64, f64) {
    let mut cfg = Config::<f64>::new(2, 0.5, 4.0);
    cfg.w_control = 1e-4;
    cfg.comm_range = 5.0;
    cfg.min_separation = 0.2;
    cfg.comm_zones
        .push(CommZone {
            mean: Vector2::zeros(),
            cov: Matrix2::identity() * sigma2,
            delta: 1.0,
            eps,
        })
        .unwrap();
    let target = TargetTerm::new(Vector2::new(3.0, 0.0), Matrix2::identity() * 2.0).unwrap();
    let robots = [Vector2::new(-2.3, 0.3), Vector2::new(-2.3, -0.3)];
    let p = Problem::new(&cfg, &robots, u32::MAX, &[target]);
    let sol = Solver::new()
        .solve(&p, &[0.0; 4], &Settings::default())
        .unwrap();
    assert_eq!(sol.status, Status::Solved);
    let d = (0..2)
        .map(|i| p.next_position(&sol.commands, i).norm())
        .fold(f64::INFINITY, f64::min);
    println!(
        "comm σ² {sigma2} ε {eps}: y0 {:?} y1 {:?} margin {:e}",
        p.next_position(&sol.commands, 0),
        p.next_position(&sol.commands, 1),
        sol.min_constraint
    );
    (d, sol.min_constraint)
}

#[test]
fn larger_eps2_and_larger_sigma_keep_farther_from_the_jammer() {
    let (base, m0) = jammer_distance(0.05, 0.8);
    let (strict, m1) = jammer_distance(0.05, 0.99);
    let (wide, m2) = jammer_distance(0.2, 0.8);
    for m in [m0, m1, m2] {
        assert!(
            m.abs() < 1e-6,
            "the risk constraint must be active, margin {m}"
        );
    }
    assert!(
        strict > base + 0.1,
        "ε₂ 0.8 → 0.99: distance {base:.3} → {strict:.3}"
    );
    assert!(
        wide > base + 0.1,
        "Σ 0.05 → 0.2: distance {base:.3} → {wide:.3}"
    );
}
