//! The braking-aware standoff in closed loop (planner::problem, "The braking-aware standoff"):
//! a robot that flies at a target's estimate at full speed brakes in time, every tick is
//! Solved, the plain chance bound holds at every planned position, and every command is
//! within the acceleration bound, when the estimate moves as predicted.

use nalgebra::{Matrix2, Vector2};
use planner::model::{Config, RobotLimits, Standoff};
use planner::problem::{ConstraintId, Problem, TargetTerm};
use planner::risk::RiskZone;
use planner::solver::{Settings, Solver, Status};

/// One robot starts at `x0` flying at `v0`; one target at `t0` moves at `vt` (its estimate moves
/// exactly so). Returns the least plain standoff margin m(y) − d_s over the run.
fn fly(x0: Vector2<f64>, v0: Vector2<f64>, t0: Vector2<f64>, vt: Vector2<f64>) -> f64 {
    let dt = 0.1;
    let mut cfg = Config::<f64>::new(1, dt, 1.0);
    cfg.w_control = 1e-3;
    cfg.limits = RobotLimits::flyable();
    let d_s = 0.5;
    cfg.limits.standoff = Some(Standoff {
        distance: d_s,
        eps: 0.05,
    });
    let plain = RiskZone::standoff(cfg.limits.standoff.as_ref().unwrap());
    let a_dt = 2.0 * dt;
    let cov = Matrix2::identity() * 0.02;
    let (mut x, mut v, mut t) = (x0, v0, t0);
    let mut solver = Solver::<f64>::new();
    let mut least = f64::INFINITY;
    let mut warm = [v.x, v.y];
    for tick in 0..80 {
        // The estimate predicted one period ahead, with its velocity.
        let ahead = t + vt * dt;
        let term = TargetTerm::new(ahead, cov).unwrap().with_velocity(vt, 0.0);
        let mut p = Problem::new(&cfg, &[x], u32::MAX, &[term]);
        p.set_velocities(&[v]);
        let sol = solver.solve(&p, &warm, &Settings::default()).unwrap();
        assert_eq!(sol.status, Status::Solved, "tick {tick}");
        let u = Vector2::new(sol.commands[0], sol.commands[1]);
        assert!(
            (u - v).norm() <= a_dt * (1.0 + 1e-9),
            "tick {tick}: Δu {}",
            (u - v).norm()
        );
        let y = x + u * dt;
        let m = plain.centred(ahead, cov).term(&y) - d_s;
        least = least.min(m);
        let mut standoffs = 0;
        p.for_each_constraint(&sol.commands, |id, g| {
            if matches!(id, ConstraintId::Standoff { .. }) {
                standoffs += 1;
                assert!(g >= 0.0, "tick {tick}: standoff {g}");
            }
        });
        assert_eq!(standoffs, 1);
        (x, v, t, warm) = (y, u, ahead, [u.x, u.y]);
    }
    least
}

#[test]
fn a_robot_flying_at_a_target_brakes_in_time() {
    // Head-on at full speed toward a target at rest, from 3 m.
    let m = fly(
        Vector2::new(-3.0, 0.0),
        Vector2::new(1.0, 0.0),
        Vector2::zeros(),
        Vector2::zeros(),
    );
    assert!(m >= 0.0, "least margin {m}");
    // Toward a target that comes at it at 0.3 m/s, and at an angle.
    let m = fly(
        Vector2::new(-3.0, 0.5),
        Vector2::new(0.95, -0.2),
        Vector2::zeros(),
        Vector2::new(-0.3, 0.0),
    );
    assert!(m >= 0.0, "least margin {m}");
}

/// A robot that starts inside the standoff and flies at the target cannot get back beyond
/// d_s in one tick under its acceleration bound: the solver's answer (on the recovery floor)
/// misses the standoff's own bound, and `keeps_standoff` says so, which is what makes the
/// planner report the tick `Infeasible` (planner::tick). Well outside, it keeps it.
#[test]
fn a_recovery_answer_misses_the_standoff_bound_and_is_flagged() {
    let dt = 0.1;
    let mut cfg = Config::<f64>::new(1, dt, 1.0);
    cfg.limits = RobotLimits::flyable();
    cfg.limits.standoff = Some(Standoff {
        distance: 0.5,
        eps: 0.05,
    });
    let cov = Matrix2::identity() * 0.02;
    let target = Vector2::new(0.0, 0.0);
    let term = TargetTerm::new(target, cov).unwrap();
    let mut solver = Solver::<f64>::new();
    for (x, v, keeps) in [
        (Vector2::new(0.4, 0.0), Vector2::new(-0.8, 0.0), false),
        (Vector2::new(3.0, 0.0), Vector2::new(0.0, 0.0), true),
    ] {
        let mut p = Problem::new(&cfg, &[x], u32::MAX, &[term]);
        p.set_velocities(&[v]);
        let sol = solver.solve(&p, &[v.x, v.y], &Settings::default()).unwrap();
        assert!(sol.commands[..2].iter().all(|c| c.is_finite()));
        assert_eq!(
            p.keeps_standoff(&sol.commands[..2]),
            keeps,
            "robot at {x:?} flying {v:?}: status {:?}",
            sol.status
        );
    }
}
