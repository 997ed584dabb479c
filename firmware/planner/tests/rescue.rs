//! A robot reported jammed (`link_ok = false`) under `jammed = "rescue"` (planner::problem,
//! "A jammed robot"): planned moving as its failsafe does (standing still, or retreating), its
//! neighbours pulled in; the rescue pull's derivatives are exact; nothing changes under
//! `jammed = "ignore"`.
#![allow(clippy::needless_range_loop)]
#![allow(
    clippy::float_cmp,
    reason = "a fixed robot's box and command are exactly 0, and two runs of the same input are \
              bit for bit equal"
)]

use nalgebra::Vector2;
use planner::model::{Config, Failsafe, FailsafeMode, Jammed, Parked};
use planner::problem::Problem;
use planner::retreat::failsafe_velocity;
use planner::tick::{Planner, RobotInput, TickInput, TickStatus};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vigil_test_support::derivatives::objective_errors;
use vigil_test_support::instances::{random_instance, random_size};
use vigil_test_support::scenario::{mission, Size};

/// With one or two robots fixed as jammed, the objective's gradient and Hessian (the rescue
/// pull included) agree with central differences of its value, on 300 random instances, and
/// the pull is active (the objective differs from the unjammed one) in most of them.
#[test]
fn the_rescue_pulls_derivatives_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let h = 1e-6;
    let mut pulled = 0;
    for case in 0..300 {
        let inst = {
            let size = random_size(&mut rng);
            random_instance(&mut rng, size)
        };
        let mut p: Problem<f64> = inst.problem.clone();
        let n = p.n_robots;
        if n < 2 {
            continue;
        }
        let jam = rng.random_range(0..n);
        let mut mask = 1u32 << jam;
        if rng.random_bool(0.3) {
            mask |= 1 << rng.random_range(0..n);
        }
        p.fix_jammed(mask, &[]);
        let nv = p.n_vars();
        let u: Vec<f64> = (0..nv)
            .map(|k| {
                if p.lower[k] < p.upper[k] {
                    rng.random_range(p.lower[k]..=p.upper[k])
                } else {
                    p.lower[k]
                }
            })
            .collect();
        for k in 0..nv {
            if mask & (1 << (k / 2)) != 0 {
                assert_eq!((p.lower[k], p.upper[k]), (0.0, 0.0), "case {case}");
            }
        }
        if (p.objective(&u) - inst.problem.objective(&u)).abs() > 1e-9 {
            pulled += 1;
        }
        // The fixed variables' entries are never used by the solver (and the smoothed norm's
        // tip at u = 0 is too sharp for differences of 1e-6).
        let free: Vec<usize> = (0..nv).filter(|&k| p.lower[k] < p.upper[k]).collect();
        objective_errors(&p, &u, &free, &free, h)
            .assert_within_tolerances(&format!("case {case}, mask {mask:b}"));
    }
    assert!(pulled >= 100, "the pull was active in only {pulled} cases");
}

fn input(seq: u32, time: f64, positions: &[Vector2<f64>], jammed: usize) -> TickInput<f64> {
    TickInput {
        seq,
        time,
        robots: positions
            .iter()
            .enumerate()
            .map(|(i, p)| RobotInput {
                position: *p,
                velocity: Vector2::zeros(),
                sensor_ok: true,
                link_ok: i != jammed,
            })
            .collect(),
        measurements: Default::default(),
    }
}

/// A four-robot mission with a jammer, robot 0 reported jammed at (0, 0) with its team 4–6 m
/// away: (the commands, the planned distance of each teammate to robot 0).
fn one_tick(policy: Jammed, jammed: usize) -> (Vec<[f64; 2]>, Vec<f64>, TickStatus) {
    let (mut cfg, _, _): (Config<f64>, _, _) = mission(Size(4, 2, 0, 1), 3);
    cfg.jammed = policy;
    let robots = [
        Vector2::new(0.0, 0.0),
        Vector2::new(4.0, 0.0),
        Vector2::new(0.0, 4.5),
        Vector2::new(-4.0, -3.0),
    ];
    let mut p = Planner::new(cfg.clone()).unwrap();
    let out = p.tick(&input(1, 0.0, &robots, jammed)).unwrap();
    let commands: Vec<[f64; 2]> = out.commands.iter().copied().collect();
    let dist = (1..4)
        .map(|j| {
            let y = robots[j] + Vector2::from(commands[j]) * cfg.dt;
            let y0 = robots[0] + Vector2::from(commands[0]) * cfg.dt;
            (y - y0).norm()
        })
        .collect();
    (commands, dist, out.status)
}

#[test]
fn a_jammed_robot_is_planned_standing_still_and_its_neighbours_come_closer() {
    let (u, rescued, status) = one_tick(Jammed::Rescue, 0);
    assert_eq!(u[0], [0.0, 0.0], "the jammed robot's command");
    assert!(matches!(status, TickStatus::Planned(_)), "{status:?}");
    let (_, free, _) = one_tick(Jammed::Rescue, usize::MAX);
    // No teammate plans to end farther from the jammed robot than it does with no robot
    // jammed, and together they end at least 0.3 m nearer (a teammate already at full speed
    // toward it cannot come nearer).
    for j in 0..3 {
        assert!(
            rescued[j] <= free[j] + 1e-4,
            "teammate {}: {rescued:?} vs {free:?}",
            j + 1
        );
    }
    let sum = |d: &[f64]| d.iter().sum::<f64>();
    assert!(sum(&rescued) < sum(&free) - 0.3, "{rescued:?} vs {free:?}");
    for c in &u {
        assert!(c.iter().all(|v| v.is_finite() && v.abs() <= 1.0));
    }
}

/// A jammed robot whose failsafe retreats is planned at its retreat, on the tick it is
/// reported jammed and on the next (its failsafe's second and third ticks without a command),
/// and planned standing still when it holds.
#[test]
fn a_jammed_robot_is_planned_at_its_failsafe_retreat() {
    let (mut cfg, _, _): (Config<f64>, _, _) = mission(Size(4, 2, 0, 1), 3);
    cfg.jammed = Jammed::Rescue;
    let jammer = cfg.comm_zones[0].mean;
    let robots = [
        jammer + Vector2::new(0.3, 0.1),
        jammer + Vector2::new(4.0, 0.0),
        jammer + Vector2::new(0.0, 4.5),
        jammer + Vector2::new(-4.0, -3.0),
    ];
    for (mode, after) in [(FailsafeMode::Retreat, 1), (FailsafeMode::Retreat, 3)] {
        cfg.limits.failsafe = Failsafe {
            mode,
            after_ticks: after,
        };
        let mut p = Planner::new(cfg.clone()).unwrap();
        for (k, ticks) in [(1u32, 2u32), (2, 3)] {
            let out = p.tick(&input(k, 0.1 * f64::from(k), &robots, 0)).unwrap();
            let want = failsafe_velocity(&cfg, &robots[0], &Vector2::zeros(), ticks);
            assert_eq!(
                Vector2::from(out.commands[0]),
                want,
                "after {after}, its {ticks}-th tick without a command"
            );
            // It retreats from its `after`-th tick without a command, away from the jammer.
            if ticks >= u32::from(after) {
                assert!(want.norm() > 0.1, "{want:?}");
                assert!(want.dot(&(robots[0] - jammer)) > 0.0, "{want:?}");
            } else {
                assert_eq!(want, Vector2::zeros());
            }
        }
    }
}

#[test]
fn under_ignore_a_jammed_report_changes_nothing() {
    let (jammed, _, s1) = one_tick(Jammed::Ignore, 0);
    let (free, _, s2) = one_tick(Jammed::Ignore, usize::MAX);
    assert_eq!(jammed, free);
    assert_eq!(s1, s2);
    assert_ne!(jammed[0], [0.0, 0.0]);
}

/// Two robots at rest for ten ticks (the same positions, zero velocity, no measurement) while
/// their target's estimate moves on at 0.6 m/s: at the tenth tick, the planned distance of the
/// robot farther from the target's estimate, under `parked`.
fn parked_distance(parked: Parked) -> f64 {
    let (mut cfg, _, _): (Config<f64>, _, _) = mission(Size(2, 1, 0, 0), 5);
    cfg.parked = parked;
    let robots = [Vector2::new(5.5, 1.0), Vector2::new(7.0, -2.0)];
    let mut p = Planner::new(cfg.clone()).unwrap();
    let mut far = 0.0;
    for k in 1..=10 {
        let out = p
            .tick(&input(k, 0.1 * f64::from(k), &robots, usize::MAX))
            .unwrap();
        let mean = p.filters()[0].position();
        far = (0..2)
            .map(|i| (robots[i] + Vector2::from(out.commands[i]) * cfg.dt - mean).norm())
            .fold(0.0, f64::max);
    }
    far
}

#[test]
fn a_parked_robot_whose_target_leaves_is_pulled_after_it() {
    let (stay, pull) = (parked_distance(Parked::Stay), parked_distance(Parked::Pull));
    assert!(pull < stay - 0.02, "pull {pull} vs stay {stay}");
}
